"""Projecting LiDAR points into the camera as KITTI's tools do, and what that gets wrong.

Rounding
--------
monodepth2's ``generate_depth_map`` (after the KITTI devkit) projects a Velodyne point to image
coordinates ``(x, y)`` and stores it at pixel ``(round(x) − 1, round(y) − 1)``; where several
points share a pixel the nearest wins. In rsd's pixel convention (pixel ``u`` covers
``[u, u+1)``, see :mod:`rsd.camera`) the exact pixel of ``x`` is ``floor(x)``, and
``round(x) − 1 = floor(x − 0.5)`` (up to ties): KITTI's rule lands a point on its exact pixel when
the fractional part of ``x`` is ≥ 0.5 and on the pixel to its left (above, for ``y``) otherwise, a
shift of half a pixel up and left on average. ``rounding="kitti"`` reproduces that rule,
``rounding="exact"`` uses ``floor``.

Parallax
--------
The LiDAR sits behind, right of and above the camera, so near a foreground edge it sees
background the camera cannot; projected, those points land on foreground pixels with a depth far
beyond the surface visible there (KITTI's well-known artefact). rsd flags a pixel as a parallax
error when its LiDAR depth ``d`` and the exact camera depth ``e`` there satisfy
``e > 0 and d > e·(1 + rel_tol) + abs_tol`` (defaults 5 % and 0.1 m, well above the 2 cm range
noise and the depth spread inside one pixel footprint). Points whose beam passed through glass
also lie behind the camera's surface (the pane) but are not parallax: :func:`rsd.sensors.scan_frame`
reports them separately (``through_glass``) and leaves them out of the parallax mask.

Resolution
----------
LiDAR density is a property of the sensor, not of the image: rsd projects a scan at KITTI's
native camera resolution (1242×375) and resamples the sparse map to a smaller image the way one
resizes KITTI's ground truth (:func:`resample_sparse`). ``"nearest"`` (default) keeps, for each
output pixel, the native pixel that contains its centre (PIL's / nearest-neighbour resizing), so
the fraction of the image (of the scene) that has a depth stays the native one; ``"min"`` keeps
the nearest valid point of each output pixel's block of native pixels (min-pooling: every point
survives somewhere, the map gets denser as the image shrinks).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError, check_array, check_choice
from rsd.camera import Camera
from rsd.crops import crop_mask

__all__ = [
    "RESAMPLE_RULES",
    "crop_density",
    "depth_spread",
    "edge_errors",
    "parallax_mask",
    "pixel_of",
    "project_points",
    "project_with_spread",
    "resample_sparse",
]

Rounding = Literal["kitti", "exact"]
Resample = Literal["nearest", "min"]

#: Rules of :func:`resample_sparse`.
RESAMPLE_RULES: tuple[str, ...] = ("nearest", "min")


def crop_density(depth: NDArray[np.floating], crop: str = "garg") -> float:
    """Fraction of pixels inside ``crop`` with a valid (> 0) depth.

    Parameters
    ----------
    depth : ndarray of shape (H, W), metres, 0 = none.
    crop : str
        A crop of :data:`rsd.crops.CROPS` (``"garg"``, ``"eigen"``, ``"none"``).
    """
    mask = crop_mask((depth.shape[0], depth.shape[1]), crop)
    return float(int(np.count_nonzero((depth > 0) & mask)) / max(1, int(np.count_nonzero(mask))))


def pixel_of(x: NDArray[np.float64], rounding: Rounding = "kitti") -> NDArray[np.int64]:
    """Integer pixel index of continuous image coordinates ``x`` (column or row).

    ``"kitti"``: ``round(x) − 1`` (monodepth2 / KITTI devkit); ``"exact"``: ``floor(x)`` (rsd).
    NaN inputs give a large negative index (out of the image).
    """
    check_choice(rounding, ("kitti", "exact"), name="rounding")
    x = np.where(np.isfinite(x), x, -1e9)
    out = np.round(x) - 1.0 if rounding == "kitti" else np.floor(x)
    return out.astype(np.int64)


def _pixel_index(
    points_cam: NDArray[np.floating], camera: Camera, rounding: Rounding, min_depth: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Of the points that land in the image (in input order): flat pixel index, index among all
    points, and z."""
    pts = check_array(points_cam, name="points_cam", ndim=2, shape=(None, 3), dtype_kind="fiu")
    h, w = camera.shape
    if len(pts) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    x, y, z = camera.project(pts.astype(np.float64))
    u = pixel_of(x, rounding)
    v = pixel_of(y, rounding)
    idx = np.flatnonzero((z > min_depth) & (u >= 0) & (u < w) & (v >= 0) & (v < h))
    return v[idx] * w + u[idx], idx, z[idx]


