"""Test-wide settings: headless plotting, quiet progress bars, one thread per test worker."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("RSD_PROGRESS", "0")
os.environ.setdefault(
    "RSD_BENCH_COSTS", "0"
)  # test runs must not calibrate this machine's cost estimates
