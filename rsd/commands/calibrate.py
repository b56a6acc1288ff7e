"""``rsd calibrate``: metric pseudo-labels from a metric and a relative teacher (scale-shift fit)."""

from __future__ import annotations

import argparse
import statistics
import sys
import warnings
from pathlib import Path
from typing import Any

from rsd import __version__
from rsd._progress import progress
from rsd._validate import RsdInputError
from rsd.calib import (
    DEFAULT_SPACE,
    FIT_REGIONS,
    METHODS,
    SPACES,
    CalibrationFallbackWarning,
    CalibrationOptions,
    calibrate,
)
from rsd.commands._common import add_command, add_out
from rsd.commands._declared import Declaration, declaration
from rsd.commands._frames import pair_inputs
from rsd.commands._scoring import add_depth_encoding_options, encoding_from_args, file_encoding
from rsd.io import DEPTH_FORMATS, DepthEncoding, read_depth, write_depth, write_json_atomic

__all__ = ["register", "run"]

_FORMATS = [ext.lstrip(".") for ext in DEPTH_FORMATS]

#: A fit below this inlier fraction is flagged as suspect (the relative map hardly fits the metric one).
MIN_INLIER_FRACTION = 0.10


#: The defaults the flags show (one place owns them: :mod:`rsd.calib.options`).
_D = CalibrationOptions()


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "calibrate",
        help="calibrate relative depth to metric scale (pseudo-labels + JSON sidecars)",
        description=(
            "Fit a scale and shift that map the relative teacher's output onto the metric "
            "teacher's depth (robustly, on support pixels, as chosen by --method), apply it, and "
            "write the metric pseudo-label plus a JSON sidecar (scale, shift, inlier fraction, "
            "method, space, seed). Give two files, or two folders of frames matched by file "
            "stem. Depth files: .exr (float32 'Z'), .png (KITTI uint16, depth·256), .npy. The "
            "relative map may hold negative values; NaN/inf in it is an error, in the metric "
            "map it becomes 0 (invalid) with a warning."
        ),
        example=(
            "rsd calibrate --metric teacher/metric --relative teacher/relative "
            "--method masked_ransac --space disparity --out runs/pseudo --format png"
        ),
    )
    p.add_argument(
        "--metric",
        type=Path,
        required=True,
        metavar="M",
        help="metric teacher depth: a file or a folder",
    )
    p.add_argument(
        "--relative",
        type=Path,
        required=True,
        metavar="R",
        help="relative teacher output: a file, or a folder with the same frame names",
    )
    p.add_argument(
        "--method",
        choices=list(METHODS.names()),
        default=_D.method,
        metavar="METHOD",
        help="calibration method; one of: "
        + ", ".join(METHODS.names())
        + f" (default: {_D.method})",
    )
    p.add_argument(
        "--space",
        choices=list(SPACES.names()),
        default=None,
        help="fit space: depth (d = s·rel + t) or disparity (1/d = s·rel + t) (default: the space the "
        f"relative teacher declares in teacher.json / run.json / predict.json, else {DEFAULT_SPACE}); "
        "a --space that contradicts the declaration is refused",
    )
    p.add_argument(
        "--fit-region",
        choices=[r for r in FIT_REGIONS if not FIT_REGIONS[r].oracle],
        default=_D.fit_region,
        help="pixels a fit may use: uncapped (default: drop pixels where the metric teacher is at "
        "--metric-cap, i.e. sky and far range), all (every pixel both teachers give a value for, the "
        "paper's literal Ω); the support percentiles are taken over the region",
    )
    p.add_argument(
        "--metric-cap",
        type=float,
        default=_D.metric_cap,
        metavar="M",
        help=f"the metric teacher's maximum depth in metres, for --fit-region uncapped (default: {_D.metric_cap:g})",
    )
    p.add_argument(
        "--ignore-declared-space",
        action="store_true",
        help="fit in --space although the relative input declares another space (warns)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=_D.seed,
        help=f"seed of the sampling estimators (default: {_D.seed})",
    )
    add_out(
        p,
        help="output file (format from its extension) or, for folders, output folder (default for "
        "a teacher run folder DRIVE/teachers/NAME/RUN: DRIVE/labels/METHOD, where 'rsd train --labels "
        "METHOD' reads)",
    )
    p.add_argument(
        "--format",
        choices=_FORMATS,
        default=None,
        help="output format for folders (default: exr); for a single file it must match --out",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="T",
        help="inlier threshold in the space's unit (default: 0.1 m in depth, 0.1 1/m in disparity: the paper's 0.1, under which RANSAC ≈ least squares; 0.001-0.01 1/m for a robust fit)",
    )
    p.add_argument(
        "--iterations",
        type=int,
        default=_D.fit.iterations,
        metavar="N",
        help=f"RANSAC hypotheses (default: {_D.fit.iterations})",
    )
    p.add_argument(
        "--sample-size",
        type=int,
        default=_D.fit.sample_size,
        metavar="S",
        help=f"points per hypothesis (default: {_D.fit.sample_size})",
    )
    p.add_argument(
        "--low",
        type=float,
        default=_D.low,
        help=f"percentile support: lower percentile (default: {_D.low:g})",
    )
    p.add_argument(
        "--high",
        type=float,
        default=_D.high,
        help=f"percentile support: upper percentile (default: {_D.high:g})",
    )
    p.add_argument(
        "--png-overflow",
        choices=["clip", "raise"],
        default="clip",
        help="PNG output: depths above 255.996 m are clipped with a warning, or fail (default: clip)",
    )
    p.add_argument(
        "--allow-unmatched",
        action="store_true",
        help="with folders: calibrate the common frames and report the others, instead of failing",
    )
    add_depth_encoding_options(p)
    p.set_defaults(func=run)


