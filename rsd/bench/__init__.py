"""Benchmark suites, the staged runner, the results store and the executors.

>>> from rsd.bench import load_suite, run_suite
>>> summary = run_suite(load_suite("quick"), "runs/quick", workers=2)   # doctest: +SKIP

Modules: :mod:`~rsd.bench.suite` (suite files), :mod:`~rsd.bench.plan` (task graph),
:mod:`~rsd.bench.stages` (stage functions), :mod:`~rsd.bench.tasks` (task specs, seeds),
:mod:`~rsd.bench.cache` (content-addressed stage cache), :mod:`~rsd.bench.executors` (inline,
process pool, Ray), :mod:`~rsd.bench.scheduler` (runs a task graph), :mod:`~rsd.bench.runner`
(runs a suite), :mod:`~rsd.bench.cost` (cost estimates). The results store it writes is
:mod:`rsd.results` (re-exported here: ``ResultsStore``, ``RunLock``). See docs/bench.md.
"""

from rsd.bench.cache import StageCache
from rsd.bench.executors import EXECUTORS, create_executor
from rsd.bench.plan import STAGE_VERSIONS, Plan, build_plan
from rsd.bench.runner import RunSummary, TaskFailedError, run_suite, run_tasks, suite_status
from rsd.bench.suite import Suite, list_suites, load_suite, suite_from_dict
from rsd.bench.tasks import STAGES, Task, derive_seed, task_key
from rsd.results.lock import RunLock, RunLockedError
from rsd.results.writer import ResultsStore

__all__ = [
    "EXECUTORS",
    "STAGES",
    "STAGE_VERSIONS",
    "Plan",
    "ResultsStore",
    "RunLock",
    "RunLockedError",
    "RunSummary",
    "StageCache",
    "Suite",
    "Task",
    "TaskFailedError",
    "build_plan",
    "create_executor",
    "derive_seed",
    "list_suites",
    "load_suite",
    "run_suite",
    "run_tasks",
    "suite_from_dict",
    "suite_status",
    "task_key",
]
