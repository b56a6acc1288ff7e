"""Pseudo-labels: calibrate a relative depth map to metric scale with a method of ``METHODS``.

``calibrate`` returns everything a benchmark needs (the map, the fit, the support, counts and
timings); ``pseudo_label`` is the thin wrapper that returns only the map.

Degenerate-input policy
-----------------------
* NaN/inf in either input: those pixels are never fitted, counted in ``n_nonfinite`` and
  reported with a :class:`NonFiniteInputWarning`. A non-finite *relative* value gives 0 in the
  output; a non-finite *metric* value is treated like a metric 0 ("no value": the pixel is still
  calibrated from its relative value unless ``restrict_to_valid``). The ``baseline`` map and a
  fallback map have 0 wherever the metric teacher is non-finite.
* The fit fails (no valid or support pixels, fewer support pixels than ``sample_size``, constant
  relative values, no consensus): the result *falls back* to the metric teacher's map
  (``fallback=True``, ``reason`` says why) with a :class:`CalibrationFallbackWarning`. A failed fit
  never produces a map.
* Calibrated values that are not valid depths (``s·rel + t <= 0`` in depth space; ``s·rel + t <= 0``
  before inversion in disparity space, or an inverse that overflows float32) are set to 0
  (invalid) and counted in ``n_nonpositive`` / ``n_overflow``; inf is never returned.

Long because: :func:`calibrate` is one algorithm with the degenerate-input policy above, and
:class:`CalibrationResult` documents each of the fields it fills; both change together.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import check_array
from rsd.calib._scale_shift import ScaleShift
from rsd.calib._warnings import CalibrationFallbackWarning, NonFiniteInputWarning
from rsd.calib.estimators import _fit_checked, make_rng
from rsd.calib.methods import METHODS
from rsd.calib.options import CalibrationOptions
from rsd.calib.regions import FIT_REGIONS
from rsd.calib.spaces import SPACES
from rsd.calib.support import SUPPORTS

__all__ = ["CalibrationResult", "FrameCalibrator", "calibrate", "pseudo_label"]


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Everything :func:`calibrate` computed for one frame.

    Attributes
    ----------
    depth : ndarray of shape (H, W), float32, metres, 0 = invalid
        The pseudo-label (the metric teacher's map for ``baseline`` and on fallback).
    method, space : str
        The method and fit space used.
    fit_region : str
        The fit region (:mod:`rsd.calib.regions`): ``all``, ``uncapped`` or ``eval`` (an oracle).
    fit : ScaleShift or None
        The fit in the space's units (``y ≈ scale·relative + shift``); ``None`` for ``baseline``;
        falsy when the fit failed.
    support : ndarray of shape (H, W), bool, or None
        The pixels the fit used; ``None`` for ``baseline``.
    threshold : float or None
        Inlier threshold used, in the space's unit (m or 1/m).
    n_pixels, n_valid, n_support : int
        Pixels in the frame; pixels of the fit region (finite, metric > 0, within ``valid`` and
        the region); support pixels.
    n_nonfinite : int
        Pixels with NaN/inf in either input.
    n_nonpositive : int
        Output pixels set to 0 because the calibrated value was <= 0 (or, in disparity space,
        its inverse would be).
    n_overflow : int
        Disparity space: output pixels set to 0 because ``1/(s·rel + t)`` overflows float32.
    n_clipped : int
        Output pixels above ``metric_cap`` set to ``metric_cap`` (``clip_to_cap``).
    fallback : bool
        True when the fit failed and ``depth`` is the metric teacher's map.
    reason : str or None
        Why the fit failed.
    inlier_fraction : float or None
        Fraction of support pixels with ``|target - (s·rel + t)| <= threshold`` under the final
        fit, for every estimator; ``None`` for ``baseline`` and on fallback (a lazy property).
    timings : dict of str to float
        Seconds spent in ``support``, ``fit``, ``apply`` and in ``total``.
    """

    depth: NDArray[np.float32]
    method: str
    space: str
    fit_region: str
    fit: ScaleShift | None
    support: NDArray[np.bool_] | None
    threshold: float | None
    n_pixels: int
    n_valid: int
    n_support: int
    n_nonfinite: int = 0
    n_nonpositive: int = 0
    n_overflow: int = 0
    n_clipped: int = 0
    fallback: bool = False
    reason: str | None = None
    timings: dict[str, float] = field(default_factory=dict)
    _points: tuple[NDArray[np.floating], NDArray[np.floating]] | None = field(
        default=None, repr=False
    )

    @cached_property
    def inlier_fraction(self) -> float | None:
        """Fraction of support pixels with ``|target - (s·rel + t)| <= threshold`` under the fit.

        Defined for every estimator (computed on first access for those without an inlier
        mask); ``None`` for ``baseline`` and on fallback.
        """
        if not self.fit or self.threshold is None:
            return None
        if self.fit.inliers is not None:
            return self.fit.inlier_fraction
        if self._points is None or self._points[0].size == 0:
            return None
        x, y = self._points
        resid = np.abs(y - self.fit.apply(x))
        return float(np.count_nonzero(resid <= self.threshold)) / resid.size

    @property
    def scale(self) -> float | None:
        """The fitted scale, or ``None`` for ``baseline``/fallback."""
        return self.fit.scale if self.fit else None

    @property
    def shift(self) -> float | None:
        """The fitted shift, or ``None`` for ``baseline``/fallback."""
        return self.fit.shift if self.fit else None

    @property
    def n_invalidated(self) -> int:
        """Output pixels the calibration set to 0: ``n_nonpositive + n_overflow``."""
        return self.n_nonpositive + self.n_overflow

    def summary(self) -> dict[str, Any]:
        """A JSON-ready dict of the scalars (no arrays)."""
        return {
            "method": self.method,
            "space": self.space,
            "fit_region": self.fit_region,
            "scale": self.scale,
            "shift": self.shift,
            "threshold": self.threshold,
            "n_pixels": self.n_pixels,
            "n_valid": self.n_valid,
            "n_support": self.n_support,
            "n_nonfinite": self.n_nonfinite,
            "n_nonpositive": self.n_nonpositive,
            "n_overflow": self.n_overflow,
            "n_clipped": self.n_clipped,
            "fallback": self.fallback,
            "reason": self.reason,
            "inlier_fraction": self.inlier_fraction,
            "consensus": None if self.fit is None else self.fit.consensus,
            "timings": dict(self.timings),
        }