def depth_spread(
    points_cam: NDArray[np.floating],
    camera: Camera,
    *,
    rounding: Rounding = "kitti",
    min_depth: float = 0.0,
) -> NDArray[np.float32]:
    """How much the points that land on a pixel disagree: ``(z_max − z_min) / z_min`` per pixel.

    Parameters
    ----------
    points_cam : ndarray of shape (N, 3)
        Camera-frame points, metres (as :func:`project_points`).
    camera : Camera
    rounding : {"kitti", "exact"}
    min_depth : float

    Returns
    -------
    spread : ndarray of shape (H, W), float32
        Relative depth spread (0 where a pixel has one point or none).
    """
    return _spread(_pixel_index(points_cam, camera, rounding, min_depth), camera.shape)


def _spread(
    projected: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]],
    shape: tuple[int, int],
) -> NDArray[np.float32]:
    h, w = shape
    flat, _, zi = projected
    lo = np.full(h * w, np.inf)
    hi = np.zeros(h * w)
    np.minimum.at(lo, flat, zi)
    np.maximum.at(hi, flat, zi)
    has = np.isfinite(lo)
    out = np.zeros(h * w, dtype=np.float32)
    out[has] = (hi[has] - lo[has]) / lo[has]
    return out.reshape(h, w)


def project_points(
    points_cam: NDArray[np.floating],
    camera: Camera,
    *,
    rounding: Rounding = "kitti",
    min_depth: float = 0.0,
    priority: NDArray[np.integer] | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """Project camera-frame points into a sparse depth map; the nearest point wins per pixel.

    Parameters
    ----------
    points_cam : ndarray of shape (N, 3)
        Points in the camera frame (x right, y down, z forward), metres.
    camera : Camera
    rounding : {"kitti", "exact"}
        Pixel rule (module docstring).
    min_depth : float
        Points with ``z <= min_depth`` (behind or at the camera) are dropped, metres.
    priority : ndarray of shape (N,), int, optional
        Where given, the point of lowest priority wins a pixel and depth breaks ties (the
        annotated mode's sweep order); by default the nearest point wins. A tie in both goes to
        the point that comes first in ``points_cam``.

    Returns
    -------
    depth : ndarray of shape (H, W), float32, metres, 0 = no point.
    winner : ndarray of shape (H, W), int64
        Index into ``points_cam`` of the point stored at each pixel, −1 where none.
    """
    projected = _pixel_index(points_cam, camera, rounding, min_depth)
    return _nearest(projected, camera.shape, priority)


def project_with_spread(
    points_cam: NDArray[np.floating],
    camera: Camera,
    *,
    rounding: Rounding = "kitti",
    min_depth: float = 0.0,
    priority: NDArray[np.integer] | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.float32]]:
    """:func:`project_points` and :func:`depth_spread` of the same points from one projection
    (the annotated mode needs both): ``(depth, winner, spread)``, each equal to its function's."""
    projected = _pixel_index(points_cam, camera, rounding, min_depth)
    depth, winner = _nearest(projected, camera.shape, priority)
    return depth, winner, _spread(projected, camera.shape)


