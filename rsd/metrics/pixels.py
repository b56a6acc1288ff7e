"""One ground truth's valid pixels, found once and scored against many predictions.

A benchmark scores every label of a frame (tens of calibration methods and spaces) against the
same ground truths over the same regions. :func:`valid_pixels` does the part of
:func:`~rsd.metrics.compute` that depends only on the ground truth (input checks, the crop
window, the depth range and the region mask, the gather of the ground-truth values), and
:func:`compute_at` the rest for one prediction: the same pixels in the same order, the same
float64 arithmetic, so ``compute_at(pred, valid_pixels(gt, crop=c, mask=m))`` equals
``compute(pred, gt, crop=c, mask=m)`` to the bit (tested), including the
:class:`~rsd.metrics.EmptyFrameWarning` of an empty region.

Several regions of one ground truth share a prediction's per-pixel error terms
(:class:`~rsd.metrics.errors.PixelErrors`, :func:`pixel_errors`): a region within the valid pixels
(:meth:`ValidPixels.within`, e.g. the pixels a teacher did not corrupt) takes its terms from them
(:func:`compute_within`), and a partition of them into classes or distance bins is one
:meth:`~rsd.metrics.errors.PixelErrors.by_label` pass, each equal to its own :func:`compute_at` /
:func:`~rsd.metrics.compute_by_label` to the bit (tested) without a logarithm or a division more.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import check_array
from rsd.crops import crop_bounds
from rsd.metrics.errors import PixelErrors, _empty_result
from rsd.metrics.frame import (
    EmptyFrameWarning,
    _check_finite_and_clip,
    _check_inputs,
    _empty_message,
    _window,
)

__all__ = [
    "PixelErrors",
    "ValidPixels",
    "compute_at",
    "compute_within",
    "pixel_errors",
    "valid_pixels",
]


@dataclass(frozen=True, eq=False)
class ValidPixels:
    """The pixels :func:`~rsd.metrics.compute` scores for one ground truth, crop and mask.

    Attributes
    ----------
    shape : (int, int)
        The frame's ``(H, W)``; a prediction must have it.
    index : ndarray of shape (N,), intp
        Row-major flat indices of the valid pixels, in :func:`~rsd.metrics.compute`'s order.
    gt : ndarray of shape (N,), float64
        The ground truth at those pixels (metres).
    crop, min_depth, max_depth, masked
        How they were chosen (``masked``: an extra mask was given), for the empty-region warning.
    positions : ndarray of shape (N,), intp, or None
        For pixels made by :meth:`within`: their positions among the pixels they were taken from.
    """

    shape: tuple[int, int]
    index: NDArray[np.intp]
    gt: NDArray[np.float64]
    crop: str
    min_depth: float
    max_depth: float
    masked: bool
    positions: NDArray[np.intp] | None = None

    def within(self, mask: ArrayLike) -> ValidPixels:
        """These pixels restricted to ``mask`` (shape (H, W), bool): the pixels
        ``valid_pixels(gt, crop=..., mask=mask)`` finds when these were found without a mask,
        in the same order, with their :attr:`positions` among these."""
        keep = (
            check_array(mask, name="mask", shape=self.shape, dtype_kind="b")
            .ravel()
            .take(self.index)
        )
        positions = np.flatnonzero(keep)
        index, values = self.index.take(positions), self.gt.take(positions)
        for a in (positions, index, values):
            a.flags.writeable = False
        return ValidPixels(self.shape, index, values, self.crop, self.min_depth, self.max_depth,
                           True, positions)  # fmt: skip


def valid_pixels(
    gt: ArrayLike,
    *,
    crop: str = "garg",
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    mask: ArrayLike | None = None,
) -> ValidPixels:
    """The valid pixels of ``gt`` as :func:`~rsd.metrics.compute` takes them (same arguments)."""
    _, gt_arr, mask_arr = _check_inputs(None, gt, mask, crop, min_depth, max_depth)
    _, gt_w, valid = _window(None, gt_arr, mask_arr, crop, min_depth, max_depth)
    top, _, left, _ = crop_bounds(gt_arr.shape, crop)
    rows, cols = np.nonzero(valid)
    index = (rows + top) * gt_arr.shape[1] + (cols + left)
    values = gt_w[valid].astype(np.float64)
    values.flags.writeable = False
    index.flags.writeable = False
    return ValidPixels(
        (int(gt_arr.shape[0]), int(gt_arr.shape[1])), index, values, crop, min_depth, max_depth,
        mask is not None,
    )  # fmt: skip


def pixel_errors(pred: ArrayLike, pixels: ValidPixels) -> PixelErrors:
    """The per-pixel error terms of ``pred`` on ``pixels`` (clipped as :func:`compute_at` clips)."""
    return _errors(check_array(pred, name="pred", shape=pixels.shape, dtype_kind="fiu"), pixels)


def _errors(pred_arr: NDArray[np.generic], pixels: ValidPixels) -> PixelErrors:
    p = np.ravel(pred_arr).take(pixels.index).astype(np.float64)
    _check_finite_and_clip(p, pixels.min_depth, pixels.max_depth)
    return PixelErrors.of(p, pixels.gt)


def _warn_empty(pixels: ValidPixels) -> dict[str, float | int]:
    message = _empty_message(pixels.crop, pixels.min_depth, pixels.max_depth, pixels.masked)
    warnings.warn(message, EmptyFrameWarning, stacklevel=3)
    return _empty_result()


def compute_at(pred: ArrayLike, pixels: ValidPixels) -> dict[str, float | int]:
    """:func:`~rsd.metrics.compute` of ``pred`` on ``pixels`` (:func:`valid_pixels`), to the bit."""
    pred_arr = check_array(pred, name="pred", shape=pixels.shape, dtype_kind="fiu")
    if pixels.index.size == 0:
        return _warn_empty(pixels)
    return _errors(pred_arr, pixels).metrics()


def compute_within(errors: PixelErrors, pixels: ValidPixels) -> dict[str, float | int]:
    """:func:`compute_at` of the prediction whose ``errors`` (:func:`pixel_errors`) were taken on
    the pixels that ``pixels`` was restricted from (:meth:`ValidPixels.within`), to the bit."""
    if pixels.positions is None:
        raise ValueError("compute_within: pixels were not made by ValidPixels.within")
    if pixels.index.size == 0:
        return _warn_empty(pixels)
    return errors.take(pixels.positions).metrics()
