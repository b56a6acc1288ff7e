"""Outlier stress: error vs outlier rate, breakdown points, fitted (s, t) error, failed calibrations."""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import replace

from rsd.report._format import (
    fmt_rate,
    metric_label,
)
from rsd.report.document import (
    Block,
    Cell,
    Details,
    Note,
    Paragraph,
    Section,
    Table,
)
from rsd.report.paper import PAPER_METHODS
from rsd.report.sections._common import (
    _MAX_LISTED,
    CLEAN,
    HEADLINE_METRIC,
    _c,
    _Ctx,
    _error_line,
    _num,
    drawing,
)
from rsd.report.stats import Summary
from rsd.report.stress import (
    BREAKDOWN_FACTOR,
    FIT_BREAKDOWN,
    fit_breakdowns,
    fit_errors,
    stress_curves,
)
from rsd.report.tables import (
    summarize_series,
)


# -- outlier stress -------------------------------------------------------------------------------
def _stress_summaries(
    ctx: _Ctx, *, dataset: str, metric: str
) -> tuple[dict[tuple[str, str, str, float], Summary | None], str]:
    """Summaries per (method, space, outlier model, rate), scored on ``clean`` pixels where stored
    (the 0 % point: every pixel, which is the same), plus the oracle line in every space."""
    series = ctx.res.metric_series(
        subject="pseudo_label", dataset=dataset, metrics=[metric], gt="exact"
    )
    clean = ctx.res.metric_series(
        subject="pseudo_label", dataset=dataset, metrics=[metric], gt="exact", region="clean"
    )
    scored_on = "clean" if clean else "all"
    if clean:
        series = {k: v for k, v in series.items() if k.outlier_model == "none"} | clean
    sums: dict[tuple[str, str, str, float], Summary | None] = {}
    for key, rows in summarize_series(
        series, row_of=lambda k: (k.method, k.space, k.outlier_model, repr(k.outlier_rate))
    ).items():
        sums[(key[0], key[1], key[2], float(key[3]))] = rows.get(metric)
    oracle = ctx.res.metric_series(
        subject="teacher_relative", dataset=dataset, metrics=[metric], gt="exact", region=scored_on
    )
    if scored_on == "clean":
        oracle |= ctx.res.metric_series(
            subject="teacher_relative", dataset=dataset, metrics=[metric], gt="exact", setting=CLEAN
        )
    spaces = {k[1] for k in sums if k[0] != "baseline"}
    for key, rows in summarize_series(
        oracle, row_of=lambda k: (k.outlier_model, repr(k.outlier_rate))
    ).items():
        for sp in spaces:  # the oracle does not depend on the fit space: one line in every panel
            sums[("oracle", sp, key[0], float(key[1]))] = rows.get(metric)
    return sums, scored_on


def _split(header: list[str], rows: list[list[Cell]], caption: str, anchor: str) -> list[Block]:
    """The rows of the paper's five methods (and the oracle) as a table, the other estimators'
    (``anchor-others``) in a collapsed group after it; the first cell of a row is its method."""
    paper = [r for r in rows if r[0].text in (*PAPER_METHODS, "oracle")]
    others = [r for r in rows if r not in paper]
    blocks: list[Block] = (
        [Table(header, paper, f"{caption}: the paper's methods", anchor)] if paper else []
    )
    if others:
        blocks.append(
            Details(
                f"{caption}: the other estimators ({len(others)} rows)",
                [Table(header, others, f"{caption}: the other estimators", f"{anchor}-others")],
            )
        )
    return blocks


