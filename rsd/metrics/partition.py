"""Families of disjoint regions on the same pixels as one joint label: one pass per error term.

A family (the semantic classes, the distance bands, the bins of the error-vs-distance curve) puts
each valid pixel in at most one of its regions. Scoring a family sums each per-pixel error term
per region, one ``np.bincount`` per term; with three families that is three passes over the
pixels per term. :class:`LabelPartition` combines the families into **cells**, one per
combination of their regions (a pixel's cell: its region in every family, "none" included), so
each term is summed per cell in one pass, and each family's sums are the cells' sums added along
the other families' axes (a few thousand numbers, not a pass over the pixels).

The pixel counts, and the threshold accuracies' hit counts, are integers: exact either way. A
family's float sums are the same terms added in another order (per cell, then across cells), so
they differ from one bincount per family by float64 rounding only (tested against
:func:`rsd.metrics.compute` on each region's mask, which sums in yet another order, to 1e-12
relative). Against one bincount per family, on ``standard``'s 4,995,000 metric values: 1,404,985
differ, by at most 1.1e-12 relative, ``silog`` by at most 4.0e-10 (the root of a difference of two
means, which cancels where the log errors barely vary); on ``outlier-sweep``'s 813,120: 44,792,
at most 4.3e-13 and 3.2e-12. A family alone in its group is summed exactly as one bincount. Families are grouped in the
order given while a group has at most :data:`MAX_CELLS` cells; a family that does not fit starts
a new group (several thousand regions, e.g. a curve of fine bins, are summed on their own).

The partition depends on the labels only, not on a prediction: it is built once per frame and
ground truth (:func:`rsd.bench.scoring.region_masks`) and used by every prediction scored there.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_CELLS", "LabelPartition"]

#: The most cells (combinations of regions, "none" included) a group of families may have.
MAX_CELLS = 1 << 16


@dataclass(frozen=True, eq=False)
class _Group:
    """Families summed together: ``cell`` per pixel, C-ordered over ``shape`` (regions + 1 each),
    and ``onehot``, the cells × pixels matrix of ones at ``(cell[i], i)`` (scipy CSR)."""

    families: tuple[int, ...]
    shape: tuple[int, ...]
    cell: NDArray[np.intp]
    onehot: Any

    def per_cell(self, term: NDArray[np.float64]) -> NDArray[np.float64]:
        """``term`` summed per cell: ``np.bincount(cell, weights=term)`` to the bit (each cell's
        pixels added in pixel order from 0, ``1.0 · term`` exact), as a sparse product: twice as
        fast on an image's labels, whose runs of one cell make bincount wait on its last store."""
        return np.asarray(self.onehot @ term)

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape)

    def marginal(self, per_cell: NDArray[Any], family: int) -> NDArray[Any]:
        """Per region of ``family`` (its "none" dropped): ``per_cell`` (one value per cell, or
        trailing axes after the cells) added along the other families' axes."""
        axis = self.families.index(family)
        grid = per_cell.reshape(self.shape + per_cell.shape[1:])
        others = tuple(a for a in range(len(self.shape)) if a != axis)
        summed = grid.sum(axis=others) if others else grid
        return summed[: self.shape[axis] - 1]


@dataclass(frozen=True, eq=False)
class LabelPartition:
    """Families of disjoint regions on the same pixels, grouped into joint cells (module doc).

    Build with :meth:`of`. ``counts[f]``: the regions of family ``f``; ``metrics[f]``: the metrics
    it keeps (None: all); ``n_px[f]``: the pixels in each of its regions (exact).
    """

    counts: tuple[int, ...]
    metrics: tuple[frozenset[str] | None, ...]
    groups: tuple[_Group, ...]
    n_px: tuple[NDArray[np.int64], ...]

    @classmethod
    def of(
        cls,
        index: Sequence[NDArray[np.integer]],
        counts: Sequence[int],
        *,
        metrics: Sequence[Collection[str] | None] | None = None,
    ) -> LabelPartition:
        """The partition of families ``index[f]`` (a region index ``0 … counts[f]`` per pixel, the
        last meaning none, as :func:`rsd.metrics.region_index` makes them; equal lengths)."""
        counts = tuple(int(n) for n in counts)
        if len(index) != len(counts):
            raise ValueError(f"LabelPartition: {len(index)} label arrays for {len(counts)} counts")
        sizes = {np.shape(lab)[0] for lab in index}
        if len(sizes) > 1:
            raise ValueError(f"LabelPartition: label arrays of different lengths {sorted(sizes)}")
        from scipy.sparse import csr_array

        kept = tuple(None if m is None else frozenset(m) for m in (metrics or [None] * len(counts)))
        members: list[list[int]] = []
        for f, n in enumerate(counts):
            if members and math.prod(counts[g] + 1 for g in members[-1]) * (n + 1) <= MAX_CELLS:
                members[-1].append(f)
            else:
                members.append([f])
        groups = []
        for fams in members:
            shape = tuple(counts[f] + 1 for f in fams)
            cell = np.asarray(index[fams[0]], dtype=np.intp)
            for f, n_f in zip(fams[1:], shape[1:], strict=True):
                cell = cell * n_f + np.asarray(index[f], dtype=np.intp)
            cell.flags.writeable = False
            n = cell.shape[0]
            onehot = csr_array(
                (np.ones(n), cell, np.arange(n + 1)), shape=(n, math.prod(shape))
            ).T.tocsr()  # CSR of the transpose: each cell's pixels in increasing order
            groups.append(_Group(tuple(fams), shape, cell, onehot))
        n_px: list[NDArray[np.int64]] = [np.empty(0, np.int64)] * len(counts)
        for group in groups:  # a cell's pixels: its row's length in the one-hot matrix
            per_cell = np.diff(group.onehot.indptr).astype(np.int64)
            for f in group.families:
                n_px[f] = group.marginal(per_cell, f)
        return cls(counts, kept, tuple(groups), tuple(n_px))

    def family_sums(
        self, terms: dict[str, NDArray[np.float64]], wanted: Sequence[Collection[str]]
    ) -> list[dict[str, NDArray[Any]]]:
        """Per family: the sums per region of the ``terms`` it needs (``wanted[f]``), each term
        summed once per group of families that needs it."""
        out: list[dict[str, NDArray[Any]]] = [{} for _ in self.counts]
        for group in self.groups:
            needed = set().union(*(wanted[f] for f in group.families))
            per_cell = {name: group.per_cell(w) for name, w in terms.items() if name in needed}
            for f in group.families:
                out[f] = {n: group.marginal(v, f) for n, v in per_cell.items() if n in wanted[f]}
        return out

    def code_counts(
        self, codes: NDArray[np.intp], n_codes: int, wanted: Sequence[bool]
    ) -> list[NDArray[np.int64] | None]:
        """Per family with ``wanted[f]``: its pixels per region and code (``codes``: ``0 …
        n_codes − 1`` per pixel), shape (regions, n_codes), exact; None for the others. One
        integer bincount of ``cell · n_codes + code`` per group that has such a family."""
        out: list[NDArray[np.int64] | None] = [None] * len(self.counts)
        for group in self.groups:
            if not any(wanted[f] for f in group.families):
                continue
            joint = np.multiply(group.cell, n_codes)
            joint += codes
            per_cell = np.bincount(joint, minlength=group.n_cells * n_codes).reshape(-1, n_codes)
            for f in group.families:
                if wanted[f]:
                    out[f] = group.marginal(per_cell, f)
        return out
