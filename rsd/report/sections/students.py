"""Student quality (the paper's Table 3), the paired student verdict and the Fig. 3-style student panel."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

from rsd.report.document import (
    Block,
    Note,
    Paragraph,
    Section,
    Table,
)
from rsd.report.panels import panel_figure
from rsd.report.sections._common import (
    HEADLINE_METRIC,
    _anchor,
    _c,
    _Ctx,
    _error_line,
    _file_key,
    headline_setting,
    problem_notes,
)
from rsd.report.sections.quality import _quality_blocks
from rsd.report.verdict import (
    frame_values,
    paired_by_frame,
    values_by_method,
)
from rsd.results.reader import SeriesKey, Setting


def training_precision(run_dir: Path | None) -> str:
    """The precision a student trained at, from its run folder's ``config.json``
    (:func:`rsd.student.config.read_run_config`: ``fp32`` for a run written before the setting
    existed; ``–`` when the file is not there or not readable)."""
    from rsd._validate import RsdInputError
    from rsd.student.config import read_run_config

    if run_dir is None:
        return "–"
    try:
        config = read_run_config(run_dir)
    except (RsdInputError, TypeError):
        return "–"
    return "–" if config is None else config.precision


def student_section(ctx: _Ctx, *, dataset: str, anchor: str, title: str) -> Section:
    section = Section(title, anchor)
    students = ctx.res.students(dataset=dataset)
    if students:
        rows = [
            [
                s.student_id,
                s.label_source,
                s.space,
                s.preset,
                training_precision(s.run_dir),
                s.status,
                "–" if s.n_train is None else str(s.n_train),
                "–" if s.n_params is None else str(s.n_params),
                "–" if s.train_s is None else f"{s.train_s:.1f}",
            ]
            for s in students
        ]
        section.blocks.append(
            Table(
                [
                    "student",
                    "label source",
                    "space",
                    "preset",
                    "precision",
                    "status",
                    "train frames",
                    "parameters",
                    "train time (s)",
                ],
                [[_c(x) for x in r] for r in rows],
                "Students trained",
                _anchor(anchor, "students"),
            )
        )
        failed = [s for s in students if s.status == "failed"]
        if failed:
            section.blocks.append(
                Note(
                    f"{len(failed)} student(s) failed to train: "
                    + "; ".join(f"`{s.student_id}`: {_error_line(s.error)}" for s in failed)
                )
            )
    settings = ctx.res.settings(subject="student", dataset=dataset)
    setting = headline_setting(settings)
    if setting is None:
        section.blocks.append(Note(f"No student metrics for {dataset} frames in the store."))
        return section
    series = ctx.res.metric_series(
        subject="student", dataset=dataset, metrics=ctx.metrics, setting=setting
    )
    presets = defaultdict(set)
    for s in students:
        presets[(s.label_source, s.space)].add(s.preset)
    section.blocks.append(
        Paragraph(
            "Students evaluated on the test frames, one row per label source and fit space, as in "
            "the paper's Table 3; the change is against the student trained on baseline labels."
            + (
                " Presets: "
                + ", ".join(
                    f"{k[0]} ({k[1]}): {', '.join(sorted(v))}" for k, v in sorted(presets.items())
                )
                + "."
                if presets
                else ""
            )
        )
    )
    blocks, _ = _quality_blocks(
        ctx,
        series,
        setting=setting,
        row_header=("label source", "space"),
        what="Students",
        anchor=f"{anchor}-table",
    )
    section.blocks += blocks
    section.blocks += _student_verdict(series)
    section.blocks += _student_panel(ctx, setting=setting)
    return section


def _student_panel(ctx: _Ctx, *, setting: Setting) -> list[Block]:
    """The paper's Fig. 3: one test frame's RGB and ground truths, then each student's prediction
    and its error map (artifact kinds ``student:<label source>:<space>``, written by the bench's
    student stage for the preview test frames); the first such frame by id."""
    frames = [
        f for f in ctx.res.frames_with_artifacts()
        if any(k[0].startswith("student:") for k in ctx.res.artifacts(f))
    ]  # fmt: skip
    if not frames:
        return [
            Note(
                "No student predictions among the artifacts (stores written before the student "
                "stage saved them), so there is no student panel."
            )
        ]
    frame_id = frames[0]
    artifacts = ctx.res.artifacts(frame_id)
    title = f"students on test frame {frame_id}"
    return ctx.figure_blocks(
        "student-panel",
        lambda: panel_figure(artifacts, title=title, setting=setting, label_kind="student"),
        f"Students (the paper's Fig. 3) on test frame `{frame_id}`: RGB, ground truths and teachers, "
        "then each student's prediction per label source with its error map against exact depth.",
        key=(title, setting, _file_key(artifacts)),
        svg=False,
        notes=lambda problems: problem_notes(frame_id, problems),
    )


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
            lines.append(
                f"{what}: **inconclusive** at {d.n} test frames (the interval contains 0)."
            )
    if not lines:
        return []
    return [
        Paragraph(
            "**Does the student track label quality?** Paired per-frame AbsRel against exact depth: "
            + " ".join(lines)
        )
    ]
