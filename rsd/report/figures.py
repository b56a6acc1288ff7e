"""Plots of the report (matplotlib, Agg), saved reproducibly as PNG and SVG bytes.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state). Saving strips
every date and software stamp and fixes the SVG id salt, so the same data give the same bytes
and a regenerated, committed report shows small diffs.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import Any

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure as MplFigure
from matplotlib.lines import Line2D

from rsd.report._format import method_order, metric_label, space_order
from rsd.report.stress import FitError, StressCurve

__all__ = ["calibration_error_figure", "method_colours", "save_figure", "stress_figure"]

_SALT = "rsd-report"
_LINESTYLES = {"depth": "-", "disparity": "--"}


def save_figure(
    fig: MplFigure, *, dpi: int = 110, svg: bool = True, jpeg: bool = False
) -> tuple[bytes, bytes | None]:
    """Raster and (unless ``svg=False``) SVG bytes of ``fig``, without timestamps or version stamps.

    The raster is PNG, or with ``jpeg=True`` a JPEG (quality 82, for image panels: a tenth of
    the PNG's size at the same display size).
    """
    FigureCanvasAgg(fig)
    with matplotlib.rc_context({"svg.hashsalt": _SALT, "svg.fonttype": "path"}):
        png = io.BytesIO()
        if jpeg:
            fig.savefig(png, format="jpg", dpi=dpi, pil_kwargs={"quality": 82, "optimize": True})
        else:
            fig.savefig(png, format="png", dpi=dpi, metadata={"Software": None})
        if not svg:
            return png.getvalue(), None
        out = io.BytesIO()
        fig.savefig(out, format="svg", metadata={"Date": None, "Creator": None})
    return png.getvalue(), out.getvalue()


def method_colours(methods: Sequence[str]) -> dict[str, tuple[float, float, float, float]]:
    """A fixed colour per method (tab10 in the report's method order)."""
    cmap = matplotlib.colormaps["tab10"]
    return {m: cmap(i % 10) for i, m in enumerate(method_order(methods))}


def stress_figure(curves: Sequence[StressCurve], *, metric: str) -> MplFigure:
    """``metric`` vs outlier rate: one panel per (fit space, outlier model), one line per method.

    The baseline is the dashed grey line; a method's breakdown point is a black ring.
    """
    models = sorted({c.outlier_model for c in curves})
    spaces = space_order({c.space for c in curves})
    colours = method_colours([c.method for c in curves])
    order = method_order(colours)
    fig = MplFigure(figsize=(max(3.6 * len(models) + 0.8, 6.4), 2.9 * len(spaces) + 0.9))
    axes = fig.subplots(len(spaces), len(models), squeeze=False, sharex=True)
    for i, space in enumerate(spaces):
        for j, model in enumerate(models):
            ax = axes[i][j]
            chosen = [c for c in curves if c.space == space and c.outlier_model == model]
            base_drawn = False
            for c in sorted(chosen, key=lambda c: order.index(c.method)):
                x = [100 * r for r in c.rates]
                y = [s.mean for s in c.summaries]
                ax.plot(x, y, marker="o", ms=3, lw=1.4, color=colours[c.method], label=c.method)
                ax.fill_between(
                    x, [s.low for s in c.summaries], [s.high for s in c.summaries],
                    color=colours[c.method], alpha=0.12, lw=0,
                )
                if c.breakdown is not None:
                    k = c.rates.index(c.breakdown)
                    ax.plot([x[k]], [y[k]], marker="o", ms=10, mfc="none", mec="black", mew=1.4)
                if not base_drawn and all(b is not None for b in c.baseline):
                    ax.plot(x, c.baseline, ls="--", color="0.45", lw=1.2, label="baseline")
                    base_drawn = True
            ax.set_title(f"{model} outliers, {space} fit", fontsize=9)
            ax.grid(alpha=0.3)
            if i == len(spaces) - 1:
                ax.set_xlabel("outlier rate (%)")
            if j == 0:
                ax.set_ylabel(metric_label(metric))
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    ring = Line2D([], [], marker="o", ms=9, mfc="none", mec="black", ls="none")
    _legend_below(fig, [*handles, ring], [*labels, "breakdown point"])
    return fig


def calibration_error_figure(errors: Sequence[FitError]) -> MplFigure:
    """Median fitted scale and shift error vs outlier rate, one column per outlier model."""
    models = sorted({e.outlier_model for e in errors})
    colours = method_colours([e.method for e in errors])
    fig = MplFigure(figsize=(max(3.6 * len(models) + 0.8, 6.4), 6.2))
    axes = fig.subplots(2, len(models), squeeze=False, sharex=True)
    order = method_order(colours)
    lines = sorted({(e.method, e.space) for e in errors}, key=lambda ms: (order.index(ms[0]), ms[1]))
    for j, model in enumerate(models):
        for row, attr, label in (
            (0, "scale_error", "median |s/s_true − 1|"),
            (1, "shift_error", "median |t − t_true|"),
        ):
            ax = axes[row][j]
            for method, space in lines:
                pts = sorted(
                    (e.outlier_rate, getattr(e, attr))
                    for e in errors
                    if e.method == method and e.space == space and e.outlier_model == model
                    and getattr(e, attr) is not None
                )
                if not pts:
                    continue
                ax.plot(
                    [100 * r for r, _ in pts], [v for _, v in pts], marker="o", ms=3, lw=1.3,
                    color=colours[method], ls=_LINESTYLES.get(space, ":"),
                    label=f"{method} ({space})",
                )
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"{model} outliers", fontsize=9)
            else:
                ax.set_xlabel("outlier rate (%)")
            if j == 0:
                ax.set_ylabel(label)
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    _legend_below(fig, handles, labels)
    return fig


def _legend_below(fig: MplFigure, handles: list[Any], labels: list[str]) -> None:
    """A legend under the axes, in as many rows as the figure's width needs."""
    width, height = fig.get_size_inches()
    ncol = max(1, min(len(labels), int(width // 1.9)))
    rows = -(-len(labels) // ncol)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, min(0.4, (0.25 * rows + 0.15) / height), 1, 1))
