"""Consistency filters of sparse depth maps: the annotated mode's cleaning steps.

:func:`consistency_filter` compares each point with a low quantile of its neighbours
(``cleaning="local"``); :func:`local_agreement` drops the points of any small window whose depths
spread more than a tolerance (after the stereo check). Both take a sparse map (metres, 0 = none)
and return the pixels kept.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["consistency_filter", "local_agreement"]


def consistency_filter(
    depth: NDArray[np.floating],
    *,
    radius: int = 2,
    rel_tol: float = 0.1,
    min_support: int = 2,
    quantile: float = 0.25,
) -> NDArray[np.bool_]:
    """Pixels of a sparse depth map consistent with a low quantile of their valid neighbours.

    Parameters
    ----------
    depth : ndarray of shape (H, W), metres, 0 = none.
    radius : int
        Window half-size, pixels (window ``2·radius + 1`` square).
    rel_tol : float
        Allowed ``|d − ref| / ref`` with ``ref`` the ``quantile`` of the neighbours' depths.
    min_support : int
        Valid neighbours (excluding the pixel itself) required.
    quantile : float
        Quantile of the neighbours' depths used as the reference (0.5 = median).

    Returns
    -------
    keep : ndarray of shape (H, W), bool (False where ``depth`` is 0).
    """
    d = np.asarray(depth, dtype=np.float32)
    h, w = d.shape
    pad = np.pad(np.where(d > 0, d, np.nan), radius, constant_values=np.nan)
    shifts = [
        pad[radius + dy : radius + dy + h, radius + dx : radius + dx + w]
        for dy in range(-radius, radius + 1)
        for dx in range(-radius, radius + 1)
        if (dy, dx) != (0, 0)
    ]
    stack = np.stack(shifts)
    support = np.count_nonzero(np.isfinite(stack), axis=0)
    valid = d > 0
    keep = np.zeros_like(valid)
    enough = valid & (support >= min_support)
    if np.any(enough):
        # nanquantile is slow on millions of short columns: sort (NaN last) and interpolate.
        ordered = np.sort(stack[:, enough], axis=0)
        pos = quantile * (support[enough] - 1)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, support[enough] - 1)
        cols = np.arange(ordered.shape[1])
        ref = ordered[lo, cols] + (pos - lo) * (ordered[hi, cols] - ordered[lo, cols])
        keep[enough] = np.abs(d[enough] - ref) <= rel_tol * ref
    return keep


def local_agreement(
    depth: NDArray[np.floating],
    *,
    rows: int = 1,
    cols: int = 2,
    rel_tol: float = 0.1,
) -> NDArray[np.bool_]:
    """Pixels of a sparse depth map whose neighbours all lie within ``rel_tol`` of the nearest.

    A pixel is kept when the valid pixels of the ``(2·rows + 1) × (2·cols + 1)`` window around it
    (itself included) satisfy ``(z_max − z_min) ≤ rel_tol · z_min``: a depth discontinuity inside
    the window removes the points on both of its sides.

    Parameters
    ----------
    depth : ndarray of shape (H, W), metres, 0 = none.
    rows, cols : int
        Window half-height and half-width, pixels.
    rel_tol : float
        Allowed relative spread (``inf`` keeps every point).

    Returns
    -------
    keep : ndarray of shape (H, W), bool (False where ``depth`` is 0).
    """
    from scipy import ndimage

    d = np.asarray(depth, dtype=np.float64)
    valid = d > 0
    size = (2 * rows + 1, 2 * cols + 1)
    hi = ndimage.maximum_filter(
        np.where(valid, d, -np.inf), size=size, mode="constant", cval=-np.inf
    )
    lo = ndimage.minimum_filter(np.where(valid, d, np.inf), size=size, mode="constant", cval=np.inf)
    return valid & (hi - lo <= rel_tol * lo)
