"""``build_report``: read a results store and write ``report.md`` + ``details.md``, ``report.html``,
``report.tex`` (on request), ``figures/`` and ``tables/`` (CSV + LaTeX of every table).

The builder only reads the store (:mod:`rsd.results.reader`); every number in the report is a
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
from rsd.report.export import render_latex, table_csv, table_latex, tables_of
from rsd.report.html import render_html
from rsd.report.markdown import DETAILS_FILE, render_details_markdown, render_markdown
from rsd.report.sections._common import HEADLINE_METRIC, _Ctx, read_once
from rsd.report.sections.breakdown import breakdown_section
from rsd.report.sections.comparison import comparison_section
from rsd.report.sections.kitti import kitti_section
from rsd.report.sections.panels import panel_section, scatter_section
from rsd.report.sections.paper import paper_section, verdict_section
from rsd.report.sections.quality import pseudo_label_section
from rsd.report.sections.run_facts import run_facts_section
from rsd.report.sections.stress import stress_section
from rsd.report.sections.students import student_section
from rsd.report.stats import BOOTSTRAP_RESAMPLES, CONFIDENCE, cached_summaries
from rsd.results.names import CURVE_METRIC
from rsd.results.reader import Results, open_results

__all__ = [
    "CACHE_DIR",
    "DEFAULT_FORMATS",
    "FIGURE_MANIFEST",
    "REPORT_FORMATS",
    "TABLE_MANIFEST",
    "assemble_report",
    "build_report",
]


#: The metrics a report reads besides its columns: the paper's table's (its columns by default),
#: the headline's and the distance curve's. The store is opened for these and the columns only:
#: its other metrics' rows (``standard``: 1.75M of 5M) are never loaded.
_READ_METRICS = frozenset(DEFAULT_METRICS) | {HEADLINE_METRIC, CURVE_METRIC}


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
            + (
                " (" + ", ".join(f"{k} {d}" for d, k in sorted(by_ds.items())) + ")"
                if by_ds
                else ""
            )
            + f". Intervals: percentile bootstrap over frames, {BOOTSTRAP_RESAMPLES} resamples, "
            f"{100 * CONFIDENCE:g} %, seeded. Every number is read from the store; none is recomputed."
        )
    ]
    failed_tasks = len(ctx.res.failed_tasks())
    failed_cal = sum(
        n for (_, status), n in ctx.res.calibration_summary().items() if status == "failed"
    )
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
    res: Results,
    *,
    metrics: Sequence[str] | None = None,
    against: Results | None = None,
    against_name: str = "other run",
) -> Report:
    """The report of one store as a :class:`~rsd.report.document.Report` (no files written)."""
    return _assemble(
        _Ctx(read_once(res), _check_metrics(metrics)), against=against, against_name=against_name
    )


def _assemble(ctx: _Ctx, *, against: Results | None, against_name: str) -> Report:
    """The report, its figures drawn (plots in child processes while the tables are built,
    :mod:`rsd.report.drawer`)."""
    try:
        return ctx.finish(_sections(ctx, against=against, against_name=against_name))
    finally:
        ctx.close()


def _sections(ctx: _Ctx, *, against: Results | None, against_name: str) -> Report:
    res = ctx.res
    suites = sorted({r.suite for r in res.runs()})
    title = f"rsd report: {', '.join(suites) if suites else res.root.name}"
    intro = _intro(ctx, res.path)
    verdict = verdict_section(ctx)
    verdict.blocks += intro[:1]  # the store and interval facts close the first screen
    sections = [verdict]
    pl, setting = pseudo_label_section(
        ctx, dataset="synthetic", anchor="pseudo-labels", title="Pseudo-label quality"
    )
    sections.append(pl)
    sections.append(
        student_section(ctx, dataset="synthetic", anchor="students", title="Student quality")
    )
    sections.append(paper_section(ctx))
    sections.append(stress_section(ctx, dataset="synthetic"))
    sections.append(panel_section(ctx, dataset="synthetic", setting=setting))
    sections.append(scatter_section(ctx, setting=setting))
    sections.append(breakdown_section(ctx, dataset="synthetic", setting=setting))
    sections.append(kitti_section(ctx))
    sections.append(run_facts_section(ctx))
    if against is not None:
        sections.append(comparison_section(ctx, against, against_name))
    return Report(title, intro[1:], sections)


def _write(path: Path, data: bytes) -> None:
    from rsd.io import write_bytes_atomic

    write_bytes_atomic(path, data)


#: The figure files a report wrote into ``OUT/figures/`` (a JSON list of names): a later report
#: into the same folder removes only the ones listed here that it no longer produces.
FIGURE_MANIFEST = ".rsd-figures.json"
#: The same list for the table exports in ``OUT/tables/``.
TABLE_MANIFEST = ".rsd-tables.json"
#: Figures drawn before (by content hash) and bootstrap intervals, reused by a rebuild.
CACHE_DIR = ".rsd-cache"
REPORT_FORMATS = ("md", "html", "latex")
"""``md``: ``report.md`` + ``details.md``; ``html``: ``report.html``; ``latex``: ``report.tex``."""
DEFAULT_FORMATS = ("md", "html")


def _written_before(folder: Path, manifest: str) -> set[str]:
    """Names listed in ``folder``'s manifest (plain file names only; anything else is ignored)."""
    path = folder / manifest
    try:
        names = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return set()
    if not isinstance(names, list):
        return set()
    return {n for n in names if isinstance(n, str) and n == Path(n).name and not n.startswith(".")}


