"""Executors: where tasks run. All run the same :func:`rsd.bench.tasks.execute_task`.

* :class:`InlineExecutor` — in the runner's own process, one task at a time (``--workers 1``).
* :class:`LocalExecutor` — ``N`` worker processes (spawn context), a drive's tasks kept on the
  worker that holds the drive; the default for ``--workers N`` with N > 1.
* :class:`RayExecutor` — Ray tasks, on a local Ray instance (``ray.init(num_cpus=N)``) or a cluster
  (``--address``). The stage cache and the results directory must lie on a filesystem every node
  sees (tasks read and write the cache; only the driver writes the store).

Network exposure: the local pools use pipes only. A *local* Ray instance is started bound to the
loopback interface (:data:`RAY_LOCAL_INIT` and :data:`RAY_LOCAL_ENV`: node IP 127.0.0.1, no
dashboard, no usage reports) and refused if Ray took another address, because Ray's services
have no authentication: whoever reaches their ports can run code. A cluster given with ``--address`` is the user's own: its exposure is decided where it was
started (``ray start``), on a trusted network only.

Executors only move :class:`~rsd.bench.tasks.TaskSpec` (small) in and
:class:`~rsd.bench.tasks.TaskResult` (rows) out; results do not depend on which executor or worker
ran a task, since every seed is derived from the task itself.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import threading
from collections import deque
from collections.abc import Callable
from typing import Any, Protocol, TypeVar

from rsd._registry import Registry
from rsd._validate import RsdError, RsdInputError
from rsd.bench._worker import init_worker
from rsd.bench.dispatch import pick_task, task_affinity, usable_cpus
from rsd.bench.tasks import TaskResult, TaskSpec, execute_task

__all__ = [
    "EXECUTORS",
    "RAY_LOCAL_ENV",
    "RAY_LOCAL_INIT",
    "Executor",
    "InlineExecutor",
    "LocalExecutor",
    "RayExecutor",
    "create_executor",
    "ray_init_kwargs",
]


_T = TypeVar("_T")


class Executor(Protocol):
    """Runs task specs; results come back in completion order."""

    name: str
    workers: int
    threads: int  # torch threads per task (BLAS: one)
    in_flight: int  # tasks the scheduler may hand over before one finishes

    def submit(self, spec: TaskSpec) -> None: ...

    def pending(self) -> int: ...

    def results(self) -> list[TaskResult]:
        """Block until at least one submitted task finished; return the finished ones."""
        ...

    def cancel_waiting(self) -> None:
        """Drop the submitted tasks no worker has started (``--fail-fast`` after a failure)."""
        ...

    def close(self, *, cancel: bool = False) -> None: ...


class InlineExecutor:
    """Runs tasks one by one in this process (no pickling, no worker start-up)."""

    name = "inline"

    def __init__(self, *, threads: int | None = None) -> None:
        self.workers = 1
        self.threads = threads or (os.cpu_count() or 1)
        self.in_flight = 2
        self._queue: deque[TaskSpec] = deque()
        self._blas: Any = None

    def submit(self, spec: TaskSpec) -> None:
        self._queue.append(spec)

    def pending(self) -> int:
        return len(self._queue)

    def results(self) -> list[TaskResult]:
        if not self._queue:
            return []
        if self._blas is None:
            self._blas = _one_blas_thread()
        return [execute_task(self._queue.popleft())]

    def cancel_waiting(self) -> None:
        self._queue.clear()

    def close(self, *, cancel: bool = False) -> None:
        self._queue.clear()
        if self._blas is not None:
            self._blas.restore_original_limits()
            self._blas = None


# Stages call BLAS only on small arrays (a dot product per metric): one BLAS thread is faster,
# and more threads only spin and take CPU from the other workers. Torch (students) and Mitsuba
# have their own thread settings.
_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class _NoLimits:
    def restore_original_limits(self) -> None:
        pass


def _one_blas_thread() -> Any:
    """Limit BLAS to one thread in this process until ``restore_original_limits()`` (needs
    threadpoolctl; without it nothing changes, which is only slower)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return _NoLimits()
    return threadpool_limits(limits=1, user_api="blas")


