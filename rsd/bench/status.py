"""``rsd bench status``: what is done, failed and left in a results directory, per stage.

:func:`suite_status` plans the latest run's suite again (from the config the run stored) and
counts its tasks' rows in the results store; it only reads the store.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rsd._validate import RsdInputError
from rsd.results.writer import ResultsStore

__all__ = ["StageStatus", "suite_status"]


@dataclass
class StageStatus:
    """Done / failed / left counts of one stage of a suite in a results directory."""

    total: int = 0
    done: int = 0
    failed: int = 0

    @property
    def left(self) -> int:
        return self.total - self.done


def suite_status(
    results_dir: str | Path,
) -> tuple[dict[str, Any], dict[str, StageStatus], list[tuple[str, str, str]]]:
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
    out["report"] = StageStatus(
        total=1, done=int(("done",) in reports), failed=int(("failed",) in reports)
    )
    return run, out, failed
