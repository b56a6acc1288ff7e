"""``build_report``: read a results store and write ``report.md``, ``report.html`` and ``figures/``.

The builder only reads the store (:mod:`rsd.results.reader`); every number in the report is a
stored per-frame value or a mean / bootstrap interval of such values (:mod:`rsd.report.stats`).
Sections that have nothing to show say so, with the reason, instead of failing.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from rsd._validate import RsdInputError, check_choice
from rsd.io import json_text
from rsd.report import figures as figs
from rsd.report._format import (
    DEFAULT_METRICS,
    KNOWN_METRICS,
    fmt,
    fmt_rate,
    gt_label,
    gt_order,
    method_order,
    metric_label,
    region_sort_key,
    space_order,
)
from rsd.report.document import (
    Block,
    Cell,
    Code,
    Details,
    Figure,
    Note,
    Paragraph,
    Report,
    Section,
    SideBySide,
    Table,
)
from rsd.report.html import render_html
from rsd.report.markdown import render_markdown
from rsd.report.panels import choose_frames, panel_figure
from rsd.report.paper import PAPER_PSEUDO_LABELS, PAPER_SPACE, PAPER_STUDENTS, PAPER_TITLE
from rsd.report.stats import BOOTSTRAP_RESAMPLES, CONFIDENCE, Summary
from rsd.report.stress import (
    BREAKDOWN_FACTOR,
    FIT_BREAKDOWN,
    fit_breakdowns,
    fit_errors,
    stress_curves,
)
from rsd.report.tables import (
    RowKey,
    RowSummaries,
    comparison_table,
    key_value_table,
    paper_table,
    quality_table,
    ranking_disagreements,
    region_table,
    summarize_series,
)
from rsd.report.verdict import (
    HYBRIDS,
    frame_values,
    paired_by_frame,
    paper_verdict,
    values_by_method,
    verdict_spaces,
)
from rsd.results.names import STAGES
from rsd.results.reader import Results, SeriesKey, Setting, open_results

__all__ = ["HEADLINE_METHOD", "HEADLINE_METRIC", "assemble_report", "build_report"]

HEADLINE_METHOD = ("masked_ransac", "disparity")
"""The paper's proposed method; the qualitative panels follow it when the store has it."""
HEADLINE_METRIC = "abs_rel"
CLEAN: Setting = ("none", 0.0)
_MAX_LISTED = 20
_KITTI_HELP = (
    "KITTI was not provided: this run has no frame with dataset 'kitti'. To add a real-KITTI "
    "section, run a suite with a `[kitti]` table (e.g. `paper`, or add one: docs/bench.md) as "
    "`rsd bench run SUITE --kitti PATH` (or set `RSD_KITTI_ROOT=PATH`), PATH holding the KITTI raw "
    "drives, `data_depth_annotated` and the teacher predictions the table names."
)


def _setting_label(s: Setting) -> str:
    return "no outliers" if s[0] == "none" else f"{s[0]} outliers at {fmt_rate(s[1])}"


def _anchor(*parts: object) -> str:
    text = "-".join(str(p) for p in parts).lower()
    return "".join(c if c.isalnum() else "-" for c in text).strip("-")


def _rows_of(series: Iterable[SeriesKey]) -> list[RowKey]:
    pairs = {(k.method, k.space) for k in series}
    out: list[RowKey] = []
    for m in method_order(p[0] for p in pairs):
        out += [(m, sp) for sp in space_order(s for mm, s in pairs if mm == m)]
    return out


def _row_name(row: RowKey) -> str:
    """``masked_ransac (depth)``; a row without a fit space is its method alone."""
    return row[0] if len(row) < 2 or row[1] == "-" else f"{row[0]} ({row[1]})"


def _method_rows(*, gt: str, metric: str | None = None) -> Callable[[SeriesKey], RowKey | None]:
    """Row key (method, space) of the series of one ground truth (and metric)."""

    def row(k: SeriesKey) -> RowKey | None:
        if k.gt != gt or (metric is not None and k.metric != metric):
            return None
        return (k.method, k.space)

    return row


def _baseline_of(rows: Sequence[RowKey], method: str = "baseline") -> Callable[[RowKey], RowKey | None]:
    """The baseline row of each row: the one with the same fit space, else the only one."""
    base = [r for r in rows if r[0] == method]

    def pick(row: RowKey) -> RowKey | None:
        same = [r for r in base if r[1:] == row[1:]]
        return same[0] if same else (base[0] if base else None)

    return pick


def _flatten(prefix: str, value: Any, out: dict[str, str]) -> None:
    if isinstance(value, Mapping):
        for k in sorted(value, key=str):
            _flatten(f"{prefix}.{k}" if prefix else str(k), value[k], out)
    elif isinstance(value, list) and any(isinstance(v, Mapping) for v in value):
        for i, v in enumerate(value):
            _flatten(f"{prefix}[{i}]", v, out)
    else:
        out[prefix] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)


def _error_line(text: str | None) -> str:
    """The last non-empty line of a stored error (a traceback summary ends with the exception), ≤ 200 chars."""
    if not text:
        return "(no error recorded)"
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1][:200] if lines else "(no error recorded)"


@dataclass
class _Ctx:
    res: Results
    metrics: tuple[str, ...]

    def figure(self, name: str, fig: Any, caption: str, *, svg: bool = True) -> Figure:
        """Save a figure; raster panels skip the SVG (it would only wrap the same pixels)."""
        png, svg_bytes = figs.save_figure(fig, svg=svg)
        return Figure(name, caption, png, svg_bytes, caption)


