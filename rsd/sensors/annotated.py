"""``annotated`` mode: several sweeps of the drive accumulated into one frame, then filtered.

KITTI's annotated depth maps (Uhrig et al., "Sparsity Invariant CNNs", 3DV 2017, Sec. 5)
accumulate 11 laser scans (the frame and ±5 neighbours) into the current frame with the vehicle's
motion, then drop the points that disagree with a stereo (SGM) reconstruction of the frame, which
removes moving-object smears, the points seen behind foreground edges and those that the
projection puts on the wrong side of an edge; frames without 5 neighbours on each side (the first
and last of a drive) get no annotated map. rsd follows that procedure:

1. sweeps of frames ``index − window … index + window`` are traced in the scene *at their own time*
   (moving objects smear, as in KITTI) and mapped into the current camera via
   ``cam_i_from_world · world_from_cam_j · cam_from_lidar``. With ``sweeps="trajectory"`` (default)
   a sweep is taken at every frame of the window whether or not the drive rendered it, as KITTI's
   car scanned whether or not a camera frame was kept: poses beyond the rendered ones continue the
   drive at its frame spacing (:func:`extend_poses`), ``caster_at(j)`` is the scene at frame ``j``'s
   time and ``built(j)`` says whether the pose lies on the scene's built road (a sweep from off it
   is not taken, and the window is *incomplete*); ``sweeps="drive"`` takes only the rendered frames;
2. all points are projected at the native resolution (KITTI's rounding); per pixel the point of
   the sweep nearest in time wins (``pixel_winner="recent"``, depth breaking ties; ``"nearest"``:
   the nearest point of all sweeps), and a pixel whose points spread more than
   ``agreement_rel_tol`` in depth (:func:`rsd.sensors.projection.depth_spread`) is dropped;
3. ``cleaning="stereo"`` (default): a pixel is kept when it agrees with the emulated stereo
   disparity of the frame (:mod:`rsd.sensors.stereo`); ``cleaning="local"``: rsd's former
   local-quantile test on the accumulated map itself (:func:`consistency_filter`); then the
   local agreement (:func:`local_agreement`): the points within ``local_rows`` × ``local_cols``
   must lie within ``local_rel_tol`` of the nearest (depth jumps and far, steep surfaces, where a
   disparity test cannot tell two depths apart and KITTI's rounding moves points by metres);
4. ``incomplete="drop"`` gives a frame whose window lacks a sweep an empty map, as KITTI does for
   frames without 5 neighbours on each side; ``"keep"`` (default) accumulates the sweeps it has;
5. the cleaned map is resampled to the output camera (``params.resample``).

Each sweep uses the generator :func:`rsd.sensors.lidar.frame_rng` ``(seed, j)``, so the sweep of
frame ``j`` inside an annotated map is the raw scan of frame ``j``; the stereo noise uses its own
stream of ``(seed, index)``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rsd._validate import check_choice, check_range
from rsd.camera import Camera
from rsd.render.raycast import RayCaster
from rsd.sensors.filters import consistency_filter, local_agreement
from rsd.sensors.lidar import (
    LidarParams,
    LidarScan,
    _parallax,
    _pixels_of,
    _to_cam,
    _to_output,
    camera_depth_at,
    frame_rng,
    native_camera,
    trace_sweep,
)
from rsd.sensors.pattern import hdl64e_pattern
from rsd.sensors.projection import Rounding, crop_density, project_with_spread
from rsd.sensors.stereo import StereoCheck, stereo_consistent, stereo_disparity
from rsd.sensors.sweeps import SweepMemo, extend_poses

Cleaning = Literal["stereo", "local"]
Incomplete = Literal["keep", "drop"]
Sweeps = Literal["trajectory", "drive"]
PixelWinner = Literal["recent", "nearest"]
CLEANING_RULES: tuple[str, ...] = ("stereo", "local")
SWEEP_RULES: tuple[str, ...] = ("trajectory", "drive")

__all__ = [
    "CLEANING_RULES",
    "SWEEP_RULES",
    "SweepMemo",
    "consistency_filter",
    "extend_poses",
    "local_agreement",
    "scan_annotated",
]


def _stereo_rng(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 0x57E4E0]))


def _exact_image(
    caster: RayCaster, camera: Camera, world_from_cam: NDArray[np.float64]
) -> NDArray[np.float32]:
    """Exact z-depth of every pixel of ``camera`` (ray cast through the pixel centres), metres."""
    h, w = camera.shape
    rows, cols = np.divmod(np.arange(h * w), w)
    return (
        camera_depth_at(caster, camera, world_from_cam, rows, cols).reshape(h, w).astype(np.float32)
    )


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
    cleaning: Cleaning = "stereo",
    stereo: StereoCheck | None = None,
    incomplete: Incomplete = "keep",
    sweeps: Sweeps = "trajectory",
    built: Callable[[int], bool] | None = None,
    agreement_rel_tol: float = 0.03,
    pixel_winner: PixelWinner = "recent",
    local_rows: int = 1,
    local_cols: int = 2,
    local_rel_tol: float = 0.05,
    filter_radius: int = 2,
    filter_rel_tol: float = 0.1,
    filter_min_support: int = 2,
    filter_quantile: float = 0.25,
    parallax_rel_tol: float = 0.05,
    parallax_abs_tol: float = 0.1,
    memo: SweepMemo | None = None,
) -> LidarScan:
    """Accumulate the sweeps of frames ``index ± window`` into frame ``index`` and clean them.

    Parameters
    ----------
    caster_at : callable
        ``caster_at(j)`` returns the scene at frame ``j`` (a :class:`RayCaster`), for every ``j`` of
        the window with ``sweeps="trajectory"`` (rendered or not), else for the drive's frames.
    camera : Camera
        The output camera (the map is built at :func:`rsd.sensors.lidar.native_camera` and
        resampled to it).
    world_from_cam : sequence of ndarray of shape (4, 4)
        Camera pose of every rendered frame of the drive (extended by :func:`extend_poses`).
    cam_from_lidar : ndarray of shape (4, 4)
    index : int
        The current frame.
    seed : int
        Drive seed; sweep ``j`` uses :func:`rsd.sensors.lidar.frame_rng` ``(seed, j)``.
    window : int
        Neighbours on each side (5, as KITTI's 11 scans).
    params : LidarParams, optional
    exact_depth : ndarray of shape (H, W), optional
        Exact depth of frame ``index`` at ``camera``'s resolution: the parallax test's reference
        and the source of the emulated stereo (ray cast at the native resolution when omitted).
    rounding : {"kitti", "exact"}
    cleaning : {"stereo", "local"}
        KITTI's stereo consistency check (:mod:`rsd.sensors.stereo`) or the local-quantile
        :func:`consistency_filter`.
    stereo : StereoCheck, optional
        Settings of the stereo check (defaults: :class:`StereoCheck`).
    incomplete : {"keep", "drop"}
        A frame whose window lacks a sweep: accumulate what there is, or give it an empty map
        (KITTI drops such frames).
    sweeps : {"trajectory", "drive"}
        Take a sweep at every frame of the window along the drive's trajectory (``built(j)``
        permitting), or only at the rendered frames ``0 … n − 1``.
    built : callable, optional
        ``built(j)``: whether frame ``j``'s pose lies on the scene's built road
        (:func:`rsd.sensors.drive.drive_sweeps`); every pose counts when omitted.
    agreement_rel_tol : float
        Sweep agreement: a pixel is kept only when the points the sweeps put on it lie within
        this fraction of the nearest one (``(z_max − z_min) / z_min``, :func:`depth_spread`);
        ``inf`` disables it.
    pixel_winner : {"recent", "nearest"}
        Which point a pixel keeps: the one of the sweep nearest in time to frame ``index``
        (nearest in depth among those), or the nearest in depth of all sweeps.
    local_rows, local_cols, local_rel_tol
        Local agreement after the stereo check (:func:`local_agreement`): a point is kept when
        the accumulated points within ``local_rows`` rows and ``local_cols`` columns lie within
        ``local_rel_tol`` of the nearest of them (``inf`` disables it).
    filter_radius, filter_rel_tol, filter_min_support, filter_quantile
        :func:`consistency_filter` settings (``cleaning="local"``).
    parallax_rel_tol, parallax_abs_tol : float
        Parallax tolerances (fraction, metres).
    memo : SweepMemo, optional
        Sweeps already traced for this drive's other frames (:class:`SweepMemo`: one per drive);
        the map is the same with or without it.

    Returns
    -------
    LidarScan
        ``mode="annotated"``; ``extra`` holds the frames used, whether the window was complete
        and the cleaning's counts (``accumulated_pixels``, ``filtered_out_pixels``,
        ``density_garg_before_filter``: at the native resolution).
    """
    n = len(world_from_cam)
    check_range(index, name="index", low=0, high=n - 1)
    check_range(window, name="window", low=0)
    check_choice(cleaning, CLEANING_RULES, name="cleaning")
    check_choice(incomplete, ("keep", "drop"), name="incomplete")
    check_choice(sweeps, SWEEP_RULES, name="sweeps")
    check_choice(pixel_winner, ("recent", "nearest"), name="pixel_winner")
    check_range(agreement_rel_tol, name="agreement_rel_tol", low=0.0)
    params = params or LidarParams()
    stereo = stereo or StereoCheck()
    c_l = np.asarray(cam_from_lidar, dtype=np.float64)
    poses = [np.asarray(p, dtype=np.float64) for p in world_from_cam]
    native = native_camera(camera, params)
    pattern = hdl64e_pattern(
        native,
        azimuth_step_deg=params.azimuth_step_deg,
        margin_deg=params.margin_deg,
        layout=params.layout,
    )
    pose_at = (
        extend_poses(poses)
        if sweeps == "trajectory"
        else lambda j: poses[j] if 0 <= j < n else None
    )
    wanted = range(index - window, index + window + 1)
    frames = [j for j in wanted if pose_at(j) is not None and (built is None or built(j))]
    complete = len(frames) == len(wanted)
    if incomplete == "drop" and not complete:
        frames = []
    cam_i_from_world = np.linalg.inv(poses[index])
    pts_cam, pts_lidar, beams, azs, offsets, statuses, glass = [], [], [], [], [], [], []
    lidar_from_cam = np.linalg.inv(c_l)
    for j in frames:
        world_from_cam_j = pose_at(j)
        assert world_from_cam_j is not None  # frames holds only the frames with a pose
        world_from_lidar = world_from_cam_j @ c_l
        if memo is None:
            points, beam, az_i, status, through = trace_sweep(
                caster_at(j), world_from_lidar, pattern, params, frame_rng(seed, j)
            )
        else:
            points, beam, az_i, status, through = memo.sweep(
                j, caster_at, world_from_lidar, pattern, params, seed
            )
        glass.append(through)
        cam_i_from_lidar_j = cam_i_from_world @ world_from_cam_j @ c_l
        p_cam = _to_cam(cam_i_from_lidar_j, points)
        pts_cam.append(p_cam)
        pts_lidar.append(_to_cam(lidar_from_cam, p_cam))
        beams.append(beam)
        azs.append(az_i)
        offsets.append(np.full(len(points), j - index))
        statuses.append(status)
    all_cam = np.concatenate(pts_cam) if pts_cam else np.zeros((0, 3))
    sweep_order = np.abs(np.concatenate(offsets)) if offsets and pixel_winner == "recent" else None
    accumulated, winner, spread = project_with_spread(
        all_cam, native, rounding=rounding, priority=sweep_order
    )
    agree = spread <= agreement_rel_tol
    cleaning_facts: dict[str, Any]
    if cleaning == "stereo":
        source = (
            exact_depth
            if exact_depth is not None
            else _exact_image(caster_at(index), native, poses[index])
        )
        disparity = stereo_disparity(source, native, stereo, _stereo_rng(seed, index))
        keep = stereo_consistent(accumulated, disparity, native, stereo)
        cleaning_facts = {
            "stereo": stereo.to_dict(),
            "stereo_valid_fraction": float(np.mean(disparity > 0)),
        }
    else:
        keep = consistency_filter(
            accumulated, radius=filter_radius, rel_tol=filter_rel_tol, min_support=filter_min_support,
            quantile=filter_quantile,
        )  # fmt: skip
        cleaning_facts = {
            "filter": {
                "radius": filter_radius, "rel_tol": filter_rel_tol, "min_support": filter_min_support,
                "quantile": filter_quantile,
            }
        }  # fmt: skip
    disagree = (accumulated > 0) & keep & ~agree
    keep &= agree
    if np.isfinite(local_rel_tol):
        local = local_agreement(
            np.where(keep, accumulated, 0.0),
            rows=local_rows,
            cols=local_cols,
            rel_tol=local_rel_tol,
        )
    else:
        local = keep
    at_edges = keep & ~local
    keep &= local
    native_depth = np.where(keep, accumulated, 0.0).astype(np.float32)
    native_glass = _pixels_of(winner, np.concatenate(glass) if glass else np.zeros(0, bool)) & keep
    depth, flags, facts = _to_output(native_depth, {"through_glass": native_glass}, camera, params)
    through_glass = flags["through_glass"]
    parallax, exact_at = _parallax(
        depth,
        exact_depth,
        caster_at(index),
        camera,
        poses[index],
        parallax_rel_tol,
        parallax_abs_tol,
    )
    n_b, n_a = pattern.shape
    return LidarScan(
        depth=depth,
        parallax=parallax & ~through_glass,
        through_glass=through_glass,
        exact_depth_at_points=exact_at,
        points_lidar=(np.concatenate(pts_lidar) if pts_lidar else np.zeros((0, 3))).astype(
            np.float32
        ),
        beam=(np.concatenate(beams) if beams else np.zeros(0)).astype(np.int16),
        azimuth_index=(np.concatenate(azs) if azs else np.zeros(0)).astype(np.int32),
        frame_offset=(np.concatenate(offsets) if offsets else np.zeros(0)).astype(np.int16),
        status=(np.stack(statuses) if statuses else np.zeros((0, n_b, n_a))).astype(np.uint8),
        pattern=pattern,
        params=params,
        mode="annotated",
        rounding=rounding,
        density=crop_density(depth, "garg"),
        extra={
            **facts,
            "frames": [j - index for j in frames],
            "window": window,
            "sweeps": sweeps,
            "complete_window": complete,
            "dropped_incomplete": incomplete == "drop" and not complete,
            "cleaning": cleaning,
            "accumulated_pixels": int(np.count_nonzero(accumulated > 0)),
            "filtered_out_pixels": int(np.count_nonzero((accumulated > 0) & ~keep)),
            "agreement_rel_tol": agreement_rel_tol,
            "pixel_winner": pixel_winner,
            "disagreeing_pixels": int(np.count_nonzero(disagree)),
            "local": {"rows": local_rows, "cols": local_cols, "rel_tol": local_rel_tol},
            "local_edge_pixels": int(np.count_nonzero(at_edges)),
            "density_garg_before_filter": crop_density(accumulated, "garg"),
            **cleaning_facts,
        },
    )
