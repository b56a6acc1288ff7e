"""Scoring of one prediction: the regions of a frame, the metric rows, the distance curve.

A prediction (pseudo-label, metric teacher, relative-teacher oracle or student) is scored
against each ground truth of the suite (:func:`ground_truths`) over its regions
(:func:`region_masks`): ``all`` and ``clean``, and for the ground truths of ``breakdown_gt`` the
classes (``class:<name>``), the distance bands (``band:<lo>-<hi>``) and, when the suite sets
``evaluation.curve_bin_m``, AbsRel per bin of ground-truth depth (``bin:<lo>-<hi>``), all three
families in one pass (overlapping bands fall back to one mask each). Every value is an ordinary
``metrics`` row; an undefined value (no valid pixel in the region) is NULL.

A prediction's per-pixel error terms (:class:`rsd.metrics.PixelErrors`: the ratio, the relative
and squared errors, the log error) are computed once per ground truth on its ``all`` pixels,
which are found once per frame (:func:`rsd.metrics.valid_pixels`); ``clean`` takes its terms from
them (:meth:`~rsd.metrics.ValidPixels.within`), and the families sum them per region
(:meth:`~rsd.metrics.PixelErrors.by_partition`, only the sums of the metrics a family keeps: the
curve's bins AbsRel alone), ``all`` and ``clean`` equal to their own :func:`rsd.metrics.compute`
call to the bit, the families to :func:`rsd.metrics.compute_by_label` to the bit (and to
``compute`` on each region's mask: counts exact, the rest to float64 rounding, as
:mod:`rsd.metrics.partition` sums them; a ground truth's joint cells are built once per frame,
:attr:`GtRegions.partition`). Cost per prediction against 3 ground truths (9 metrics,
8 classes, 4 bands, 40 bins, a ``clean`` region; ``bench/perf_scoring.py``, 2-CPU VM, 2026-12-17,
five alternating pairs with 876ca4d): 15.5–17.2 → 9.9–10.9 ms at 1242×375 (−5.8 ms [−6.4, −5.2]
paired) and 3.7–3.9 → 2.5–2.8 ms at 621×188 against one pass per family and term (on a
``standard`` frame's labels, profiled: the families' part 7.3 → 2.9 ms of a label's 16.3 → 12.6 ms).
"""

from __future__ import annotations

import itertools
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rsd.bench._stage_io import Rows, load_npy, rendered_drive
from rsd.bench.tasks import StageContext
from rsd.results.names import BAND_PREFIX, BIN_PREFIX, CURVE_METRIC, distance_region

if TYPE_CHECKING:
    from rsd.metrics import ValidPixels
    from rsd.metrics.partition import LabelPartition

__all__ = [
    "CURVE_METRIC",
    "GtRegions",
    "RegionFamily",
    "Regions",
    "curve_edges",
    "evaluate_prediction",
    "ground_truths",
    "oracle_prediction",
    "region_masks",
    "score_prediction",
    "score_regions",
]


@dataclass(frozen=True)
class RegionFamily:
    """Disjoint regions of one frame as one label map: pixel ``labels == k`` is in ``names[k]``
    (a label outside ``0 … len(names) − 1``: in none); scored in one
    :meth:`rsd.metrics.PixelErrors.by_label` pass. ``labels`` has a value per pixel of the frame
    (shape (H, W)) as built, then, in :class:`GtRegions`, a region index per valid pixel of the
    ground truth (:func:`rsd.metrics.region_index`).
    ``metrics``: the metrics kept (None: all)."""

    names: tuple[str, ...]
    labels: NDArray[np.int64]
    metrics: frozenset[str] | None = None


