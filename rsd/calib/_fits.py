"""The fit functions behind :data:`rsd.calib.estimators.ESTIMATORS`, one family per section.

Least squares, the consensus family (``ransac``, ``msac``, ``lo_ransac`` share one core,
:func:`_consensus`) and Theil–Sen; the Huber M-estimator is in :mod:`rsd.calib._huber`. Each is
``fit(x, y, config, rng) -> ScaleShift`` on finite float arrays of shape (N,). The table of what each does, and the
registry, are in :mod:`rsd.calib.estimators`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from rsd.calib._hypotheses import (
    _design,
    count_inliers,
    draw_hypotheses,
    select_hypothesis,
)
from rsd.calib._linear import is_degenerate_spread, lsq_fit
from rsd.calib._scale_shift import ScaleShift

if TYPE_CHECKING:
    from rsd.calib.estimators import FitConfig


def _f32(a: NDArray[np.floating]) -> NDArray[np.float32]:
    return np.ascontiguousarray(a, dtype=np.float32)


def _median(a: NDArray[np.float64]) -> float:
    """``np.median`` of a finite 1-D float64 array, to the bit, in one partition (of a copy)."""
    return _median_in_place(a.copy())


def _median_in_place(a: NDArray[np.float64]) -> float:
    """:func:`_median` of ``a``, which it reorders.

    ``np.median`` partitions at two middle ranks and one more for its NaN check; the upper middle
    element's partition already puts every smaller value before it, so the lower middle is the
    maximum of that half, and the mean of the two is ``(lo + hi) / 2`` as ``np.mean`` computes
    it. About 5x faster at 10^5 values, which is most of a Huber IRLS iteration.
    """
    n = a.shape[0]
    half = n // 2
    a.partition(half)
    if n % 2:
        return float(a[half])
    return float((a[:half].max() + a[half]) / 2.0)


# --------------------------------------------------------------------------- least squares


def _fit_lsq(
    x: NDArray[np.floating], y: NDArray[np.floating], cfg: FitConfig, rng: np.random.Generator
) -> ScaleShift:
    n = x.shape[0]
    if n < 2:
        return ScaleShift.failure(f"need at least 2 points, got {n}", estimator="lsq", n_points=n)
    big = max(float(np.max(np.abs(x))), float(np.max(np.abs(y))))
    if big > _OVERFLOW:  # the sums of squares would overflow float64: say so, not "constant"
        return ScaleShift.failure(
            f"values of magnitude {big:.3g} overflow float64 in the sums of squares; rescale the inputs",
            estimator="lsq",
            n_points=n,
        )
    fit = lsq_fit(x, y)
    if fit is None:
        return ScaleShift.failure(
            "x is constant: the scale is undetermined", estimator="lsq", n_points=n
        )
    return ScaleShift(fit[0], fit[1], estimator="lsq", n_points=n)


#: Largest magnitude whose square, summed over ~1e8 points, stays finite in float64.
_OVERFLOW = 1e150


# --------------------------------------------------------------------------- consensus family


def _consensus(
    x: NDArray[np.floating],
    y: NDArray[np.floating],
    cfg: FitConfig,
    rng: np.random.Generator,
    *,
    name: str,
    loss: str,
    local: bool,
    shared: dict[Any, Any] | None = None,
) -> ScaleShift:
    """The consensus family's fit: hypotheses, preemptive selection, least-squares refit, and
    (``local``) LO-RANSAC's rounds.

    ``shared``: a dict owned by the caller for fits of the *same points* with generators of the
    *same starting state* (a :class:`~rsd.calib.pseudo.FrameCalibrator` keeps one per support,
    space and seed). The hypotheses drawn, and everything up to the refit for a given loss, are
    kept there for the next fit, which then skips them: ``msac`` reuses ``ransac``'s hypotheses,
    and ``lo_ransac`` (the same loss) ransac's whole selection and refit. Each is what the fit
    would compute itself, so the result is the same to the bit.
    """
    n = x.shape[0]
    if n < cfg.sample_size:
        return ScaleShift.failure(
            f"fewer points ({n}) than sample_size ({cfg.sample_size})", estimator=name, n_points=n
        )
    core_key = ("core", loss, cfg.iterations, cfg.sample_size, cfg.threshold, cfg.schedule)
    core = shared.get(core_key) if shared is not None else None
    if core is None:
        core = _consensus_core(x, y, cfg, rng, loss=loss, shared=shared)
        if shared is not None:
            shared[core_key] = core
    if isinstance(core, str):
        return ScaleShift.failure(core, estimator=name, n_points=n)
    index, scale, shift, inliers, consensus, refitted, x32, y32 = core
    if shared is not None:  # the mask stays the shared core's: each result gets its own
        inliers = inliers.copy()
    rounds = 0
    if refitted and local:
        # Local optimisation: refit on the current inliers while the consensus grows.
        best = int(np.count_nonzero(inliers))
        while rounds < cfg.local_iterations:
            step = lsq_fit(np.compress(inliers, x), np.compress(inliers, y))
            if step is None:
                break
            step_inliers = count_inliers(step[0], step[1], x32, y32, cfg.threshold)
            size = int(np.count_nonzero(step_inliers))
            rounds += 1
            if size <= best:
                break
            scale, shift, inliers, best = step[0], step[1], step_inliers, size
    extra = {"local_rounds": rounds} if local else {}
    return ScaleShift(
        scale,
        shift,
        inliers,
        estimator=name,
        n_points=n,
        consensus=consensus,
        hypothesis=index,
        iterations=cfg.iterations,
        extra=extra,
    )


def _consensus_core(
    x: NDArray[np.floating],
    y: NDArray[np.floating],
    cfg: FitConfig,
    rng: np.random.Generator,
    *,
    loss: str,
    shared: dict[Any, Any] | None,
) -> _Core | str:
    """Hypotheses, selection and refit (a :class:`_Core`), or the failure's reason."""
    draw_key = ("draw", cfg.iterations, cfg.sample_size)
    drawn = shared.get(draw_key) if shared is not None else None
    if drawn is None:
        hyp = draw_hypotheses(x, y, iterations=cfg.iterations, sample_size=cfg.sample_size, rng=rng)
        x32, y32 = _f32(x), _f32(y)
        # the generator's state as the draw left it (a fresh dict of ints, not a view)
        drawn = (hyp, rng.bit_generator.state, x32, y32, _design(x32, y32))
        if shared is not None:
            shared[draw_key] = drawn
    else:
        rng.bit_generator.state = drawn[1]
    hyp, _, x32, y32, design = drawn
    chosen = select_hypothesis(
        hyp,
        x32,
        y32,
        threshold=cfg.threshold,
        loss=loss,
        rng=rng,
        schedule=cfg.schedule,
        design=design,
    )
    if chosen is None:
        return "every sample has constant x: the scale is undetermined"
    index, _ = chosen
    scale, shift = float(hyp.scale[index]), float(hyp.shift[index])
    inliers = count_inliers(scale, shift, x32, y32, cfg.threshold)
    consensus = int(np.count_nonzero(inliers))
    if consensus < 2:
        return f"no hypothesis has 2 or more inliers at threshold {cfg.threshold:g}"
    # Final least-squares refit on the consensus set (the paper's last step). A consensus set
    # with constant x cannot be refitted; the hypothesis itself is then returned.
    members = np.flatnonzero(inliers)  # one mask scan for both gathers
    refit = lsq_fit(x.take(members), y.take(members))
    if refit is not None:
        scale, shift = refit
        inliers = count_inliers(scale, shift, x32, y32, cfg.threshold)
    return _Core(index, scale, shift, inliers, consensus, refit is not None, x32, y32)