def stress_section(ctx: _Ctx, *, dataset: str) -> Section:
    section = Section("Outlier stress", "outlier-stress")
    metric = HEADLINE_METRIC
    sums, scored_on = _stress_summaries(ctx, dataset=dataset, metric=metric)
    curves = stress_curves(sums, metric=metric)
    on = (
        "on the pixels the relative teacher did not corrupt (region `clean`), so that a perfect "
        "fit can win: the corrupted pixels stay wrong in any calibrated label"
        if scored_on == "clean"
        else "on every valid pixel"
    )
    section.blocks.append(
        Paragraph(
            f"{metric_label(metric)} against exact depth as the relative teacher's outlier rate "
            f"grows, per outlier model and fit space, {on} (band: 95 % bootstrap interval). The "
            "`oracle` line is the relative teacher through its true affine map: what a perfect fit "
            "gives. **Breakdown point**: the lowest swept rate at which a method's mean error is "
            f"worse than the baseline's, or more than {BREAKDOWN_FACTOR:g}× its own error at 0 % "
            f"outliers; **fit breakdown**: the lowest rate at which the median scale error "
            f"|s/s* − 1| exceeds {100 * FIT_BREAKDOWN:g} % (fits in the space the teacher is affine in)."
        )
    )
    if not curves:
        section.blocks.append(
            Note(
                "No outlier sweep in this store (no pseudo-label metrics at an outlier rate above 0), "
                "so there are no stress curves or breakdown points. The `outlier-sweep` suite runs one."
            )
        )
    else:
        section.blocks.extend(
            ctx.figure_blocks(
                "outlier-stress",
                lambda: (drawing().stress_figure(curves, metric=metric), None),
                f"{metric_label(metric)} vs outlier rate; rings mark breakdown points.",
                key=(curves, metric),
            )
        )
        table_rows: list[list[Cell]] = []
        for c in curves:
            table_rows.append(
                [
                    _c(c.method),
                    _c(c.space),
                    _c(c.outlier_model),
                    _c(
                        fmt_rate(c.breakdown)
                        if c.breakdown is not None
                        else f"none up to {fmt_rate(c.rates[-1])}"
                    ),
                    _c(c.reason or "–"),
                    _num(c.summaries[0].mean),
                    _num(c.summaries[-1].mean),
                ]
            )
        section.blocks += _split(
            [
                "method",
                "space",
                "outlier model",
                "breakdown point",
                "rule",
                f"{metric_label(metric)} at 0 %",
                f"{metric_label(metric)} at max rate",
            ],
            table_rows,
            "Breakdown points",
            "breakdown-points",
        )
    cal = ctx.res.calibrations(dataset=dataset)
    errors = [e for e in fit_errors(cal) if e.method != "baseline"]
    fit_breaks = fit_breakdowns(errors)
    if fit_breaks:
        section.blocks += _split(
            [
                "method",
                "space",
                "outlier model",
                "fit breakdown",
                "median |s/s* − 1| at max rate",
            ],
            [
                [
                    _c(b.method),
                    _c(b.space),
                    _c(b.outlier_model),
                    _c(
                        fmt_rate(b.breakdown)
                        if b.breakdown is not None
                        else f"none up to {fmt_rate(b.max_rate)}"
                    ),
                    _num(b.error_at_max),
                ]
                for b in fit_breaks
            ],
            "Fit breakdown points (scale error against the true map)",
            "fit-breakdown-points",
        )
    models = sorted({e.outlier_model for e in errors} - {"none"})
    # The clean fit is every outlier model's 0 % point.
    swept = [e for e in errors if e.outlier_model != "none"] + [
        replace(e, outlier_model=m) for e in errors if e.outlier_model == "none" for m in models
    ]
    if swept:
        section.blocks.extend(
            ctx.figure_blocks(
                "fit-error",
                lambda: (drawing().calibration_error_figure(swept), None),
                "Fitted (s, t) against the relative teacher's true map, median over frames: the "
                "scale error |s/s_true − 1| (no unit) and the shift error |t − t_true|, one row per "
                "fit space because the shift has the space's unit (m for depth fits, 1/m for "
                "disparity fits).",
                key=swept,
            )
        )
    if errors:
        fit_rows = [
            [
                _c(e.method),
                _c(e.space),
                _c(e.outlier_model),
                _c(fmt_rate(e.outlier_rate)),
                _num(e.scale_error),
                _num(e.shift_error),
                _c(str(e.n)),
                _c(str(e.n_failed)),
            ]
            for e in errors
        ]
        section.blocks.append(
            Details(
                "Fitted (s, t) error per setting (table)",
                [
                    Table(
                        [
                            "method",
                            "space",
                            "outlier model",
                            "rate",
                            "median scale error",
                            "median shift error",
                            "frames",
                            "failed",
                        ],
                        fit_rows,
                        "Fitted (s, t) error",
                        "fit-error-table",
                    )
                ],
            )
        )
    elif not cal:
        section.blocks.append(
            Note("No calibrations recorded: the fitted (s, t) error cannot be shown.")
        )
    failed = [c for c in cal if c.status == "failed"]
    if failed:
        by_frame: dict[str, Counter[str]] = defaultdict(Counter)
        for bad in failed:
            by_frame[bad.frame_id][_error_line(bad.error)] += 1
        listed = "; ".join(
            f"`{f}`: " + ", ".join(f"{n}× {err}" for err, n in sorted(errs.items()))
            for f, errs in sorted(by_frame.items())[:_MAX_LISTED]
        )
        more = (
            f" … and {len(by_frame) - _MAX_LISTED} more frames"
            if len(by_frame) > _MAX_LISTED
            else ""
        )
        section.blocks.append(
            Note(
                f"{len(failed)} calibration(s) failed, on {len(by_frame)} frame(s); these have no "
                f"pseudo-label metrics for the failed methods. {listed}{more}."
            )
        )
        fail_rows = [
            [
                _c(c.frame_id),
                _c(c.method),
                _c(c.space),
                _c(c.outlier_model),
                _c(fmt_rate(c.outlier_rate)),
                _c(_error_line(c.error)),
            ]
            for c in failed
        ]
        section.blocks.append(
            Details(
                "Failed calibrations (table)",
                [
                    Table(
                        ["frame", "method", "space", "outlier model", "rate", "error"],
                        fail_rows,
                        "Failed calibrations",
                        "failed-calibrations",
                    )
                ],
            )
        )
    fallback = Counter(c.method for c in cal if c.status == "fallback")
    if fallback:
        section.blocks.append(
            Paragraph(
                "Calibrations that fell back (e.g. RANSAC found no consensus): "
                + ", ".join(f"{m}: {n}" for m, n in sorted(fallback.items()))
                + "."
            )
        )
    return section
