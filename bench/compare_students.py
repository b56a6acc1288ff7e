"""Paired comparison of the students of several results stores (a script, not a test).

For runs of one suite that differ only in a student setting (precision, seed), prints for each
store the student on each label source's mean AbsRel against exact depth (no outliers, region
``all``) and the Table-3 difference (the student on ``--treated`` labels − the one on
``--control`` labels), then for each pair of stores each label source's paired per-frame
difference: mean [95 % paired bootstrap interval] (``rsd.metrics.stats.paired_bootstrap``, as the
report's verdicts). ``--json`` writes the same numbers::

    .venv/bin/python bench/compare_students.py fp32=/tmp/pc_fp32 bf16=/tmp/pc_bf16 \\
        --json bench/results/student_precision.json
"""

from __future__ import annotations

import argparse
import itertools
import sqlite3
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from rsd.io import write_json_atomic  # noqa: E402
from rsd.metrics.stats import paired_bootstrap  # noqa: E402

QUERY = (
    "SELECT method, frame_id, value FROM metrics WHERE subject = 'student' AND gt = ? "
    "AND region = 'all' AND metric = ? AND outlier_model = 'none' AND outlier_rate = 0 "
    "ORDER BY method, frame_id"
)


def student_values(store: Path, *, gt: str, metric: str) -> dict[str, dict[str, float]]:
    """``{label source: {frame_id: value}}`` of the students of one results directory."""
    path = store / "results.sqlite"
    if not path.is_file():
        raise SystemExit(f"{path}: no results store (expected a `rsd bench run` results folder)")
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as conn:
        rows = conn.execute(QUERY, (gt, metric)).fetchall()
    out: dict[str, dict[str, float]] = {}
    for method, frame, value in rows:
        if value is not None:
            out.setdefault(method, {})[frame] = float(value)
    if not out:
        raise SystemExit(f"{path}: no student {metric} rows against {gt} without outliers")
    return out


def _paired(a: dict[str, float], b: dict[str, float]) -> dict[str, Any]:
    frames = sorted(set(a) & set(b))
    d = paired_bootstrap([a[f] for f in frames], [b[f] for f in frames])
    return {"mean": d.mean, "low": d.lo, "high": d.hi, "n": d.n}


def _fmt(d: dict[str, Any]) -> str:
    return f"{d['mean']:+.4f} [{d['low']:+.4f}, {d['high']:+.4f}] (n={d['n']})"


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("stores", nargs="+", help="NAME=RESULTS_DIR, two or more")
    parser.add_argument("--gt", default="exact", help="ground truth (default exact)")
    parser.add_argument("--metric", default="abs_rel", help="metric (default abs_rel)")
    parser.add_argument("--control", default="baseline", help="Table 3's control label source")
    parser.add_argument("--treated", default="masked_ransac", help="Table 3's treated source")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args()
    named = []
    for item in args.stores:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            parser.error(f"{item!r}: expected NAME=RESULTS_DIR")
        named.append((name, Path(folder)))
    if len(named) < 2:
        parser.error("give two or more stores")
    values = {
        name: student_values(folder, gt=args.gt, metric=args.metric) for name, folder in named
    }
    result: dict[str, Any] = {"gt": args.gt, "metric": args.metric, "stores": {}, "pairs": {}}
    for name, folder in named:
        v = values[name]
        entry: dict[str, Any] = {
            "folder": str(folder),
            "means": {m: float(np.mean(list(f.values()))) for m, f in v.items()},
        }
        if args.control in v and args.treated in v:
            entry["table3"] = _paired(v[args.treated], v[args.control])
        result["stores"][name] = entry
        means = ", ".join(f"{m} {x:.4f}" for m, x in entry["means"].items())
        t3 = (
            f"; {args.treated} − {args.control}: {_fmt(entry['table3'])}"
            if "table3" in entry
            else ""
        )
        print(f"{name}: {args.metric} {means}{t3}")
    for (a, _), (b, _) in itertools.combinations(named, 2):
        pair = {
            m: _paired(values[a][m], values[b][m]) for m in sorted(set(values[a]) & set(values[b]))
        }
        result["pairs"][f"{a} - {b}"] = pair
        for m, d in pair.items():
            print(f"{a} − {b}, student on {m}: {_fmt(d)}")
    if args.json is not None:
        print(f"wrote {write_json_atomic(args.json, result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
