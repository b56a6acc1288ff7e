"""Options shared by the commands that score depth with the KITTI protocol (eval, kitti eval)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rsd._validate import RsdInputError, check_range
from rsd.metrics import CROPS

__all__ = ["add_scoring_options", "check_scoring_options"]


def add_scoring_options(p: argparse.ArgumentParser) -> None:
    """--crop, --min-depth, --max-depth, --json, --confidence, --n-boot, --seed."""
    p.add_argument("--crop", choices=list(CROPS), default="garg", help="evaluation crop (default: garg)")
    p.add_argument("--min-depth", type=float, default=1e-3, metavar="M", help="valid gt > M metres (default: 1e-3)")
    p.add_argument("--max-depth", type=float, default=80.0, metavar="M", help="valid gt < M metres (default: 80)")
    p.add_argument("--json", type=Path, metavar="OUT", help="write config, per-frame rows and the aggregate here")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence level of the intervals (default: 0.95)")
    p.add_argument("--n-boot", type=int, default=1000, metavar="N", help="bootstrap resamples (default: 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap (default: 0)")


def check_scoring_options(args: argparse.Namespace) -> None:
    """Validate the options of :func:`add_scoring_options` before any frame is read."""
    if not (0.0 < args.min_depth < args.max_depth):
        raise RsdInputError(f"expected 0 < --min-depth < --max-depth, got {args.min_depth:g} and {args.max_depth:g}")
    check_range(args.confidence, name="--confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    check_range(args.n_boot, name="--n-boot", low=1)
