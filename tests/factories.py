"""Synthetic data factories shared by the test suite (append new factories; keep existing ones)."""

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


# ---------------------------------------------------------------------------------------------
# Analytic ray casters (rsd.render.raycast.RayCaster) and a synthetic street, for the
# rsd.sensors and rsd.teachers tests (and bench/fit_*_teacher.py --synthetic).


class AnalyticCaster:
    """A RayCaster over infinite planes and axis-aligned boxes, exact to float64.

    ``planes``: ``(point, normal, class_id, albedo)``; a plane is hit from either side.
    ``boxes``: ``(lo, hi, class_id, albedo)`` with ``lo``/``hi`` the min/max world corners; rays
    start outside every box.
    """

    def __init__(self, planes=None, boxes=None):  # type: ignore[no-untyped-def]
        self.planes = [(np.asarray(p, float), np.asarray(n, float) / np.linalg.norm(n), c, a) for p, n, c, a in planes or []]
        self.boxes = [(np.asarray(lo, float), np.asarray(hi, float), c, a) for lo, hi, c, a in boxes or []]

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
    caster.boxes.append((np.array([box_x, edge_y, 0.0]), np.array([box_x + 2.0, edge_y + 20.0, 6.0]), 6, 0.5))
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
            boxes.append(((x + 1.0, g0, 2.0), (x + width - 1.0, g1, min(height - 1.0, 4.0)), 9, 0.1))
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


def street_frames(n: int = 4, *, seed: int = 0, width: int = 1242, height: int = 375, step: float = 1.0):  # type: ignore[no-untyped-def]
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


# --- depth maps and files for rsd.metrics / rsd.io / CLI tests -------------------------------


def road_depth(shape: tuple[int, int] = (375, 1242), *, seed: int = 0, sky_rows: float = 0.35) -> NDArray[np.float32]:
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


def sparse_lidar(depth: NDArray[np.floating], *, density: float = 0.05, seed: int = 0) -> NDArray[np.float32]:
    """Keep a seeded random ``density`` fraction of the pixels of ``depth``; zero the rest."""
    keep = np.random.default_rng(seed).random(depth.shape) < density
    return np.where(keep, depth, 0.0).astype(np.float32)


def relative_inverse_depth(depth: NDArray[np.floating], *, scale: float = 0.5, shift: float = 0.005) -> NDArray[np.float32]:
    """Relative-teacher output affine in inverse depth: ``1/z = scale·rel + shift`` exactly.

    Pixels with ``z = 0`` (sky) get ``rel = 0``.
    """
    inv = np.divide(1.0, depth, out=np.zeros(depth.shape, dtype=np.float64), where=depth > 0)
    return np.where(depth > 0, (inv - shift) / scale, 0.0).astype(np.float32)


def write_depth_folder(folder, frames, *, ext=".npy", **write_options):  # type: ignore[no-untyped-def]
    """Write each ``name -> depth`` of the dict ``frames`` to ``folder/name{ext}`` (rsd.io.write_depth)."""
    from pathlib import Path

    from rsd.io import write_depth

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    for name, depth in frames.items():
        write_depth(out / f"{name}{ext}", depth, **write_options)
    return out


# --- student (rsd.student): frames whose depth can be read from their appearance -------------


