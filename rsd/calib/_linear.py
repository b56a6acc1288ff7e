"""Closed-form two-parameter least squares, for one point set and for batches of samples.

For points ``(x_i, y_i)`` the minimiser of ``Σ w_i (y_i - s·x_i - t)²`` is

    s = Σ w (x - x̄)(y - ȳ) / Σ w (x - x̄)²,   t = ȳ - s·x̄,

with weighted means ``x̄, ȳ``. Sums are taken in float64 on centred data, which keeps exact
affine data exact to rounding (no ``Σx² - n x̄²`` cancellation).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["is_degenerate_spread", "lsq_fit", "lsq_fit_samples", "weighted_lsq_fit"]

_EPS = float(np.finfo(np.float64).eps)


def _sum(a: NDArray[np.floating]) -> float:
    """Pairwise sum (numpy's contiguous ``add.reduce``), instead of a BLAS dot product: its result
    does not depend on the BLAS thread count, and it does not stall when the cores are busy."""
    return float(np.add.reduce(a))


def is_degenerate_spread(
    sxx: NDArray[np.float64] | float,
    n: int,
    mean: NDArray[np.float64] | float,
    *,
    in_place: bool = False,
) -> NDArray[np.bool_] | bool:
    """Whether a centred sum of squares ``sxx`` of ``n`` values with mean ``mean`` is rounding noise.

    Values that are all equal can leave ``sxx`` a few ulps above zero after centring; any spread
    below ``64·eps·|mean|`` per value is treated as none, so the slope is undetermined.
    ``in_place=True`` (``mean`` a float64 array the caller no longer needs) computes the floor in
    ``mean``'s memory instead of a copy of it: the same operations, the same answer.
    """
    # n·(64·eps·max(|mean|, tiny))², computed in one buffer: ``mean`` itself when in place
    floor = mean if in_place else np.array(mean, dtype=np.float64)
    assert isinstance(floor, np.ndarray) and floor.dtype == np.float64
    np.abs(floor, out=floor)
    np.maximum(floor, np.finfo(np.float64).tiny, out=floor)
    np.multiply(floor, 64.0 * _EPS, out=floor)
    np.square(floor, out=floor)
    if n != 1:
        np.multiply(floor, n, out=floor)
    return np.less_equal(sxx, floor)  # type: ignore[no-any-return]


def lsq_fit(x: NDArray[np.floating], y: NDArray[np.floating]) -> tuple[float, float] | None:
    """Least-squares ``(scale, shift)`` of ``y ≈ scale·x + shift``, or ``None`` if undetermined.

    Parameters
    ----------
    x, y : ndarray of shape (N,), float32 or float64
        Finite values. Computation is in float64.

    Returns
    -------
    (float, float) or None
        ``None`` when ``N < 2`` or ``x`` has no spread.
    """
    n = x.shape[0]
    if n < 2:
        return None
    if x.dtype == np.float32 and y.dtype == np.float32:
        # float32 data: centre in float32 (exact to the data's own precision) and sum pairwise
        # (error ~log2(N)·eps32), which avoids two float64 copies.
        mx = float(np.mean(x, dtype=np.float64))
        my = float(np.mean(y, dtype=np.float64))
        xc = x - np.float32(mx)
        yc = y - np.float32(my)
        # Centring used the means rounded to float32: Σ(x - m̃)² = Σ(x - m)² + n·(m - m̃)².
        cx = mx - float(np.float32(mx))
        cy = my - float(np.float32(my))
        sxx = _sum(xc * xc) - n * cx * cx
        sxy = _sum(xc * yc) - n * cx * cy
    else:
        xd = x.astype(np.float64)
        yd = y.astype(np.float64)
        mx = float(xd.mean())
        my = float(yd.mean())
        xd -= mx
        yd -= my
        sxx = _sum(xd * xd)
        sxy = _sum(xd * yd)
    if sxx <= 0.0 or is_degenerate_spread(sxx, n, mx):
        return None
    scale = sxy / sxx
    return scale, my - scale * mx


def weighted_lsq_fit(
    x: NDArray[np.floating],
    y: NDArray[np.floating],
    w: NDArray[np.float64],
    *,
    work: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> tuple[float, float] | None:
    """Weighted least squares ``(scale, shift)``; ``w`` are non-negative weights of shape (N,).

    ``work``: three float64 arrays of shape (N,) to compute in (an iterated fit passes the same
    ones each time instead of allocating six arrays per call); the result does not depend on it.
    """
    wsum = float(w.sum())
    if x.shape[0] < 2 or wsum <= 0.0:
        return None
    a, b, c = work if work is not None else (np.empty(x.shape[0]) for _ in range(3))
    mx = _sum(np.multiply(w, x, out=a, dtype=np.float64)) / wsum
    my = _sum(np.multiply(w, y, out=a, dtype=np.float64)) / wsum
    np.subtract(x, mx, out=b, dtype=np.float64)  # x - x̄ in float64, as x.astype(float64) - x̄
    np.subtract(y, my, out=c, dtype=np.float64)
    np.multiply(w, b, out=a)  # w·(x - x̄)
    sxx = _sum(np.multiply(a, b, out=b))
    # Degenerate with the nonzero weights' count only if with all points' (the floor grows with
    # the count): the pass that counts them is needed only then.
    if is_degenerate_spread(sxx, x.shape[0], mx) and is_degenerate_spread(
        sxx, int(np.count_nonzero(w)), mx
    ):
        return None
    scale = _sum(np.multiply(a, c, out=c)) / sxx
    return scale, my - scale * mx


def lsq_fit_samples(
    xs: NDArray[np.floating], ys: NDArray[np.floating]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Batched least squares: one fit per row of ``xs``/``ys``.

    Parameters
    ----------
    xs, ys : ndarray of shape (K, S)
        ``K`` samples of ``S`` points each.

    Returns
    -------
    scale, shift : ndarray of shape (K,), float64
        ``nan`` where the row is degenerate.
    ok : ndarray of shape (K,), bool
        False where the row's ``x`` has no spread.
    """
    xd = xs.astype(np.float64)
    yd = ys.astype(np.float64)
    mx = xd.mean(axis=1)
    my = yd.mean(axis=1)
    xd -= mx[:, None]
    yd -= my[:, None]
    sxx = np.einsum("ij,ij->i", xd, xd)
    sxy = np.einsum("ij,ij->i", xd, yd)
    ok = ~np.asarray(is_degenerate_spread(sxx, xs.shape[1], mx))
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(ok, sxy / np.where(ok, sxx, 1.0), np.nan)
    shift = my - scale * mx
    return scale, shift, ok
