"""Over frames: the mean of per-frame metrics with bootstrap intervals, and paired differences.

Step 4 of the protocol in :mod:`rsd.metrics`: :func:`aggregate` takes the plain mean over frames
with percentile bootstrap intervals; :func:`paired_bootstrap` compares two methods frame by frame.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rsd._validate import RsdInputError, check_range
from rsd.metrics.errors import METRIC_KEYS


def aggregate(
    per_frame: Sequence[Mapping[str, Any]],
    *,
    confidence: float = 0.95,
    n_boot: int = 1000,
    seed: int = 0,
    keys: Sequence[str] = METRIC_KEYS,
) -> dict[str, Any]:
    """Mean over frames with bootstrap percentile confidence intervals.

    The point estimate of each metric is the plain mean over frames of the per-frame values (the
    field's convention: every frame weighs the same, whatever its number of valid pixels). The
    interval resamples *frames* with replacement ``n_boot`` times, takes the mean of each
    resample, and reports the ``(1 − confidence)/2`` and ``(1 + confidence)/2`` percentiles
    (numpy's linear interpolation) of those means (Efron's percentile bootstrap).

    Frames with ``n_valid == 0`` (NaN metrics) are skipped and counted in ``n_empty``.

    Parameters
    ----------
    per_frame : sequence of dict
        Results of :func:`compute`, one per frame; each must have ``keys`` and ``n_valid``.
    confidence : float in (0, 1), default 0.95
    n_boot : int ≥ 1, default 1000
        Number of bootstrap resamples.
    seed : int, default 0
        Seed of the resampling; the same input and seed give the same intervals.
    keys : sequence of str, default :data:`METRIC_KEYS`

    Returns
    -------
    dict
        For each key ``k``: ``k`` (mean, float) and ``k + "_ci"`` (``(lo, hi)`` tuple of float);
        plus ``n_frames`` (frames used), ``n_empty`` (frames skipped), ``n_valid`` (valid pixels
        summed over the frames used), ``confidence`` and ``n_boot``. With no usable frame every
        mean and bound is NaN.
    """
    check_range(confidence, name="confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    check_range(n_boot, name="n_boot", low=1)
    rows: list[list[float]] = []
    n_empty = 0
    n_pixels = 0
    for index, frame in enumerate(per_frame):
        missing = [k for k in (*keys, "n_valid") if k not in frame]
        if missing:
            raise RsdInputError(f"per_frame[{index}]: missing keys {missing}")
        if int(frame["n_valid"]) == 0:
            n_empty += 1
            continue
        n_pixels += int(frame["n_valid"])
        rows.append([float(frame[k]) for k in keys])

    out: dict[str, Any] = {}
    if not rows:
        for k in keys:
            out[k] = math.nan
            out[f"{k}_ci"] = (math.nan, math.nan)
    else:
        values = np.asarray(rows, dtype=np.float64)  # (frames, metrics)
        means = values.mean(axis=0)
        lo, hi = _bootstrap_interval(values, confidence=confidence, n_boot=int(n_boot), seed=seed)
        for j, k in enumerate(keys):
            out[k] = float(means[j])
            out[f"{k}_ci"] = (float(lo[j]), float(hi[j]))
    out.update(
        n_frames=len(rows),
        n_empty=n_empty,
        n_valid=n_pixels,
        confidence=float(confidence),
        n_boot=int(n_boot),
    )
    return out


#: Resample indices drawn per chunk (and the largest draw :func:`_resample_indices` keeps).
_CHUNK_INDICES = 500_000


@functools.lru_cache(maxsize=32)
def _resample_indices(seed: int, n: int, n_boot: int) -> NDArray[np.int64]:
    """The ``(n_boot, n)`` frame indices of a fresh ``default_rng(seed)``'s one draw, read-only.

    A report summarises thousands of series over the same frames with the same seed; drawing
    their indices once is the same draw each time (at most 32 × 4 MB kept)."""
    idx = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
    idx.flags.writeable = False
    return idx


def _bootstrap_interval(
    values: NDArray[np.float64], *, confidence: float, n_boot: int, seed: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Percentile interval of the column means of ``values`` (frames × metrics) over resamples."""
    n = values.shape[0]
    # Resample in chunks of about 500k indices so 20k+ frames × 1000 resamples stays small in memory.
    chunk = max(1, _CHUNK_INDICES // n)
    if chunk >= n_boot:  # one draw: the same for every call with this seed and shape (a report's)
        boot_means = values[_resample_indices(seed, n, n_boot)].mean(axis=1)
    else:
        rng = np.random.default_rng(seed)
        boot_means = np.empty((n_boot, values.shape[1]))
        for start in range(0, n_boot, chunk):
            stop = min(n_boot, start + chunk)
            idx = rng.integers(0, n, size=(stop - start, n))
            boot_means[start:stop] = values[idx].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.percentile(boot_means, [100.0 * alpha, 100.0 * (1.0 - alpha)], axis=0)
    return lo, hi


@dataclass(frozen=True)
class PairedDifference:
    """Mean per-frame difference ``a − b`` with its paired bootstrap interval.

    Attributes
    ----------
    mean : float
        Mean over frames of ``a_i − b_i``.
    lo, hi : float
        Percentile bootstrap interval of that mean at ``confidence``.
    n : int
        Frames paired (both values finite).
    confidence : float
    """

    mean: float
    lo: float
    hi: float
    n: int
    confidence: float

    @property
    def resolved(self) -> bool:
        """True when the interval excludes 0: only then may "a < b" or "a > b" be claimed."""
        return bool(self.n > 0 and (self.hi < 0.0 or self.lo > 0.0))

    @property
    def verdict(self) -> str:
        """``"a < b"``, ``"a > b"`` or ``"not resolved at N frames"``."""
        if not self.resolved:
            return f"not resolved at {self.n} frames"
        return "a < b" if self.hi < 0.0 else "a > b"

    def relative_to(self, reference: float) -> tuple[float, float, float]:
        """``(mean, lo, hi)`` as fractions of ``reference`` (e.g. the baseline's mean)."""
        return self.mean / reference, self.lo / reference, self.hi / reference


def paired_bootstrap(
    a: ArrayLike,
    b: ArrayLike,
    *,
    confidence: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
) -> PairedDifference:
    """Paired bootstrap of the mean per-frame difference ``a − b``.

    With ``d_i = a_i − b_i`` over the ``n`` frames where both are finite, each of ``n_boot``
    resamples draws ``n`` frame indices with replacement (from ``numpy.random.default_rng(seed)``,
    as :func:`aggregate` does) and takes the mean of ``d`` over them; the interval is the
    ``(1 ± confidence)/2`` percentiles of those means (numpy's linear interpolation). Pairing
    removes the frame-to-frame variation both methods share, which is what makes small
    differences between calibration methods decidable at tens of frames.

    Parameters
    ----------
    a, b : array_like of shape (n,), float
        One value per frame (e.g. AbsRel of two methods on the same frames, in the same order).
    confidence : float in (0, 1), default 0.95
    n_boot : int ≥ 1, default 2000
    seed : int, default 0

    Returns
    -------
    PairedDifference
        NaN mean and bounds (and ``n = 0``) when no frame has both values.

    Examples
    --------
    >>> diff = paired_bootstrap([0.10, 0.20, 0.15, 0.12], [0.12, 0.23, 0.16, 0.15])
    >>> round(diff.mean, 4), diff.resolved
    (-0.0225, True)
    """
    check_range(confidence, name="confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    check_range(n_boot, name="n_boot", low=1)
    av = np.asarray(a, dtype=np.float64).ravel()
    bv = np.asarray(b, dtype=np.float64).ravel()
    if av.shape != bv.shape:
        raise RsdInputError(
            f"paired_bootstrap: a and b need one value per frame each, got {av.size} and {bv.size}"
        )
    d = av - bv
    d = d[np.isfinite(d)]
    if d.size == 0:
        return PairedDifference(math.nan, math.nan, math.nan, 0, float(confidence))
    lo, hi = _bootstrap_interval(
        d[:, None], confidence=float(confidence), n_boot=int(n_boot), seed=seed
    )
    return PairedDifference(
        float(d.mean()), float(lo[0]), float(hi[0]), int(d.size), float(confidence)
    )
