"""``rsd kitti``: what of KITTI is present (``check``) and scoring predictions against it (``eval``)."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from rsd import __version__
from rsd._progress import progress
from rsd._validate import RsdInputError, check_range
from rsd.commands._common import add_batch_size, add_command, add_out, command_line, frame_count
from rsd.commands._declared import declaration
from rsd.commands._frames import describe_missing
from rsd.commands._scoring import (
    add_scoring_options,
    check_scoring_options,
    encoding_from_args,
    read_pred,
    score_frame,
)
from rsd.commands._tables import format_metrics_table
from rsd.commands.eval import is_stack
from rsd.io import list_frames, read_depth_stack, write_json_atomic
from rsd.metrics import aggregate

__all__ = ["open_dataset", "register", "run_check", "run_eval"]

_HOW = "give --kitti PATH or set RSD_KITTI_ROOT to the folder holding <date>/ and data_depth_annotated/"


def _dataset_options(p: argparse.ArgumentParser, *, gt_optional: bool = False) -> None:
    p.add_argument(
        "--kitti", type=Path, metavar="PATH", help="KITTI root (default: $RSD_KITTI_ROOT)"
    )
    p.add_argument(
        "--split", default="eigen_benchmark", metavar="SPLIT",
        help="eigen_benchmark (652 frames), eigen_test (697), eigen_train, eigen_val, or a split file "
        "('<date>/<drive> <index> <l|r>' per line) (default: eigen_benchmark)",
    )  # fmt: skip
    default = "none" if gt_optional else "annotated"
    choices = (["none"] if gt_optional else []) + ["annotated", "velodyne"]
    p.add_argument(
        "--gt-source", choices=choices, default=default,
        help=("keep only frames with this ground truth: none (every frame with an image, e.g. training "
              "frames), " if gt_optional else "ground truth: ")
        + f"annotated depth maps, or raw Velodyne projected as monodepth2 (default: {default})",
    )  # fmt: skip
    p.add_argument(
        "--sides", choices=["l", "r", "lr"], default="l",
        help="cameras of the split to use: l (image_02), r (image_03) or both; the Eigen training "
        "list names each frame once per camera (default: l)",
    )  # fmt: skip


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "kitti",
        help="KITTI: check what is present, score predictions (Eigen split)",
        description="Work with a local copy of KITTI raw + the depth benchmark's annotated maps.",
        example="rsd kitti check --kitti /data/kitti --split eigen_benchmark",
    )
    sub = p.add_subparsers(dest="kitti_command", metavar="ACTION", required=True)
    c = add_command(
        sub,
        "check",
        help="report which frames of a split are present and what is missing",
        description=(
            "List the split's frames, look for each one's image, calibration files and ground "
            "truth, and print how many frames are usable and how many lack which piece."
        ),
        example="RSD_KITTI_ROOT=/data/kitti rsd kitti check --split eigen_test --gt-source velodyne",
    )
    _dataset_options(c)
    c.add_argument(
        "--deep",
        action="store_true",
        help="also decode every image and ground-truth file and parse every calibration (catches "
        "truncated PNGs and garbage calibration files that a presence check calls present)",
    )
    c.set_defaults(func=run_check)
    e = add_command(
        sub,
        "eval",
        help="score depth predictions against KITTI ground truth (mean + CI table)",
        description=(
            "Score one prediction per frame of the split against the ground truth with the KITTI "
            "protocol (rsd eval's metrics, crop and caps). Predictions live flat in --pred, named "
            "<drive>_<frame:010d>_<side>.<png|exr|npy>, e.g. "
            "2011_09_26_drive_0002_sync_0000000069_l.png (PNG = KITTI uint16, depth·256), or "
            "stacked in one (N, H, W) .npy/.npz in split order (monodepth2's pred_disps.npy). "
            "Relative predictions (rsd kitti predict of a relative model records them so) need --align."
        ),
        example="rsd kitti eval --pred runs/preds --kitti /data/kitti --split eigen_benchmark --out runs/kitti.json\n"
        "  rsd kitti eval --pred pred_disps.npy --pred-space disparity --resize-to-gt --align median "
        "--kitti /data/kitti --split eigen_test --gt-source velodyne",
    )
    _dataset_options(e)
    e.add_argument(
        "--pred",
        type=Path,
        required=True,
        metavar="PRED",
        help="folder of predictions named per frame, or a stacked (N, H, W) .npy / .npz in split order",
    )
    add_scoring_options(e)
    e.add_argument(
        "--allow-missing", action="store_true",
        help="score the frames that have a prediction and report the others, instead of failing",
    )  # fmt: skip
    e.set_defaults(func=run_eval)
    pr = add_command(
        sub,
        "predict",
        help="run an image teacher (transformers: Depth Anything from local weights) on KITTI frames",
        description=(
            "Predict every usable frame of the split with a registered teacher that looks at the "
            "image (e.g. `transformers`, loading Depth Anything V1/V2 from a local folder or the "
            "local cache only) and write one float32 .npy per frame, named "
            "<drive>_<frame:010d>_<side>.npy, plus predict.json with the teacher's parameters. "
            "These are the files a suite's [kitti] table (metric_predictions / "
            "relative_predictions) and `rsd kitti eval` read. Frames already predicted are kept."
        ),
        example=(
            "rsd kitti predict --kitti /data/kitti --teacher transformers "
            "--param model=/models/depth-anything-v2-large --out /data/kitti/predictions/depth_anything"
        ),
    )
    _dataset_options(pr, gt_optional=True)
    pr.add_argument(
        "--teacher", default="transformers", help="registered teacher name (default: transformers)"
    )
    pr.add_argument(
        "--param", action="append", default=[], metavar="KEY=VALUE",
        help="teacher parameter, repeatable (e.g. model=PATH, device=cuda, batch_size=8)",
    )  # fmt: skip
    add_out(pr, required=True, help="folder for the .npy files and predict.json")
    pr.add_argument(
        "--frames",
        type=frame_count,
        default=0,
        metavar="N",
        help="at most N frames, in split order (default: all)",
    )
    add_batch_size(pr, default=4, help="frames per teacher call (default: 4)", aliases=("--batch",))
    pr.set_defaults(func=run_predict)


def _parse_params(items: list[str]) -> dict[str, Any]:
    """``["model=/m", "batch_size=8"]`` -> ``{"model": "/m", "batch_size": 8}`` (ints and floats parsed)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise RsdInputError(f"--param: expected KEY=VALUE, got {item!r}")
        parsed: Any = value
        for cast in (int, float):
            try:
                parsed = cast(value)
                break
            except ValueError:
                continue
        out[key] = parsed
    return out


