"""``rsd train``: train the compact student on a rendered drive's labels."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rsd._validate import RsdInputError
from rsd.commands._common import add_batch_size, add_command, add_out, frame_count, width_height

__all__ = ["register", "run", "student_input_size"]

_FLAG_OF = {"max_frames": "--frames", "input_size": "--size"}


def register(subparsers: Any) -> None:
    from rsd.student.config import PRESETS

    p = add_command(
        subparsers,
        "train",
        help="train the compact student on pseudo-labels (checkpoints each epoch, --resume)",
        description=(
            "Train the student network on the frames of one or more rendered drives with the "
            "labels named by --labels: a folder of label files named like the frames, 'exact' "
            "(DRIVE/depth), 'lidar[:MODE]' (DRIVE/lidar/MODE) or a calibration method "
            "(DRIVE/labels/METHOD, written by 'rsd calibrate'). Writes OUT/config.json, "
            "OUT/last.pt and OUT/best.pt (lowest-loss epoch), OUT/log.jsonl and, when done, OUT/model.pt. "
            "Presets: " + ", ".join(PRESETS) + "; the flags below override them."
        ),
        example="rsd train runs/drive0 --labels masked_ransac --preset quick --size 416x128 --out runs/student",
    )
    p.add_argument(
        "dataset", type=Path, nargs="*", metavar="DATASET", help="rendered drive(s) to train on"
    )
    p.add_argument(
        "--dataset",
        type=Path,
        action="append",
        default=[],
        dest="dataset_flag",
        help=argparse.SUPPRESS,
    )
    p.add_argument(
        "--labels",
        required=True,
        metavar="METHOD_OR_FOLDER",
        help="label source: a folder, exact, lidar[:MODE] or a calibration method",
    )
    p.add_argument(
        "--preset", choices=list(PRESETS), default="quick", help="settings preset (default: quick)"
    )
    add_out(p, required=True, help="run folder")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue --out from OUT/last.pt with its stored settings",
    )
    p.add_argument("--epochs", type=int, metavar="N", help="override the preset's epochs")
    add_batch_size(p, default=None, help="override the preset's batch size")
    p.add_argument(
        "--lr", type=float, metavar="LR", help="override the preset's peak learning rate"
    )
    p.add_argument(
        "--size",
        type=width_height,
        metavar="WIDTHxHEIGHT",
        help="override the input size, e.g. 416x128 (416 wide, 128 high)",
    )
    p.add_argument("--seed", type=int, help="override the seed (default 0)")
    p.add_argument("--loss", metavar="NAME", help="override the loss (silog, l1, log_l1, berhu)")
    p.add_argument(
        "--precision",
        choices=("fp32", "bf16"),
        help="override the training precision: fp32 (the presets') or bf16 mixed precision: "
        "about 1.9x the images/s on a CPU with AMX when --threads fits the free cores, slower "
        "when it does not; not measured on a GPU (docs/student.md, Precision)",
    )
    p.add_argument(
        "--frames",
        type=frame_count,
        metavar="N",
        help="override the preset's frame limit (0 = all)",
    )
    p.add_argument(
        "--max-frames", type=frame_count, dest="frames", metavar="N", help=argparse.SUPPRESS
    )
    p.add_argument(
        "--threads", type=int, metavar="T", help="CPU threads for torch (default: torch's)"
    )
    p.add_argument(
        "--device", metavar="DEV", help="torch device (default: cuda when available, else cpu)"
    )
    p.set_defaults(func=run)


def student_input_size(size: tuple[int, int]) -> tuple[int, int]:
    """``--size`` (width, height) → the student's ``input_size`` (height, width).

    A size taller than wide is refused: ``rsd train --size`` used to read HEIGHTxWIDTH, and a
    portrait input is that old spelling, not a driving camera.
    """
    w, h = size
    if h > w:
        raise RsdInputError(
            f"--size {w}x{h} is WIDTHxHEIGHT, i.e. {w} wide and {h} high (taller than wide). rsd train "
            f"--size used to be HEIGHTxWIDTH; like every rsd command it is now WIDTHxHEIGHT: write {h}x{w}"
        )
    return h, w


def run(args: argparse.Namespace) -> int:
    from rsd.student.config import get_preset
    from rsd.student.targets import drive_samples
    from rsd.student.training import train

    overrides = {
        "epochs": args.epochs,
        "batch_size": args.batch_size,
        "lr": args.lr,
        "seed": args.seed,
        "loss": args.loss,
        "precision": args.precision,
        "input_size": None if args.size is None else student_input_size(args.size),
    }
    given = {k: v for k, v in overrides.items() if v is not None}
    if args.frames is not None:
        given["max_frames"] = args.frames or None  # --frames 0: every frame
    if args.out.exists() and not args.out.is_dir():
        raise RsdInputError(
            f"{args.out}: expected a run folder (new, or one to --resume), found a file"
        )
    if args.resume and given:
        raise RsdInputError(
            f"--resume continues with the stored settings of {args.out / 'config.json'}; "
            f"drop {', '.join(_FLAG_OF.get(k, '--' + k.replace('_', '-')) for k in given)}"
        )
    datasets = [*args.dataset, *args.dataset_flag]
    if not datasets:
        raise RsdInputError("expected one or more rendered drives DATASET (positional)")
    if args.resume and not (args.out / "last.pt").is_file():
        raise RsdInputError(
            f"{args.out}: --resume needs the checkpoint {args.out / 'last.pt'}, found none; "
            "start without --resume"
        )
    config = None if args.resume else get_preset(args.preset).with_overrides(**given)
    source = drive_samples(datasets, args.labels)
    data = {
        "datasets": [str(d) for d in datasets],
        "labels": str(args.labels),
        "preset": args.preset,
        "command": sys.argv,
    }
    result = train(
        source,
        args.out,
        config=config,
        resume=args.resume,
        device=args.device,
        threads=args.threads,
        data_description=data,
    )
    last = result.history[-1] if result.history else {}
    print(
        f"trained {result.config.epochs} epochs on {len(source)} frames; final loss "
        f"{last.get('loss', float('nan')):.4f}; model: {result.run_dir / 'model.pt'}"
    )
    return 0
