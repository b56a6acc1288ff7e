"""KITTI depth metrics: the Eigen/Garg evaluation protocol, per frame and aggregated over frames.

Protocol (as monodepth2, BTS, ZoeDepth, Marigold and Depth Anything V2 evaluate KITTI):

1. Crop: keep the pixels inside the crop window (``garg`` by default, see :data:`CROPS`).
2. Valid: a pixel counts when ``min_depth < gt < max_depth`` (defaults 1e-3 and 80 m), it lies
   inside the crop and, if given, inside the caller's extra ``mask``. Ground truth 0 (no LiDAR
   return), NaN and inf are therefore never valid.
3. Clip: predictions are clipped to ``[min_depth, max_depth]`` (so a 0 or a huge prediction is
   scored as the nearest or farthest allowed depth, not dropped).
4. Metrics per frame on the valid pixels (:func:`compute`), then the plain mean over frames with
   bootstrap percentile intervals (:func:`aggregate`).

Crop bounds are integers computed as monodepth2 does: ``top = int(f_top·H)``, ``bottom =
int(f_bottom·H)``, ``left = int(f_left·W)``, ``right = int(f_right·W)`` (truncation), and the crop
keeps rows ``top ≤ r < bottom`` and columns ``left ≤ c < right``. At KITTI's 375×1242:

========  ===================  ===================
crop      rows                 columns
========  ===================  ===================
garg      153 … 370 (218 rows)  44 … 1196 (1153 cols)
eigen     124 … 341 (218 rows)  44 … 1196 (1153 cols)
none      0 … 374              0 … 1241
========  ===================  ===================

Note that monodepth2 calls the Garg crop "eigen"; BTS/ZoeDepth's ``eigen_crop`` is rsd's ``eigen``.

Protocols for predictions that are not metric depth at the ground truth's size (used by
``rsd eval --resize-to-gt --pred-space --align``): :func:`resize_bilinear` resizes a map as
monodepth2's ``cv2.resize`` (bilinear, pixel centres at +0.5); :func:`to_space` turns depth into
disparity (1/d) or back; :func:`align` applies one of :data:`ALIGNMENTS` on the valid pixels:
``median`` (monodepth2's median scaling, depth·median(gt)/median(pred)), ``lsq`` (least-squares
scale and shift in depth) or ``lsq-disparity`` (least-squares scale and shift in disparity, as
MiDaS and Depth Anything evaluate affine-invariant disparity; the aligned disparity is capped
below at 1/max_depth before inversion).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_array, check_choice, check_range
from rsd.crops import CROPS, crop_bounds, crop_mask, register_crop

__all__ = [
    "ALIGNMENTS",
    "CROPS",
    "METRIC_KEYS",
    "EmptyFrameWarning",
    "PairedDifference",
    "aggregate",
    "align",
    "compute",
    "compute_by_label",
    "crop_bounds",
    "crop_mask",
    "paired_bootstrap",
    "register_crop",
    "resize_bilinear",
    "silog_dav2",
    "to_space",
    "valid_mask",
]

#: The metrics :func:`compute` returns, in table order (``n_valid`` comes with them).
METRIC_KEYS: tuple[str, ...] = (
    "d1",
    "d2",
    "d3",
    "abs_rel",
    "sq_rel",
    "rmse",
    "rmse_log",
    "log10",
    "silog",
)

_LN10 = math.log(10.0)


class EmptyFrameWarning(RuntimeWarning):
    """A frame (or a masked part of it) has no valid ground-truth pixel; its metrics are NaN."""


def _check_inputs(
    pred: ArrayLike | None,
    gt: ArrayLike,
    mask: ArrayLike | None,
    crop: str,
    min_depth: float,
    max_depth: float,
) -> tuple[NDArray[Any] | None, NDArray[Any], NDArray[np.bool_] | None]:
    gt_arr = check_array(gt, name="gt", ndim=2, dtype_kind="fiu")
    pred_arr = None
    if pred is not None:
        pred_arr = check_array(pred, name="pred", shape=gt_arr.shape, dtype_kind="fiu")
    mask_arr = None
    if mask is not None:
        mask_arr = check_array(mask, name="mask", shape=gt_arr.shape, dtype_kind="b")
    check_choice(crop, CROPS, name="crop")
    check_range(min_depth, name="min_depth", low=0.0, low_open=True)
    check_range(max_depth, name="max_depth", low=min_depth, low_open=True)
    return pred_arr, gt_arr, mask_arr


def _window(
    pred: NDArray[Any] | None,
    gt: NDArray[Any],
    mask: NDArray[np.bool_] | None,
    crop: str,
    min_depth: float,
    max_depth: float,
) -> tuple[NDArray[Any] | None, NDArray[Any], NDArray[np.bool_]]:
    """Views of the crop window and the valid mask inside it (cheaper than a full-frame mask)."""
    top, bottom, left, right = crop_bounds(gt.shape, crop)
    win = (slice(top, bottom), slice(left, right))
    gt_w = gt[win]
    with np.errstate(invalid="ignore"):  # NaN ground truth compares False: invalid, as intended
        valid = (gt_w > min_depth) & (gt_w < max_depth)
    if mask is not None:
        valid &= mask[win]
    return (None if pred is None else pred[win]), gt_w, valid


def valid_mask(
    gt: ArrayLike,
    *,
    crop: str = "garg",
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    mask: ArrayLike | None = None,
) -> NDArray[np.bool_]:
    """The pixels :func:`compute` scores: ``min_depth < gt < max_depth``, inside ``crop`` and ``mask``.

    Parameters
    ----------
    gt : ndarray of shape (H, W), metres, 0 = invalid
    crop : {"garg", "eigen", "none"} or a name registered with :func:`register_crop`
    min_depth, max_depth : float, metres (exclusive bounds)
    mask : ndarray of shape (H, W), bool, optional
        Extra pixels to keep (e.g. one semantic class or distance band).

    Returns
    -------
    ndarray of shape (H, W), bool
    """
    _, gt_arr, mask_arr = _check_inputs(None, gt, mask, crop, min_depth, max_depth)
    top, bottom, left, right = crop_bounds(gt_arr.shape, crop)
    _, _, valid_w = _window(None, gt_arr, mask_arr, crop, min_depth, max_depth)
    full = np.zeros(gt_arr.shape, dtype=bool)
    full[top:bottom, left:right] = valid_w
    return full


def _valid_pairs(
    pred: ArrayLike,
    gt: ArrayLike,
    crop: str,
    min_depth: float,
    max_depth: float,
    mask: ArrayLike | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Float64 (pred, gt) on the valid pixels, pred clipped; raises on non-finite predictions."""
    if pred is None:
        raise RsdInputError("pred: expected an array of depths, got None")
    pred_arr, gt_arr, mask_arr = _check_inputs(pred, gt, mask, crop, min_depth, max_depth)
    assert pred_arr is not None
    pred_w, gt_w, valid = _window(pred_arr, gt_arr, mask_arr, crop, min_depth, max_depth)
    assert pred_w is not None
    p = pred_w[valid].astype(np.float64)
    g = gt_w[valid].astype(np.float64)
    _check_finite_and_clip(p, min_depth, max_depth)
    return p, g