def run_predict(args: argparse.Namespace) -> int:
    from rsd.teachers import TeacherFrame, create

    check_range(args.batch_size, name="--batch-size", low=1)
    teacher = create(args.teacher, **_parse_params(args.param))
    ds = open_dataset(args)
    print(ds.summary(), file=sys.stderr)
    frames = list(ds)[: args.frames or None]
    args.out.mkdir(parents=True, exist_ok=True)
    todo = [f for f in frames if not (args.out / f"{f.file_stem}.npy").is_file()]
    if len(todo) < len(frames):
        print(
            f"{len(frames) - len(todo)} frames already predicted in {args.out}; kept",
            file=sys.stderr,
        )
    batches = [todo[i : i + args.batch_size] for i in range(0, len(todo), args.batch_size)]
    for batch in progress(batches, desc="kitti predict", total=len(batches)):
        inputs = [
            TeacherFrame(f.file_stem, f.index, rgb=ds.read_rgb(f), camera=ds.camera(f))
            for f in batch
        ]
        for frame, out in zip(batch, teacher.predict_batch(inputs)):
            # atomic per frame: an interrupted run keeps every finished frame and no partial one
            path = args.out / f"{frame.file_stem}.npy"
            tmp = path.with_name(f".{path.name}.tmp.npy")
            np.save(tmp, np.asarray(out.prediction, dtype=np.float32))
            os.replace(tmp, path)
    write_json_atomic(
        args.out / "predict.json",
        {
            "teacher": teacher.params(),
            "kind": teacher.kind,
            "space": _space_of(teacher),
            "split": str(args.split),
            "gt": args.gt_source,
            "sides": args.sides,
            "frames": len(frames),
            "kitti_root": str(ds.root),
        },
    )
    print(f"wrote {len(todo)} predictions ({teacher.kind}) to {args.out}")
    return 0


def _space_of(teacher: Any) -> str:
    """The space a teacher's output is affine in: its declaration, else depth for a metric one."""
    space = getattr(teacher, "space", None) or teacher.params().get("space")
    if space in ("depth", "disparity"):
        return str(space)
    return "depth" if teacher.kind == "metric" else "unknown"