_NONE = np.iinfo(np.int64).max


def _nearest(
    projected: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]],
    shape: tuple[int, int],
    priority: NDArray[np.integer] | None,
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """The point each pixel keeps: lowest priority, then nearest, then first in input order.

    Three scatter-minimum passes over the points instead of a sort of them (a three-key
    ``lexsort`` of an annotated map's ~1M points was most of the projection's time): the lowest
    priority per pixel, the nearest depth among the points that have it, and the first in input
    order among the points that have both, which is the point a stable sort by (pixel, priority,
    depth) puts first.
    """
    h, w = shape
    depth = np.zeros(h * w, dtype=np.float32)
    winner = np.full(h * w, -1, dtype=np.int64)
    flat, idx, z = projected  # positions below are into these in-image points, in input order
    if len(idx) == 0:
        return depth.reshape(h, w), winner.reshape(h, w)
    cand = np.arange(len(idx))
    if priority is not None:
        pri = np.asarray(priority)[idx].astype(np.int64)
        best = np.full(h * w, _NONE)
        np.minimum.at(best, flat, pri)
        cand = np.flatnonzero(pri == best[flat])
    flat_c, z_c = flat[cand], z[cand]
    nearest = np.full(h * w, np.inf)
    np.minimum.at(nearest, flat_c, z_c)
    cand = cand[z_c == nearest[flat_c]]
    first = np.full(h * w, _NONE)
    np.minimum.at(first, flat[cand], cand)
    pix = np.flatnonzero(first != _NONE)
    chosen = first[pix]
    depth[pix] = z[chosen].astype(np.float32)
    winner[pix] = idx[chosen]
    return depth.reshape(h, w), winner.reshape(h, w)


def parallax_mask(
    lidar_depth: NDArray[np.floating],
    exact_depth: NDArray[np.floating],
    *,
    rel_tol: float = 0.05,
    abs_tol: float = 0.1,
) -> NDArray[np.bool_]:
    """Pixels whose LiDAR depth lies behind the surface the camera sees there.

    ``mask = (d > 0) & (e > 0) & (d > e·(1 + rel_tol) + abs_tol)``.

    Parameters
    ----------
    lidar_depth : ndarray of shape (H, W), metres, 0 = no point.
    exact_depth : ndarray of shape (H, W), metres, 0 = sky / miss (such pixels are never flagged).
    rel_tol : float
        Relative tolerance (fraction of the exact depth).
    abs_tol : float
        Absolute tolerance, metres.
    """
    d = np.asarray(lidar_depth, dtype=np.float64)
    e = np.asarray(exact_depth, dtype=np.float64)
    if d.shape != e.shape:
        raise RsdInputError(
            f"lidar_depth {d.shape} and exact_depth {e.shape}: expected the same shape"
        )
    return (d > 0) & (e > 0) & (d > e * (1.0 + rel_tol) + abs_tol)


