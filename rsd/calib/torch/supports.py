"""Torch support kernels of the batched calibration: which pixels each frame's fit may use.

:data:`TORCH_SUPPORTS` implements the strategies of :data:`rsd.calib.SUPPORTS` on (B, H, W)
tensors; :func:`percentile_bounds` is ``numpy.percentile`` of a float32 tensor, exactly, with the
numpy engine's bracketing and float bounds (:mod:`rsd.calib.support`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from rsd._registry import Registry
from rsd.calib.support import (
    bracket_indices,
    float_bounds,
    lerp_percentile,
    percentile_ranks,
    subsample_step,
)

__all__ = ["TORCH_SUPPORTS", "TorchSupportFn", "percentile_bounds"]


def _order_statistics(values: torch.Tensor, groups: list[list[int]]) -> dict[int, float]:
    """Exact ``k``-th smallest values of a 1-D tensor, bracketed as :func:`rsd.calib.support.percentiles`.

    A bracket the counts do not confirm falls back to a full sort.
    """
    n = int(values.shape[0])
    stats: dict[int, float] = {}
    full: torch.Tensor | None = None
    step = subsample_step(n)
    if step is None:
        full = torch.sort(values).values
    else:
        sub = torch.sort(values[::step]).values
        m = int(sub.shape[0])
        for group in groups:
            found = bracket_indices(n, m, group)
            if found is not None:
                lo, hi = sub[found[0]], sub[found[1]]
                below = int(torch.count_nonzero(values < lo))
                inside = values[(values >= lo) & (values <= hi)]
                if below <= min(group) and max(group) < below + int(inside.shape[0]):
                    srt = torch.sort(inside).values
                    for k in group:
                        stats[k] = float(srt[k - below])
                    continue
            if full is None:
                full = torch.sort(values).values
    if full is not None:
        for group in groups:
            for k in group:
                stats.setdefault(k, float(full[k]))
    return stats


def percentile_bounds(values: torch.Tensor, low: float, high: float) -> tuple[float, float]:
    """``numpy.percentile(values, (low, high))`` (linear) of a 1-D float32 tensor, exactly."""
    pos, groups = percentile_ranks(int(values.shape[0]), (low, high))
    stats = _order_statistics(values, groups)
    p_low, p_high = (lerp_percentile(stats[g[0]], stats[g[1]], p) for p, g in zip(pos, groups))
    return p_low, p_high


TorchSupportFn = Callable[[torch.Tensor, torch.Tensor, float, float], torch.Tensor]


def _support_all(
    metric: torch.Tensor, valid: torch.Tensor, low: float, high: float
) -> torch.Tensor:
    return valid


def _support_percentile(
    metric: torch.Tensor, valid: torch.Tensor, low: float, high: float
) -> torch.Tensor:
    """Per frame of (B, H, W): valid pixels ``<= p_low`` or ``>= p_high`` of the frame's valid depths."""
    support = torch.zeros_like(valid)
    f32 = np.dtype(np.float32)
    for i in range(metric.shape[0]):
        values = metric[i][valid[i]]
        if values.numel() == 0:
            continue
        lo, hi = float_bounds(*percentile_bounds(values, low, high), f32)
        support[i] = ((metric[i] <= float(lo)) | (metric[i] >= float(hi))) & valid[i]
    return support


#: Torch support kernels by the :data:`rsd.calib.SUPPORTS` name they implement:
#: ``fn(metric (B, H, W), valid (B, H, W) bool, low, high) -> (B, H, W) bool``.
TORCH_SUPPORTS: Registry[TorchSupportFn] = Registry("batched support strategy")
TORCH_SUPPORTS.register("all", _support_all, summary="every valid pixel")
TORCH_SUPPORTS.register(
    "percentile", _support_percentile, summary="valid pixels <= p_low or >= p_high"
)
