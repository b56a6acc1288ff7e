"""Does a run reproduce the paper? Its claims as pass/fail rows, each with a paired interval.

The claims and their acceptance bands are stated in advance (:data:`PAPER_CLAIMS`), derived from
the paper's Tables 2 and 3 (docs/validation.md gives the derivation):

===========================  =====================================================================
claim                        passes when (per-frame AbsRel against exact depth, no outliers)
===========================  =====================================================================
baseline AbsRel              mean within 0.171 ± 0.015
baseline δ1                  mean within 0.773 ± 0.03
each hybrid beats baseline   paired 95 % interval of ``hybrid − baseline`` entirely < 0
masking helps                paired interval of ``masked_X − X`` < 0, for X = MSE and RANSAC
RANSAC ≈ MSE                 ``|mean(ransac − mse)| <= 0.005``
MSE change                   ``mean(mse)/mean(baseline) − 1`` in [−14.4, −7.8] %
masked change                ``mean(masked_ransac)/mean(baseline) − 1`` in [−28.1, −15.1] %
student (Table 3 sign)       paired interval of ``student(masked_ransac) − student(baseline)`` < 0
===========================  =====================================================================

The change bands are the paper's changes (−11.1 % and −21.6 %) ± 30 % of their size. A claim with
no rows in the store is "not measured"; a paired claim whose interval contains 0 is "not resolved
at N frames", never a pass.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rsd.metrics import PairedDifference, paired_bootstrap
from rsd.results.reader import Results, SeriesKey

__all__ = [
    "PAPER_CLAIMS",
    "Claim",
    "ClaimResult",
    "findings",
    "frame_values",
    "paired_by_frame",
    "paper_verdict",
    "values_by_method",
    "verdict_spaces",
]

_CLEAN = ("none", 0.0)
HYBRIDS = ("mse", "masked_mse", "ransac", "masked_ransac")


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and its acceptance rule, stated before any measurement."""

    key: str
    text: str
    paper: str  # what the paper reports
    rule: str  # when it passes


PAPER_CLAIMS: tuple[Claim, ...] = (
    Claim("baseline_abs_rel", "baseline AbsRel", "0.171", "mean in 0.171 ± 0.015"),
    Claim("baseline_d1", "baseline δ1", "0.773", "mean in 0.773 ± 0.03"),
    *(
        Claim(f"{m}_beats_baseline", f"{m} beats the baseline", "yes", "paired interval < 0")
        for m in HYBRIDS
    ),
    Claim(
        "masking_helps_mse", "masked_mse beats mse", "yes (0.134 vs 0.152)", "paired interval < 0"
    ),
    Claim(
        "masking_helps_ransac",
        "masked_ransac beats ransac",
        "yes (0.134 vs 0.153)",
        "paired interval < 0",
    ),
    Claim("ransac_equals_mse", "RANSAC ≈ MSE", "0.153 vs 0.152", "|mean(ransac − mse)| ≤ 0.005"),
    Claim("mse_change", "MSE change vs baseline", "−11.1 %", "in [−14.4, −7.8] %"),
    Claim("masked_change", "masked RANSAC change vs baseline", "−21.6 %", "in [−28.1, −15.1] %"),
    Claim(
        "student_sign",
        "student on masked_ransac labels beats student on baseline labels",
        "yes (0.115 vs 0.151)",
        "paired interval < 0",
    ),
)


@dataclass(frozen=True)
class ClaimResult:
    """A claim measured on one fit space: the measured text, the interval and the verdict."""

    claim: Claim
    measured: str
    verdict: str  # "pass" | "fail" | "not resolved at N frames" | "not measured"
    diff: PairedDifference | None = None

    @property
    def passed(self) -> bool:
        return self.verdict == "pass"


def _per_frame(
    series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]],
    method: str,
    space: str,
    metric: str,
) -> dict[str, float]:
    out: dict[str, float] = {}
    for k, values in series.items():
        if k.method != method or k.metric != metric:
            continue
        if method != "baseline" and k.space != space:
            continue
        if method == "baseline" and k.space not in (space, "-"):
            continue
        out.update({f: v for f, v in values if v is not None})
    return out


