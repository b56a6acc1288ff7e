"""Breakdown of the pseudo-label metrics by semantic class and distance band."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from rsd.report import figures as figs
from rsd.report._format import (
    gt_label,
    gt_order,
    metric_label,
    region_sort_key,
)
from rsd.report.document import (
    Block,
    Details,
    Note,
    Section,
    Table,
)
from rsd.report.paper import PAPER_SPACE
from rsd.report.sections._common import (
    HEADLINE_METRIC,
    _anchor,
    _Ctx,
    _method_rows,
    _rows_of,
    _setting_label,
    _table_rows,
)
from rsd.report.stats import Summary, summarize
from rsd.report.tables import (
    RowKey,
    region_table,
    summarize_series,
)
from rsd.results.reader import SeriesKey, Setting


# -- breakdown by class and distance band ---------------------------------------------------------
def _region_label(region: str) -> str:
    name = region.split(":", 1)[1]
    return f"{name.replace('-', '–')} m" if region.startswith("band:") else name


def _band_edges(region: str) -> tuple[float, float] | None:
    """``band:10-20`` → (10.0, 20.0); None for a name that is not two numbers."""
    try:
        lo, hi = region.split(":", 1)[1].split("-", 1)
        return float(lo), float(hi)
    except ValueError:
        return None


def _distance_figure(
    ctx: _Ctx,
    series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]],
    *,
    gt: str,
    metric: str,
    rows: Sequence[RowKey],
) -> list[Block]:
    """Error vs distance: the paper's five methods in the headline fit space, per stored band."""
    spaces = {r[1] for r in rows if r[0] != "baseline"}
    space = PAPER_SPACE if PAPER_SPACE in spaces else (sorted(spaces)[0] if spaces else "-")
    curves: dict[str, list[tuple[float, float, Summary]]] = {}
    for key in series:
        edges = _band_edges(key.region)
        if key.gt != gt or key.metric != metric or edges is None:
            continue
        if (key.method, key.space) not in rows or (key.method != "baseline" and key.space != space):
            continue
        if key.method == "baseline" and any(
            lo == edges[0] for lo, _, _ in curves.get("baseline", [])
        ):
            continue  # the baseline is the same in every space: one line
        s = summarize([v for _, v in series[key]])
        if s is not None:
            curves.setdefault(key.method, []).append((*edges, s))
    if not curves:
        return []
    caption = (
        f"{metric_label(metric)} against {gt_label(gt)} per distance band of exact depth (the bands "
        "the store holds), the paper's five methods in "
        f"{space}-space fits; bands: 95 % bootstrap intervals over frames."
    )
    figure, _ = ctx.figure(
        "error-vs-distance",
        lambda: (figs.distance_figure(curves, metric=metric, space=space), None),
        caption,
        key=(curves, metric, space),
    )
    return [figure]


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
                        f"{_setting_label(setting)}"
                        + (", the other estimators" if suffix else "")
                        + " (mean over frames [95 % bootstrap interval])",
                        anchor=_anchor("breakdown", prefix, gt, metric) + suffix,
                    )
        first = tables.pop(main, None)
        if prefix == "band:":
            section.blocks += _distance_figure(
                ctx, series, gt=main[0], metric=main[1], rows=paper_rows
            )
        if first is not None:
            section.blocks.append(first)
        if tables:
            section.blocks.append(
                Details(f"Other metrics and ground truths by {what}", list(tables.values()))
            )
    return section
