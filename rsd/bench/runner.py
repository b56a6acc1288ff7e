"""The staged runner: a suite's task graph through an executor into the results store.

Stages run render → sensors → teachers → pseudo_labels → evaluation → student → report; each task
is a pure function of its inputs, cached by content (:mod:`rsd.bench.cache`). On start the runner
locks the results directory, drops rows of tasks the suite no longer has, and works out what is
left: tasks without a ``done`` row in the store, plus any upstream task whose cached outputs are
missing or corrupt while something still needs them. Tasks whose cache entry is valid are not
recomputed: their stored rows are written again. Everything else goes to the executor in graph
order; the main process alone writes the store, one transaction per task.

A failed task is recorded with its error; the tasks that need it are recorded as not run
(``failed``, "upstream failed"), and the rest of the suite goes on — unless ``fail_fast``.
"""

from __future__ import annotations

import heapq
import math
import os
import platform
import shlex
import subprocess
import sys
import time
import uuid
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rsd._validate import RsdError, RsdInputError
from rsd.bench._bars import Bars
from rsd.bench.cache import StageCache
from rsd.bench.executors import Executor, create_executor
from rsd.bench.store import ResultsStore, RunLock, utc_now
from rsd.bench.suite import Suite
from rsd.bench.tasks import STAGES, Task, TaskResult, TaskSpec, _error_summary, input_dirs, task_key