def _check_finite_and_clip(p: NDArray[np.float64], min_depth: float, max_depth: float) -> None:
    """Raise on NaN/inf predictions at valid pixels; clip the rest to the depth range in place."""
    if p.size and not np.isfinite(p).all():
        bad = int(np.count_nonzero(~np.isfinite(p)))
        raise RsdInputError(
            f"pred: expected finite depths on the valid pixels, got {bad} NaN/inf values "
            "(rsd loaders never return them; clean the array with rsd.io.sanitize_depth)"
        )
    np.clip(p, min_depth, max_depth, out=p)


def _empty_result() -> dict[str, float | int]:
    out: dict[str, float | int] = {key: math.nan for key in METRIC_KEYS}
    out["n_valid"] = 0
    return out


def compute(
    pred: ArrayLike,
    gt: ArrayLike,
    *,
    crop: str = "garg",
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    mask: ArrayLike | None = None,
) -> dict[str, float | int]:
    r"""KITTI depth metrics of one frame.

    Over the ``N`` valid pixels ``i`` (see the module docstring and :func:`valid_mask`), with
    ``p_i`` the prediction clipped to ``[min_depth, max_depth]`` and ``g_i`` the ground truth:

    * ``d1``, ``d2``, ``d3`` — fraction of pixels with ``max(p_i/g_i, g_i/p_i) < 1.25^k`` for
      k = 1, 2, 3 (strict inequality; Eigen et al. 2014). Higher is better.
    * ``abs_rel`` = mean(|g_i − p_i| / g_i)
    * ``sq_rel`` = mean((g_i − p_i)² / g_i)   (metres)
    * ``rmse`` = sqrt(mean((g_i − p_i)²))   (metres)
    * ``rmse_log`` = sqrt(mean((ln g_i − ln p_i)²))
    * ``log10`` = mean(|log10 g_i − log10 p_i|)
    * ``silog`` = 100 · sqrt(mean(e_i²) − mean(e_i)²), e_i = ln p_i − ln g_i — the scale-invariant
      log error as BTS, ZoeDepth and Marigold report it (the variance of the log error, ×100).
      Depth Anything V2 reports sqrt(mean(e²) − 0.5·mean(e)²) without the factor 100 instead;
      that one is :func:`silog_dav2`, never this key.
    * ``n_valid`` = N.

    All arithmetic is in float64. Lower is better for every error.

    Parameters
    ----------
    pred : ndarray of shape (H, W), float, metres
        Predicted depth; values on valid pixels must be finite (0 is allowed and gets clipped).
    gt : ndarray of shape (H, W), float, metres, 0 = invalid
        Ground-truth depth (sparse LiDAR or dense).
    crop : {"garg", "eigen", "none"}, default "garg"
        Crop window (:data:`CROPS`, :func:`crop_bounds`).
    min_depth, max_depth : float, default 1e-3 and 80.0, metres
        Valid range of ``gt`` (exclusive) and clipping range of ``pred``.
    mask : ndarray of shape (H, W), bool, optional
        Extra restriction of the valid pixels, e.g. a semantic class or a distance band.

    Returns
    -------
    dict
        The keys of :data:`METRIC_KEYS` (float) and ``n_valid`` (int). A frame with no valid
        pixel gives NaN for every metric, ``n_valid = 0`` and an :class:`EmptyFrameWarning`;
        :func:`aggregate` skips and counts such frames. Bad shapes, dtypes, crop names or ranges
        raise :class:`~rsd._validate.RsdInputError`.
    """
    p, g = _valid_pairs(pred, gt, crop, min_depth, max_depth, mask)
    n = p.size
    if n == 0:
        warnings.warn(
            f"no valid ground-truth pixel (crop={crop!r}, {min_depth:g} < gt < {max_depth:g}"
            f"{', extra mask' if mask is not None else ''}); metrics are NaN",
            EmptyFrameWarning,
            stacklevel=2,
        )
        return _empty_result()

    p_over_g = p / g
    ratio = np.maximum(p_over_g, g / p)
    diff = g - p
    sq = diff * diff
    log_err = np.log(p_over_g)  # e_i = ln p - ln g, one log instead of two
    mean_log = float(log_err.mean())
    mean_sq_log = float(np.dot(log_err, log_err) / n)
    return {
        "d1": float(np.count_nonzero(ratio < 1.25) / n),
        "d2": float(np.count_nonzero(ratio < 1.25**2) / n),
        "d3": float(np.count_nonzero(ratio < 1.25**3) / n),
        "abs_rel": float(np.mean(np.abs(diff) / g)),
        "sq_rel": float(np.mean(sq / g)),
        "rmse": math.sqrt(float(sq.mean())),
        "rmse_log": math.sqrt(mean_sq_log),
        "log10": float(np.abs(log_err).mean()) / _LN10,
        # max(0, .) guards against a tiny negative variance from rounding when all e_i are equal.
        "silog": 100.0 * math.sqrt(max(mean_sq_log - mean_log * mean_log, 0.0)),
        "n_valid": int(n),
    }