# -- pseudo-label and student quality -----------------------------------------------------------
def headline_setting(settings: Sequence[Setting]) -> Setting | None:
    """``("none", 0)`` when stored, else the lowest rate (ties: model name); None when empty."""
    if not settings:
        return None
    if CLEAN in settings:
        return CLEAN
    return sorted(settings, key=lambda s: (s[1], s[0]))[0]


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
    """Side-by-side tables (one per ground truth) at one setting, and ranking disagreements."""
    chosen = {k: v for k, v in series.items() if k.setting == setting}
    gts = gt_order({k.gt for k in chosen})
    rows = _rows_of(chosen)
    by_gt: dict[str, RowSummaries] = {}
    tables: list[Block] = []
    for gt in gts:
        by_gt[gt] = summarize_series(
            chosen, row_of=_method_rows(gt=gt))
        tables.append(
            quality_table(
                by_gt[gt],
                rows=rows,
                row_header=row_header,
                metrics=ctx.metrics,
                baseline_of=_baseline_of(rows),
                caption=f"{what} against {gt_label(gt)}, {_setting_label(setting)}",
                anchor=_anchor(anchor, gt, *setting),
            )
        )
    blocks: list[Block] = [SideBySide(tables)]
    shortfalls: dict[str, list[str]] = {}
    for gt in gts:
        counts = {r: max((x.n for x in by_gt[gt].get(r, {}).values() if x is not None), default=0) for r in rows}
        most = max(counts.values(), default=0)
        short = ", ".join(f"{_row_name(r)} {n} of {most}" for r, n in counts.items() if n < most)
        if short:
            shortfalls.setdefault(short, []).append(gt_label(gt))
    for short, against in shortfalls.items():
        blocks.append(
            Note(f"Against {' and '.join(against)}, some rows rest on fewer frames than others "
                 f"(failed or missing frames, see Run facts): {short}.")
        )
    if "exact" in by_gt:
        for gt in gts:
            if gt == "exact":
                continue
            lines = ranking_disagreements(
                by_gt["exact"], by_gt[gt], metrics=ctx.metrics, label_a=gt_label("exact"),
                label_b=gt_label(gt), name=row_name or _row_name,
            )
            if lines:
                blocks.append(
                    Paragraph(f"**Ranking: exact depth vs {gt_label(gt)} disagree.** " + " ".join(lines))
                )
            else:
                blocks.append(
                    Paragraph(f"**Ranking:** exact depth and {gt_label(gt)} agree on the order of "
                              "the rows in every column.")
                )
    return blocks, by_gt


def _paired_blocks(series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]], *, anchor: str) -> list[Block]:
    """Per-frame paired differences of AbsRel against exact depth: every method vs the baseline,
    masked vs unmasked, RANSAC vs MSE, with the verdict each interval allows."""
    values = frame_values(series, metric=HEADLINE_METRIC)
    base = next((v for (m, _), v in values.items() if m == "baseline"), None)
    if not values or base is None:
        return []
    pairs: list[tuple[str, str, dict[str, float], dict[str, float]]] = []
    for (method, space), v in sorted(values.items(), key=lambda kv: (space_order([kv[0][1]]), kv[0])):
        if method == "baseline":
            continue
        pairs.append((f"{method} − baseline", space, v, base))
        if method.startswith("masked_") and (method[len("masked_"):], space) in values:
            pairs.append((f"{method} − {method[len('masked_'):]}", space, v, values[(method[len("masked_"):], space)]))
    for space in sorted({sp for _, sp in values}):
        if ("ransac", space) in values and ("mse", space) in values:
            pairs.append(("ransac − mse", space, values[("ransac", space)], values[("mse", space)]))
    table: list[list[Cell]] = []
    for name, space, a, b in pairs:
        d = paired_by_frame(a, b)
        if d is None:
            continue
        verdict = ("lower" if d.hi < 0 else "higher") if d.resolved else f"not resolved at {d.n} frames"
        table.append([_c(name), _c(space), _c(f"{d.mean:+.4f}"), _c(f"[{d.lo:+.4f}, {d.hi:+.4f}]"), _c(str(d.n)), _c(verdict)])
    if not table:
        return []
    return [Details(
        f"Paired differences of {metric_label(HEADLINE_METRIC)} against exact depth ({len(table)} comparisons)",
        [Table(["difference", "space", "mean", "paired 95 % interval", "frames", "verdict"], table,
               "Paired per-frame differences (negative: the first is better)", anchor)],
    )]


def _missing_methods(ctx: _Ctx, present: set[str], runs_config: list[dict[str, Any]]) -> list[Block]:
    expected: set[str] = set()
    for cfg in runs_config:
        calibration = cfg.get("calibration")
        for methods in (cfg.get("methods"), calibration.get("methods") if isinstance(calibration, dict) else None):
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
        blocks.append(Note("The store has no `baseline` rows: changes against the baseline are not shown."))
    return blocks