def frame_values(
    series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]],
    *,
    metric: str,
    gt: str = "exact",
    region: str = "all",
) -> dict[tuple[str, str], dict[str, float]]:
    """``{(method, space): {frame_id: value}}`` of one metric, ground truth and region (NULLs left out)."""
    out: dict[tuple[str, str], dict[str, float]] = defaultdict(dict)
    for k, rows in series.items():
        if k.gt == gt and k.region == region and k.metric == metric:
            out[(k.method, k.space)].update({f: v for f, v in rows if v is not None})
    return dict(out)


def paired_by_frame(
    a: Mapping[str, float], b: Mapping[str, float], *, seed: int = 0
) -> PairedDifference | None:
    """:func:`rsd.metrics.paired_bootstrap` of ``a − b`` over the frames both have (None if none)."""
    frames = sorted(set(a) & set(b))
    if not frames:
        return None
    return paired_bootstrap([a[f] for f in frames], [b[f] for f in frames], seed=seed)


def values_by_method(
    values: Mapping[tuple[str, str], Mapping[str, float]],
) -> dict[str, dict[str, float]]:
    """:func:`frame_values` merged over spaces: ``{method: {frame_id: value}}``."""
    out: dict[str, dict[str, float]] = defaultdict(dict)
    for (method, _), v in values.items():
        out[method].update(v)
    return dict(out)


def _fmt_diff(d: PairedDifference) -> str:
    return f"{d.mean:+.4f} [{d.lo:+.4f}, {d.hi:+.4f}] (n={d.n})"


def _less(claim: Claim, d: PairedDifference | None) -> ClaimResult:
    if d is None:
        return ClaimResult(claim, "—", "not measured")
    verdict = (
        "pass"
        if d.resolved and d.hi < 0
        else ("fail" if d.resolved else f"not resolved at {d.n} frames")
    )
    return ClaimResult(claim, _fmt_diff(d), verdict, d)


def _band(claim: Claim, value: float | None, lo: float, hi: float, text: str) -> ClaimResult:
    if value is None or not np.isfinite(value):
        return ClaimResult(claim, "—", "not measured")
    return ClaimResult(claim, text, "pass" if lo <= value <= hi else "fail")


def verdict_spaces(res: Results, *, dataset: str = "synthetic") -> list[str]:
    """Fit spaces with pseudo-label rows of the paper's hybrids: the default space first."""
    from rsd.calib import DEFAULT_SPACE

    series = res.metric_series(
        subject="pseudo_label", dataset=dataset, metrics=["abs_rel"], setting=_CLEAN, gt="exact"
    )
    spaces = {k.space for k in series if k.method in HYBRIDS}
    return sorted(spaces, key=lambda s: (s != DEFAULT_SPACE, s))


def paper_verdict(
    res: Results, *, space: str, dataset: str = "synthetic", gt: str = "exact", seed: int = 0
) -> list[ClaimResult]:
    """Every claim of :data:`PAPER_CLAIMS` measured on ``space``-space fits of the store."""
    series = res.metric_series(
        subject="pseudo_label", dataset=dataset, metrics=["abs_rel", "d1"], setting=_CLEAN, gt=gt
    )
    absrel = {m: _per_frame(series, m, space, "abs_rel") for m in ("baseline", *HYBRIDS)}
    d1 = _per_frame(series, "baseline", space, "d1")
    claims = {c.key: c for c in PAPER_CLAIMS}
    out: list[ClaimResult] = []

    def mean(values: Mapping[str, float]) -> float | None:
        return float(np.mean(list(values.values()))) if values else None

    base = mean(absrel["baseline"])
    out.append(
        _band(
            claims["baseline_abs_rel"],
            base,
            0.156,
            0.186,
            f"{base:.4f}" if base is not None else "",
        )
    )
    base_d1 = mean(d1)
    out.append(
        _band(
            claims["baseline_d1"],
            base_d1,
            0.743,
            0.803,
            f"{base_d1:.4f}" if base_d1 is not None else "",
        )
    )
    for m in HYBRIDS:
        out.append(
            _less(
                claims[f"{m}_beats_baseline"],
                paired_by_frame(absrel[m], absrel["baseline"], seed=seed),
            )
        )
    out.append(
        _less(
            claims["masking_helps_mse"],
            paired_by_frame(absrel["masked_mse"], absrel["mse"], seed=seed),
        )
    )
    out.append(
        _less(
            claims["masking_helps_ransac"],
            paired_by_frame(absrel["masked_ransac"], absrel["ransac"], seed=seed),
        )
    )
    d = paired_by_frame(absrel["ransac"], absrel["mse"], seed=seed)
    if d is None:
        out.append(ClaimResult(claims["ransac_equals_mse"], "—", "not measured"))
    else:
        out.append(
            ClaimResult(
                claims["ransac_equals_mse"],
                _fmt_diff(d),
                "pass" if abs(d.mean) <= 0.005 else "fail",
                d,
            )
        )
    for key, method, lo, hi in (
        ("mse_change", "mse", -0.144, -0.078),
        ("masked_change", "masked_ransac", -0.281, -0.151),
    ):
        frames = sorted(set(absrel[method]) & set(absrel["baseline"]))
        if not frames or base is None:
            out.append(ClaimResult(claims[key], "—", "not measured"))
            continue
        change = float(
            np.mean([absrel[method][f] for f in frames])
            / np.mean([absrel["baseline"][f] for f in frames])
            - 1.0
        )
        out.append(_band(claims[key], change, lo, hi, f"{100 * change:+.1f} %"))
    students = res.metric_series(
        subject="student", dataset=dataset, metrics=["abs_rel"], setting=None, gt=gt
    )
    by_source = values_by_method(frame_values(students, metric="abs_rel", gt=gt))
    if "masked_ransac" in by_source and "baseline" in by_source:
        out.append(
            _less(
                claims["student_sign"],
                paired_by_frame(by_source["masked_ransac"], by_source["baseline"], seed=seed),
            )
        )
    else:
        out.append(ClaimResult(claims["student_sign"], "—", "not measured"))
    return out


