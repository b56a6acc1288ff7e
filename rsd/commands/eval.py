"""``rsd eval``: score depth predictions against ground truth with the KITTI protocol."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd import __version__
from rsd._progress import progress
from rsd._validate import RsdInputError
from rsd.commands._common import add_command, command_line
from rsd.commands._declared import declaration
from rsd.commands._frames import folder_frames, pair_inputs
from rsd.commands._scoring import (
    add_scoring_options,
    check_scoring_options,
    encoding_from_args,
    file_encoding,
    read_pred,
    score_frame,
)
from rsd.commands._tables import format_metrics_table
from rsd.io import read_depth, read_depth_stack, write_json_atomic
from rsd.metrics import aggregate

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "eval",
        help="score depth predictions against ground truth (KITTI metrics, 95%% CIs)",
        description=(
            "Compute the KITTI depth metrics (d1 d2 d3 abs_rel sq_rel rmse rmse_log log10 silog) of "
            "a prediction against ground truth, or of two folders of frames matched by file stem, "
            "then print the mean over frames with bootstrap confidence intervals. Protocol: valid "
            "= min-depth < gt < max-depth inside the crop; predictions clipped to [min-depth, "
            "max-depth]. Depth files: .exr (float32 'Z'), .png (KITTI uint16, depth·256), .npy."
        ),
        example=(
            "rsd eval --pred runs/pseudo --gt kitti/gt --crop garg --out runs/eval.json\n"
            "  rsd eval --pred pred_disps.npy --pred-space disparity --gt gt_depths.npz --allow-pickle \\\n"
            "      --resize-to-gt --align median   # monodepth2's protocol\n"
            "  rsd eval --model runs/student --gt runs/urban1 --gt-source both   # a trained student"
        ),
    )
    # Where the predictions come from: files (--pred) or a trained student (--model).
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--pred",
        type=Path,
        metavar="PRED",
        help="predicted depth: a file, a folder of frames, or a stacked (N, H, W) .npy / .npz",
    )
    source.add_argument(
        "--model",
        type=Path,
        metavar="RUN",
        help="a trained student (an `rsd train --out` folder or its model.pt): predict the frames "
        "of the rendered drive(s) given by --gt",
    )
    p.add_argument(
        "--gt",
        type=Path,
        required=True,
        nargs="+",
        metavar="G",
        help="ground-truth depth: a file, a folder with the same frame names as --pred, or a stacked "
        ".npy / .npz (monodepth2's gt_depths.npz; frames pair by position); with --model, one or "
        "more rendered drive folders (held-out frames)",
    )
    p.add_argument(
        "--gt-source",
        choices=["exact", "lidar", "both"],
        default="exact",
        help="with --model: score against exact depth, emulated LiDAR, or both side by side (default: exact)",
    )
    p.add_argument(
        "--lidar-mode",
        choices=["raw", "annotated"],
        default=None,
        help="with --model: which emulated LiDAR (DRIVE/lidar/MODE) is the LiDAR ground truth "
        "(default: raw, or annotated when only that one was emulated)",
    )
    add_scoring_options(p)
    p.add_argument(
        "--allow-unmatched",
        action="store_true",
        help="with folders: evaluate the common frames and report the others, instead of failing",
    )
    p.set_defaults(func=run)


Frames = Iterator[tuple[str, Any, NDArray[np.float32], Any, NDArray[np.float32]]]


def is_stack(path: Path) -> bool:
    """A stacked file of frames: an ``.npz``, or a 3-D ``.npy``."""
    if not path.is_file():
        return False
    if path.suffix.lower() == ".npz":
        return True
    if path.suffix.lower() != ".npy":
        return False
    try:
        return np.load(path, mmap_mode="r", allow_pickle=False).ndim == 3
    except Exception:  # unreadable: read_depth says why
        return False


def _side(
    path: Path, flag: str, args: argparse.Namespace
) -> tuple[list[str], list[Any], Any] | None:
    """Frame names, sources and a reader of a stacked file, or None when ``path`` is not one."""
    if not is_stack(path):
        return None
    keep = flag == "--pred" and args.align is not None
    maps = read_depth_stack(
        path, allow_pickle=args.allow_pickle, negative="keep" if keep else "zero"
    )
    names = [f"{i:06d}" for i in range(len(maps))]
    return names, [f"{path}[{i}]" for i in range(len(maps))], maps


def _frames_from_files(args: argparse.Namespace) -> Frames:
    if len(args.gt) != 1:
        raise RsdInputError(f"--gt: expected one file or folder with --pred, got {len(args.gt)}")
    gt_root = args.gt[0]
    encoding = encoding_from_args(args)
    pred_stack, gt_stack = _side(args.pred, "--pred", args), _side(gt_root, "--gt", args)
    if pred_stack is None and gt_stack is None:
        pairs = pair_inputs(
            args.pred,
            gt_root,
            left_flag="--pred",
            right_flag="--gt",
            allow_unmatched=args.allow_unmatched,
        )
        items: Sequence[tuple[str, Path, Path]] = pairs.pairs
        iterator = progress(items, desc="eval", total=len(items)) if pairs.folder else iter(items)
        for name, pred_path, gt_path in iterator:
            gt = read_depth(gt_path, encoding=file_encoding(gt_path, encoding))
            yield name, pred_path, read_pred(pred_path, args, encoding), gt_path, gt
        return
    # A stack on one side at least: frames pair by position (a folder's frames sorted by name).
    sides = []
    for path, stack, flag in ((args.pred, pred_stack, "--pred"), (gt_root, gt_stack, "--gt")):
        if stack is not None:
            sides.append(stack)
        elif path.is_dir():
            files = list(folder_frames(path).values())
            sides.append(([f.stem for f in files], files, None))
        else:
            raise RsdInputError(
                f"{flag} {path}: with a stacked file on the other side, expected a stacked "
                "file or a folder of frames"
            )
    (p_names, p_src, p_maps), (g_names, g_src, g_maps) = sides
    if len(p_src) != len(g_src):
        raise RsdInputError(
            f"--pred {args.pred} holds {len(p_src)} frames but --gt {gt_root} holds {len(g_src)}; "
            "stacked frames pair by position"
        )
    names = g_names if gt_stack is None else p_names
    for i in progress(range(len(names)), desc="eval", total=len(names)):
        gt = (
            g_maps[i]
            if g_maps is not None
            else read_depth(g_src[i], encoding=file_encoding(g_src[i], encoding))
        )
        pred = p_maps[i] if p_maps is not None else read_pred(p_src[i], args, encoding)
        yield names[i], p_src[i], pred, g_src[i], gt


def lidar_mode_for(args: argparse.Namespace) -> str:
    """The LiDAR mode ``--model`` scoring uses: ``--lidar-mode``, else raw, else annotated when every
    drive has only that; checked for every drive before anything is scored."""
    if args.gt_source == "exact":
        return str(args.lidar_mode or "raw")
    modes = [args.lidar_mode] if args.lidar_mode else ["raw", "annotated"]
    for mode in modes:
        if all((Path(d) / "lidar" / mode).is_dir() for d in args.gt):
            return str(mode)
    missing = [
        f"{d}/lidar/{m}" for d in args.gt for m in modes if not (Path(d) / "lidar" / m).is_dir()
    ]
    raise RsdInputError(
        f"--gt-source {args.gt_source}: no emulated LiDAR ({' or '.join(modes)}) in every drive; missing "
        f"{', '.join(missing[:6])}; run 'rsd sensors lidar DRIVE --mode {modes[0]}' or use --gt-source exact"
    )


def run(args: argparse.Namespace) -> int:
    declared = declaration(args.pred) if args.pred is not None and args.pred.exists() else None
    check_scoring_options(args, declared)  # before reading any frame, not after the whole folder
    # The one place that picks the prediction source: (name, pred source, pred, gt file, gt) tuples.
    sources: list[tuple[str, Frames]]
    if args.model is not None:
        from rsd.student import iter_run_predictions

        args.lidar_mode = lidar_mode_for(args)  # before any table: a missing LiDAR fails up front
        kinds = ["exact", "lidar"] if args.gt_source == "both" else [args.gt_source]
        sources = [
            (kind, iter_run_predictions(args.model, args.gt, gt=kind, lidar_mode=args.lidar_mode))
            for kind in kinds
        ]
    else:
        sources = [("gt", _frames_from_files(args))]
    results: dict[str, dict[str, Any]] = {}
    for label, frames in sources:
        rows, agg = _score(frames, args)
        if len(sources) > 1 or args.model is not None:
            what = "exact depth" if label == "exact" else f"emulated LiDAR ({args.lidar_mode})"
            print(f"\nagainst {what}:")
        print(format_metrics_table(agg, args.confidence))
        results[label] = {"frames": rows, "aggregate": agg}

    if args.out is not None:
        config = {
            "pred": str(args.pred) if args.pred is not None else None,
            "model": str(args.model) if args.model is not None else None,
            "gt": " ".join(map(str, args.gt)),
            "gt_source": args.gt_source,
            "lidar_mode": args.lidar_mode,
            "crop": args.crop,
            "min_depth": args.min_depth,
            "max_depth": args.max_depth,
            "confidence": args.confidence,
            "n_boot": args.n_boot,
            "seed": args.seed,
            "allow_unmatched": args.allow_unmatched,
            "align": args.align,
            "pred_space": args.pred_space,
            "resize_to_gt": args.resize_to_gt,
            "depth_format": args.depth_format,
            "depth_scale": args.depth_scale,
            "channel": args.channel,
        }
        record: dict[str, Any] = {
            "command": command_line(
                ["rsd", "eval"], {k: v for k, v in config.items() if v is not None}
            ),
            "config": {**config, "silog": "100*sqrt(mean(e^2)-mean(e)^2), e = ln pred - ln gt"},
            "versions": {"rsd": __version__, "numpy": np.__version__},
        }
        if args.model is None:
            record.update(results["gt"])
        else:
            record["results"] = results
        write_json_atomic(args.out, record)
        print(f"wrote {args.out}")
    if all(r["aggregate"]["n_frames"] == 0 for r in results.values()):
        print(
            "rsd eval: no frame had a valid ground-truth pixel; nothing was scored", file=sys.stderr
        )
        return 1
    return 0


def _score(frames: Frames, args: argparse.Namespace) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per-frame metrics of ``frames`` and their aggregate; frames without valid gt are reported."""
    rows: list[dict[str, Any]] = []
    empty: list[str] = []
    for name, pred_path, pred, gt_path, gt in frames:
        metrics = score_frame(pred, gt, args, name=name, pred_source=pred_path, gt_source=gt_path)
        if metrics["n_valid"] == 0:
            empty.append(name)
        rows.append({"frame": name, "pred": str(pred_path), "gt": str(gt_path), **metrics})
    agg = aggregate(rows, confidence=args.confidence, n_boot=args.n_boot, seed=args.seed)
    if empty:
        shown = ", ".join(empty[:10]) + (" …" if len(empty) > 10 else "")
        print(
            f"warning: {len(empty)} frames have no valid ground-truth pixel and are skipped: {shown}",
            file=sys.stderr,
        )
    return rows, agg
