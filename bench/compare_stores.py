"""Compare the result rows of two results stores: the "same results" check of a refactor.

    python bench/compare_stores.py runs/quick-before runs/quick-after

Reads both ``results.sqlite`` files with plain SQLite (so stores of different schema versions
compare) and, per table of ``frames``, ``calibrations``, ``metrics``, ``students`` and
``artifacts``, compares the rows on the columns both stores have, leaving out what differs between
two runs of the same suite by design: task keys, run ids, times and cache paths
(:data:`VOLATILE`). Columns only one store has are listed. Exit status 0 when every table holds
the same rows, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
from pathlib import Path
from typing import Any

TABLES = ("frames", "calibrations", "metrics", "students", "artifacts")
#: Columns that differ between two runs of one suite by design (keys, ids, times, cache paths).
VOLATILE = frozenset(
    {"task_key", "key", "run_id", "finished_at", "wall_s", "cpu_s", "calib_ms", "train_s", "worker", "run_dir", "path"}
)


def _rows(db: Path, table: str, columns: list[str]) -> list[tuple[Any, ...]]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        rows = con.execute(f"SELECT {', '.join(columns)} FROM {table}").fetchall()
    finally:
        con.close()
    return sorted(rows, key=lambda r: tuple((v is None, str(type(v)), v) for v in r))


def _columns(db: Path, table: str) -> list[str]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return [r[1] for r in con.execute(f"PRAGMA table_info({table})")]
    finally:
        con.close()


def compare(a: Path, b: Path) -> list[str]:
    """One line per table; a line starting with ``DIFFER`` where the rows are not the same."""
    lines = []
    for table in TABLES:
        ca, cb = _columns(a, table), _columns(b, table)
        common = [c for c in ca if c in cb and c not in VOLATILE]
        only = sorted(set(ca) ^ set(cb))
        ra, rb = _rows(a, table, common), _rows(b, table, common)
        verdict = "same" if ra == rb else "DIFFER"
        note = f"; columns in one store only: {', '.join(only)}" if only else ""
        lines.append(f"{verdict:<7}{table:<14}{len(ra):>7} vs {len(rb):>7} rows on {len(common)} columns{note}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("before", type=Path, help="results directory (or its results.sqlite)")
    parser.add_argument("after", type=Path, help="results directory (or its results.sqlite)")
    args = parser.parse_args(argv)
    dbs = [p / "results.sqlite" if p.is_dir() else p for p in (args.before, args.after)]
    for db in dbs:
        if not db.is_file():
            parser.error(f"{db}: no results store")
    lines = compare(*dbs)
    print("\n".join(lines))
    return 1 if any(line.startswith("DIFFER") for line in lines) else 0


if __name__ == "__main__":
    sys.exit(main())