def _teacher_map(
    metric: NDArray[np.float32], finite: NDArray[np.bool_] | None
) -> NDArray[np.float32]:
    """The metric teacher's map with NaN/inf and negative values turned into 0 (invalid)."""
    out = metric.copy()
    bad = ~(out > 0)  # also True for NaN
    if bad.any():
        np.putmask(out, bad, 0.0)
    if finite is not None:
        np.putmask(out, ~finite, 0.0)
    return out


def _apply(
    fit: ScaleShift, relative: NDArray[np.float32], inverse: bool
) -> tuple[NDArray[np.float32], int, int]:
    """Calibrated depth from the fit; invalid values set to 0.

    Returns ``(depth, n_nonpositive, n_overflow)``, counting only pixels whose relative value is
    finite (the others are already counted as non-finite input).
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # handled and counted below
        return _apply_unchecked(np.float32(fit.scale), np.float32(fit.shift), relative, inverse)


def _apply_unchecked(
    scale: np.float32, shift: np.float32, relative: NDArray[np.float32], inverse: bool
) -> tuple[NDArray[np.float32], int, int]:
    out = relative * scale
    out += shift
    # float32 a·r + b is monotonic in r, so the extreme inputs give the extreme outputs exactly:
    # when both are finite and valid, so is every pixel, and the per-pixel checks are skipped.
    ends = np.array([relative.min(), relative.max()], dtype=np.float32) * scale + shift
    if np.isfinite(ends).all():
        smallest = ends.min()
        if not inverse and smallest > 0:
            return out, 0, 0
        if inverse and smallest > np.float32(1.0) / np.finfo(np.float32).max:
            np.reciprocal(out, out=out)
            return out, 0, 0
    finite_in = np.isfinite(relative)
    positive = out > 0
    n_nonpositive = int(np.count_nonzero(finite_in & ~positive))
    if inverse:
        np.reciprocal(out, out=out)
    good = positive & (out < np.inf)
    n_overflow = int(np.count_nonzero(finite_in & positive & ~good))
    np.putmask(out, ~good, 0.0)
    return out, n_nonpositive, n_overflow


def calibrate(
    metric_depth: ArrayLike,
    relative: ArrayLike,
    options: CalibrationOptions | None = None,
    *,
    valid: ArrayLike | None = None,
    region: ArrayLike | None = None,
    **overrides: Any,
) -> CalibrationResult:
    """Calibrate a relative depth map to metric scale and report how.

    Parameters
    ----------
    metric_depth : array_like of shape (H, W), float, metres, 0 = invalid
        The metric teacher's depth. Supplies the scale and the support pixels.
    relative : array_like of shape (H, W), float, unitless
        The relative teacher's output: affine in depth (``space="depth"``) or in inverse depth
        (``space="disparity"``, what Depth Anything and MiDaS produce). Both inputs are
        converted to float32, rsd's depth convention.
    options : CalibrationOptions, optional
        Method, fit space, fit region, thresholds, estimator options, ... (default:
        ``CalibrationOptions()``, whose table of defaults is in :mod:`rsd.calib.options`).
    valid : array_like of shape (H, W), bool, optional
        Extra mask of pixels allowed in the fit (e.g. excluding known-bad classes), whatever the
        fit region.
    region : array_like of shape (H, W), bool, optional
        The mask of the ``eval`` fit region (required there, ignored otherwise).
    **overrides
        Any option by name, on top of ``options``: ``method`` (a name in :data:`METHODS`,
        default ``"masked_ransac"``), ``space`` (``"depth"`` fits ``d ≈ s·rel + t``, the paper's
        Eq. 1 taken literally; ``"disparity"``, the default, fits ``1/d ≈ s·rel + t`` and
        inverts), ``fit_region`` (``"all"``, ``"uncapped"`` — the default: ``all`` minus pixels
        where the metric teacher is at ``metric_cap`` — or ``"eval"``: ``all`` within ``region``,
        an oracle when ``region`` comes from ground truth; the support percentiles are taken over
        the fit region), ``seed``, ``metric_cap``, ``clip_to_cap`` (calibrated depths above
        ``metric_cap`` become ``metric_cap``: without it a disparity fit turns sky into depths of
        10⁵ m that a student would learn), ``threshold`` (in the space's unit, see
        :mod:`rsd.calib.spaces`), ``low``/``high``, ``restrict_to_valid`` and the estimator
        options of :class:`rsd.calib.estimators.FitConfig` (``iterations``, ``sample_size``, ...).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    RsdInputError
        Non-2-D, non-numeric or mismatched arrays, unknown method/space/option, bad option values.

    Warns
    -----
    NonFiniteInputWarning
        NaN/inf pixels in the inputs (treated as invalid).
    CalibrationFallbackWarning
        The fit failed; the metric teacher's map is returned.
    """
    t_start = time.perf_counter()
    opts = CalibrationOptions.resolve(options, overrides)  # bad options first, as always
    frame = FrameCalibrator(metric_depth, relative, valid=valid, region=region)
    result = frame.calibrate(opts)
    result.timings["total"] = time.perf_counter() - t_start  # the input checks included
    return result


class FrameCalibrator:
    """One frame's teacher maps, checked once and calibrated with any number of options.

    ``FrameCalibrator(metric, relative, valid=..., region=...).calibrate(options, **overrides)``
    is :func:`calibrate` (same arguments, same result to the bit), and the parts every fit of the
    frame shares are computed once: the input checks and conversions, the non-finite pixels, each
    fit region's valid pixels, each support (the p10/p90 percentiles of the metric teacher over
    the region) with its gathered points, their targets in each fit space, and what consensus
    fits of the same points and seed have in common (``msac`` reuses ``ransac``'s hypotheses,
    ``lo_ransac`` its selection and refit; see :func:`rsd.calib._fits._consensus`). A benchmark's
    fused task fits tens of methods × spaces on one frame through one of these; the shared arrays
    are read-only. A support's time is counted in the ``support`` timing of the first fit that
    needed it (0 for the others).
    """

    def __init__(
        self,
        metric_depth: ArrayLike,
        relative: ArrayLike,
        *,
        valid: ArrayLike | None = None,
        region: ArrayLike | None = None,
    ) -> None:
        metric = check_array(metric_depth, name="metric_depth", ndim=2, dtype_kind="fiu")
        rel = check_array(relative, name="relative", shape=metric.shape, dtype_kind="fiu")
        # read-only views: the caller's own float32 arrays stay writable
        self.metric = _read_only(np.ascontiguousarray(metric, dtype=np.float32).view())
        self.relative = _read_only(np.ascontiguousarray(rel, dtype=np.float32).view())
        self._user_valid = None
        if valid is not None:
            self._user_valid = check_array(valid, name="valid", shape=metric.shape, dtype_kind="b")
        self._region_arg = region
        self._region_mask: NDArray[np.bool_] | None = None
        finite_m = np.isfinite(self.metric)
        finite_r = np.isfinite(self.relative)
        all_finite = bool(finite_m.all()) and bool(finite_r.all())
        self._finite = None if all_finite else finite_m & finite_r
        self.n_nonfinite = (
            0 if self._finite is None else metric.size - int(np.count_nonzero(self._finite))
        )
        self._base_valid: NDArray[np.bool_] | None = None
        self._valid: dict[tuple[str, float], tuple[NDArray[np.bool_], int]] = {}
        self._support: dict[tuple[Any, ...], tuple[NDArray[np.bool_], int, Any, Any]] = {}
        self._targets: dict[tuple[Any, ...], NDArray[np.floating]] = {}  # by support key + space
        # By support key + space + seed: what consensus fits of the same points share
        self._shared: dict[tuple[Any, ...], dict[Any, Any]] = {}

    def _region(self, fit_region: str) -> NDArray[np.bool_] | None:
        if self._region_arg is None or fit_region != "eval":
            return None
        if self._region_mask is None:
            self._region_mask = check_array(
                self._region_arg, name="region", shape=self.metric.shape, dtype_kind="b"
            )
        return self._region_mask

    def _valid_pixels(
        self, fit_region: str, metric_cap: float
    ) -> tuple[NDArray[np.bool_], int, bool]:
        """``(valid mask of the fit region, its count, whether any pixel was valid before it)``."""
        if self._base_valid is None:
            with np.errstate(invalid="ignore"):
                base = self.metric > 0
            if self._finite is not None:
                base &= self._finite
            if self._user_valid is not None:
                base &= self._user_valid
            self._base_valid = _read_only(base)
        key = (fit_region, metric_cap)
        if key not in self._valid:
            mask = FIT_REGIONS[fit_region].select(
                self.metric, self._base_valid, metric_cap, self._region(fit_region)
            )
            self._valid[key] = (_read_only(mask), int(np.count_nonzero(mask)))
        mask, n_valid = self._valid[key]
        return mask, n_valid, bool(self._base_valid.any())

    def _points(
        self, key: tuple[str, float, str, float, float], space: str
    ) -> tuple[NDArray[np.bool_], int, Any, Any]:
        """``(support mask, its count, relative values, targets in space)`` at the support pixels
        of ``key = (fit_region, metric_cap, support name, low, high)``."""
        fit_region, metric_cap, support_name, low, high = key
        if key not in self._support:
            valid_mask, _, _ = self._valid_pixels(fit_region, metric_cap)
            support = SUPPORTS[support_name].select(self.metric, valid_mask, low, high)
            n_support = int(np.count_nonzero(support))
            if n_support == support.size:
                x, target = self.relative.ravel(), self.metric.ravel()
            else:
                # One scan of the mask for the indices, then two cheap gathers: ~2× faster than
                # compressing both arrays (each np.compress re-scans the mask, missing a branch per run).
                index = np.flatnonzero(support)
                x, target = self.relative.ravel().take(index), self.metric.ravel().take(index)
            self._support[key] = (_read_only(support), n_support, _read_only(x), _read_only(target))
        support, n_support, x, target = self._support[key]
        if (*key, space) not in self._targets:
            self._targets[(*key, space)] = _read_only(SPACES[space].to_target(target))
        return support, n_support, x, self._targets[(*key, space)]

    def calibrate(
        self, options: CalibrationOptions | None = None, **overrides: Any
    ) -> CalibrationResult:
        """:func:`calibrate` of this frame's maps with ``options`` and ``overrides``."""
        t_start = time.perf_counter()
        opts = CalibrationOptions.resolve(options, overrides)
        method, space, fit_region = opts.method, opts.space, opts.fit_region
        meth = METHODS[method]
        fit_space = SPACES[space]
        FIT_REGIONS[fit_region]  # an unknown name raises, listing the known ones
        metric, rel, finite = self.metric, self.relative, self._finite
        metric_cap, low, high = float(opts.metric_cap), float(opts.low), float(opts.high)
        thr = opts.inlier_threshold
        cfg = opts.fit_config
        rng = make_rng(opts.seed)
        n_pixels, n_nonfinite = metric.size, self.n_nonfinite
        if n_nonfinite:
            warnings.warn(
                f"{n_nonfinite} pixel(s) with NaN/inf in metric_depth or relative are treated as invalid",
                NonFiniteInputWarning,
                stacklevel=3,
            )

        if meth.estimator is None:  # baseline: the metric teacher unchanged
            depth = _teacher_map(metric, finite)
            total = time.perf_counter() - t_start
            return CalibrationResult(
                depth, method, space, fit_region, None, None, None, n_pixels, int(np.count_nonzero(depth)), 0,
                n_nonfinite=n_nonfinite, timings={"support": 0.0, "fit": 0.0, "apply": total, "total": total},
            )  # fmt: skip

        t0 = time.perf_counter()
        valid_mask, n_valid, any_valid = self._valid_pixels(fit_region, metric_cap)
        assert meth.support is not None
        points = (fit_region, metric_cap, meth.support, low, high)
        support, n_support, x, y = self._points(points, space)
        t1 = time.perf_counter()
        if n_support == 0:
            if n_valid:
                reason = "no support pixels"
            else:
                reason = (
                    "no valid pixels"
                    if not any_valid
                    else f"no valid pixels in fit region {fit_region!r}"
                )
            fit = ScaleShift.failure(reason, estimator=meth.estimator, n_points=0)
        else:
            shared = None
            if not isinstance(opts.seed, np.random.Generator):  # an int seed: a known start
                shared = self._shared.setdefault((*points, space, opts.seed), {})
            fit = _fit_checked(x, y, meth.estimator, cfg, rng, shared=shared)
        t2 = time.perf_counter()

        if not fit:
            warnings.warn(
                f"{method}: fit failed ({fit.reason}); returning the metric teacher's map",
                CalibrationFallbackWarning,
                stacklevel=3,
            )
            depth = _teacher_map(metric, finite)
            t3 = time.perf_counter()
            return CalibrationResult(
                depth, method, space, fit_region, fit, support, thr, n_pixels, n_valid, n_support,
                n_nonfinite=n_nonfinite, fallback=True, reason=fit.reason,
                timings={"support": t1 - t0, "fit": t2 - t1, "apply": t3 - t2, "total": t3 - t_start},
            )  # fmt: skip

        depth, n_nonpositive, n_overflow = _apply(fit, rel, fit_space.inverse)
        n_clipped = 0
        if (
            opts.clip_to_cap
        ):  # nothing above the metric teacher's range (disparity fits of sky give 1e5 m)
            above = depth > np.float32(metric_cap)
            n_clipped = int(np.count_nonzero(above))
            if n_clipped:
                np.putmask(depth, above, np.float32(metric_cap))
        if opts.restrict_to_valid:
            np.putmask(depth, ~valid_mask, 0.0)
        t3 = time.perf_counter()
        return CalibrationResult(
            depth, method, space, fit_region, fit, support, thr, n_pixels, n_valid, n_support,
            n_nonfinite=n_nonfinite, n_nonpositive=n_nonpositive, n_overflow=n_overflow, n_clipped=n_clipped,
            _points=(x, y),
            timings={"support": t1 - t0, "fit": t2 - t1, "apply": t3 - t2, "total": time.perf_counter() - t_start},
        )  # fmt: skip


