"""Protocols for predictions that are not metric depth at the ground truth's size.

:func:`resize_bilinear` (monodepth2's ``cv2.resize``), :func:`to_space` (depth ↔ disparity) and
:func:`align` with one of :data:`ALIGNMENTS` (median scaling, least squares in depth or in
disparity), as used by ``rsd eval --resize-to-gt --pred-space --align``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_array, check_choice
from rsd.metrics.frame import valid_mask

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
