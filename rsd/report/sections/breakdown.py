"""Breakdown of the pseudo-label metrics by semantic class and distance band."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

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
    drawing,
)
from rsd.report.stats import Summary, summarize
from rsd.report.tables import (
    RowKey,
    region_table,
    summarize_series,
)
from rsd.results.names import BAND_PREFIX, BIN_PREFIX, CURVE_METRIC, distance_edges
from rsd.results.reader import SeriesKey, Setting


# -- breakdown by class and distance band ---------------------------------------------------------
def _region_label(region: str) -> str:
    name = region.split(":", 1)[1]
    return f"{name.replace('-', '–')} m" if region.startswith(BAND_PREFIX) else name


#: Curves: method -> [(low m, high m, mean and interval over frames), ...] in distance order.
Curves = dict[str, list[tuple[float, float, Summary]]]


def distance_curves(
    series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]],
    *,
    gt: str,
    metric: str,
    rows: Sequence[RowKey],
    space: str,
) -> Curves:
    """The error-vs-distance curves of ``series`` (``bin:`` or ``band:`` regions): per method of
    ``rows`` in fit space ``space`` (the baseline, the same in every space, once), the mean of
    ``metric`` against ``gt`` over frames per distance region with its 95 % bootstrap interval
    (:func:`rsd.report.stats.summarize`; a region no frame defines is left out)."""
    curves: Curves = {}
    for key in sorted(series, key=lambda k: (k.method, k.space, region_sort_key(k.region))):
        edges = distance_edges(key.region)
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
    return curves


def _distance_figure(
    ctx: _Ctx,
    series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]],
    *,
    gt: str,
    metric: str,
    rows: Sequence[RowKey],
    dataset: str,
    setting: Setting,
) -> list[Block]:
    """Error vs distance: AbsRel per curve bin (``bin:`` rows) of every method in the headline
    fit space, the paper's five emphasised; a store without bin rows (written before the curve
    existed) gets the stored bands (``series``) of the paper's five instead."""
    bins = ctx.res.metric_series(
        subject="pseudo_label", dataset=dataset, metrics=[CURVE_METRIC], region=None,
        region_prefix=BIN_PREFIX, setting=setting,
    )  # fmt: skip
    if bins:
        series, rows, metric = bins, _rows_of(bins), CURVE_METRIC
        gt = gt if gt in {k.gt for k in bins} else gt_order({k.gt for k in bins})[0]
    spaces = {r[1] for r in rows if r[0] != "baseline"}
    space = PAPER_SPACE if PAPER_SPACE in spaces else (sorted(spaces)[0] if spaces else "-")
    curves = distance_curves(series, gt=gt, metric=metric, rows=rows, space=space)
    if not curves:
        return []
    width = {hi - lo for pts in curves.values() for lo, hi, _ in pts}
    what = (
        f"per {min(width):g} m bin of that depth, every method"
        if bins
        else "per distance band of that depth (the store holds no curve bins: bands only), "
        "the paper's five methods"
    )
    caption = (
        f"{metric_label(metric)} against {gt_label(gt)} {what} in {space}-space fits, "
        f"{_setting_label(setting)}; shaded: 95 % bootstrap intervals over frames (the paper's five)."
    )
    return ctx.figure_blocks(
        "error-vs-distance",
        lambda: (drawing().distance_figure(curves, metric=metric, space=space), None),
        caption,
        key=(curves, metric, space, gt),
    )


def breakdown_section(ctx: _Ctx, *, dataset: str, setting: Setting | None) -> Section:
    section = Section("Breakdown by class and distance band", "breakdown")
    if setting is None:
        section.blocks.append(Note("No pseudo-label metrics, so no breakdown."))
        return section
    for prefix, what in (
        ("class:", "semantic class"),
        (BAND_PREFIX, "distance band (exact depth)"),
    ):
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
        if prefix == BAND_PREFIX:
            section.blocks += _distance_figure(
                ctx, series, gt=main[0], metric=main[1], rows=paper_rows, dataset=dataset,
                setting=setting,
            )  # fmt: skip
        if first is not None:
            section.blocks.append(first)
        if tables:
            section.blocks.append(
                Details(f"Other metrics and ground truths by {what}", list(tables.values()))
            )
    return section