def _read_only(a: NDArray[Any]) -> NDArray[Any]:
    """``a`` marked read-only: shared by every fit of a :class:`FrameCalibrator`."""
    a.flags.writeable = False
    return a


def pseudo_label(
    metric_depth: ArrayLike,
    relative: ArrayLike,
    options: CalibrationOptions | None = None,
    **overrides: Any,
) -> NDArray[np.float32]:
    """Metric pseudo-label from a metric and a relative teacher: ``calibrate(...).depth``.

    Parameters
    ----------
    metric_depth : array_like of shape (H, W), float, metres, 0 = invalid
    relative : array_like of shape (H, W), float, unitless
    options : CalibrationOptions, optional
        See :func:`calibrate`.
    **overrides
        Any keyword of :func:`calibrate` (``method``, ``space``, ``fit_region``, ``seed``,
        ``threshold``, ``valid``, ``region``, ``metric_cap``, ``iterations``, ``sample_size``,
        ``low``, ``high``, ``restrict_to_valid``, estimator options).

    Returns
    -------
    ndarray of shape (H, W), float32, metres, 0 = invalid
        On a failed fit, the metric teacher's map (with a :class:`CalibrationFallbackWarning`).

    Examples
    --------
    >>> import numpy as np
    >>> metric = np.linspace(2.0, 60.0, 64 * 64, dtype=np.float32).reshape(64, 64)
    >>> relative = (metric - 1.0) / 4.0
    >>> depth = pseudo_label(metric, relative, method="masked_mse")
    >>> bool(np.allclose(depth, metric, atol=1e-4))
    True
    """
    return calibrate(metric_depth, relative, options, **overrides).depth
