from __future__ import annotations

import numpy as np
import pytest

from rsd.camera import (
    CAMERA_HEIGHT,
    LIDAR_HEIGHT,
    Camera,
    cam_from_lidar_kitti,
    world_from_cam_pose,
)
from rsd.classes import SemanticClass
from rsd.sensors import KITTI_DENSITY, STATUS_CODES, LidarParams, hdl64e_elevations, scan_frame
from tests.factories import AnalyticCaster, road_caster, step_caster, street_caster

POSE = world_from_cam_pose((0.0, 0.0, CAMERA_HEIGHT))


def _elevation_clusters(points: np.ndarray, gap_deg: float = 0.1) -> np.ndarray:
    el = np.degrees(np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1])))
    el = np.sort(el)[::-1]
    breaks = np.flatnonzero(-np.diff(el) > gap_deg)
    return np.array([c.mean() for c in np.split(el, breaks + 1)])


@pytest.mark.parametrize("layout", ["two-block", "uniform"])
def test_beams_recovered_from_a_flat_road_and_wall(layout: str) -> None:
    # The road catches the downward beams, a wall 40 m ahead the upward ones.
    params = LidarParams(layout=layout).noiseless()  # type: ignore[arg-type]
    scan = scan_frame(
        road_caster(wall_x=40.0),
        Camera.kitti(),
        POSE,
        cam_from_lidar_kitti(),
        seed=0,
        params=params,
    )
    recovered = _elevation_clusters(scan.points_lidar.astype(np.float64))
    assert len(recovered) == 64
    assert np.allclose(recovered, hdl64e_elevations(layout), atol=1e-4)  # type: ignore[arg-type]
    # Road rings lie at h / tan(-elevation) from the sensor.
    pts = scan.points_lidar.astype(np.float64)
    on_road = (np.abs(pts[:, 2] + LIDAR_HEIGHT) < 1e-3) & (pts[:, 0] < 40.0)  # not the wall's foot
    el = np.radians(hdl64e_elevations(layout)[scan.beam[on_road]])  # type: ignore[arg-type]
    assert np.allclose(
        np.hypot(pts[on_road, 0], pts[on_road, 1]), LIDAR_HEIGHT / np.tan(-el), rtol=1e-4
    )


def test_noisy_scan_still_recovers_beam_angles() -> None:
    scan = scan_frame(
        road_caster(wall_x=40.0),
        Camera.kitti(),
        POSE,
        cam_from_lidar_kitti(),
        seed=3,
        params=LidarParams(base_drop=0.0, dark_drop=0.0, grazing_drop=0.0),
    )
    pts = scan.points_lidar.astype(np.float64)
    el = np.degrees(np.arctan2(pts[:, 2], np.hypot(pts[:, 0], pts[:, 1])))
    per_beam = np.array([np.median(el[scan.beam == b]) for b in range(64)])
    # Reported angles are nominal; only the 2 cm range noise moves points, not their direction.
    assert np.allclose(per_beam, hdl64e_elevations(), atol=1e-3)
    # Range noise: road points scatter ~2 cm about the plane (jitter moves the true ray).
    road = (pts[:, 2] < -1.0) & (pts[:, 0] < 39.0)
    assert 0.005 < np.std(pts[road, 2] + LIDAR_HEIGHT) < 0.05


def test_same_seed_same_bytes_other_seed_differs() -> None:
    cam = Camera.kitti(621, 188)
    caster = road_caster(wall_x=40.0)
    a = scan_frame(caster, cam, POSE, cam_from_lidar_kitti(), seed=5)
    b = scan_frame(caster, cam, POSE, cam_from_lidar_kitti(), seed=5)
    c = scan_frame(caster, cam, POSE, cam_from_lidar_kitti(), seed=6)
    assert a.depth.tobytes() == b.depth.tobytes() and np.array_equal(a.status, b.status)
    assert a.depth.tobytes() != c.depth.tobytes()


def test_seed_or_rng_is_required() -> None:
    with pytest.raises(TypeError, match="seed"):
        scan_frame(road_caster(), Camera.kitti(64, 32), POSE, cam_from_lidar_kitti())


