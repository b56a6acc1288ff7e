"""Support strategies: which pixels a calibration is fitted on, and their registry.

=============  ==============================================================================
name           support
=============  ==============================================================================
``all``        every valid pixel
``percentile`` valid pixels whose metric depth is ``<= p_low`` or ``>= p_high`` of the frame's
               valid metric depths (the paper's Eq. 2 with ``low=10``, ``high=90``)
=============  ==============================================================================

Percentiles follow ``numpy.percentile``'s default ("linear") definition. They are computed
exactly but without a full sort: the order statistics are bracketed from a strided subsample,
only the values inside the brackets are partitioned, and the counts prove the brackets right
(otherwise the whole array is partitioned). On a 375×1242 frame that is ~3× faster than
``numpy.percentile``.

New strategies plug in with ``SUPPORTS.register(name, SupportStrategy(...))``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_array, check_range
from rsd.calib._registry import Registry

__all__ = [
    "DEFAULT_PERCENTILES",
    "SUPPORTS",
    "SupportStrategy",
    "bracket_indices",
    "check_percentiles",
    "float_bounds",
    "lerp_percentile",
    "percentile_ranks",
    "percentiles",
    "select_support",
    "subsample_step",
    "valid_depth_mask",
]

#: The ``percentile`` support's ``(low, high)`` when none are given: the paper's p10/p90 (Eq. 2).
DEFAULT_PERCENTILES = (10.0, 90.0)

SupportFn = Callable[[NDArray[np.floating], NDArray[np.bool_], float, float], NDArray[np.bool_]]


@dataclass(frozen=True)
class SupportStrategy:
    """A registered support strategy.

    Attributes
    ----------
    name : str
    select : callable
        ``select(metric_depth, valid, low, high) -> mask``: ``metric_depth`` (H, W) float,
        ``valid`` (H, W) bool (finite, > 0 and the caller's mask), percentiles ``low``/``high``
        in [0, 100] (strategies that do not use them ignore them); returns (H, W) bool, a
        subset of ``valid``.
    summary : str
    """

    name: str
    select: SupportFn
    summary: str


#: Registry of support strategies by name.
SUPPORTS: Registry[SupportStrategy] = Registry("support strategy")

_SUBSAMPLE = 8192  # values drawn (strided) to bracket each order statistic
_SIGMAS = 4.5  # bracket half-width in binomial standard deviations (a miss only costs time)


def _partition_ranks(values: NDArray[np.floating], ranks: list[int]) -> dict[int, float]:
    """Exact ``k``-th smallest values (0-based) of a 1-D array by single-``kth`` partitions.

    numpy's multi-``kth`` ``partition`` is several times slower than a single one, so the ranks
    are taken in increasing order, each partitioning only what lies right of the previous rank;
    a rank ``k + 1`` right after ``k`` is the minimum of what lies right of ``k``.
    """
    wanted = sorted(set(ranks))
    out: dict[int, float] = {}
    rest, offset = values, 0  # rest holds the values of ranks offset, offset + 1, ...
    for k in wanted:
        if k in out:
            continue
        part = np.partition(rest, k - offset)
        out[k] = float(part[k - offset])
        if k + 1 in wanted and k + 1 < offset + part.shape[0]:
            out[k + 1] = float(part[k - offset + 1 :].min())
        rest, offset = part[k - offset + 1 :], k + 1
    return out


def percentile_ranks(n: int, qs: tuple[float, ...]) -> tuple[list[float], list[list[int]]]:
    """Positions ``q/100·(n-1)`` of percentiles ``qs`` of ``n`` values, and the two ranks each needs.

    Shared by the numpy and the torch engine: ``numpy.percentile``'s "linear" definition.
    """
    pos = [q / 100.0 * (n - 1) for q in qs]
    groups = [[int(np.floor(p)), min(int(np.floor(p)) + 1, n - 1)] for p in pos]
    return pos, groups


def lerp_percentile(a: float, b: float, position: float) -> float:
    """The percentile at ``position`` between order statistics ``a`` (rank ``floor``) and ``b``.

    numpy's ``_lerp``: ``a + (b - a)·t``, computed from ``b`` when ``t >= 0.5`` for monotonic
    rounding; exactly ``a`` when ``a == b``.
    """
    if a == b:
        return a
    t = position - int(np.floor(position))
    return b - (b - a) * (1 - t) if t >= 0.5 else a + (b - a) * t


def subsample_step(n: int) -> int | None:
    """Stride of the subsample that brackets order statistics of ``n`` values; ``None``: partition all."""
    return None if n <= 4 * _SUBSAMPLE else n // _SUBSAMPLE


def bracket_indices(n: int, m: int, ranks: list[int]) -> tuple[int, int] | None:
    """Indices ``[lo, hi]`` into a sorted subsample of size ``m`` that bracket ``ranks`` of ``n`` values.

    The bracket is ``_SIGMAS`` binomial standard deviations wide on each side (a miss only costs
    time: the caller checks the counts); ``None`` when it would reach past the subsample's ends.
    """
    k0, k1 = min(ranks), max(ranks)
    q0, q1 = (k0 + 0.5) / n, (k1 + 0.5) / n
    lo_i = int(np.floor(q0 * m - _SIGMAS * np.sqrt(m * q0 * (1 - q0)) - 2))
    hi_i = int(np.ceil(q1 * m + _SIGMAS * np.sqrt(m * q1 * (1 - q1)) + 2))
    if lo_i < 0 or hi_i >= m:
        return None
    return lo_i, hi_i


def _order_statistics(values: NDArray[np.floating], groups: list[list[int]]) -> dict[int, float]:
    """Exact ``k``-th smallest values (0-based) of a 1-D array, for each ``k`` in each group.

    Each group (a few neighbouring ranks) gets a bracket ``[lo, hi]`` from a strided subsample;
    the values below the bracket are counted and the values inside it (~2.5 % of them) are
    gathered and partitioned. Overlapping brackets are merged. A bracket is used only if its
    counts prove that it holds its ranks; otherwise (a subsample misled by an adversarial order,
    or a bracket at the array's end) the whole array is partitioned for those ranks.
    """
    n = values.shape[0]
    step = subsample_step(n)
    if step is None:
        return _partition_ranks(values, [k for g in groups for k in g])
    sub = np.sort(values[::step])
    m = sub.shape[0]
    out: dict[int, float] = {}
    # brackets: [lo, hi, ranks]; overlapping ones are merged so that each value is in one bracket
    brackets: list[list[Any]] = []
    for group in sorted(groups):
        found = bracket_indices(n, m, group)
        if found is None:
            out.update(_partition_ranks(values, group))
            continue
        lo_i, hi_i = found
        if brackets and sub[lo_i] <= brackets[-1][1]:
            brackets[-1][1] = max(brackets[-1][1], sub[hi_i])
            brackets[-1][2] = brackets[-1][2] + list(group)
        else:
            brackets.append([sub[lo_i], sub[hi_i], list(group)])
    if not brackets:
        return out
    # One gather per bracket: np.compress's cost grows with the fraction it keeps (branch
    # misses), so two narrow brackets gathered apart are faster than their union gathered once.
    below_mask = np.empty(n, dtype=np.bool_)
    inside_mask = np.empty(n, dtype=np.bool_)
    for lo, hi, ranks in brackets:
        np.less(values, lo, out=below_mask)
        below = int(np.count_nonzero(below_mask))  # values are finite: no NaN
        np.less_equal(values, hi, out=inside_mask)
        inside_mask ^= below_mask  # lo <= v <= hi
        inside = np.compress(inside_mask, values)
        if below <= min(ranks) and max(ranks) < below + inside.shape[0]:
            found_ranks = _partition_ranks(inside, [k - below for k in ranks])
            out.update({k: found_ranks[k - below] for k in ranks})
        else:
            out.update(_partition_ranks(values, ranks))
    return out


def percentiles(values: ArrayLike, qs: tuple[float, ...]) -> NDArray[np.float64]:
    """Percentiles of a 1-D array, equal to ``numpy.percentile(values, qs)`` ("linear").

    Parameters
    ----------
    values : array_like of shape (N,), N >= 1, finite
    qs : tuple of float in [0, 100]

    Returns
    -------
    ndarray of shape (len(qs),), float64
        Computed from the float64 values of the order statistics.
    """
    v = np.asarray(values)
    pos, groups = percentile_ranks(v.shape[0], qs)
    stats = _order_statistics(v, groups)
    return np.array(
        [lerp_percentile(stats[g[0]], stats[g[1]], p) for p, g in zip(pos, groups)],
        dtype=np.float64,
    )


def float_bounds(p_low: float, p_high: float, dtype: np.dtype[Any]) -> tuple[Any, Any]:
    """Bounds in ``dtype`` with ``d <= lo ⇔ d <= p_low`` and ``d >= hi ⇔ d >= p_high`` for ``d`` of ``dtype``.

    Comparing a float32 image with a float64 scalar would upcast the whole image; rounding the
    bounds outward-safe instead keeps the comparison in float32 and exact.
    """
    lo = dtype.type(p_low)
    if float(lo) > p_low:
        lo = np.nextafter(lo, dtype.type(-np.inf))
    hi = dtype.type(p_high)
    if float(hi) < p_high:
        hi = np.nextafter(hi, dtype.type(np.inf))
    return lo, hi


def _select_all(
    depth: NDArray[np.floating], valid: NDArray[np.bool_], low: float, high: float
) -> NDArray[np.bool_]:
    return valid.copy()


def _select_percentile(
    depth: NDArray[np.floating], valid: NDArray[np.bool_], low: float, high: float
) -> NDArray[np.bool_]:
    everything = bool(valid.all())
    # np.compress: several times faster than boolean indexing
    values = depth.ravel() if everything else np.compress(valid.ravel(), depth.ravel())
    if values.size == 0:
        return np.zeros_like(valid)
    p_low, p_high = percentiles(values, (low, high))
    lo, hi = float_bounds(float(p_low), float(p_high), depth.dtype)
    mask = depth <= lo
    mask |= depth >= hi
    if not everything:
        mask &= valid
    return mask


SUPPORTS.register("all", SupportStrategy("all", _select_all, "every valid pixel"))
SUPPORTS.register(
    "percentile",
    SupportStrategy(
        "percentile",
        _select_percentile,
        "valid pixels with metric depth <= p_low or >= p_high of the valid metric depths",
    ),
)


def check_percentiles(low: float, high: float) -> None:
    """Raise unless ``0 <= low <= high <= 100`` (the support's percentiles)."""
    check_range(low, name="low", low=0.0, high=100.0)
    check_range(high, name="high", low=0.0, high=100.0)
    if low > high:
        raise RsdInputError(f"low, high: expected low <= high, got {low!r} > {high!r}")


def valid_depth_mask(depth: NDArray[Any]) -> NDArray[np.bool_]:
    """Pixels with a usable depth: finite and > 0 (0 means "no value" in rsd)."""
    with np.errstate(invalid="ignore"):
        mask = depth > 0
    mask &= np.isfinite(depth)
    return mask


def select_support(
    metric_depth: ArrayLike,
    valid: ArrayLike | None = None,
    *,
    strategy: str = "percentile",
    low: float = DEFAULT_PERCENTILES[0],
    high: float = DEFAULT_PERCENTILES[1],
) -> NDArray[np.bool_]:
    """Select the support pixels a calibration is fitted on.

    Parameters
    ----------
    metric_depth : array_like of shape (H, W), float, metres, 0 = invalid
        The metric teacher's depth. NaN/inf and values <= 0 are never selected.
    valid : array_like of shape (H, W), bool, optional
        Pixels allowed at all (e.g. where the relative map is valid too). Combined with
        ``metric_depth``'s own validity.
    strategy : str, default "percentile"
        A name in :data:`SUPPORTS`.
    low, high : float, default 10 and 90
        Percentiles in [0, 100], ``low <= high``, of the valid metric depths
        (``numpy.percentile``'s linear definition); ``percentile`` keeps pixels
        ``<= p_low`` or ``>= p_high``.

    Returns
    -------
    ndarray of shape (H, W), bool
        All False when no pixel is valid.

    Raises
    ------
    RsdInputError
        Unknown strategy, non-2-D or non-numeric depth, mismatched ``valid``, bad percentiles.
    """
    strat = SUPPORTS[strategy]
    depth = check_array(metric_depth, name="metric_depth", ndim=2, dtype_kind="fiu")
    check_percentiles(low, high)
    if depth.dtype.kind != "f":
        depth = depth.astype(np.float64)
    mask = valid_depth_mask(depth)
    if valid is not None:
        mask &= check_array(valid, name="valid", shape=depth.shape, dtype_kind="b")
    return strat.select(depth, mask, float(low), float(high))
