"""``rsd export kitti``: write rendered drives in KITTI's layout and formats."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rsd._progress import progress_bar
from rsd.commands._common import add_command, add_out

__all__ = ["register", "run_kitti"]


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "export",
        help="write rendered drives in another dataset's layout (kitti)",
        description="Export rendered drives (rsd render) in the layout and file formats of another dataset.",
        example="rsd export kitti runs/drives/urban-s0 --out runs/kitti-urban",
    )
    formats = p.add_subparsers(dest="format", metavar="FORMAT", required=True)
    k = add_command(
        formats,
        "kitti",
        help="KITTI raw + depth-benchmark layout (images, annotated-like depth, calibration, split)",
        description=(
            "Write rendered drives as KITTI raw drives: OUT/<date>/calib_cam_to_cam.txt and "
            "calib_velo_to_cam.txt, OUT/<date>/<drive>_sync/image_02/data/<frame:010d>.png, the "
            "ground truth as annotated depth PNGs (uint16, depth·256) under OUT/data_depth_annotated/"
            "train/<drive>_sync/proj_depth/groundtruth/image_02/, and a split file "
            "OUT/rsd_export_files.txt for 'rsd kitti --split'. P_rect_02 holds the rsd camera's "
            "fx, fy, cx, cy unchanged (see docs/kitti.md for the pixel convention). DATASET is a "
            "rendered drive or a folder of drives; several may be given."
        ),
        example=(
            "rsd export kitti runs/drives/urban-s0 runs/drives/highway-s0 --out runs/kitti-synth && "
            "rsd kitti check --kitti runs/kitti-synth --split runs/kitti-synth/rsd_export_files.txt"
        ),
    )
    k.add_argument(
        "datasets",
        nargs="+",
        type=Path,
        metavar="DATASET",
        help="rendered drive(s), or folder(s) of drives",
    )
    add_out(k, required=True, help="export root (created)")
    k.add_argument(
        "--gt-source", choices=["auto", "annotated", "exact"], default="auto",
        help="ground truth: the drive's emulated annotated LiDAR (DRIVE/lidar/annotated), the exact "
        "depth, or auto = annotated when present for every frame, else exact (default: auto)",
    )  # fmt: skip
    k.add_argument(
        "--date",
        default="2000_01_01",
        help="YYYY_MM_DD of the first date folder (default: 2000_01_01)",
    )
    k.add_argument(
        "--velodyne", action="store_true",
        help="also emulate one raw LiDAR sweep per frame and write velodyne_points/data/*.bin (Mitsuba; slower)",
    )  # fmt: skip
    k.add_argument(
        "--lidar-seed", type=int, default=0, help="seed of the --velodyne sweeps (default: 0)"
    )
    k.add_argument("--overwrite", action="store_true", help="replace an earlier export in OUT")
    k.set_defaults(func=run_kitti)


def run_kitti(args: argparse.Namespace) -> int:
    from rsd.datasets import RenderedDrive
    from rsd.datasets.kitti_export import export_kitti, find_drives

    drives = find_drives(args.datasets)
    total = sum(len(RenderedDrive(d)) for d in drives)
    # updated by the export's per-frame callback, not iterated
    bar = progress_bar(range(total), desc="export kitti", total=total, unit="frame")
    try:
        result = export_kitti(
            drives, args.out, gt=args.gt_source, date=args.date, velodyne=args.velodyne,
            lidar_seed=args.lidar_seed, overwrite=args.overwrite, on_frame=lambda _d, _i: bar.update(1),
        )  # fmt: skip
    finally:
        bar.close()
    for d in result.drives:
        print(
            f"{d.source} -> {d.date}/{d.drive}: {len(d.frames)} frames, gt {d.gt}{', velodyne' if d.velodyne else ''}"
        )
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"wrote {result.n_frames} frames to {result.root}; split file {result.split_file}")
    print(f"check it with: rsd kitti check --kitti {result.root} --split {result.split_file}")
    return 0 if result.n_frames else 1
