"""Per-frame KITTI depth metrics: the valid-pixel mask (crop, depth range, mask) and :func:`compute`.

Steps 1–3 of the protocol in :mod:`rsd.metrics` (crop, valid, clip) and the per-frame metrics of
step 4: the threshold accuracies, abs/sq rel, RMSE, log RMSE, log10 and SILog
(:data:`~rsd.metrics.errors.METRIC_KEYS`, computed by :class:`~rsd.metrics.errors.PixelErrors`),
and Depth Anything V2's SILog variant (:func:`silog_dav2`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_array, check_choice, check_range
from rsd.crops import CROPS, crop_bounds
from rsd.metrics.errors import PixelErrors, _empty_result, region_index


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
    if p.size == 0:
        warnings.warn(
            _empty_message(crop, min_depth, max_depth, mask is not None),
            EmptyFrameWarning,
            stacklevel=2,
        )
        return _empty_result()
    return PixelErrors.of(p, g).metrics()


def _empty_message(crop: str, min_depth: float, max_depth: float, masked: bool) -> str:
    return (
        f"no valid ground-truth pixel (crop={crop!r}, {min_depth:g} < gt < {max_depth:g}"
        f"{', extra mask' if masked else ''}); metrics are NaN"
    )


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
    index = [
        region_index(arr[top:bottom, left:right][valid], n) for arr, n in zip(label_arrs, counts)
    ]
    families = PixelErrors.of(p, g).by_label(index, counts)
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