def check_declarations(args: argparse.Namespace) -> Declaration | None:
    """Refuse inputs whose declared kind or space contradicts the options (before any fit)."""
    metric = declaration(args.metric)
    if metric is not None and metric.kind == "relative":
        raise RsdInputError(f"--metric {args.metric}: {metric.describe()}; expected metric depth")
    relative = declaration(args.relative)
    if args.space is None:  # the declared space, else the protocol's default
        args.space = (
            relative.space if relative is not None and relative.space is not None else DEFAULT_SPACE
        )
    if relative is None:
        return None
    if relative.kind == "metric":
        print(
            f"warning: --relative {args.relative} is {relative.describe()}; calibrating it anyway",
            file=sys.stderr,
        )
    elif relative.space is not None and relative.space != args.space:
        message = (
            f"--relative {args.relative} is {relative.describe()}, but --space is {args.space}: a fit in "
            f"the wrong space gives nonsense (e.g. a negative scale and a few % inliers)"
        )
        if not args.ignore_declared_space:
            raise RsdInputError(
                f"{message}; use --space {relative.space} (or --ignore-declared-space)"
            )
        print(
            f"WARNING: {message}; fitting in {args.space} as asked (--ignore-declared-space)",
            file=sys.stderr,
        )
    return relative


def suspect_fit(scale: float | None, inlier_fraction: float | None) -> list[str]:
    """Why a fit is not to be trusted: a negative scale, or fewer than 10 % inliers."""
    reasons = []
    if scale is not None and scale < 0:
        reasons.append(f"negative scale {scale:.4g}")
    if inlier_fraction is not None and inlier_fraction < MIN_INLIER_FRACTION:
        reasons.append(f"inlier fraction {inlier_fraction:.3f} < {MIN_INLIER_FRACTION:.2f}")
    return reasons


def _output_paths(args: argparse.Namespace, folder: bool) -> tuple[Path, str]:
    """The output folder or file, and the output extension."""
    if folder:
        if args.out.exists() and not args.out.is_dir():
            raise RsdInputError(
                f"--out {args.out}: expected a folder for folder inputs, found a file"
            )
        return args.out, "." + (args.format or "exr")
    ext = args.out.suffix.lower()
    if ext not in DEPTH_FORMATS:
        raise RsdInputError(
            f"--out {args.out}: expected a depth file name ending in {', '.join(DEPTH_FORMATS)}, got {ext or 'no extension'!r}"
        )
    if args.format is not None and "." + args.format != ext:
        raise RsdInputError(f"--format {args.format} does not match --out {args.out}")
    return args.out, ext


def default_out(relative: Path, method: str) -> Path:
    """``DRIVE/labels/METHOD`` for a relative teacher run folder ``DRIVE/teachers/NAME/RUN``."""
    parts = relative.resolve().parts
    if relative.is_dir() and len(parts) >= 4 and parts[-3] == "teachers":
        return Path(*parts[:-3]) / "labels" / method
    raise RsdInputError(
        f"--out: give an output file or folder (a default exists only for --relative DRIVE/teachers/NAME/RUN, "
        f"got {relative})"
    )