def _pseudo_label_section(ctx: _Ctx, *, dataset: str, anchor: str, title: str) -> tuple[Section, Setting | None]:
    section = Section(title, anchor)
    settings = ctx.res.settings(subject="pseudo_label", dataset=dataset)
    setting = headline_setting(settings)
    if setting is None:
        section.blocks.append(Note(f"No pseudo-label metrics for {dataset} frames in the store."))
        return section, None
    series = ctx.res.metric_series(subject="pseudo_label", dataset=dataset, metrics=ctx.metrics, setting=setting)
    section.blocks.append(
        Paragraph(
            f"Every calibration method × fit space, {_setting_label(setting)} (the headline "
            "setting). A cell is the mean over frames, its 95 % bootstrap interval in brackets "
            "and, in parentheses, the relative change against the baseline (the metric teacher "
            "unchanged). The best mean per column is bold."
        )
    )
    blocks, _ = _quality_blocks(
        ctx, series, setting=setting, row_header=("method", "space"), what="Pseudo-labels",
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
            at = ctx.res.metric_series(subject="pseudo_label", dataset=dataset, metrics=ctx.metrics, setting=s)
            b, _ = _quality_blocks(
                ctx, at, setting=s, row_header=("method", "space"), what="Pseudo-labels",
                anchor=f"{anchor}-table",
            )
            inner += b
        section.blocks.append(Details(f"The same tables at the other {len(others)} outlier settings", inner))
    return section, setting


def _student_section(ctx: _Ctx, *, dataset: str, anchor: str, title: str) -> Section:
    section = Section(title, anchor)
    students = ctx.res.students(dataset=dataset)
    if students:
        rows = [
            [s.student_id, s.label_source, s.space, s.preset, s.status,
             "–" if s.n_train is None else str(s.n_train),
             "–" if s.n_params is None else str(s.n_params),
             "–" if s.train_s is None else f"{s.train_s:.1f}"]
            for s in students
        ]
        section.blocks.append(
            Table(
                ["student", "label source", "space", "preset", "status", "train frames", "parameters",
                 "train time (s)"],
                [[_c(x) for x in r] for r in rows],
                "Students trained",
                _anchor(anchor, "students"),
            )
        )
        failed = [s for s in students if s.status == "failed"]
        if failed:
            section.blocks.append(
                Note(f"{len(failed)} student(s) failed to train: "
                     + "; ".join(f"`{s.student_id}`: {_error_line(s.error)}" for s in failed))
            )
    settings = ctx.res.settings(subject="student", dataset=dataset)
    setting = headline_setting(settings)
    if setting is None:
        section.blocks.append(Note(f"No student metrics for {dataset} frames in the store."))
        return section
    series = ctx.res.metric_series(subject="student", dataset=dataset, metrics=ctx.metrics, setting=setting)
    presets = defaultdict(set)
    for s in students:
        presets[(s.label_source, s.space)].add(s.preset)
    section.blocks.append(
        Paragraph(
            "Students evaluated on the test frames, one row per label source and fit space, as in "
            "the paper's Table 3; the change is against the student trained on baseline labels."
            + (" Presets: " + ", ".join(f"{k[0]} ({k[1]}): {', '.join(sorted(v))}" for k, v in sorted(presets.items()))
               + "." if presets else "")
        )
    )
    blocks, _ = _quality_blocks(
        ctx, series, setting=setting, row_header=("label source", "space"), what="Students",
        anchor=f"{anchor}-table",
    )
    section.blocks += blocks
    section.blocks += _student_verdict(series)
    return section


def _student_verdict(series: Mapping[SeriesKey, Sequence[tuple[str, float | None]]]) -> list[Block]:
    """Does the student track label quality? Only a paired interval may say so."""
    by_source = values_by_method(frame_values(series, metric=HEADLINE_METRIC))
    if "baseline" not in by_source:
        return []
    lines = []
    for source in ("exact", "masked_ransac"):
        if source not in by_source:
            continue
        d = paired_by_frame(by_source[source], by_source["baseline"])
        if d is None:
            continue
        what = f"student on `{source}` labels − student on `baseline` labels: {d.mean:+.4f} [{d.lo:+.4f}, {d.hi:+.4f}]"
        if d.resolved and d.hi < 0:
            lines.append(f"{what}, better (the interval excludes 0).")
        elif d.resolved:
            lines.append(f"{what}, worse (the interval excludes 0).")
        else:
            lines.append(f"{what}: **inconclusive** at {d.n} test frames (the interval contains 0).")
    if not lines:
        return []
    return [Paragraph("**Does the student track label quality?** Paired per-frame AbsRel against exact depth: "
                      + " ".join(lines))]


def _c(text: str) -> Cell:
    return Cell(text)


# -- paper reference ------------------------------------------------------------------------------
def _paper_gt(gts: Iterable[str]) -> str | None:
    available = set(gts)
    for gt in ("lidar_annotated", "lidar_raw", "exact"):
        if gt in available:
            return gt
    return None


def _ours_for_paper(ctx: _Ctx, subject: str, dataset: str) -> tuple[dict[str, dict[str, Summary | None]], str | None, Setting | None]:
    setting = headline_setting(ctx.res.settings(subject=subject, dataset=dataset))
    if setting is None:
        return {}, None, None
    cols = ("d1", "d2", "d3", "abs_rel", "rmse", "rmse_log")
    series = ctx.res.metric_series(subject=subject, dataset=dataset, metrics=cols, setting=setting)
    gt = _paper_gt(k.gt for k in series)
    if gt is None:
        return {}, None, setting
    # The paper fits in depth space; rows stored only in another space (the baseline's '-') count too.
    spaces_by_method: dict[str, set[str]] = defaultdict(set)
    for k in series:
        if k.gt == gt:
            spaces_by_method[k.method].add(k.space)

    def row(k: SeriesKey) -> RowKey | None:
        if k.gt != gt:
            return None
        spaces = spaces_by_method[k.method]
        want = PAPER_SPACE if PAPER_SPACE in spaces else space_order(spaces)[0]
        return (k.method,) if k.space == want else None

    sums = summarize_series(series, row_of=row)
    return {r[0]: v for r, v in sums.items()}, gt, setting


def _paper_blocks(ctx: _Ctx, *, dataset: str, ours_label: str, anchor: str) -> list[Block]:
    cols = ("d1", "d2", "d3", "abs_rel", "rmse", "rmse_log")
    blocks: list[Block] = []
    for subject, paper, what, n in (
        ("pseudo_label", PAPER_PSEUDO_LABELS, "Pseudo-labels", "Table 2"),
        ("student", PAPER_STUDENTS, "Students", "Table 3"),
    ):
        ours, gt, setting = _ours_for_paper(ctx, subject, dataset)
        where = (
            f"ours against {gt_label(gt)}, {_setting_label(setting)}, {PAPER_SPACE}-space fits"
            if gt is not None and setting is not None
            else "ours: nothing stored"
        )
        blocks.append(
            paper_table(
                paper, ours, metrics=cols, ours_label=ours_label, paper_label=PAPER_TITLE,
                caption=f"{what}: the paper's {n} beside ours ({where})",
                anchor=_anchor(anchor, subject),
            )
        )
    return blocks


def _verdict_section(ctx: _Ctx) -> Section:
    """The paper's claims as pass/fail rows per fit space, each with its paired interval."""
    section = Section("Reproducing the paper", "reproducing-the-paper")
    spaces = verdict_spaces(ctx.res)
    if not spaces:
        section.blocks.append(Note("No pseudo-label rows of the paper's methods without outliers: nothing to judge."))
        return section
    region = ctx.res.headline_fit_region
    verdicts = {sp: paper_verdict(ctx.res, space=sp) for sp in spaces}
    first = verdicts[spaces[0]]
    header = ["claim", "paper", "passes when", *(f"ours, {sp}-space fits" for sp in spaces)]
    rows: list[list[Cell]] = []
    for i, result in enumerate(first):
        cells = [_c(result.claim.text), _c(result.claim.paper), _c(result.claim.rule)]
        for sp in spaces:
            r = verdicts[sp][i]
            mark = {"pass": "PASS", "fail": "FAIL"}.get(r.verdict, r.verdict)
            cells.append(_c(f"{r.measured} — {mark}" if r.measured != "—" else mark))
        rows.append(cells)
    section.blocks.append(
        Paragraph(
            "The paper's claims (Tables 2–3), each with an acceptance rule stated before measuring, "
            f"judged on this run's synthetic frames against exact depth, no outliers, fit region "
            f"`{region}`. A difference is a paired 95 % bootstrap interval over frames (mean "
            "[low, high], n frames); \"beats\" needs the whole interval below 0, otherwise it is "
            "\"not resolved\". The student row compares the students of this run's `[student]` space."
        )
    )
    section.blocks.append(Table(header, rows, caption="Reproduction verdict", anchor="verdict"))
    summary = []
    for sp in spaces:
        measured = [r for r in verdicts[sp] if r.verdict != "not measured"]
        passed = sum(r.passed for r in measured)
        summary.append(f"{sp}-space fits: {passed} of {len(measured)} measured claims pass")
    section.blocks.append(Paragraph("**Verdict:** " + "; ".join(summary) + "."))
    findings = []
    for sp in spaces:
        by_key = {r.claim.key: r for r in verdicts[sp]}
        mask = by_key["masking_helps_ransac"]
        if mask.diff is not None:
            word = ("masking helps RANSAC" if mask.passed else
                    "masking hurts RANSAC" if mask.verdict == "fail" else "the effect of masking on RANSAC is not resolved")
            findings.append(f"In {sp} space, {word}: ΔAbsRel {mask.measured}.")
        best = [m for m in HYBRIDS if by_key[f"{m}_beats_baseline"].passed]
        findings.append(
            f"In {sp} space, {len(best)} of {len(HYBRIDS)} hybrids beat the baseline with a paired interval"
            + (f" ({', '.join(best)})." if best else ".")
        )
    section.blocks.append(Paragraph(" ".join(findings)))
    return section


def _paper_section(ctx: _Ctx) -> Section:
    section = Section("Paper reference", "paper-reference")
    section.blocks.append(
        Paragraph(
            f"Rows labelled **{PAPER_TITLE}** are the paper's published numbers (Tables 2–3: real "
            "KITTI, Eigen split, DepthAnything V2 teachers and student), copied as a reference. Rows "
            "labelled **ours (synthetic)** are this run's means over synthetic frames with emulated "
            "teachers. The data differ, so compare the direction and size of the change against "
            "the baseline (in parentheses), not the absolute values."
        )
    )
    section.blocks += _paper_blocks(ctx, dataset="synthetic", ours_label="ours (synthetic)", anchor="paper")
    return section


# -- outlier stress -------------------------------------------------------------------------------
def _stress_summaries(ctx: _Ctx, *, dataset: str, metric: str) -> tuple[dict[tuple[str, str, str, float], Summary | None], str]:
    """Summaries per (method, space, outlier model, rate), scored on ``clean`` pixels where stored
    (the 0 % point: every pixel, which is the same), plus the oracle line in every space."""
    series = ctx.res.metric_series(subject="pseudo_label", dataset=dataset, metrics=[metric], gt="exact")
    clean = ctx.res.metric_series(subject="pseudo_label", dataset=dataset, metrics=[metric], gt="exact", region="clean")
    scored_on = "clean" if clean else "all"
    if clean:
        series = {k: v for k, v in series.items() if k.outlier_model == "none"} | clean
    sums: dict[tuple[str, str, str, float], Summary | None] = {}
    for key, rows in summarize_series(
        series, row_of=lambda k: (k.method, k.space, k.outlier_model, repr(k.outlier_rate))
    ).items():
        sums[(key[0], key[1], key[2], float(key[3]))] = rows.get(metric)
    oracle = ctx.res.metric_series(subject="teacher_relative", dataset=dataset, metrics=[metric], gt="exact",
                                   region=scored_on)
    if scored_on == "clean":
        oracle |= ctx.res.metric_series(subject="teacher_relative", dataset=dataset, metrics=[metric],
                                        gt="exact", setting=CLEAN)
    spaces = {k[1] for k in sums if k[0] != "baseline"}
    for key, rows in summarize_series(oracle, row_of=lambda k: (k.outlier_model, repr(k.outlier_rate))).items():
        for sp in spaces:  # the oracle does not depend on the fit space: one line in every panel
            sums[("oracle", sp, key[0], float(key[1]))] = rows.get(metric)
    return sums, scored_on


def _stress_section(ctx: _Ctx, *, dataset: str) -> Section:
    section = Section("Outlier stress", "outlier-stress")
    metric = HEADLINE_METRIC
    sums, scored_on = _stress_summaries(ctx, dataset=dataset, metric=metric)
    curves = stress_curves(sums, metric=metric)
    on = ("on the pixels the relative teacher did not corrupt (region `clean`), so that a perfect "
          "fit can win: the corrupted pixels stay wrong in any calibrated label" if scored_on == "clean"
          else "on every valid pixel")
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
            Note("No outlier sweep in this store (no pseudo-label metrics at an outlier rate above 0), "
                 "so there are no stress curves or breakdown points. The `outlier-sweep` suite runs one.")
        )
    else:
        section.blocks.append(
            ctx.figure("outlier-stress", figs.stress_figure(curves, metric=metric),
                       f"{metric_label(metric)} vs outlier rate; rings mark breakdown points.")
        )
        table_rows: list[list[Cell]] = []
        for c in curves:
            table_rows.append(
                [_c(c.method), _c(c.space), _c(c.outlier_model),
                 _c(fmt_rate(c.breakdown) if c.breakdown is not None else f"none up to {fmt_rate(c.rates[-1])}"),
                 _c(c.reason or "–"),
                 _num(c.summaries[0].mean), _num(c.summaries[-1].mean)]
            )
        section.blocks.append(
            Table(["method", "space", "outlier model", "breakdown point", "rule", f"{metric_label(metric)} at 0 %",
                   f"{metric_label(metric)} at max rate"], table_rows, "Breakdown points", "breakdown-points")
        )
    cal = ctx.res.calibrations(dataset=dataset)
    errors = [e for e in fit_errors(cal) if e.method != "baseline"]
    fit_breaks = fit_breakdowns(errors)
    if fit_breaks:
        section.blocks.append(
            Table(["method", "space", "outlier model", "fit breakdown", "median |s/s* − 1| at max rate"],
                  [[_c(b.method), _c(b.space), _c(b.outlier_model),
                    _c(fmt_rate(b.breakdown) if b.breakdown is not None else f"none up to {fmt_rate(b.max_rate)}"),
                    _num(b.error_at_max)] for b in fit_breaks],
                  "Fit breakdown points (scale error against the true map)", "fit-breakdown-points")
        )
    models = sorted({e.outlier_model for e in errors} - {"none"})
    # The clean fit is every outlier model's 0 % point.
    swept = [e for e in errors if e.outlier_model != "none"] + [
        replace(e, outlier_model=m) for e in errors if e.outlier_model == "none" for m in models
    ]
    if swept:
        section.blocks.append(
            ctx.figure("fit-error", figs.calibration_error_figure(swept),
                       "Fitted (s, t) against the relative teacher's true map: median |s/s_true − 1| "
                       "and median |t − t_true| over frames (solid: depth fit, dashed: disparity fit).")
        )
    if errors:
        fit_rows = [
            [_c(e.method), _c(e.space), _c(e.outlier_model), _c(fmt_rate(e.outlier_rate)),
             _num(e.scale_error), _num(e.shift_error), _c(str(e.n)), _c(str(e.n_failed))]
            for e in errors
        ]
        section.blocks.append(
            Details("Fitted (s, t) error per setting (table)", [
                Table(["method", "space", "outlier model", "rate", "median scale error",
                       "median shift error", "frames", "failed"], fit_rows, "Fitted (s, t) error", "fit-error-table")
            ])
        )
    elif not cal:
        section.blocks.append(Note("No calibrations recorded: the fitted (s, t) error cannot be shown."))
    failed = [c for c in cal if c.status == "failed"]
    if failed:
        by_frame: dict[str, Counter[str]] = defaultdict(Counter)
        for bad in failed:
            by_frame[bad.frame_id][_error_line(bad.error)] += 1
        listed = "; ".join(
            f"`{f}`: " + ", ".join(f"{n}× {err}" for err, n in sorted(errs.items()))
            for f, errs in sorted(by_frame.items())[:_MAX_LISTED]
        )
        more = f" … and {len(by_frame) - _MAX_LISTED} more frames" if len(by_frame) > _MAX_LISTED else ""
        section.blocks.append(
            Note(f"{len(failed)} calibration(s) failed, on {len(by_frame)} frame(s); these have no "
                 f"pseudo-label metrics for the failed methods. {listed}{more}.")
        )
        fail_rows = [
            [_c(c.frame_id), _c(c.method), _c(c.space), _c(c.outlier_model), _c(fmt_rate(c.outlier_rate)),
             _c(_error_line(c.error))]
            for c in failed
        ]
        section.blocks.append(
            Details("Failed calibrations (table)", [
                Table(["frame", "method", "space", "outlier model", "rate", "error"], fail_rows,
                      "Failed calibrations", "failed-calibrations")
            ])
        )
    fallback = Counter(c.method for c in cal if c.status == "fallback")
    if fallback:
        section.blocks.append(
            Paragraph("Calibrations that fell back (e.g. RANSAC found no consensus): "
                      + ", ".join(f"{m}: {n}" for m, n in sorted(fallback.items())) + ".")
        )
    return section