def test_sky_gives_misses_and_range_limit_holds() -> None:
    scan = scan_frame(
        road_caster(),
        Camera.kitti(),
        POSE,
        cam_from_lidar_kitti(),
        seed=0,
        params=LidarParams(max_range=50.0).noiseless(),
    )
    status = scan.status[0]
    assert np.all(status[hdl64e_elevations() >= 0] == STATUS_CODES["miss"])  # upward beams: sky
    assert np.count_nonzero(status == STATUS_CODES["out_of_range"]) > 0  # flat beams reach > 50 m
    assert np.hypot(scan.points_lidar[:, 0], scan.points_lidar[:, 1]).max() <= 50.0 + 1e-3


def test_dark_and_grazing_surfaces_drop_more() -> None:
    cam = Camera.kitti(621, 188)
    bright = scan_frame(road_caster(albedo=0.5), cam, POSE, cam_from_lidar_kitti(), seed=0)
    dark = scan_frame(road_caster(albedo=0.01), cam, POSE, cam_from_lidar_kitti(), seed=0)
    dropped = STATUS_CODES["dropped"]
    assert np.count_nonzero(dark.status == dropped) > 2 * np.count_nonzero(bright.status == dropped)
    # On a bright road drops come from grazing incidence: far rings (high beams) lose most.
    beam_drop = np.mean(bright.status[0] == dropped, axis=1)
    road_beams = np.flatnonzero(hdl64e_elevations() < -1.0)
    assert beam_drop[road_beams[0]] > 0.3 > 0.05 > beam_drop[road_beams[-1]]


