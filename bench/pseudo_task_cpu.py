"""CPU seconds of a suite's fused pseudo-label tasks, run in this process (a script, not a test).

Every ``--step``-th pseudo-label task of ``SUITE`` is run from an existing stage cache (a cold
``rsd bench run SUITE --out DIR`` leaves one in ``DIR/cache``), after one warm-up task; the
result is the summed CPU time, printed with the path of the rsd it ran. To compare two versions,
alternate runs with ``PYTHONPATH`` at a worktree of each: the script's own folder, not the
current one, comes first on ``sys.path``, so ``PYTHONPATH`` decides which rsd is imported::

    PYTHONPATH=/tmp/old .venv/bin/python bench/pseudo_task_cpu.py outlier-sweep runs/sweep/cache --step 10
    .venv/bin/python bench/pseudo_task_cpu.py outlier-sweep runs/sweep/cache --step 10
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("suite", help="suite name or .toml")
    parser.add_argument("cache", type=Path, help="the stage cache of a run of that suite")
    parser.add_argument("--step", type=int, default=10, help="every STEP-th task (default 10)")
    args = parser.parse_args()

    import rsd
    from rsd._alloc import tune_allocator
    from rsd.bench.cache import StageCache
    from rsd.bench.plan import build_plan
    from rsd.bench.suite import load_suite
    from rsd.bench.tasks import TaskSpec, _call, _resolve, input_dirs

    tune_allocator()
    plan = build_plan(load_suite(args.suite))
    tasks = [t for t in plan.tasks if t.stage == "pseudo_labels"][:: args.step]
    cache = StageCache(args.cache)
    stage_of = {t.key: t.stage for t in plan.tasks}
    specs = [
        TaskSpec(task=t, cache_root=str(args.cache), results_dir=tempfile.mkdtemp(),
                 input_dirs=input_dirs(t, cache, stage_of), threads=1)
        for t in tasks
    ]  # fmt: skip
    _call(_resolve(tasks[0].fn), specs[0], Path(tempfile.mkdtemp()))  # warm-up: imports, caches
    start = time.process_time()
    for task, spec in zip(tasks, specs, strict=True):
        _call(_resolve(task.fn), spec, Path(tempfile.mkdtemp()))
    cpu = time.process_time() - start
    print(f"{Path(rsd.__file__).parent.parent}: {len(tasks)} tasks, {cpu:.2f} CPU-s")


if __name__ == "__main__":
    main()