def _num(v: float | None) -> Cell:
    return Cell(fmt(v), v) if v is not None and math.isfinite(v) else Cell("–")


# -- qualitative panels ---------------------------------------------------------------------------
def _panel_section(ctx: _Ctx, *, dataset: str, setting: Setting | None) -> Section:
    section = Section("Qualitative panels", "panels")
    with_art = set(ctx.res.frames_with_artifacts())
    if not with_art:
        section.blocks.append(Note("The store records no artifacts (images), so there are no panels."))
        return section
    setting = setting or CLEAN
    series = ctx.res.metric_series(
        subject="pseudo_label", dataset=dataset, metrics=[HEADLINE_METRIC], setting=setting, gt="exact"
    )
    means = summarize_series(series, row_of=lambda k: (k.method, k.space))
    method: RowKey | None = HEADLINE_METHOD if HEADLINE_METHOD in means else None
    if method is None:
        candidates = [(s.mean, r) for r, v in means.items() if r[0] != "baseline"
                      and (s := v.get(HEADLINE_METRIC)) is not None]
        method = min(candidates)[1] if candidates else None
    values: dict[str, float] = {}
    if method is not None:
        for k, rows in series.items():
            if (k.method, k.space) == method:
                values = {f: v for f, v in rows if v is not None and f in with_art}
    picks = choose_frames(values, metric=HEADLINE_METRIC)
    if picks:
        assert method is not None
        section.blocks.append(
            Paragraph(
                f"Frames chosen by the headline method **{method[0]} ({method[1]})**'s per-frame "
                f"{metric_label(HEADLINE_METRIC)} against exact depth: best, median and worst of "
                f"the {len(values)} frames with images; {_setting_label(setting)}. One colour "
                "scale for every metric depth map and one for every error map."
            )
        )
        chosen = [(p.frame_id, f"{p.role}: {p.frame_id} ({metric_label(HEADLINE_METRIC)} {fmt(p.value)})") for p in picks]
    else:
        first = sorted(with_art)[0]
        section.blocks.append(
            Note("No per-frame headline metric for the frames with images; showing the first such frame.")
        )
        chosen = [(first, first)]
    for i, (frame_id, title) in enumerate(chosen):
        fig, problems = panel_figure(ctx.res.artifacts(frame_id), title=title, setting=setting)
        section.blocks.append(ctx.figure(f"panel-{i}", fig, title, svg=False))
        if problems:
            section.blocks.append(Note(f"`{frame_id}`: " + "; ".join(problems) + "."))
    return section


