"""Tasks: the nodes of a suite's graph, what workers receive, and what they send back.

A :class:`Task` names a stage function by import path (``"rsd.bench.stages:run_sensors"``) and
carries only small, JSON-able parameters and the keys of the tasks it reads; workers get a
:class:`TaskSpec` (the task plus where the cache is) and return a :class:`TaskResult` holding the
rows to store. Outputs travel through the stage cache on disk, never through the executor, so a
task spec is a few hundred bytes whatever the resolution.

All randomness of a stage comes from :func:`derive_seed` over the task's identity (suite seed,
frame, setting), never from worker identity, order or time: any executor with any number of
workers computes the same bytes.
"""

from __future__ import annotations

import errno
import hashlib
import importlib
import json
import os
import socket
import sys
import time
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from rsd._alloc import tune_allocator
from rsd.bench.cache import StageCache
from rsd.results.names import STAGES  # the stage order of the results store

try:
    import resource
except ImportError:  # Windows: no getrusage
    resource = None  # type: ignore[assignment]

__all__ = [
    "STAGES",
    "StageContext",
    "StageFunction",
    "Task",
    "TaskResult",
    "TaskSpec",
    "cpu_seconds",
    "derive_seed",
    "execute_task",
    "input_dirs",
    "task_key",
]

Rows = dict[str, list[dict[str, Any]]]


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def task_key(stage: str, version: str, params: Mapping[str, Any], inputs: Mapping[str, Any]) -> str:
    """Content hash (hex, 24 chars) of a stage, its code version, parameters and input keys."""
    blob = _canonical({"stage": stage, "version": version, "params": params, "inputs": inputs})
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def derive_seed(*parts: Any) -> int:
    """A 31-bit seed from a task's identity (e.g. suite seed, stage, frame id, setting)."""
    digest = hashlib.sha256(_canonical(list(parts)).encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


@dataclass(frozen=True)
class Task:
    """One node of the task graph.

    Attributes
    ----------
    key : str
        Content hash of the task (:func:`task_key`); the cache folder and ``tasks.key``.
    stage : str
        One of :data:`STAGES`.
    label : str
        Human-readable, e.g. ``'urban/s0/f000003 masked_ransac depth uniform 0.2'``.
    fn : str
        The stage function, ``"module:function"``; called as ``fn(ctx) -> rows``.
    params : dict
        JSON-able parameters of the function.
    inputs : dict
        Input name -> key of an upstream task, or a list of keys.
    resumable : bool
        Build in a persistent ``.partial`` folder that survives a kill (long stages).
    cached : bool
        Whether the outputs go to the stage cache (every stage but the report).
    at_once : int or None
        At most this many tasks of its stage run at once on a local pool (None: no such limit;
        :func:`rsd.bench.dispatch.fits_beside`). Not part of the key: it decides when a task
        runs, not what it computes (``[student] at_once``: students whose memory adds up).
    """

    key: str
    stage: str
    label: str
    fn: str
    params: Mapping[str, Any] = field(default_factory=dict)
    inputs: Mapping[str, str | tuple[str, ...]] = field(default_factory=dict)
    resumable: bool = False
    cached: bool = True
    at_once: int | None = None

    def deps(self) -> list[str]:
        """Keys of the upstream tasks, in input order."""
        out: list[str] = []
        for value in self.inputs.values():
            out.extend([value] if isinstance(value, str) else value)
        return out


@dataclass(frozen=True)
class TaskSpec:
    """What a worker receives: the task, where the cache and results are, and input folders."""

    task: Task
    cache_root: str
    results_dir: str
    input_dirs: Mapping[str, str | tuple[str, ...]]
    threads: int = 1


@dataclass(frozen=True)
class TaskResult:
    """What a worker sends back; the main process writes it to the store."""

    key: str
    status: str  # done | failed
    rows: Rows
    error: str | None
    wall_s: float
    worker: str
    computed: bool  # False when a valid cache entry already held the outputs
    cpu_s: float = 0.0  # CPU time of the process (all its threads) and of the children it reaped, during the task


class StageContext:
    """The view a stage function has of its task: parameters, input folders, output folder."""

    def __init__(self, spec: TaskSpec, out: Path) -> None:
        self.spec = spec
        self.task = spec.task
        self.params: Mapping[str, Any] = spec.task.params
        self.out = out
        self.results_dir = Path(spec.results_dir)

    def input(self, name: str) -> Path:
        """The folder of one upstream task's outputs."""
        value = self.spec.input_dirs[name]
        if not isinstance(value, str):
            raise TypeError(f"input {name!r} is a list; use inputs()")
        return Path(value)

    def inputs(self, name: str) -> list[Path]:
        """The folders of a list of upstream tasks' outputs."""
        value = self.spec.input_dirs[name]
        return [Path(value)] if isinstance(value, str) else [Path(v) for v in value]

    def artifact_path(self, relative: str) -> str:
        """How a row names the file ``out/relative``: relative to the task's cache entry. The
        runner rewrites such paths (``artifacts.path``, ``students.run_dir``) relative to the
        results directory when it stores them, so an entry stays valid wherever the cache is."""
        return relative


class StageFunction(Protocol):
    def __call__(self, ctx: StageContext) -> Rows: ...


def _resolve(fn: str) -> StageFunction:
    module, _, name = fn.partition(":")
    obj: Any = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj  # type: ignore[no-any-return]


def _error_summary(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno} in {tb[-1].name})" if tb else ""
    if isinstance(exc, OSError) and (
        exc.errno in (errno.ENOSPC, errno.EDQUOT)
        or (exc.errno is None and " requested and " in str(exc))
    ):  # numpy's tofile says "N requested and M written" on a full disk, without an errno
        return f"disk full (no space left on the device): {type(exc).__name__}: {exc}{where}"
    return f"{type(exc).__name__}: {exc}{where}"