def student_frames(
    count: int, *, shape: tuple[int, int] = (32, 96), seed: int = 0, max_depth: float = 80.0
) -> list[tuple[NDArray[np.uint8], NDArray[np.float32]]]:
    """Synthetic road frames whose depth can be inferred from their appearance: ``(rgb, depth)``.

    A level pinhole camera (KITTI-like focal length scaled to ``shape``, 1.65 m high, horizon
    jittered by a few rows per frame) sees a flat ground plane with a 1 m world-space checker
    texture, 1–3 fronto-parallel boards standing on it (6–35 m away, vertical stripes of 0.5 m
    period, random colours) and a sky. Colour fades towards the haze colour with distance
    (``exp(-z / 60)``), and the texture's image frequency grows with depth, so appearance encodes
    depth. RGB is supersampled 2×2 with seeded noise; depth is z at each pixel centre, metres,
    0 for sky and beyond ``max_depth``.
    """
    height, width = shape
    rng = np.random.default_rng(seed)
    fx = 721.5377 * width / 1242.0
    fy = 721.5377 * height / 375.0
    cam_h = 1.65
    haze = np.array([0.70, 0.78, 0.88])
    frames = []
    for _ in range(count):
        cx = 0.49 * width
        cy = 0.46 * height + rng.uniform(-1.5, 1.5) * height / 32.0
        ground = rng.uniform(0.25, 0.45) * np.array([1.0, 1.0, 1.0]) + rng.uniform(-0.05, 0.05, 3)
        boards = []
        for _ in range(int(rng.integers(1, 4))):
            z = float(rng.uniform(6.0, 35.0))
            x = float(rng.uniform(-7.0, 7.0))
            w = float(rng.uniform(1.5, 3.0))
            h = float(rng.uniform(1.5, 3.5))
            boards.append((z, x - w / 2, x + w / 2, cam_h - h, rng.uniform(0.2, 0.9, 3)))

        scene = (fx, fy, cx, cy, cam_h, height, ground, boards, haze)
        vv, uu = np.mgrid[0:height, 0:width].astype(np.float64)
        z, _ = _cast_student_scene(uu + 0.5, vv + 0.5, scene)
        rgb = np.zeros((height, width, 3))
        for du in (0.25, 0.75):
            for dv in (0.25, 0.75):
                rgb += _cast_student_scene(uu + du, vv + dv, scene)[1] / 4.0
        rgb8 = np.clip(rgb * 255.0 + rng.normal(0.0, 3.0, rgb.shape), 0, 255).round().astype(np.uint8)
        depth = np.where(np.isfinite(z) & (z <= max_depth), z, 0.0).astype(np.float32)
        frames.append((rgb8, depth))
    return frames


def corrupt_depth_labels(depth: NDArray[np.floating], *, seed: int = 0) -> NDArray[np.float32]:
    """Heavily corrupted labels: the valid depths of ``depth`` shuffled over its valid pixels.

    The label keeps the frame's depth distribution and valid mask but loses all structure, so a
    student trained on it can only learn a depth histogram.
    """
    rng = np.random.default_rng(seed)
    out = np.asarray(depth, dtype=np.float32).copy()
    valid = out > 0
    out[valid] = rng.permutation(out[valid])
    return out


def _cast_student_scene(u, v, scene):  # type: ignore[no-untyped-def]
    """Depth and colour of the rays through image points (u, v) of a :func:`student_frames` scene."""
    fx, fy, cx, cy, cam_h, height, ground, boards, haze = scene
    a = (u - cx) / fx
    b = (v - cy) / fy
    with np.errstate(divide="ignore"):
        z = np.where(b > 1e-9, cam_h / np.where(b > 1e-9, b, 1.0), np.inf)
    gz = np.where(np.isfinite(z), z, 0.0)
    checker = (np.floor(a * gz) + np.floor(gz)) % 2
    colour = ground * (0.75 + 0.5 * checker)[..., None]
    for bz, x0, x1, y0, bcol in boards:
        bx, by = a * bz, b * bz
        hit = (bx >= x0) & (bx <= x1) & (by >= y0) & (by <= cam_h) & (bz < z)
        stripes = 0.7 + 0.3 * ((np.floor(bx / 0.5) % 2) * 2 - 1)[..., None]
        colour = np.where(hit[..., None], bcol * stripes, colour)
        z = np.where(hit, bz, z)
    fade = np.exp(-np.where(np.isfinite(z), z, 1e9) / 60.0)[..., None]
    sky = haze - 0.25 * np.clip((cy - v) / height, 0.0, 1.0)[..., None] * np.array([0.6, 0.4, 0.0])
    colour = np.where(np.isfinite(z)[..., None], fade * colour + (1 - fade) * haze, sky)
    return z, colour


