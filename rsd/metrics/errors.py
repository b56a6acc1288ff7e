"""The per-pixel error terms of a prediction and the KITTI metrics made of them.

Every metric of :func:`rsd.metrics.compute` (:data:`METRIC_KEYS`) is a mean of a per-pixel term,
or the root of one: :class:`PixelErrors` holds those terms for one prediction on its valid pixels,
reduces them over all of them (:meth:`PixelErrors.metrics`), over a subset
(:meth:`PixelErrors.take`) or per region of a partition (:meth:`PixelErrors.by_label`, with
:func:`region_index`), so regions of one ground truth share one logarithm and one division per
pixel. :mod:`rsd.metrics.frame` and :mod:`rsd.metrics.pixels` score through it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rsd.metrics.partition import LabelPartition

__all__ = ["METRIC_KEYS", "PixelErrors", "region_index"]

#: The metrics :func:`compute` returns, in table order (``n_valid`` comes with them).
METRIC_KEYS: tuple[str, ...] = (
    "d1",
    "d2",
    "d3",
    "abs_rel",
    "sq_rel",
    "rmse",
    "rmse_log",
    "log10",
    "silog",
)

_LN10 = math.log(10.0)


def _empty_result() -> dict[str, float | int]:
    out: dict[str, float | int] = {key: math.nan for key in METRIC_KEYS}
    out["n_valid"] = 0
    return out


@dataclass(frozen=True, eq=False)
class PixelErrors:
    """The per-pixel error terms of one prediction on its valid pixels (float64, shape (N,)).

    Every metric of :func:`compute` is a mean (or the root of one) of these terms, so a subset of
    the pixels (:meth:`take`) or a partition of them into regions (:meth:`by_label`) is scored
    from them without computing a logarithm or a division again: the same values in the same
    order, so the same sums to the bit.

    Attributes
    ----------
    ratio : ``max(p/g, g/p)`` (the threshold accuracies)
    abs_rel : ``|g - p| / g``
    sq_rel : ``(g - p)² / g``
    sq : ``(g - p)²``
    log : ``ln p - ln g``, computed as ``ln(p/g)``
    """

    ratio: NDArray[np.float64]
    abs_rel: NDArray[np.float64]
    sq_rel: NDArray[np.float64]
    sq: NDArray[np.float64]
    log: NDArray[np.float64]

    @classmethod
    def of(cls, p: NDArray[np.float64], g: NDArray[np.float64]) -> PixelErrors:
        """The terms of the clipped float64 pairs ``(p, g)``."""
        p_over_g = p / g
        diff = g - p
        sq = diff * diff
        return cls(np.maximum(p_over_g, g / p), np.abs(diff) / g, sq / g, sq, np.log(p_over_g))

    @property
    def size(self) -> int:
        return int(self.ratio.size)

    def take(self, positions: NDArray[np.intp]) -> PixelErrors:
        """The terms at ``positions`` (indices into these pixels, increasing)."""
        return PixelErrors(*(a.take(positions) for a in
                             (self.ratio, self.abs_rel, self.sq_rel, self.sq, self.log)))  # fmt: skip

    def metrics(self) -> dict[str, float | int]:
        """:func:`compute`'s values over these pixels (an empty set: NaN, ``n_valid = 0``)."""
        n = self.size
        if n == 0:
            return _empty_result()
        log_err = self.log
        means = {
            "d1": float(np.count_nonzero(self.ratio < 1.25) / n),
            "d2": float(np.count_nonzero(self.ratio < 1.25**2) / n),
            "d3": float(np.count_nonzero(self.ratio < 1.25**3) / n),
            "abs_rel": float(np.mean(self.abs_rel)), "sq_rel": float(np.mean(self.sq_rel)),
            "sq": float(self.sq.mean()), "log": float(log_err.mean()),
            "log_sq": float(np.dot(log_err, log_err) / n), "log_abs": float(np.abs(log_err).mean()),
        }  # fmt: skip
        return _from_means(means, METRIC_KEYS, n)

    def by_label(
        self,
        index: Sequence[NDArray[np.int64]],
        counts: Sequence[int],
        *,
        metrics: Sequence[Collection[str] | None] | None = None,
    ) -> list[list[dict[str, float | int]]]:
        """:func:`compute_by_label`'s values: for each family, region ``k`` holds the pixels with
        ``index == k`` (:func:`region_index` of the labels per pixel of these terms; ``count``: in
        no region). ``metrics``: per family, compute only these (and ``n_valid``; None: all).
        :meth:`by_partition` of their :class:`~rsd.metrics.partition.LabelPartition`."""
        return self.by_partition(LabelPartition.of(index, counts, metrics=metrics))

    def by_partition(
        self, partition: LabelPartition, *, keep: Collection[str] | None = None
    ) -> list[list[dict[str, float | int]]]:
        """:meth:`by_label` of the families of ``partition`` (built once for many predictions on
        the same pixels): each term summed once per group of families, the counts exact.
        ``keep``: compute only these of each family's metrics (None: all of them)."""
        per_family = [
            {k for k in (METRIC_KEYS if m is None else m) if keep is None or k in keep}
            for m in partition.metrics
        ]
        sums_of = [set().union(*(_SUMS_OF[m] for m in w if m in _SUMS_OF)) for w in per_family]
        needed = set().union(*sums_of)
        log_err = self.log
        weights = {
            "abs_rel": lambda: self.abs_rel, "sq_rel": lambda: self.sq_rel, "sq": lambda: self.sq,
            "log": lambda: log_err, "log_sq": lambda: log_err * log_err,
            "log_abs": lambda: np.abs(log_err),
        }  # fmt: skip
        terms = {name: make() for name, make in weights.items() if name in needed}
        codes = None
        if needed & set(_HIT_LIMITS):  # thresholds missed: 0 … 3 (a NaN ratio misses all three)
            codes = np.full(self.size, len(_HIT_LIMITS), dtype=np.intp)
            for limit in _HIT_LIMITS.values():
                codes -= self.ratio < limit
        per_code: list[NDArray[np.int64] | None] = [None] * len(per_family)
        if codes is not None:  # below threshold k: the pixels that miss at most k thresholds
            per_code = partition.code_counts(
                codes, len(_HIT_LIMITS) + 1, [bool(w & set(_HIT_LIMITS)) for w in sums_of]
            )
        families = []
        for sums, code_counts, n_px, wanted, n_regions in zip(
            partition.family_sums(terms, sums_of), per_code, partition.n_px, per_family,
            partition.counts, strict=True,
        ):  # fmt: skip
            if code_counts is not None:
                hits = np.cumsum(code_counts, axis=1)
                sums.update({name: hits[:, k] for k, name in enumerate(_HIT_LIMITS)})
            out: list[dict[str, float | int]] = []
            for k in range(n_regions):
                count = int(n_px[k])
                if count == 0:
                    out.append(_empty_result())
                    continue
                m = {name: float(t[k]) / count for name, t in sums.items()}
                out.append(_from_means(m, [key for key in METRIC_KEYS if key in wanted], count))
            families.append(out)
        return families


