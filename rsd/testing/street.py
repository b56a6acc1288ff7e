"""Analytic ray casters (:class:`rsd.render.raycast.RayCaster`) and a synthetic street, for the
rsd.sensors and rsd.teachers tests (and ``bench/fit_*_teacher.py --synthetic``); the flat road depth
of :func:`road_depth`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "AnalyticCaster",
    "render_depth_semantics",
    "road_caster",
    "road_depth",
    "step_caster",
    "street_caster",
    "street_frames",
]


class AnalyticCaster:
    """A RayCaster over infinite planes and axis-aligned boxes, exact to float64.

    ``planes``: ``(point, normal, class_id, albedo)``; a plane is hit from either side.
    ``boxes``: ``(lo, hi, class_id, albedo)`` with ``lo``/``hi`` the min/max world corners; rays
    start outside every box.
    """

    def __init__(self, planes=None, boxes=None):  # type: ignore[no-untyped-def]
        self.planes = [
            (np.asarray(p, float), np.asarray(n, float) / np.linalg.norm(n), c, a)
            for p, n, c, a in planes or []
        ]
        self.boxes = [
            (np.asarray(lo, float), np.asarray(hi, float), c, a) for lo, hi, c, a in boxes or []
        ]

    def cast(self, origins, directions):  # type: ignore[no-untyped-def]
        from rsd.render.raycast import RayHits

        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        n = len(o)
        best = np.full(n, np.inf)
        cls = np.zeros(n, dtype=np.uint8)
        normal = np.zeros((n, 3))
        albedo = np.zeros(n)
        eps = 1e-9
        for point, nrm, c, a in self.planes:
            denom = d @ nrm
            with np.errstate(divide="ignore", invalid="ignore"):
                t = ((point - o) @ nrm) / denom
            ok = np.isfinite(t) & (t > eps) & (t < best)
            best[ok] = t[ok]
            cls[ok] = c
            albedo[ok] = a
            normal[ok] = nrm[None, :] * np.where(denom[ok] < 0, 1.0, -1.0)[:, None]
        with np.errstate(divide="ignore"):
            inv = [1.0 / d[:, k] for k in range(3)]
        for lo, hi, c, a in self.boxes:
            # Slab test one axis at a time (no (N, 3) temporaries: a street has hundreds of boxes).
            tmin = np.full(n, -np.inf)
            tmax = np.full(n, np.inf)
            enter_axis = np.zeros(n, dtype=np.int64)
            for k in range(3):
                with np.errstate(invalid="ignore"):
                    t1 = (lo[k] - o[:, k]) * inv[k]
                    t2 = (hi[k] - o[:, k]) * inv[k]
                near = np.nan_to_num(np.fmin(t1, t2), nan=-np.inf)
                far = np.nan_to_num(np.fmax(t1, t2), nan=np.inf)
                enter_axis[near > tmin] = k
                tmin = np.maximum(tmin, near)
                tmax = np.minimum(tmax, far)
            ok = (tmax >= tmin) & (tmin > eps) & (tmin < best)
            if not np.any(ok):
                continue
            idx = np.flatnonzero(ok)
            best[idx] = tmin[idx]
            cls[idx] = c
            albedo[idx] = a
            ax = enter_axis[idx]
            nn = np.zeros((len(idx), 3))
            nn[np.arange(len(idx)), ax] = -np.sign(d[idx, ax])
            normal[idx] = nn
        return RayHits(distance=best, class_id=cls, normal=normal, albedo=albedo)


def road_caster(*, albedo: float = 0.3, wall_x: float | None = None) -> AnalyticCaster:
    """A flat road (z = 0, class road) and optionally a vertical wall at ``x = wall_x`` (building)."""
    planes = [((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 1, albedo)]
    if wall_x is not None:
        planes.append(((wall_x, 0.0, 0.0), (-1.0, 0.0, 0.0), 3, 0.5))
    return AnalyticCaster(planes=planes)


def step_caster(*, box_x: float = 5.0, edge_y: float = 0.2, wall_x: float = 30.0) -> AnalyticCaster:
    """Road, a far wall at ``x = wall_x`` and a 6 m tall box (class vehicle, 2 m deep) whose front
    face is at ``x = box_x`` and whose right edge (world y, left positive) is at ``edge_y``,
    reaching 20 m to the left: a vertical occluding edge at a known place. A LiDAR right of the
    camera sees the wall just behind that edge, which the camera cannot."""
    caster = road_caster(wall_x=wall_x)
    caster.boxes.append(
        (np.array([box_x, edge_y, 0.0]), np.array([box_x + 2.0, edge_y + 20.0, 6.0]), 6, 0.5)
    )
    return caster


def street_caster(*, seed: int = 0, length: float = 140.0) -> AnalyticCaster:
    """A seeded synthetic street along world +x: road, kerbs, building rows with window bands,
    parked cars with glass cabins, poles, trees, open sky."""
    rng = np.random.default_rng(seed)
    planes = [((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 1, 0.12)]
    boxes = []
    half_road = float(rng.uniform(4.0, 6.0))
    for side in (-1.0, 1.0):
        y0, y1 = sorted((side * half_road, side * (half_road + 3.0)))
        boxes.append(((-10.0, y0, 0.0), (length + 40, y1, 0.15), 2, 0.35))
        x = float(rng.uniform(-5.0, 5.0))
        while x < length + 30:
            width = float(rng.uniform(8.0, 25.0))
            setback = half_road + 3.0 + float(rng.uniform(0.0, 4.0))
            height = float(rng.uniform(6.0, 22.0))
            y0, y1 = sorted((side * setback, side * (setback + 12.0)))
            boxes.append(((x, y0, 0.0), (x + width, y1, height), 3, float(rng.uniform(0.2, 0.6))))
            g0, g1 = sorted((side * setback, side * (setback - 0.05)))
            boxes.append(
                ((x + 1.0, g0, 2.0), (x + width - 1.0, g1, min(height - 1.0, 4.0)), 9, 0.1)
            )
            x += width + float(rng.uniform(0.0, 6.0))
        x = float(rng.uniform(3.0, 10.0))
        while x < length:
            if rng.random() < 0.6:  # a parked car with a glass cabin
                y0, y1 = sorted((side * (half_road - 0.3), side * (half_road - 2.1)))
                boxes.append(((x, y0, 0.2), (x + 4.2, y1, 1.0), 6, float(rng.uniform(0.03, 0.6))))
                boxes.append(((x + 1.0, y0 + 0.1, 1.0), (x + 3.2, y1 - 0.1, 1.5), 9, 0.1))
                x += 4.2 + float(rng.uniform(1.0, 8.0))
            else:
                x += float(rng.uniform(4.0, 12.0))
        x = float(rng.uniform(2.0, 15.0))
        while x < length:
            y = side * (half_road + 1.0)
            if rng.random() < 0.5:
                boxes.append(((x, y - 0.1, 0.0), (x + 0.2, y + 0.1, 6.0), 5, 0.4))
            else:
                boxes.append(((x - 0.2, y - 0.2, 0.0), (x + 0.2, y + 0.2, 2.5), 4, 0.2))
                boxes.append(((x - 1.5, y - 1.5, 2.5), (x + 1.5, y + 1.5, 5.5), 4, 0.15))
            x += float(rng.uniform(8.0, 25.0))
    return AnalyticCaster(planes=planes, boxes=boxes)


def render_depth_semantics(caster, camera, world_from_cam):  # type: ignore[no-untyped-def]
    """Exact z-depth (H, W) float32 (0 = sky) and class ids (H, W) uint8 at every pixel centre."""
    dirs = camera.pixel_directions().reshape(-1, 3)
    norm = np.linalg.norm(dirs, axis=1)
    pose = np.asarray(world_from_cam, dtype=np.float64)
    dirs_w = (dirs / norm[:, None]) @ pose[:3, :3].T
    hits = caster.cast(np.broadcast_to(pose[:3, 3], dirs_w.shape).copy(), dirs_w)
    depth = np.where(np.isfinite(hits.distance), hits.distance / norm, 0.0).reshape(camera.shape)
    return depth.astype(np.float32), np.asarray(hits.class_id, dtype=np.uint8).reshape(camera.shape)


def street_frames(
    n: int = 4, *, seed: int = 0, width: int = 1242, height: int = 375, step: float = 1.0
):  # type: ignore[no-untyped-def]
    """``n`` frames ``step`` metres apart down :func:`street_caster` ``(seed)``.

    Returns ``(camera, caster, poses, depths, semantics)``: the camera (KITTI K scaled to the
    size), the scene, ``world_from_cam`` (4×4) per frame, exact depth and class maps per frame.
    """
    from rsd.camera import CAMERA_HEIGHT, Camera, world_from_cam_pose

    camera = Camera.kitti(width, height)
    caster = street_caster(seed=seed)
    poses = [world_from_cam_pose((i * step, 0.0, CAMERA_HEIGHT)) for i in range(n)]
    depths, labels = zip(*(render_depth_semantics(caster, camera, p) for p in poses))
    return camera, caster, poses, list(depths), list(labels)


def road_depth(
    shape: tuple[int, int] = (375, 1242), *, seed: int = 0, sky_rows: float = 0.35
) -> NDArray[np.float32]:
    """Dense z-depth of a flat road seen by a level camera, 0 (sky) above the horizon.

    Rows below the horizon get ``z = fy·h / (v + 0.5 - horizon)`` (KITTI-like fy scaled to the
    height, h = 1.65 m), capped at 120 m, times a seeded multiplicative texture in [0.95, 1.05].
    """
    height, width = shape
    rng = np.random.default_rng(seed)
    horizon = sky_rows * height
    fy = 721.5377 * height / 375.0
    rows = np.arange(height, dtype=np.float64)[:, None] + 0.5 - horizon
    z = np.where(rows > 0, fy * 1.65 / np.maximum(rows, 1e-9), 0.0)
    z = np.minimum(z, 120.0) * np.ones((1, width))
    z *= rng.uniform(0.95, 1.05, size=shape)
    z[: int(np.ceil(horizon))] = 0.0
    return z.astype(np.float32)
