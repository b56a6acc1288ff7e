"""How the report's figures look and are saved: one colour, marker and line per method in every
figure (:class:`Style`, :func:`method_styles`), the drawing and legend order (the paper's five
on top and first), the legend under the axes, and reproducible PNG/SVG bytes
(:func:`save_figure`: no date or software stamp, a fixed SVG id salt)."""

from __future__ import annotations

import io
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure as MplFigure

from rsd.report._format import method_order

__all__ = ["Style", "legend_below", "legend_entries", "method_styles", "plot_order", "save_figure"]

_SALT = "rsd-report"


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


@dataclass(frozen=True)
class Style:
    """How one method is drawn: colour, marker, line style and width, and whether it is one of
    the paper's five (drawn bold, with its interval band) or another estimator (thin, no band)."""

    colour: str
    marker: str
    line: str = "-"
    width: float = 1.8
    emphasised: bool = True


# Okabe & Ito's colour-blind-safe palette for the paper's five methods and the oracle; every
# method also has its own marker, so that the figures read in grey print.
_PAPER_STYLES = {
    "baseline": Style("#000000", "s", "--"),
    "mse": Style("#E69F00", "o"),
    "masked_mse": Style("#56B4E9", "^"),
    "ransac": Style("#009E73", "D"),
    "masked_ransac": Style("#D55E00", "v"),
    "oracle": Style("#CC79A7", "*", ":"),
}
# Paul Tol's muted palette (colour-blind safe) and further markers for the other estimators.
_OTHER_COLOURS = (
    "#332288",
    "#88CCEE",
    "#44AA99",
    "#117733",
    "#999933",
    "#DDCC77",
    "#882255",
    "#AA4499",
)
_OTHER_MARKERS = ("P", "X", "h", "<", ">", "p", "d", "8", "H", "1", "2", "3")


def method_styles(methods: Iterable[str]) -> dict[str, Style]:
    """A fixed :class:`Style` per method: the paper's five and the oracle always the same, the
    other estimators by their place in the report's method order (a distinct colour and marker
    each, for up to 8 and 12 of them)."""
    names = set(methods)
    out: dict[str, Style] = {}
    others = [m for m in method_order(names) if m not in _PAPER_STYLES]
    for m in names & set(_PAPER_STYLES):
        out[m] = _PAPER_STYLES[m]
    for i, m in enumerate(others):
        out[m] = Style(
            _OTHER_COLOURS[i % len(_OTHER_COLOURS)],
            _OTHER_MARKERS[i % len(_OTHER_MARKERS)],
            "-",
            1.0,
            False,
        )
    return out


def plot_order(methods: Iterable[str]) -> list[str]:
    """Other estimators first, so that the paper's five are drawn on top."""
    order = method_order(set(methods))
    return [m for m in order if m not in _PAPER_STYLES] + [m for m in order if m in _PAPER_STYLES]


def legend_entries(axes: Any) -> tuple[list[Any], list[str]]:
    """The distinct (handle, label) pairs of ``axes``' lines, the paper's five first, each group in
    the report's method order."""
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    order = plot_order(labels)
    ranked = sorted(
        zip(handles, labels), key=lambda hl: (hl[1] not in _PAPER_STYLES, order.index(hl[1]))
    )
    return [h for h, _ in ranked], [lab for _, lab in ranked]


def legend_below(fig: MplFigure, handles: list[Any], labels: list[str]) -> None:
    """A legend under the axes, in as many rows as the figure's width needs."""
    width, height = fig.get_size_inches()
    ncol = max(1, min(len(labels), int(width // 1.9)))
    rows = -(-len(labels) // ncol)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, min(0.4, (0.25 * rows + 0.15) / height), 1, 1))