# -- rendering (issue 3): tiny procedural scenes with known answers ------------------------------


def make_box_scene(boxes, *, speed: float = 0.0, frames: int = 1):  # type: ignore[no-untyped-def]
    """A :class:`rsd.scene.Scene` of axis-aligned boxes ``[(lo, hi, class_id), ...]`` (world metres).

    The camera is the scene's default drive: 1.65 m above the road at the origin, looking along +x,
    moving at ``speed`` m/s.
    """
    from rsd.scene.materials import Material
    from rsd.scene.scene import Scene, SceneObject
    from rsd.scene.shapes import box

    grey = Material("grey", color=(0.5, 0.5, 0.5), pattern="concrete", texture_seed=1)
    objects = [SceneObject(f"box{k}", box(lo, hi), int(cls), grey) for k, (lo, hi, cls) in enumerate(boxes)]
    return Scene(recipe_name="test", seed=0, objects=objects, frames=frames, fps=10.0, speed=speed)


def make_wall_scene(distance: float = 10.0):  # type: ignore[no-untyped-def]
    """A fronto-parallel wall (class 3) ``distance`` metres in front of the camera, filling the view."""
    return make_box_scene([((distance, -500.0, -500.0), (distance + 1.0, 500.0, 500.0), 3)])


def make_flat_road_scene(length: float = 2000.0):  # type: ignore[no-untyped-def]
    """An infinite-looking flat road (class 1, top face z = 0) in front of and around the camera."""
    return make_box_scene([((-10.0, -1000.0, -1.0), (length, 1000.0, 0.0), 1)])


# --- results store (rsd.report): a small synthetic store written with rsd/bench/schema.sql ----

_TASK_INSERT = ("INSERT INTO tasks (key, stage, label, status, error, wall_s, worker, run_id, finished_at) "
                "VALUES (?,?,?,?,?,?,?,?,?)")
REPORT_METHODS = ("baseline", "mse", "masked_mse", "ransac", "masked_ransac")
# Mean AbsRel at 0 % outliers and its growth per unit outlier rate, per method (baseline flat).
_REPORT_ABS_REL = {"baseline": (0.17, 0.0), "mse": (0.15, 1.2), "masked_mse": (0.134, 0.9),
                   "ransac": (0.152, 0.25), "masked_ransac": (0.13, 0.2)}


