"""Outlier stress: a metric against the relative teacher's outlier rate, and breakdown points.

Breakdown point (of one method, fit space and outlier model): the lowest swept outlier rate
r > 0 at which the method's mean error over frames

1. is worse than the baseline's (the uncalibrated metric teacher) at the same setting, or
2. exceeds ``BREAKDOWN_FACTOR`` (2) times the method's own error at 0 % outliers,

whichever comes first. "Error" is the metric itself for error metrics (AbsRel, RMSE, ...) and
1 − δ for the accuracy metrics δ1–δ3. A method that never breaks down within the sweep has no
breakdown point ("none up to the largest rate"). The 0 % reference is the outlier model's own
rate-0 setting when the store has one, otherwise the clean setting ``("none", 0)``.

Fit breakdown point (of one method, fit space and outlier model, where the relative teacher has a
true map in that space): the lowest swept rate at which the median scale error |s/s* − 1| over
frames exceeds ``FIT_BREAKDOWN`` (5 %). It measures robustness itself: the outlier pixels stay
wrong in every calibrated label, but a robust fit still recovers the map.

Fitted (s, t) error, from ``calibrations``: scale error |s / s_true − 1| and shift error
|t − t_true| (in the fit space's units: metres in depth space, 1/m in disparity space), medians
over the frames whose calibration succeeded (status ``ok`` or ``fallback``).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rsd.report._format import HIGHER_IS_BETTER
from rsd.report.stats import Summary
from rsd.results.reader import CalibrationRow, Setting

__all__ = [
    "BREAKDOWN_FACTOR",
    "FIT_BREAKDOWN",
    "FitBreakdown",
    "FitError",
    "StressCurve",
    "breakdown_point",
    "fit_breakdowns",
    "fit_errors",
    "stress_curves",
]

BREAKDOWN_FACTOR = 2.0
FIT_BREAKDOWN = 0.05

CurveKey = tuple[str, str, str]  # method, space, outlier model


@dataclass(frozen=True)
class StressCurve:
    """One method's mean metric per outlier rate under one outlier model."""

    method: str
    space: str
    outlier_model: str
    rates: tuple[float, ...]
    summaries: tuple[Summary, ...]
    baseline: tuple[float | None, ...]  # baseline mean at each rate (None when not stored)
    breakdown: float | None
    reason: str  # why it broke down ("worse than baseline", "2x its 0 % error"), or ""


def _error(metric: str, value: float) -> float:
    return 1.0 - value if metric in HIGHER_IS_BETTER else value


def breakdown_point(
    rates: Sequence[float],
    values: Sequence[float],
    baseline: Sequence[float | None],
    *,
    metric: str,
    factor: float = BREAKDOWN_FACTOR,
) -> tuple[float | None, str]:
    """The breakdown rate of one curve (module docstring) and the rule that triggered.

    Parameters
    ----------
    rates : sequence of float
        Outlier rates (fractions), ascending; the first must be 0 (the clean reference).
    values : sequence of float
        The method's mean metric at each rate.
    baseline : sequence of float or None
        The baseline's mean metric at each rate (``None`` where unknown).
    metric : str
        The metric's name, to know its direction.
    """
    if not rates or rates[0] != 0.0:
        return None, ""
    clean = _error(metric, values[0])
    for r, v, b in zip(rates[1:], values[1:], baseline[1:]):
        e = _error(metric, v)
        if b is not None and e > _error(metric, b):
            return r, "worse than baseline"
        if e > factor * clean:
            return r, f"{factor:g}× its 0 % error"
    return None, ""


