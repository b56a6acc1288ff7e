"""Qualitative panels (the paper's Fig. 2): best, median and worst frames; the calibration scatter."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rsd.report._format import (
    fmt,
    method_order,
    metric_label,
    space_order,
)
from rsd.report.document import (
    Block,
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
    drawing,
    problem_notes,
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
                    f: v
                    for f, v in rows
                    if v is not None and (test is None or f in test or f in with_art)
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
                f"frames with images and the one nearest the median ({shown} of them have images; "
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
        section.blocks += ctx.figure_blocks(
            f"panel-{i}",
            lambda a=artifacts, t=title: panel_figure(  # type: ignore[misc]
                a, title=t, setting=setting, methods=PAPER_METHODS, space=space
            ),
            title,
            key=(title, setting, PAPER_METHODS, space, _file_key(artifacts)),
            svg=False,
            notes=lambda problems, f=frame_id: problem_notes(f, problems),  # type: ignore[misc]
        )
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


# -- calibration scatter --------------------------------------------------------------------------
_SCATTER_KEYS = (
    "metric",
    "relative",
    "support",
    "inlier",
    "scale",
    "shift",
    "true_scale",
    "true_shift",
    "space",
    "unit",
)


def _load_scatter(path: Path) -> dict[str, Any]:
    with np.load(path, allow_pickle=False) as z:
        missing = [k for k in _SCATTER_KEYS if k not in z.files]
        if missing:
            raise ValueError(f"no {', '.join(missing)}")
        return {k: z[k] for k in _SCATTER_KEYS}


def scatter_section(ctx: _Ctx, *, setting: Setting | None) -> Section:
    """One frame per recipe (the first preview frame with ``scatter:<method>:<space>`` artifacts,
    test frames first): the metric vs the relative teacher in each fit space, with the support,
    the inliers, the fitted and the true line (:func:`rsd.report.figures.scatter_figure`)."""
    section = Section("Calibration scatter", "scatter")
    setting = setting or CLEAN
    test = _test_frames(ctx)
    frames = sorted(
        ctx.res.frames_with_artifacts(), key=lambda f: (test is not None and f not in test, f)
    )
    per_recipe: dict[str, tuple[str, str, list[tuple[str, Path]]]] = {}
    for frame_id in frames:
        recipe = frame_id.split("/", 1)[0]
        if recipe in per_recipe:
            continue
        arts = ctx.res.artifacts(frame_id)
        parsed = {
            tuple(k[0].split(":")[1:])
            for k in arts
            if k[0].startswith("scatter:") and k[0].count(":") == 2
        }
        if not parsed:
            continue
        method = method_order(m for m, _ in parsed)[0]
        paths = []
        for sp in space_order(s for m, s in parsed if m == method):
            kind = f"scatter:{method}:{sp}"
            key = next((k for k in ((kind, *setting), (kind, "none", 0.0)) if k in arts), None)
            if key is not None:
                paths.append((sp, arts[key]))
        if paths:
            per_recipe[recipe] = (frame_id, method, paths)
    if not per_recipe:
        section.blocks.append(
            Note(
                "The store records no calibration-scatter artifacts (`scatter:<method>:<space>`), so there is no scatter."
            )
        )
        return section
    rows: list[tuple[str, list[dict[str, Any]]]] = []
    problems: list[str] = []
    for frame_id, method, paths in per_recipe.values():
        samples = []
        for sp, path in paths:
            try:
                samples.append(_load_scatter(path))
            except (OSError, ValueError) as exc:
                problems.append(f"`{frame_id}` {method} ({sp}): unreadable ({path.name}: {exc})")
        if samples:
            rows.append((f"{frame_id}, {method}", samples))
    blocks: list[Block] = []
    if rows:
        methods = sorted({m for _, m, _ in per_recipe.values()})
        caption = (
            f"Calibration scatter of {', '.join(methods)}, one frame per recipe, "
            f"{_setting_label(setting)}: the metric teacher in the fit space (depth in m, inverse "
            "depth in 1/m) against the relative teacher (no unit) for a sample of at most 5,000 "
            "pixels; grey pixels are outside the fit's support, orange support pixels are "
            "outliers and blue ones inliers of the final fit (residual within the threshold); "
            "the solid line is the fitted s·rel + t (the calibrations row), the dashed one the "
            "relative teacher's true map (only in the space where it is affine)."
        )
        files = [(k, p) for *_, paths in per_recipe.values() for k, p in paths]
        keyed = {(str(p), sp, 0.0): p for sp, p in files}
        blocks += ctx.figure_blocks(
            "scatter",
            lambda: (drawing().scatter_figure(rows), None),
            caption,
            key=(caption, [t for t, _ in rows], _file_key(keyed)),
        )
    if problems:
        blocks.append(Note("; ".join(problems) + "."))
    section.blocks += blocks
    return section