def _first_per_pixel(
    flat: NDArray[np.int64], key: NDArray[np.floating], idx: NDArray[np.int64], size: int
) -> NDArray[np.int64]:
    """``out[p]`` = the entry of ``idx`` with the smallest ``key`` among those with ``flat == p`` (−1 where none)."""
    out = np.full(size, -1, dtype=np.int64)
    if len(idx) == 0:
        return out
    order = np.lexsort((key, flat))
    flat_sorted = flat[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = flat_sorted[1:] != flat_sorted[:-1]
    out[flat_sorted[first]] = idx[order[first]]
    return out


def resample_sparse(
    depth: NDArray[np.floating], shape: tuple[int, int], *, rule: Resample = "nearest"
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """Resize a sparse depth map as one resizes KITTI ground truth (module docstring).

    Parameters
    ----------
    depth : ndarray of shape (H, W), metres, 0 = none
        The map at the native resolution.
    shape : (h, w)
        Output shape (any size; the rule is defined for non-integer factors).
    rule : {"nearest", "min"}
        ``"nearest"``: output pixel ``(v, u)`` takes native pixel
        ``(floor((v + 0.5)·H/h), floor((u + 0.5)·W/w))``, valid or not; ``"min"``: the valid
        native pixel of smallest depth among those with ``(floor(r·h/H), floor(c·w/W)) = (v, u)``.

    Returns
    -------
    depth : ndarray of shape (h, w), float32, metres, 0 = none.
    source : ndarray of shape (h, w), int64
        Flat index into ``depth`` (native) of the pixel kept at each output pixel, −1 where none
        (so per-pixel flags can follow the depths).
    """
    d = check_array(depth, name="depth", ndim=2, dtype_kind="fiu")
    check_choice(rule, RESAMPLE_RULES, name="rule")
    big_h, big_w = d.shape
    h, w = int(shape[0]), int(shape[1])
    if h <= 0 or w <= 0:
        raise RsdInputError(f"resample_sparse: shape {shape}: expected two positive sizes")
    if (h, w) == (big_h, big_w):
        source = np.where(d > 0, np.arange(d.size).reshape(d.shape), -1)
    elif rule == "nearest":
        rows = np.minimum(np.floor((np.arange(h) + 0.5) * big_h / h).astype(np.int64), big_h - 1)
        cols = np.minimum(np.floor((np.arange(w) + 0.5) * big_w / w).astype(np.int64), big_w - 1)
        flat = rows[:, None] * big_w + cols[None, :]
        source = np.where(d.ravel()[flat] > 0, flat, -1)
    else:
        r, c = np.nonzero(d > 0)
        out_flat = (r * h // big_h) * w + (c * w // big_w)
        source = _first_per_pixel(out_flat, d[r, c], r * big_w + c, h * w).reshape(h, w)
    out = np.zeros((h, w), dtype=np.float32)
    has = source >= 0
    out[has] = d.ravel()[source[has]]
    return out, source


def edge_errors(
    lidar_depth: NDArray[np.floating],
    exact_depth: NDArray[np.floating],
    *,
    jump_m: float = 2.0,
    radius_px: int = 2,
    off_m: float = 1.0,
) -> tuple[float, int]:
    """How dirty a LiDAR map is at depth jumps: the share of its points near a jump that are off.

    A pixel is *near a jump* when a pixel within ``radius_px`` (Chebyshev distance) has a 3×3
    neighbourhood of the exact depth spanning more than ``jump_m`` (sky excluded); a point there is
    *off* when ``|d − e| > off_m``, so both background seen past an edge and foreground spilled
    onto the background count.

    Parameters
    ----------
    lidar_depth, exact_depth : ndarray of shape (H, W), metres, 0 = none / sky.
    jump_m, radius_px, off_m
        Jump size (metres), band half-width (pixels), error threshold (metres).

    Returns
    -------
    share : float
        Off points / points near a jump (0 when there are none).
    n : int
        Points near a jump (with an exact depth).
    """
    from scipy import ndimage

    d = np.asarray(lidar_depth, dtype=np.float64)
    e = np.asarray(exact_depth, dtype=np.float64)
    if d.shape != e.shape:
        raise RsdInputError(
            f"lidar_depth {d.shape} and exact_depth {e.shape}: expected the same shape"
        )
    sky = e <= 0
    hi = ndimage.maximum_filter(np.where(sky, -np.inf, e), size=3, mode="nearest")
    lo = ndimage.minimum_filter(np.where(sky, np.inf, e), size=3, mode="nearest")
    jump = ~sky & (hi - lo > jump_m)
    near = (
        ndimage.maximum_filter(jump, size=2 * radius_px + 1, mode="constant")
        if radius_px > 0
        else jump
    )
    pts = (d > 0) & near & ~sky
    n = int(np.count_nonzero(pts))
    off = int(np.count_nonzero(pts & (np.abs(d - e) > off_m)))
    return (off / n if n else 0.0), n
