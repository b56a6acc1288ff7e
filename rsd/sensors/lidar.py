"""An emulated Velodyne HDL-64E sweep, traced from the LiDAR's own mount through any RayCaster.

One sweep, step by step (every random draw comes from the frame's ``rng``):

1. **Beams.** The nominal pattern (:func:`rsd.sensors.pattern.hdl64e_pattern`). Each laser has a
   fixed elevation calibration error (``beam_offset_deg`` std, drawn once per sensor from
   ``calibration_seed``) and every firing a small elevation/azimuth jitter
   (``jitter_elevation_deg``, ``jitter_azimuth_deg`` std). Rays travel along the *true* (jittered)
   direction, but the point is reported along the *nominal* one, as a real sensor does.
2. **Glass.** A ray hitting glass passes through with probability ``glass_pass`` (re-cast from just
   behind the pane, up to ``max_glass_layers`` panes), is lost with ``glass_drop``, and returns
   from the pane otherwise.
3. **Surface drops.** A return on any other surface is lost with probability
   ``base_drop + dark_drop·clip(1 − albedo/dark_albedo, 0, 1)
   + grazing_drop·clip((θ − grazing_start_deg)/(90° − grazing_start_deg), 0, 1)``
   (clipped to [0, 1]), with θ the incidence angle from the surface normal.
4. **Range.** Hits beyond ``max_range`` (120 m) or nearer than ``min_range`` give nothing; the
   measured range is the true one plus Gaussian noise of std ``range_noise`` (2 cm).

The points are then projected into the camera (:mod:`rsd.sensors.projection`): nearest point per
pixel, KITTI's rounding by default, at KITTI's native camera resolution (``native_width ×
native_height``, 1242×375) whatever the output image, then resampled to the output image
(``resample``, :func:`rsd.sensors.projection.resample_sparse`), and the parallax errors flagged
against the exact depth of the output image.

Presets (:data:`LIDAR_PRESETS`, :meth:`LidarParams.preset`) name other sensor settings.

Long because: it is the sensor model in one place: :class:`LidarParams` (21 documented physical
parameters and their presets), the sweep trace the four steps above describe, and the raw scan
with its :class:`LidarScan` record; the annotated mode reuses the trace and the private
projection helpers rather than a second copy of them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rsd._registry import Registry
from rsd._validate import RsdInputError, check_array, check_choice, check_range
from rsd.camera import KITTI_HEIGHT, KITTI_WIDTH, Camera
from rsd.classes import SemanticClass

if TYPE_CHECKING:
    from rsd.sensors.sweeps import SweepMemo
from rsd.render.raycast import RayCaster
from rsd.sensors.pattern import (
    KITTI_AZIMUTH_STEP_DEG,
    Layout,
    ScanPattern,
    azimuth_step_at,
    directions_from_angles,
    hdl64e_pattern,
)
from rsd.sensors.projection import (
    RESAMPLE_RULES,
    Resample,
    Rounding,
    crop_density,
    parallax_mask,
    project_points,
    resample_sparse,
)

__all__ = [
    "KITTI_DENSITY",
    "LIDAR_PRESETS",
    "STATUS_CODES",
    "LidarParams",
    "LidarScan",
    "artefact_rates",
    "camera_depth_at",
    "frame_rng",
    "native_camera",
    "scan_frame",
    "trace_sweep",
]

#: Per-firing outcome codes stored in :attr:`LidarScan.status`.
STATUS_CODES = {
    "return": 0,
    "miss": 1,  # nothing hit (sky)
    "out_of_range": 2,  # hit beyond max_range or nearer than min_range
    "dropped": 3,  # lost on a dark or grazing surface (or the base drop rate)
    "glass_dropped": 4,  # lost at a glass pane
}


@dataclass(frozen=True)
class LidarParams:
    """Parameters of the HDL-64E emulation (units in the names or below).

    Attributes
    ----------
    azimuth_step_deg : float
        Azimuth between firings, degrees (0.1728: the HDL-64E at 10 Hz, as KITTI recorded).
    margin_deg : float
        Azimuth traced beyond the camera's field of view on each side, degrees (5).
    layout : {"two-block", "uniform"}
        Beam table (:func:`rsd.sensors.pattern.hdl64e_elevations`).
    max_range, min_range : float
        Range limits, metres (120, 0.9).
    range_noise : float
        Std of the Gaussian range noise, metres (0.02).
    beam_offset_deg : float
        Std of each laser's fixed elevation calibration error, degrees (0.01).
    jitter_elevation_deg, jitter_azimuth_deg : float
        Std of per-firing angle jitter, degrees (0.005, 0.005).
    calibration_seed : int
        Seed of the per-laser calibration errors (a property of the sensor, not the frame).
    glass_pass, glass_drop : float
        Probabilities that a ray at a glass pane passes through / is lost (0.7, 0.2; the rest
        returns from the pane).
    max_glass_layers : int
        Panes a ray may pass through before it returns from the next one (4).
    base_drop : float
        Drop probability of any return (0.01).
    dark_drop, dark_albedo : float
        Extra drop probability on black surfaces, falling linearly to 0 at ``dark_albedo`` (0.6, 0.08).
    grazing_drop, grazing_start_deg : float
        Extra drop probability at 90° incidence, rising linearly from ``grazing_start_deg`` (0.8, 87:
        the road from 1.73 m is lost beyond ≈ 33 m, see docs/noise.md "Grazing returns").
    native_width, native_height : int
        Camera resolution the scan is projected at before it is resampled to the output image,
        pixels (1242, 375: KITTI's; 0, 0 = the output camera's own resolution).
    resample : {"nearest", "min"}
        Rule from the native to the output resolution (:func:`rsd.sensors.projection.resample_sparse`).
    """

    azimuth_step_deg: float = KITTI_AZIMUTH_STEP_DEG
    margin_deg: float = 5.0
    layout: Layout = "two-block"
    max_range: float = 120.0
    min_range: float = 0.9
    range_noise: float = 0.02
    beam_offset_deg: float = 0.01
    jitter_elevation_deg: float = 0.005
    jitter_azimuth_deg: float = 0.005
    calibration_seed: int = 0
    glass_pass: float = 0.7
    glass_drop: float = 0.2
    max_glass_layers: int = 4
    base_drop: float = 0.01
    dark_drop: float = 0.6
    dark_albedo: float = 0.08
    grazing_drop: float = 0.8
    grazing_start_deg: float = 87.0
    native_width: int = KITTI_WIDTH
    native_height: int = KITTI_HEIGHT
    resample: Resample = "nearest"

    @classmethod
    def preset(cls, name: str = "kitti", **overrides: Any) -> LidarParams:
        """The parameters of preset ``name`` (:data:`LIDAR_PRESETS`), with ``overrides`` on top."""
        check_choice(name, LIDAR_PRESETS, name="LiDAR preset")
        return cls(**{**LIDAR_PRESETS[name], **overrides})

    def __post_init__(self) -> None:
        for name in ("glass_pass", "glass_drop", "base_drop", "dark_drop", "grazing_drop"):
            check_range(getattr(self, name), name=name, low=0.0, high=1.0)
        check_range(
            self.glass_pass + self.glass_drop, name="glass_pass + glass_drop", low=0.0, high=1.0
        )
        check_range(self.max_range, name="max_range", low=0.0, low_open=True)
        check_range(self.min_range, name="min_range", low=0.0, high=self.max_range)
        for name in (
            "range_noise",
            "beam_offset_deg",
            "jitter_elevation_deg",
            "jitter_azimuth_deg",
        ):
            check_range(getattr(self, name), name=name, low=0.0)
        check_range(self.dark_albedo, name="dark_albedo", low=0.0, low_open=True)
        check_range(
            self.grazing_start_deg, name="grazing_start_deg", low=0.0, high=90.0, high_open=True
        )
        check_range(self.max_glass_layers, name="max_glass_layers", low=0)
        check_range(self.native_width, name="native_width", low=0)
        check_range(self.native_height, name="native_height", low=0)
        if (self.native_width == 0) != (self.native_height == 0):
            raise RsdInputError(
                f"native_width, native_height = {self.native_width}, {self.native_height}: expected both 0 "
                "(project at the output resolution) or both > 0"
            )
        check_choice(self.resample, RESAMPLE_RULES, name="resample")

    def noiseless(self) -> LidarParams:
        """The same sensor without range noise, angle errors or surface drops (glass behaviour is
        kept: it is a property of the scene). For tests and diagnostics."""
        return replace(
            self,
            range_noise=0.0,
            beam_offset_deg=0.0,
            jitter_elevation_deg=0.0,
            jitter_azimuth_deg=0.0,
            base_drop=0.0,
            dark_drop=0.0,
            grazing_drop=0.0,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return asdict(self)


#: Named sensor settings (:meth:`LidarParams.preset`); each maps to the fields it changes.
LIDAR_PRESETS: Registry[dict[str, Any]] = Registry.of(
    "LiDAR preset",
    {
        # KITTI's HDL-64E: 10 Hz, two laser blocks, projected at 1242x375 (the defaults).
        "kitti": {},
        "hdl64e-5hz": {"azimuth_step_deg": azimuth_step_at(5.0)},
        "hdl64e-20hz": {"azimuth_step_deg": azimuth_step_at(20.0)},
        "uniform-beams": {"layout": "uniform"},
        # rsd's former default: 0.08 deg, projected at the output image's own resolution.
        "dense-legacy": {"azimuth_step_deg": 0.08, "native_width": 0, "native_height": 0},
    },
)


#: KITTI's LiDAR ground-truth densities (fraction of pixels with a depth) at 1242×375, for the
#: whole image and the Garg crop; derivation and sources in docs/noise.md ("KITTI's densities").
KITTI_DENSITY: dict[str, dict[str, float]] = {
    "raw": {"full": 0.045, "garg": 0.074},
    "annotated": {"full": 0.16, "garg": 0.26},
}


def native_camera(camera: Camera, params: LidarParams) -> Camera:
    """The camera a scan is projected with before resampling: ``camera`` at
    ``params.native_width × native_height`` (``camera`` itself when those are 0 or equal)."""
    if params.native_width == 0 or (params.native_width, params.native_height) == camera.size:
        return camera
    return camera.scaled(params.native_width, params.native_height)


def artefact_rates(
    depth: NDArray[np.floating],
    parallax: NDArray[np.bool_],
    through_glass: NDArray[np.bool_],
    status: NDArray[np.uint8],
) -> dict[str, float]:
    """What share of a LiDAR ground truth is flawed, and how.

    Returns
    -------
    dict
        ``bleeding`` — share of the pixels with a depth whose depth lies behind the surface the
        camera sees (parallax past a foreground edge, :func:`rsd.sensors.projection.parallax_mask`);
        ``through_glass`` — share of those pixels seen through a glass pane; ``dropouts`` — share of
        the firings that hit a surface in range but were lost (dark, grazing, base rate, glass).
    """
    pixels = max(1, int(np.count_nonzero(depth > 0)))
    lost = int(
        np.count_nonzero(
            (status == STATUS_CODES["dropped"]) | (status == STATUS_CODES["glass_dropped"])
        )
    )
    hit = lost + int(np.count_nonzero(status == STATUS_CODES["return"]))
    return {
        "bleeding": int(np.count_nonzero(parallax)) / pixels,
        "through_glass": int(np.count_nonzero(through_glass)) / pixels,
        "dropouts": lost / max(1, hit),
    }


@dataclass(frozen=True)
class LidarScan:
    """One emulated scan projected into the camera, with what the emulator did.

    Attributes
    ----------
    depth : ndarray of shape (H, W), float32
        Sparse z-depth in the camera, metres, 0 = no point.
    parallax : ndarray of shape (H, W), bool
        Pixels whose LiDAR depth lies behind the surface the camera sees because the LiDAR saw
        past a foreground edge (parallax errors); points seen through glass are not counted.
    through_glass : ndarray of shape (H, W), bool
        Pixels whose point was seen through a glass pane (the camera's depth there is the pane).
    exact_depth_at_points : ndarray of shape (H, W), float32
        Exact camera depth used for the parallax test at the pixels with a point (0 elsewhere).
    points_lidar : ndarray of shape (N, 3), float32
        Returned points in the LiDAR frame of the current frame, metres.
    beam, azimuth_index : ndarray of shape (N,), int16 / int32
        Laser and firing of each point in :attr:`pattern`.
    frame_offset : ndarray of shape (N,), int16
        Frame the point was scanned in, relative to the current one (0 for a raw scan).
    status : ndarray of shape (F, B, A), uint8
        Outcome of every firing of each of the F sweeps (:data:`STATUS_CODES`).
    pattern : ScanPattern
    params : LidarParams
    mode : str
        ``"raw"`` or ``"annotated"``.
    rounding : str
        Pixel rule used by the projection.
    density : float
        Fraction of Garg-crop pixels with a depth.
    extra : dict
        Mode-specific facts (e.g. the annotated filter's counts).
    """

    depth: NDArray[np.float32]
    parallax: NDArray[np.bool_]
    through_glass: NDArray[np.bool_]
    exact_depth_at_points: NDArray[np.float32]
    points_lidar: NDArray[np.float32]
    beam: NDArray[np.int16]
    azimuth_index: NDArray[np.int32]
    frame_offset: NDArray[np.int16]
    status: NDArray[np.uint8]
    pattern: ScanPattern
    params: LidarParams
    mode: str = "raw"
    rounding: str = "kitti"
    density: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        """Points returned by the sweep(s) (before projection)."""
        return len(self.points_lidar)

    def metadata(self) -> dict[str, Any]:
        """JSON-ready summary: density, counts, artefact rates (:func:`artefact_rates`), status
        histogram, pattern and parameters."""
        codes = {
            name: int(np.count_nonzero(self.status == code)) for name, code in STATUS_CODES.items()
        }
        return {
            "mode": self.mode,
            "rounding": self.rounding,
            "density_garg": self.density,
            "density_full": float(np.count_nonzero(self.depth > 0) / self.depth.size),
            "pixels": int(np.count_nonzero(self.depth > 0)),
            "parallax_pixels": int(np.count_nonzero(self.parallax)),
            "through_glass_pixels": int(np.count_nonzero(self.through_glass)),
            "artefacts": artefact_rates(self.depth, self.parallax, self.through_glass, self.status),
            "points": self.n_points,
            "firings": codes,
            "pattern": self.pattern.to_dict(),
            "params": self.params.to_dict(),
            **self.extra,
        }


def frame_rng(seed: int, frame_index: int) -> np.random.Generator:
    """The generator of frame ``frame_index`` of a drive scanned with ``seed`` (order-independent);
    a negative index (a sweep before the drive's first frame, :func:`rsd.sensors.scan_annotated`)
    has its own stream."""
    j = int(frame_index)
    return np.random.default_rng(
        np.random.SeedSequence([int(seed), abs(j), 0x11DA6] + ([1] if j < 0 else []))
    )


def _beam_offsets(params: LidarParams, n_beams: int) -> NDArray[np.float64]:
    rng = np.random.default_rng(np.random.SeedSequence([params.calibration_seed, 0xBEA4]))
    return (
        rng.normal(0.0, params.beam_offset_deg, n_beams)
        if params.beam_offset_deg > 0
        else np.zeros(n_beams)
    )


def trace_sweep(
    caster: RayCaster,
    world_from_lidar: NDArray[np.float64],
    pattern: ScanPattern,
    params: LidarParams,
    rng: np.random.Generator,
) -> tuple[
    NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.uint8], NDArray[np.bool_]
]:
    """Trace one sweep from the LiDAR's mount.

    Parameters
    ----------
    caster : RayCaster
        The scene at this frame.
    world_from_lidar : ndarray of shape (4, 4)
        Pose of the LiDAR in the world.
    pattern : ScanPattern
    params : LidarParams
    rng : numpy.random.Generator

    Returns
    -------
    points_lidar : ndarray of shape (N, 3), float64
        Returned points, LiDAR frame, metres (nominal direction × measured range).
    beam, azimuth_index : ndarray of shape (N,), int64
    status : ndarray of shape (B, A), uint8 (:data:`STATUS_CODES`)
    through_glass : ndarray of shape (N,), bool
        Points whose ray passed through at least one glass pane.
    """
    n_b, n_a = pattern.shape
    el = pattern.elevation_deg[:, None] + _beam_offsets(params, n_b)[:, None]
    az = np.broadcast_to(pattern.azimuth_deg[None, :], (n_b, n_a))
    if params.jitter_elevation_deg > 0:
        el = el + rng.normal(0.0, params.jitter_elevation_deg, (n_b, n_a))
    if params.jitter_azimuth_deg > 0:
        az = az + rng.normal(0.0, params.jitter_azimuth_deg, (n_b, n_a))
    true_dirs = directions_from_angles(el, az).reshape(-1, 3)
    nominal = pattern.directions().reshape(-1, 3)
    rot = world_from_lidar[:3, :3]
    origin = world_from_lidar[:3, 3]
    dirs_w = true_dirs @ rot.T
    n = len(dirs_w)
    hits = caster.cast(np.broadcast_to(origin, (n, 3)).copy(), dirs_w)
    dist = np.asarray(hits.distance, dtype=np.float64).copy()
    cls = np.asarray(hits.class_id).copy()
    normal = np.asarray(hits.normal, dtype=np.float64).copy()
    albedo = np.asarray(hits.albedo, dtype=np.float64).copy()
    status = np.zeros(n, dtype=np.uint8)
    panes = np.zeros(n, dtype=np.int64)
    glass_id = int(SemanticClass.GLASS)

    # Glass: pass through (re-cast from just behind the pane), drop, or return from the pane.
    for _layer in range(params.max_glass_layers):
        at_glass = np.flatnonzero(np.isfinite(dist) & (cls == glass_id) & (status == 0))
        if len(at_glass) == 0:
            break
        u = rng.random(len(at_glass))
        dropped = at_glass[(u >= params.glass_pass) & (u < params.glass_pass + params.glass_drop)]
        status[dropped] = STATUS_CODES["glass_dropped"]
        through = at_glass[u < params.glass_pass]
        if len(through) == 0:
            break
        eps = 1e-3
        o2 = origin[None, :] + dirs_w[through] * (dist[through] + eps)[:, None]
        h2 = caster.cast(o2, dirs_w[through].copy())
        panes[through] += 1
        dist[through] = dist[through] + eps + np.asarray(h2.distance, dtype=np.float64)
        cls[through] = np.asarray(h2.class_id)
        normal[through] = np.asarray(h2.normal, dtype=np.float64)
        albedo[through] = np.asarray(h2.albedo, dtype=np.float64)

    live = status == 0
    miss = live & ~np.isfinite(dist)
    status[miss] = STATUS_CODES["miss"]
    live &= ~miss
    far = live & ((dist > params.max_range) | (dist < params.min_range))
    status[far] = STATUS_CODES["out_of_range"]
    live &= ~far

    # Surface-dependent drops (glass that was not passed returns like any surface).
    cos_inc = np.abs(np.einsum("ij,ij->i", normal, dirs_w))
    theta = np.degrees(np.arccos(np.clip(cos_inc, 0.0, 1.0)))
    p_drop = (
        params.base_drop
        + params.dark_drop * np.clip(1.0 - albedo / params.dark_albedo, 0.0, 1.0)
        + params.grazing_drop
        * np.clip((theta - params.grazing_start_deg) / (90.0 - params.grazing_start_deg), 0.0, 1.0)
    )
    p_drop = np.clip(p_drop, 0.0, 1.0)
    drop_draw = rng.random(n)
    dropped = live & (drop_draw < p_drop)
    status[dropped] = STATUS_CODES["dropped"]
    live &= ~dropped

    idx = np.flatnonzero(live)
    measured = dist[idx]
    if params.range_noise > 0:
        measured = measured + rng.normal(0.0, params.range_noise, len(idx))
    points = nominal[idx] * measured[:, None]
    beam, az_i = np.divmod(idx, n_a)
    return points, beam, az_i, status.reshape(n_b, n_a), panes[idx] > 0


def camera_depth_at(
    caster: RayCaster,
    camera: Camera,
    world_from_cam: NDArray[np.float64],
    rows: NDArray[np.integer],
    cols: NDArray[np.integer],
) -> NDArray[np.float64]:
    """Exact z-depth seen by the camera through the centres of the given pixels, metres (0 = miss)."""
    d_cam = np.stack(
        [
            (cols + 0.5 - camera.cx) / camera.fx,
            (rows + 0.5 - camera.cy) / camera.fy,
            np.ones(len(rows)),
        ],
        axis=-1,
    )
    norm = np.linalg.norm(d_cam, axis=1)
    dirs_w = (d_cam / norm[:, None]) @ world_from_cam[:3, :3].T
    origins = np.broadcast_to(world_from_cam[:3, 3], dirs_w.shape).copy()
    hits = caster.cast(origins, dirs_w)
    dist = np.asarray(hits.distance, dtype=np.float64)
    return np.where(np.isfinite(dist), dist / norm, 0.0)


def _pixels_of(winner: NDArray[np.int64], flags: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Per-pixel value of a per-point flag, via the projection's winner map (False where none)."""
    out = np.zeros(winner.shape, dtype=bool)
    has = winner >= 0
    out[has] = flags[winner[has]]
    return out


def _to_cam(
    cam_from_lidar: NDArray[np.floating], points_lidar: NDArray[np.floating]
) -> NDArray[np.float64]:
    c_l = np.asarray(cam_from_lidar, dtype=np.float64)
    return np.asarray(points_lidar, dtype=np.float64) @ c_l[:3, :3].T + c_l[:3, 3]


def _to_output(
    native_depth: NDArray[np.float32],
    native_flags: dict[str, NDArray[np.bool_]],
    camera: Camera,
    params: LidarParams,
) -> tuple[NDArray[np.float32], dict[str, NDArray[np.bool_]], dict[str, Any]]:
    """Resample a native-resolution map (and per-pixel flags) to ``camera``; returns the map, the
    flags and the facts recorded in :attr:`LidarScan.extra`."""
    depth, source = resample_sparse(native_depth, camera.shape, rule=params.resample)
    has = source >= 0
    flags = {}
    for name, flag in native_flags.items():
        out = np.zeros(camera.shape, dtype=bool)
        out[has] = flag.ravel()[source[has]]
        flags[name] = out
    facts = {
        "native_shape": [int(native_depth.shape[0]), int(native_depth.shape[1])],
        "resample": params.resample,
        "native_density_garg": crop_density(native_depth, "garg"),
        "native_density_full": float(np.count_nonzero(native_depth > 0) / native_depth.size),
    }
    return depth, flags, facts


def _parallax(
    depth: NDArray[np.float32],
    exact_depth: NDArray[np.floating] | None,
    caster: RayCaster | None,
    camera: Camera,
    world_from_cam: NDArray[np.float64],
    rel_tol: float,
    abs_tol: float,
) -> tuple[NDArray[np.bool_], NDArray[np.float32]]:
    rows, cols = np.nonzero(depth > 0)
    exact_at = np.zeros(depth.shape, dtype=np.float32)
    if exact_depth is not None:
        e = check_array(exact_depth, name="exact_depth", shape=depth.shape, dtype_kind="fiu")
        exact_at[rows, cols] = e[rows, cols]
    elif caster is not None and len(rows):
        exact_at[rows, cols] = camera_depth_at(caster, camera, world_from_cam, rows, cols)
    return parallax_mask(depth, exact_at, rel_tol=rel_tol, abs_tol=abs_tol), exact_at


def scan_frame(
    caster: RayCaster,
    camera: Camera,
    world_from_cam: NDArray[np.floating],
    cam_from_lidar: NDArray[np.floating],
    *,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
    frame: int = 0,
    params: LidarParams | None = None,
    exact_depth: NDArray[np.floating] | None = None,
    rounding: Rounding = "kitti",
    parallax_rel_tol: float = 0.05,
    parallax_abs_tol: float = 0.1,
    memo: SweepMemo | None = None,
) -> LidarScan:
    """Emulate one HDL-64E sweep (``raw`` mode) and project it into the camera.

    The sweep is projected at the native resolution (:func:`native_camera`) and resampled to
    ``camera`` (``params.resample``); the parallax test runs at ``camera``'s resolution.

    Parameters
    ----------
    caster : RayCaster
        The scene at this frame (world frame).
    camera : Camera
    world_from_cam : ndarray of shape (4, 4)
        Camera pose in the world.
    cam_from_lidar : ndarray of shape (4, 4)
        LiDAR mount in the camera frame (:func:`rsd.camera.cam_from_lidar_kitti`).
    seed, rng
        Randomness: a generator, or a seed (``seed=s`` equals ``rng=frame_rng(s, frame)``); one
        is required.
    frame : int
        With ``seed``: the sweep's frame index in its drive (the generator ``frame_rng(seed,
        frame)``, as the annotated mode's sweep ``frame``).
    params : LidarParams, optional
        Sensor model (defaults: :class:`LidarParams`).
    exact_depth : ndarray of shape (H, W), optional
        Exact camera z-depth at ``camera``'s resolution (metres, 0 = sky) for the parallax test;
        when omitted, the camera's view through the centre of every pixel that received a point
        is ray cast.
    rounding : {"kitti", "exact"}
        Pixel rule of the projection (:mod:`rsd.sensors.projection`).
    parallax_rel_tol, parallax_abs_tol : float
        Tolerances of :func:`rsd.sensors.projection.parallax_mask` (fraction, metres).
    memo : SweepMemo, optional
        The drive's traced sweeps (:class:`rsd.sensors.SweepMemo`, with ``seed`` and ``frame``,
        not ``rng``): the sweep is shared with the annotated maps of frames ``frame ± window``.

    Returns
    -------
    LidarScan
    """
    if memo is not None and (rng is not None or seed is None):
        raise RsdInputError(
            "scan_frame: a sweep memo needs seed= and frame= (the drive's sweep generator), not rng="
        )
    gen = _resolve_rng(seed, rng, frame)
    params = params or LidarParams()
    w_c = check_array(world_from_cam, name="world_from_cam", shape=(4, 4), dtype_kind="fiu").astype(
        np.float64
    )
    c_l = check_array(cam_from_lidar, name="cam_from_lidar", shape=(4, 4), dtype_kind="fiu").astype(
        np.float64
    )
    native = native_camera(camera, params)
    pattern = hdl64e_pattern(
        native,
        azimuth_step_deg=params.azimuth_step_deg,
        margin_deg=params.margin_deg,
        layout=params.layout,
    )
    if memo is None:
        points, beam, az_i, status, glass = trace_sweep(caster, w_c @ c_l, pattern, params, gen)
    else:
        assert seed is not None
        points, beam, az_i, status, glass = memo.sweep(
            frame, lambda _j: caster, w_c @ c_l, pattern, params, seed
        )
    native_depth, winner = project_points(_to_cam(c_l, points), native, rounding=rounding)
    depth, flags, facts = _to_output(
        native_depth, {"through_glass": _pixels_of(winner, glass)}, camera, params
    )
    through_glass = flags["through_glass"]
    parallax, exact_at = _parallax(
        depth, exact_depth, caster, camera, w_c, parallax_rel_tol, parallax_abs_tol
    )
    return LidarScan(
        depth=depth,
        parallax=parallax & ~through_glass,
        through_glass=through_glass,
        exact_depth_at_points=exact_at,
        points_lidar=points.astype(np.float32),
        beam=beam.astype(np.int16),
        azimuth_index=az_i.astype(np.int32),
        frame_offset=np.zeros(len(points), dtype=np.int16),
        status=status[None],
        pattern=pattern,
        params=params,
        mode="raw",
        rounding=rounding,
        density=crop_density(depth, "garg"),
        extra=facts,
    )


def _resolve_rng(
    seed: int | None, rng: np.random.Generator | None, frame: int = 0
) -> np.random.Generator:
    if rng is not None:
        return rng
    if seed is None:
        raise TypeError("scan: pass seed=... or rng=... (rsd has no global random state)")
    return frame_rng(seed, frame)
