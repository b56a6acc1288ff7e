"""Options shared by the commands that score depth with the KITTI protocol (eval, kitti eval):
the protocol (crop, caps), how prediction files are read (encoding, space, stacks), how they are
brought to the ground truth (resize, alignment), and the record file."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError, check_range
from rsd.commands._common import add_out
from rsd.commands._declared import Declaration
from rsd.io import DEPTH_ENCODINGS, DepthEncoding, read_depth, sidecar_encoding
from rsd.metrics import (
    ALIGNMENTS,
    CROPS,
    EmptyFrameWarning,
    align,
    compute,
    resize_bilinear,
    to_space,
)

__all__ = [
    "add_depth_encoding_options",
    "add_scoring_options",
    "check_scoring_options",
    "encoding_from_args",
    "file_encoding",
    "score_frame",
]


def add_depth_encoding_options(p: argparse.ArgumentParser) -> None:
    """--depth-format, --depth-scale, --channel: how the command's depth files store metres."""
    p.add_argument(
        "--depth-format", choices=list(DEPTH_ENCODINGS), default=None,
        help="encoding of 16-bit depth PNGs: kitti (value/256, the default) or vkitti2 (centimetres, "
        "65535 = sky = invalid); a file's rsd sidecar, when present, says the same or it is an error",
    )  # fmt: skip
    p.add_argument(
        "--depth-scale",
        type=float,
        default=None,
        metavar="S",
        help="PNG value / S = metres (default: 256, KITTI; overrides --depth-format's scale)",
    )
    p.add_argument(
        "--channel", default=None, metavar="NAME", help="EXR channel holding depth (default: Z)"
    )


def encoding_from_args(args: argparse.Namespace) -> DepthEncoding | None:
    """The encoding the options declare, or None when none was given."""
    if args.depth_format is None and args.depth_scale is None and args.channel is None:
        return None
    base = DEPTH_ENCODINGS[args.depth_format or "kitti"]
    if args.depth_scale is not None:
        check_range(args.depth_scale, name="--depth-scale", low=0.0, low_open=True)
    return DepthEncoding(
        png_scale=base.png_scale if args.depth_scale is None else args.depth_scale,
        png_invalid=base.png_invalid,
        channel=args.channel or base.channel,
    )


def file_encoding(path: Path, given: DepthEncoding | None) -> DepthEncoding:
    """The encoding of one file: its sidecar's or its dataset layout's (Virtual KITTI 2), the
    options', or KITTI's; a recorded one and the options disagreeing is an error."""
    from rsd.datasets.vkitti2 import layout_encoding

    recorded = sidecar_encoding(path) or layout_encoding(path)
    if (
        given is not None
        and recorded is not None
        and given != recorded
        and path.suffix.lower() == ".png"
    ):
        raise RsdInputError(
            f"{path}: its sidecar {path.with_suffix('.json')} records the encoding {recorded.to_dict()}, "
            f"but the options say {given.to_dict()}; drop --depth-format/--depth-scale/--channel or fix the sidecar"
        )
    return given or recorded or DepthEncoding()


