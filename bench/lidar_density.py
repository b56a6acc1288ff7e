"""LiDAR ground-truth density, edge errors, artefact rates and cost per resolution (docs/noise.md).

    python bench/lidar_density.py urban residential highway [--out /tmp/lidar_drives]

Renders each recipe (seed 0, 11 frames, 1242×375, spp 1) unless already there, then scans frame 5
raw and annotated (±5 sweeps along the trajectory; ``--window 2`` adds ±2) at 1242×375, 621×188
and 416×128 (``--sizes``) with the default (KITTI) sensor, and the middle frame of frames 4-6 taken
as a 3-frame drive (``short``: its ±5 sweeps reach past the frames the drive has), and writes
``OUT/measure.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rsd.camera import Camera
from rsd.datasets.rendered import RenderedDrive, render_drive
from rsd.scene import load_recipe
from rsd.sensors import (
    camera_depth_at,
    drive_sweeps,
    edge_errors,
    frame_rng,
    scan_annotated,
    scan_frame,
)

SIZES = [(1242, 375), (621, 188), (416, 128)]


def _exact(drive: RenderedDrive, camera: Camera, index: int) -> np.ndarray:
    if camera.size == drive.camera.size:
        return drive.read_depth(index)
    h, w = camera.shape
    rows, cols = np.divmod(np.arange(h * w), w)
    return camera_depth_at(
        drive.ray_caster(index), camera, drive.world_from_cam(index), rows, cols
    ).reshape(h, w)


def _facts(scan, exact) -> dict:  # type: ignore[no-untyped-def]
    m = scan.metadata()
    share, n = edge_errors(scan.depth, exact)
    return {
        "full": m["density_full"],
        "garg": m["density_garg"],
        "edge_errors": share,
        "edge_points": n,
        "artefacts": m["artefacts"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("recipes", nargs="+")
    parser.add_argument("--out", default="/tmp/lidar_drives")
    parser.add_argument(
        "--sizes",
        nargs="+",
        default=[f"{w}x{h}" for w, h in SIZES],
        help="WxH (default: all three)",
    )
    parser.add_argument(
        "--window", type=int, nargs="+", default=[5], help="annotated half-windows (default: 5)"
    )
    args = parser.parse_args()
    sizes = [tuple(int(v) for v in size.split("x")) for size in args.sizes]
    out: dict = {}
    for recipe in args.recipes:
        root = Path(args.out) / recipe
        if not (root / "manifest.json").exists():
            render_drive(
                root,
                load_recipe(recipe),
                seed=0,
                frames=11,
                camera=Camera.kitti(),
                spp=1,
                max_depth=1,
            )
        drive = RenderedDrive(root)
        poses = [drive.world_from_cam(j) for j in range(11)]
        caster = drive.ray_caster(5)
        caster_at, built = drive_sweeps(drive, 11)
        for size in sizes:
            cam = drive.camera.scaled(*size)
            exact = _exact(drive, cam, 5)
            t = time.perf_counter()
            raw = scan_frame(
                caster, cam, poses[5], drive.cam_from_lidar, rng=frame_rng(0, 5), exact_depth=exact
            )
            res = {
                "m_per_frame": float(np.linalg.norm(poses[6][:3, 3] - poses[5][:3, 3])),
                "raw_s": time.perf_counter() - t,
                "raw": _facts(raw, exact),
            }
            for window in args.window:
                t = time.perf_counter()
                ann = scan_annotated(
                    caster_at,
                    cam,
                    poses,
                    drive.cam_from_lidar,
                    5,
                    seed=0,
                    window=window,
                    exact_depth=exact,
                    built=built,
                )
                res[f"annotated{window}_s"] = time.perf_counter() - t
                res[f"annotated{window}"] = _facts(ann, exact)
            # Frames 4-6 as a 3-frame drive: its frame 1 is frame 5, its sweeps continue the trajectory.
            t = time.perf_counter()
            short = scan_annotated(
                lambda j, at=caster_at: at(j + 4),
                cam,
                poses[4:7],
                drive.cam_from_lidar,
                1,
                seed=0,
                exact_depth=exact,
                built=lambda j, on=built: on(j + 4),
            )
            res["short_s"] = time.perf_counter() - t
            res["short"] = _facts(short, exact) | {"frames": short.extra["frames"]}
            out[f"{recipe} {size[0]}x{size[1]}"] = res
            print(recipe, size, json.dumps(res), flush=True)
    (Path(args.out) / "measure.json").write_text(json.dumps(out, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
