"""Aggregation of stored per-frame values: the mean over frames and its bootstrap interval.

This reads results, it does not compute a metric: every input value is a per-frame metric the
runner stored. The mean over frames is the KITTI protocol's aggregate (rsd.metrics).

Interval: the percentile bootstrap of the mean (Efron & Tibshirani, *An Introduction to the
Bootstrap*, 1993, ch. 13). Draw ``n_resamples`` samples of the n frames with replacement, take
each sample's mean, and report the (1 − level)/2 and (1 + level)/2 quantiles of those means. The
generator is seeded, so the same values give the same interval on every run. The computation
is :func:`rsd.metrics.aggregate`'s, so the report's intervals are those of the rest of rsd.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from rsd.metrics import aggregate

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "CONFIDENCE",
    "Summary",
    "cached_summaries",
    "summarize",
]

BOOTSTRAP_RESAMPLES = 1000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Summary:
    """Mean over frames of one metric, its bootstrap interval and how many frames went in.

    ``n_undefined`` counts frames whose stored value was NULL (the metric was undefined there);
    they are left out of the mean.
    """

    mean: float
    low: float
    high: float
    n: int
    n_undefined: int = 0


def summarize(
    values: Sequence[float | None],
    *,
    n_resamples: int = BOOTSTRAP_RESAMPLES,
    level: float = CONFIDENCE,
    seed: int = BOOTSTRAP_SEED,
) -> Summary | None:
    """Mean and percentile-bootstrap interval of per-frame values.

    Parameters
    ----------
    values : sequence of float or None
        One stored value per frame; ``None`` (SQL NULL) and non-finite values are left out and
        counted in ``n_undefined``.
    n_resamples : int
        Bootstrap resamples (default 1000).
    level : float
        Coverage of the interval, in (0, 1) (default 0.95).
    seed : int
        Seed of the resampling generator (default 0).

    Returns
    -------
    Summary or None
        ``None`` when no frame has a defined value. With a single frame the interval is the
        value itself (one frame gives no spread to resample).
    """
    defined = [float(v) for v in values if v is not None and math.isfinite(v)]
    undefined = len(values) - len(defined)
    if not defined:
        return None
    key = None
    if _CACHE is not None:
        key = hashlib.sha256(repr((defined, n_resamples, level, seed)).encode("ascii")).hexdigest()[
            :32
        ]
        hit = _CACHE[0].get(key)
        if isinstance(hit, list) and len(hit) == 4:
            _CACHE[1][key] = hit
            return Summary(float(hit[0]), float(hit[1]), float(hit[2]), int(hit[3]), undefined)
    # rsd.metrics.aggregate skips frames with n_valid == 0; every value passed here is defined.
    agg = aggregate(
        [{"value": v, "n_valid": 1} for v in defined],
        confidence=level,
        n_boot=n_resamples,
        seed=seed,
        keys=("value",),
    )
    low, high = agg["value_ci"]
    out = Summary(float(agg["value"]), float(low), float(high), int(agg["n_frames"]), undefined)
    if _CACHE is not None and key is not None:
        _CACHE[1][key] = [out.mean, out.low, out.high, out.n]
    return out


_CACHE: tuple[dict[str, object], dict[str, object]] | None = None  # (loaded, used in this build)


@contextlib.contextmanager
def cached_summaries(path: Path | None) -> Iterator[None]:
    """Within the block, :func:`summarize` reuses the intervals stored in the JSON file ``path``
    (keyed by a hash of the values and the bootstrap options); on leaving, the file keeps the
    intervals this block used, old and new.

    The cache only skips resampling the same values again: a hit is the interval the same
    seeded bootstrap gave. ``None``, an unreadable file or a nested use computes everything.
    """
    global _CACHE
    if path is None or _CACHE is not None:
        yield
        return
    try:
        loaded = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        loaded = {}
    _CACHE = (loaded if isinstance(loaded, dict) else {}, {})
    try:
        yield
        used = _CACHE[1]
        if used != _CACHE[0]:
            from rsd.io import write_bytes_atomic

            with contextlib.suppress(OSError):
                path.parent.mkdir(parents=True, exist_ok=True)
                write_bytes_atomic(path, json.dumps(used, sort_keys=True).encode("utf-8"))
    finally:
        _CACHE = None
