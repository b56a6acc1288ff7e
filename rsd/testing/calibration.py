"""Calibration data with known answers: points on a line with outliers, a road frame with a known affine map."""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

__all__ = ["CalibrationFrame", "make_affine_points", "make_calibration_frame"]


def make_affine_points(
    n: int,
    *,
    scale: float = 2.5,
    shift: float = 1.5,
    outlier_fraction: float = 0.0,
    outlier_offset: float = 50.0,
    noise: float = 0.0,
    seed: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Points on ``y = scale·x + shift`` with gross outliers at known indices.

    ``x`` is uniform in [1, 20]. The first ``round(outlier_fraction·n)`` points after a seeded
    permutation are outliers: ``y`` moved by ``±outlier_offset·(1 + U[0, 1))``, i.e. at least
    ``outlier_offset`` away from the line. ``noise`` adds Gaussian noise (sigma, y units) to inliers.

    Returns
    -------
    x, y : ndarray of shape (n,), float64
    is_outlier : ndarray of shape (n,), bool
    """
    rng = np.random.default_rng(seed)
    x = rng.uniform(1.0, 20.0, n)
    y = scale * x + shift
    if noise:
        y = y + rng.normal(0.0, noise, n)
    is_outlier = np.zeros(n, dtype=bool)
    idx = rng.permutation(n)[: round(outlier_fraction * n)]
    is_outlier[idx] = True
    sign = rng.choice([-1.0, 1.0], size=idx.size)
    y[idx] += sign * outlier_offset * (1.0 + rng.random(idx.size))
    return x, y, is_outlier


@dataclass(frozen=True)
class CalibrationFrame:
    """A synthetic road frame for calibration.

    Attributes
    ----------
    true_depth : ndarray (H, W), float32, metres
    metric : ndarray (H, W), float32, metres — metric teacher: noisy, with biased regions
    relative : ndarray (H, W), float32 — exactly affine in depth (``space="depth"``) or in inverse
        depth (``space="disparity"``) of ``true_depth``, up to ``relative_noise``
    scale, shift : float — the true map ``target = scale·relative + shift``
    outliers : ndarray (H, W), bool — pixels where the metric teacher is grossly biased
    """

    true_depth: np.ndarray
    metric: np.ndarray
    relative: np.ndarray
    scale: float
    shift: float
    outliers: np.ndarray


def make_calibration_frame(
    *,
    height: int = 375,
    width: int = 1242,
    space: str = "depth",
    scale: float | None = None,
    shift: float | None = None,
    metric_noise: float = 0.03,
    relative_noise: float = 0.0,
    outlier_fraction: float = 0.15,
    seed: int = 0,
) -> CalibrationFrame:
    """A KITTI-like frame: a flat road below the horizon, building facades and far background above.

    The road is seen at ``z = fy·1.65 / (v + 0.5 - cy)`` (camera 1.65 m up, KITTI intrinsics
    scaled to ``height``); facades are piecewise-constant per column block (8–50 m), the
    background above them 80 m. The metric teacher is ``z·(1 + metric_noise·N(0, 1))`` plus
    rectangles (``outlier_fraction`` of the pixels) scaled by U(0.6, 1.4). Depth is clipped to
    [1, 80] m.
    """
    rng = np.random.default_rng(seed)
    fy = 721.5377 * height / 375.0
    cy = 172.8540 * height / 375.0
    v = np.arange(height, dtype=np.float64)[:, None] + 0.5
    with np.errstate(divide="ignore"):
        road = np.where(v > cy, fy * 1.65 / (v - cy), np.inf)
    depth = np.broadcast_to(road, (height, width)).copy()
    blocks = np.maximum(1, width // 60)
    edges = np.linspace(0, width, blocks + 1).astype(int)
    horizon = int(cy)
    for a, b in pairwise(edges):
        facade = rng.uniform(8.0, 50.0)
        top = int(rng.uniform(0.1, 0.9) * horizon)
        region = depth[:, a:b]
        region[np.minimum(region, np.inf) > facade] = facade  # the facade occludes what is behind
        region[:top][region[:top] >= facade] = 80.0
    depth = np.clip(depth, 1.0, 80.0)
    metric = depth * (1.0 + metric_noise * rng.standard_normal(depth.shape))
    outliers = np.zeros(depth.shape, dtype=bool)
    target_count = outlier_fraction * depth.size
    while outliers.sum() < target_count:
        h = int(rng.integers(max(1, height // 20), max(2, height // 4)))
        w = int(rng.integers(max(1, width // 40), max(2, width // 8)))
        r0, c0 = int(rng.integers(0, height - h + 1)), int(rng.integers(0, width - w + 1))
        outliers[r0 : r0 + h, c0 : c0 + w] = True
        metric[r0 : r0 + h, c0 : c0 + w] = depth[r0 : r0 + h, c0 : c0 + w] * rng.uniform(0.6, 1.4)
    metric = np.clip(metric, 0.5, 90.0)
    if space == "depth":
        scale = 20.0 if scale is None else scale
        shift = 2.0 if shift is None else shift
        relative = (depth - shift) / scale
    else:
        scale = 0.05 if scale is None else scale
        shift = 0.002 if shift is None else shift
        relative = (1.0 / depth - shift) / scale
    if relative_noise:
        relative = relative + relative_noise * rng.standard_normal(relative.shape)
    return CalibrationFrame(
        depth.astype(np.float32),
        metric.astype(np.float32),
        relative.astype(np.float32),
        float(scale),
        float(shift),
        outliers,
    )
