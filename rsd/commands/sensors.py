"""``rsd sensors lidar``: emulate the HDL-64E on a rendered drive (raw or annotated depth maps)."""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Any

from rsd.commands._common import add_command, add_frame_options, select_frames


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "sensors",
        help="emulate sensors on a rendered drive (LiDAR)",
        description="Sensor emulation on a rendered drive. 'rsd sensors lidar' traces a Velodyne HDL-64E "
        "from its KITTI mount, projects it into the camera as KITTI's tools do and writes sparse depth "
        "(KITTI PNG), parallax-error masks and a JSON record (docs/noise.md).",
        example="rsd sensors lidar runs/urban0 --mode raw --seed 0",
    )
    sub = p.add_subparsers(dest="sensor", metavar="SENSOR")
    lidar = sub.add_parser(
        "lidar",
        help="HDL-64E sparse depth: raw (one sweep) or annotated (±5 sweeps, filtered)",
        description="Write DATASET/lidar/MODE/NNNNNN.png (KITTI uint16), DATASET/lidar/MODE/parallax/NNNNNN.png "
        "(255 = parallax error) and DATASET/lidar/MODE/lidar.json (parameters, pattern, density per frame).",
        epilog="example:\n  rsd sensors lidar runs/urban0 --mode annotated --seed 0 --azimuth-step 0.1728",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    lidar.add_argument("dataset", metavar="DATASET", help="a rendered drive folder (rsd render)")
    lidar.add_argument(
        "--mode",
        choices=("raw", "annotated"),
        default="raw",
        help="raw sweep or annotated map (default raw)",
    )
    lidar.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    add_frame_options(lidar)
    lidar.add_argument(
        "--window", type=int, default=5, help="annotated: neighbours on each side (default 5)"
    )
    lidar.add_argument(
        "--preset",
        default="kitti",
        help="sensor preset (default kitti: HDL-64E at 10 Hz, projected at 1242x375; "
        "also hdl64e-5hz, hdl64e-20hz, uniform-beams, dense-legacy)",
    )
    lidar.add_argument(
        "--azimuth-step",
        type=float,
        default=None,
        help="degrees between firings (default: the preset's; KITTI's 10 Hz is 0.1728)",
    )
    lidar.add_argument(
        "--incomplete",
        choices=("keep", "drop"),
        default="keep",
        help="annotated: frames with fewer than WINDOW neighbours on a side keep what they "
        "have (default) or get no map (drop, as KITTI)",
    )
    lidar.add_argument(
        "--rounding",
        choices=("kitti", "exact"),
        default="kitti",
        help="pixel rule: KITTI's round(x)-1 (default) or rsd's floor(x)",
    )
    p.set_defaults(func=lambda a: _need_sensor(p))
    lidar.set_defaults(func=run_lidar)


def _need_sensor(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def run_lidar(args: argparse.Namespace) -> int:
    from rsd._progress import progress
    from rsd.datasets.rendered import RenderedDrive
    from rsd.sensors import LidarParams, scan_drive

    drive = RenderedDrive(args.dataset)
    frames = select_frames(args, len(drive.frame_names))
    overrides = {} if args.azimuth_step is None else {"azimuth_step_deg": args.azimuth_step}
    params = LidarParams.preset(args.preset, **overrides)
    record = scan_drive(
        drive,
        drive.path,
        mode=args.mode,
        seed=args.seed,
        params=params,
        window=args.window,
        rounding=args.rounding,
        incomplete=args.incomplete,
        frames=frames,
        command=shlex.join(["rsd", *sys.argv[1:]]),
        wrap=lambda idx: progress(idx, desc=f"lidar {args.mode}", total=len(idx), unit="frame"),
    )
    print(
        f"rsd sensors lidar: {len(frames)} frames, mode {args.mode}, mean Garg-crop density "
        f"{record['density_garg_mean']:.4f}, parallax {100 * record['parallax_fraction_mean']:.2f} % of points "
        f"-> {drive.path / 'lidar' / args.mode}"
    )
    return 0