def compute_by_label(
    pred: ArrayLike,
    gt: ArrayLike,
    labels: ArrayLike | Sequence[ArrayLike],
    n_labels: int | Sequence[int],
    *,
    crop: str = "garg",
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    mask: ArrayLike | None = None,
) -> list[dict[str, float | int]] | list[list[dict[str, float | int]]]:
    """:func:`compute` for each of ``n_labels`` disjoint regions at once: region ``k`` is
    ``labels == k`` (a label outside ``0 … n_labels − 1`` puts a pixel in no region).

    One pass over the valid pixels: every metric is a mean of a per-pixel term (or the root of
    one), so each region's sums come from one ``np.bincount`` per term instead of one
    :func:`compute` call per region mask. ``out[k]`` equals ``compute(pred, gt, mask=labels == k)``
    up to the order of float64 summation (relative differences below 1e-12; tested). An empty
    region gives NaN metrics and ``n_valid = 0``, without a warning. Several families of regions
    (e.g. semantic classes and distance bins, each disjoint within itself) share the per-pixel
    terms: pass a sequence of label maps and a sequence of counts, get a list per family.

    Parameters
    ----------
    pred, gt, crop, min_depth, max_depth, mask
        As for :func:`compute`.
    labels : ndarray of shape (H, W), integer, or a sequence of them
        Region index per pixel (e.g. a semantic class id or a distance-bin index).
    n_labels : int, or a sequence of int (one per label map)
        Number of regions.

    Returns
    -------
    list of dict, or a list of them (one per family)
        ``n_labels`` dicts with the keys of :func:`compute`.
    """
    several = not isinstance(n_labels, (int, np.integer))
    maps = list(labels) if several else [labels]  # type: ignore[arg-type]
    counts = [int(n) for n in n_labels] if several else [int(n_labels)]  # type: ignore[union-attr, arg-type]
    if len(maps) != len(counts):
        raise RsdInputError(f"labels: {len(maps)} label maps for {len(counts)} region counts")
    pred_arr, gt_arr, mask_arr = _check_inputs(pred, gt, mask, crop, min_depth, max_depth)
    if pred_arr is None:
        raise RsdInputError("pred: expected an array of depths, got None")
    label_arrs = []
    for i, (lab_map, n) in enumerate(zip(maps, counts)):
        name = f"labels[{i}]" if several else "labels"
        check_range(n, name=f"n_labels{f'[{i}]' if several else ''}", low=0)
        arr = check_array(lab_map, name=name, ndim=2, dtype_kind="iu")
        if arr.shape != gt_arr.shape:
            raise RsdInputError(f"{name}: expected shape {gt_arr.shape} (as gt), got {arr.shape}")
        label_arrs.append(arr)
    pred_w, gt_w, valid = _window(pred_arr, gt_arr, mask_arr, crop, min_depth, max_depth)
    assert pred_w is not None
    top, bottom, left, right = crop_bounds(gt_arr.shape, crop)
    p = pred_w[valid].astype(np.float64)
    g = gt_w[valid].astype(np.float64)
    _check_finite_and_clip(p, min_depth, max_depth)
    p_over_g = p / g
    ratio = np.maximum(p_over_g, g / p)
    diff = g - p
    sq = diff * diff
    log_err = np.log(p_over_g)
    weights = {
        "abs_rel": np.abs(diff) / g, "sq_rel": sq / g, "sq": sq, "log": log_err,
        "log_sq": log_err * log_err, "log_abs": np.abs(log_err),
    }  # fmt: skip
    hits = {"d1": ratio < 1.25, "d2": ratio < 1.25**2, "d3": ratio < 1.25**3}
    families = []
    for arr, n_regions in zip(label_arrs, counts):
        lab = arr[top:bottom, left:right][valid].astype(np.int64)
        lab = np.where((lab >= 0) & (lab < n_regions), lab, n_regions)  # n_regions: no region

        def total(w: NDArray[Any] | None, lab: NDArray[np.int64] = lab, n: int = n_regions) -> Any:
            return np.bincount(lab, weights=w, minlength=n + 1)[:n]

        n_px = total(None)
        sums = {name: total(w) for name, w in weights.items()}
        sums.update({name: np.bincount(lab[h], minlength=n_regions + 1)[:n_regions]
                     for name, h in hits.items()})  # fmt: skip
        out: list[dict[str, float | int]] = []
        for k in range(n_regions):
            count = int(n_px[k])
            if count == 0:
                out.append(_empty_result())
                continue
            m = {name: float(t[k]) / count for name, t in sums.items()}
            out.append(
                {
                    "d1": m["d1"], "d2": m["d2"], "d3": m["d3"],
                    "abs_rel": m["abs_rel"], "sq_rel": m["sq_rel"],
                    "rmse": math.sqrt(m["sq"]), "rmse_log": math.sqrt(m["log_sq"]),
                    "log10": m["log_abs"] / _LN10,
                    "silog": 100.0 * math.sqrt(max(m["log_sq"] - m["log"] * m["log"], 0.0)),
                    "n_valid": count,
                }
            )  # fmt: skip
        families.append(out)
    return families if several else families[0]


