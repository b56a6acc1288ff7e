"""``build_report``: read a results store and write ``report.md``, ``report.html`` and ``figures/``.

The builder only reads the store (:mod:`rsd.report.results`); every number in the report is a
stored per-frame value or a mean / bootstrap interval of such values (:mod:`rsd.report.stats`).
Sections that have nothing to show say so, with the reason, instead of failing.
"""

from __future__ import annotations

import contextlib
import json
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from rsd._validate import RsdInputError, check_choice
from rsd.io import json_text
from rsd.report._format import (
    DEFAULT_METRICS,
    KNOWN_METRICS,
)
from rsd.report.document import (
    Block,
    Note,
    Paragraph,
    Report,
)
from rsd.report.html import render_html
from rsd.report.markdown import render_markdown
from rsd.report.results import Results, open_results
from rsd.report.sections._common import _Ctx
from rsd.report.sections.breakdown import breakdown_section
from rsd.report.sections.comparison import comparison_section
from rsd.report.sections.kitti import kitti_section
from rsd.report.sections.panels import panel_section
from rsd.report.sections.paper import paper_section, verdict_section
from rsd.report.sections.quality import pseudo_label_section, student_section
from rsd.report.sections.run_facts import run_facts_section
from rsd.report.sections.stress import stress_section
from rsd.report.stats import BOOTSTRAP_RESAMPLES, CONFIDENCE

__all__ = ["FIGURE_MANIFEST", "assemble_report", "build_report"]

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
    sections = [verdict_section(ctx)]
    pl, setting = pseudo_label_section(ctx, dataset="synthetic", anchor="pseudo-labels", title="Pseudo-label quality")
    sections.append(pl)
    sections.append(student_section(ctx, dataset="synthetic", anchor="students", title="Student quality"))
    sections.append(paper_section(ctx))
    sections.append(stress_section(ctx, dataset="synthetic"))
    sections.append(panel_section(ctx, dataset="synthetic", setting=setting))
    sections.append(breakdown_section(ctx, dataset="synthetic", setting=setting))
    sections.append(kitti_section(ctx))
    sections.append(run_facts_section(ctx))
    if against is not None:
        sections.append(comparison_section(ctx, against, against_name))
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

