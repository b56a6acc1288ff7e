"""The Huber M-estimator behind ``ESTIMATORS["huber"]``: IRLS with a MAD scale, accelerated.

Split from :mod:`rsd.calib._fits` (the other fit families) because the iteration, its reused
buffers and its acceleration are one concept of their own.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rsd.calib._fits import _fit_lsq, _median_in_place
from rsd.calib._linear import weighted_lsq_fit
from rsd.calib._scale_shift import ScaleShift

if TYPE_CHECKING:
    from rsd.calib.estimators import FitConfig


def _fit_huber(
    x: NDArray[np.floating], y: NDArray[np.floating], cfg: FitConfig, rng: np.random.Generator
) -> ScaleShift:
    """IRLS for ``min Σ ρ(r_i)`` with Huber's ρ: weights ``w = min(1, δ/|r|)``.

    Starts from least squares; ``δ = huber_delta`` or ``huber_k · 1.4826 · MAD(r)`` re-estimated
    each iteration. One iteration is the map ``G``: the weighted least squares at the current
    residuals' weights. Converged when ``G`` moves the fit by ``|Δs| <= tol·(1+|s|)`` and
    ``|Δt| <= tol·(1+|t|)``; the answer is that last ``G`` (its fixed point to ``tol``).

    Once the fit has settled (a step below 1e-3, relative), the iterate is Anderson-accelerated
    with a memory of one (:class:`_Secant`): plain IRLS converges linearly, about twice as many
    iterations, each the same full pass over the points. On 448 fits of three suites' frames
    (docs/calibration.md, Huber) the mean count fell from 21-24 to 12-14 and the fits left
    unconverged at the 50-iteration cap from 16 to none, every answer within 7.2e-7 (relative)
    of the fixed point plain IRLS reaches when let run.

    Each iteration works in five arrays allocated once (:class:`_HuberBuffers`, passed to
    :func:`~rsd.calib._linear.weighted_lsq_fit` as its ``work``), with ``np.median``'s value from
    one partition (:func:`_median_in_place`), instead of a dozen fresh arrays per iteration.
    """
    n = x.shape[0]
    start = _fit_lsq(x, y, cfg, rng)
    if not start:
        return dataclasses.replace(start, estimator="huber")
    scale, shift = start.scale, start.shift
    xd = x.astype(np.float64)
    yd = y.astype(np.float64)
    buf = _HuberBuffers(n)
    accel = _Secant()
    iterations = 0
    for iterations in range(1, cfg.max_irls_iterations + 1):
        r = buf.residuals(xd, yd, scale, shift)
        if cfg.huber_delta is not None:
            delta = cfg.huber_delta
        else:
            sigma = 1.4826 * buf.mad(r)
            if sigma == 0.0:
                break  # half or more of the points fit exactly: the current model is the answer
            delta = cfg.huber_k * sigma
        fit = weighted_lsq_fit(xd, yd, buf.weights(r, delta), work=(buf.a, buf.b, buf.c))
        if fit is None:
            return ScaleShift.failure("weighted x has no spread", estimator="huber", n_points=n)
        ds, dt = abs(fit[0] - scale), abs(fit[1] - shift)
        if ds <= cfg.tol * (1 + abs(fit[0])) and dt <= cfg.tol * (1 + abs(fit[1])):
            scale, shift = fit
            break
        if iterations == cfg.max_irls_iterations:
            scale, shift = fit  # unconverged: the last weighted fit, not an extrapolation
            break
        scale, shift = accel.step((scale, shift), fit)
    return ScaleShift(scale, shift, estimator="huber", n_points=n, iterations=iterations)


class _Secant:
    """Anderson acceleration with a memory of one (a secant step) of a fixed-point iteration
    ``θ ← G(θ)`` in two unknowns (Walker & Ni, SIAM J. Numer. Anal. 2011).

    With the residual ``f = G(θ) - θ`` of this iterate and the last one, the next iterate is
    ``G(θ) - γ·(G(θ) - G(θ_prev))``, ``γ = (Δf·f)/(Δf·Δf)`` in the convergence test's scaling
    (each unknown divided by ``1 + |G(θ)|``): the point on the line through the last two maps
    whose predicted residual is smallest. A plain step ``θ ← G(θ)`` is taken instead on the
    first step, while the scaled residual is above :attr:`SETTLED` (far from a fixed point, an
    extrapolation can leap into another one's basin: one fit of the outlier sweep did), when it
    grew, and when ``Δf`` vanishes. Only the path changes:
    the fit ends on the same test of ``G``, so its answer is a fixed point of the same estimator.
    """

    #: The scaled step below which the iteration is accelerated.
    SETTLED = 1e-3

    def __init__(self) -> None:
        self._last: tuple[float, float, float, float, float] | None = None  # f, G(θ), |f|²

    def step(self, theta: tuple[float, float], mapped: tuple[float, float]) -> tuple[float, float]:
        """The next iterate after ``theta``, whose map is ``mapped = G(theta)``."""
        w0, w1 = 1.0 / (1.0 + abs(mapped[0])), 1.0 / (1.0 + abs(mapped[1]))
        f0, f1 = mapped[0] - theta[0], mapped[1] - theta[1]
        norm = (f0 * w0) ** 2 + (f1 * w1) ** 2
        last, self._last = self._last, (f0, f1, mapped[0], mapped[1], norm)
        if last is None or norm > last[4] or norm > _Secant.SETTLED**2:
            return mapped
        d0, d1 = (f0 - last[0]) * w0, (f1 - last[1]) * w1
        dd = d0 * d0 + d1 * d1
        if dd == 0.0:
            return mapped
        gamma = (d0 * f0 * w0 + d1 * f1 * w1) / dd
        return (
            mapped[0] - gamma * (mapped[0] - last[2]),
            mapped[1] - gamma * (mapped[1] - last[3]),
        )


class _HuberBuffers:
    """The arrays of one Huber IRLS, reused by every iteration (float64, shape (N,))."""

    def __init__(self, n: int) -> None:
        self.r, self.w, self.a, self.b, self.c = (np.empty(n) for _ in range(5))

    def residuals(
        self, xd: NDArray[np.float64], yd: NDArray[np.float64], scale: float, shift: float
    ) -> NDArray[np.float64]:
        """``yd - (scale·xd + shift)``."""
        np.multiply(xd, scale, out=self.a)
        np.add(self.a, shift, out=self.a)
        return np.subtract(yd, self.a, out=self.r)

    def mad(self, r: NDArray[np.float64]) -> float:
        """``median(|r - median(r)|)``."""
        np.copyto(self.a, r)
        center = _median_in_place(self.a)
        np.subtract(r, center, out=self.a)
        np.abs(self.a, out=self.a)
        return _median_in_place(self.a)

    def weights(self, r: NDArray[np.float64], delta: float) -> NDArray[np.float64]:
        """``min(1, delta / |r|)`` (1 where ``r`` is 0)."""
        np.abs(r, out=self.w)
        with np.errstate(divide="ignore"):
            np.divide(delta, self.w, out=self.w)
        return np.minimum(1.0, self.w, out=self.w)