def silog_dav2(
    pred: ArrayLike,
    gt: ArrayLike,
    *,
    crop: str = "garg",
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    mask: ArrayLike | None = None,
) -> float:
    """Depth Anything V2's SILog: sqrt(mean(e²) − 0.5·mean(e)²), e = ln p − ln g, no factor 100.

    Same protocol (crop, valid range, clipping, ``mask``) as :func:`compute`; NaN with an
    :class:`EmptyFrameWarning` when no pixel is valid. Use it only to compare with numbers that
    Depth Anything V2 publishes; rsd's ``silog`` is the BTS/ZoeDepth/Marigold definition.
    """
    p, g = _valid_pairs(pred, gt, crop, min_depth, max_depth, mask)
    if p.size == 0:
        warnings.warn(
            "no valid ground-truth pixel; silog_dav2 is NaN", EmptyFrameWarning, stacklevel=2
        )
        return math.nan
    e = np.log(p) - np.log(g)
    mean_e = float(e.mean())
    return math.sqrt(max(float(np.dot(e, e) / e.size) - 0.5 * mean_e * mean_e, 0.0))


def aggregate(
    per_frame: Sequence[Mapping[str, Any]],
    *,
    confidence: float = 0.95,
    n_boot: int = 1000,
    seed: int = 0,
    keys: Sequence[str] = METRIC_KEYS,
) -> dict[str, Any]:
    """Mean over frames with bootstrap percentile confidence intervals.

    The point estimate of each metric is the plain mean over frames of the per-frame values (the
    field's convention: every frame weighs the same, whatever its number of valid pixels). The
    interval resamples *frames* with replacement ``n_boot`` times, takes the mean of each
    resample, and reports the ``(1 − confidence)/2`` and ``(1 + confidence)/2`` percentiles
    (numpy's linear interpolation) of those means (Efron's percentile bootstrap).

    Frames with ``n_valid == 0`` (NaN metrics) are skipped and counted in ``n_empty``.

    Parameters
    ----------
    per_frame : sequence of dict
        Results of :func:`compute`, one per frame; each must have ``keys`` and ``n_valid``.
    confidence : float in (0, 1), default 0.95
    n_boot : int ≥ 1, default 1000
        Number of bootstrap resamples.
    seed : int, default 0
        Seed of the resampling; the same input and seed give the same intervals.
    keys : sequence of str, default :data:`METRIC_KEYS`

    Returns
    -------
    dict
        For each key ``k``: ``k`` (mean, float) and ``k + "_ci"`` (``(lo, hi)`` tuple of float);
        plus ``n_frames`` (frames used), ``n_empty`` (frames skipped), ``n_valid`` (valid pixels
        summed over the frames used), ``confidence`` and ``n_boot``. With no usable frame every
        mean and bound is NaN.
    """
    check_range(confidence, name="confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    check_range(n_boot, name="n_boot", low=1)
    rows: list[list[float]] = []
    n_empty = 0
    n_pixels = 0
    for index, frame in enumerate(per_frame):
        missing = [k for k in (*keys, "n_valid") if k not in frame]
        if missing:
            raise RsdInputError(f"per_frame[{index}]: missing keys {missing}")
        if int(frame["n_valid"]) == 0:
            n_empty += 1
            continue
        n_pixels += int(frame["n_valid"])
        rows.append([float(frame[k]) for k in keys])

    out: dict[str, Any] = {}
    if not rows:
        for k in keys:
            out[k] = math.nan
            out[f"{k}_ci"] = (math.nan, math.nan)
    else:
        values = np.asarray(rows, dtype=np.float64)  # (frames, metrics)
        means = values.mean(axis=0)
        lo, hi = _bootstrap_interval(values, confidence=confidence, n_boot=int(n_boot), seed=seed)
        for j, k in enumerate(keys):
            out[k] = float(means[j])
            out[f"{k}_ci"] = (float(lo[j]), float(hi[j]))
    out.update(
        n_frames=len(rows),
        n_empty=n_empty,
        n_valid=n_pixels,
        confidence=float(confidence),
        n_boot=int(n_boot),
    )
    return out


def _bootstrap_interval(
    values: NDArray[np.float64], *, confidence: float, n_boot: int, seed: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Percentile interval of the column means of ``values`` (frames × metrics) over resamples."""
    rng = np.random.default_rng(seed)
    n = values.shape[0]
    boot_means = np.empty((n_boot, values.shape[1]))
    # Resample in chunks of about 500k indices so 20k+ frames × 1000 resamples stays small in memory.
    chunk = max(1, 500_000 // n)
    for start in range(0, n_boot, chunk):
        stop = min(n_boot, start + chunk)
        idx = rng.integers(0, n, size=(stop - start, n))
        boot_means[start:stop] = values[idx].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.percentile(boot_means, [100.0 * alpha, 100.0 * (1.0 - alpha)], axis=0)
    return lo, hi


@dataclass(frozen=True)
class PairedDifference:
    """Mean per-frame difference ``a − b`` with its paired bootstrap interval.

    Attributes
    ----------
    mean : float
        Mean over frames of ``a_i − b_i``.
    lo, hi : float
        Percentile bootstrap interval of that mean at ``confidence``.
    n : int
        Frames paired (both values finite).
    confidence : float
    """

    mean: float
    lo: float
    hi: float
    n: int
    confidence: float

    @property
    def resolved(self) -> bool:
        """True when the interval excludes 0: only then may "a < b" or "a > b" be claimed."""
        return bool(self.n > 0 and (self.hi < 0.0 or self.lo > 0.0))

    @property
    def verdict(self) -> str:
        """``"a < b"``, ``"a > b"`` or ``"not resolved at N frames"``."""
        if not self.resolved:
            return f"not resolved at {self.n} frames"
        return "a < b" if self.hi < 0.0 else "a > b"

    def relative_to(self, reference: float) -> tuple[float, float, float]:
        """``(mean, lo, hi)`` as fractions of ``reference`` (e.g. the baseline's mean)."""
        return self.mean / reference, self.lo / reference, self.hi / reference


def paired_bootstrap(
    a: ArrayLike,
    b: ArrayLike,
    *,
    confidence: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
) -> PairedDifference:
    """Paired bootstrap of the mean per-frame difference ``a − b``.

    With ``d_i = a_i − b_i`` over the ``n`` frames where both are finite, each of ``n_boot``
    resamples draws ``n`` frame indices with replacement (from ``numpy.random.default_rng(seed)``,
    as :func:`aggregate` does) and takes the mean of ``d`` over them; the interval is the
    ``(1 ± confidence)/2`` percentiles of those means (numpy's linear interpolation). Pairing
    removes the frame-to-frame variation both methods share, which is what makes small
    differences between calibration methods decidable at tens of frames.

    Parameters
    ----------
    a, b : array_like of shape (n,), float
        One value per frame (e.g. AbsRel of two methods on the same frames, in the same order).
    confidence : float in (0, 1), default 0.95
    n_boot : int ≥ 1, default 2000
    seed : int, default 0

    Returns
    -------
    PairedDifference
        NaN mean and bounds (and ``n = 0``) when no frame has both values.

    Examples
    --------
    >>> diff = paired_bootstrap([0.10, 0.20, 0.15, 0.12], [0.12, 0.23, 0.16, 0.15])
    >>> round(diff.mean, 4), diff.resolved
    (-0.0225, True)
    """
    check_range(confidence, name="confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    check_range(n_boot, name="n_boot", low=1)
    av = np.asarray(a, dtype=np.float64).ravel()
    bv = np.asarray(b, dtype=np.float64).ravel()
    if av.shape != bv.shape:
        raise RsdInputError(
            f"paired_bootstrap: a and b need one value per frame each, got {av.size} and {bv.size}"
        )
    d = av - bv
    d = d[np.isfinite(d)]
    if d.size == 0:
        return PairedDifference(math.nan, math.nan, math.nan, 0, float(confidence))
    lo, hi = _bootstrap_interval(
        d[:, None], confidence=float(confidence), n_boot=int(n_boot), seed=seed
    )
    return PairedDifference(
        float(d.mean()), float(lo[0]), float(hi[0]), int(d.size), float(confidence)
    )


# ---------------------------------------------------------------------------------------------
# evaluation protocols for predictions that are not metric depth at the ground truth's size

#: Alignments of :func:`align`, and the space each fits in.
ALIGNMENTS: dict[str, str] = {"median": "depth", "lsq": "depth", "lsq-disparity": "disparity"}


def resize_bilinear(image: ArrayLike, shape: tuple[int, int]) -> NDArray[np.float32]:
    """Resize a (H, W) map to ``shape = (H', W')`` bilinearly, as ``cv2.resize(..., INTER_LINEAR)``
    and ``torch.nn.functional.interpolate(mode="bilinear", align_corners=False)`` do.

    Source coordinate of output pixel ``x`` is ``(x + 0.5)·W/W' - 0.5``, clamped to the image.

    Returns
    -------
    ndarray of shape ``shape``, float32
    """
    arr = check_array(image, name="image", ndim=2, dtype_kind="fiu").astype(np.float64)
    out_h, out_w = (int(v) for v in shape)
    if out_h < 1 or out_w < 1:
        raise RsdInputError(f"resize: expected a positive shape, got {shape}")
    if arr.shape == (out_h, out_w):
        return arr.astype(np.float32)

    def _axis(
        n_in: int, n_out: int
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
        x = (np.arange(n_out, dtype=np.float64) + 0.5) * (n_in / n_out) - 0.5
        x = np.clip(x, 0.0, n_in - 1)
        lo = np.floor(x).astype(np.intp)
        hi = np.minimum(lo + 1, n_in - 1)
        return lo, hi, x - lo

    y0, y1, wy = _axis(arr.shape[0], out_h)
    x0, x1, wx = _axis(arr.shape[1], out_w)
    top = arr[y0][:, x0] * (1 - wx) + arr[y0][:, x1] * wx
    bottom = arr[y1][:, x0] * (1 - wx) + arr[y1][:, x1] * wx
    return (top * (1 - wy)[:, None] + bottom * wy[:, None]).astype(np.float32)


def to_space(values: ArrayLike, *, source: str, target: str) -> NDArray[np.float32]:
    """Convert a map between ``"depth"`` and ``"disparity"`` (``1/x`` where ``x > 0``, else 0)."""
    check_choice(source, ("depth", "disparity"), name="source space")
    check_choice(target, ("depth", "disparity"), name="target space")
    arr = np.asarray(values, dtype=np.float32)
    if source == target:
        return arr
    out = np.zeros_like(arr)
    positive = arr > 0
    out[positive] = 1.0 / arr[positive]
    return out


def align(
    pred: ArrayLike,
    gt: ArrayLike,
    *,
    method: str,
    crop: str = "garg",
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    mask: ArrayLike | None = None,
) -> tuple[NDArray[np.float32], dict[str, float]]:
    """Align a relative prediction to the ground truth on the pixels :func:`compute` scores.

    Parameters
    ----------
    pred : ndarray of shape (H, W)
        Depth-like for ``median`` and ``lsq``; disparity-like (larger = nearer) for
        ``lsq-disparity`` (convert with :func:`to_space` first).
    gt : ndarray of shape (H, W), metres
    method : {"median", "lsq", "lsq-disparity"}
    crop, min_depth, max_depth, mask
        The valid pixels, as :func:`compute`.

    Returns
    -------
    depth : ndarray of shape (H, W), float32, metres
        The aligned prediction (to be scored by :func:`compute`, which clips it).
    fit : dict
        ``{"scale": s, "shift": t}`` (``shift`` is 0 for median scaling); NaN when no pixel is valid.
    """
    check_choice(method, ALIGNMENTS, name="align")
    p = check_array(pred, name="pred", ndim=2, dtype_kind="fiu").astype(np.float64)
    valid = valid_mask(gt, crop=crop, min_depth=min_depth, max_depth=max_depth, mask=mask)
    g = np.asarray(gt, dtype=np.float64)[valid]
    x = p[valid]
    if x.size == 0:
        return p.astype(np.float32), {"scale": math.nan, "shift": math.nan}
    if method == "median":
        scale = float(np.median(g) / np.median(x))
        return (p * scale).astype(np.float32), {"scale": scale, "shift": 0.0}
    target = g if method == "lsq" else 1.0 / g
    design = np.stack([x, np.ones_like(x)], axis=1)
    (scale, shift), *_ = np.linalg.lstsq(design, target, rcond=None)
    fitted = p * scale + shift
    if method == "lsq":
        return fitted.astype(np.float32), {"scale": float(scale), "shift": float(shift)}
    disparity = np.maximum(fitted, 1.0 / max_depth)
    return (1.0 / disparity).astype(np.float32), {"scale": float(scale), "shift": float(shift)}
