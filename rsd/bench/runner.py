"""The staged runner: a suite's task graph through an executor into the results store.

Stages run render → sensors → teachers → pseudo_labels → evaluation → student (→ report); each task
is a pure function of its inputs, cached by content (:mod:`rsd.bench.cache`). On start the runner
locks the results directory, drops rows of tasks the suite no longer has, and hands the task graph
to the scheduler (:mod:`rsd.bench.scheduler`), which works out what is left and runs it; the main
process alone writes the store (:mod:`rsd.results.writer`), one transaction per task.

A failed task is recorded with its error; the tasks that need it are recorded as not run
(``failed``, "upstream failed"), and the rest of the suite goes on — unless ``fail_fast``.

The runner does not build the report (rsd.bench does not import rsd.report): a caller that wants
one passes its builder as ``run_suite(report=...)`` (``rsd bench run`` passes
:func:`rsd.report.build_report`), and the runner records it as the run's ``report`` task.

What a run left is read back by :mod:`rsd.bench.status` (:func:`suite_status`, re-exported here).
"""

from __future__ import annotations

import math
import os
import platform
import shlex
import sys
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from rsd._validate import RsdInputError
from rsd.bench._bars import Bars
from rsd.bench.cache import StageCache
from rsd.bench.executors import create_executor
from rsd.bench.run_env import NOT_COLLECTED, PENDING, collect_env, facts_later
from rsd.bench.scheduler import (
    RunSummary,
    StageSummary,
    TaskFailedError,
    relative_to,
    run_tasks,
    tasks_left,
)
from rsd.bench.status import StageStatus, suite_status
from rsd.bench.suite import Suite
from rsd.bench.tasks import STAGES, TaskResult, _error_summary, cpu_seconds, task_key
from rsd.results.lock import RunLock
from rsd.results.writer import ResultsStore, utc_now

__all__ = [
    "ReportBuilder",
    "ResultsOwnedError",
    "RunSummary",
    "StageStatus",
    "StageSummary",
    "TaskFailedError",
    "check_owner",
    "check_suite_limits",
    "collect_env",
    "new_run_id",
    "run_report",
    "run_suite",
    "run_tasks",
    "suite_status",
    "tasks_left",
]

#: Builds a report: ``build(results_dir, out_dir)`` (e.g. :func:`rsd.report.build_report`).
ReportBuilder = Callable[[Path, Path], Any]


def run_report(
    build: ReportBuilder,
    *,
    store: ResultsStore,
    results_dir: Path,
    out_dir: Path,
    suite_hash: str,
    run_id: str,
) -> TaskResult:
    """Build the report (in this process) and record it as the suite's ``report`` task."""
    key = report_key(suite_hash, out_dir)
    start = time.perf_counter()
    cpu = cpu_seconds()
    error = None
    try:
        build(results_dir, out_dir)
    except Exception as exc:
        error = _error_summary(exc)
    wall = time.perf_counter() - start
    cpu_s = cpu_seconds() - cpu
    status = "failed" if error else "done"
    worker = f"{platform.node()}:{os.getpid()}"
    store.write_task(
        {
            "key": key, "stage": "report", "label": f"report -> {out_dir}", "status": status,
            "error": error, "wall_s": wall, "cpu_s": cpu_s, "worker": worker, "run_id": run_id,
            "finished_at": utc_now(),
        }
    )  # fmt: skip
    return TaskResult(key, status, {}, error, wall, worker, True, cpu_s)


def _report_stage(
    build: ReportBuilder,
    summary: RunSummary,
    store: ResultsStore,
    results_dir: Path,
    out_dir: Path,
    suite_hash: str,
    *,
    bars: Bars | None = None,
) -> None:
    """Build the report as the run's last stage and account for it in ``summary``."""
    st = summary.stages.setdefault("report", StageSummary(total=1))
    t0 = time.perf_counter()
    if bars is not None:
        bars.report("start")
    res = run_report(
        build, store=store, results_dir=results_dir, out_dir=out_dir,
        suite_hash=suite_hash, run_id=summary.run_id,
    )  # fmt: skip
    st.first, st.last, st.task_s, st.cpu_s = t0, time.perf_counter(), res.wall_s, res.cpu_s
    if bars is not None:
        bars.report("end", st.last - t0)
    if res.status == "done":
        st.computed = 1
        summary.report_dir = out_dir
    else:
        st.failed = 1
        summary.failures.append(("report", str(out_dir), res.error or ""))
        summary.status = "failed"


def report_key(suite_hash: str, out_dir: Path) -> str:
    """The ``report`` task's key: one per suite configuration and output folder."""
    from rsd.bench.plan import STAGE_VERSIONS

    return task_key(
        "report", STAGE_VERSIONS["report"], {"out": str(out_dir)}, {"suite": suite_hash}
    )


