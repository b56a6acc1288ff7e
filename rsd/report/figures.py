"""Plots of the report (matplotlib, Agg), saved reproducibly as PNG and SVG bytes.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state). Their look
(one colour and marker per method, legends) and the saving are :mod:`rsd.report.styles`
(re-exported here): saving strips every date and software stamp and fixes the SVG id salt, so the
same data give the same bytes and a regenerated, committed report shows small diffs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure as MplFigure
from matplotlib.lines import Line2D

from rsd.report._format import metric_label, space_order
from rsd.report.stats import Summary
from rsd.report.stress import FitError, StressCurve
from rsd.report.styles import Style, method_styles, save_figure
from rsd.report.styles import legend_below as _legend_below
from rsd.report.styles import legend_entries as _legend_entries
from rsd.report.styles import plot_order as _plot_order

__all__ = [
    "Style",
    "calibration_error_figure",
    "distance_figure",
    "method_styles",
    "save_figure",
    "scatter_figure",
    "stress_figure",
]

_LINESTYLES = {"depth": "-", "disparity": "--"}


def stress_figure(curves: Sequence[StressCurve], *, metric: str) -> MplFigure:
    """``metric`` vs outlier rate: one panel per (fit space, outlier model), one line per method.

    The paper's five methods are bold lines with their 95 % interval band, the other estimators
    thin lines without; the oracle (a perfect fit) is dotted. A breakdown point is a black ring.
    """
    models = sorted({c.outlier_model for c in curves})
    spaces = space_order({c.space for c in curves})
    styles = method_styles([c.method for c in curves] + ["baseline"])
    order = _plot_order(styles)
    fig = MplFigure(figsize=(max(3.6 * len(models) + 0.8, 6.4), 2.9 * len(spaces) + 1.2))
    axes = fig.subplots(len(spaces), len(models), squeeze=False, sharex=True)
    for i, space in enumerate(spaces):
        for j, model in enumerate(models):
            ax = axes[i][j]
            chosen = [c for c in curves if c.space == space and c.outlier_model == model]
            base_drawn = False
            for c in sorted(chosen, key=lambda c: order.index(c.method)):
                st = styles[c.method]
                x = [100 * r for r in c.rates]
                y = [s.mean for s in c.summaries]
                ax.plot(
                    x,
                    y,
                    marker=st.marker,
                    ms=5 if st.emphasised else 3.5,
                    lw=st.width,
                    ls=st.line,
                    color=st.colour,
                    label=c.method,
                    alpha=1.0 if st.emphasised else 0.8,
                    zorder=3 if st.emphasised else 2,
                )
                if st.emphasised:
                    ax.fill_between(
                        x,
                        [s.low for s in c.summaries],
                        [s.high for s in c.summaries],
                        color=st.colour,
                        alpha=0.12,
                        lw=0,
                    )
                if c.breakdown is not None:
                    k = c.rates.index(c.breakdown)
                    ax.plot(
                        [x[k]],
                        [y[k]],
                        marker="o",
                        ms=11,
                        mfc="none",
                        mec="black",
                        mew=1.2,
                        zorder=4,
                    )
                if not base_drawn and all(b is not None for b in c.baseline):
                    b = styles["baseline"]
                    ax.plot(
                        x,
                        c.baseline,
                        ls=b.line,
                        marker=b.marker,
                        ms=4,
                        color=b.colour,
                        lw=1.4,
                        label="baseline",
                        zorder=3,
                    )
                    base_drawn = True
            ax.set_title(f"{model} outliers, {space} fit", fontsize=9)
            ax.grid(alpha=0.3)
            if i == len(spaces) - 1:
                ax.set_xlabel("outlier rate (% of pixels)")
            if j == 0:
                ax.set_ylabel(f"{metric_label(metric)} (no unit)")
    handles, labels = _legend_entries(axes)
    ring = Line2D([], [], marker="o", ms=9, mfc="none", mec="black", ls="none")
    _legend_below(fig, [*handles, ring], [*labels, "breakdown point"])
    return fig


_SHIFT_UNIT = {"depth": "m", "disparity": "1/m"}


def calibration_error_figure(errors: Sequence[FitError]) -> MplFigure:
    """Median fitted scale and shift error vs outlier rate, one column per outlier model.

    Row 1 is the scale error |s/s_true − 1| (no unit) of every fit; then one row of the shift
    error |t − t_true| per fit space, because the shift has the space's unit (m in depth,
    1/m in disparity): no axis mixes units. Line style marks the fit space in the scale row.
    """
    models = sorted({e.outlier_model for e in errors})
    # Only spaces with a true map to compare against (the teacher is affine in one of them).
    spaces = space_order(
        {e.space for e in errors if e.shift_error is not None or e.scale_error is not None}
    )
    styles = method_styles(e.method for e in errors)
    order = _plot_order(styles)
    rows: list[tuple[str, str | None, str]] = [
        ("scale_error", None, "median |s/s_true − 1| (no unit)")
    ]
    rows += [
        (
            "shift_error",
            sp,
            f"median |t − t_true| ({_SHIFT_UNIT.get(sp, 'unit of the ' + sp + ' space')}), {sp} fit",
        )
        for sp in spaces
        if any(e.space == sp and e.shift_error is not None for e in errors)
    ]
    fig = MplFigure(figsize=(max(3.6 * len(models) + 0.8, 6.4), 2.6 * len(rows) + 1.2))
    axes = fig.subplots(len(rows), len(models), squeeze=False, sharex=True)
    lines = sorted(
        {(e.method, e.space) for e in errors}, key=lambda ms: (order.index(ms[0]), ms[1])
    )
    for j, model in enumerate(models):
        for row, (attr, only, label) in enumerate(rows):
            ax = axes[row][j]
            for method, space in lines:
                if only is not None and space != only:
                    continue
                pts = sorted(
                    (e.outlier_rate, getattr(e, attr))
                    for e in errors
                    if e.method == method
                    and e.space == space
                    and e.outlier_model == model
                    and getattr(e, attr) is not None
                )
                if not pts:
                    continue
                st = styles[method]
                ls = st.line if only is not None else _LINESTYLES.get(space, ":")
                ax.plot(
                    [100 * r for r, _ in pts],
                    [v for _, v in pts],
                    marker=st.marker,
                    ms=4 if st.emphasised else 3,
                    lw=st.width,
                    color=st.colour,
                    ls=ls,
                    label=method,
                    alpha=1.0 if st.emphasised else 0.8,
                )
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"{model} outliers", fontsize=9)
            if row == len(rows) - 1:
                ax.set_xlabel("outlier rate (% of pixels)")
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
    handles, labels = _legend_entries(axes)
    space_keys = [Line2D([], [], color="0.3", ls=_LINESTYLES.get(sp, ":")) for sp in spaces]
    _legend_below(
        fig, [*handles, *space_keys], [*labels, *(f"{sp} fit (scale row)" for sp in spaces)]
    )
    return fig


def _with_gaps(
    pts: Sequence[tuple[float, float, Summary]],
) -> list[tuple[float, float, float, float]]:
    """``(x, mean, low, high)`` per distance region in order, x at the region's centre (an open
    last band at 1.25 × its low edge), with a NaN point where a region is missing between two
    others, so that a line and its band break there instead of bridging the gap."""
    out: list[tuple[float, float, float, float]] = []
    previous_hi = None
    for lo, hi, s in sorted(pts, key=lambda p: p[0]):
        if previous_hi is not None and lo > previous_hi:
            out.append((previous_hi, math.nan, math.nan, math.nan))
        x = (lo + hi) / 2 if math.isfinite(hi) else lo * 1.25
        out.append((x, s.mean, s.low, s.high))
        previous_hi = hi
    return out


def distance_figure(
    curves: Mapping[str, Sequence[tuple[float, float, Summary]]], *, metric: str, space: str
) -> MplFigure:
    """``metric`` per distance region of ground-truth depth, one line per method (the paper's
    five bold with their 95 % bootstrap band, other estimators thin, the colour and marker of
    :func:`method_styles`). ``curves`` maps a method to ``(low m, high m, summary)`` per region
    (the curve's bins or the stored bands); a point sits at the region's centre, and for a few
    wide bands grey lines mark their edges."""
    styles = method_styles(curves)
    fig = MplFigure(figsize=(6.4, 3.9))
    ax = fig.subplots()
    edges: set[float] = set()
    for method in _plot_order(curves):
        pts = _with_gaps(curves[method])
        st = styles[method]
        edges |= {e for lo, hi, _ in curves[method] for e in (lo, hi) if math.isfinite(e)}
        x = [p[0] for p in pts]
        ax.plot(
            x,
            [p[1] for p in pts],
            marker=st.marker,
            ms=(5 if st.emphasised else 3.5) if len(pts) <= 12 else (3.5 if st.emphasised else 2.5),
            lw=st.width,
            ls=st.line,
            color=st.colour,
            label=method,
            zorder=3 if st.emphasised else 2,
        )
        if st.emphasised:
            ax.fill_between(
                x, [p[2] for p in pts], [p[3] for p in pts], color=st.colour, alpha=0.12, lw=0
            )
    if len(edges) <= 12:  # bands: their edges; many narrow bins would only hatch the plot
        for e in sorted(edges):
            ax.axvline(e, color="0.85", lw=0.8, zorder=1)
    ax.set_xlabel("distance from camera [m]")
    ax.set_ylabel(metric_label(metric).rstrip(" ↑↓"))
    ax.set_title(f"{metric_label(metric)} by distance, {space}-space fits", fontsize=9)
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3, axis="y")
    handles, labels = _legend_entries(np.array([ax]))
    _legend_below(fig, handles, labels)
    return fig


_TARGET_LABEL = {
    "depth": "metric teacher depth (m)",
    "disparity": "metric teacher inverse depth (1/m)",
}


def scatter_figure(rows: Sequence[tuple[str, Sequence[Mapping[str, Any]]]]) -> MplFigure:
    """The calibration scatter: the metric teacher vs the relative teacher in the fit space.

    ``rows`` is ``[(row title, [sample, ...]), ...]``, one row per frame and one panel per
    sample, each a ``scatter:<method>:<space>`` artifact's arrays
    (:func:`rsd.bench.stages.scatter_sample`). A panel shows the sampled pixels outside the
    support (grey), the support's outliers (orange) and inliers (blue), the fitted line
    ``s·rel + t`` (solid) and the relative teacher's true map (dashed, where it is affine in
    that space). The y axis has the space's unit (m or 1/m), the x axis none.
    """
    ncols = max((len(samples) for _, samples in rows), default=1)
    fig = MplFigure(figsize=(3.1 * ncols + 0.6, 2.5 * len(rows) + 0.9))
    axes = fig.subplots(len(rows), ncols, squeeze=False)
    for i, (title, samples) in enumerate(rows):
        for j in range(ncols):
            ax = axes[i][j]
            if j >= len(samples):
                ax.set_axis_off()
                continue
            sm = samples[j]
            rel, y = np.asarray(sm["relative"], float), np.asarray(sm["metric"], float)
            support, inlier = np.asarray(sm["support"], bool), np.asarray(sm["inlier"], bool)
            groups = (
                (~support, "0.75", "not in the support"),
                (support & ~inlier, "#E69F00", "support: outlier"),
                (inlier, "#0072B2", "support: inlier"),
            )
            for mask, colour, label in groups:
                ax.scatter(rel[mask], y[mask], s=3, c=colour, lw=0, label=label, rasterized=True)
            if rel.size:
                xs = np.array([float(rel.min()), float(rel.max())])
                for s_key, t_key, colour, ls, label in (
                    ("scale", "shift", "#D55E00", "-", "fitted s·rel + t"),
                    ("true_scale", "true_shift", "#000000", "--", "true map"),
                ):
                    sc, sh = float(sm[s_key]), float(sm[t_key])
                    if math.isfinite(sc) and math.isfinite(sh):
                        ax.plot(xs, sc * xs + sh, color=colour, ls=ls, lw=1.4, label=label)
                lo, hi = np.percentile(y, [0.5, 99.5])
                pad = 0.05 * (hi - lo) if hi > lo else 1.0
                ax.set_ylim(lo - pad, hi + pad)
            space = str(sm["space"])
            ax.set_xlabel("relative teacher (no unit)", fontsize=8)
            ax.set_ylabel(_TARGET_LABEL.get(space, f"metric teacher ({sm['unit']})"), fontsize=8)
            ax.set_title(f"{title}, {space} fit", fontsize=8)
            ax.grid(alpha=0.3)
    handles: dict[str, Any] = {}
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in handles and not isinstance(h, Line2D):  # a point group: a legible marker
                h = Line2D([], [], ls="", marker="o", ms=5, color=h.get_facecolor()[0])
            handles.setdefault(lab, h)
    _legend_below(fig, list(handles.values()), list(handles))
    return fig
