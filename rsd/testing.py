"""Synthetic data with known answers, shared by rsd's tests and the benchmark scripts in ``bench/``.

Everything here is seeded and needs no rendered data, downloaded model or KITTI copy:

- calibration: :func:`make_affine_points` (points on a line with gross outliers at known indices),
  :func:`make_calibration_frame` (a KITTI-sized road frame with a known affine map);
- ray casting: :class:`AnalyticCaster` (planes and boxes, exact to float64) and the synthetic
  street of :func:`street_caster` / :func:`street_frames`, for the sensor and teacher emulators;
- depth: :func:`road_depth` (a flat road seen by a level camera);
- students: :func:`student_frames`, whose depth can be read from their appearance, and
  :func:`corrupt_depth_labels`;
- KITTI: :func:`write_kitti_root`, a KITTI-layout folder with teacher predictions.

Only numpy is imported at module level; :mod:`rsd.render` and :mod:`rsd.io` are imported by the
functions that need them. The module is one file of about 450 lines so that ``tests/factories.py``
re-exports one place; each section above is independent of the others.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "KITTI_FIXTURE_SIZE",
    "AnalyticCaster",
    "CalibrationFrame",
    "corrupt_depth_labels",
    "make_affine_points",
    "make_calibration_frame",
    "render_depth_semantics",
    "road_caster",
    "road_depth",
    "step_caster",
    "street_caster",
    "street_frames",
    "student_frames",
    "write_kitti_root",
]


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
        rgb8 = (
            np.clip(rgb * 255.0 + rng.normal(0.0, 3.0, rgb.shape), 0, 255).round().astype(np.uint8)
        )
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


#: (width, height) of the KITTI-layout fixture of :func:`write_kitti_root`.
KITTI_FIXTURE_SIZE = (64, 24)


def write_kitti_root(  # type: ignore[no-untyped-def]
    root,
    frames,
    *,
    skip_relative: frozenset[int] = frozenset(),
    size: tuple[int, int] = KITTI_FIXTURE_SIZE,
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
        p3 = [
            FX,
            0,
            CX,
            -0.54 * FX,
            0,
            FX,
            CY,
            0.0,
            0,
            0,
            1,
            0,
        ]  # the right camera, 0.54 m baseline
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
            np.save(
                root / "predictions" / "relative" / f"{f.file_stem}.npy",
                (3.0 * inv + 0.05).astype(np.float32),
            )
