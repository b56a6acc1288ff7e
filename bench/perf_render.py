"""Speed benchmark of rsd's renderer (a script, not a test).

On a frame of the ``urban`` recipe (seed 0) it times, after a warm-up (kernel compilation):

* ``full``: RGB (``--spp``, default 16) + exact depth + semantics at 1242×375 (target <= 1.5 s);
* ``depth``: exact depth + semantics alone at 1242×375 (target <= 0.1 s);
* ``quick``: RGB at 8 spp + depth + semantics at 416×128 (target <= 0.25 s);
* a grid of RGB times over resolution (416×128, 621×188, 1242×375) × spp (1, 4, 16), to show how
  time grows with pixels and samples.

Each case reports median, min, p25/p75, max and frames per second over ``--repeats`` runs, wall
clock and process CPU time (the machine may be shared: CPU time / threads estimates the wall time
of an idle machine). The Mitsuba scene is built once; only the camera moves between repeats
(frames 1, 2, ...), as in a drive.

Usage::

    .venv/bin/python bench/perf_render.py [--repeats 7] [--threads 2] [--integrator direct] [--out PATH]

Prints a table and writes JSON (default ``bench/results/perf_render.json``) with the commit,
versions, variant, thread count, machine and load average.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rsd.camera import Camera  # noqa: E402
from rsd.provenance import environment, load_average  # noqa: E402
from rsd.render import Renderer, select_variant  # noqa: E402
from rsd.scene import build_scene, load_recipe  # noqa: E402

TARGET_S = {"full": 1.5, "depth": 0.1, "quick": 0.25}


def _stats(wall: list[float], cpu: list[float]) -> dict[str, float]:
    w = np.array(wall)
    return {
        "median_s": float(np.median(w)), "min_s": float(w.min()), "p25_s": float(np.percentile(w, 25)),
        "p75_s": float(np.percentile(w, 75)), "max_s": float(w.max()), "fps_median": float(1.0 / np.median(w)),
        "cpu_median_s": float(np.median(cpu)), "repeats": len(wall),
    }  # fmt: skip


def _time(fn: Any, repeats: int, warmup: int) -> dict[str, float]:
    for k in range(warmup):
        fn(k)
    wall, cpu = [], []
    for k in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(warmup + k)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return _stats(wall, cpu)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--threads", type=int, default=0, help="Dr.Jit threads (0 = all cores)")
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--integrator", default="direct", choices=("direct", "path"))
    parser.add_argument("--max-depth", type=int, default=4)
    parser.add_argument("--recipe", default="urban")
    parser.add_argument("--no-grid", action="store_true", help="skip the resolution × spp grid")
    parser.add_argument("--out", default=str(ROOT / "bench" / "results" / "perf_render.json"))
    args = parser.parse_args(argv)
    env = environment()  # before the timings: the load average they ran under

    choice = select_variant()
    import drjit as dr

    if args.threads > 0:
        dr.set_thread_count(args.threads)
    t0 = time.perf_counter()
    scene = build_scene(load_recipe(args.recipe), 0, frames=40)
    t_scene = time.perf_counter() - t0
    cameras = {(w, h): Camera.kitti(w, h) for w, h in ((1242, 375), (621, 188), (416, 128))}
    t0 = time.perf_counter()
    renderers = {
        size: Renderer(scene, camera=cam, integrator=args.integrator, max_depth=args.max_depth)
        for size, cam in list(cameras.items())[:1]
    }
    t_mitsuba = time.perf_counter() - t0
    base = renderers[(1242, 375)]
    for size, cam in cameras.items():
        if size not in renderers:  # share the Mitsuba scene: only the camera differs
            renderers[size] = Renderer(scene, camera=cam, mitsuba_scene=base.mitsuba)

    def frame(size: tuple[int, int], spp: int, rgb: bool = True) -> Any:
        return lambda k: renderers[size].render(1 + k % 30, spp=spp, rgb=rgb)

    results: dict[str, Any] = {
        "full": _time(frame((1242, 375), args.spp), args.repeats, args.warmup),
        "depth": _time(frame((1242, 375), 1, rgb=False), args.repeats * 3, args.warmup),
        "quick": _time(frame((416, 128), 8), args.repeats * 2, args.warmup),
    }
    grid = []
    if not args.no_grid:
        for size in cameras:
            for spp in (1, 4, 16):
                r = renderers[size]
                stats = _time(
                    lambda k, r=r, spp=spp: r.mitsuba.render_rgb(
                        r.camera, scene.world_from_cam(1 + k % 30), spp=spp, seed=k
                    ),
                    max(3, args.repeats // 2),
                    1,
                )
                grid.append({"width": size[0], "height": size[1], "spp": spp, "rgb_only": stats})
    meta = {
        "benchmark": "perf_render",
        **env,
        "variant": choice.variant,
        "variant_reason": choice.reason,
        "llvm": choice.llvm,
        "integrator": base.mitsuba.integrator_name,
        "max_depth": args.max_depth,
        "spp": args.spp,
        "threads": int(dr.thread_count()) if hasattr(dr, "thread_count") else -1,
        "recipe": args.recipe,
        "triangles": scene.triangle_count,
        "scene_build_s": t_scene,
        "mitsuba_build_s": t_mitsuba,
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
    }
    out = {"meta": meta, "results": results, "grid": grid, "targets_s": TARGET_S}
    meta["load_after"] = load_average()
    print(
        f"variant {choice.variant} ({choice.reason}); integrator {meta['integrator']}; threads {meta['threads']}; "
        f"load {meta['load'][0]:.1f} before, {meta['load_after'][0]:.1f} after"
    )
    print(
        f"scene build {t_scene:.2f} s, Mitsuba scene {t_mitsuba:.2f} s, {scene.triangle_count} triangles"
    )
    print(
        f"{'case':<8} {'median s':>9} {'min s':>7} {'p25–p75 s':>13} {'fps':>6} {'cpu s':>6} {'target':>7}"
    )
    for name, s in results.items():
        ok = "ok" if s["median_s"] <= TARGET_S[name] else "MISS"
        print(
            f"{name:<8} {s['median_s']:9.3f} {s['min_s']:7.3f} {s['p25_s']:6.3f}–{s['p75_s']:<6.3f} {s['fps_median']:6.2f} "
            f"{s['cpu_median_s']:6.2f} {TARGET_S[name]:5.2f} {ok}"
        )
    if grid:
        print("RGB only (median s):  " + "  ".join(f"spp {s}" for s in (1, 4, 16)))
        for size in cameras:
            row = [g for g in grid if (g["width"], g["height"]) == size]
            print(
                f"  {size[0]}x{size[1]:<6} "
                + "  ".join(f"{g['rgb_only']['median_s']:6.3f}" for g in row)
            )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