def stress_curves(
    summaries: Mapping[tuple[str, str, str, float], Summary | None],
    *,
    metric: str,
    baseline_method: str = "baseline",
) -> list[StressCurve]:
    """Curves for every (method, space, outlier model) with at least one rate > 0.

    ``summaries`` maps ``(method, space, outlier_model, outlier_rate)`` to the summary of
    ``metric``; the clean setting ``("none", 0.0)`` supplies the 0 % point of models that lack
    their own. The baseline gets no curve of its own: it is the reference line of the others.
    """
    by_curve: dict[CurveKey, dict[float, Summary]] = defaultdict(dict)
    clean: dict[tuple[str, str], Summary] = {}
    for (method, space, model, rate), s in summaries.items():
        if s is None:
            continue
        if model == "none":
            if rate == 0.0:
                clean[(method, space)] = s
            continue
        by_curve[(method, space, model)][rate] = s

    def baseline_at(space: str, model: str, rate: float) -> float | None:
        others = {k[1] for k in by_curve if k[0] == baseline_method}
        others |= {sp for (m, sp) in clean if m == baseline_method}
        spaces = [space, *sorted(others - {space})]
        for sp in spaces:
            s = by_curve.get((baseline_method, sp, model), {}).get(rate)
            if s is not None:
                return s.mean
        # The baseline never sees the relative teacher, so its clean value holds at every rate.
        for sp in spaces:
            if (c := clean.get((baseline_method, sp))) is not None:
                return c.mean
        return None

    curves = []
    for (method, space, model), points in sorted(by_curve.items()):
        if method == baseline_method or not any(r > 0 for r in points):
            continue
        if 0.0 not in points and (method, space) in clean:
            points = {0.0: clean[(method, space)], **points}
        rates = tuple(sorted(points))
        sums = tuple(points[r] for r in rates)
        base = tuple(baseline_at(space, model, r) for r in rates)
        bp, why = breakdown_point(rates, [s.mean for s in sums], base, metric=metric)
        curves.append(StressCurve(method, space, model, rates, sums, base, bp, why))
    return curves


@dataclass(frozen=True)
class FitError:
    """Median fitted (s, t) error over frames at one setting."""

    method: str
    space: str
    outlier_model: str
    outlier_rate: float
    scale_error: float | None  # median |s / s_true - 1|
    shift_error: float | None  # median |t - t_true|
    n: int  # calibrations with a fitted and a true map
    n_failed: int


def fit_errors(rows: Iterable[CalibrationRow]) -> list[FitError]:
    """Median scale and shift errors per (method, space, outlier setting)."""
    groups: dict[tuple[str, str, Setting], list[CalibrationRow]] = defaultdict(list)
    for r in rows:
        groups[(r.method, r.space, (r.outlier_model, r.outlier_rate))].append(r)
    out = []
    for (method, space, (model, rate)), members in sorted(groups.items()):
        scale, shift = [], []
        failed = 0
        for r in members:
            if r.status == "failed":
                failed += 1
                continue
            if None in (r.scale, r.shift, r.true_scale, r.true_shift):
                continue
            assert r.scale is not None and r.shift is not None
            assert r.true_scale is not None and r.true_shift is not None
            if r.true_scale != 0 and math.isfinite(r.scale) and math.isfinite(r.shift):
                scale.append(abs(r.scale / r.true_scale - 1.0))
                shift.append(abs(r.shift - r.true_shift))
        out.append(
            FitError(
                method,
                space,
                model,
                rate,
                float(np.median(scale)) if scale else None,
                float(np.median(shift)) if shift else None,
                len(scale),
                failed,
            )
        )
    return out


@dataclass(frozen=True)
class FitBreakdown:
    """The fit breakdown point of one (method, space, outlier model) (module docstring)."""

    method: str
    space: str
    outlier_model: str
    breakdown: float | None
    max_rate: float
    error_at_max: float | None


def fit_breakdowns(
    errors: Sequence[FitError], *, limit: float = FIT_BREAKDOWN
) -> list[FitBreakdown]:
    """Fit breakdown points from :func:`fit_errors` rows (the clean fit is every model's 0 % point)."""
    by_curve: dict[CurveKey, dict[float, float]] = defaultdict(dict)
    for e in errors:
        if e.scale_error is not None and e.outlier_model != "none":
            by_curve[(e.method, e.space, e.outlier_model)][e.outlier_rate] = e.scale_error
    out = []
    for (method, space, model), points in sorted(by_curve.items()):
        rates = sorted(points)
        bp = next((r for r in rates if points[r] > limit), None)
        out.append(FitBreakdown(method, space, model, bp, rates[-1], points[rates[-1]]))
    return out
