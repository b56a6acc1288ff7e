"""Controlled outliers: exactly ``round(rate·n_valid)`` pixels of a population, by model.

Models (:data:`OUTLIER_MODELS`):

* ``uniform`` — isolated pixels drawn uniformly without replacement.
* ``patches`` — contiguous discs (radius ``patch_radius`` px, each drawn in [0.5, 1.5]× that)
  around random centres until the count is reached; the last disc is trimmed to its pixels
  nearest the centre.
* ``semantic`` — whole connected regions of the listed classes (default glass, vehicle,
  vegetation; ``sky`` allowed) in random order, the last one trimmed the same way; when those
  classes hold fewer pixels than asked, the rest are drawn uniformly from the remaining
  population (``info["shortfall"]`` says how many).
* ``edges`` — pixels nearest a depth discontinuity first (``|Δ ln d| > edge_threshold`` between
  4-neighbours, or a depth/sky boundary), ties broken at random: flying pixels.

Every model returns a mask with exactly ``round(rate·population.sum())`` pixels, reproducible
from the generator.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rsd._validate import RsdInputError, check_choice, check_range
from rsd.classes import SemanticClass

__all__ = [
    "DEFAULT_SEMANTIC_CLASSES",
    "OUTLIER_MODELS",
    "depth_edges",
    "outlier_count",
    "select_outliers",
]

#: Classes the ``semantic`` model corrupts by default.
DEFAULT_SEMANTIC_CLASSES = ("glass", "vehicle", "vegetation")


def outlier_count(rate: float, n_valid: int) -> int:
    """``round(rate·n_valid)``: the exact number of outliers for a rate."""
    return round(rate * n_valid)


def depth_edges(depth: NDArray[np.floating], threshold: float = 0.1) -> NDArray[np.bool_]:
    """Pixels on a depth discontinuity: ``|ln d_p − ln d_q| > threshold`` for a 4-neighbour ``q``,
    or a neighbour with depth 0 (sky) next to a valid pixel (both sides are marked)."""
    d = np.asarray(depth, dtype=np.float64)
    valid = d > 0
    logd = np.log(np.where(valid, d, 1.0))
    edges = np.zeros(d.shape, dtype=bool)
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis] = slice(1, None)
        b[axis] = slice(None, -1)
        va, vb = valid[tuple(a)], valid[tuple(b)]
        jump = (va & vb & (np.abs(logd[tuple(a)] - logd[tuple(b)]) > threshold)) | (va != vb)
        edges[tuple(a)] |= jump
        edges[tuple(b)] |= jump
    return edges


def _nearest_first(
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    centre: tuple[float, float],
    k: int,
    rng: np.random.Generator,
) -> NDArray[np.intp]:
    dist = np.hypot(rows - centre[0], cols - centre[1]) + rng.random(len(rows)) * 1e-3
    return np.argsort(dist, kind="stable")[:k]


def _uniform(
    pop: NDArray[np.bool_], k: int, rng: np.random.Generator, **_: Any
) -> tuple[NDArray[np.bool_], dict[str, Any]]:
    mask = np.zeros(pop.shape, dtype=bool)
    idx = np.flatnonzero(pop)
    mask.ravel()[rng.choice(idx, size=k, replace=False)] = True
    return mask, {}


def _nth_free(free: NDArray[np.bool_], free_in_row: NDArray[np.intp], n: int) -> tuple[int, int]:
    """(row, column) of the ``n``-th True pixel of ``free`` in raster order (from 0), i.e.
    ``divmod(np.flatnonzero(free)[n], width)``, from the per-row counts and one row's scan."""
    ends = np.cumsum(free_in_row)
    row = int(np.searchsorted(ends, n, side="right"))
    before = int(ends[row - 1]) if row else 0
    return row, int(np.flatnonzero(free[row])[n - before])


def _patches(
    pop: NDArray[np.bool_], k: int, rng: np.random.Generator, *, patch_radius: float = 8.0, **_: Any
) -> tuple[NDArray[np.bool_], dict[str, Any]]:
    check_range(patch_radius, name="patch_radius", low=0.5)
    h, w = pop.shape
    mask = np.zeros(pop.shape, dtype=bool)
    free = pop.copy()
    free_in_row = free.sum(axis=1)  # kept up to date, so no pass over the image per patch
    remaining, blobs = k, 0
    while remaining > 0:
        cr, cc = _nth_free(free, free_in_row, int(rng.choice(int(free_in_row.sum()))))
        r = float(patch_radius) * rng.uniform(0.5, 1.5)
        ri = int(np.ceil(r))
        r0, r1, c0, c1 = max(0, cr - ri), min(h, cr + ri + 1), max(0, cc - ri), min(w, cc + ri + 1)
        rr, cc_ = np.mgrid[r0:r1, c0:c1]
        inside = (np.hypot(rr - cr, cc_ - cc) <= r) & free[r0:r1, c0:c1]
        rows, cols = rr[inside], cc_[inside]
        take = _nearest_first(rows, cols, (cr, cc), remaining, rng)
        mask[rows[take], cols[take]] = True
        free[rows[take], cols[take]] = False
        free_in_row[r0:r1] -= np.bincount(rows[take] - r0, minlength=r1 - r0)
        remaining -= len(take)
        blobs += 1
    return mask, {"patches": blobs}