def _replace_files(folder: Path, manifest: str, files: dict[str, bytes]) -> None:
    """Write ``files`` into ``folder`` and remove the files an earlier report listed in its
    ``manifest`` that this one no longer writes (never anything else)."""
    before = _written_before(folder, manifest)
    written: set[str] = set()
    try:
        for name, data in files.items():
            path = folder / name
            try:  # unchanged files are left alone (a warm rebuild writes little)
                same = path.stat().st_size == len(data) and path.read_bytes() == data
            except OSError:
                same = False
            if not same:
                _write(path, data)
            written.add(name)
    except BaseException:  # the manifest still lists every file a report wrote here
        with contextlib.suppress(OSError):
            _write(folder / manifest, json_text(sorted(written | before)).encode("utf-8"))
        raise
    for name in sorted(before - written):  # only files an earlier report wrote
        (folder / name).unlink(missing_ok=True)
    _write(folder / manifest, json_text(sorted(written)).encode("utf-8"))


def _check_formats(formats: str | Sequence[str]) -> tuple[str, ...]:
    if isinstance(formats, str):
        formats = [f.strip() for f in formats.split(",") if f.strip()]
    if not formats:
        raise RsdInputError(
            f"formats: expected one or more of {', '.join(REPORT_FORMATS)}, got none"
        )
    for f in formats:
        check_choice(f, REPORT_FORMATS, name="formats")
    return tuple(dict.fromkeys(formats))


def _prune_cache(folder: Path, used: set[str]) -> None:
    """Drop cached figures this build did not use (the cache holds one report's figures)."""
    with contextlib.suppress(OSError):
        for path in folder.iterdir():
            if path.is_file() and path.stem not in used:
                path.unlink(missing_ok=True)


def build_report(
    results_dir: str | Path,
    out_dir: str | Path,
    *,
    against: str | Path | None = None,
    metrics: Sequence[str] | None = None,
    formats: str | Sequence[str] = DEFAULT_FORMATS,
) -> Path:
    """Build the comparison report of a results directory.

    Parameters
    ----------
    results_dir : str or Path
        A results directory (holding ``results.sqlite``) or the store file itself.
    out_dir : str or Path
        Output folder; created if needed. Receives the documents of ``formats``,
        ``figures/*.png|jpg|svg`` and ``tables/<anchor>.csv|tex`` (every table as CSV and as a
        booktabs LaTeX fragment, :mod:`rsd.report.export`). Figure and table files an earlier
        report wrote there (their manifests, :data:`FIGURE_MANIFEST`, :data:`TABLE_MANIFEST`)
        that this report no longer produces are removed, nothing else. ``OUT/.rsd-cache/``
        keeps the drawn figures and bootstrap intervals by content hash, so rebuilding an
        unchanged store draws and resamples nothing.
    against : str or Path, optional
        Another results directory to compare with (adds a "Comparison" section).
    metrics : sequence of str, optional
        Metric columns, from ``d1 d2 d3 abs_rel sq_rel rmse rmse_log log10 silog``; default
        ``d1 d2 d3 abs_rel rmse rmse_log`` (the paper's).
    formats : str or sequence of str
        Documents to write, from :data:`REPORT_FORMATS` (a list or ``"md,html,latex"``);
        default ``md`` and ``html``.

    Returns
    -------
    Path
        The output folder.
    """
    wanted = _check_formats(formats)
    columns = _check_metrics(metrics)
    out = Path(out_dir)
    cache = out / CACHE_DIR
    with (
        cached_summaries(cache / "summaries.json"),
        open_results(results_dir, cache_dir=cache, metrics=_READ_METRICS.union(columns)) as res,
    ):
        ctx = _Ctx(read_once(res), columns, cache / "figures")
        if against is not None:
            with open_results(against) as other:
                report = _assemble(ctx, against=other, against_name=f"`{Path(against).name}`")
        else:
            report = _assemble(ctx, against=None, against_name="")
    _prune_cache(cache / "figures", ctx.used)
    figures: dict[str, bytes] = {}
    for f in report.figures():
        figures[f.file] = f.image
        if f.svg is not None:
            figures[f"{f.name}.svg"] = f.svg
    _replace_files(out / "figures", FIGURE_MANIFEST, figures)
    tables: dict[str, bytes] = {}
    for t in tables_of(report):
        if f"{t.anchor}.csv" not in tables:
            tables[f"{t.anchor}.csv"] = table_csv(t).encode("utf-8")
            tables[f"{t.anchor}.tex"] = table_latex(t).encode("utf-8")
    _replace_files(out / "tables", TABLE_MANIFEST, tables)
    if "md" in wanted:
        _write(out / "report.md", render_markdown(report).encode("utf-8"))
        _write(out / DETAILS_FILE, render_details_markdown(report).encode("utf-8"))
    if "html" in wanted:
        _write(out / "report.html", render_html(report).encode("utf-8"))
    if "latex" in wanted:
        _write(out / "report.tex", render_latex(report).encode("utf-8"))
    return out
