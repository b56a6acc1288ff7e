"""Scale-shift estimators ``y ≈ scale·x + shift`` and their registry.

=============  ==============================================================================
name           estimator
=============  ==============================================================================
``lsq``        closed-form least squares (the paper's "MSE")
``ransac``     RANSAC exactly as in the paper: ``iterations`` hypotheses, each the least-squares
               fit of ``sample_size`` random points; inlier ⇔ ``|y - (s·x + t)| <= threshold``;
               the largest consensus wins; final least-squares refit on its inliers
               (Fischler & Bolles 1981)
``msac``       as ``ransac`` but the winner minimises the truncated quadratic cost
               ``Σ min(r², threshold²)`` instead of maximising the inlier count (Torr & Zisserman,
               "MLESAC", CVIU 2000)
``lo_ransac``  ``ransac`` plus local optimisation of the winner: iterated least squares on its
               inliers, kept while the consensus grows (Chum, Matas & Kittler, "Locally optimized
               RANSAC", DAGM 2003)
``huber``      Huber M-estimator by iteratively re-weighted least squares, scale by the MAD
               (Huber 1964; Holland & Welsch 1977)
``theil_sen``  median of pairwise slopes, shift = median of ``y - s·x`` (Theil 1950; Sen 1968);
               randomised over ``theil_sen_pairs`` pairs for large inputs
=============  ==============================================================================

Failure policy: API misuse (wrong shapes or dtypes, unknown names, options out of range) raises
:class:`rsd._validate.RsdInputError`; problems of the *data* (fewer points than needed, constant
``x``, non-finite values, no consensus) return a falsy :class:`ScaleShift` with a ``reason``.

New estimators plug in with ``ESTIMATORS.register(name, Estimator(...))``.

The fit functions themselves are in :mod:`rsd.calib._fits` (Huber's in :mod:`rsd.calib._huber`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_array, check_range
from rsd.calib._fits import (
    _fit_lo_ransac,
    _fit_lsq,
    _fit_msac,
    _fit_ransac,
    _fit_theil_sen,
)
from rsd.calib._huber import _fit_huber
from rsd.calib._hypotheses import (
    DEFAULT_SCHEDULE,
)
from rsd.calib._registry import Registry
from rsd.calib._scale_shift import ScaleShift

__all__ = ["ESTIMATORS", "Estimator", "FitConfig", "fit_scale_shift", "make_rng"]


@dataclass(frozen=True)
class FitConfig:
    """Options of every estimator (each uses the ones that concern it).

    Attributes
    ----------
    iterations : int
        Consensus estimators: number of hypotheses (paper: 1000).
    sample_size : int
        Consensus estimators: points per hypothesis sample (paper: 50). Samples are drawn
        without replacement.
    threshold : float
        Inlier threshold on ``|y - (s·x + t)|``, in the units of ``y`` (paper: 0.1 m in depth
        space). Also the MSAC truncation and the inlier mask reported by every estimator.
    schedule : tuple of (int, int)
        Preemptive scoring schedule ``((m, keep), ...)``: score survivors on ``m`` random points,
        keep the ``keep`` best, then score the last survivors exactly. ``()`` scores every
        hypothesis exactly on all points (brute force).
    local_iterations : int
        ``lo_ransac``: maximum rounds of local optimisation.
    huber_k : float
        ``huber``: tuning constant; ``delta = huber_k · sigma`` (1.345 gives 95 % efficiency
        under Gaussian noise).
    huber_delta : float or None
        ``huber``: fixed transition point in ``y`` units; ``None`` re-estimates
        ``sigma = 1.4826 · MAD`` of the residuals every iteration.
    max_irls_iterations : int
        ``huber``: re-weighting iterations at most.
    tol : float
        ``huber``: stop when scale and shift change by less than ``tol`` (relative).
    theil_sen_pairs : int
        ``theil_sen``: number of random point pairs; all pairs are used when there are fewer.
    """

    iterations: int = 1000
    sample_size: int = 50
    threshold: float = 0.1
    schedule: tuple[tuple[int, int], ...] = DEFAULT_SCHEDULE
    local_iterations: int = 10
    huber_k: float = 1.345
    huber_delta: float | None = None
    max_irls_iterations: int = 50
    tol: float = 1e-10
    theil_sen_pairs: int = 200_000

    def validated(self) -> FitConfig:
        """Return ``self`` after checking every option's range (raises ``RsdInputError``)."""
        check_range(self.iterations, name="iterations", low=1)
        check_range(self.sample_size, name="sample_size", low=2)
        check_range(self.threshold, name="threshold", low=0.0, low_open=True)
        check_range(self.local_iterations, name="local_iterations", low=0)
        check_range(self.huber_k, name="huber_k", low=0.0, low_open=True)
        if self.huber_delta is not None:
            check_range(self.huber_delta, name="huber_delta", low=0.0, low_open=True)
        check_range(self.max_irls_iterations, name="max_irls_iterations", low=1)
        check_range(self.tol, name="tol", low=0.0)
        check_range(self.theil_sen_pairs, name="theil_sen_pairs", low=1)
        for m, keep in self.schedule:
            check_range(m, name="schedule subsample size", low=1)
            check_range(keep, name="schedule survivors", low=1)
        for name in (
            "iterations",
            "sample_size",
            "local_iterations",
            "max_irls_iterations",
            "theil_sen_pairs",
        ):
            if not isinstance(getattr(self, name), (int, np.integer)):
                raise RsdInputError(f"{name}: expected an int, got {getattr(self, name)!r}")
        return self