def _effect(d: PairedDifference, *, good: str, bad: str) -> str:
    interval = f"{d.mean:+.4f} [{d.lo:+.4f}, {d.hi:+.4f}] over {d.n} frames"
    if not d.resolved:
        return f"{interval}: not resolved (the interval contains 0)"
    return f"{interval}: {good if d.hi < 0 else bad} (the interval excludes 0)"


def findings(results: Sequence[ClaimResult], *, space: str) -> list[str]:
    """Three sentences of the run's findings on ``space``-space fits, each from a paired interval
    of per-frame AbsRel (a claim is "better" only where its interval excludes 0).

    1. the best of the paper's hybrids against the baseline (the one with the lowest mean
       difference), 2. masking (``masked_ransac − ransac``), 3. the student trained on
       ``masked_ransac`` labels against the one on baseline labels, or, without students,
       RANSAC against MSE. A sentence whose rows the store lacks says so.
    """
    by_key = {r.claim.key: r for r in results}
    out: list[str] = []
    hybrids = [
        (by_key[f"{m}_beats_baseline"].diff, m) for m in HYBRIDS if f"{m}_beats_baseline" in by_key
    ]
    measured = [(d, m) for d, m in hybrids if d is not None]
    if measured:
        d, m = min(measured, key=lambda dm: (dm[0].mean, dm[1]))
        out.append(
            f"The best of the paper's hybrids in {space} space, `{m}`, changes AbsRel against the "
            f"baseline by {_effect(d, good='better than the baseline', bad='worse than the baseline')}."
        )
    else:
        out.append(f"No hybrid of the paper has AbsRel rows in {space} space beside the baseline.")
    mask = by_key.get("masking_helps_ransac")
    if mask is not None and mask.diff is not None:
        out.append(
            "Masking the sky and dynamic objects before RANSAC (`masked_ransac − ransac`) changes "
            f"AbsRel by {_effect(mask.diff, good='masking helps', bad='masking hurts')}."
        )
    else:
        out.append("Masking cannot be judged: the store lacks `ransac` or `masked_ransac` rows.")
    student = by_key.get("student_sign")
    if student is not None and student.diff is not None:
        out.append(
            "The student trained on `masked_ransac` labels against the one trained on `baseline` "
            f"labels: {_effect(student.diff, good='better labels make a better student', bad='the student got worse')}."
        )
    else:
        same = by_key.get("ransac_equals_mse")
        if same is not None and same.diff is not None:
            out.append(
                f"No student pair to compare; RANSAC against MSE (`ransac − mse`): {_effect(same.diff, good='RANSAC is better', bad='RANSAC is worse')}."
            )
        else:
            out.append("No student pair and no RANSAC/MSE pair to compare.")
    return out
