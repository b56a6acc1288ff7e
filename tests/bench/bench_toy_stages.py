"""Toy stage functions and a toy task graph: the runner's machinery without rendering.

A "render" task writes a seeded array per frame; a "pseudo_labels" task per (frame, rate) scales
it and writes a calibration row; an "evaluation" task writes metric rows. The functions are
importable by worker processes (the test folder is on the spawned workers' ``sys.path``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from rsd.bench.tasks import StageContext, Task, derive_seed, task_key

MOD = "bench_toy_stages"


def toy_render(ctx: StageContext) -> dict[str, list[dict[str, Any]]]:
    rng = np.random.default_rng(derive_seed("toy", ctx.params["frame"]))
    np.save(ctx.out / "depth.npy", rng.uniform(1, 80, (8, 12)).astype(np.float32))
    if ctx.params.get("sleep"):
        time.sleep(float(ctx.params["sleep"]))
    return {}


def toy_label(ctx: StageContext) -> dict[str, list[dict[str, Any]]]:
    fail = os.environ.get("RSD_TOY_FAIL")
    if fail and fail == ctx.params["frame"]:
        raise RuntimeError(f"toy failure on {fail}")
    depth = np.load(ctx.input("render") / "depth.npy")
    rng = np.random.default_rng(derive_seed("label", ctx.params["frame"], ctx.params["rate"]))
    scale = 1.0 + ctx.params["rate"] * rng.standard_normal()
    np.save(ctx.out / "label.npy", (depth * scale).astype(np.float32))
    if ctx.params.get("sleep"):
        time.sleep(float(ctx.params["sleep"]))
    return {
        "calibrations": [
            {
                "frame_id": ctx.params["frame"], "method": "mse", "space": "depth", "fit_region": "all",
                "outlier_model": "uniform", "outlier_rate": ctx.params["rate"], "status": "ok",
                "scale": scale, "shift": 0.0, "calib_ms": 1.0,
            }
        ]
    }  # fmt: skip


def toy_busy(ctx: StageContext) -> dict[str, list[dict[str, Any]]]:
    """Sleeps ``params["sleep"]`` and returns when it ran (``params["threads"]`` is only declared:
    the executor reads it, as it reads a student's)."""
    start = time.time()
    time.sleep(float(ctx.params["sleep"]))
    return {"spans": [{"name": ctx.params["name"], "start": start, "end": time.time()}]}


class _AtTeardown:
    """Writes ``path`` when it is freed: at the interpreter's teardown when a module holds it."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __del__(self) -> None:
        self.path.write_text("teardown")


_HELD: list[Any] = []  # objects a worker keeps until it exits


def toy_exit_marks(ctx: StageContext) -> dict[str, list[dict[str, Any]]]:
    """Registers an exit handler that writes ``at_exit`` and holds an object that writes
    ``at_teardown`` when freed, both in ``params["folder"]``."""
    import atexit

    folder = Path(ctx.params["folder"])
    atexit.register((folder / "at_exit").write_text, "exit handler")
    _HELD.append(_AtTeardown(folder / "at_teardown"))
    return {}


def toy_eval(ctx: StageContext) -> dict[str, list[dict[str, Any]]]:
    depth = np.load(ctx.input("render") / "depth.npy")
    label = np.load(ctx.input("label") / "label.npy")
    err = float(np.mean(np.abs(label - depth) / depth))
    rows = [
        {
            "frame_id": ctx.params["frame"], "subject": "pseudo_label", "method": "mse",
            "space": "depth", "fit_region": "all", "outlier_model": "uniform", "outlier_rate": ctx.params["rate"],
            "gt": "exact", "region": "all", "metric": name, "value": value,
        }
        for name, value in (("abs_rel", err), ("n_valid", float(depth.size)))
    ]  # fmt: skip
    return {"metrics": rows}


def toy_tasks(
    frames: int = 3, rates: tuple[float, ...] = (0.0, 0.1), *, sleep: float = 0.0
) -> list[Task]:
    """Render per frame, label and evaluation per (frame, rate)."""
    tasks = []
    for f in range(frames):
        frame = f"toy/s0/f{f:06d}"
        params: dict[str, Any] = {"frame": frame, "sleep": sleep}
        render = Task(
            task_key("render", "1", params, {}),
            "render",
            f"render {frame}",
            f"{MOD}:toy_render",
            params,
        )
        tasks.append(render)
        for rate in rates:
            p = {"frame": frame, "rate": rate, "sleep": sleep}
            label = Task(
                task_key("pseudo_labels", "1", p, {"render": render.key}), "pseudo_labels",
                f"label {frame} {rate}", f"{MOD}:toy_label", p, {"render": render.key},
            )  # fmt: skip
            ev = Task(
                task_key("evaluation", "1", p, {"render": render.key, "label": label.key}),
                "evaluation", f"eval {frame} {rate}", f"{MOD}:toy_eval", p,
                {"render": render.key, "label": label.key},
            )  # fmt: skip
            tasks.extend([label, ev])
    return tasks


def run_toy(
    results: Path, *, workers: int = 1, frames: int = 3, sleep: float = 0.0, fail_fast: bool = False
) -> Any:
    """Run the toy graph into ``results`` (lock, store, cache, executor), as the runner does."""
    from rsd.bench.cache import StageCache
    from rsd.bench.executors import create_executor
    from rsd.bench.runner import new_run_id, run_tasks
    from rsd.results.lock import RunLock
    from rsd.results.writer import ResultsStore

    with RunLock(results), ResultsStore(results) as store:
        executor = create_executor("local", workers=workers)
        try:
            return run_tasks(
                toy_tasks(frames, sleep=sleep), results_dir=results, store=store,
                cache=StageCache(results / "cache"), executor=executor, run_id=new_run_id(),
                fail_fast=fail_fast,
            )  # fmt: skip
        finally:
            executor.close()


if __name__ == "__main__":  # used by the kill test: python bench_toy_stages.py RESULTS FRAMES SLEEP
    import sys

    run_toy(Path(sys.argv[1]), workers=int(sys.argv[4]) if len(sys.argv) > 4 else 1,
            frames=int(sys.argv[2]), sleep=float(sys.argv[3]))  # fmt: skip
