"""Qualitative panels (the paper's Fig. 2–3): inputs, each method's pseudo-label and its error map.

One panel per chosen frame. The top row shows RGB, exact depth, LiDAR, the metric teacher and
the relative teacher; below, each method's pseudo-label with its error map underneath. All metric
depth maps share one colour scale (0 to the exact depth's 99th percentile, at most 80 m) and one
colour bar; error maps show the per-pixel relative error |pred − gt| / gt against exact depth
on a second shared scale (0–0.5). The relative teacher is affine-invariant and has no metric
scale: it is shown normalised to its own 1st–99th percentiles. Error maps are a picture of the
stored pseudo-labels; the tables use only the stored per-frame metrics.

Frame choice (:func:`choose_frames`): the test frames of every drive with a stored per-frame
value of the headline method are ranked by that value; the best, the median (lower median) and
the worst rank are each shown by the frame with images nearest in rank (best and worst: the
best- and worst-ranked frames with images) (the bench spreads its
preview frames over the test drives, :func:`rsd.bench.plan.preview_frames`).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rsd.report._artifacts import load_depth_like, load_rgb
from rsd.report._format import HIGHER_IS_BETTER, method_order, space_order
from rsd.results.reader import Setting

if TYPE_CHECKING:  # matplotlib is imported when a panel is drawn, not when frames are chosen
    import matplotlib.axes
    from matplotlib.figure import Figure as MplFigure

__all__ = ["ERROR_MAX", "PanelFrame", "choose_frames", "panel_figure"]

ERROR_MAX = 0.5
_MAX_WIDTH = 480  # tiles are subsampled to at most this many columns
_DEPTH_CMAP = "magma_r"
_ERROR_CMAP = "inferno"


@dataclass(frozen=True)
class PanelFrame:
    """A frame picked for a panel and why: ``role`` is 'best', 'median' or 'worst'.

    ``rank`` is the frame's 1-based place among the ``of`` ranked frames (1 = best).
    """

    frame_id: str
    role: str
    value: float
    rank: int = 1
    of: int = 1


def choose_frames(
    values: Mapping[str, float], *, metric: str, available: Collection[str] | None = None
) -> list[PanelFrame]:
    """Best, median and worst frame by ``metric`` (distinct frames; fewer when fewer exist).

    Frames are ranked over every frame of ``values`` (e.g. all test frames of all drives). With
    ``available`` (the frames that have images), 'best' and 'worst' are the best- and
    worst-ranked available frames and 'median' the available frame between them nearest to the
    full ranking's lower median (ties: the better rank); each pick carries its rank among all
    frames, so it is placed against every frame and not only those with images.
    """
    if not values:
        return []
    reverse = metric in HIGHER_IS_BETTER
    ranked = sorted(values.items(), key=lambda kv: (-kv[1] if reverse else kv[1], kv[0]))
    n = len(ranked)
    pool = [i for i, (f, _) in enumerate(ranked) if available is None or f in available]
    if not pool:
        return []
    chosen = [("best", pool[0])]
    if len(pool) > 2:
        inner = pool[1:-1]
        chosen.append(("median", min(inner, key=lambda j: (abs(j - (n - 1) // 2), j))))
    if len(pool) > 1:
        chosen.append(("worst", pool[-1]))
    return [PanelFrame(ranked[i][0], role, ranked[i][1], rank=i + 1, of=n) for role, i in chosen]


def _pick(
    artifacts: Mapping[tuple[str, str, float], Path], kind: str, setting: Setting
) -> Path | None:
    for key in ((kind, *setting), (kind, "none", 0.0)):
        if key in artifacts:
            return artifacts[key]
    candidates = sorted(k for k in artifacts if k[0] == kind)
    return artifacts[candidates[0]] if candidates else None


def _stride(width: int) -> int:
    return max(1, -(-width // _MAX_WIDTH))


def _masked(depth: NDArray[Any]) -> NDArray[np.float64]:
    return np.where(depth > 0, depth, np.nan).astype(np.float64)


def panel_figure(
    artifacts: Mapping[tuple[str, str, float], Path],
    *,
    title: str,
    setting: Setting,
    methods: Sequence[str] | None = None,
    space: str | None = None,
    label_kind: str = "pseudo_label",
) -> tuple[MplFigure, list[str]]:
    """The panel of one frame and the list of artifacts it could not show (missing or unreadable).

    ``artifacts`` is :meth:`rsd.results.reader.Results.artifacts` of the frame; pseudo-labels
    are the kinds ``pseudo_label:<method>:<space>`` at ``setting`` (or the clean one), of
    ``methods`` only when given (the report shows the paper's five), and of each method only
    its fit ``space`` when given and stored (else every stored space). With
    ``label_kind="student"`` the lower rows are the students' predictions (kinds
    ``student:<label source>:<space>``, the paper's Fig. 3), one per label source.
    """
    problems: list[str] = []

    def load(kind: str, rgb: bool = False, relative: bool = False) -> NDArray[Any] | None:
        path = _pick(artifacts, kind, setting)
        if path is None:
            problems.append(f"{kind}: not recorded")
            return None
        if not path.is_file():
            problems.append(f"{kind}: file missing ({path.name})")
            return None
        try:
            return load_rgb(path) if rgb else load_depth_like(path, relative=relative)
        except (OSError, ValueError) as exc:
            problems.append(f"{kind}: unreadable ({path.name}: {exc})")
            return None

    inputs = [
        ("RGB", load("rgb", rgb=True)),
        ("exact depth", load("depth")),
        ("LiDAR", load("lidar_raw")),
        ("metric teacher", load("teacher_metric")),
        ("relative teacher (normalised)", load("teacher_relative", relative=True)),
    ]
    kinds = {k[0] for k in artifacts if k[0].startswith(f"{label_kind}:")}
    parsed = sorted({tuple(k.split(":", 2)[1:]) for k in kinds if k.count(":") == 2})
    methods = [m for m in method_order(m for m, _ in parsed) if methods is None or m in methods]
    labels = []
    for m in methods:
        stored = space_order(s for mm, s in parsed if mm == m)
        for sp in [space] if space in stored else stored:
            name = m if sp == "-" else f"{m} ({sp})"
            if label_kind == "student":
                name = f"student on {m} labels" + ("" if sp == "-" else f" ({sp})")
            labels.append((name, load(f"{label_kind}:{m}:{sp}")))

    exact = inputs[1][1]
    shape = next((a.shape[:2] for _, a in inputs if a is not None), (1, 1))
    step = _stride(shape[1])
    if exact is not None:
        valid = exact[exact > 0]
        vmax = float(min(80.0, np.percentile(valid, 99))) if valid.size else 80.0
    else:
        vmax = 80.0
    ncols = 5
    label_rows = -(-len(labels) // ncols)
    nrows = 1 + 2 * label_rows
    aspect = shape[0] / max(shape[1], 1)
    # Fixed layout in inches (faster and steadier than a layout engine over many image axes).
    tw, gap, title_h, top, bar_h = 2.5, 0.12, 0.24, 0.45, 0.62
    th = tw * aspect
    width = ncols * tw + (ncols + 1) * gap
    height = top + nrows * (th + title_h) + 2 * bar_h
    import matplotlib
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=(width, height))
    axes = np.empty((nrows, ncols), dtype=object)
    for r in range(nrows):
        for c in range(ncols):
            bottom = height - top - (r + 1) * (th + title_h) + 0.02
            axes[r, c] = fig.add_axes(
                ((gap + c * (tw + gap)) / width, bottom / height, tw / width, th / height)
            )
    depth_cmap = matplotlib.colormaps[_DEPTH_CMAP].with_extremes(bad="white")
    err_cmap = matplotlib.colormaps[_ERROR_CMAP].with_extremes(bad="white")
    norm = matplotlib.colors.Normalize(0.0, vmax)
    err_norm = matplotlib.colors.Normalize(0.0, ERROR_MAX)
    for ax in axes.flat:
        ax.set_axis_off()

    def tile(ax: matplotlib.axes.Axes, name: str, arr: NDArray[Any] | None, how: str) -> None:
        ax.set_title(name, fontsize=8)
        if arr is None:
            ax.text(
                0.5,
                0.5,
                "not available",
                ha="center",
                va="center",
                fontsize=8,
                color="0.4",
                transform=ax.transAxes,
            )
            return
        sub = arr[::step, ::step]
        if how == "rgb":
            ax.imshow(sub, interpolation="nearest")
        elif how == "sparse":
            ys, xs = np.nonzero(sub > 0)
            ax.imshow(np.full(sub.shape[:2], np.nan), cmap=depth_cmap, norm=norm)
            ax.scatter(xs, ys, c=sub[ys, xs], cmap=depth_cmap, norm=norm, s=1.5, linewidths=0)
        elif how == "relative":
            vals = sub[sub != 0]
            lo, hi = np.percentile(vals, [1, 99]) if vals.size else (0.0, 1.0)
            shown = np.where(sub != 0, sub, np.nan).astype(np.float64)
            ax.imshow(shown, cmap="Greys_r", vmin=lo, vmax=hi if hi > lo else lo + 1)
        elif how == "error":
            ax.imshow(sub, cmap=err_cmap, norm=err_norm, interpolation="nearest")
        else:
            ax.imshow(_masked(sub), cmap=depth_cmap, norm=norm, interpolation="nearest")

    for j, (name, arr) in enumerate(inputs):
        how = {0: "rgb", 2: "sparse", 4: "relative"}.get(j, "depth")
        tile(axes[0][j], name, arr, how)
    for i, (name, arr) in enumerate(labels):
        r, c = 1 + 2 * (i // ncols), i % ncols
        tile(axes[r][c], name, arr, "depth")
        err = None
        if arr is not None and exact is not None and arr.shape == exact.shape:
            ok = (exact > 0) & (arr > 0)
            err = np.full(exact.shape, np.nan)
            err[ok] = np.abs(arr[ok] - exact[ok]) / exact[ok]
        tile(axes[r + 1][c], f"error {name}", err, "error")
    bars = [(norm, depth_cmap, "depth (m): every metric depth map")]
    if labels:
        bars.append(
            (err_norm, err_cmap, "relative error |pred − gt| / gt (exact depth): every error map")
        )
    for k, (nrm, cmap, text) in enumerate(bars):
        cax = fig.add_axes((0.2, (bar_h * (1.55 - k) - 0.1) / height, 0.6, 0.13 / height))
        fig.colorbar(
            matplotlib.cm.ScalarMappable(norm=nrm, cmap=cmap), cax=cax, orientation="horizontal"
        )
        cax.tick_params(labelsize=7)
        cax.set_title(text, fontsize=8)
    fig.suptitle(title, fontsize=10, y=1 - 0.12 / height)
    return fig, problems
