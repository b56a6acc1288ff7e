"""Comparison of two runs (``rsd report --against``)."""

from __future__ import annotations

from rsd.report.document import (
    Cell,
    Note,
    Section,
    Table,
)
from rsd.report.sections._common import (
    _anchor,
    _Ctx,
    _flatten,
    _row_name,
    _rows_of,
    _setting_label,
    headline_setting,
)
from rsd.report.tables import (
    comparison_table,
    summarize_series,
)
from rsd.results.reader import Results, SeriesKey


# -- comparison of two runs -----------------------------------------------------------------------
def comparison_section(ctx: _Ctx, other: Results, other_name: str) -> Section:
    section = Section(f"Comparison with {other_name}", "comparison")
    a_runs, b_runs = ctx.res.runs(), other.runs()
    facts: list[tuple[str, str, str]] = []
    if a_runs and b_runs:
        a, b = a_runs[-1], b_runs[-1]
        for name, x, y in (("suite", a.suite, b.suite), ("suite hash", a.suite_hash, b.suite_hash)):
            facts.append((name, x, y))
        ea: dict[str, str] = {}
        eb: dict[str, str] = {}
        _flatten("", a.env, ea)
        _flatten("", b.env, eb)
        for k in sorted(set(ea) | set(eb)):
            if ea.get(k) != eb.get(k):
                facts.append((f"env: {k}", ea.get(k, "–"), eb.get(k, "–")))
    if facts:
        section.blocks.append(
            Table(
                ["", "this run", "other run"],
                [[Cell(k), Cell(x), Cell(y)] for k, x, y in facts],
                "Run facts that differ (suite always shown)",
                "comparison-facts",
            )
        )
    for subject, what in (("pseudo_label", "Pseudo-labels"), ("student", "Students")):
        sa = headline_setting(ctx.res.settings(subject=subject, dataset="synthetic"))
        sb = headline_setting(other.settings(subject=subject, dataset="synthetic"))
        if sa is None and sb is None:
            continue
        setting = sa or sb
        assert setting is not None
        if sa is not None and sb is not None and sa != sb:
            section.blocks.append(
                Note(
                    f"{what}: the headline settings differ ({_setting_label(sa)} vs "
                    f"{_setting_label(sb)}); comparing at this run's."
                )
            )
        sums = []
        for res in (ctx.res, other):
            series = res.metric_series(
                subject=subject,
                dataset="synthetic",
                metrics=ctx.metrics,
                setting=setting,
                gt="exact",
            )
            sums.append(summarize_series(series, row_of=lambda k: (k.method, k.space)))
        rows = _rows_of([SeriesKey(r[0], r[1], "", 0.0, "", "", "") for s in sums for r in s])
        only_a = [r for r in rows if r in sums[0] and r not in sums[1]]
        only_b = [r for r in rows if r in sums[1] and r not in sums[0]]
        section.blocks.append(
            comparison_table(
                sums[0],
                sums[1],
                rows=rows,
                row_header=("method" if subject == "pseudo_label" else "label source", "space"),
                metrics=ctx.metrics,
                caption=f"{what} against exact depth, {_setting_label(setting)}: this run vs {other_name}",
                anchor=_anchor("comparison", subject),
            )
        )
        for label, only in (("this run", only_a), (other_name, only_b)):
            if only:
                section.blocks.append(
                    Note(f"{what} only in {label}: " + ", ".join(_row_name(r) for r in only) + ".")
                )
    if len(section.blocks) == 0:
        section.blocks.append(Note("Neither store has metrics to compare."))
    return section