class LocalExecutor:
    """``N`` worker processes on this machine (spawn context: no inherited state), each its own
    one-process pool, so that a task can go to the worker that already holds its drive.

    A worker keeps what a drive's tasks build in memory for the drive's next tasks (its Mitsuba
    scene and traced LiDAR sweeps: seconds per drive, :mod:`rsd.bench._stage_io`). A shared queue
    would hand a drive's frames to every worker in turn and each would build the drive; here a
    free worker takes, among the tasks the scheduler has handed over (up to :attr:`in_flight`),
    the first of the drive it ran last, else the first of a drive no other worker holds, else the
    first; a task with its own thread count (a student) starts only while the multi-threaded tasks
    running fit the cores (:mod:`rsd.bench.dispatch`). Results do not depend on which worker ran a
    task (every seed comes from the task), only the order they finish in.

    BLAS libraries read their thread counts from the environment when they load, which in a
    spawned worker happens before any initializer could run; so one BLAS thread is set in this
    process's environment (unless the variables are set already), which the workers inherit.
    """

    name = "local"

    def __init__(self, workers: int, *, threads: int = 1) -> None:
        self.workers = workers
        self.threads = threads
        self.in_flight = 8 * workers  # tasks held here, to choose from when a worker frees
        for var in _THREAD_VARS:
            os.environ.setdefault(var, "1")
        context = multiprocessing.get_context("spawn")
        self._pools = [
            cf.ProcessPoolExecutor(
                max_workers=1, mp_context=context, initializer=init_worker, initargs=(os.getpid(),)
            )
            for _ in range(workers)
        ]
        # what each worker is running (its future and task), or None
        self._running: list[tuple[cf.Future[TaskResult], TaskSpec] | None] = [None] * workers
        self.cpus = usable_cpus()
        self._last: list[str | None] = [None] * workers  # the drive each worker ran last
        self._stages: list[set[str]] = [set() for _ in range(workers)]  # stages each worker ran
        self._backlog: list[TaskSpec] = []

    def submit(self, spec: TaskSpec) -> None:
        self._backlog.append(spec)  # started by results(), once the scheduler has handed all over

    def pending(self) -> int:
        return len(self._backlog) + sum(r is not None for r in self._running)

    def _dispatch(self, *, same_drive_only: bool = False) -> None:
        """Give every free worker a task from the backlog that fits beside the running ones
        (:func:`~rsd.bench.dispatch.pick_task`); with ``same_drive_only``, only a task of the
        drive the worker ran last."""
        for w, busy in enumerate(self._running):
            if busy is not None or not self._backlog:
                continue
            others = {d for v, d in enumerate(self._last) if v != w and d is not None}
            running = [r[1] for r in self._running if r is not None]
            i = pick_task(self._backlog, self._last[w], others, running, self.cpus)
            if i is None:  # only multi-threaded tasks wait, and the cores are taken
                continue
            drive = task_affinity(self._backlog[i])
            if same_drive_only and (drive is None or drive != self._last[w]):
                continue
            spec = self._backlog.pop(i)
            self._last[w] = drive or self._last[w]
            self._stages[w].add(spec.task.stage)
            self._running[w] = (self._pools[w].submit(execute_task, spec), spec)

    def results(self) -> list[TaskResult]:
        self._dispatch()
        futures = [r[0] for r in self._running if r is not None]
        if not futures:
            return []
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        out = []
        for w, busy in enumerate(self._running):
            if busy is None or busy[0] not in done:
                continue
            fut = busy[0]
            self._running[w] = None
            try:
                out.append(fut.result())
            except cf.process.BrokenProcessPool as exc:
                raise RsdError(
                    "a worker process died (killed, or out of memory); finished tasks are kept, "
                    "rerun to resume"
                ) from exc
        # A freed worker with more of its drive to do starts at once, before the scheduler writes
        # the results; the others wait for the tasks those results release (the next call). After
        # a failure nothing starts before the scheduler has seen it (--fail-fast stops there).
        if all(r.status == "done" for r in out):
            self._dispatch(same_drive_only=True)
        return out

    def cancel_waiting(self) -> None:
        self._backlog.clear()

    def call_where(self, stages: set[str], fn: Callable[[], _T]) -> _T | None:
        """``fn()`` in the idle worker that ran a task of the most of ``stages`` (what it
        imported for them is loaded there: ``fn`` does not pay for it again); ``None`` when no
        worker ran any. Call between tasks (with none running), e.g. after the last one."""
        ran = [len(stages & done) for done in self._stages]
        w = max(range(self.workers), key=ran.__getitem__)
        if ran[w] == 0 or self._running[w] is not None:
            return None
        return self._pools[w].submit(fn).result()

    def close(self, *, cancel: bool = False) -> None:
        """Stop the workers, all at once: each pool shuts down in its own thread, so their exits
        overlap instead of following each other (a worker skips the interpreter's teardown:
        :mod:`rsd.bench._worker`).
        Without ``cancel``, the running tasks finish and the workers are waited for (a task's CPU
        time counts the children reaped during it, so none may be left to a later task); with it,
        nothing is waited for."""
        self._backlog.clear()
        options = {"wait": not cancel, "cancel_futures": cancel}
        stops = [threading.Thread(target=pool.shutdown, kwargs=options) for pool in self._pools]
        for t in stops:
            t.start()
        for t in stops:
            t.join()
        self._running = [None] * self.workers


#: ``ray.init`` options of a local Ray instance (no ``--address``): node IP 127.0.0.1 (with
#: :data:`RAY_LOCAL_ENV`, every Ray service — GCS, raylet, object manager, workers — listens on
#: loopback only) and no dashboard (an HTTP server).
RAY_LOCAL_INIT: dict[str, Any] = {
    "_node_ip_address": "127.0.0.1",
    "include_dashboard": False,
    "dashboard_host": "127.0.0.1",
    "log_to_driver": False,
}
#: Environment of a local Ray instance, set before Ray is imported. Ray turns a node IP of
#: 127.0.0.1 into the machine's reachable address (and its gRPC servers then listen on every
#: interface) unless "clusters" are disabled, as Ray does by default on macOS and Windows; with
#: them disabled the node IP stays 127.0.0.1 and every service listens on loopback only. Usage
#: statistics (reports over the network) are off.
RAY_LOCAL_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}


