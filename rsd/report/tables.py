"""Tables of the report, built from stored per-frame values (see :mod:`rsd.report.stats`).

Every numeric cell carries the number it shows (:class:`~rsd.report.document.Cell.value`), so
tests and tools can check a table against the store without parsing text.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence

from rsd.report._format import better, fmt, fmt_change, metric_label
from rsd.report.document import Cell, Table
from rsd.report.stats import Summary, summarize
from rsd.results.reader import SeriesKey

__all__ = [
    "RowKey",
    "RowSummaries",
    "comparison_table",
    "key_value_table",
    "paper_table",
    "quality_table",
    "ranking_disagreements",
    "region_table",
    "summarize_series",
]

RowKey = tuple[str, ...]
RowSummaries = dict[RowKey, dict[str, Summary | None]]
"""``{row: {column: summary}}``; a column is a metric name or a region name."""


def summarize_series(
    series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]],
    *,
    row_of: Callable[[SeriesKey], RowKey | None],
    column_of: Callable[[SeriesKey], str] = lambda k: k.metric,
) -> RowSummaries:
    """Mean and interval of each series, keyed by the row and column the callables assign.

    ``row_of`` returns ``None`` for series the table leaves out. Two series landing in the same
    cell would be ambiguous and raise ``ValueError``.
    """
    out: RowSummaries = {}
    for key in sorted(series):
        row = row_of(key)
        if row is None:
            continue
        col = column_of(key)
        cells = out.setdefault(row, {})
        if col in cells:
            raise ValueError(f"two series for row {row} column {col}: {key}")
        cells[col] = summarize([v for _, v in series[key]])
    return out


def _best_rows(
    summaries: RowSummaries, rows: Sequence[RowKey], column: str, metric: str
) -> set[RowKey]:
    defined = [(r, s.mean) for r in rows if (s := summaries.get(r, {}).get(column)) is not None]
    if not defined:
        return set()
    best = defined[0][1]
    for _, v in defined[1:]:
        if better(metric, v, best):
            best = v
    return {r for r, v in defined if v == best}


def quality_table(
    summaries: RowSummaries,
    *,
    rows: Sequence[RowKey],
    row_header: Sequence[str],
    metrics: Sequence[str],
    baseline_of: Callable[[RowKey], RowKey | None] | None,
    caption: str,
    anchor: str = "",
) -> Table:
    """The paper's Table 2/3 form: one row per method (or label source), one column per metric.

    A cell reads ``mean [low, high] (change %)``: the mean over frames, its 95 % bootstrap
    interval and the relative change against the row ``baseline_of(row)`` (no change is shown
    on the baseline itself or when it returns ``None``). The best mean per column is
    marked. ``frames`` is the largest number of frames behind any cell of the row.
    """
    best = {m: _best_rows(summaries, rows, m, m) for m in metrics}
    out: list[list[Cell]] = []
    for row in rows:
        baseline = baseline_of(row) if baseline_of is not None else None
        base = summaries.get(baseline, {}) if baseline is not None else {}
        cells = summaries.get(row, {})
        n = max((s.n for s in cells.values() if s is not None), default=0)
        undefined = max((s.n_undefined for s in cells.values() if s is not None), default=0)
        frames = f"{n}" + (f" ({undefined} undefined)" if undefined else "")
        line = [Cell(part) for part in row] + [Cell(frames, float(n))]
        for m in metrics:
            s = cells.get(m)
            if s is None:
                line.append(Cell("–"))
                continue
            detail = f"[{fmt(s.low)}, {fmt(s.high)}]"
            ref = base.get(m)
            if baseline is not None and row != baseline and ref is not None:
                detail += f" ({fmt_change(s.mean, ref.mean)})"
            line.append(Cell(fmt(s.mean), s.mean, row in best[m], detail))
        out.append(line)
    header = [*row_header, "frames", *(metric_label(m) for m in metrics)]
    return Table(header, out, caption, anchor)


def ranking_disagreements(
    a: RowSummaries,
    b: RowSummaries,
    *,
    metrics: Sequence[str],
    label_a: str,
    label_b: str,
    name: Callable[[RowKey], str] = lambda r: "/".join(r),
    max_pairs: int = 3,
) -> list[str]:
    """Where two evaluations order the rows differently: one sentence per group of columns.

    A pair of rows disagrees when one evaluation puts the first strictly ahead and the other
    puts the second strictly ahead (ties agree with anything). Only rows in both count. Columns
    with the same disagreeing pairs share a sentence.
    """
    common = sorted(set(a) & set(b))
    by_pairs: dict[tuple[tuple[RowKey, RowKey], ...], list[str]] = {}
    for m in metrics:
        pairs = []
        for i, r in enumerate(common):
            for q in common[i + 1 :]:
                sa, qa = a[r].get(m), a[q].get(m)
                sb, qb = b[r].get(m), b[q].get(m)
                if sa is None or qa is None or sb is None or qb is None:
                    continue
                if better(m, sa.mean, qa.mean) and better(m, qb.mean, sb.mean):
                    pairs.append((r, q))
                elif better(m, qa.mean, sa.mean) and better(m, sb.mean, qb.mean):
                    pairs.append((q, r))
        if pairs:
            by_pairs.setdefault(tuple(pairs), []).append(m)
    lines = []
    for found, cols in by_pairs.items():
        shown = "; ".join(f"{name(x)} ahead of {name(y)}" for x, y in found[:max_pairs])
        more = f" (and {len(found) - max_pairs} more pairs)" if len(found) > max_pairs else ""
        lines.append(
            f"In {', '.join(metric_label(m) for m in cols)}, {label_a} puts {shown}{more}; "
            f"{label_b} orders {'this pair' if len(found) == 1 else 'these pairs'} the other way."
        )
    return lines


def region_table(
    summaries: RowSummaries,
    *,
    rows: Sequence[RowKey],
    row_header: Sequence[str],
    regions: Sequence[str],
    region_labels: Sequence[str],
    metric: str,
    caption: str,
    anchor: str = "",
) -> Table:
    """One metric's mean over frames per row and region, with its 95 % bootstrap interval in
    brackets (``mean [low, high]``); the best row per region is marked."""
    best = {reg: _best_rows(summaries, rows, reg, metric) for reg in regions}
    out = []
    for row in rows:
        line = [Cell(part) for part in row]
        for reg in regions:
            s = summaries.get(row, {}).get(reg)
            if s is None:
                line.append(Cell("–"))
                continue
            detail = f"[{fmt(s.low)}, {fmt(s.high)}]"
            line.append(Cell(fmt(s.mean), s.mean, row in best[reg], detail))
        out.append(line)
    return Table([*row_header, *region_labels], out, caption, anchor)


def paper_table(
    paper: Mapping[str, Mapping[str, float]],
    ours: Mapping[str, Mapping[str, Summary | None]],
    *,
    metrics: Sequence[str],
    ours_label: str,
    paper_label: str,
    caption: str,
    anchor: str = "",
) -> Table:
    """The paper's rows beside ours, method by method, each with its change against its own baseline.

    Cells read ``value (change %)``; no best mark, since the two sources are not comparable
    numbers (different data), only comparable trends.
    """
    methods = list(paper) + [m for m in ours if m not in paper]
    out = []
    for method in methods:
        for label, source in ((paper_label, "paper"), (ours_label, "ours")):
            line = [Cell(label), Cell(method)]
            for m in metrics:
                if source == "paper":
                    v = paper.get(method, {}).get(m)
                    ref = paper.get("baseline", {}).get(m)
                else:
                    s = ours.get(method, {}).get(m)
                    v = None if s is None else s.mean
                    rs = ours.get("baseline", {}).get(m)
                    ref = None if rs is None else rs.mean
                if v is None:
                    line.append(Cell("not run" if source == "ours" else "–"))
                    continue
                change = (
                    f"({fmt_change(v, ref)})" if ref is not None and method != "baseline" else ""
                )
                line.append(Cell(fmt(v), v, detail=change))
            out.append(line)
    return Table(["source", "method", *(metric_label(m) for m in metrics)], out, caption, anchor)


def comparison_table(
    this: RowSummaries,
    other: RowSummaries,
    *,
    rows: Iterable[RowKey],
    row_header: Sequence[str],
    metrics: Sequence[str],
    caption: str,
    anchor: str = "",
) -> Table:
    """This run against another, long form: one line per row and metric.

    ``difference`` is this − other; ``intervals overlap`` says whether the two 95 % bootstrap
    intervals overlap (no overlap is a difference larger than frame-to-frame noise).
    """
    out = []
    for row in rows:
        for m in metrics:
            a = this.get(row, {}).get(m)
            b = other.get(row, {}).get(m)
            line = [Cell(part) for part in row] + [Cell(metric_label(m))]
            line.append(Cell("–") if a is None else Cell(fmt(a.mean), a.mean))
            line.append(Cell("–") if b is None else Cell(fmt(b.mean), b.mean))
            if a is None or b is None:
                line.extend([Cell("only in one run"), Cell("–")])
            else:
                d = a.mean - b.mean
                line.append(Cell(f"{d:+.3f}", d))
                line.append(Cell("yes" if a.low <= b.high and b.low <= a.high else "no"))
            out.append(line)
    header = [*row_header, "metric", "this run", "other run", "difference", "intervals overlap"]
    return Table(header, out, caption, anchor)


def key_value_table(
    pairs: Iterable[tuple[str, str]], *, caption: str = "", anchor: str = ""
) -> Table:
    return Table(["", ""], [[Cell(k), Cell(v)] for k, v in pairs], caption, anchor)
