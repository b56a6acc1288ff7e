"""The paper's published rows beside ours, and the verdict-first "Reproducing the paper" section."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable

from rsd.report._format import (
    gt_label,
    space_order,
)
from rsd.report.document import (
    Block,
    Cell,
    Note,
    Paragraph,
    Section,
    Table,
)
from rsd.report.paper import (
    PAPER_METHODS,
    PAPER_PSEUDO_LABELS,
    PAPER_SPACE,
    PAPER_STUDENTS,
    PAPER_TITLE,
)
from rsd.report.sections._common import _anchor, _c, _Ctx, _setting_label, headline_setting
from rsd.report.stats import Summary
from rsd.report.tables import (
    RowKey,
    paper_table,
    summarize_series,
)
from rsd.report.verdict import (
    findings,
    paper_verdict,
    verdict_spaces,
)
from rsd.results.reader import SeriesKey, Setting


# -- paper reference ------------------------------------------------------------------------------
def _paper_gt(gts: Iterable[str]) -> str | None:
    available = set(gts)
    for gt in ("lidar_annotated", "lidar_raw", "exact"):
        if gt in available:
            return gt
    return None


def _ours_for_paper(
    ctx: _Ctx, subject: str, dataset: str
) -> tuple[dict[str, dict[str, Summary | None]], str | None, Setting | None]:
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
    # Beside the paper's rows: its five methods (and the student on exact labels), nothing else.
    keep = {*PAPER_METHODS, "exact"}
    return {r[0]: v for r, v in sums.items() if r[0] in keep}, gt, setting


def paper_blocks(ctx: _Ctx, *, dataset: str, ours_label: str, anchor: str) -> list[Block]:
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
                paper,
                ours,
                metrics=cols,
                ours_label=ours_label,
                paper_label=PAPER_TITLE,
                caption=f"{what}: the paper's {n} beside ours ({where})",
                anchor=_anchor(anchor, subject),
            )
        )
    return blocks


def verdict_section(ctx: _Ctx) -> Section:
    """The first screen: three findings, then the paper's claims as pass/fail rows per fit space,
    each with its paired interval, then links to the details."""
    section = Section("Reproducing the paper", "reproducing-the-paper")
    spaces = verdict_spaces(ctx.res)
    if not spaces:
        section.blocks.append(
            Note("No pseudo-label rows of the paper's methods without outliers: nothing to judge.")
        )
        return section
    region = ctx.res.headline_fit_region
    verdicts = {sp: paper_verdict(ctx.res, space=sp) for sp in spaces}
    headline = PAPER_SPACE if PAPER_SPACE in spaces else spaces[0]
    section.blocks.append(
        Paragraph(
            "**Findings** (paired 95 % bootstrap intervals of per-frame AbsRel against exact depth, "
            f"no outliers, fit region `{region}`; negative is better): "
            + " ".join(
                f"({i}) {s}" for i, s in enumerate(findings(verdicts[headline], space=headline), 1)
            )
        )
    )
    first = verdicts[spaces[0]]
    header = ["claim", "paper", "passes when", *(f"ours, {sp}-space fits" for sp in spaces)]
    rows: list[list[Cell]] = []
    for i, result in enumerate(first):
        cells = [_c(result.claim.text), _c(result.claim.paper), _c(result.claim.rule)]
        for sp in spaces:
            r = verdicts[sp][i]
            mark = {"pass": "PASS", "fail": "FAIL"}.get(r.verdict, r.verdict)
            value = r.diff.mean if r.diff is not None else None
            cells.append(Cell(mark, value, r.passed, "" if r.measured == "—" else r.measured))
        rows.append(cells)
    summary = []
    for sp in spaces:
        measured = [r for r in verdicts[sp] if r.verdict != "not measured"]
        passed = sum(r.passed for r in measured)
        summary.append(f"{sp}-space fits: {passed} of {len(measured)} measured claims pass")
    section.blocks.append(
        Table(header, rows, caption="Reproduction verdict: " + "; ".join(summary), anchor="verdict")
    )
    section.blocks.append(
        Paragraph(
            "Each claim of the paper (Tables 2–3) has an acceptance rule stated before measuring; a "
            'difference is mean [low, high] (n frames) of a paired bootstrap; "beats" needs the whole '
            'interval below 0, otherwise it is "not resolved". The student row compares the students '
            "of this run's `[student]` space. Details: [pseudo-label tables](#pseudo-labels), "
            "[students](#students), [outlier stress](#outlier-stress), [panels](#panels), "
            "[run facts](#run-facts)."
        )
    )
    return section


def paper_section(ctx: _Ctx) -> Section:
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
    section.blocks += paper_blocks(
        ctx, dataset="synthetic", ours_label="ours (synthetic)", anchor="paper"
    )
    return section