def open_dataset(args: argparse.Namespace) -> Any:
    """The :class:`~rsd.datasets.kitti.KittiDataset` of ``--kitti``/``--split``/``--gt``; its
    missing-piece warning is turned into the summary line the caller prints."""
    from rsd.datasets.kitti import KittiDataset, find_kitti_root

    root = find_kitti_root(args.kitti)
    if root is None:
        raise RsdInputError(f"no KITTI root: {_HOW}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the summary below says the same, once
        gt = None if args.gt_source == "none" else args.gt_source
        return KittiDataset(root, split=args.split, gt=gt, sides=args.sides)


def run_check(args: argparse.Namespace) -> int:
    ds = open_dataset(args)
    print(f"KITTI root: {ds.root}")
    print(ds.summary())
    if ds.missing:
        for what, n in sorted(ds.missing.items()):
            print(f"  missing {what}: {n} frames")
    if not len(ds):
        print(
            f"rsd kitti check: no usable frame of {args.split} under {ds.root} (missing pieces above)",
            file=sys.stderr,
        )
        return 1
    if getattr(args, "deep", False):
        return _deep_check(ds)
    return 0


def _deep_check(ds: Any) -> int:
    """Decode every usable frame's image and ground truth and parse its calibration."""
    bad: list[str] = []
    frames = list(ds)
    for frame in progress(frames, desc="kitti check --deep", total=len(frames), unit="frame"):
        try:
            ds.calibration(frame)
            ds.read_rgb(frame)
            if ds.gt is not None:
                ds.read_gt(frame)
        except (RsdInputError, OSError, ValueError) as exc:
            bad.append(f"{frame.name}: {str(exc).splitlines()[0]}")
    if bad:
        print(
            f"rsd kitti check: {len(bad)} of {len(frames)} frames are present but unreadable:",
            file=sys.stderr,
        )
        for line in bad[:20]:
            print(f"  {line}", file=sys.stderr)
        if len(bad) > 20:
            print(f"  ... and {len(bad) - 20} more", file=sys.stderr)
        return 1
    print(f"deep check: all {len(frames)} frames decode and their calibration parses")
    return 0


def run_eval(args: argparse.Namespace) -> int:
    declared = declaration(args.pred) if args.pred.exists() else None
    check_scoring_options(args, declared)  # before reading any frame, not after the whole folder
    stacked = is_stack(args.pred)
    if not stacked and not args.pred.is_dir():
        raise RsdInputError(
            f"--pred {args.pred}: expected a folder of predictions named <drive>_<frame:010d>_<side>.<ext> "
            "or a stacked (N, H, W) .npy / .npz"
        )
    ds = open_dataset(args)
    print(ds.summary(), file=sys.stderr)
    frames = list(ds)
    encoding = encoding_from_args(args)
    stack: list[Any] = []
    if stacked:
        stack = read_depth_stack(
            args.pred,
            allow_pickle=args.allow_pickle,
            negative="keep" if args.align is not None else "zero",
        )
        if len(stack) != len(frames):
            raise RsdInputError(
                f"--pred {args.pred}: {len(stack)} stacked predictions, but --split {args.split} has "
                f"{len(frames)} usable frames; a stack holds one per frame in split order"
            )
        preds: dict[str, Any] = {f.file_stem: f"{args.pred}[{i}]" for i, f in enumerate(frames)}
    else:
        preds = list_frames(args.pred)
    absent = [f.file_stem for f in frames if f.file_stem not in preds]
    if absent:
        problem = describe_missing(absent, have=f"--split {args.split}", lack=f"--pred {args.pred}")
        if not args.allow_missing or len(absent) == len(frames):
            hint = "" if args.allow_missing else " (use --allow-missing to score the others)"
            raise RsdInputError(problem + hint)
        print(f"warning: {problem}; skipped", file=sys.stderr)
    extra = len(set(preds) - {f.file_stem for f in frames})
    if extra:
        print(
            f"note: {extra} files in --pred {args.pred} are not frames of the split; ignored",
            file=sys.stderr,
        )
    todo = [(i, f) for i, f in enumerate(frames) if f.file_stem in preds]
    rows: list[dict[str, Any]] = []
    empty: list[str] = []
    for i, frame in progress(todo, desc="kitti eval", total=len(todo)):
        gt = ds.read_gt(frame)
        path = preds[frame.file_stem]
        pred = stack[i] if stacked else read_pred(path, args, encoding)
        metrics = score_frame(
            pred, gt, args, name=frame.name, pred_source=path, gt_source=f"of {frame.name}"
        )
        if metrics["n_valid"] == 0:
            empty.append(frame.file_stem)
        rows.append({"frame": frame.name, "pred": str(path), **metrics})
    agg = aggregate(rows, confidence=args.confidence, n_boot=args.n_boot, seed=args.seed)
    if empty:
        print(
            f"warning: {describe_missing(empty, have='the split', lack='the ground truth (no valid pixel)')}",
            file=sys.stderr,
        )
    print(format_metrics_table(agg, args.confidence))
    if args.out is not None:
        config = {
            "kitti": str(ds.root), "split": str(args.split), "gt_source": args.gt_source, "pred": str(args.pred),
            "crop": args.crop, "min_depth": args.min_depth, "max_depth": args.max_depth,
            "confidence": args.confidence, "n_boot": args.n_boot, "seed": args.seed,
            "allow_missing": args.allow_missing, "align": args.align, "pred_space": args.pred_space,
            "resize_to_gt": args.resize_to_gt,
        }  # fmt: skip
        record = {
            "command": command_line(
                ["rsd", "kitti", "eval"], {k: v for k, v in config.items() if v is not None}
            ),
            "config": {**config, "silog": "100*sqrt(mean(e^2)-mean(e)^2), e = ln pred - ln gt"},
            "versions": {"rsd": __version__, "numpy": np.__version__},
            "dataset": {
                "summary": ds.summary(),
                "listed": ds.n_listed,
                "usable": len(ds),
                "missing": dict(ds.missing),
            },
            "frames": rows,
            "aggregate": agg,
        }
        write_json_atomic(args.out, record)
        print(f"wrote {args.out}")
    if agg["n_frames"] == 0:
        print(
            "rsd kitti eval: no frame had a valid ground-truth pixel; nothing was scored",
            file=sys.stderr,
        )
        return 1
    return 0
