"""Which handed-over task a free local worker takes (:class:`~rsd.bench.executors.LocalExecutor`).

Two rules, neither of which changes a result (every seed comes from the task; a task computes the
same bytes on any worker):

* **Drive affinity** (:func:`pick_task`): a worker keeps what a drive's tasks build (its Mitsuba
  scene, traced LiDAR sweeps) for the drive's next tasks, so it takes the first task of the drive
  it ran last, else of a drive no other worker holds, else the first; a long resumable task
  (render, student) at the front goes first.
* **Threads within the cores** (:func:`fits_beside`): a task that declares its own thread count
  (``params["threads"]``, a student's suite-fixed torch threads) starts beside the other running
  multi-threaded tasks only while their threads and its own fit the machine's cores; one such task
  always may. Two 4-thread students on 2 cores train one after the other, the other worker going
  on with single-threaded tasks, instead of two at once with 8 threads on 2 cores and twice the
  memory. Single-threaded tasks are never held back by it.
* **At most so many at once** (:attr:`~rsd.bench.tasks.Task.at_once`, from ``[student] at_once``):
  a task whose stage sets a limit starts only while fewer tasks of its stage run. ``standard``'s
  students (one thread each, ``at_once = 1``) train one at a time on one core while the other
  goes on with pseudo-labels: two at once would add a student's memory (+1.3 GiB on the
  stand-in ``bench/suites/mini-standard.toml``) and take the pseudo-labels' core. ``quick``'s small
  students, with no limit, train side by side (one at a time made its cold run ~5 s slower).
  docs/bench.md, Executors, has the measurements.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence

from rsd.bench.tasks import TaskSpec

__all__ = ["fits_beside", "pick_task", "task_affinity", "task_threads", "usable_cpus"]


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def task_affinity(spec: TaskSpec) -> str | None:
    """The drive a task works on (its ``render`` input folder), or None (students, the report)."""
    render = spec.input_dirs.get("render")
    return render if isinstance(render, str) else None


def task_threads(spec: TaskSpec) -> int:
    """The threads a task declares it computes on (``params["threads"]``: a student's torch
    threads, fixed by its suite), 1 for every other task."""
    threads = spec.task.params.get("threads", 1)
    return threads if isinstance(threads, int) and threads > 1 else 1


def fits_beside(spec: TaskSpec, running: Sequence[TaskSpec], cpus: int) -> bool:
    """Whether ``spec`` may start while ``running`` run, on ``cpus`` cores: not while
    ``spec.task.at_once`` tasks of its stage run; then a single-threaded task always, a
    multi-threaded one when no other is running, or when their threads and its own are at most
    ``cpus``."""
    limit = spec.task.at_once
    if limit is not None and sum(t.task.stage == spec.task.stage for t in running) >= limit:
        return False
    threads = task_threads(spec)
    if threads == 1:
        return True
    busy = sum(t for t in map(task_threads, running) if t > 1)
    return busy == 0 or busy + threads <= cpus


def pick_task(
    backlog: list[TaskSpec],
    last: str | None,
    others: set[str],
    running: Iterable[TaskSpec] = (),
    cpus: int | None = None,
) -> int | None:
    """Index in ``backlog`` of the task a free worker takes, among those that fit beside
    ``running`` on ``cpus`` cores (:func:`fits_beside`; ``cpus=None``: every task fits): a long
    resumable task (render, student) that comes first among them; else the first of the drive
    ``last`` the worker ran last; else the first of a drive not in ``others`` (held by other
    workers); else the first. None when no task fits."""
    running = list(running)
    allowed = [i for i, s in enumerate(backlog) if cpus is None or fits_beside(s, running, cpus)]
    if not allowed:
        return None
    first = allowed[0]
    if backlog[first].task.resumable:
        return first
    drives = {i: task_affinity(backlog[i]) for i in allowed}
    if last is not None:
        mine = next((i for i in allowed if drives[i] == last), None)
        if mine is not None:
            return mine
    return next((i for i in allowed if drives[i] not in others), first)
