"""Qualitative panels (the paper's Fig. 2): best, median and worst frames."""

from __future__ import annotations

from rsd.report._format import (
    fmt,
    metric_label,
)
from rsd.report.document import (
    Note,
    Paragraph,
    Section,
)
from rsd.report.panels import choose_frames, panel_figure
from rsd.report.paper import PAPER_METHODS
from rsd.report.sections._common import (
    CLEAN,
    HEADLINE_METHOD,
    HEADLINE_METRIC,
    _Ctx,
    _file_key,
    _setting_label,
)
from rsd.report.tables import (
    RowKey,
    summarize_series,
)
from rsd.results.reader import Setting


# -- qualitative panels ---------------------------------------------------------------------------
def panel_section(ctx: _Ctx, *, dataset: str, setting: Setting | None) -> Section:
    section = Section("Qualitative panels", "panels")
    with_art = set(ctx.res.frames_with_artifacts())
    if not with_art:
        section.blocks.append(
            Note("The store records no artifacts (images), so there are no panels.")
        )
        return section
    setting = setting or CLEAN
    series = ctx.res.metric_series(
        subject="pseudo_label",
        dataset=dataset,
        metrics=[HEADLINE_METRIC],
        setting=setting,
        gt="exact",
    )
    means = summarize_series(series, row_of=lambda k: (k.method, k.space))
    method: RowKey | None = HEADLINE_METHOD if HEADLINE_METHOD in means else None
    if method is None:
        candidates = [
            (s.mean, r)
            for r, v in means.items()
            if r[0] != "baseline" and (s := v.get(HEADLINE_METRIC)) is not None
        ]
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
                f"the {len(values)} frames with images; {_setting_label(setting)}. The paper's five "
                f"methods in the headline method's fit space ({method[1]}); one colour scale for "
                "every metric depth map and one for every error map."
            )
        )
        chosen = [
            (p.frame_id, f"{p.role}: {p.frame_id} ({metric_label(HEADLINE_METRIC)} {fmt(p.value)})")
            for p in picks
        ]
    else:
        first = sorted(with_art)[0]
        section.blocks.append(
            Note(
                "No per-frame headline metric for the frames with images; showing the first such frame."
            )
        )
        chosen = [(first, first)]
    space = method[1] if method is not None and len(method) > 1 else None
    for i, (frame_id, title) in enumerate(chosen):
        artifacts = ctx.res.artifacts(frame_id)
        figure, problems = ctx.figure(
            f"panel-{i}",
            lambda a=artifacts, t=title: panel_figure(  # type: ignore[misc]
                a, title=t, setting=setting, methods=PAPER_METHODS, space=space
            ),
            title,
            key=(title, setting, PAPER_METHODS, space, _file_key(artifacts)),
            svg=False,
        )
        section.blocks.append(figure)
        if problems:
            section.blocks.append(Note(f"`{frame_id}`: " + "; ".join(problems) + "."))
    return section