# -- breakdown by class and distance band ---------------------------------------------------------
def _region_label(region: str) -> str:
    name = region.split(":", 1)[1]
    return f"{name.replace('-', '–')} m" if region.startswith("band:") else name


def _breakdown_section(ctx: _Ctx, *, dataset: str, setting: Setting | None) -> Section:
    section = Section("Breakdown by class and distance band", "breakdown")
    if setting is None:
        section.blocks.append(Note("No pseudo-label metrics, so no breakdown."))
        return section
    for prefix, what in (("class:", "semantic class"), ("band:", "distance band (exact depth)")):
        series = ctx.res.metric_series(
            subject="pseudo_label", dataset=dataset, metrics=ctx.metrics, region=None,
            region_prefix=prefix, setting=setting,
        )
        if not series:
            section.blocks.append(Note(f"No per-{what.split(' (')[0]} metrics (regions `{prefix}…`) in the store."))
            continue
        regions = sorted({k.region for k in series}, key=region_sort_key)
        rows = _rows_of(series)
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
                if sums:
                    tables[(gt, metric)] = region_table(
                        sums, rows=rows, row_header=("method", "space"), regions=regions,
                        region_labels=[_region_label(r) for r in regions], metric=metric,
                        caption=f"{metric_label(metric)} by {what}, against {gt_label(gt)}, "
                        f"{_setting_label(setting)}",
                        anchor=_anchor("breakdown", prefix, gt, metric),
                    )
        first = tables.pop(main, None)
        if first is not None:
            section.blocks.append(first)
        if tables:
            section.blocks.append(Details(f"Other metrics and ground truths by {what}", list(tables.values())))
    return section


