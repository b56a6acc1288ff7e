"""The environment facts a run records (``runs.env_json``), and how it gets the slow ones.

:func:`collect_env` gives :func:`rsd.provenance.environment` plus the executor's facts;
:func:`facts_later` decides where the facts that import Mitsuba and torch
(:data:`rsd.provenance.FULL_KEYS`) come from while the run computes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rsd import provenance
from rsd.bench.executors import Executor

__all__ = ["NOT_COLLECTED", "PENDING", "collect_env", "facts_later"]


#: Recorded instead of the Mitsuba and torch facts by a run with no task to compute.
NOT_COLLECTED = "not collected: no task to compute (Mitsuba and torch were not imported)"
#: The Mitsuba and torch facts of a run that computes, until the run ends and records them (a
#: killed run keeps this).
PENDING = "pending: collected while the tasks run, recorded when the run ends"


def collect_env(
    executor: Executor | None = None, *, full: bool = True, placeholder: str = NOT_COLLECTED
) -> dict[str, Any]:
    """Environment facts recorded with every run: :func:`rsd.provenance.environment`, plus the
    executor, its workers and the torch threads per task.

    ``full=False`` skips the facts that import Mitsuba and torch (seconds) and puts
    ``placeholder`` in each of those keys: :data:`NOT_COLLECTED` (a run with nothing to compute),
    or :data:`PENDING` (:func:`rsd.provenance.full_facts_later` collects them while the tasks run).
    """
    from rsd.provenance import FULL_KEYS, environment

    env = environment(full=full)
    if not full:
        env.update(dict.fromkeys(FULL_KEYS, placeholder))
    if executor is not None:
        env.update(
            executor=executor.name, workers=executor.workers, threads_per_task=executor.threads
        )
    return env


#: Stages whose tasks import what the environment facts (:data:`rsd.provenance.FULL_KEYS`) ask
#: about: Mitsuba (render, sensors) and torch (student).
_FACT_STAGES = frozenset({"render", "sensors", "student"})


def facts_later(exe: Executor, stages: set[str]) -> Callable[[], dict[str, Any]] | None:
    """How the run gets its Mitsuba and torch facts; ``None`` when it computes nothing.

    When a student will train in a local worker, that worker is asked after the last task: it has
    imported torch (and, having rendered or scanned, Mitsuba) already, where importing them here
    cost this process 1.4 CPU-s during the run and ~0.5 s of teardown at its exit. Otherwise a
    thread of this process collects them while the tasks run
    (:func:`rsd.provenance.full_facts_later`).
    """
    if not stages:
        return None
    call_where = getattr(exe, "call_where", None)
    if call_where is None or "student" not in stages:
        return provenance.full_facts_later()

    def from_worker() -> dict[str, Any]:
        try:
            facts = call_where(set(_FACT_STAGES), provenance.recorded_full_facts)
        except Exception:  # a broken worker: collect them here
            facts = None
        return provenance.recorded_full_facts() if facts is None else dict(facts)

    return from_worker
