"""Pseudo-label quality: the paper's Table 2 form, ranking notes, paired differences (students: :mod:`.students`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from rsd.report._format import (
    gt_label,
    gt_order,
    metric_label,
    space_order,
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
    HEADLINE_METRIC,
    _anchor,
    _baseline_of,
    _c,
    _Ctx,
    _method_rows,
    _row_name,
    _rows_of,
    _setting_label,
    _table_rows,
    headline_setting,
)
from rsd.report.tables import (
    RowKey,
    RowSummaries,
    quality_table,
    ranking_disagreements,
    summarize_series,
)
from rsd.report.verdict import (
    frame_values,
    paired_by_frame,
)
from rsd.results.reader import SeriesKey, Setting


def _quality_blocks(
    ctx: _Ctx,
    series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]],
    *,
    setting: Setting,
    row_header: Sequence[str],
    what: str,
    anchor: str,
    row_name: Callable[[RowKey], str] | None = None,
) -> tuple[list[Block], dict[str, RowSummaries]]:
    """The headline tables at one setting and the ranking notes.

    Against the first ground truth (exact depth where stored): the paper's five methods, then the
    other estimators (a second table, anchor ``...-others``); against every other ground truth the
    same two tables inside one collapsed group, with the full ranking disagreements.
    """
    chosen = {k: v for k, v in series.items() if k.setting == setting}
    gts = gt_order({k.gt for k in chosen})
    paper_rows, other_rows = _table_rows(_rows_of(chosen))
    rows = paper_rows + [r for r in other_rows if r not in paper_rows]
    by_gt: dict[str, RowSummaries] = {}
    tables: dict[str, list[Block]] = {}
    for gt in gts:
        by_gt[gt] = summarize_series(chosen, row_of=_method_rows(gt=gt))
        tables[gt] = [
            quality_table(
                by_gt[gt],
                rows=which,
                row_header=row_header,
                metrics=ctx.metrics,
                baseline_of=_baseline_of(which),
                caption=f"{what} against {gt_label(gt)}, {_setting_label(setting)}"
                + (": the paper's methods" if suffix == "" else ": the other estimators"),
                anchor=_anchor(anchor, gt, *setting) + suffix,
            )
            for which, suffix in ((paper_rows, ""), (other_rows, "-others"))
            if which
        ]
    blocks: list[Block] = list(tables[gts[0]]) if gts else []
    shortfalls: dict[str, list[str]] = {}
    for gt in gts:
        counts = {
            r: max((x.n for x in by_gt[gt].get(r, {}).values() if x is not None), default=0)
            for r in rows
        }
        most = max(counts.values(), default=0)
        short = ", ".join(f"{_row_name(r)} {n} of {most}" for r, n in counts.items() if n < most)
        if short:
            shortfalls.setdefault(short, []).append(gt_label(gt))
    for short, against in shortfalls.items():
        blocks.append(
            Note(
                f"Against {' and '.join(against)}, some rows rest on fewer frames than others "
                f"(failed or missing frames, see Run facts): {short}."
            )
        )
    summary: list[str] = []
    inner: list[Block] = []
    for gt in gts[1:]:
        inner += tables[gt]
        if gts[0] != "exact" or "exact" not in by_gt:
            continue
        lines = ranking_disagreements(
            by_gt["exact"],
            by_gt[gt],
            metrics=ctx.metrics,
            label_a=gt_label("exact"),
            label_b=gt_label(gt),
            name=row_name or _row_name,
        )
        named = " ".join(ln.split(f", {gt_label('exact')} puts")[0] for ln in lines)
        columns = sum(1 for m in ctx.metrics if metric_label(m) in named)
        summary.append(
            f"{gt_label(gt)} orders the rows as exact depth does in "
            f"{len(ctx.metrics) - columns} of {len(ctx.metrics)} columns"
        )
        if lines:
            inner.append(
                Paragraph(
                    f"**Ranking: exact depth vs {gt_label(gt)} disagree.** " + " ".join(lines)
                )
            )
        else:
            inner.append(
                Paragraph(
                    f"**Ranking:** exact depth and {gt_label(gt)} agree on the order of "
                    "the rows in every column."
                )
            )
    if summary:
        blocks.append(Paragraph("**Ranking against LiDAR:** " + "; ".join(summary) + "."))
    if inner:
        blocks.append(
            Details(
                f"{what} against {', '.join(gt_label(g) for g in gts[1:])}, {_setting_label(setting)}, "
                "and the ranking disagreements",
                inner,
            )
        )
    return blocks, by_gt


def _paired_blocks(
    series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]], *, anchor: str
) -> list[Block]:
    """Per-frame paired differences of AbsRel against exact depth: every method vs the baseline,
    masked vs unmasked, RANSAC vs MSE, with the verdict each interval allows."""
    values = frame_values(series, metric=HEADLINE_METRIC)
    base = next((v for (m, _), v in values.items() if m == "baseline"), None)
    if not values or base is None:
        return []
    pairs: list[tuple[str, str, dict[str, float], dict[str, float]]] = []
    for (method, space), v in sorted(
        values.items(), key=lambda kv: (space_order([kv[0][1]]), kv[0])
    ):
        if method == "baseline":
            continue
        pairs.append((f"{method} − baseline", space, v, base))
        if method.startswith("masked_") and (method[len("masked_") :], space) in values:
            pairs.append(
                (
                    f"{method} − {method[len('masked_') :]}",
                    space,
                    v,
                    values[(method[len("masked_") :], space)],
                )
            )
    for space in sorted({sp for _, sp in values}):
        if ("ransac", space) in values and ("mse", space) in values:
            pairs.append(("ransac − mse", space, values[("ransac", space)], values[("mse", space)]))
    tables: dict[bool, list[list[Cell]]] = {True: [], False: []}
    for name, space, a, b in pairs:
        d = paired_by_frame(a, b)
        if d is None:
            continue
        verdict = (
            ("lower" if d.hi < 0 else "higher") if d.resolved else f"not resolved at {d.n} frames"
        )
        paper = all(part.strip() in PAPER_METHODS for part in name.split("−"))
        tables[paper].append(
            [
                _c(name),
                _c(space),
                Cell(f"{d.mean:+.4f}", d.mean),
                _c(f"[{d.lo:+.4f}, {d.hi:+.4f}]"),
                _c(str(d.n)),
                _c(verdict),
            ]
        )
    n = len(tables[True]) + len(tables[False])
    if not n:
        return []
    header = ["difference", "space", "mean", "paired 95 % interval", "frames", "verdict"]
    inner: list[Block] = []
    for paper, suffix, what in (
        (True, "", "the paper's methods"),
        (False, "-others", "the other estimators"),
    ):
        if tables[paper]:
            inner.append(
                Table(
                    header,
                    tables[paper],
                    f"Paired per-frame differences, {what} (negative: the first is better)",
                    anchor + suffix,
                )
            )
    return [
        Details(
            f"Paired differences of {metric_label(HEADLINE_METRIC)} against exact depth ({n} comparisons)",
            inner,
        )
    ]


def _missing_methods(
    ctx: _Ctx, present: set[str], runs_config: list[dict[str, Any]]
) -> list[Block]:
    expected: set[str] = set()
    for cfg in runs_config:
        calibration = cfg.get("calibration")
        for methods in (
            cfg.get("methods"),
            calibration.get("methods") if isinstance(calibration, dict) else None,
        ):
            if isinstance(methods, list):
                expected |= {str(m) for m in methods}
    calibrated = {m for m, _ in ctx.res.calibration_summary()}
    blocks: list[Block] = []
    missing = sorted((expected | calibrated) - present - {"baseline"} | (expected - present))
    if missing:
        blocks.append(
            Note(
                "Methods without pseudo-label metrics in the store (named by the suite or "
                f"calibrated, but never evaluated): {', '.join(f'`{m}`' for m in missing)}."
            )
        )
    if not present & {"baseline"}:
        blocks.append(
            Note("The store has no `baseline` rows: changes against the baseline are not shown.")
        )
    return blocks


def pseudo_label_section(
    ctx: _Ctx, *, dataset: str, anchor: str, title: str
) -> tuple[Section, Setting | None]:
    section = Section(title, anchor)
    settings = ctx.res.settings(subject="pseudo_label", dataset=dataset)
    setting = headline_setting(settings)
    if setting is None:
        section.blocks.append(Note(f"No pseudo-label metrics for {dataset} frames in the store."))
        return section, None
    series = ctx.res.metric_series(
        subject="pseudo_label", dataset=dataset, metrics=ctx.metrics, setting=setting
    )
    section.blocks.append(
        Paragraph(
            f"Every calibration method × fit space, {_setting_label(setting)} (the headline "
            "setting). A cell is the mean over frames, its 95 % bootstrap interval in brackets "
            "and, in parentheses, the relative change against the baseline (the metric teacher "
            "unchanged). The best mean per column is bold."
        )
    )
    blocks, _ = _quality_blocks(
        ctx,
        series,
        setting=setting,
        row_header=("method", "space"),
        what="Pseudo-labels",
        anchor=f"{anchor}-table",
    )
    section.blocks += blocks
    section.blocks += _paired_blocks(series, anchor=f"{anchor}-paired")
    present = set(ctx.res.methods(subject="pseudo_label", dataset=dataset))
    section.blocks += _missing_methods(ctx, present, [r.config for r in ctx.res.runs()])
    others = [s for s in settings if s != setting]
    if others:
        inner: list[Block] = []
        for s in others:  # one setting at a time keeps memory flat in large sweeps
            at = ctx.res.metric_series(
                subject="pseudo_label", dataset=dataset, metrics=ctx.metrics, setting=s
            )
            b, _ = _quality_blocks(
                ctx,
                at,
                setting=s,
                row_header=("method", "space"),
                what="Pseudo-labels",
                anchor=f"{anchor}-table",
            )
            inner += b
        section.blocks.append(
            Details(f"The same tables at the other {len(others)} outlier settings", inner)
        )
    return section, setting
