"""The point a pixel keeps: lowest priority, then nearest, then first given (a stable sort's pick)."""

from __future__ import annotations

import numpy as np
import pytest

from rsd.camera import Camera
from rsd.sensors.projection import (
    depth_spread,
    pixel_of,
    project_points,
    project_with_spread,
)


def _sorted_pick(
    points: np.ndarray, cam: Camera, priority: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """The definition: sort the in-image points stably by (pixel, priority, depth), keep the first
    of each pixel (what rsd computed with a three-key lexsort before)."""
    h, w = cam.shape
    x, y, z = cam.project(points)
    u, v = pixel_of(x, "kitti"), pixel_of(y, "kitti")
    idx = np.flatnonzero((z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h))
    flat = v[idx] * w + u[idx]
    keys = (z[idx], flat) if priority is None else (z[idx], priority[idx], flat)
    order = np.lexsort(keys)
    flat_sorted = flat[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = flat_sorted[1:] != flat_sorted[:-1]
    depth = np.zeros(h * w, np.float32)
    winner = np.full(h * w, -1, np.int64)
    depth[flat_sorted[first]] = z[idx[order[first]]].astype(np.float32)
    winner[flat_sorted[first]] = idx[order[first]]
    return depth.reshape(h, w), winner.reshape(h, w)


@pytest.mark.parametrize("with_priority", [False, True])
def test_each_pixel_keeps_the_point_a_stable_sort_puts_first(with_priority: bool) -> None:
    cam = Camera(fx=20.0, fy=20.0, cx=8.0, cy=6.0, width=16, height=12)
    rng = np.random.default_rng(3)
    n = 4000  # ~20 points per pixel, many of them tied
    pts = (
        np.column_stack([rng.uniform(-0.45, 0.45, n), rng.uniform(-0.35, 0.35, n), np.ones(n)])
        * rng.choice([2.0, 3.0, 5.0], n)[:, None]
    )  # three depths only: ties in depth on a pixel
    pts[::7] = pts[1::7][: len(pts[::7])]  # exact duplicates: ties in everything
    pts[5] = (0.0, 0.0, -1.0)  # behind the camera
    priority = rng.integers(0, 3, n) if with_priority else None
    depth, winner = project_points(pts, cam, priority=priority)
    want_depth, want_winner = _sorted_pick(pts, cam, priority)
    np.testing.assert_array_equal(winner, want_winner)
    np.testing.assert_array_equal(depth, want_depth)
    both = project_with_spread(pts, cam, priority=priority)
    np.testing.assert_array_equal(both[0], depth)
    np.testing.assert_array_equal(both[1], winner)
    np.testing.assert_array_equal(both[2], depth_spread(pts, cam))


def test_no_point_in_the_image_gives_an_empty_map() -> None:
    cam = Camera(fx=20.0, fy=20.0, cx=8.0, cy=6.0, width=16, height=12)
    depth, winner, spread = project_with_spread(np.array([[0.0, 0.0, -2.0]]), cam)
    assert not depth.any() and (winner == -1).all() and not spread.any()
