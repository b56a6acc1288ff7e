"""Student frames (:mod:`rsd.student`) whose depth can be read from their appearance, and corrupted labels."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["corrupt_depth_labels", "student_frames"]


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
