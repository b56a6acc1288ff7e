"""Breakdown of the pseudo-label metrics by semantic class and distance band."""

from __future__ import annotations

from rsd.report._format import (
    gt_label,
    gt_order,
    metric_label,
    region_sort_key,
)
from rsd.report.document import (
    Details,
    Note,
    Section,
    Table,
)
from rsd.report.sections._common import (
    HEADLINE_METRIC,
    _anchor,
    _Ctx,
    _method_rows,
    _rows_of,
    _setting_label,
    _table_rows,
)
from rsd.report.tables import (
    region_table,
    summarize_series,
)
from rsd.results.reader import Setting


# -- breakdown by class and distance band ---------------------------------------------------------
def _region_label(region: str) -> str:
    name = region.split(":", 1)[1]
    return f"{name.replace('-', '–')} m" if region.startswith("band:") else name


def breakdown_section(ctx: _Ctx, *, dataset: str, setting: Setting | None) -> Section:
    section = Section("Breakdown by class and distance band", "breakdown")
    if setting is None:
        section.blocks.append(Note("No pseudo-label metrics, so no breakdown."))
        return section
    for prefix, what in (("class:", "semantic class"), ("band:", "distance band (exact depth)")):
        series = ctx.res.metric_series(
            subject="pseudo_label",
            dataset=dataset,
            metrics=ctx.metrics,
            region=None,
            region_prefix=prefix,
            setting=setting,
        )
        if not series:
            section.blocks.append(
                Note(f"No per-{what.split(' (')[0]} metrics (regions `{prefix}…`) in the store.")
            )
            continue
        regions = sorted({k.region for k in series}, key=region_sort_key)
        rows = _rows_of(series)
        paper_rows, other_rows = _table_rows(rows)
        gts = gt_order({k.gt for k in series})
        main = (gts[0], HEADLINE_METRIC if HEADLINE_METRIC in ctx.metrics else ctx.metrics[0])
        tables: dict[tuple[str, str], Table] = {}
        for gt in gts:
            for metric in ctx.metrics:
                sums = summarize_series(
                    series,
                    row_of=_method_rows(gt=gt, metric=metric),
                    column_of=lambda k: k.region,
                )
                if not sums:
                    continue
                # The first table shows the paper's five; the other estimators follow in the details.
                for which, suffix in (
                    ((paper_rows, ""), (other_rows, "-others"))
                    if (gt, metric) == main
                    else ((paper_rows or rows, ""),)
                ):
                    if not which:
                        continue
                    tables[(gt, metric + suffix)] = region_table(
                        sums,
                        rows=which,
                        row_header=("method", "space"),
                        regions=regions,
                        region_labels=[_region_label(r) for r in regions],
                        metric=metric,
                        caption=f"{metric_label(metric)} by {what}, against {gt_label(gt)}, "
                        f"{_setting_label(setting)}" + (", the other estimators" if suffix else ""),
                        anchor=_anchor("breakdown", prefix, gt, metric) + suffix,
                    )
        first = tables.pop(main, None)
        if first is not None:
            section.blocks.append(first)
        if tables:
            section.blocks.append(
                Details(f"Other metrics and ground truths by {what}", list(tables.values()))
            )
    return section