# -- real KITTI -----------------------------------------------------------------------------------
def _kitti_section(ctx: _Ctx) -> Section:
    section = Section("Real KITTI", "real-kitti")
    if "kitti" not in ctx.res.datasets():
        section.blocks.append(Note(_KITTI_HELP))
        return section
    section.blocks.append(
        Paragraph("The same tables on the real KITTI frames of this run, beside the paper's "
                  "published numbers.")
    )
    pl, _ = _pseudo_label_section(ctx, dataset="kitti", anchor="kitti-pseudo-labels",
                                  title="Pseudo-label quality on real KITTI")
    st = _student_section(ctx, dataset="kitti", anchor="kitti-students", title="Student quality on real KITTI")
    pp = Section("Paper reference on real KITTI", "kitti-paper")
    pp.blocks += _paper_blocks(ctx, dataset="kitti", ours_label="ours (real KITTI)", anchor="kitti-paper")
    section.subsections += [pl, st, pp]
    return section


# -- run facts ------------------------------------------------------------------------------------
_ENV_FIRST = ("commit", "rsd", "versions", "mitsuba variant", "variant", "device", "torch device",
              "executor", "workers", "threads_per_task", "torch threads", "threads", "host")


def _seeds(config: Mapping[str, Any]) -> str:
    flat: dict[str, str] = {}
    _flatten("", config, flat)
    seeds = {k: v for k, v in flat.items() if k.rsplit(".", 1)[-1] in ("seed", "seeds")}
    return ", ".join(f"{k} = {v}" for k, v in seeds.items()) or "not recorded"


def _lidar_facts(ctx: _Ctx) -> Table | None:
    """Density and artefact rates of the LiDAR ground truths, from the ``lidar.json`` beside the
    preview frames' LiDAR maps (rsd.bench.stages.scan_lidar); None when there are none."""
    per_mode: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for frame_id in ctx.res.frames_with_artifacts():
        for (kind, _, _), path in ctx.res.artifacts(frame_id).items():
            meta = path.parent / "lidar.json"
            if not kind.startswith("lidar_") or not meta.is_file():
                continue
            entry = json.loads(meta.read_text(encoding="utf-8")).get(kind.removeprefix("lidar_"))
            if isinstance(entry, dict) and "artefacts" in entry:
                per_mode[kind.removeprefix("lidar_")].append(entry)
    if not per_mode:
        return None

    def mean(entries: list[dict[str, Any]], get: Callable[[dict[str, Any]], float]) -> Cell:
        value = sum(get(e) for e in entries) / len(entries)
        return Cell(f"{100 * value:.1f} %", value)

    rows = [
        [_c(mode), _c(str(len(es))), mean(es, lambda e: e["density_garg"]), mean(es, lambda e: e["density_full"]),
         mean(es, lambda e: e["artefacts"]["bleeding"]), mean(es, lambda e: e["artefacts"]["through_glass"]),
         mean(es, lambda e: e["artefacts"]["dropouts"]), mean(es, lambda e: e["edge_errors"]["share"])]
        for mode, es in sorted(per_mode.items())
    ]
    return Table(
        ["LiDAR ground truth", "frames", "density (Garg crop)", "density (image)", "bleeding", "through glass",
         "dropouts", "off at depth jumps"],
        rows,
        "What the LiDAR columns measure: the emulated HDL-64E's ground truths on the preview frames "
        "(bleeding: share of points behind the visible surface; through glass: seen through a pane; "
        "dropouts: share of firings lost; off at depth jumps: points > 1 m off within 2 px of a > 2 m "
        "jump; docs/noise.md)",
        "lidar-facts",
    )