def new_run_id() -> str:
    """A sortable, unique run id: UTC time plus a random suffix."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + uuid.uuid4().hex[:6]


def command_line(argv: Sequence[str] | None = None) -> str:
    """The command line of this process, shell-quoted."""
    return shlex.join(["rsd", *(sys.argv[1:] if argv is None else argv)])


def stage_walls(summary: RunSummary) -> Mapping[str, tuple[int, float, float, float]]:
    """``{stage: (tasks run or re-read, span wall s, summed task s, summed cpu s)}``."""
    out = {}
    for name in STAGES:
        s = summary.stages.get(name)
        if s is not None:
            out[name] = (s.cached + s.computed + s.failed, s.span_s, s.task_s, s.cpu_s)
    return out


def run_suite(
    suite: Suite,
    results_dir: str | Path,
    *,
    cache_dir: str | Path | None = None,
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    fail_fast: bool = False,
    report_out: str | Path | None = None,
    report: ReportBuilder | None = None,
    wait: bool = False,
    command: str | None = None,
    bars: Bars | None = None,
    kitti_root: str | Path | None = None,
    replace: bool = False,
) -> RunSummary:
    """Run (or resume) a suite into ``results_dir``, and build its report when given a builder.

    Parameters
    ----------
    suite : Suite
    results_dir : path
        Holds ``results.sqlite``, the stage cache (``cache/``, unless ``cache_dir``) and the lock.
    cache_dir : path, optional
        A stage cache shared between results directories (e.g. renders reused by several suites).
    workers : int
        Parallel tasks (``1``: in this process).
    executor : {"local", "ray"}
    address : str, optional
        Ray cluster address (``ray``); without it a local Ray instance with ``workers`` CPUs.
    fail_fast : bool
        Stop at the first failed task (:class:`TaskFailedError`).
    report_out : path, optional
        Report folder (default ``results_dir/report``).
    report : callable, optional
        ``report(results_dir, report_out)`` builds the report as the run's last stage (recorded
        as its ``report`` task); ``rsd bench run`` passes :func:`rsd.report.build_report`.
        Without it no report is built.
    wait : bool
        Wait for another runner holding ``results_dir`` instead of failing.
    command : str, optional
        Command line recorded with the run.
    kitti_root : path, optional
        KITTI root: also run the suite's ``[kitti]`` part (:mod:`rsd.bench.kitti`).
    replace : bool
        Allow deleting the results of another suite, or of tasks an earlier configuration of this
        suite had and this one has not (see :func:`check_owner`); without it such a run is refused.

    Raises
    ------
    ResultsOwnedError
        ``results_dir`` holds results this run would delete, and ``replace`` is False.
    RunLockedError
        Another runner holds ``results_dir`` (and ``wait`` is False).
    TaskFailedError
        ``fail_fast`` and a task failed.
    """
    from rsd.bench.plan import build_plan

    results_dir = Path(results_dir)
    started = time.perf_counter()
    from rsd.bench.cost import cpu_snapshot, record_run

    cpu_at_start = cpu_snapshot()  # what other processes use meanwhile is recorded with the costs
    check_executor_args(executor, workers=workers, address=address)  # before anything is created
    check_suite_limits(suite)  # before the planner allocates per-frame tasks
    plan = build_plan(suite, kitti_root=kitti_root)
    out_dir = Path(report_out) if report_out is not None else results_dir / "report"
    with RunLock(results_dir, wait=wait), ResultsStore(results_dir) as store:
        cache = StageCache(Path(cache_dir) if cache_dir is not None else results_dir / "cache")
        cache.clean_stale()
        keep = [t.key for t in plan.tasks] + [report_key(suite.content_hash, out_dir)]
        check_owner(store, suite, keep, replace=replace)
        pruned = store.prune(keep)
        store.sync_frames(
            plan.frame_rows(lambda stage, key: relative_to(cache.entry(stage, key), results_dir))
        )
        exe = create_executor(executor, workers=workers, address=address)
        run_id = new_run_id()
        summary = RunSummary(run_id, results_dir, pruned=pruned, notes=list(plan.notes))
        left = tasks_left(plan.tasks, store, cache)
        computes = bool(left)
        env = collect_env(exe, full=False, placeholder=PENDING if computes else NOT_COLLECTED)
        later = facts_later(exe, {t.stage for t in plan.tasks if t.key in left})
        if plan.kitti is not None:
            env["kitti_root"] = str(plan.kitti.root)
        store.start_run(
            run_id=run_id, suite=suite.name, suite_hash=suite.content_hash,
            command=command or command_line(), config=suite.to_dict(), env=env,
        )  # fmt: skip
        status = "interrupted"
        shown = bars or Bars()
        try:
            run_tasks(
                plan.tasks, results_dir=results_dir, store=store, cache=cache, executor=exe,
                run_id=run_id, fail_fast=fail_fast, bars=shown, summary=summary,
            )  # fmt: skip
            status = "failed" if summary.n_failed else "done"
        except TaskFailedError:
            status = "failed"
            raise
        finally:
            # Asked before the workers stop (a worker may give them); an interrupted run does
            # not wait for them, and a Ctrl-C while they come still stops the workers.
            try:
                facts = later() if later is not None and status != "interrupted" else None
            finally:
                exe.close(cancel=status == "interrupted")
            summary.status = status
            summary.wall_s = time.perf_counter() - started
            # Closed before the report is built, so the report shows this run's status and times
            # (and its environment).
            store.finish_run(run_id, status=status, stage_walls=stage_walls(summary), env=facts)
            if report is not None and status != "interrupted":
                _report_stage(
                    report, summary, store, results_dir, out_dir, suite.content_hash, bars=shown
                )
                summary.wall_s = time.perf_counter() - started
                store.finish_run(run_id, status=summary.status, stage_walls=stage_walls(summary))
    # the per-stage rates of `rsd bench list --count`
    record_run(plan, summary, cache, workers=workers, since=cpu_at_start)
    return summary


class ResultsOwnedError(RsdInputError):
    """The results directory holds results of another suite (or configuration) a run would delete."""


def check_owner(
    store: ResultsStore, suite: Suite, keep_keys: Sequence[str], *, replace: bool
) -> None:
    """Refuse a run that would delete results of another suite or suite configuration.

    A results directory belongs to one suite configuration. Results of tasks not in
    ``keep_keys`` would be pruned by the run (they would mix into the report otherwise); unless
    ``replace``, that is refused with :class:`ResultsOwnedError` and nothing is changed. Stored
    ``report`` tasks do not count (a report is rebuilt from the rows).
    """
    if replace:
        return
    last = store.last_run()
    stale = {s: n for s, n in store.stale_tasks(keep_keys).items() if s != "report"}
    n = sum(stale.values())
    if n and last is not None and last["suite"] != suite.name:
        raise ResultsOwnedError(
            f"{store.root}: results directory holds suite {last['suite']!r}, not {suite.name!r}; "
            f"running {suite.name!r} into it would delete {n} task(s) of results. Use another "
            "--results directory, or --replace to delete them"
        )
    if n:
        what = ", ".join(f"{c} {s}" for s, c in sorted(stale.items()))
        was = f" (hash {last['suite_hash']}, now {suite.content_hash})" if last is not None else ""
        raise ResultsOwnedError(
            f"{store.root}: {n} task(s) of an earlier configuration of suite {suite.name!r}{was} "
            f"are not in this one ({what}); running it would delete their results. Use another "
            "--results directory, or --replace to delete them"
        )


def check_suite_limits(suite: Suite) -> None:
    """Refuse a suite above the named limits (:mod:`rsd._limits`) before planning it.

    Checked: the frames of all drives (frames × seeds), the KITTI frame caps, and the student's
    ``epochs`` and ``batch_size`` parameters. Raise a limit deliberately with ``RSD_MAX_<NAME>``.
    """
    from rsd._limits import check_limit

    src = suite.source or suite.name
    total = sum(d.frames * len(d.seeds) for d in suite.drives)
    check_limit("frames", total, option=f"{src}: drives (frames x seeds, all drives)")
    if suite.kitti is not None:
        for key in ("frames", "train_frames"):
            value = getattr(suite.kitti, key)
            if value is not None:
                check_limit("frames", int(value), option=f"{src}: kitti.{key}")
    if suite.student is not None:
        for key, name in (("epochs", "epochs"), ("batch_size", "batch_size")):
            value = suite.student.params.get(key)
            if isinstance(value, int | float) and not isinstance(value, bool):
                if not math.isfinite(value):
                    raise RsdInputError(
                        f"{src}: student.params.{key}: expected a finite number, got {value}"
                    )
                check_limit(name, math.ceil(value), option=f"{src}: student.params.{key}")


def check_executor_args(executor: str, *, workers: int, address: str | None) -> None:
    """Validate the executor options before a run creates anything (store, lock, cache)."""
    from rsd._validate import check_choice
    from rsd.bench.executors import EXECUTORS

    check_choice(executor, EXECUTORS, name="executor")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise RsdInputError(f"workers: expected an integer >= 1, got {workers!r}")
    if address and executor != "ray":
        raise RsdInputError("--address is only meaningful with --executor ray")
