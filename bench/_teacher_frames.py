"""Frames for the teacher-fitting scripts: rendered default-recipe drives, or a synthetic street.

Used by ``bench/fit_metric_teacher.py`` and ``bench/fit_relative_teacher.py``.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

REPO = Path(__file__).resolve().parent.parent
DEFAULT_RECIPES = ("urban", "residential", "highway")


@dataclass(frozen=True)
class FitFrame:
    """Exact depth (metres, 0 = sky) and class ids of one frame, with where it came from."""

    source: str
    depth: NDArray[np.float32]
    semantics: NDArray[np.uint8]


def rendered_frames(folders: list[Path]) -> list[FitFrame]:
    """Every complete frame of the given rendered drives."""
    from rsd.datasets.rendered import RenderedDrive

    frames = []
    for folder in folders:
        drive = RenderedDrive(folder)
        for name in drive.frame_names:
            frames.append(
                FitFrame(
                    f"{folder.name}/{name}", drive.read_depth(name), drive.read_semantics(name)
                )
            )
    return frames


def render_default_drives(
    root: Path,
    *,
    recipes: tuple[str, ...],
    seeds: int,
    frames: int,
    width: int,
    height: int,
    spp: int,
    first_seed: int = 0,
) -> list[Path]:
    """Render (or reuse) ``seeds`` drives of ``frames`` frames per recipe under ``root``.

    The drives' scene seeds are ``first_seed, first_seed + 1, ...``.
    """
    from rsd.camera import Camera
    from rsd.datasets.rendered import RenderedDrive, render_drive
    from rsd.scene.recipe import load_recipe

    folders = []
    for recipe in recipes:
        for seed in range(first_seed, first_seed + seeds):
            folder = root / f"{recipe}-s{seed}-{width}x{height}"
            folders.append(folder)
            if (folder / "dataset.json").is_file() and len(RenderedDrive(folder)) >= frames:
                continue  # rendered before (depth does not depend on renderer settings)
            print(f"rendering {folder} ...", file=sys.stderr, flush=True)
            render_drive(
                folder,
                load_recipe(recipe),
                seed=seed,
                frames=frames,
                camera=Camera.kitti(width, height),
                spp=spp,
            )
    return folders


def synthetic_frames(*, n: int, width: int, height: int) -> list[FitFrame]:
    """``n`` frames of the synthetic street of ``rsd.testing`` (one per seed)."""
    sys.path.insert(0, str(REPO))
    from rsd.testing import street_frames

    out = []
    for seed in range(n):
        _, _, _, depths, labels = street_frames(1, seed=seed, width=width, height=height)
        out.append(FitFrame(f"street-s{seed}", depths[0], labels[0]))
    return out


def add_frame_arguments(parser) -> None:  # type: ignore[no-untyped-def]
    parser.add_argument(
        "--dataset",
        type=Path,
        action="append",
        default=[],
        help="a rendered drive folder (repeatable); default: render the default recipes",
    )
    parser.add_argument(
        "--render-to",
        type=Path,
        default=REPO / "cache" / "fit-drives",
        help="where to render (and reuse) the default-recipe drives",
    )
    parser.add_argument("--recipes", nargs="+", default=list(DEFAULT_RECIPES))
    parser.add_argument("--seeds", type=int, default=2, help="drives per recipe")
    parser.add_argument("--frames", type=int, default=3, help="frames per drive")
    parser.add_argument("--size", default="621x188", help="render size WIDTHxHEIGHT")
    parser.add_argument(
        "--spp", type=int, default=1, help="samples per pixel (depth does not need more)"
    )
    parser.add_argument(
        "--stride",
        type=int,
        default=1,
        help="keep every STRIDE-th pixel of each frame (faster fits; metrics barely move)",
    )
    parser.add_argument(
        "--synthetic",
        type=int,
        default=0,
        metavar="N",
        help="use N synthetic-street frames instead of rendered drives",
    )


def load_frames(args) -> tuple[list[FitFrame], str]:  # type: ignore[no-untyped-def]
    """The frames the arguments ask for, and a description of them."""
    from rsd.camera import parse_size

    width, height = parse_size(args.size)
    if args.synthetic:
        frames = synthetic_frames(n=args.synthetic, width=width, height=height)
        described = f"synthetic street x{args.synthetic} at {args.size}"
    else:
        folders = list(args.dataset) or render_default_drives(
            args.render_to,
            recipes=tuple(args.recipes),
            seeds=args.seeds,
            frames=args.frames,
            width=width,
            height=height,
            spp=args.spp,
        )
        frames = rendered_frames(folders)
        described = f"{len(frames)} rendered frames from {', '.join(f.name for f in folders)}"
    if args.stride > 1:
        s = args.stride
        frames = [
            FitFrame(f.source, f.depth[::s, ::s].copy(), f.semantics[::s, ::s].copy())
            for f in frames
        ]
        described += f", every {s}th pixel"
    return frames, described


def add_fit_arguments(parser, *, draws: int, iterations: int, out: Path) -> None:  # type: ignore[no-untyped-def]
    """The options both fitting scripts share: draws, seed, iterations, --check, --out."""
    parser.add_argument("--draws", type=int, default=draws, help="seeded emulator draws per frame")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, default=iterations, help="Nelder-Mead iterations")
    parser.add_argument("--check", action="store_true", help="only score the current preset")
    parser.add_argument("--out", type=Path, default=out)


def relative_loss(figures: dict[str, float], targets: dict[str, float]) -> float:
    """Sum of squared relative differences between measured figures and their targets."""
    return float(sum(((figures[k] - v) / v) ** 2 for k, v in targets.items()))


def write_fit_report(
    args,
    *,
    described: str,
    n_frames: int,
    targets: dict[str, float],  # type: ignore[no-untyped-def]
    figures: dict[str, float],
    loss: float,
    params: dict[str, Any],
    resolved: dict[str, Any],
    t0: float,
) -> None:
    """Write a fit's JSON report to ``args.out`` and print its summary (both fitting scripts)."""
    report = {
        "frames": described,
        "n_frames": n_frames,
        "draws": args.draws,
        "seed": args.seed,
        "targets": targets,
        "figures": figures,
        "loss": loss,
        "params": params,
        "resolved": resolved,
        "seconds": round(time.time() - t0, 1),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2))
    print(
        json.dumps(
            {k: report[k] for k in ("frames", "figures", "targets", "params", "loss")}, indent=2
        )
    )
