"""Backtest of the cost model on this machine's costs file (a script, not a test).

Every cold run recorded in the costs file (``rsd.bench.cost.costs_file()``; ``--costs PATH`` for
another) is estimated from the runs recorded *before* it only, with the two calibration rules of
``rsd.bench.cost.Measurements``: every suite's last runs (``suite=None``), and the suite's own runs
when there are any (what ``rsd bench list --count`` uses). Prints each run's measured wall time
beside both estimates, then, over the runs whose suite had run before, the median and worst
error and how many are within the ±30 % target.

Usage::

    .venv/bin/python bench/backtest_costs.py [--costs PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rsd.bench import cost  # noqa: E402


def _estimate(run: dict, prior: cost.Measurements, suite: str | None) -> float:
    """The wall time ``rsd bench list --count`` would have given ``run`` from ``prior``."""
    model = {
        k: v["model_cpu"] for k, v in run["stages"].items() if k != "store" and "model_cpu" in v
    }
    cpu, _ = prior.calibrated(model, suite=suite)
    factor = prior.wall_factor(suite=suite) or 1.0
    return cost.CostEstimate(cpu, run["workers"], run["tasks"], wall_factor=factor).wall_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--costs", type=Path, default=None, help="costs file (default: rsd's)")
    args = parser.parse_args()
    path = args.costs or cost.costs_file()
    if path is None or not path.is_file():
        print(f"no costs file at {path}: run a suite first (rsd bench run quick)", file=sys.stderr)
        return 1
    here = cost.machine()
    runs = [
        r for r in json.loads(path.read_text(encoding="utf-8"))["runs"] if r.get("machine") == here
    ]
    seen: set[str] = set()
    errors: dict[str, list[float]] = {"every suite": [], "own suite": []}
    print(f"{'suite':14} {'finished':20} {'measured':>9} {'every suite':>18} {'own suite':>18}")
    for i, run in enumerate(runs):
        if run.get("model_wall_s", 0.0) < cost.MIN_MODEL_WALL_S:
            continue
        prior = cost.Measurements(None, runs[:i])
        wall = run["wall_s"]
        every, own = _estimate(run, prior, None), _estimate(run, prior, run["suite"])
        before = run["suite"] in seen
        if before:
            errors["every suite"].append(every / wall - 1)
            errors["own suite"].append(own / wall - 1)
        print(
            f"{run['suite']:14} {run['finished']:20} {wall:8.1f}s {every:8.1f}s ({every / wall - 1:+4.0%})"
            f" {own:8.1f}s ({own / wall - 1:+4.0%})  {'ran before' if before else 'first run'}"
        )
        seen.add(run["suite"])
    for rule, errs in errors.items():
        if errs:
            worst = max(errs, key=abs)
            print(
                f"{rule}: {len(errs)} runs whose suite ran before: median |error| "
                f"{statistics.median(abs(e) for e in errs):.0%}, worst {worst:+.0%}, "
                f"within ±30 %: {sum(abs(e) <= 0.3 for e in errs)}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