def _class_ids(classes: Sequence[str | int]) -> list[int]:
    ids = []
    names = {c.name.lower(): int(c) for c in SemanticClass}
    for c in classes:
        if isinstance(c, str):
            check_choice(c.lower(), names, name="outlier class")
            ids.append(names[c.lower()])
        else:
            ids.append(int(c))
    return ids


def _semantic(
    pop: NDArray[np.bool_],
    k: int,
    rng: np.random.Generator,
    *,
    semantics: NDArray[np.integer] | None = None,
    classes: Sequence[str | int] = DEFAULT_SEMANTIC_CLASSES,
    **_: Any,
) -> tuple[NDArray[np.bool_], dict[str, Any]]:
    if semantics is None:
        raise RsdInputError("outlier model 'semantic': needs a semantics map (class ids per pixel)")
    cand = pop & np.isin(semantics, _class_ids(classes))
    mask = np.zeros(pop.shape, dtype=bool)
    n_cand = int(cand.sum())
    info: dict[str, Any] = {"candidates": n_cand, "shortfall": 0}
    if n_cand <= k:
        mask |= cand
        rest = np.flatnonzero(pop & ~cand)
        extra = k - n_cand
        mask.ravel()[rng.choice(rest, size=extra, replace=False)] = True
        info["shortfall"] = extra
        return mask, info
    labels, n_regions = ndimage.label(cand)
    remaining = k
    for region in rng.permutation(np.arange(1, n_regions + 1)):
        rows, cols = np.nonzero(labels == region)
        if len(rows) <= remaining:
            mask[rows, cols] = True
            remaining -= len(rows)
        else:
            seed_i = int(rng.integers(len(rows)))
            take = _nearest_first(rows, cols, (rows[seed_i], cols[seed_i]), remaining, rng)
            mask[rows[take], cols[take]] = True
            remaining = 0
        if remaining == 0:
            break
    return mask, info


def _edges(
    pop: NDArray[np.bool_],
    k: int,
    rng: np.random.Generator,
    *,
    depth: NDArray[np.floating] | None = None,
    edge_threshold: float = 0.1,
    **_: Any,
) -> tuple[NDArray[np.bool_], dict[str, Any]]:
    if depth is None:
        raise RsdInputError("outlier model 'edges': needs the exact depth map")
    edges = depth_edges(depth, edge_threshold)
    dist = ndimage.distance_transform_edt(~edges) if edges.any() else np.zeros(pop.shape)
    idx = np.flatnonzero(pop)
    order = np.lexsort((rng.random(len(idx)), np.asarray(dist).ravel()[idx]))
    mask = np.zeros(pop.shape, dtype=bool)
    mask.ravel()[idx[order[:k]]] = True
    return mask, {
        "edge_pixels": int(edges.sum()),
        "max_edge_distance_px": float(np.asarray(dist).ravel()[idx[order[:k]]].max()) if k else 0.0,
    }


OutlierModel = Callable[..., tuple[NDArray[np.bool_], dict[str, Any]]]

#: Registry of outlier models: name -> selector.
OUTLIER_MODELS: dict[str, OutlierModel] = {
    "uniform": _uniform,
    "patches": _patches,
    "semantic": _semantic,
    "edges": _edges,
}


def select_outliers(
    model: str,
    rate: float,
    population: NDArray[np.bool_],
    rng: np.random.Generator,
    **options: Any,
) -> tuple[NDArray[np.bool_], dict[str, Any]]:
    """Choose exactly ``round(rate·population.sum())`` outlier pixels.

    Parameters
    ----------
    model : str
        A name in :data:`OUTLIER_MODELS`.
    rate : float
        Fraction of the population, in [0, 0.9].
    population : ndarray of shape (H, W), bool
        Pixels that may become outliers (the valid pixels).
    rng : numpy.random.Generator
    **options
        ``patch_radius`` (px), ``semantics`` + ``classes``, ``depth`` + ``edge_threshold``.

    Returns
    -------
    mask : ndarray of shape (H, W), bool, a subset of ``population``.
    info : dict
        Model facts (counts), JSON-ready.
    """
    check_choice(model, OUTLIER_MODELS, name="outlier model")
    check_range(rate, name="outlier rate", low=0.0, high=0.9)
    pop = np.asarray(population, dtype=bool)
    k = outlier_count(rate, int(pop.sum()))
    if k == 0:
        return np.zeros(pop.shape, dtype=bool), {"requested": 0}
    mask, info = OUTLIER_MODELS[model](pop, k, rng, **options)
    return mask, {"requested": k, **info}
