"""The allocator settings (rsd._alloc): applied once per process, off with RSD_MALLOC_TUNING=0."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

_PROBE = (
    "import rsd._alloc as a; first = a.tune_allocator(); print(first, a.tune_allocator() is first)"
)


def _probe(**env: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], env={**os.environ, **env}, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    return out.stdout.strip()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_the_settings_take_effect_once_per_process_on_glibc() -> None:
    assert _probe(RSD_MALLOC_TUNING="") == "True True"


def test_rsd_malloc_tuning_0_keeps_the_c_library_defaults() -> None:
    assert _probe(RSD_MALLOC_TUNING="0") == "False True"


def test_every_task_applies_them(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import rsd.bench.tasks as tasks

    calls: list[int] = []
    monkeypatch.setattr(tasks, "tune_allocator", lambda: bool(calls.append(1)))
    task = tasks.Task("k", "report", "a task", "rsd.no_such_module:fn", {}, {}, cached=False)
    result = tasks.execute_task(tasks.TaskSpec(task, str(tmp_path), str(tmp_path), {}))
    assert calls == [1] and result.status == "failed"  # applied before anything else ran


_WORK = """
import hashlib, numpy as np, rsd._alloc as a
a.tune_allocator()
from rsd.calib import FrameCalibrator, METHODS
from rsd.metrics import compute
from rsd.testing import make_calibration_frame
f = make_calibration_frame(height=60, width=200, seed=2)
frame = FrameCalibrator(f.metric, f.relative)
h = hashlib.sha256()
for method in METHODS:
    for space in ("disparity", "depth"):
        r = frame.calibrate(method=method, space=space, iterations=100, sample_size=10)
        h.update(r.depth.tobytes())
        h.update(repr(sorted(compute(r.depth, f.metric, crop="none").items())).encode())
print(h.hexdigest())
"""


def test_the_settings_change_no_result() -> None:
    """Fits and metrics with and without the settings: the same bytes (an array reused from the
    heap holds old values; nothing may read them)."""
    runs = {
        flag: subprocess.run(
            [sys.executable, "-c", _WORK], env={**os.environ, "RSD_MALLOC_TUNING": flag},
            capture_output=True, text=True, check=True,
        ).stdout.strip()
        for flag in ("0", "1")
    }  # fmt: skip
    assert runs["0"] == runs["1"] and len(runs["0"]) == 64