def _run_facts_section(ctx: _Ctx) -> Section:
    section = Section("Run facts", "run-facts")
    runs = ctx.res.runs()
    meta = ctx.res.meta()
    if not runs:
        section.blocks.append(Note("The store has no `runs` row: suite, seeds and environment are unknown."))
    for run in runs:
        env: dict[str, str] = {}
        _flatten("", run.env, env)
        ordered = sorted(env, key=lambda k: (next((i for i, p in enumerate(_ENV_FIRST) if k == p or k.startswith(p + ".")), len(_ENV_FIRST)), k))
        pairs = [
            ("run", run.run_id), ("suite", f"{run.suite} (hash {run.suite_hash})"), ("status", run.status),
            ("started", run.started_at), ("finished", run.finished_at or "not finished"),
            ("command", run.command), ("seeds", _seeds(run.config)),
        ]
        pairs += [(f"env: {k}", env[k]) for k in ordered]
        section.blocks.append(key_value_table(pairs, caption=f"Run {run.run_id}", anchor=_anchor("run", run.run_id)))
        if run.status == "running":
            section.blocks.append(
                Paragraph(f"Run `{run.run_id}` is still open (status 'running'): the report is its "
                          "last stage, or the run was killed and no run has started since.")
            )
        elif run.status != "done":
            section.blocks.append(Note(f"Run `{run.run_id}` has status '{run.status}': its results may be incomplete."))
        if run.config:
            section.blocks.append(
                Details(f"Resolved suite configuration of run {run.run_id}",
                        [Code(json.dumps(run.config, sort_keys=True, indent=2), "json")])
            )
    if meta:
        section.blocks.append(key_value_table(sorted(meta.items()), caption="Store metadata"))
    frames = ctx.res.frame_counts()
    if frames:
        section.blocks.append(
            Table(["dataset", "split", "frames"], [[_c(d), _c(s), _c(str(n))] for (d, s), n in frames.items()],
                  "Frames", "frames")
        )
    lidar = _lidar_facts(ctx)
    if lidar is not None:
        section.blocks.append(lidar)
    timings = ctx.res.stage_timings()
    stage_rank = {s: i for i, s in enumerate(STAGES)}
    if timings:
        rows = [
            [_c(r), _c(s), _c(str(n)), Cell(f"{w:.1f}", w),
             Cell("–") if t is None else Cell(f"{t:.1f}", t),
             Cell("–") if cpu is None else Cell(f"{cpu:.1f}", cpu), _c(f"{n / w:.2f}" if w > 0 else "–")]
            for r, s, n, w, t, cpu in sorted(timings, key=lambda t: (t[0], stage_rank.get(t[1], 99), t[1]))
        ]
        section.blocks.append(
            Table(["run", "stage", "tasks", "wall time (s)", "summed task time (s)", "CPU time (s)", "tasks/s"], rows,
                  "Wall time per stage (wall: first task start to last task end)", "stage-timings")
        )
    untimed = [r.run_id for r in runs if r.run_id not in {t[0] for t in timings}]
    task_times = [t for t in ctx.res.task_times() if t[0] in untimed]
    if task_times:
        # A run closes (and records stage wall times) after its report stage: show task times.
        rows = [
            [_c(r), _c(s), _c(str(n)), Cell(f"{t:.1f}", t)]
            for r, s, n, t in sorted(task_times, key=lambda t: (t[0], stage_rank.get(t[1], 99), t[1]))
        ]
        section.blocks.append(
            Table(["run", "stage", "tasks", "summed task time (s)"], rows,
                  "Task time per stage (from the tasks table; stage wall times are recorded when "
                  "the run closes)", "task-times")
        )
    elif not timings:
        section.blocks.append(Note("No stage timings recorded."))
    counts = ctx.res.task_counts()
    if counts:
        stages = sorted({s for s, _ in counts}, key=lambda s: (stage_rank.get(s, 99), s))
        rows = [[_c(s), _c(str(counts.get((s, "done"), 0))), _c(str(counts.get((s, "failed"), 0)))] for s in stages]
        section.blocks.append(Table(["stage", "done", "failed"], rows, "Tasks", "task-counts"))
    failed = ctx.res.failed_tasks()
    if failed:
        section.blocks.append(Note(f"{len(failed)} task(s) failed; their frames or methods are missing from the tables above."))
        rows = [[_c(s), _c(lab), _c(_error_line(e))] for s, lab, e in failed[:_MAX_LISTED]]
        caption = "Failed tasks" + (f" (first {_MAX_LISTED} of {len(failed)})" if len(failed) > _MAX_LISTED else "")
        section.blocks.append(Table(["stage", "task", "error (last line)"], rows, caption, "failed-tasks"))
    return section


# -- comparison of two runs -----------------------------------------------------------------------
def _comparison_section(ctx: _Ctx, other: Results, other_name: str) -> Section:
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
            Table(["", "this run", "other run"], [[Cell(k), Cell(x), Cell(y)] for k, x, y in facts],
                  "Run facts that differ (suite always shown)", "comparison-facts")
        )
    for subject, what in (("pseudo_label", "Pseudo-labels"), ("student", "Students")):
        sa = headline_setting(ctx.res.settings(subject=subject, dataset="synthetic"))
        sb = headline_setting(other.settings(subject=subject, dataset="synthetic"))
        if sa is None and sb is None:
            continue
        setting = sa or sb
        assert setting is not None
        if sa is not None and sb is not None and sa != sb:
            section.blocks.append(Note(f"{what}: the headline settings differ ({_setting_label(sa)} vs "
                                       f"{_setting_label(sb)}); comparing at this run's."))
        sums = []
        for res in (ctx.res, other):
            series = res.metric_series(
                subject=subject, dataset="synthetic", metrics=ctx.metrics, setting=setting, gt="exact"
            )
            sums.append(summarize_series(series, row_of=lambda k: (k.method, k.space)))
        rows = _rows_of([SeriesKey(r[0], r[1], "", 0.0, "", "", "") for s in sums for r in s])
        only_a = [r for r in rows if r in sums[0] and r not in sums[1]]
        only_b = [r for r in rows if r in sums[1] and r not in sums[0]]
        section.blocks.append(
            comparison_table(sums[0], sums[1], rows=rows, row_header=("method" if subject == "pseudo_label" else "label source", "space"),
                             metrics=ctx.metrics,
                             caption=f"{what} against exact depth, {_setting_label(setting)}: this run vs {other_name}",
                             anchor=_anchor("comparison", subject))
        )
        for label, only in (("this run", only_a), (other_name, only_b)):
            if only:
                section.blocks.append(Note(f"{what} only in {label}: " + ", ".join(_row_name(r) for r in only) + "."))
    if len(section.blocks) == 0:
        section.blocks.append(Note("Neither store has metrics to compare."))
    return section


# -- assembly -------------------------------------------------------------------------------------
def _check_metrics(metrics: Sequence[str] | None) -> tuple[str, ...]:
    if metrics is None:
        return DEFAULT_METRICS
    if isinstance(metrics, str):
        metrics = [m.strip() for m in metrics.split(",") if m.strip()]
    if not metrics:
        raise RsdInputError("metrics: expected at least one metric name, got none")
    for m in metrics:
        check_choice(m, KNOWN_METRICS, name="metrics")
    return tuple(dict.fromkeys(metrics))