@dataclass(frozen=True)
class GtRegions:
    """The scored regions of one ground truth, found once per frame: ``masks`` (``all`` first, then
    ``clean`` and any region that overlaps another of its family) as valid pixels
    (:func:`rsd.metrics.valid_pixels` for ``all``, :meth:`~rsd.metrics.ValidPixels.within` it for
    the others), and the ``families`` with their labels per valid pixel of ``all``. A prediction's
    per-pixel error terms are computed once on ``all`` (:func:`rsd.metrics.pixel_errors`) and every
    region is scored from them: each equal to :func:`rsd.metrics.compute` with its mask bit for
    bit, the families to :func:`rsd.metrics.compute_by_label`, summed over :attr:`partition`
    (their joint cells, :class:`rsd.metrics.partition.LabelPartition`)."""

    masks: tuple[tuple[str, ValidPixels], ...]
    families: tuple[RegionFamily, ...] = ()

    @cached_property
    def partition(self) -> LabelPartition:
        """The families' joint cells, built on first use and kept with these regions (once per
        frame, for every prediction scored on them)."""
        from rsd.metrics.partition import LabelPartition

        fams = self.families
        return LabelPartition.of(
            [f.labels for f in fams],
            [len(f.names) for f in fams],
            metrics=[f.metrics for f in fams],
        )


#: The scored regions of each ground truth, ``{gt: GtRegions}`` (:func:`region_masks`).
Regions = dict[str, GtRegions]


def _class_family(
    semantics: NDArray[np.uint8], classes: Sequence[str]
) -> RegionFamily | list[tuple[str, NDArray[np.bool_]]]:
    from rsd.classes import CLASS_NAMES

    ids = {name: cid for cid, name in CLASS_NAMES.items()}
    names = [f"class:{name}" for name in classes]
    if len(set(classes)) != len(classes):  # a class listed twice: one mask per entry
        return [(n, semantics == ids[c]) for n, c in zip(names, classes, strict=True)]
    lut = np.full(256, -1, dtype=np.int64)
    for k, name in enumerate(classes):
        lut[ids[name]] = k
    return RegionFamily(tuple(names), lut[semantics])


def _band_family(
    gt: NDArray[np.float32], bands: Sequence[Sequence[float]]
) -> RegionFamily | list[tuple[str, NDArray[np.bool_]]]:
    """The bands ``lo <= gt < hi`` as one family when they do not overlap, else one mask each."""
    ordered = sorted((float(lo), float(hi)) for lo, hi in bands)
    disjoint = all(lo < hi for lo, hi in ordered) and all(
        a[1] <= b[0] for a, b in itertools.pairwise(ordered)
    )
    names = [distance_region(BAND_PREFIX, lo, hi) for lo, hi in ordered]
    if not disjoint:
        return [(n, (gt >= lo) & (gt < hi)) for n, (lo, hi) in zip(names, ordered, strict=True)]
    los = np.array([lo for lo, _ in ordered])
    his = np.array([hi for _, hi in ordered])
    k = np.searchsorted(los, gt, side="right") - 1  # the last band starting at or below gt
    inside = (k >= 0) & (gt < his[np.clip(k, 0, len(his) - 1)])
    return RegionFamily(tuple(names), np.where(inside, k, -1).astype(np.int64))


def _curve_family(gt: NDArray[np.float32], curve: Sequence[float]) -> RegionFamily:
    """``bin:<lo>-<hi>`` AbsRel per bin of ``gt`` (``curve`` = [bin m, max m]): bin ``k`` is
    ``edges[k] <= gt < edges[k + 1]``, the mask a ``band:`` region has."""
    edges = curve_edges(float(curve[0]), float(curve[1]))
    # searchsorted: edges[k - 1] <= gt < edges[k], so bin k - 1; -1 and len(edges) - 1 are no bin
    labels = (np.searchsorted(edges, gt, side="right") - 1).astype(np.int64)
    names = tuple(distance_region(BIN_PREFIX, lo, hi) for lo, hi in itertools.pairwise(edges))
    return RegionFamily(names, labels, frozenset({CURVE_METRIC}))


def _family_or_masks(
    made: RegionFamily | list[tuple[str, NDArray[np.bool_]]],
    masks: list[tuple[str, NDArray[np.bool_] | None]],
    families: list[RegionFamily],
) -> None:
    if isinstance(made, RegionFamily):
        families.append(made)
    else:
        masks.extend(made)