def add_scoring_options(p: argparse.ArgumentParser) -> None:
    """The protocol and record options of ``rsd eval`` and ``rsd kitti eval``."""
    p.add_argument(
        "--crop", choices=list(CROPS), default="garg", help="evaluation crop (default: garg)"
    )
    p.add_argument(
        "--min-depth",
        type=float,
        default=1e-3,
        metavar="M",
        help="valid gt > M metres (default: 1e-3)",
    )
    p.add_argument(
        "--max-depth",
        type=float,
        default=80.0,
        metavar="M",
        help="valid gt < M metres (default: 80)",
    )
    p.add_argument(
        "--align", choices=list(ALIGNMENTS), default=None,
        help="align each prediction to the ground truth on the valid pixels first: median (monodepth2's "
        "median scaling), lsq (scale + shift in depth) or lsq-disparity (scale + shift in 1/depth, as "
        "MiDaS / Depth Anything); required for relative predictions (default: none, metric)",
    )  # fmt: skip
    p.add_argument(
        "--pred-space", choices=["depth", "disparity"], default=None,
        help="what the prediction files hold: depth, or disparity-like 1/depth (monodepth2's pred_disps, "
        "Depth Anything); default: what their folder declares, else disparity with --align "
        "lsq-disparity and depth otherwise",
    )  # fmt: skip
    p.add_argument(
        "--resize-to-gt", action="store_true",
        help="resize predictions of another size to the ground truth's, bilinearly (as monodepth2), "
        "before --pred-space and --align; without it a size mismatch is an error",
    )  # fmt: skip
    p.add_argument(
        "--allow-pickle",
        action="store_true",
        help="load pickled object arrays in .npz stacks (monodepth2's gt_depths.npz); trusted files only",
    )
    add_depth_encoding_options(p)
    add_out(
        p,
        help="write config, per-frame rows and the aggregate to this JSON file",
        aliases=("--json",),
    )
    p.add_argument(
        "--confidence",
        type=float,
        default=0.95,
        help="confidence level of the intervals (default: 0.95)",
    )
    p.add_argument(
        "--n-boot", type=int, default=1000, metavar="N", help="bootstrap resamples (default: 1000)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap (default: 0)")


def check_scoring_options(args: argparse.Namespace, declared: Declaration | None = None) -> None:
    """Validate the options of :func:`add_scoring_options` before any frame is read; refuse
    relative predictions without ``--align``."""
    if not (0.0 < args.min_depth < args.max_depth):
        raise RsdInputError(
            f"expected 0 < --min-depth < --max-depth, got {args.min_depth:g} and {args.max_depth:g}"
        )
    check_range(
        args.confidence, name="--confidence", low=0.0, high=1.0, low_open=True, high_open=True
    )
    check_range(args.n_boot, name="--n-boot", low=1)
    encoding_from_args(args)
    if declared is not None and declared.kind == "relative" and args.align is None:
        raise RsdInputError(
            f"--pred {args.pred}: {declared.describe()}; metric metrics of relative (affine-invariant) "
            "maps are meaningless: give --align median, lsq or lsq-disparity"
        )
    if args.pred_space is None:  # what the files declare, else the space the alignment fits in
        if declared is not None and declared.space:
            args.pred_space = declared.space
        else:
            args.pred_space = ALIGNMENTS[args.align] if args.align is not None else "depth"


def score_frame(
    pred: NDArray[np.float32],
    gt: NDArray[np.float32],
    args: argparse.Namespace,
    *,
    name: str,
    pred_source: object,
    gt_source: object = "the ground truth",
) -> dict[str, Any]:
    """Bring one prediction to the ground truth (resize, space, alignment) and compute its metrics.

    Returns the metrics of :func:`rsd.metrics.compute`, plus ``align_scale``/``align_shift`` when
    ``--align`` is given.
    """
    if pred.shape != gt.shape:
        if not args.resize_to_gt:
            raise RsdInputError(
                f"frame {name!r}: prediction {pred_source} has shape {pred.shape} but ground truth "
                f"{gt_source} has shape {gt.shape} (use --resize-to-gt to resize predictions bilinearly, as monodepth2)"
            )
        pred = resize_bilinear(pred, gt.shape)
    fit: dict[str, float] = {}
    if args.align is not None:
        pred = to_space(pred, source=args.pred_space, target=ALIGNMENTS[args.align])
        pred, fit = align(pred, gt, method=args.align, crop=args.crop, min_depth=args.min_depth,
                          max_depth=args.max_depth)  # fmt: skip
    else:
        pred = to_space(pred, source=args.pred_space, target="depth")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EmptyFrameWarning)  # counted and reported by the caller
        metrics = compute(
            pred, gt, crop=args.crop, min_depth=args.min_depth, max_depth=args.max_depth
        )
    if fit:
        metrics = {**metrics, "align_scale": fit["scale"], "align_shift": fit["shift"]}
    return metrics


def read_pred(
    path: Path, args: argparse.Namespace, encoding: DepthEncoding | None
) -> NDArray[np.float32]:
    """One prediction file; relative and disparity maps keep their negative values for alignment."""
    keep = args.align is not None
    return read_depth(
        path, negative="keep" if keep else "zero", encoding=file_encoding(path, encoding)
    )
