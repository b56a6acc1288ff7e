"""The Student-t interval of a few paired benchmark measurements (shared by the bench scripts).

A handful of alternating runs (3–10 pairs) is too few for a bootstrap; the mean of the per-pair
differences or ratios with a two-sided 95 % t-interval is what those scripts report.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence


def t_interval(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float]:
    """``(mean, half width)`` of the two-sided ``confidence`` t-interval of ``values``; the half
    width is 0.0 for fewer than two values (no interval)."""
    mean = statistics.fmean(values)
    if len(values) < 2:
        return mean, 0.0
    from scipy.stats import t

    q = float(t.ppf(0.5 + confidence / 2, len(values) - 1))
    return mean, q * statistics.stdev(values) / len(values) ** 0.5