def test_glass_passes_through_to_the_wall_behind() -> None:
    glass = AnalyticCaster(
        planes=[
            ((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 1, 0.3),
            ((30.0, 0.0, 0.0), (-1.0, 0.0, 0.0), 3, 0.5),
        ],
        boxes=[((10.0, -50.0, 0.0), (10.05, 50.0, 20.0), int(SemanticClass.GLASS), 0.1)],
    )
    params = LidarParams(glass_pass=1.0, glass_drop=0.0).noiseless()
    scan = scan_frame(glass, Camera.kitti(), POSE, cam_from_lidar_kitti(), seed=0, params=params)
    fwd, up = scan.points_lidar[:, 0], scan.points_lidar[:, 2]
    assert np.count_nonzero(np.abs(fwd - 30.27) < 0.01) > 1000  # the wall, behind the pane
    assert np.count_nonzero((np.abs(fwd - 10.27) < 0.06) & (up > -1.6)) == 0  # none from the pane
    # The camera sees the pane there: those pixels are flagged as seen through glass, not parallax.
    assert np.count_nonzero(scan.through_glass) > 500
    assert not np.any(scan.parallax & scan.through_glass)
    dropping = LidarParams(glass_pass=0.0, glass_drop=1.0).noiseless()
    scan = scan_frame(glass, Camera.kitti(), POSE, cam_from_lidar_kitti(), seed=0, params=dropping)
    assert np.count_nonzero(scan.status == STATUS_CODES["glass_dropped"]) > 1000
    assert np.all(scan.points_lidar[:, 0] < 10.27 + 0.06)  # only road points in front of the pane


def _parallax_band(
    cam: Camera, *, corner_x: float, edge_y: float, wall_x: float
) -> tuple[float, float]:
    """Image columns of wall points seen by the LiDAR past the box corner but hidden from the camera."""
    offset = cam_from_lidar_kitti()[:3, 3]  # LiDAR position in camera axes (x right, z forward)
    lidar_x, lidar_y = offset[2], -offset[0]  # world forward, world left relative to the camera
    y_cam = edge_y * wall_x / corner_x
    y_lidar = lidar_y + (edge_y - lidar_y) * (wall_x - lidar_x) / (corner_x - lidar_x)
    return cam.cx - cam.fx * y_lidar / wall_x, cam.cx - cam.fx * y_cam / wall_x


def test_parallax_errors_at_a_known_occluding_edge() -> None:
    cam = Camera.kitti()
    caster = step_caster(box_x=5.0, edge_y=0.2, wall_x=30.0)
    scan = scan_frame(
        caster,
        cam,
        POSE,
        cam_from_lidar_kitti(),
        seed=0,
        params=LidarParams().noiseless(),
        rounding="exact",
    )
    rows, cols = np.nonzero(scan.parallax)
    assert len(rows) > 50
    lo, hi = _parallax_band(cam, corner_x=7.0, edge_y=0.2, wall_x=30.0)  # the box is 2 m deep
    assert cols.min() >= np.floor(lo) - 1 and cols.max() <= np.ceil(hi) + 1
    # The LiDAR saw the road or the wall (30 m) behind the box, the camera sees its side (< 7 m).
    assert np.all((scan.depth[rows, cols] > 7.0) & (scan.depth[rows, cols] < 30.5))
    assert np.all(scan.exact_depth_at_points[rows, cols] < 7.0)
    assert np.count_nonzero(np.abs(scan.depth[rows, cols] - 30.0) < 0.1) > 20


@pytest.mark.parametrize("rounding", ["exact", "kitti"])
def test_parallax_vanishes_with_the_lidar_at_the_camera_centre(rounding: str) -> None:
    cam = Camera.kitti()
    at_camera = np.eye(4)
    at_camera[:3, :3] = cam_from_lidar_kitti()[:3, :3]
    scan = scan_frame(
        step_caster(),
        cam,
        POSE,
        at_camera,
        seed=0,
        params=LidarParams().noiseless(),
        rounding=rounding,
    )  # type: ignore[arg-type]
    assert scan.n_points > 10000
    assert np.count_nonzero(scan.parallax) == 0


@pytest.fixture(scope="module")
def street() -> AnalyticCaster:
    return street_caster(seed=0)


def _within(value: float, target: float, rel: float = 0.3) -> bool:
    return (1 - rel) * target <= value <= (1 + rel) * target


# Measured on the analytic street (seed 0) at the default (KITTI) settings: full 0.040-0.044,
# Garg 0.066-0.073 at every size (docs/noise.md); KITTI's: 0.045 and 0.074 (KITTI_DENSITY).
@pytest.mark.parametrize("size", [(1242, 375), (621, 188), (416, 128)])
def test_raw_density_is_kittis_at_every_resolution(
    street: AnalyticCaster, size: tuple[int, int]
) -> None:
    # Exact depth is ray cast at the pixels that got a point (no full render needed).
    scan = scan_frame(street, Camera.kitti(*size), POSE, cam_from_lidar_kitti(), seed=0)
    meta = scan.metadata()
    assert _within(meta["density_full"], KITTI_DENSITY["raw"]["full"])
    assert _within(meta["density_garg"], KITTI_DENSITY["raw"]["garg"])
    assert meta["density_garg"] == scan.density and meta["pattern"]["beams"] == 64
    assert meta["native_shape"] == [375, 1242] and meta["resample"] == "nearest"
    # The fraction of the scene covered is the native one, whatever the image size.
    assert meta["density_garg"] == pytest.approx(meta["native_density_garg"], rel=0.15)
    # Every stored depth comes from the scan; parallax pixels are a small minority.
    assert 0 < meta["parallax_pixels"] < 0.1 * meta["pixels"]
    rates = meta["artefacts"]
    assert rates["bleeding"] == pytest.approx(meta["parallax_pixels"] / meta["pixels"])
    assert rates["through_glass"] == pytest.approx(meta["through_glass_pixels"] / meta["pixels"])
    assert 0.02 < rates["dropouts"] < 0.3


def test_the_legacy_preset_projects_at_the_image_resolution_and_is_dense() -> None:
    # rsd's former default (0.08°, projected at the output size): nearly dense at 416x128.
    small = Camera.kitti(416, 128)
    scene = road_caster(wall_x=40.0)
    legacy = scan_frame(
        scene,
        small,
        POSE,
        cam_from_lidar_kitti(),
        seed=0,
        params=LidarParams.preset("dense-legacy"),
    )
    kitti = scan_frame(scene, small, POSE, cam_from_lidar_kitti(), seed=0)
    assert legacy.density > 0.4 > 0.1 > kitti.density
    assert "native_shape" in legacy.extra and legacy.extra["native_shape"] == [128, 416]