def region_masks(
    gts: Mapping[str, NDArray[np.float32]],
    semantics: NDArray[np.uint8],
    *,
    params: Mapping[str, Any],
    clean: NDArray[np.bool_] | None = None,
) -> Regions:
    """The scored regions of each ground truth (built once per frame): ``all``, ``clean`` (with
    ``clean``: pixels the relative teacher did not corrupt), and for ``params["breakdown_gt"]`` the
    classes, the distance bands and, with ``params["curve"]`` and ``abs_rel`` among the metrics,
    the curve's bins (:class:`GtRegions`)."""
    curve = params.get("curve") if CURVE_METRIC in set(params["metrics"]) else None
    out = {}
    for gt_name, gt in gts.items():
        masks: list[tuple[str, NDArray[np.bool_] | None]] = [("all", None)]
        if clean is not None:
            masks.append(("clean", clean))
        families: list[RegionFamily] = []
        if gt_name in params["breakdown_gt"]:
            if params["classes"]:  # a suite may list none (the default): no class rows
                _family_or_masks(_class_family(semantics, list(params["classes"])), masks, families)
            if params["bands"]:
                _family_or_masks(_band_family(gt, list(params["bands"])), masks, families)
            if curve:
                families.append(_curve_family(gt, curve))
        from rsd.metrics import region_index, valid_pixels

        everything = valid_pixels(gt, crop=params["crop"])
        found = tuple(
            (name, everything if m is None else everything.within(m)) for name, m in masks
        )
        at_valid = tuple(
            RegionFamily(
                f.names,
                region_index(f.labels.ravel().take(everything.index), len(f.names)),
                f.metrics,
            )
            for f in families
        )
        out[gt_name] = GtRegions(found, at_valid)
    return out


def curve_edges(bin_m: float, max_m: float) -> NDArray[np.float64]:
    """The edges ``0, bin_m, 2·bin_m, ..., max_m`` (m) of the distance curve's bins.

    ``max_m`` is a whole number of bins (the suite parser checks it, to 1e-9 of a bin).
    """
    return np.arange(round(max_m / bin_m) + 1, dtype=np.float64) * bin_m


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

    The prediction's per-pixel error terms are computed once per ground truth, on its ``all``
    pixels (:func:`rsd.metrics.pixel_errors`); ``all`` and ``clean`` (and any overlapping region)
    are reduced from them (the values of :func:`rsd.metrics.compute` with their masks, to the
    bit), and a ground truth's families of disjoint regions (classes, bands, the curve's bins) are
    one :meth:`~rsd.metrics.PixelErrors.by_label` pass over the same terms (the values of
    :func:`rsd.metrics.compute_by_label`, to the bit; equal to :func:`rsd.metrics.compute` on each
    region's mask up to float64 summation order, below 1e-12 relative).
    """
    from rsd.metrics import EmptyFrameWarning, compute_within, pixel_errors

    keep = set(params["metrics"])
    rows: list[dict[str, Any]] = []

    def add(gt_name: str, region: str, values: Mapping[str, float | int], only: Any) -> None:
        for metric, value in values.items():
            if metric not in keep or (only is not None and metric not in only):
                continue
            v = float(value)
            rows.append({**identity, "gt": gt_name, "region": region, "metric": metric,
                         "value": None if math.isnan(v) else v})  # fmt: skip

    for gt_name, gt_regions in regions.items():
        (first, everything), *others = gt_regions.masks
        errors = pixel_errors(pred, everything)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EmptyFrameWarning)
            add(gt_name, first, errors.metrics(), None)
            for region, pixels in others:
                add(gt_name, region, compute_within(errors, pixels), None)
        if gt_regions.families:
            fams = gt_regions.families
            per_family = errors.by_partition(gt_regions.partition, keep=keep)
            for family, values in zip(fams, per_family, strict=True):
                for region, region_values in zip(family.names, values, strict=True):
                    add(gt_name, region, region_values, family.metrics)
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
    drive: Any,
    index: int,
    names: Sequence[str],
    sensors: Sequence[Path],
    *,
    depth: NDArray[np.float32] | None = None,
) -> dict[str, NDArray[np.float32]]:
    """The ground truths ``names`` of frame ``index``: ``exact`` (the drive's rendered depth;
    ``depth`` when the caller has read it) or ``lidar_<mode>`` (the sensors task's scan, from the
    one folder of ``sensors``), float32 m."""
    out = {}
    for name in names:
        if name == "exact":
            exact = drive.read_depth(index) if depth is None else depth
            out[name] = np.asarray(exact, dtype=np.float32)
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
