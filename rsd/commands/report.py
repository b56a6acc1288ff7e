"""``rsd report``: build the comparison report of a results directory (Markdown + HTML + figures)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rsd.commands._common import add_command, add_out


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "report",
        help="build the comparison report (report.md, report.html, report.tex, figures/, tables/) of a results directory",
        description=(
            "Read a results store (RESULTS/results.sqlite, written by 'rsd bench run') and write "
            "report.md (+ details.md), a self-contained report.html, on request report.tex, "
            "figures/*.png|jpg|svg and tables/*.csv|tex. The report reads the store only; it "
            "never recomputes a metric. The first screen is the reproduction verdict and three "
            "findings with paired intervals. Sections: pseudo-label quality, student "
            "quality, the paper's published KITTI rows, outlier stress, qualitative panels, "
            "breakdown by class and distance band, real KITTI, run facts, and with --against a "
            "comparison of two runs."
        ),
        example="rsd report runs/quick --out reports/quick --format md,html,latex",
    )
    p.add_argument(
        "results", metavar="RESULTS", type=Path, help="results directory (or its results.sqlite)"
    )
    add_out(p, help="output folder (default: RESULTS/report)")
    p.add_argument(
        "--against",
        type=Path,
        default=None,
        metavar="OTHER",
        help="another results directory to compare with",
    )
    p.add_argument(
        "--format",
        dest="formats",
        default="md,html",
        help="comma-separated documents to write: md (report.md + details.md), html "
        "(report.html), latex (report.tex); default md,html. Every table is also "
        "written as tables/<id>.csv and tables/<id>.tex (booktabs)",
    )
    p.add_argument(
        "--metrics",
        default=None,
        metavar="LIST",
        help="comma-separated metric columns (default: d1,d2,d3,abs_rel,rmse,rmse_log; "
        "also sq_rel, log10, silog)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rsd.report import build_report

    results: Path = args.results
    out: Path = (
        args.out
        if args.out is not None
        else (results if results.is_dir() else results.parent) / "report"
    )
    metrics = (
        None if args.metrics is None else [m.strip() for m in args.metrics.split(",") if m.strip()]
    )
    folder = build_report(results, out, against=args.against, metrics=metrics, formats=args.formats)
    written = [
        name
        for name in ("report.md", "details.md", "report.html", "report.tex")
        if (folder / name).is_file()
    ]
    print(f"report: {folder}: {', '.join(written)}, figures/, tables/ (CSV + LaTeX)")
    return 0