__all__ = [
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


class TaskFailedError(RsdError):
    """A task failed and the run was asked to stop at the first failure (``--fail-fast``)."""


@dataclass
class StageSummary:
    """Counts and times of one stage in one run."""

    total: int = 0
    earlier: int = 0  # done in an earlier run, outputs still valid
    cached: int = 0  # rows re-read from a valid cache entry
    computed: int = 0
    failed: int = 0
    blocked: int = 0  # not run because an upstream task failed
    task_s: float = 0.0  # sum of task wall times
    cpu_s: float = 0.0  # sum of task CPU times
    first: float | None = None
    last: float | None = None

    @property
    def span_s(self) -> float:
        """Wall time from the stage's first task start to its last task end in this run."""
        return 0.0 if self.first is None or self.last is None else self.last - self.first


@dataclass
class RunSummary:
    """What one run did, per stage, and where its outputs are."""

    run_id: str
    results_dir: Path
    stages: dict[str, StageSummary] = field(default_factory=dict)
    wall_s: float = 0.0
    status: str = "running"
    failures: list[tuple[str, str, str]] = field(default_factory=list)  # (stage, label, error)
    report_dir: Path | None = None
    pruned: int = 0
    notes: list[str] = field(default_factory=list)  # the plan's notes (e.g. KITTI frames skipped)

    @property
    def n_failed(self) -> int:
        return sum(s.failed + s.blocked for s in self.stages.values())

    def format(self) -> str:
        """A human-readable table of the run."""
        lines = [
            f"rsd bench: run {self.run_id} {self.status} in {self.wall_s:.1f} s "
            f"(results: {self.results_dir})",
            f"  {'stage':<14}{'tasks':>7}{'earlier':>9}{'cached':>8}{'ran':>7}{'failed':>8}"
            f"{'blocked':>9}{'wall s':>9}{'task s':>9}{'cpu s':>9}",
        ]
        order = {name: i for i, name in enumerate(STAGES)}
        for name, s in sorted(self.stages.items(), key=lambda kv: order.get(kv[0], len(order))):
            lines.append(
                f"  {name:<14}{s.total:>7}{s.earlier:>9}{s.cached:>8}{s.computed:>7}{s.failed:>8}"
                f"{s.blocked:>9}{s.span_s:>9.1f}{s.task_s:>9.1f}{s.cpu_s:>9.1f}"
            )
        lines += [f"  note: {n}" for n in self.notes]
        if self.pruned:
            lines.append(f"  pruned {self.pruned} task(s) of an earlier suite configuration")
        for stage, label, error in self.failures[:10]:
            lines.append(f"  FAILED {stage} {label}: {error}")
        if len(self.failures) > 10:
            lines.append(f"  ... and {len(self.failures) - 10} more ('rsd bench status' lists them)")
        if self.report_dir is not None:
            lines.append(f"  report: {self.report_dir / 'report.md'} (and report.html)")
        return "\n".join(lines)


def _git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        commit = out.stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", ":/rsd", ":/bench", ":/scenes"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        ).stdout.strip()
        return (commit + ("+dirty" if dirty else "")) if commit else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def collect_env(executor: Executor | None = None) -> dict[str, Any]:
    """Environment facts recorded with every run: commit, versions, variant, device, threads."""
    from rsd.commands.info import collect

    env: dict[str, Any] = dict(collect())
    env.update(
        commit=_git_commit(),
        host=platform.node(),
        cpu_count=os.cpu_count(),
        python_executable=sys.executable,
    )
    if executor is not None:
        env.update(executor=executor.name, workers=executor.workers, threads_per_task=executor.threads)
    return env


def _order(tasks: Sequence[Task]) -> list[Task]:
    """Tasks in a dependency-respecting order, stable with respect to the given order."""
    by_key = {t.key: t for t in tasks}
    if len(by_key) != len(tasks):
        dupes = len(tasks) - len(by_key)
        raise RsdInputError(f"task graph: {dupes} duplicate task key(s)")
    for t in tasks:
        for d in t.deps():
            if d not in by_key:
                raise RsdInputError(f"task graph: {t.label} needs unknown task {d}")
    out: list[Task] = []
    state: dict[str, int] = {}
    for root in tasks:
        stack: list[tuple[Task, int]] = [(root, 0)]
        while stack:
            task, i = stack.pop()
            if i == 0:
                if state.get(task.key) == 2:
                    continue
                if state.get(task.key) == 1:
                    raise RsdInputError(f"task graph: cycle through {task.label}")
                state[task.key] = 1
            deps = task.deps()
            if i < len(deps):
                stack.append((task, i + 1))
                dep = by_key[deps[i]]
                if state.get(dep.key) != 2:
                    stack.append((dep, 0))
            else:
                state[task.key] = 2
                out.append(task)
    return out


def tasks_left(tasks: Sequence[Task], store: ResultsStore, cache: StageCache) -> set[str]:
    """Keys of the tasks a run must execute: not ``done`` in the store, or needed but invalid."""
    status = store.task_status()
    by_key = {t.key: t for t in tasks}
    todo = {t.key for t in tasks if status.get(t.key) != "done"}
    stack = list(todo)
    checked: dict[str, bool] = {}
    while stack:
        key = stack.pop()
        for dep in by_key[key].deps():
            if dep in todo:
                continue
            d = by_key[dep]
            if dep not in checked:
                checked[dep] = not d.cached or cache.verify(d.stage, dep)
            if not checked[dep]:
                todo.add(dep)
                stack.append(dep)
    return todo


def run_tasks(
    tasks: Sequence[Task],
    *,
    results_dir: str | Path,
    store: ResultsStore,
    cache: StageCache,
    executor: Executor,
    run_id: str,
    fail_fast: bool = False,
    bars: Bars | None = None,
    summary: RunSummary | None = None,
) -> RunSummary:
    """Execute what is left of ``tasks`` and write every result to ``store``.

    The caller holds the results directory's :class:`~rsd.bench.store.RunLock`.

    Raises
    ------
    TaskFailedError
        With ``fail_fast``, after the first failure (finished tasks are kept).
    """
    results_dir = Path(results_dir)
    summary = summary or RunSummary(run_id, results_dir)
    # Long, resumable tasks (renders, students) first among the ready ones: a student then trains
    # on one worker while the others evaluate, instead of starting after everything else.
    ordered = _order(tasks)
    ordered = [t for t in ordered if t.resumable] + [t for t in ordered if not t.resumable]
    ordered = _order(ordered)
    index = {t.key: i for i, t in enumerate(ordered)}
    by_key = {t.key: t for t in ordered}
    stage_of = {t.key: t.stage for t in ordered}
    for t in ordered:
        summary.stages.setdefault(t.stage, StageSummary()).total += 1
    todo = tasks_left(ordered, store, cache)
    for t in ordered:
        if t.key not in todo:
            summary.stages[t.stage].earlier += 1
    bars = bars or Bars.disabled()
    bars.open({s: (v.total, v.earlier) for s, v in summary.stages.items()}, workers=getattr(executor, "workers", 1))

    dependants: dict[str, list[str]] = defaultdict(list)
    waiting: dict[str, int] = {}
    for t in ordered:
        if t.key not in todo:
            continue
        deps = [d for d in t.deps() if d in todo]
        waiting[t.key] = len(set(deps))
        for d in set(deps):
            dependants[d].append(t.key)
    ready = [index[k] for k, n in waiting.items() if n == 0]
    heapq.heapify(ready)
    finished: set[str] = set()
    max_in_flight = max(2, 2 * executor.workers)
    stopping = False

    def record(task: Task, result: TaskResult, *, cached: bool) -> None:
        now = time.perf_counter()
        st = summary.stages[task.stage]
        st.first = now - result.wall_s if st.first is None else min(st.first, now - result.wall_s)
        st.last = now
        st.task_s += result.wall_s
        st.cpu_s += result.cpu_s
        rows = _localize(result.rows, cache.entry(task.stage, task.key), results_dir)
        store.write_task(
            {
                "key": task.key,
                "stage": task.stage,
                "label": task.label,
                "status": result.status,
                "error": result.error,
                "wall_s": result.wall_s,
                "cpu_s": result.cpu_s,
                "worker": result.worker,
                "run_id": run_id,
                "finished_at": utc_now(),
            },
            rows if result.status == "done" else None,
        )
        finished.add(task.key)
        if result.status == "done":
            if cached or not result.computed:
                st.cached += 1
            else:
                st.computed += 1
            for child in dependants[task.key]:
                waiting[child] -= 1
                if waiting[child] == 0:
                    heapq.heappush(ready, index[child])
        else:
            st.failed += 1
            summary.failures.append((task.stage, task.label, result.error or ""))
            _block(task, result.error or "")
        bars.advance(task.stage, 0.0 if cached or not result.computed else result.wall_s)

    def _block(task: Task, error: str) -> None:
        """Record every not-yet-run dependant of a failed task as not run."""
        stack = list(dependants[task.key])
        rows = []
        while stack:
            key = stack.pop()
            if key in finished:
                continue
            finished.add(key)
            child = by_key[key]
            summary.stages[child.stage].blocked += 1
            bars.advance(child.stage)
            rows.append(
                {
                    "key": key, "stage": child.stage, "label": child.label, "status": "failed",
                    "error": f"not run: upstream {task.stage} task failed: {task.label}: {error}",
                    "wall_s": 0.0, "worker": None, "run_id": run_id, "finished_at": utc_now(),
                }
            )  # fmt: skip
            stack.extend(dependants[key])
        store.write_blocked(rows)

    try:
        while (ready or executor.pending()) and not (stopping and not executor.pending()):
            while ready and not stopping and executor.pending() < max_in_flight:
                task = ordered[heapq.heappop(ready)]
                if task.cached and cache.verify(task.stage, task.key):
                    start = time.perf_counter()
                    rows = cache.rows(task.stage, task.key)
                    res = TaskResult(task.key, "done", rows, None, time.perf_counter() - start, "cache", False)
                    record(task, res, cached=True)
                    continue
                executor.submit(
                    TaskSpec(
                        task=task,
                        cache_root=str(cache.root),
                        results_dir=str(results_dir),
                        input_dirs=input_dirs(task, cache, stage_of),
                        threads=executor.threads,
                    )
                )
            if not executor.pending():
                continue
            for result in executor.results():
                record(by_key[result.key], result, cached=False)
                if result.status == "failed" and fail_fast:
                    stopping = True
        if stopping:
            stage, label, error = summary.failures[0]
            raise TaskFailedError(f"--fail-fast: {stage} task {label} failed: {error}")
    finally:
        bars.close()
    return summary


def run_report(
    build: Callable[[Path, Path], Any],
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
    cpu = time.process_time()
    error = None
    try:
        build(results_dir, out_dir)
    except Exception as exc:
        error = _error_summary(exc)
    wall = time.perf_counter() - start
    cpu_s = time.process_time() - cpu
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
    summary: RunSummary, store: ResultsStore, results_dir: Path, out_dir: Path, suite_hash: str,
    *, bars: Bars | None = None,
) -> None:
    """Build the report as the run's last stage and account for it in ``summary``."""
    st = summary.stages.setdefault("report", StageSummary(total=1))
    t0 = time.perf_counter()
    if bars is not None:
        bars.report("start")
    res = run_report(
        _build_report, store=store, results_dir=results_dir, out_dir=out_dir,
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


def _build_report(results_dir: Path, out_dir: Path) -> Any:
    from rsd.report import build_report

    return build_report(results_dir, out_dir)


def report_key(suite_hash: str, out_dir: Path) -> str:
    """The ``report`` task's key: one per suite configuration and output folder."""
    from rsd.bench.plan import STAGE_VERSIONS

    return task_key("report", STAGE_VERSIONS["report"], {"out": str(out_dir)}, {"suite": suite_hash})


#: Row columns holding a path relative to the task's cache entry (see StageContext.artifact_path).
_ENTRY_PATHS = {"artifacts": "path", "students": "run_dir"}


def _localize(rows: Mapping[str, list[dict[str, Any]]], entry: Path, results_dir: Path) -> dict[str, list[dict[str, Any]]]:
    """Rows with entry-relative paths turned into paths relative to the results directory."""
    out = dict(rows)
    for table, column in _ENTRY_PATHS.items():
        if table in out:
            out[table] = [
                {**r, column: _relative(entry / r[column], results_dir)} if r.get(column) else r
                for r in out[table]
            ]
    return out


def _relative(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it (the store stays valid if RESULTS moves)."""
    try:
        return path.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return str(path.resolve())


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
    report: bool = True,
    wait: bool = False,
    command: str | None = None,
    bars: Bars | None = None,
    kitti_root: str | Path | None = None,
    replace: bool = False,
) -> RunSummary:
    """Run (or resume) a suite into ``results_dir`` and build its report.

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
    report : bool
        Build the report at the end.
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
        store.sync_frames(plan.frame_rows(lambda stage, key: _relative(cache.entry(stage, key), results_dir)))
        exe = create_executor(executor, workers=workers, address=address)
        run_id = new_run_id()
        summary = RunSummary(run_id, results_dir, pruned=pruned, notes=list(plan.notes))
        env = collect_env(exe)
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
            exe.close(cancel=status == "interrupted")
            summary.status = status
            summary.wall_s = time.perf_counter() - started
            # Closed before the report is built, so the report shows this run's status and times.
            store.finish_run(run_id, status=status, stage_walls=stage_walls(summary))
            if report and status != "interrupted":
                _report_stage(summary, store, results_dir, out_dir, suite.content_hash, bars=shown)
                summary.wall_s = time.perf_counter() - started
                store.finish_run(run_id, status=summary.status, stage_walls=stage_walls(summary))
    from rsd.bench.cost import record_run

    record_run(plan, summary, cache, workers=workers)  # the per-stage rates of `rsd bench list --count`
    return summary


class ResultsOwnedError(RsdInputError):
    """The results directory holds results of another suite (or configuration) a run would delete."""


def check_owner(store: ResultsStore, suite: Suite, keep_keys: Sequence[str], *, replace: bool) -> None:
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
                    raise RsdInputError(f"{src}: student.params.{key}: expected a finite number, got {value}")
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


@dataclass
class StageStatus:
    """Done / failed / left counts of one stage of a suite in a results directory."""

    total: int = 0
    done: int = 0
    failed: int = 0

    @property
    def left(self) -> int:
        return self.total - self.done


def suite_status(results_dir: str | Path) -> tuple[dict[str, Any], dict[str, StageStatus], list[tuple[str, str, str]]]:
    """What is done and left in a results directory, per stage, for its latest run's suite.

    Returns ``(last run, {stage: StageStatus}, failed tasks as (stage, label, error))``.
    """
    from rsd.bench.plan import build_plan
    from rsd.bench.suite import suite_from_dict

    with ResultsStore(results_dir, readonly=True) as store:
        run = store.last_run()
        if run is None:
            raise RsdInputError(f"{results_dir}: the results store has no run yet")
        suite = suite_from_dict(run["config"], source=f"{results_dir} (stored config)")
        kitti = run["env"].get("kitti_root")
        plan = build_plan(suite, kitti_root=kitti if kitti and Path(kitti).is_dir() else None)
        status = store.task_status()
        failed = store.failed_tasks()
    out: dict[str, StageStatus] = {}
    for t in plan.tasks:
        st = out.setdefault(t.stage, StageStatus())
        st.total += 1
        st.done += status.get(t.key) == "done"
        st.failed += status.get(t.key) == "failed"
    with ResultsStore(results_dir, readonly=True) as store:
        reports = store.query("SELECT status FROM tasks WHERE stage = 'report'")
    out["report"] = StageStatus(total=1, done=int(("done",) in reports), failed=int(("failed",) in reports))
    return run, out, failed
