"""Scoring of one prediction: the regions of a frame, the metric rows, the distance curve.

A prediction (pseudo-label, metric teacher, relative-teacher oracle or student) is scored
against each ground truth of the suite (:func:`ground_truths`) over its regions
(:func:`region_masks`: ``all``, ``clean``, ``class:<name>``, ``band:<lo>-<hi>``) with
:func:`rsd.metrics.compute`, and, for the ground truths of ``breakdown_gt`` when the suite sets
``evaluation.curve_bin_m``, with AbsRel per bin of ground-truth depth (``bin:<lo>-<hi>``, one
:func:`rsd.metrics.compute_by_label` pass). Every value is an ordinary ``metrics`` row; an
undefined value (no valid pixel in the region) is NULL.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from rsd.bench._stage_io import Rows, load_npy, rendered_drive
from rsd.bench.tasks import StageContext
from rsd.results.names import BAND_PREFIX, BIN_PREFIX, CURVE_METRIC, distance_region

__all__ = [
    "CURVE_METRIC",
    "Regions",
    "curve_edges",
    "evaluate_prediction",
    "ground_truths",
    "oracle_prediction",
    "region_masks",
    "score_prediction",
    "score_regions",
]

#: The scored regions of each ground truth, ``{gt: [(region, mask or None), ...]}``.
Regions = dict[str, list[tuple[str, NDArray[np.bool_] | None]]]


def _regions(
    gt: NDArray[np.float32],
    semantics: NDArray[np.uint8],
    classes: Iterable[str],
    bands: Iterable[Sequence[float]],
    clean: NDArray[np.bool_] | None = None,
) -> list[tuple[str, NDArray[np.bool_] | None]]:
    from rsd.classes import CLASS_NAMES

    ids = {name: cid for cid, name in CLASS_NAMES.items()}
    out: list[tuple[str, NDArray[np.bool_] | None]] = [("all", None)]
    if (
        clean is not None
    ):  # pixels the relative teacher did not corrupt: robustness without the damage
        out.append(("clean", clean))
    out += [(f"class:{name}", semantics == ids[name]) for name in classes]
    for lo, hi in bands:
        out.append((distance_region(BAND_PREFIX, lo, hi), (gt >= lo) & (gt < hi)))
    return out


def region_masks(
    gts: Mapping[str, NDArray[np.float32]],
    semantics: NDArray[np.uint8],
    *,
    params: Mapping[str, Any],
    clean: NDArray[np.bool_] | None = None,
) -> Regions:
    """The scored regions of each ground truth, ``{gt: [(region, mask or None), ...]}``: ``all``,
    ``clean`` (with ``clean``), and for ``params["breakdown_gt"]`` the classes and distance bands."""
    out = {}
    for gt_name, gt in gts.items():
        regions = _regions(gt, semantics, params["classes"], params["bands"], clean)
        if gt_name not in params["breakdown_gt"]:
            regions = regions[: 1 if clean is None else 2]
        out[gt_name] = regions
    return out


def curve_edges(bin_m: float, max_m: float) -> NDArray[np.float64]:
    """The edges ``0, bin_m, 2·bin_m, ..., max_m`` (m) of the distance curve's bins.

    ``max_m`` is a whole number of bins (the suite parser checks it, to 1e-9 of a bin).
    """
    return np.arange(round(max_m / bin_m) + 1, dtype=np.float64) * bin_m


def _curve_rows(
    pred: NDArray[np.floating],
    gt: NDArray[np.float32],
    curve: Sequence[float],
    *,
    crop: str,
    base: Mapping[str, Any],
) -> list[dict[str, Any]]:
    """``bin:<lo>-<hi>`` rows of AbsRel per bin of ``gt`` (``curve`` = [bin m, max m]), one pass.

    Bin ``k`` is ``edges[k] <= gt < edges[k + 1]``, the mask a ``band:`` region has; the bin
    index of every pixel goes to :func:`rsd.metrics.compute_by_label` (one ``np.bincount`` per
    term over the valid pixels, equal to :func:`rsd.metrics.compute` with the bin as its mask).
    """
    from rsd.metrics import compute_by_label

    edges = curve_edges(float(curve[0]), float(curve[1]))
    # searchsorted: edges[k - 1] <= gt < edges[k], so bin k - 1; -1 and len(edges) - 1 are no bin
    labels = np.searchsorted(edges, gt, side="right") - 1
    # one family of regions (an int n_labels): one dict per bin
    per_bin = cast(
        list[dict[str, float]], compute_by_label(pred, gt, labels, edges.size - 1, crop=crop)
    )
    values = [float(m[CURVE_METRIC]) for m in per_bin]
    return [
        {**base, "region": distance_region(BIN_PREFIX, lo, hi), "metric": CURVE_METRIC,
         "value": None if math.isnan(v) else v}
        for lo, hi, v in zip(edges[:-1], edges[1:], values, strict=True)
    ]  # fmt: skip


def score_regions(
    pred: NDArray[np.floating],
    gts: Mapping[str, NDArray[np.float32]],
    regions: Regions,
    *,
    identity: Mapping[str, Any],
    params: Mapping[str, Any],
) -> list[dict[str, Any]]:
    """Metric rows of one prediction against the ground truths ``gts`` over their ``regions``
    (:func:`region_masks`, built once per frame). Undefined metrics (no valid pixel) are NULL.

    With ``params["curve"]`` (``[bin m, max m]``) and ``abs_rel`` among ``params["metrics"]``,
    the ground truths of ``params["breakdown_gt"]`` also get one ``bin:<lo>-<hi>`` AbsRel row per
    bin of their depth (:func:`rsd.metrics.compute_by_label`: :func:`rsd.metrics.compute`'s crop,
    validity and clipping).
    """
    from rsd.metrics import EmptyFrameWarning, compute

    keep = set(params["metrics"])
    curve = params.get("curve") if CURVE_METRIC in keep else None
    rows = []
    for gt_name, gt_regions in regions.items():
        gt = gts[gt_name]
        for region, mask in gt_regions:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", EmptyFrameWarning)
                values = compute(pred, gt, crop=params["crop"], mask=mask)
            for metric, value in values.items():
                if metric not in keep:
                    continue
                v = float(value)
                rows.append({**identity, "gt": gt_name, "region": region, "metric": metric,
                             "value": None if math.isnan(v) else v})  # fmt: skip
        if curve and gt_name in params["breakdown_gt"]:
            base = {**identity, "gt": gt_name}
            rows += _curve_rows(pred, gt, curve, crop=params["crop"], base=base)
    return rows


def score_prediction(
    pred: NDArray[np.floating],
    gts: Mapping[str, NDArray[np.float32]],
    semantics: NDArray[np.uint8],
    *,
    identity: Mapping[str, Any],
    params: Mapping[str, Any],
    clean: NDArray[np.bool_] | None = None,
) -> list[dict[str, Any]]:
    """Metric rows of one prediction against every ground truth, overall and per region.

    ``identity`` fills the rows' frame_id, subject, method, space, fit_region, outlier_model,
    outlier_rate. With ``clean`` (pixels that are not relative-teacher outliers), a ``clean`` region
    is scored for every ground truth. Undefined metrics (no valid pixel in a region) are NULL.
    """
    regions = region_masks(gts, semantics, params=params, clean=clean)
    return score_regions(pred, gts, regions, identity=identity, params=params)


def ground_truths(
    drive: Any, index: int, names: Sequence[str], sensors: Sequence[Path]
) -> dict[str, NDArray[np.float32]]:
    """The ground truths ``names`` of frame ``index``: ``exact`` (the drive's rendered depth) or
    ``lidar_<mode>`` (the sensors task's scan, from the one folder of ``sensors``), float32 m."""
    out = {}
    for name in names:
        if name == "exact":
            out[name] = np.asarray(drive.read_depth(index), dtype=np.float32)
        else:
            mode = name[len("lidar_") :]
            (folder,) = sensors
            out[name] = load_npy(folder / f"lidar_{mode}.npy")
    return out


def oracle_prediction(
    relative: NDArray[np.float32], truth: Mapping[str, Any]
) -> NDArray[np.float32]:
    """The relative teacher mapped through the inverse of its true affine map (0 where not positive)."""
    target = relative.astype(np.float64) * float(truth["scale"]) + float(truth["shift"])
    if truth["space"] == "disparity":
        with np.errstate(divide="ignore"):
            target = np.where(target > 0, 1.0 / np.where(target > 0, target, 1.0), 0.0)
    return np.where(np.isfinite(target) & (target > 0), target, 0.0).astype(np.float32)


def evaluate_prediction(ctx: StageContext) -> Rows:
    """Metric rows of one prediction (pseudo-label, metric teacher, or relative-teacher oracle)."""
    p = ctx.params
    pred_dir = ctx.input("prediction")
    space = p["space"]
    if p["subject"] == "pseudo_label":
        pred = load_npy(pred_dir / "label.npy")
    elif p["subject"] == "teacher_metric":
        pred = load_npy(pred_dir / "metric.npy")
    else:
        truth = json.loads((pred_dir / "truth.json").read_text(encoding="utf-8"))
        if truth.get("scale") is None:  # a teacher without a known true map has no oracle
            return {"metrics": []}
        pred = oracle_prediction(load_npy(pred_dir / "relative.npy"), truth)
        space = truth["space"]
    drive = rendered_drive(ctx.input("render"))
    sensors = ctx.inputs("sensors") if "sensors" in ctx.spec.input_dirs else []
    gts = ground_truths(drive, p["index"], p["gt"], sensors)
    identity = {
        "frame_id": p["frame_id"], "subject": p["subject"], "method": p["method"], "space": space,
        "fit_region": p.get("fit_region", "-"),
        "outlier_model": p["outlier_model"], "outlier_rate": p["outlier_rate"],
    }  # fmt: skip
    clean = None
    if p["outlier_model"] != "none" and "relative" in ctx.spec.input_dirs:
        clean = ~load_npy(ctx.input("relative") / "outliers.npy")
    rows = score_prediction(
        pred, gts, drive.read_semantics(p["index"]), identity=identity, params=p, clean=clean
    )
    return {"metrics": rows}
