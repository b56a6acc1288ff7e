"""``rsd teachers``: run a depth teacher (emulator, files or transformers model) on a rendered drive."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from typing import Any

from rsd.commands._common import add_batch_size, add_command, add_frame_options, select_frames


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "teachers",
        help="run depth teachers on a drive (metric/relative emulators, files, transformers); list them",
        description="Depth teachers. 'rsd teachers run' writes predictions beside the frames under "
        "DATASET/teachers/NAME/RUN-ID/ with run.json recording the parameters, seed, true affine maps "
        "and outlier counts; 'rsd teachers list' names the teachers and presets (docs/noise.md).",
        example="rsd teachers run --teacher relative-emulator --preset depth-anything-v2-large "
        "--outlier-rate 0.2 --outlier-model patches runs/urban0",
    )
    sub = p.add_subparsers(dest="action", metavar="ACTION")
    run = sub.add_parser(
        "run",
        help="predict every frame of a drive with a teacher",
        description="Predict the frames of DATASET with a teacher and write DATASET/teachers/NAME/RUN-ID/"
        "NNNNNN.exr (+ outliers/NNNNNN.png for emulators) and run.json.",
        epilog="examples:\n"
        "  rsd teachers run --teacher metric-emulator --preset kitti-vkitti2 runs/urban0\n"
        "  rsd teachers run --teacher relative-emulator --preset depth-anything-v2-large \\\n"
        "      --outlier-rate 0.3 --outlier-model semantic runs/urban0\n"
        "  rsd teachers run --teacher files --param folder=preds/dav2 --param kind=relative runs/urban0\n"
        "  rsd teachers run --teacher transformers --param model=models/Depth-Anything-V2-Small-hf runs/urban0",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("dataset", metavar="DATASET", help="a rendered drive folder (rsd render)")
    run.add_argument("--teacher", required=True, help="teacher name (rsd teachers list)")
    run.add_argument(
        "--preset",
        default=None,
        help="emulator preset (e.g. kitti-vkitti2, depth-anything-v2-large)",
    )
    run.add_argument(
        "--outlier-rate",
        type=float,
        default=None,
        help="relative emulator: fraction of valid pixels, 0-0.9",
    )
    run.add_argument(
        "--outlier-model",
        default=None,
        help="relative emulator: uniform, patches, semantic or edges",
    )
    run.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any teacher parameter; VALUE is parsed as JSON when it can be (repeatable)",
    )
    run.add_argument(
        "--seed", type=int, default=0, help="run seed; frame seeds derive from it (default 0)"
    )
    add_frame_options(run)
    add_batch_size(run, default=4, help="frames per predict_batch call (default 4)")
    run.add_argument(
        "--run-id",
        default=None,
        help="output folder name (default: preset + hash of the parameters)",
    )
    run.set_defaults(func=run_teachers)
    lst = sub.add_parser(
        "list",
        help="list teachers and presets",
        description="List teachers, their presets and outlier models.",
    )
    lst.set_defaults(func=list_teachers)
    p.set_defaults(func=lambda a: _need_action(p))


def _need_action(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _parse_params(items: list[str]) -> dict[str, Any]:
    from rsd._validate import RsdInputError

    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise RsdInputError(f"--param: expected KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
        if isinstance(out[key], list):
            out[key] = tuple(out[key])
    return out


def run_teachers(args: argparse.Namespace) -> int:
    from rsd._progress import progress
    from rsd.datasets.rendered import RenderedDrive
    from rsd.teachers import create
    from rsd.teachers.stage import run_teacher

    params = _parse_params(args.param)
    if args.preset is not None:
        params["preset"] = args.preset
    if args.outlier_rate is not None:
        params["outlier_rate"] = args.outlier_rate
    if args.outlier_model is not None:
        params["outlier_model"] = args.outlier_model
    teacher = create(args.teacher, **params)
    drive = RenderedDrive(args.dataset)
    frames = select_frames(args, len(drive.frame_names))
    out, _record = run_teacher(
        drive,
        teacher,
        seed=args.seed,
        run_id=args.run_id,
        frames=frames,
        batch_size=args.batch_size,
        command=shlex.join(["rsd", *sys.argv[1:]]),
        wrap=lambda batches: progress(
            batches, desc=f"teacher {teacher.name}", total=len(batches), unit="batch"
        ),
    )
    write_declaration(out, teacher)
    print(f"rsd teachers run: {len(frames)} frames with {teacher.name} -> {out}")
    return 0


def write_declaration(folder: Any, teacher: Any) -> None:
    """``FOLDER/teacher.json``: the kind of the maps beside it and the space they are affine in,
    which ``rsd calibrate`` and ``rsd eval`` check their options against."""
    from pathlib import Path

    from rsd.io import write_json_atomic

    space = getattr(teacher, "space", None) or teacher.params().get("space")
    if space not in ("depth", "disparity"):
        space = "depth" if teacher.kind == "metric" else None
    write_json_atomic(Path(folder) / "teacher.json", {
        "teacher": teacher.name, "kind": teacher.kind, "space": space,
        "meaning": "metric: depth in metres; relative: target ≈ scale·map + shift, target = depth "
                   "(space depth) or 1/depth (space disparity)",
    })  # fmt: skip


def list_teachers(args: argparse.Namespace) -> int:
    from rsd.teachers import METRIC_PRESETS, OUTLIER_MODELS, RELATIVE_PRESETS, describe

    for name, text in describe().items():
        print(f"{name:<18} {text}")
    print(f"\nmetric-emulator presets:   {', '.join(METRIC_PRESETS)}")
    print(f"relative-emulator presets: {', '.join(RELATIVE_PRESETS)}")
    print(f"outlier models:            {', '.join(OUTLIER_MODELS)}")
    return 0