def make_results_store(  # type: ignore[no-untyped-def]
    results_dir,
    *,
    methods=REPORT_METHODS,
    spaces=("depth", "disparity"),
    n_frames: int = 6,
    gts=("exact", "lidar_raw"),
    outlier_models=("uniform",),
    outlier_rates=(0.1, 0.3, 0.6),
    classes=("road", "vehicle", "glass"),
    bands=((0, 10), (10, 30), (30, 80)),
    students=("baseline", "masked_ransac"),
    artifact_frames: int = 3,
    failed_frames=(),
    failed_student: bool = False,
    configured_methods=None,
    kitti_frames: int = 0,
    baseline_space: str = "-",
    size=(24, 64),
    seed: int = 0,
):
    """Write ``results_dir/results.sqlite`` (+ artifact files) the way ``rsd bench run`` would.

    Per-frame metric values follow a known pattern: AbsRel of method m at outlier rate r is
    ``a0[m]·(1 + g[m]·r)`` times a seeded per-frame factor in [0.8, 1.2] (``_REPORT_ABS_REL``);
    δ1 = 1 − 1.5·AbsRel, δ2 = 1 − 0.4·AbsRel, δ3 = 1 − 0.1·AbsRel, RMSE = 25·AbsRel,
    RMSE log = 1.2·AbsRel, SqRel = 3·AbsRel². Against LiDAR, mse and ransac swap values (so exact
    depth and LiDAR disagree on their ranking). Class 'glass' is NULL (undefined) on frame 0.
    Frames in ``failed_frames`` (indices) get a failed pseudo_labels task, failed calibrations
    and no non-baseline metric rows. ``configured_methods`` (default: ``methods``) is what the
    run's config names. Returns the results directory as a Path.
    """
    import json
    import sqlite3
    from pathlib import Path

    from PIL import Image

    root = Path(results_dir)
    root.mkdir(parents=True, exist_ok=True)
    schema = (Path(__file__).resolve().parents[1] / "rsd" / "bench" / "schema.sql").read_text()
    conn = sqlite3.connect(root / "results.sqlite")
    conn.executescript(schema)
    rng = np.random.default_rng(seed)
    h, w = size
    run_id = "20261213T000000Z-test00"
    config = {
        "name": "test-suite",
        "recipes": [{"name": "urban", "seed": 7, "frames": n_frames}],
        "calibration": {"methods": list(configured_methods or methods), "spaces": list(spaces)},
        "outliers": {"models": list(outlier_models), "rates": list(outlier_rates)},
    }
    env = {"commit": "abc1234", "rsd": "0.1.0", "numpy": np.__version__, "mitsuba variant": "scalar_rgb",
           "torch device": "cpu", "host": "testhost", "workers": 2}
    conn.execute("INSERT INTO meta (key, value) VALUES ('schema_version', '2')")
    conn.execute(
        "INSERT INTO runs (run_id, suite, suite_hash, command, config_json, env_json, started_at, "
        "finished_at, status) VALUES (?,?,?,?,?,?,?,?,?)",
        (run_id, "test-suite", "deadbeef", "rsd bench run test-suite", json.dumps(config),
         json.dumps(env), "2026-12-13T00:00:00Z", "2026-12-13T00:01:00Z", "done"),
    )
    for stage, n, wall in (("render", n_frames, 12.5), ("pseudo_labels", n_frames * len(methods), 3.25),
                           ("evaluation", n_frames, 1.5)):
        conn.execute("INSERT INTO stage_timings (run_id, stage, n_tasks, wall_s) VALUES (?,?,?,?)",
                     (run_id, stage, n, wall))
    settings = [("none", 0.0)] + [(m, float(r)) for m in outlier_models for r in outlier_rates]
    frames = [(f"urban/s7/f{i:06d}", "synthetic", i) for i in range(n_frames)]
    frames += [(f"kitti/2011_09_26_drive_0002/{i:010d}", "kitti", i) for i in range(kitti_frames)]
    metrics_rows = []
    failed_ids = {frames[i][0] for i in failed_frames}

    def values(abs_rel):  # type: ignore[no-untyped-def]
        return {"abs_rel": abs_rel, "d1": 1 - 1.5 * abs_rel, "d2": 1 - 0.4 * abs_rel,
                "d3": 1 - 0.1 * abs_rel, "rmse": 25 * abs_rel, "rmse_log": 1.2 * abs_rel,
                "sq_rel": 3 * abs_rel**2, "n_valid": float(h * w // 2)}

    for fid, dataset, i in frames:
        conn.execute("INSERT INTO frames (frame_id, dataset, recipe, seed, frame_index, split, width, "
                     "height, path) VALUES (?,?,?,?,?,?,?,?,?)",
                     (fid, dataset, "urban" if dataset == "synthetic" else None, 7, i,
                      "test" if i % 2 else "train", w, h, "drives/urban_s7"))
        conn.execute(_TASK_INSERT,
                     (f"render-{fid}", "render", f"{fid} render", "done", None, 0.5, "w0", run_id, "t"))
        factor = float(rng.uniform(0.8, 1.2))
        for model, rate in settings if dataset == "synthetic" else [("none", 0.0)]:
            for method in methods:
                a0, growth = _REPORT_ABS_REL.get(method, (0.16, 0.5))
                space_list = [baseline_space] if method == "baseline" else list(spaces)
                for space in space_list:
                    failed = fid in failed_ids and method != "baseline"
                    if method != "baseline":
                        err = growth * rate * (0.5 if space == "disparity" else 1.0)
                        conn.execute(
                            "INSERT INTO calibrations (frame_id, method, space, fit_region, outlier_model, "
                            "outlier_rate, status, scale, shift, true_scale, true_shift, "
                            "inlier_fraction, n_support, n_invalidated, calib_ms, error) "
                            "VALUES (?,?,?,'uncapped',?,?,?,?,?,?,?,?,?,?,?,?)",
                            (fid, method, space, model, rate, "failed" if failed else "ok",
                             None if failed else 2.0 * (1 + err * factor), None if failed else 0.5 + err,
                             2.0, 0.5, None if failed else 1 - rate, 100, 0, 1.5,
                             "RsdError: no valid pixels" if failed else None))
                    if failed:
                        continue
                    ar = a0 * (1 + growth * rate * (0.5 if space == "disparity" else 1.0)) * factor
                    for gt in gts:
                        lidar_method = {"mse": "ransac", "ransac": "mse"}.get(method, method)
                        if gt != "exact" and lidar_method in _REPORT_ABS_REL:
                            b0, bg = _REPORT_ABS_REL[lidar_method]
                            ar_gt = 1.1 * b0 * (1 + bg * rate * (0.5 if space == "disparity" else 1.0)) * factor
                        else:
                            ar_gt = ar
                        regions = [("all", 1.0)] + [(f"class:{c}", 1.0 + 0.3 * k) for k, c in enumerate(classes)]
                        regions += [(f"band:{lo}-{hi}", 0.8 + 0.2 * k) for k, (lo, hi) in enumerate(bands)]
                        for region, mult in regions:
                            for metric, v in values(ar_gt * mult).items():
                                undefined = region == "class:glass" and i == 0
                                metrics_rows.append((fid, "pseudo_label", method, space,
                                                     "-" if method == "baseline" else "uncapped", model, rate, gt,
                                                     region, metric, None if undefined else v))
        if fid in failed_ids:
            conn.execute(_TASK_INSERT,
                         (f"pl-{fid}", "pseudo_labels", f"{fid} masked_ransac depth none 0", "failed",
                          "Traceback (most recent call last):\nRsdError: no valid pixels", 0.1, "w1", run_id, "t"))
        if dataset == "synthetic" and i % 2:  # students are evaluated on test frames
            for source in students:
                if failed_student and source == students[-1]:
                    continue
                a0 = 0.151 if source == "baseline" else 0.115
                for gt in gts:
                    for metric, v in values(a0 * factor * (1.05 if gt != "exact" else 1.0)).items():
                        metrics_rows.append((fid, "student", source, "depth", "-", "none", 0.0, gt, "all", metric, v))
    conn.executemany(
        "INSERT INTO metrics (frame_id, subject, method, space, fit_region, outlier_model, outlier_rate, gt, "
        "region, metric, value) VALUES (?,?,?,?,?,?,?,?,?,?,?)", metrics_rows)
    for k, source in enumerate(students):
        bad = failed_student and k == len(students) - 1
        conn.execute(
            "INSERT INTO students (student_id, label_source, space, preset, status, train_s, n_train, "
            "n_params, run_dir, error) VALUES (?,?,?,?,?,?,?,?,?,?)",
            (f"{source}/depth/tiny", source, "depth", "tiny", "failed" if bad else "done",
             None if bad else 42.0, n_frames // 2, 12345, f"students/{source}",
             "RuntimeError: loss is NaN" if bad else None))
    art = root / "artifacts"
    for fid, _dataset, i in frames[: min(artifact_frames, n_frames)]:
        folder = art / f"f{i:06d}"
        folder.mkdir(parents=True, exist_ok=True)
        yy, xx = np.mgrid[0:h, 0:w]
        depth = (5.0 + 60.0 * (1 - yy / h) + 2 * np.sin(xx / 5.0)).astype(np.float32)
        depth[: h // 5] = 0.0
        files = {"rgb": ("rgb.png", None)}
        Image.fromarray((np.stack([xx * 4 % 256, yy * 10 % 256, (xx + yy) % 256], -1)).astype(np.uint8)).save(
            folder / "rgb.png")
        maps = {"depth": depth, "lidar_raw": np.where(rng.random((h, w)) < 0.1, depth, 0).astype(np.float32),
                "teacher_metric": (depth * 1.1).astype(np.float32),
                "teacher_relative": np.where(depth > 0, 1 / np.maximum(depth, 1e-3), 0).astype(np.float32)}
        for method in methods:
            for space in [baseline_space] if method == "baseline" else list(spaces):
                maps[f"pseudo_label:{method}:{space}"] = (depth * (1 + 0.1 * rng.random((h, w)))).astype(np.float32)
        for kind, arr in maps.items():
            name = kind.replace(":", "_") + ".npy"
            np.save(folder / name, arr)
            files[kind] = (name, None)
        for kind, (name, _) in files.items():
            conn.execute("INSERT INTO artifacts (frame_id, kind, outlier_model, outlier_rate, path) VALUES (?,?,?,?,?)",
                         (fid, kind, "none", 0.0, f"artifacts/f{i:06d}/{name}"))
    conn.commit()
    conn.close()
    return root


# --- batched calibration (rsd.calib.torch): frames whose outliers are far from the line --------


def make_separated_outlier_frame(
    *,
    height: int = 64,
    width: int = 200,
    space: str = "depth",
    scale: float | None = None,
    shift: float | None = None,
    outlier_fraction: float = 0.02,
    noise: float = 0.01,
    invalid_fraction: float = 0.0,
    seed: int = 0,
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_]]:
    """A frame ``target = scale·relative + shift`` (+ Gaussian ``noise``) with outliers far off the line.

    The true depth is uniform in [2, 60] m per pixel; ``relative`` is exactly affine in depth
    (``space="depth"``; default scale 20, shift 2) or inverse depth (``"disparity"``; 0.05 and
    0.002, as :func:`make_calibration_frame`). ``outlier_fraction`` of the pixels (known
    indices) get a metric depth of 3–4× the truth (at least 4 m off in depth, 0.011 1/m in
    disparity: 40× and 11× the default thresholds), and ``invalid_fraction`` get metric 0.
    ``noise`` is the std of the target's noise: metres in depth space, 1e-3 1/m in disparity.

    Returns
    -------
    metric : ndarray (H, W), float32, metres, 0 = invalid
    relative : ndarray (H, W), float32
    is_outlier : ndarray (H, W), bool
    """
    rng = np.random.default_rng(seed)
    if scale is None:
        scale = 20.0 if space == "depth" else 0.05
    if shift is None:
        shift = 2.0 if space == "depth" else 0.002
    depth = rng.uniform(2.0, 60.0, (height, width))
    if space == "depth":
        relative = (depth - shift) / scale
        metric = depth + noise * rng.standard_normal(depth.shape)
    else:
        relative = (1.0 / depth - shift) / scale
        metric = 1.0 / (1.0 / depth + 1e-3 * noise * rng.standard_normal(depth.shape))
    flat = rng.permutation(depth.size)
    n_out = round(outlier_fraction * depth.size)
    is_outlier = np.zeros(depth.size, dtype=bool)
    is_outlier[flat[:n_out]] = True
    is_outlier = is_outlier.reshape(depth.shape)
    metric[is_outlier] = depth[is_outlier] * rng.uniform(3.0, 4.0, n_out)
    n_bad = round(invalid_fraction * depth.size)
    metric.reshape(-1)[rng.permutation(depth.size)[:n_bad]] = 0.0  # outliers and inliers alike
    return metric.astype(np.float32), relative.astype(np.float32), is_outlier


# --- rendered drive folders without the renderer (rsd.datasets.kitti_export, rsd kitti CLI) -----


def make_drive_folder(path, *, width: int = 96, height: int = 32, frames: int = 2, seed: int = 0, annotated: bool = False):  # type: ignore[no-untyped-def]
    """A drive folder in the documented layout (docs/dataset-layout.md), written without Mitsuba.

    Frames: a flat road below the horizon (:func:`road_depth`, sky = 0), an RGB image coding the
    pixel position and depth, semantics road/sky. ``annotated`` adds ``lidar/annotated/NNNNNN.npy``
    (:func:`sparse_lidar` of the depth, 30 % of the pixels). Returns the :class:`rsd.camera.Camera`.
    """
    from pathlib import Path

    from rsd.camera import Camera, cam_from_lidar_kitti
    from rsd.datasets.rendered import FORMAT, frame_name, write_frame
    from rsd.io import write_json_atomic

    root = Path(path)
    camera = Camera.kitti(width, height)
    rng = np.random.default_rng(seed)
    for i in range(frames):
        depth = road_depth((height, width), seed=seed + i)
        yy, xx = np.mgrid[0:height, 0:width]
        rgb = np.stack([xx * 255 // max(1, width - 1), yy * 255 // max(1, height - 1),
                        np.clip(depth * 3, 0, 255)], axis=-1).astype(np.uint8)
        rgb[..., 2] ^= rng.integers(0, 8, (height, width), dtype=np.uint8)
        write_frame(root, i, rgb, depth, np.where(depth > 0, 1, 0).astype(np.uint8))
        if annotated:
            (root / "lidar" / "annotated").mkdir(parents=True, exist_ok=True)
            np.save(root / "lidar" / "annotated" / f"{frame_name(i)}.npy", sparse_lidar(depth, density=0.3, seed=i))
    write_json_atomic(root / "dataset.json", {"format": FORMAT, "frames": frames, "size": [width, height], "seed": seed})
    write_json_atomic(root / "calib.json", {
        "camera": camera.to_dict(),
        "cam_from_lidar": cam_from_lidar_kitti().tolist(),
        "frames": [{"index": i, "name": frame_name(i), "time": 0.1 * i,
                    "world_from_cam": np.eye(4).tolist()} for i in range(frames)],
    })
    return camera


def write_street_drive(folder, *, n: int = 2, seed: int = 0, width: int = 207, height: int = 63):  # type: ignore[no-untyped-def]
    """A drive folder in the rendered layout (docs/dataset-layout.md) holding ``n`` frames of
    :func:`street_frames` (grey RGB, exact depth, semantics); readable by RenderedDrive except for
    ``scene``/``ray_caster`` (it has no recipe). Returns the folder."""
    from pathlib import Path

    from rsd.camera import cam_from_lidar_kitti
    from rsd.datasets.rendered import FORMAT, write_frame
    from rsd.io import write_json_atomic

    root = Path(folder)
    camera, _, poses, depths, labels = street_frames(n, seed=seed, width=width, height=height)
    for i in range(n):
        write_frame(root, i, np.full((height, width, 3), 128, np.uint8), depths[i], labels[i])
    write_json_atomic(root / "dataset.json", {"format": FORMAT, "frames": n, "seed": seed, "recipe": None})
    write_json_atomic(root / "calib.json", {
        "camera": camera.to_dict(),
        "cam_from_lidar": cam_from_lidar_kitti().tolist(),
        "frames": [{"index": i, "name": f"{i:06d}", "time": 0.1 * i, "world_from_cam": poses[i].tolist()} for i in range(n)],
    })
    return root


#: (width, height) of the KITTI-layout fixture of :func:`write_kitti_root`.
KITTI_FIXTURE_SIZE = (64, 24)


def write_kitti_root(  # type: ignore[no-untyped-def]
    root, frames, *, skip_relative: frozenset[int] = frozenset(), size: tuple[int, int] = KITTI_FIXTURE_SIZE
) -> None:
    """A KITTI root holding ``frames`` (:class:`rsd.datasets.kitti.KittiFrame`): calibration,
    images, annotated depth, and teacher predictions under ``predictions/metric`` (gt·1.1 with 2 %
    noise) and ``predictions/relative`` (3/gt + 0.05), skipping the relative ones of ``skip_relative``.

    ``size = (W, H)`` sets the frames' size (S_rect_02/03); ``(1242, 375)`` is full KITTI
    resolution (about 0.2 s and 5 MB per frame; bench/perf_kitti.py)."""
    from rsd.io import write_depth, write_rgb

    W, H = size
    FX, CX, CY = 721.5377 * W / 1242, 609.5593 * W / 1242, 172.854 * H / 375
    for date in {f.date for f in frames}:
        d = root / date
        d.mkdir(parents=True, exist_ok=True)
        p2 = [FX, 0, CX, 0.0, 0, FX, CY, 0.0, 0, 0, 1, 0]
        p3 = [FX, 0, CX, -0.54 * FX, 0, FX, CY, 0.0, 0, 0, 1, 0]  # the right camera, 0.54 m baseline
        (d / "calib_cam_to_cam.txt").write_text(
            f"R_rect_00: 1 0 0 0 1 0 0 0 1\nP_rect_02: {' '.join(map(str, p2))}\nS_rect_02: {W} {H}\n"
            f"P_rect_03: {' '.join(map(str, p3))}\nS_rect_03: {W} {H}\n"
        )
        (d / "calib_velo_to_cam.txt").write_text("R: 0 -1 0 0 0 -1 1 0 0\nT: 0.0 -0.08 -0.27\n")
    for i, f in enumerate(frames):
        rng = np.random.default_rng(i)
        dense = road_depth((H, W), seed=i)
        sparse = np.where(rng.random((H, W)) < 0.4, dense, 0.0).astype(np.float32)
        f.image_path(root).parent.mkdir(parents=True, exist_ok=True)
        write_rgb(f.image_path(root), rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
        gt_path = f.annotated_paths(root)[0]
        gt_path.parent.mkdir(parents=True, exist_ok=True)
        write_depth(gt_path, sparse)
        metric = np.where(dense > 0, dense * 1.1 * (1 + 0.02 * rng.standard_normal((H, W))), 0.0)
        (root / "predictions" / "metric").mkdir(parents=True, exist_ok=True)
        np.save(root / "predictions" / "metric" / f"{f.file_stem}.npy", metric.astype(np.float32))
        (root / "predictions" / "relative").mkdir(parents=True, exist_ok=True)
        if i not in skip_relative:
            inv = np.where(dense > 0, 1.0 / np.where(dense > 0, dense, 1.0), 0.0)
            np.save(root / "predictions" / "relative" / f"{f.file_stem}.npy", (3.0 * inv + 0.05).astype(np.float32))


def tiny_depth_anything(folder, *, depth_type: str = "relative"):  # type: ignore[no-untyped-def]
    """A randomly initialised Depth Anything with a 2-layer, 32-wide Dinov2 backbone."""
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config

    torch.manual_seed(0)
    backbone = Dinov2Config(hidden_size=32, num_hidden_layers=2, num_attention_heads=2, intermediate_size=64,
                            image_size=56, patch_size=14, out_features=["stage1", "stage2"],
                            reshape_hidden_states=False)
    config = DepthAnythingConfig(backbone_config=backbone, reassemble_hidden_size=32, neck_hidden_sizes=[16, 32], reassemble_factors=[2, 1],
                                 fusion_hidden_size=16, head_hidden_size=8, depth_estimation_type=depth_type,
                                 max_depth=80)
    DepthAnythingForDepthEstimation(config).eval().save_pretrained(folder)
    (folder / "preprocessor_config.json").write_text(
        '{"size": {"height": 56, "width": 56}, "ensure_multiple_of": 14,'
        ' "image_mean": [0.485, 0.456, 0.406], "image_std": [0.229, 0.224, 0.225]}'
    )
    return folder
