"""The scheduler: runs what is left of a task graph through an executor and records every result.

:func:`run_tasks` is the whole of it. Tasks are taken in a dependency-respecting order
(:func:`order_tasks`), long resumable ones (renders, students) first among the ready ones; what a
run must execute is :func:`tasks_left`. A task whose cache entry is valid is not sent to the
executor: its stored rows are re-read. The main process alone writes the store, one transaction
per task (:meth:`~rsd.results.writer.ResultsStore.write_task`). A failed task's dependants are
recorded as not run ("upstream failed") and the rest of the graph goes on, unless ``fail_fast``.
"""

from __future__ import annotations

import heapq
import time
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rsd._validate import RsdError, RsdInputError
from rsd.bench._bars import Bars
from rsd.bench.cache import StageCache
from rsd.bench.executors import Executor
from rsd.bench.tasks import STAGES, Task, TaskResult, TaskSpec, input_dirs
from rsd.results.writer import ResultsStore, utc_now

__all__ = [
    "RunSummary",
    "StageSummary",
    "TaskFailedError",
    "order_tasks",
    "relative_to",
    "run_tasks",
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
            lines.append(
                f"  ... and {len(self.failures) - 10} more ('rsd bench status' lists them)"
            )
        if self.report_dir is not None:
            lines.append(f"  report: {self.report_dir / 'report.md'} (and report.html)")
        return "\n".join(lines)


def order_tasks(tasks: Sequence[Task]) -> list[Task]:
    """Tasks in a dependency-respecting order, stable with respect to the given order.

    Raises
    ------
    RsdInputError
        Duplicate keys, a dependency on an unknown task, or a cycle.
    """
    by_key = {t.key: t for t in tasks}
    if len(by_key) != len(tasks):
        dupes = len(tasks) - len(by_key)
        raise RsdInputError(f"task graph: {dupes} duplicate task key(s)")
    for t in tasks:
        for d in t.deps():
            if d not in by_key:
                raise RsdInputError(f"task graph: {t.label} needs unknown task {d}")
    out: list[Task] = []
    state: dict[str, int] = {}  # 1: being visited, 2: placed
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


def _run_order(tasks: Sequence[Task]) -> list[Task]:
    """Graph order with long, resumable tasks (renders, students) first among the ready ones: a
    student then trains on one worker while the others evaluate, instead of starting last."""
    ordered = order_tasks(tasks)
    return order_tasks(
        [t for t in ordered if t.resumable] + [t for t in ordered if not t.resumable]
    )


class _Schedule:
    """The state of one :func:`run_tasks` call: what is ready, what waits on what, what is done."""

    def __init__(
        self, tasks: Sequence[Task], todo: set[str], *, store: ResultsStore, cache: StageCache,
        results_dir: Path, run_id: str, summary: RunSummary, bars: Bars,
    ) -> None:  # fmt: skip
        self.ordered = list(tasks)
        self.index = {t.key: i for i, t in enumerate(self.ordered)}
        self.by_key = {t.key: t for t in self.ordered}
        self.stage_of = {t.key: t.stage for t in self.ordered}
        self.store, self.cache, self.results_dir, self.run_id = store, cache, results_dir, run_id
        self.summary, self.bars = summary, bars
        self.dependants: dict[str, list[str]] = defaultdict(list)
        self.waiting: dict[str, int] = {}
        for t in self.ordered:
            if t.key in todo:
                deps = {d for d in t.deps() if d in todo}
                self.waiting[t.key] = len(deps)
                for d in deps:
                    self.dependants[d].append(t.key)
        self.ready = [self.index[k] for k, n in self.waiting.items() if n == 0]
        heapq.heapify(self.ready)
        self.finished: set[str] = set()

    def pop_ready(self) -> Task:
        """The next ready task in run order."""
        return self.ordered[heapq.heappop(self.ready)]

    def spec(self, task: Task, threads: int) -> TaskSpec:
        """What an executor needs to run ``task``."""
        return TaskSpec(
            task=task, cache_root=str(self.cache.root), results_dir=str(self.results_dir),
            input_dirs=input_dirs(task, self.cache, self.stage_of), threads=threads,
        )  # fmt: skip

    def from_cache(self, task: Task) -> bool:
        """Record ``task`` from its valid cache entry, if it has one; True when it did."""
        if not (task.cached and self.cache.verify(task.stage, task.key)):
            return False
        start = time.perf_counter()
        rows = self.cache.rows(task.stage, task.key)
        self.record(
            task,
            TaskResult(task.key, "done", rows, None, time.perf_counter() - start, "cache", False),
            cached=True,
        )
        return True

    def record(self, task: Task, result: TaskResult, *, cached: bool) -> None:
        """Write one finished task to the store; release its dependants, or block them."""
        now = time.perf_counter()
        st = self.summary.stages[task.stage]
        st.first = now - result.wall_s if st.first is None else min(st.first, now - result.wall_s)
        st.last = now
        st.task_s += result.wall_s
        st.cpu_s += result.cpu_s
        rows = _localize(result.rows, self.cache.entry(task.stage, task.key), self.results_dir)
        row = {
            "key": task.key, "stage": task.stage, "label": task.label, "status": result.status,
            "error": result.error, "wall_s": result.wall_s, "cpu_s": result.cpu_s, "worker": result.worker,
            "run_id": self.run_id, "finished_at": utc_now(),
        }  # fmt: skip
        self.store.write_task(row, rows if result.status == "done" else None)
        self.finished.add(task.key)
        if result.status == "done":
            if cached or not result.computed:
                st.cached += 1
            else:
                st.computed += 1
            self._release(task.key)
        else:
            st.failed += 1
            self.summary.failures.append((task.stage, task.label, result.error or ""))
            self._block(task, result.error or "")
        self.bars.advance(task.stage, 0.0 if cached or not result.computed else result.wall_s)

    def _release(self, key: str) -> None:
        """A task is done: its dependants with nothing else to wait for become ready."""
        for child in self.dependants[key]:
            self.waiting[child] -= 1
            if self.waiting[child] == 0:
                heapq.heappush(self.ready, self.index[child])

    def _block(self, task: Task, error: str) -> None:
        """Record every not-yet-run dependant of a failed task as not run."""
        stack = list(self.dependants[task.key])
        rows = []
        while stack:
            key = stack.pop()
            if key in self.finished:
                continue
            self.finished.add(key)
            child = self.by_key[key]
            self.summary.stages[child.stage].blocked += 1
            self.bars.advance(child.stage)
            rows.append(
                {
                    "key": key, "stage": child.stage, "label": child.label, "status": "failed",
                    "error": f"not run: upstream {task.stage} task failed: {task.label}: {error}",
                    "wall_s": 0.0, "worker": None, "run_id": self.run_id, "finished_at": utc_now(),
                }
            )  # fmt: skip
            stack.extend(self.dependants[key])
        self.store.write_blocked(rows)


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

    The caller holds the results directory's :class:`~rsd.results.writer.RunLock`. At most
    ``executor.in_flight`` tasks are handed to the executor at once.

    Raises
    ------
    TaskFailedError
        With ``fail_fast``, after the first failure (finished tasks are kept).
    """
    results_dir = Path(results_dir)
    summary = summary or RunSummary(run_id, results_dir)
    ordered = _run_order(tasks)
    for t in ordered:
        summary.stages.setdefault(t.stage, StageSummary()).total += 1
    todo = tasks_left(ordered, store, cache)
    for t in ordered:
        if t.key not in todo:
            summary.stages[t.stage].earlier += 1
    bars = bars or Bars.disabled()
    bars.open(
        {s: (v.total, v.earlier) for s, v in summary.stages.items()},
        workers=getattr(executor, "workers", 1),
    )
    schedule = _Schedule(
        ordered,
        todo,
        store=store,
        cache=cache,
        results_dir=results_dir,
        run_id=run_id,
        summary=summary,
        bars=bars,
    )
    max_in_flight = max(2, executor.in_flight)
    stopping = False
    try:
        while (schedule.ready or executor.pending()) and not (stopping and not executor.pending()):
            while schedule.ready and not stopping and executor.pending() < max_in_flight:
                task = schedule.pop_ready()
                if not schedule.from_cache(task):
                    executor.submit(schedule.spec(task, executor.threads))
            if not executor.pending():
                continue
            for result in executor.results():
                schedule.record(schedule.by_key[result.key], result, cached=False)
                if result.status == "failed" and fail_fast and not stopping:
                    stopping = True
                    executor.cancel_waiting()  # finish what runs; start nothing more
        if stopping:
            stage, label, error = summary.failures[0]
            raise TaskFailedError(f"--fail-fast: {stage} task {label} failed: {error}")
    finally:
        bars.close()
    return summary


#: Row columns holding a path relative to the task's cache entry (see StageContext.artifact_path).
_ENTRY_PATHS = {"artifacts": "path", "students": "run_dir"}


def _localize(
    rows: Mapping[str, list[dict[str, Any]]], entry: Path, results_dir: Path
) -> dict[str, list[dict[str, Any]]]:
    """Rows with entry-relative paths turned into paths relative to the results directory."""
    out = dict(rows)
    for table, column in _ENTRY_PATHS.items():
        if table in out:
            out[table] = [
                {**r, column: relative_to(entry / r[column], results_dir)} if r.get(column) else r
                for r in out[table]
            ]
    return out


def relative_to(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it (the store stays valid if RESULTS moves)."""
    try:
        return path.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return str(path.resolve())