def _ray_local_only(ray: Any) -> None:
    """Apply :data:`RAY_LOCAL_ENV` to a Ray imported before this process set it (Ray reads the
    cluster switch at import time)."""
    constants = getattr(getattr(ray, "_private", None), "ray_constants", None)
    if constants is not None and hasattr(constants, "ENABLE_RAY_CLUSTER"):
        constants.ENABLE_RAY_CLUSTER = False


def ray_init_kwargs(
    workers: int, *, address: str | None, runtime_env: dict[str, Any]
) -> dict[str, Any]:
    """The ``ray.init`` keyword arguments: a cluster (``address``) or a loopback-only local instance."""
    if address:
        return {"address": address, "runtime_env": runtime_env, "log_to_driver": False}
    return {"num_cpus": workers, "runtime_env": runtime_env, **RAY_LOCAL_INIT}


class RayExecutor:
    """Ray tasks on a local instance (no ``address``, bound to 127.0.0.1) or a running cluster."""

    name = "ray"

    def __init__(self, workers: int, *, address: str | None = None, threads: int = 1) -> None:
        if not address:
            os.environ.update(RAY_LOCAL_ENV)
        try:
            import ray
        except ImportError:
            raise RsdInputError(
                "--executor ray needs Ray: pip install 'rsd[ray]' (or pip install ray)"
            ) from None
        self._ray = ray
        self.threads = threads
        self._owns = False
        if not ray.is_initialized():
            env = {"env_vars": {v: os.environ.get(v, "1") for v in _THREAD_VARS}}
            if not address:
                _ray_local_only(ray)
            try:
                ray.init(**ray_init_kwargs(workers, address=address, runtime_env=env))
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where_ = f"the Ray cluster at {address}" if address else "a local Ray instance"
                raise RsdError(f"--executor ray: cannot start or reach {where_}: {exc}") from exc
            self._owns = True
            if not address:
                node_ip = ray.util.get_node_ip_address()
                if node_ip not in ("127.0.0.1", "::1"):  # fail closed: never serve on the network
                    ray.shutdown()
                    raise RsdError(
                        f"--executor ray: the local Ray instance took node address {node_ip}, not "
                        "127.0.0.1; refusing to run Ray services reachable from the network"
                    )
        self.workers = workers if not address else int(ray.cluster_resources().get("CPU", workers))
        self.in_flight = 2 * self.workers
        self._remote = ray.remote(num_cpus=1, max_retries=0)(execute_task)
        self._refs: list[Any] = []

    def submit(self, spec: TaskSpec) -> None:
        self._refs.append(self._remote.remote(spec))

    def pending(self) -> int:
        return len(self._refs)

    def results(self) -> list[TaskResult]:
        if not self._refs:
            return []
        done, self._refs = self._ray.wait(self._refs, num_returns=1)
        more, self._refs = self._ray.wait(self._refs, num_returns=len(self._refs), timeout=0)
        out = []
        for ref in [*done, *more]:
            try:
                out.append(self._ray.get(ref))
            except self._ray.exceptions.RayError as exc:
                raise RsdError(
                    f"a Ray worker failed outside the task ({exc}); rerun to resume"
                ) from exc
        return out

    def cancel_waiting(self) -> None:
        pass  # submitted Ray tasks are scheduled by Ray; they finish and are recorded

    def close(self, *, cancel: bool = False) -> None:
        if cancel:
            for ref in self._refs:
                self._ray.cancel(ref, force=True)
        self._refs.clear()
        if self._owns:
            self._ray.shutdown()


def _local(workers: int, *, address: str | None, threads: int) -> Executor:
    if address:
        raise RsdInputError("--address is only meaningful with --executor ray")
    if workers == 1:
        return InlineExecutor()
    return LocalExecutor(workers, threads=threads)


def _ray(workers: int, *, address: str | None, threads: int) -> Executor:
    return RayExecutor(workers, address=address, threads=threads)


#: Executor factories by name: ``factory(workers, address=..., threads=...) -> Executor``.
EXECUTORS: Registry[Any] = Registry("executor")
EXECUTORS.register(
    "local", _local, summary="inline when workers == 1, else a local process pool (default)"
)
EXECUTORS.register("ray", _ray, summary="Ray tasks on a local instance or a cluster (--address)")


def create_executor(
    kind: str = "local", *, workers: int = 1, address: str | None = None
) -> Executor:
    """An executor by name (:data:`EXECUTORS`): ``local`` (inline when ``workers == 1``, else a process pool) or ``ray``.

    Each task may use ``max(1, cpu_count // workers)`` torch threads; BLAS gets one thread.
    """
    factory = EXECUTORS[kind]
    if workers < 1:
        raise RsdInputError(f"workers: expected >= 1, got {workers}")
    threads = max(1, (os.cpu_count() or 1) // workers)
    executor: Executor = factory(workers, address=address, threads=threads)
    return executor