#: The threshold accuracies' limits on the ratio, in order (each a subset of the next).
_HIT_LIMITS: dict[str, float] = {"d1": 1.25, "d2": 1.25**2, "d3": 1.25**3}

#: The means of per-pixel terms each metric is made of, and how (:func:`_from_means`).
_SUMS_OF: dict[str, tuple[str, ...]] = {
    "d1": ("d1",), "d2": ("d2",), "d3": ("d3",), "abs_rel": ("abs_rel",), "sq_rel": ("sq_rel",),
    "rmse": ("sq",), "rmse_log": ("log_sq",), "log10": ("log_abs",), "silog": ("log_sq", "log"),
}  # fmt: skip
_FROM_MEANS: dict[str, Callable[[dict[str, float]], float]] = {
    "d1": lambda m: m["d1"], "d2": lambda m: m["d2"], "d3": lambda m: m["d3"],
    "abs_rel": lambda m: m["abs_rel"], "sq_rel": lambda m: m["sq_rel"],
    "rmse": lambda m: math.sqrt(m["sq"]), "rmse_log": lambda m: math.sqrt(m["log_sq"]),
    "log10": lambda m: m["log_abs"] / _LN10,
    # max(0, .) guards against a tiny negative variance from rounding when all e_i are equal.
    "silog": lambda m: 100.0 * math.sqrt(max(m["log_sq"] - m["log"] * m["log"], 0.0)),
}  # fmt: skip


def _from_means(means: dict[str, float], keys: Sequence[str], n: int) -> dict[str, float | int]:
    """The metrics ``keys`` from the means of their terms (:data:`_SUMS_OF`), with ``n_valid``."""
    out: dict[str, float | int] = {key: _FROM_MEANS[key](means) for key in keys}
    out["n_valid"] = int(n)
    return out


def region_index(labels: NDArray[np.integer], n_regions: int) -> NDArray[np.int64]:
    """Labels as region indices for :meth:`PixelErrors.by_label`: ``0 … n_regions − 1`` kept,
    any other value ``n_regions`` (in no region)."""
    lab = labels.astype(np.int64)
    return np.where((lab >= 0) & (lab < n_regions), lab, n_regions)
