"""Compare the rows of two results stores (e.g. the unfused runner's and the fused one's on ``quick``).

Matches ``calibrations``, ``metrics``, ``students`` and ``frames`` rows by their primary key and
compares every other column except the ones that record when, where or how long (``calib_ms``,
``train_s``, ``task_key``, paths). Numbers are equal when ``|a - b| <= atol + rtol·|b|`` (default
exact); NULLs must match. Prints, per table, the rows only in one store, the rows that differ (and
the largest difference per column), and exits 1 when anything differs.

Usage::

    python bench/compare_stores.py OLD_RESULTS NEW_RESULTS [--rtol 0] [--atol 0] [--tables calibrations,metrics]

``OLD_RESULTS``/``NEW_RESULTS`` are results directories (holding ``results.sqlite``) or the files.
To compare against the previous runner, run it from a worktree of the previous commit::

    git worktree add /tmp/rsd-old <previous commit>
    (cd /tmp/rsd-old && PYTHONPATH=$PWD python -m rsd.cli bench run quick --out /tmp/q_old)
    PYTHONPATH=$PWD python -m rsd.cli bench run quick --out /tmp/q_new
    python bench/compare_stores.py /tmp/q_old /tmp/q_new
"""

from __future__ import annotations

import argparse
import json
import math
import sqlite3
import sys
from pathlib import Path
from typing import Any

#: Columns that say when/where/how long, not what.
IGNORED = {
    "calib_ms",
    "train_s",
    "task_key",
    "key",
    "run_id",
    "finished_at",
    "worker",
    "path",
    "run_dir",
    "wall_s",
    "cpu_s",
}


def _store(path: str) -> Path:
    p = Path(path)
    return p / "results.sqlite" if p.is_dir() else p


def _rows(
    conn: sqlite3.Connection, table: str
) -> tuple[list[str], dict[tuple[Any, ...], tuple[Any, ...]]]:
    info = list(conn.execute(f"PRAGMA table_info({table})"))
    cols = [r[1] for r in info]
    # The table's primary key, as the store declares it (schema.sql), in key order.
    key = tuple(r[1] for r in sorted((r for r in info if r[5]), key=lambda r: r[5]))
    values = [c for c in cols if c not in key and c not in IGNORED]
    out = {}
    for row in conn.execute(f"SELECT {', '.join(key + tuple(values))} FROM {table}"):
        out[tuple(row[: len(key)])] = tuple(row[len(key) :])
    return values, out


def _close(a: Any, b: Any, rtol: float, atol: float) -> tuple[bool, float]:
    if a is None or b is None:
        return a is None and b is None, 0.0
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if math.isnan(a) and math.isnan(b):
            return True, 0.0
        diff = abs(a - b)
        return diff <= atol + rtol * abs(b), diff
    return a == b, 0.0


def compare(
    old: Path, new: Path, *, tables: list[str], rtol: float = 0.0, atol: float = 0.0
) -> dict[str, Any]:
    """Per table: rows compared, only-old, only-new, differing rows and the largest difference per column."""
    report: dict[str, Any] = {}
    with (
        sqlite3.connect(f"file:{old}?mode=ro", uri=True) as a,
        sqlite3.connect(f"file:{new}?mode=ro", uri=True) as b,
    ):
        for table in tables:
            cols_a, rows_a = _rows(a, table)
            cols_b, rows_b = _rows(b, table)
            cols = [c for c in cols_a if c in cols_b]
            ia, ib = [cols_a.index(c) for c in cols], [cols_b.index(c) for c in cols]
            differ, worst = 0, {c: 0.0 for c in cols}
            examples = []
            for key in rows_a.keys() & rows_b.keys():
                ra, rb = rows_a[key], rows_b[key]
                bad = False
                for c, ja, jb in zip(cols, ia, ib):
                    ok, diff = _close(ra[ja], rb[jb], rtol, atol)
                    worst[c] = max(worst[c], diff)
                    if not ok:
                        bad = True
                        if len(examples) < 5:
                            examples.append(
                                {"key": list(key), "column": c, "old": ra[ja], "new": rb[jb]}
                            )
                differ += bad
            report[table] = {
                "compared": len(rows_a.keys() & rows_b.keys()), "only_old": len(rows_a.keys() - rows_b.keys()),
                "only_new": len(rows_b.keys() - rows_a.keys()), "differ": differ,
                "max_abs_diff": {c: v for c, v in worst.items() if v}, "examples": examples,
                "columns_only_old": sorted(set(cols_a) - set(cols_b)),
                "columns_only_new": sorted(set(cols_b) - set(cols_a)),
            }  # fmt: skip
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rtol", type=float, default=0.0)
    ap.add_argument("--atol", type=float, default=0.0)
    ap.add_argument("--tables", default="calibrations,metrics,students,frames")
    ap.add_argument("--json", type=Path, help="also write the comparison as JSON")
    args = ap.parse_args(argv)
    report = compare(
        _store(args.old),
        _store(args.new),
        tables=args.tables.split(","),
        rtol=args.rtol,
        atol=args.atol,
    )
    same = True
    for table, r in report.items():
        flag = "same" if not (r["only_old"] or r["only_new"] or r["differ"]) else "DIFFERENT"
        same &= flag == "same"
        print(f"{table:<13} {flag:<9} compared {r['compared']}, only old {r['only_old']}, only new {r['only_new']}, "
              f"differ {r['differ']}" + (f"; max |diff| {r['max_abs_diff']}" if r["max_abs_diff"] else ""))  # fmt: skip
        for e in r["examples"]:
            print(f"    {e}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1, default=str), encoding="utf-8")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