def _set_threads(threads: int) -> None:
    if "torch" in sys.modules:
        import torch

        if torch.get_num_threads() != threads:
            torch.set_num_threads(threads)


def cpu_seconds() -> float:
    """CPU seconds of this process (all its threads) plus those of its child processes that have
    ended and been waited for (``RUSAGE_CHILDREN``): a task's drawing children (the report's
    figures, :mod:`rsd.report.drawer`) count as the task's own CPU."""
    if resource is None:  # no getrusage (Windows): the process alone
        return time.process_time()
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def execute_task(spec: TaskSpec) -> TaskResult:
    """Run one task where it lands (any process): compute or reuse its cache entry.

    Exceptions become a failed :class:`TaskResult` with a one-line error; nothing is raised,
    so one bad frame never takes a worker (or the suite) down.
    """
    task = spec.task
    tune_allocator()  # freed arrays reused, not unmapped: the same results, faster (rsd._alloc)
    start = time.perf_counter()
    cpu = cpu_seconds()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        fn = _resolve(task.fn)
        _set_threads(spec.threads)
        if task.cached:
            cache = StageCache(spec.cache_root)
            rows, computed = cache.build(
                task.stage,
                task.key,
                lambda out: _call(fn, spec, out),
                resumable=task.resumable,
                info={"label": task.label, "params": dict(task.params)},
            )
        else:
            rows, computed = _call(fn, spec, Path(spec.results_dir)), True
        return TaskResult(task.key, "done", rows, None, time.perf_counter() - start, worker, computed,
                          cpu_seconds() - cpu)  # fmt: skip
    except Exception as exc:
        return TaskResult(
            task.key,
            "failed",
            {},
            _error_summary(exc),
            time.perf_counter() - start,
            worker,
            True,
            cpu_seconds() - cpu,
        )


def _call(fn: StageFunction, spec: TaskSpec, out: Path) -> Rows:
    _set_threads(spec.threads)
    rows = fn(StageContext(spec, out))
    return {table: list(table_rows) for table, table_rows in (rows or {}).items()}


def input_dirs(
    task: Task, cache: StageCache, stage_of: Mapping[str, str]
) -> dict[str, str | tuple[str, ...]]:
    """Map a task's inputs to the cache folders of the upstream tasks."""
    out: dict[str, str | tuple[str, ...]] = {}
    for name, value in task.inputs.items():
        if isinstance(value, str):
            out[name] = str(cache.entry(stage_of[value], value))
        else:
            out[name] = tuple(str(cache.entry(stage_of[k], k)) for k in value)
    return out
