"""Fixtures of the bench tests: the tiny suite and a stage cache holding its renders and LiDAR.

Rendering and ray casting take most of a tiny run's time, so one session-wide cache holds them;
each test copies the render and sensors entries into its own cache and recomputes everything
else (teachers, pseudo-labels, evaluation, student) itself.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # bench_toy_stages, for this process and its workers

from rsd.bench.suite import Suite, load_suite

TINY = Path(__file__).parent / "suites" / "tiny.toml"


@pytest.fixture(scope="session")
def tiny_suite() -> Suite:
    return load_suite(TINY)


@pytest.fixture(scope="session")
def tiny_render_cache(tmp_path_factory: pytest.TempPathFactory, tiny_suite: Suite) -> Path:
    """A stage cache with the tiny suite's render and sensors entries (built once per session)."""
    from rsd.bench.cache import StageCache
    from rsd.bench.executors import InlineExecutor
    from rsd.bench.plan import build_plan
    from rsd.bench.runner import new_run_id, run_tasks
    from rsd.results.writer import ResultsStore

    root = tmp_path_factory.mktemp("tiny-template")
    plan = build_plan(tiny_suite)
    tasks = [t for t in plan.tasks if t.stage in ("render", "sensors")]
    with ResultsStore(root / "results") as store:
        summary = run_tasks(
            tasks,
            results_dir=root / "results",
            store=store,
            cache=StageCache(root / "cache"),
            executor=InlineExecutor(),
            run_id=new_run_id(),
        )
    assert summary.n_failed == 0, summary.format()
    return root / "cache"


@pytest.fixture
def tiny_cache(tmp_path: Path, tiny_render_cache: Path) -> Path:
    """A private copy of the render/sensors cache, at ``tmp_path/results/cache`` (the default
    cache of results directory ``tmp_path/results``)."""
    cache = tmp_path / "results" / "cache"
    for stage in ("render", "sensors"):
        shutil.copytree(
            tiny_render_cache / stage, cache / stage, ignore=shutil.ignore_patterns(".locks")
        )
    return cache
