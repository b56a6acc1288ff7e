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
    test = _test_frames(ctx)
    if method is not None:
        for k, rows in series.items():
            if (k.method, k.space) == method:
                values = {
                    f: v for f, v in rows if v is not None and (test is None or f in test or f in with_art)
                }
    picks = choose_frames(values, metric=HEADLINE_METRIC, available=with_art)
    if picks:
        assert method is not None
        drives = {f.rsplit("/", 1)[0] for f in values}
        shown = sum(f in with_art for f in values)
        section.blocks.append(
            Paragraph(
                f"Frames chosen by the headline method **{method[0]} ({method[1]})**'s per-frame "
                f"{metric_label(HEADLINE_METRIC)} against exact depth, ranked over all "
                f"{len(values)} test frames of {len(drives)} drive(s): the best- and worst-ranked "
                f"frames with images and the one nearest the median ({shown} frames have images; "
                f"rank 1 is the best); {_setting_label(setting)}. The paper's five "
                f"methods in the headline method's fit space ({method[1]}); one colour scale for "
                "every metric depth map and one for every error map."
            )
        )
        chosen = [
            (
                p.frame_id,
                f"{p.role}: {p.frame_id} ({metric_label(HEADLINE_METRIC)} {fmt(p.value)}, "
                f"rank {p.rank} of {p.of})",
            )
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


def _test_frames(ctx: _Ctx) -> set[str] | None:
    """Frame ids of the store's test split (``None`` when the store has no ``frames`` table)."""
    if not ctx.res.has("frames"):
        return None
    cols, rows = ctx.res.table("frames")
    if "split" not in cols:
        return None
    fid, split = cols.index("frame_id"), cols.index("split")
    return {r[fid] for r in rows if r[split] == "test"}
