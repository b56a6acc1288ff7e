"""``rsd render``: render a procedural drive (RGB, exact depth, semantics) into a folder."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from rsd.commands._common import add_command, add_out, frame_count, width_height


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "render",
        help="render a procedural drive: RGB, exact depth (EXR + KITTI PNG), semantics",
        description="Draw a scene from a recipe and a seed, drive the camera along the road and render "
        "every frame with Mitsuba: path-traced RGB, exact z-depth at pixel centres and semantic classes, "
        "in the layout of docs/dataset-layout.md. Frames already rendered with the same settings are reused.",
        example="rsd render --recipe urban --seed 0 --frames 20 --size 1242x375 --spp 16 --out runs/urban0",
    )
    p.add_argument(
        "--recipe",
        default="urban",
        help="recipe name in scenes/ (urban, residential, highway) or a .toml path",
    )
    p.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    p.add_argument(
        "--frames", type=frame_count, default=20, metavar="N", help="number of frames (default 20)"
    )
    p.add_argument(
        "--size",
        type=width_height,
        default=(1242, 375),
        metavar="WIDTHxHEIGHT",
        help="image size; K is KITTI cam 2 scaled (default 1242x375)",
    )
    p.add_argument("--spp", type=int, default=16, help="path-tracer samples per pixel (default 16)")
    p.add_argument(
        "--integrator",
        choices=("direct", "path"),
        default="direct",
        help="RGB integrator: direct (sun + sky + ambient, fast; default) or path (Mitsuba's path tracer)",
    )
    p.add_argument(
        "--path-length",
        type=int,
        default=4,
        metavar="N",
        help="longest light path of --integrator path (Mitsuba's max_depth; default 4)",
    )
    add_out(p, required=True, help="output drive folder")
    p.add_argument(
        "--workers", type=int, default=1, metavar="N", help="render processes (default 1)"
    )
    p.add_argument(
        "--overwrite", action="store_true", help="replace a drive with other settings in --out"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rsd._progress import progress
    from rsd._validate import RsdInputError
    from rsd.camera import Camera
    from rsd.datasets.rendered import render_drive
    from rsd.render.variant import select_variant
    from rsd.scene.recipe import load_recipe

    recipe = load_recipe(args.recipe)
    width, height = args.size
    if width < 8 or height < 8:
        raise RsdInputError(f"--size: width and height must be >= 8, got {width}x{height}")
    choice = select_variant()
    print(f"rsd render: Mitsuba variant {choice.variant} ({choice.reason})", file=sys.stderr)
    bar = progress(
        range(args.frames), desc=f"render {recipe.name}", total=args.frames, unit="frame"
    )
    times: list[float] = []

    def on_frame(index: int, seconds: float) -> None:
        next(bar, None)
        if seconds > 0:
            times.append(seconds)
            if not sys.stderr.isatty():
                print(f"frame {index:06d}: {seconds:.2f} s", file=sys.stderr)

    start = time.perf_counter()
    result = render_drive(
        args.out,
        recipe,
        seed=args.seed,
        frames=args.frames,
        camera=Camera.kitti(width, height),
        spp=args.spp,
        max_depth=args.path_length,
        integrator=args.integrator,
        workers=args.workers,
        overwrite=args.overwrite,
        on_frame=on_frame,
    )
    for _ in bar:
        pass
    wall = time.perf_counter() - start
    mean = sum(times) / len(times) if times else 0.0
    print(
        f"rsd render: {len(result.rendered)} frames rendered, {len(result.reused)} reused, "
        f"{mean:.2f} s/frame, {wall:.1f} s wall -> {result.path}"
    )
    return 0