def _intro(ctx: _Ctx, source: Path) -> list[Block]:
    runs = ctx.res.runs()
    suites = sorted({r.suite for r in runs})
    frames = ctx.res.frame_counts()
    n = sum(frames.values())
    by_ds: Counter[str] = Counter()
    for (d, _), k in frames.items():
        by_ds[d] += k
    blocks: list[Block] = [
        Paragraph(
            f"Results store `{source.parent.name}/{source.name}`; suite {', '.join(f'**{s}**' for s in suites) or 'unknown'}; "
            f"{len(runs)} run(s); {n} frame(s)"
            + (" (" + ", ".join(f"{k} {d}" for d, k in sorted(by_ds.items())) + ")" if by_ds else "")
            + f". Intervals: percentile bootstrap over frames, {BOOTSTRAP_RESAMPLES} resamples, "
            f"{100 * CONFIDENCE:g} %, seeded. Every number is read from the store; none is recomputed."
        )
    ]
    failed_tasks = len(ctx.res.failed_tasks())
    failed_cal = sum(n for (_, status), n in ctx.res.calibration_summary().items() if status == "failed")
    failed_students = sum(1 for s in ctx.res.students() if s.status == "failed")
    problems = []
    if failed_tasks:
        problems.append(f"{failed_tasks} failed task(s) (see Run facts)")
    if failed_cal:
        problems.append(f"{failed_cal} failed calibration(s) (see Outlier stress)")
    if failed_students:
        problems.append(f"{failed_students} failed student(s) (see Student quality)")
    unfinished = [r.run_id for r in runs if r.status not in ("done", "running")]
    if unfinished:
        problems.append(f"run(s) that did not finish ({', '.join(unfinished)})")
    if problems:
        blocks.append(Note("This run is incomplete: " + "; ".join(problems) + "."))
    return blocks


def assemble_report(
    res: Results, *, metrics: Sequence[str] | None = None, against: Results | None = None, against_name: str = "other run"
) -> Report:
    """The report of one store as a :class:`~rsd.report.document.Report` (no files written)."""
    ctx = _Ctx(res, _check_metrics(metrics))
    suites = sorted({r.suite for r in res.runs()})
    title = f"rsd report: {', '.join(suites) if suites else res.root.name}"
    sections = [_verdict_section(ctx)]
    pl, setting = _pseudo_label_section(ctx, dataset="synthetic", anchor="pseudo-labels", title="Pseudo-label quality")
    sections.append(pl)
    sections.append(_student_section(ctx, dataset="synthetic", anchor="students", title="Student quality"))
    sections.append(_paper_section(ctx))
    sections.append(_stress_section(ctx, dataset="synthetic"))
    sections.append(_panel_section(ctx, dataset="synthetic", setting=setting))
    sections.append(_breakdown_section(ctx, dataset="synthetic", setting=setting))
    sections.append(_kitti_section(ctx))
    sections.append(_run_facts_section(ctx))
    if against is not None:
        sections.append(_comparison_section(ctx, against, against_name))
    return Report(title, _intro(ctx, res.path), sections)


def _write(path: Path, data: bytes) -> None:
    from rsd.io import write_bytes_atomic

    write_bytes_atomic(path, data)


#: The figure files a report wrote into ``OUT/figures/`` (a JSON list of names): a later report
#: into the same folder removes only the ones listed here that it no longer produces.
FIGURE_MANIFEST = ".rsd-figures.json"


def _written_before(fig_dir: Path) -> set[str]:
    """Names listed in ``fig_dir``'s manifest (plain file names only; anything else is ignored)."""
    path = fig_dir / FIGURE_MANIFEST
    try:
        names = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return set()
    if not isinstance(names, list):
        return set()
    return {n for n in names if isinstance(n, str) and n == Path(n).name and not n.startswith(".")}


def build_report(
    results_dir: str | Path,
    out_dir: str | Path,
    *,
    against: str | Path | None = None,
    metrics: Sequence[str] | None = None,
) -> Path:
    """Build the comparison report of a results directory.

    Parameters
    ----------
    results_dir : str or Path
        A results directory (holding ``results.sqlite``) or the store file itself.
    out_dir : str or Path
        Output folder; created if needed. Receives ``report.md``, ``report.html`` and
        ``figures/*.png|svg``; figure files an earlier report wrote there (its manifest,
        :data:`FIGURE_MANIFEST`) that this report no longer produces are removed, nothing else.
    against : str or Path, optional
        Another results directory to compare with (adds a "Comparison" section).
    metrics : sequence of str, optional
        Metric columns, from ``d1 d2 d3 abs_rel sq_rel rmse rmse_log log10 silog``; default
        ``d1 d2 d3 abs_rel rmse rmse_log`` (the paper's).

    Returns
    -------
    Path
        The output folder.
    """
    out = Path(out_dir)
    with open_results(results_dir) as res:
        if against is not None:
            with open_results(against) as other:
                report = assemble_report(res, metrics=metrics, against=other, against_name=f"`{Path(against).name}`")
        else:
            report = assemble_report(res, metrics=metrics)
    fig_dir = out / "figures"
    before = _written_before(fig_dir)
    written: set[str] = set()
    try:
        for f in report.figures():
            _write(fig_dir / f"{f.name}.png", f.png)
            written.add(f"{f.name}.png")
            if f.svg is not None:
                _write(fig_dir / f"{f.name}.svg", f.svg)
                written.add(f"{f.name}.svg")
    except BaseException:  # the manifest still lists every figure file a report wrote here
        with contextlib.suppress(OSError):
            _write(fig_dir / FIGURE_MANIFEST, json_text(sorted(written | before)).encode("utf-8"))
        raise
    for name in sorted(before - written):  # only files an earlier report wrote
        (fig_dir / name).unlink(missing_ok=True)
    _write(fig_dir / FIGURE_MANIFEST, json_text(sorted(written)).encode("utf-8"))
    _write(out / "report.md", render_markdown(report).encode("utf-8"))
    _write(out / "report.html", render_html(report).encode("utf-8"))
    return out

