"""``annotated`` mode: several sweeps of the drive accumulated into one frame, then filtered.

KITTI's annotated depth maps (Uhrig et al., "Sparsity Invariant CNNs", 3DV 2017) accumulate 11
laser scans (the frame and ±5 neighbours) into the current frame using the vehicle poses, then
drop points that disagree with a stereo reconstruction, which removes most moving-object smears
and the points seen behind foreground edges. rsd has no stereo, so its filter is a local-median
consistency test on the accumulated map itself:

1. sweeps of frames ``index − window … index + window`` (within the drive) are traced in the scene
   *at their own time* (moving objects smear, as in KITTI) and mapped into the current camera via
   ``cam_i_from_world · world_from_cam_j · cam_from_lidar``;
2. all points are projected with the nearest point winning per pixel;
3. a pixel is kept when at least ``min_support`` other valid pixels lie in its
   ``(2·radius + 1)²`` window and its depth is within ``rel_tol`` of a low quantile (``quantile``,
   0.25 by default) of their depths. A low quantile rather than the median, because a point seen
   behind a foreground edge sits among foreground pixels that may be fewer than half its window;
   the price is that background pixels right beside a foreground edge go too (KITTI's annotated
   maps are thin at edges as well).

Each sweep uses the generator :func:`rsd.sensors.lidar.frame_rng` ``(seed, j)``, so the sweep of
frame ``j`` inside an annotated map is the raw scan of frame ``j``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from rsd._validate import check_range
from rsd.camera import Camera
from rsd.render.raycast import RayCaster
from rsd.sensors.lidar import (
    LidarParams,
    LidarScan,
    _parallax,
    _pixels_of,
    _to_cam,
    frame_rng,
    trace_sweep,
)
from rsd.sensors.pattern import hdl64e_pattern
from rsd.sensors.projection import Rounding, crop_density, project_points

__all__ = ["consistency_filter", "scan_annotated"]


def consistency_filter(
    depth: NDArray[np.floating],
    *,
    radius: int = 2,
    rel_tol: float = 0.1,
    min_support: int = 2,
    quantile: float = 0.25,
) -> NDArray[np.bool_]:
    """Pixels of a sparse depth map consistent with a low quantile of their valid neighbours.

    Parameters
    ----------
    depth : ndarray of shape (H, W), metres, 0 = none.
    radius : int
        Window half-size, pixels (window ``2·radius + 1`` square).
    rel_tol : float
        Allowed ``|d − ref| / ref`` with ``ref`` the ``quantile`` of the neighbours' depths.
    min_support : int
        Valid neighbours (excluding the pixel itself) required.
    quantile : float
        Quantile of the neighbours' depths used as the reference (0.5 = median).

    Returns
    -------
    keep : ndarray of shape (H, W), bool (False where ``depth`` is 0).
    """
    d = np.asarray(depth, dtype=np.float32)
    h, w = d.shape
    pad = np.pad(np.where(d > 0, d, np.nan), radius, constant_values=np.nan)
    shifts = [
        pad[radius + dy : radius + dy + h, radius + dx : radius + dx + w]
        for dy in range(-radius, radius + 1)
        for dx in range(-radius, radius + 1)
        if (dy, dx) != (0, 0)
    ]
    stack = np.stack(shifts)
    support = np.count_nonzero(np.isfinite(stack), axis=0)
    valid = d > 0
    keep = np.zeros_like(valid)
    enough = valid & (support >= min_support)
    if np.any(enough):
        # nanquantile is slow on millions of short columns: sort (NaN last) and interpolate.
        ordered = np.sort(stack[:, enough], axis=0)
        pos = quantile * (support[enough] - 1)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, support[enough] - 1)
        cols = np.arange(ordered.shape[1])
        ref = ordered[lo, cols] + (pos - lo) * (ordered[hi, cols] - ordered[lo, cols])
        keep[enough] = np.abs(d[enough] - ref) <= rel_tol * ref
    return keep


def scan_annotated(
    caster_at: Callable[[int], RayCaster],
    camera: Camera,
    world_from_cam: Sequence[NDArray[np.floating]],
    cam_from_lidar: NDArray[np.floating],
    index: int,
    *,
    seed: int,
    window: int = 5,
    params: LidarParams | None = None,
    exact_depth: NDArray[np.floating] | None = None,
    rounding: Rounding = "kitti",
    filter_radius: int = 2,
    filter_rel_tol: float = 0.1,
    filter_min_support: int = 2,
    filter_quantile: float = 0.25,
    parallax_rel_tol: float = 0.05,
    parallax_abs_tol: float = 0.1,
) -> LidarScan:
    """Accumulate the sweeps of frames ``index ± window`` into frame ``index`` and filter them.

    Parameters
    ----------
    caster_at : callable
        ``caster_at(j)`` returns the scene at frame ``j`` (a :class:`RayCaster`).
    camera : Camera
    world_from_cam : sequence of ndarray of shape (4, 4)
        Camera pose of every frame of the drive.
    cam_from_lidar : ndarray of shape (4, 4)
    index : int
        The current frame.
    seed : int
        Drive seed; sweep ``j`` uses :func:`rsd.sensors.lidar.frame_rng` ``(seed, j)``.
    window : int
        Neighbours on each side (5, as KITTI's 11 scans).
    params : LidarParams, optional
    exact_depth : ndarray of shape (H, W), optional
        Exact depth of frame ``index`` for the parallax test (ray cast when omitted).
    rounding : {"kitti", "exact"}
    filter_radius, filter_rel_tol, filter_min_support, filter_quantile
        :func:`consistency_filter` settings.
    parallax_rel_tol, parallax_abs_tol : float
        Parallax tolerances (fraction, metres).

    Returns
    -------
    LidarScan
        ``mode="annotated"``; ``extra`` holds the frames used and the filter's counts.
    """
    n = len(world_from_cam)
    check_range(index, name="index", low=0, high=n - 1)
    check_range(window, name="window", low=0)
    params = params or LidarParams()
    c_l = np.asarray(cam_from_lidar, dtype=np.float64)
    poses = [np.asarray(p, dtype=np.float64) for p in world_from_cam]
    pattern = hdl64e_pattern(
        camera, azimuth_step_deg=params.azimuth_step_deg, margin_deg=params.margin_deg, layout=params.layout
    )
    cam_i_from_world = np.linalg.inv(poses[index])
    frames = list(range(max(0, index - window), min(n, index + window + 1)))
    pts_cam, pts_lidar, beams, azs, offsets, statuses, glass = [], [], [], [], [], [], []
    lidar_from_cam = np.linalg.inv(c_l)
    for j in frames:
        points, beam, az_i, status, through = trace_sweep(caster_at(j), poses[j] @ c_l, pattern, params, frame_rng(seed, j))
        glass.append(through)
        cam_i_from_lidar_j = cam_i_from_world @ poses[j] @ c_l
        p_cam = _to_cam(cam_i_from_lidar_j, points)
        pts_cam.append(p_cam)
        pts_lidar.append(_to_cam(lidar_from_cam, p_cam))
        beams.append(beam)
        azs.append(az_i)
        offsets.append(np.full(len(points), j - index))
        statuses.append(status)
    all_cam = np.concatenate(pts_cam) if pts_cam else np.zeros((0, 3))
    accumulated, winner = project_points(all_cam, camera, rounding=rounding)
    keep = consistency_filter(
        accumulated,
        radius=filter_radius,
        rel_tol=filter_rel_tol,
        min_support=filter_min_support,
        quantile=filter_quantile,
    )
    depth = np.where(keep, accumulated, 0.0).astype(np.float32)
    through_glass = _pixels_of(winner, np.concatenate(glass) if glass else np.zeros(0, bool)) & keep
    parallax, exact_at = _parallax(
        depth, exact_depth, caster_at(index), camera, poses[index], parallax_rel_tol, parallax_abs_tol
    )
    return LidarScan(
        depth=depth,
        parallax=parallax & ~through_glass,
        through_glass=through_glass,
        exact_depth_at_points=exact_at,
        points_lidar=np.concatenate(pts_lidar).astype(np.float32),
        beam=np.concatenate(beams).astype(np.int16),
        azimuth_index=np.concatenate(azs).astype(np.int32),
        frame_offset=np.concatenate(offsets).astype(np.int16),
        status=np.stack(statuses).astype(np.uint8),
        pattern=pattern,
        params=params,
        mode="annotated",
        rounding=rounding,
        density=crop_density(depth, "garg"),
        extra={
            "frames": [j - index for j in frames],
            "window": window,
            "accumulated_pixels": int(np.count_nonzero(accumulated > 0)),
            "filtered_out_pixels": int(np.count_nonzero((accumulated > 0) & ~keep)),
            "density_garg_before_filter": crop_density(accumulated, "garg"),
            "filter": {
                "radius": filter_radius,
                "rel_tol": filter_rel_tol,
                "min_support": filter_min_support,
                "quantile": filter_quantile,
            },
        },
    )