def run(args: argparse.Namespace) -> int:
    if args.out is None:
        args.out = default_out(args.relative, args.method)
    encoding = encoding_from_args(args)
    declared = check_declarations(args)
    pairs = pair_inputs(
        args.metric, args.relative, left_flag="--metric", right_flag="--relative",
        allow_unmatched=args.allow_unmatched,
    )  # fmt: skip
    out, ext = _output_paths(args, pairs.folder)
    options = {
        "threshold": args.threshold,
        "iterations": args.iterations,
        "sample_size": args.sample_size,
        "low": args.low,
        "high": args.high,
        "fit_region": args.fit_region,
        "metric_cap": args.metric_cap,
        "method": args.method,
        "space": args.space,
        "seed": args.seed,
    }
    opts = CalibrationOptions.from_mapping(options)  # every flag checked before the first frame
    items = pairs.pairs
    iterator = progress(items, desc="calibrate", total=len(items)) if pairs.folder else iter(items)
    fallbacks: list[str] = []
    suspects: list[str] = []
    scales: list[float] = []
    inliers: list[float] = []
    for name, metric_path, relative_path in iterator:
        metric = read_depth(metric_path, encoding=file_encoding(metric_path, encoding))
        relative = read_depth(
            relative_path,
            nonfinite="raise",
            negative="keep",
            encoding=file_encoding(relative_path, encoding),
        )
        if metric.shape != relative.shape:
            raise RsdInputError(
                f"frame {name!r}: metric depth {metric_path} has shape {metric.shape} but relative "
                f"{relative_path} has shape {relative.shape}"
            )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationFallbackWarning)
            result = calibrate(metric, relative, opts)
        for w in caught:  # fallbacks are summarised below; pass any other warning on
            if not issubclass(w.category, CalibrationFallbackWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        depth_path = out / f"{name}{ext}" if pairs.folder else out
        if depth_path.resolve() in (metric_path.resolve(), relative_path.resolve()):
            raise RsdInputError(f"--out {args.out}: would overwrite the input {depth_path}")
        write_depth(depth_path, result.depth, png_overflow=args.png_overflow)
        summary = result.summary()
        summary.pop("timings", None)  # wall-clock times would make equal runs differ byte-wise
        suspect = suspect_fit(result.scale, result.inlier_fraction)
        if suspect:
            suspects.append(f"{name} ({', '.join(suspect)})")
        sidecar = {
            "frame": name,
            "kind": "metric",
            "depth_encoding": DepthEncoding().to_dict(),
            "suspect": suspect,
            "relative_declared": None
            if declared is None
            else {"kind": declared.kind, "space": declared.space},
            "metric": str(metric_path),
            "relative": str(relative_path),
            "output": str(depth_path),
            **summary,
            "seed": args.seed,
            "options": {k: v for k, v in options.items() if k != "threshold"},
            "rsd_version": __version__,
        }
        write_json_atomic(depth_path.with_suffix(".json"), sidecar)
        if result.fallback:
            fallbacks.append(f"{name} ({result.reason})")
        if result.scale is not None:
            scales.append(result.scale)
        if result.inlier_fraction is not None:
            inliers.append(result.inlier_fraction)

    n = len(items)
    where = f"{out}/" if pairs.folder else str(out)
    line = f"calibrated {n} frame{'s' if n != 1 else ''} with {args.method} in {args.space} space -> {where}"
    if scales:
        line += f"; median scale {statistics.median(scales):.6g}"
    if inliers:
        line += f", median inlier fraction {statistics.median(inliers):.3f}"
    print(line)
    if suspects:
        shown = "; ".join(suspects[:10]) + (" …" if len(suspects) > 10 else "")
        print(
            f"WARNING: {len(suspects)} of {n} fit(s) look wrong (flagged 'suspect' in their sidecars): {shown}. "
            "Is --space the space the relative teacher is affine in?",
            file=sys.stderr,
        )
    if fallbacks:
        shown = "; ".join(fallbacks[:10]) + (" …" if len(fallbacks) > 10 else "")
        print(
            f"warning: {len(fallbacks)} frame(s) fell back to the metric teacher's map: {shown}",
            file=sys.stderr,
        )
    return 0