class _Core(NamedTuple):
    """What the consensus fits of one support, seed and loss share (:func:`_consensus_core`)."""

    hypothesis: int
    scale: float
    shift: float
    inliers: NDArray[np.bool_]  # at (scale, shift)
    consensus: int  # inliers of the chosen hypothesis itself
    refitted: bool
    x32: NDArray[np.float32]
    y32: NDArray[np.float32]


def _fit_ransac(
    x: NDArray[np.floating],
    y: NDArray[np.floating],
    cfg: FitConfig,
    rng: np.random.Generator,
    *,
    shared: dict[Any, Any] | None = None,
) -> ScaleShift:
    return _consensus(x, y, cfg, rng, name="ransac", loss="ransac", local=False, shared=shared)


def _fit_msac(
    x: NDArray[np.floating],
    y: NDArray[np.floating],
    cfg: FitConfig,
    rng: np.random.Generator,
    *,
    shared: dict[Any, Any] | None = None,
) -> ScaleShift:
    return _consensus(x, y, cfg, rng, name="msac", loss="msac", local=False, shared=shared)


def _fit_lo_ransac(
    x: NDArray[np.floating],
    y: NDArray[np.floating],
    cfg: FitConfig,
    rng: np.random.Generator,
    *,
    shared: dict[Any, Any] | None = None,
) -> ScaleShift:
    return _consensus(x, y, cfg, rng, name="lo_ransac", loss="ransac", local=True, shared=shared)


