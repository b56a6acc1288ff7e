"""``rsd bench run|list|status``: run benchmark suites, list them, show what a run has left."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path
from typing import Any

from rsd.commands._common import add_command, add_out

__all__ = ["describe_suite_file", "register"]

#: rsd.bench.suite.SUITES_DIR, without importing rsd.bench (``rsd bench list`` stays fast).
_SUITES_DIR = Path(__file__).resolve().parents[1] / "data" / "suites"


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "bench",
        help="run benchmark suites (render → sensors → teachers → labels → eval → student → report)",
        description=(
            "Benchmark suites (a shipped name: rsd/data/suites/<name>.toml, or a path): 'run' renders or reuses the suite's "
            "drives, emulates LiDAR and teachers, builds pseudo-labels with every method, "
            "evaluates them, trains students, records everything in RESULTS/results.sqlite and "
            "builds the report. A killed run resumes where it stopped. See docs/bench.md."
        ),
        example="rsd bench run quick --workers 2",
    )
    sub = p.add_subparsers(dest="bench_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: _usage(p))

    run = add_command(
        sub,
        "run",
        help="run (or resume) a suite and build its report",
        description=(
            "Run a suite into a results directory (--out, default runs/<suite>), resuming what an "
            "earlier or killed run finished, then build the report in OUT/report. Failed tasks "
            "are recorded and the suite goes on, unless --fail-fast. Exit status 0 when every "
            "task succeeded, 1 when some failed."
        ),
        example="rsd bench run quick --workers 2 --out runs/quick",
    )
    run.add_argument(
        "suite", metavar="SUITE", help="suite name (rsd/data/suites/<name>.toml) or path to a .toml"
    )
    add_out(
        run,
        help="results directory (default: runs/<suite>); the report goes to OUT/report",
        aliases=("--results",),
    )
    run.add_argument(
        "--cache",
        type=Path,
        metavar="DIR",
        help="stage cache, e.g. shared by several results directories (default: RESULTS/cache; "
        "env RSD_CACHE)",
    )
    run.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="parallel tasks (default: the number of CPUs; 1 runs in this process)",
    )
    run.add_argument(
        "--executor",
        default="local",
        metavar="NAME",
        help="a registered executor (rsd.bench.EXECUTORS): local process pool (default) or ray",
    )
    run.add_argument(
        "--address",
        metavar="ADDR",
        help="Ray cluster address (default: a local Ray instance on 127.0.0.1 only); "
        "Ray has no authentication: use a cluster on a trusted network only",
    )
    run.add_argument("--fail-fast", action="store_true", help="stop at the first failed task")
    run.add_argument(
        "--wait",
        action="store_true",
        help="wait for another runner on the same results directory instead of failing",
    )
    # another report folder than OUT/report (hidden: 'rsd report RESULTS --out DIR' does the same)
    run.add_argument("--report-out", type=Path, metavar="OUT", help=argparse.SUPPRESS)
    run.add_argument("--no-report", action="store_true", help="do not build the report")
    run.add_argument(
        "--replace",
        action="store_true",
        help="allow deleting results in RESULTS of another suite, or of tasks an earlier "
        "configuration of this suite had (refused without it)",
    )
    run.add_argument(
        "--kitti",
        type=Path,
        metavar="PATH",
        help="KITTI root: also calibrate and evaluate the suite's [kitti] part on real "
        "KITTI frames (default: $RSD_KITTI_ROOT; see docs/kitti.md)",
    )
    run.set_defaults(func=_run)

    ls = add_command(
        sub,
        "list",
        help="list the suites with their size (tasks and estimated cost with --count)",
        description="List the suites in bench/ with frames, resolution and description, read from their "
        "TOML files; --count also validates and plans each suite to give its task count and a rough "
        "cost estimate (seconds for a large suite).",
        example="rsd bench list --count",
    )
    ls.add_argument(
        "--count", action="store_true", help="plan every suite: task counts and estimated cost"
    )
    ls.set_defaults(func=_list)

    gc = add_command(
        sub,
        "gc",
        help="remove stage-cache entries that no results store refers to",
        description=(
            "Delete the entries of a stage cache (CACHE/<stage>/<key>/) whose key is in none of the "
            "given results stores' tasks: outputs of tasks a suite no longer has, or of stores since "
            "deleted. Give every results directory that shares the cache. Unfinished builds "
            "(<key>.partial) are kept so a killed run still resumes. Refused while a runner holds a store."
        ),
        example="rsd bench gc runs/quick --dry-run",
    )
    gc.add_argument(
        "results",
        type=Path,
        nargs="+",
        metavar="RESULTS",
        help="results directories using the cache",
    )
    gc.add_argument(
        "--cache",
        type=Path,
        metavar="DIR",
        help="the stage cache (default: RESULTS/cache of the first)",
    )
    gc.add_argument(
        "--dry-run", action="store_true", help="list what would be removed, remove nothing"
    )
    gc.set_defaults(func=_gc)

    st = add_command(
        sub,
        "status",
        help="show what a results directory has done and left, per stage",
        description="Per stage: tasks done, failed and left for the suite of the latest run in RESULTS.",
        example="rsd bench status runs/quick",
    )
    st.add_argument("results", type=Path, metavar="RESULTS", help="results directory")
    st.add_argument(
        "--errors", type=int, default=10, metavar="N", help="failed tasks to list (default 10)"
    )
    st.set_defaults(func=_status)


def _run(args: argparse.Namespace) -> int:
    from rsd.bench.runner import TaskFailedError, run_suite
    from rsd.bench.suite import load_suite
    from rsd.datasets.kitti import find_kitti_root
    from rsd.report import build_report

    suite = load_suite(args.suite)
    kitti = find_kitti_root(args.kitti)
    if kitti is not None and suite.kitti is None and args.kitti is None:
        kitti = None  # RSD_KITTI_ROOT is set for other commands; this suite has no [kitti] part
    results = args.out or Path("runs") / suite.name
    cache = args.cache or (Path(os.environ["RSD_CACHE"]) if os.environ.get("RSD_CACHE") else None)
    report_out = args.report_out or results / "report"
    workers = args.workers or (os.cpu_count() or 1)
    print(
        f"rsd bench: suite {suite.name} ({suite.source}) -> {results}"
        + (f" (KITTI: {kitti})" if kitti is not None else ""),
        file=sys.stderr,
    )
    try:
        summary = run_suite(
            suite, results, cache_dir=cache, workers=workers, executor=args.executor,
            address=args.address, fail_fast=args.fail_fast, report_out=report_out,
            report=None if args.no_report else build_report, wait=args.wait, kitti_root=kitti, replace=args.replace,
        )  # fmt: skip
    except TaskFailedError as exc:
        print(f"rsd bench run: {exc}", file=sys.stderr)
        print(
            f"  finished tasks are kept; 'rsd bench status {results}' shows the rest",
            file=sys.stderr,
        )
        return 1
    print(summary.format())
    return 0 if summary.status == "done" else 1


def describe_suite_file(path: Path) -> dict[str, Any]:
    """Name, frame count, resolution and description of a suite, read from its TOML without
    validating or planning it (what ``rsd bench list`` prints)."""
    import tomllib

    from rsd._validate import RsdInputError

    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        head, render = data.get("suite", {}), data.get("render", {})
        frames = sum(
            len(d.get("seeds", [])) * int(d.get("frames", 0)) for d in data.get("drives", [])
        )
        return {"name": head.get("name", path.stem), "frames": frames,
                "res": f"{render.get('width', '?')}x{render.get('height', '?')}",
                "description": head.get("description", "")}  # fmt: skip
    except (OSError, tomllib.TOMLDecodeError, TypeError, ValueError, AttributeError) as exc:
        raise RsdInputError(f"{path}: not a readable suite file: {exc}") from exc


def _list(args: argparse.Namespace) -> int:
    if not args.count:  # the TOML files only: rsd.bench (the runner, stages, plan) is not imported
        print(f"{'suite':<15}{'frames':>7}{'res':>11}  description")
        for path in sorted(_SUITES_DIR.glob("*.toml")):
            name = path.stem
            d = describe_suite_file(path)
            print(f"{name:<15}{d['frames']:>7}{d['res']:>11}  {d['description']}")
        print("\n'rsd bench list --count' plans each suite: tasks and estimated cost.")
        return 0

    from rsd.bench.cost import (
        QUIET_OTHER_CPUS,
        estimate_cost,
        fmt_bytes,
        is_quiet,
        load_measurements,
        suite_shape,
    )

    measurements = load_measurements()
    print(
        f"{'suite':<15}{'frames':>7}{'res':>11}{'tasks':>8}  {'est. wall (2 cores, cold)':<27}{'disk/frame':>11}  description"
    )
    measured: set[str] = set()
    for path in sorted(_SUITES_DIR.glob("*.toml")):
        d = describe_suite_file(path)
        shape = suite_shape(path, measurements)  # planned once per suite file and stage versions
        cost = estimate_cost(shape, workers=2, measurements=measurements)
        measured |= set(cost.measured)
        print(f"{path.stem:<15}{d['frames']:>7}{d['res']:>11}{shape.n_tasks:>8}  "
              f"{cost.describe():<27}{fmt_bytes(cost.disk_per_frame):>11}  {d['description']}")  # fmt: skip
    with contextlib.suppress(OSError):
        measurements.save()
    where = measurements.path or "disabled (RSD_BENCH_COSTS=0)"
    if measurements.runs:
        last = measurements.runs[-1]
        quiet = sum(map(is_quiet, measurements.runs))
        print(f"\nEstimates calibrated from {len(measurements.runs)} measured run(s) on this machine "
              f"(last: {last['suite']}, {last['finished']}; {where}).\n"
              f"Quiet runs (other processes used <= {QUIET_OTHER_CPUS} cores meanwhile), preferred: {quiet}.\n"
              f"Measured stages: {', '.join(sorted(measured)) or '-'}; others from the constants of "
              "rsd/bench/cost.py.")  # fmt: skip
    else:
        print(
            f"\nNo measured run on this machine ({where}): estimates from the documented constants of "
            "rsd/bench/cost.py (docs/bench.md); every completed 'rsd bench run' calibrates them."
        )
    return 0


def _status(args: argparse.Namespace) -> int:
    from rsd.bench.runner import suite_status

    run, stages, failed = suite_status(args.results)
    print(f"suite {run['suite']} (hash {run['suite_hash']}); latest run {run['run_id']}: {run['status']}, "
          f"started {run['started_at']}, finished {run['finished_at'] or '-'}")  # fmt: skip
    print(f"  {'stage':<14}{'tasks':>7}{'done':>7}{'failed':>8}{'left':>7}")
    for name, s in stages.items():
        print(f"  {name:<14}{s.total:>7}{s.done:>7}{s.failed:>8}{s.left:>7}")
    for stage, label, error in failed[: args.errors]:
        print(f"  FAILED {stage} {label}: {error}")
    if len(failed) > args.errors:
        print(f"  ... and {len(failed) - args.errors} more failed tasks")
    from rsd.results.lock import RunLock

    left = sum(s.left for s in stages.values())
    holder = RunLock(args.results).held_by_other()
    if holder is not None:
        print(f"a runner is working on it now ({holder}); {left} task(s) left")
    else:
        print("complete" if left == 0 else f"{left} task(s) left: rerun 'rsd bench run' to resume")
    return 0


def referenced_keys(results: Path) -> set[str]:
    """The task keys a results store records (read-only)."""
    import sqlite3

    from rsd._validate import RsdInputError
    from rsd.results.names import STORE_NAME

    db = results / STORE_NAME
    if not db.is_file():
        raise RsdInputError(f"{results}: no results store ({STORE_NAME}) here")
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return {row[0] for row in con.execute("SELECT key FROM tasks")}
    finally:
        con.close()


def _gc(args: argparse.Namespace) -> int:
    import shutil

    from rsd._validate import RsdInputError
    from rsd.results.lock import RunLock

    for results in args.results:
        holder = RunLock(results).held_by_other()
        if holder is not None:
            raise RsdInputError(
                f"{results}: a runner is working on it ({holder}); run gc when it is done"
            )
    keep: set[str] = set().union(*(referenced_keys(r) for r in args.results))
    cache = args.cache or args.results[0] / "cache"
    if not cache.is_dir():
        print(f"rsd bench gc: no cache at {cache}; nothing to do")
        return 0
    removed, freed = 0, 0
    for stage_dir in sorted(p for p in cache.iterdir() if p.is_dir()):
        for entry in sorted(stage_dir.iterdir()):
            if (
                not entry.is_dir()
                or entry.name.startswith(".")
                or "." in entry.name
                or entry.name in keep
            ):
                continue  # locks, temporary and .partial builds, and entries in use
            size = sum(f.stat().st_size for f in entry.rglob("*") if f.is_file())
            removed, freed = removed + 1, freed + size
            if args.dry_run:
                print(f"would remove {entry} ({size / 1e6:.1f} MB)")
            else:
                shutil.rmtree(entry)
                lock = stage_dir / ".locks" / entry.name
                lock.unlink(missing_ok=True)
    verb = "would remove" if args.dry_run else "removed"
    print(
        f"rsd bench gc: {verb} {removed} cache entr{'y' if removed == 1 else 'ies'} ({freed / 1e6:.1f} MB) "
        f"from {cache}; {len(keep)} task(s) referenced by {len(args.results)} store(s)"
    )
    return 0


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2
