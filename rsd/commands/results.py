"""``rsd results export``: the tables of a results store as CSV or Parquet files."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rsd.commands._common import add_command, add_out

__all__ = ["register"]


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "results",
        help="export a results store's tables (CSV, Parquet) for your own analysis",
        description="Work with a results directory written by 'rsd bench run'.",
        example="rsd results export runs/quick --format csv --out runs/quick/export",
    )
    sub = p.add_subparsers(dest="results_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: _usage(p))
    ex = add_command(
        sub,
        "export",
        help="write each table to OUT/<table>.csv or .parquet",
        description=(
            "Write the tables of RESULTS/results.sqlite (runs, tasks, frames, calibrations, metrics, "
            "students, stage_timings, artifacts, meta) to OUT/<table>.<format>. Parquet needs "
            "pyarrow. The store itself is SQLite and can be queried directly, e.g. "
            'sqlite3 RESULTS/results.sqlite "SELECT method, AVG(value) FROM metrics WHERE '
            "metric='abs_rel' AND region='all' AND gt='exact' GROUP BY method\"."
        ),
        example="rsd results export runs/quick --format parquet --out /tmp/quick --table metrics",
    )
    ex.add_argument("results", type=Path, metavar="RESULTS", help="results directory")
    ex.add_argument(
        "--format", choices=["csv", "parquet"], default="csv", help="file format (default csv)"
    )
    add_out(ex, required=True, help="output folder")
    ex.add_argument(
        "--table", action="append", metavar="NAME", help="export only this table (repeatable)"
    )
    ex.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    from rsd.results.writer import ResultsStore

    with ResultsStore(args.results, readonly=True) as store:
        files = store.export(args.out, format=args.format, tables=args.table)
    for path in files:
        print(path)
    return 0


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2