EstimatorFn = Callable[
    [NDArray[np.floating], NDArray[np.floating], FitConfig, np.random.Generator], ScaleShift
]


@dataclass(frozen=True)
class Estimator:
    """A registered estimator.

    Attributes
    ----------
    name : str
        Registry name.
    fit : callable
        ``fit(x, y, config, rng) -> ScaleShift`` with ``x, y`` finite float arrays of shape (N,).
    summary : str
        One line for tables and ``--help``.
    reference : str
        Where the estimator comes from.
    consensus : bool
        True when it draws hypotheses with :func:`rsd.calib._hypotheses.draw_hypotheses` from the
        generator (so a benchmark can reproduce them).
    """

    name: str
    fit: EstimatorFn
    summary: str
    reference: str
    consensus: bool = False


#: Registry of estimators by name.
ESTIMATORS: Registry[Estimator] = Registry("estimator")


def make_rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    """A generator from an int seed (or ``None`` → 0) or pass a Generator through; no global state."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        seed = 0
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise RsdInputError(f"seed: expected an int or numpy.random.Generator, got {seed!r}")
    if seed < 0:
        raise RsdInputError(f"seed: expected an int >= 0, got {seed!r}")
    return np.random.default_rng(int(seed))


for _est in (
    Estimator(
        "lsq",
        _fit_lsq,
        "closed-form least squares on all given points",
        "Legendre 1805; the paper's MSE",
    ),
    Estimator(
        "ransac",
        _fit_ransac,
        "largest consensus of least-squares fits of random samples, least-squares refit",
        "Fischler & Bolles, CACM 1981; the paper's settings",
        consensus=True,
    ),
    Estimator(
        "msac",
        _fit_msac,
        "as ransac, winner by truncated quadratic cost Σ min(r², τ²)",
        "Torr & Zisserman, CVIU 2000",
        consensus=True,
    ),
    Estimator(
        "lo_ransac",
        _fit_lo_ransac,
        "ransac with local optimisation (iterated least squares on the inliers)",
        "Chum, Matas & Kittler, DAGM 2003",
        consensus=True,
    ),
    Estimator(
        "huber",
        _fit_huber,
        "Huber M-estimator by IRLS, MAD scale",
        "Huber 1964; Holland & Welsch 1977",
    ),
    Estimator(
        "theil_sen",
        _fit_theil_sen,
        "median of pairwise slopes (randomised)",
        "Theil 1950; Sen 1968",
    ),
):
    ESTIMATORS.register(_est.name, _est)


_OPTION_NAMES = tuple(f.name for f in dataclasses.fields(FitConfig))


def make_config(**options: Any) -> FitConfig:
    """Build a validated :class:`FitConfig`; unknown option names raise and list the known ones."""
    unknown = sorted(set(options) - set(_OPTION_NAMES))
    if unknown:
        raise RsdInputError(
            f"unknown estimator option(s) {', '.join(unknown)}; known: {', '.join(_OPTION_NAMES)}"
        )
    if "schedule" in options:
        options["schedule"] = tuple((int(m), int(k)) for m, k in options["schedule"])
    return FitConfig(**options).validated()


def _fit_checked(
    x: NDArray[np.floating],
    y: NDArray[np.floating],
    estimator: str,
    cfg: FitConfig,
    rng: np.random.Generator,
    *,
    shared: dict[Any, Any] | None = None,
) -> ScaleShift:
    """Fit with already validated, finite, 1-D float inputs (the core used by ``calibrate``).

    ``shared``: see :func:`rsd.calib._fits._consensus` (consensus estimators only; the others
    ignore it).
    """
    est = ESTIMATORS[estimator]
    if est.consensus and shared is not None:
        return est.fit(x, y, cfg, rng, shared=shared)  # type: ignore[call-arg]
    return est.fit(x, y, cfg, rng)


def fit_scale_shift(
    x: ArrayLike,
    y: ArrayLike,
    *,
    estimator: str = "ransac",
    iterations: int = FitConfig.iterations,
    sample_size: int = FitConfig.sample_size,
    threshold: float = FitConfig.threshold,
    seed: int | np.random.Generator | None = 0,
    **options: Any,
) -> ScaleShift:
    """Fit ``y ≈ scale·x + shift`` with a registered estimator.

    Parameters
    ----------
    x : array_like of shape (N,), real
        Predictor, e.g. relative depth (unitless).
    y : array_like of shape (N,), real
        Target, e.g. metric depth in metres (depth space) or inverse depth in 1/m (disparity).
    estimator : str, default "ransac"
        A name in :data:`ESTIMATORS`: ``lsq``, ``ransac``, ``msac``, ``lo_ransac``, ``huber``,
        ``theil_sen``.
    iterations : int, default 1000
        Hypotheses drawn by consensus estimators.
    sample_size : int, default 50
        Points per hypothesis (drawn without replacement).
    threshold : float, default 0.1
        Inlier threshold on ``|y - (scale·x + shift)|`` in the units of ``y``.
    seed : int or numpy.random.Generator, default 0
        Randomness of the sampling estimators; the same inputs and seed give the same result.
    **options
        Further :class:`FitConfig` fields (``schedule``, ``local_iterations``, ``huber_k``,
        ``huber_delta``, ``max_irls_iterations``, ``tol``, ``theil_sen_pairs``).

    Returns
    -------
    ScaleShift
        Truthy on success. Falsy, with ``reason``, when the data do not determine a fit: fewer
        points than needed (2, or ``sample_size`` for consensus estimators), constant ``x``,
        NaN/inf in ``x`` or ``y``, or no hypothesis with 2 inliers.

    Raises
    ------
    RsdInputError
        Arrays that are not 1-D, of different lengths or not real numbers; an unknown estimator
        or option; an option out of range.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 200)
    >>> fit = fit_scale_shift(x, 3.0 * x + 2.0, estimator="lsq")
    >>> round(fit.scale, 6), round(fit.shift, 6)
    (3.0, 2.0)
    """
    est = ESTIMATORS[estimator]
    cfg = make_config(
        iterations=iterations, sample_size=sample_size, threshold=threshold, **options
    )
    xa = check_array(x, name="x", ndim=1, dtype_kind="fiub")
    ya = check_array(y, name="y", ndim=1, dtype_kind="fiub")
    if xa.shape != ya.shape:
        raise RsdInputError(
            f"x and y: expected the same length, got {xa.shape[0]} and {ya.shape[0]}"
        )
    xf = xa if xa.dtype.kind == "f" and xa.dtype.itemsize >= 4 else xa.astype(np.float64)
    yf = ya if ya.dtype.kind == "f" and ya.dtype.itemsize >= 4 else ya.astype(np.float64)
    bad_x = int(xf.size - np.count_nonzero(np.isfinite(xf)))
    bad_y = int(yf.size - np.count_nonzero(np.isfinite(yf)))
    if bad_x or bad_y:
        return ScaleShift.failure(
            f"non-finite values: {bad_x} in x, {bad_y} in y; mask them out before fitting",
            estimator=estimator,
            n_points=int(xf.size),
        )
    return est.fit(xf, yf, cfg, make_rng(seed))