# --------------------------------------------------------------------------- Theil–Sen


def _fit_theil_sen(
    x: NDArray[np.floating], y: NDArray[np.floating], cfg: FitConfig, rng: np.random.Generator
) -> ScaleShift:
    """Median of slopes over point pairs with distinct x; shift = median(y - s·x).

    All ``N(N-1)/2`` pairs when that is at most ``theil_sen_pairs``; otherwise that many pairs
    drawn uniformly (two distinct indices each), a randomised approximation whose slope error
    shrinks as ``1/sqrt(pairs)``.
    """
    n = x.shape[0]
    if n < 2:
        return ScaleShift.failure(
            f"need at least 2 points, got {n}", estimator="theil_sen", n_points=n
        )
    xd = x.astype(np.float64)
    yd = y.astype(np.float64)
    if n * (n - 1) // 2 <= cfg.theil_sen_pairs:
        i, j = np.triu_indices(n, k=1)
    else:
        i = rng.integers(0, n, size=cfg.theil_sen_pairs)
        j = i + rng.integers(1, n, size=cfg.theil_sen_pairs)
        # (i + k) % n, as 0 < i + k < 2n: as unsigned, j - n wraps above j where j < n, so the
        # smaller of j and j - n is the remainder (6x faster than a masked subtraction)
        u = j.view(np.uint64)
        j = np.minimum(u, np.subtract(u, np.uint64(n)), out=u).view(np.int64)
    slopes = _pair_slopes(xd, yd, i, j)
    if slopes is None:
        return ScaleShift.failure(
            "x is constant: the scale is undetermined", estimator="theil_sen", n_points=n
        )
    scale = _median(slopes)
    shift = _median(yd - scale * xd)
    return ScaleShift(scale, shift, estimator="theil_sen", n_points=n)


def _pair_slopes(
    xd: NDArray[np.float64], yd: NDArray[np.float64], i: NDArray[np.intp], j: NDArray[np.intp]
) -> NDArray[np.float64] | None:
    """``(y_j - y_i) / (x_j - x_i)`` over the pairs whose x differ by more than rounding noise
    (:func:`~rsd.calib._linear.is_degenerate_spread` of the pair), or None when none does.

    The values of ``(yd[j] - yd[i]) / dx`` masked by ``~is_degenerate_spread(dx², 1, x̄_pair)``,
    from each point gathered once and the temporaries reused: the same floating-point operations
    on the same operands, so the same slopes to the bit, in about half the time.
    """
    xi, xj = xd.take(i), xd.take(j)
    dx = np.subtract(xj, xi)
    pair_mean = np.multiply(np.add(xi, xj, out=xj), 0.5, out=xj)
    keep = np.logical_not(
        is_degenerate_spread(np.multiply(dx, dx, out=xi), 1, pair_mean, in_place=True)
    )
    dy = np.subtract(yd.take(j), yd.take(i))
    if keep.all():
        return np.divide(dy, dx, out=dy)
    if not keep.any():
        return None
    return np.divide(dy[keep], dx[keep])
