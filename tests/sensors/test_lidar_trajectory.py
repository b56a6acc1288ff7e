"""The annotated mode takes its ±5 sweeps along the drive's trajectory, rendered frames or not."""

from __future__ import annotations

import numpy as np
import pytest

from rsd.camera import CAMERA_HEIGHT, Camera, cam_from_lidar_kitti, world_from_cam_pose
from rsd.sensors import (
    KITTI_DENSITY,
    LidarParams,
    camera_depth_at,
    depth_spread,
    drive_sweeps,
    extend_poses,
    frame_rng,
    local_agreement,
    scan_annotated,
    scan_frame,
)
from tests.factories import render_depth_semantics, street_caster

COARSE = LidarParams(azimuth_step_deg=0.35)  # keeps the fast tests fast


def _poses(n: int, step: float = 1.0) -> list[np.ndarray]:
    return [world_from_cam_pose((step * i, 0.0, CAMERA_HEIGHT)) for i in range(n)]


def test_extend_poses_continues_the_drive_at_its_frame_spacing() -> None:
    pose_at = extend_poses(_poses(3, step=2.5))
    for j in (-5, -1, 0, 2, 3, 7):
        expected = world_from_cam_pose((2.5 * j, 0.0, CAMERA_HEIGHT))
        got = pose_at(j)
        assert got is not None and np.allclose(got, expected, atol=1e-9), j
    # A drive of one frame has no motion to continue.
    single = extend_poses(_poses(1))
    assert single(0) is not None and single(1) is None and single(-1) is None


def test_depth_spread_is_the_relative_range_of_a_pixels_points() -> None:
    cam = Camera(fx=10.0, fy=10.0, cx=2.0, cy=2.0, width=4, height=4)
    # Two points on the ray through pixel (1, 1) at 10 m and 12 m, one alone on pixel (3, 3).
    ray = np.array([(1.5 - 2.0) / 10.0, (1.5 - 2.0) / 10.0, 1.0])
    pts = np.stack([10.0 * ray, 12.0 * ray, np.array([0.15, 0.15, 1.0]) * 10.0])
    spread = depth_spread(pts, cam, rounding="exact")
    assert spread[1, 1] == pytest.approx(0.2)
    assert spread[3, 3] == 0.0 and np.count_nonzero(spread) == 1


def test_local_agreement_drops_both_sides_of_a_jump_and_keeps_a_gentle_slope() -> None:
    depth = np.zeros((7, 12), dtype=np.float32)
    depth[:, :6] = 10.0  # a wall at 10 m ...
    depth[:, 6:] = 20.0  # ... in front of one at 20 m: a jump between columns 5 and 6
    depth[3, 1] = 0.0  # a hole is no point
    keep = local_agreement(depth, rows=1, cols=2, rel_tol=0.05)
    assert not keep[:, 4:8].any()  # within 2 columns of the jump, on both sides
    assert keep[:, :4].sum() == 7 * 4 - 1 and keep[:, 8:].all()
    slope = np.tile(np.linspace(10.0, 10.6, 12, dtype=np.float32), (7, 1))  # 0.5 % a column
    assert local_agreement(slope, rows=1, cols=2, rel_tol=0.05).all()
    assert not local_agreement(np.zeros((3, 3)), rel_tol=0.05).any()


@pytest.fixture(scope="module")
def street() -> tuple[Camera, object, list[np.ndarray], np.ndarray]:
    cam = Camera.kitti(416, 128)
    caster = street_caster(seed=0)
    poses = _poses(3)
    exact, _ = render_depth_semantics(caster, cam, poses[1])
    return cam, caster, poses, exact


def test_a_short_drive_takes_the_sweeps_it_did_not_render(street) -> None:  # type: ignore[no-untyped-def]
    cam, caster, poses, exact = street
    along = scan_annotated(
        lambda j: caster,
        cam,
        poses,
        cam_from_lidar_kitti(),
        1,
        seed=0,
        params=COARSE,
        exact_depth=exact,
    )
    only = scan_annotated(
        lambda j: caster,
        cam,
        poses,
        cam_from_lidar_kitti(),
        1,
        seed=0,
        params=COARSE,
        exact_depth=exact,
        sweeps="drive",
    )
    assert along.extra["frames"] == list(range(-5, 6)) and along.extra["complete_window"]
    assert only.extra["frames"] == [-1, 0, 1] and not only.extra["complete_window"]
    assert along.density > 2.0 * only.density
    # The sweep of frame 5 (frame index 6: four frames past the drive's end) is the raw scan of
    # the extrapolated pose with that frame's generator.
    at6 = scan_frame(
        caster,
        cam,
        world_from_cam_pose((6.0, 0.0, CAMERA_HEIGHT)),
        cam_from_lidar_kitti(),
        rng=frame_rng(0, 6),
        params=COARSE,
    )
    own = along.frame_offset == 5
    cam1_from_cam6 = np.linalg.inv(poses[1]) @ world_from_cam_pose((6.0, 0.0, CAMERA_HEIGHT))
    lidar = cam_from_lidar_kitti()
    moved = np.linalg.inv(lidar) @ cam1_from_cam6 @ lidar
    expected = at6.points_lidar.astype(np.float64) @ moved[:3, :3].T + moved[:3, 3]
    assert np.allclose(along.points_lidar[own], expected, atol=1e-4)


def test_a_sweep_off_the_built_road_makes_the_window_incomplete(street) -> None:  # type: ignore[no-untyped-def]
    cam, caster, poses, exact = street
    built = lambda j: j >= -2  # noqa: E731  (the road starts 2 m behind the first frame)
    kept = scan_annotated(
        lambda j: caster,
        cam,
        poses,
        cam_from_lidar_kitti(),
        1,
        seed=0,
        params=COARSE,
        exact_depth=exact,
        built=built,
    )
    assert kept.extra["frames"] == list(range(-3, 6)) and not kept.extra["complete_window"]
    assert kept.density > 0
    dropped = scan_annotated(
        lambda j: caster,
        cam,
        poses,
        cam_from_lidar_kitti(),
        1,
        seed=0,
        params=COARSE,
        exact_depth=exact,
        built=built,
        incomplete="drop",
    )
    assert dropped.extra["dropped_incomplete"] and dropped.density == 0.0


class _SceneDrive:
    """A drive of ``frames`` frames of a built scene (no render: exact depth is ray cast)."""

    def __init__(self, recipe: str, seed: int, frames: int, camera: Camera) -> None:
        from rsd.render.casters import MitsubaRayCaster
        from rsd.render.mitsuba_scene import MitsubaScene
        from rsd.scene import load_recipe
        from rsd.scene.builder import build_scene

        self.scene = build_scene(load_recipe(recipe), seed, frames=frames)
        self._mitsuba = MitsubaScene(self.scene)
        self._caster = MitsubaRayCaster
        self.camera = camera
        self.cam_from_lidar = cam_from_lidar_kitti()
        self.frame_names = [f"{i:06d}" for i in range(frames)]

    def world_from_cam(self, frame: int | str) -> np.ndarray:
        return self.scene.world_from_cam(int(frame))

    def ray_caster(self, frame: int | str):  # type: ignore[no-untyped-def]
        return self._caster(self.scene, int(frame), mitsuba_scene=self._mitsuba)

    def exact(self, index: int, camera: Camera) -> np.ndarray:
        h, w = camera.shape
        rows, cols = np.divmod(np.arange(h * w), w)
        depth = camera_depth_at(
            self.ray_caster(index), camera, self.world_from_cam(index), rows, cols
        )
        return depth.reshape(h, w).astype(np.float32)


def _within(value: float, target: float, rel: float = 0.3) -> bool:
    return (1 - rel) * target <= value <= (1 + rel) * target


# A 3-frame drive at 416x128 (the quick suite's size): with the sweeps clipped to the rendered
# frames its annotated maps were 0.065-0.073 of the image, 0.11-0.12 of the Garg crop.
@pytest.mark.slow
@pytest.mark.parametrize("recipe", ["urban", "residential", "highway"])
def test_a_three_frame_drive_gets_kittis_annotated_density(recipe: str) -> None:
    drive = _SceneDrive(recipe, seed=1, frames=3, camera=Camera.kitti(416, 128))
    caster_at, built = drive_sweeps(drive)  # type: ignore[arg-type]
    poses = [drive.world_from_cam(j) for j in range(3)]
    # Sweeps past the drive's ends see its vehicles where they are at that time.
    assert caster_at(-4).frame == -4 and caster_at(1).frame == 1
    assert built(-5) and built(7) and not built(-10_000)
    scan = scan_annotated(
        caster_at,
        drive.camera,
        poses,
        drive.cam_from_lidar,
        1,
        seed=0,
        built=built,
        exact_depth=drive.exact(1, drive.camera),
    )
    meta = scan.metadata()
    assert meta["frames"] == list(range(-5, 6)) and meta["complete_window"]
    assert _within(meta["density_full"], KITTI_DENSITY["annotated"]["full"])
    assert _within(meta["density_garg"], KITTI_DENSITY["annotated"]["garg"])


# Measured before the grazing rule was changed (dropout from 80° incidence): 0.027 / 0.047.
@pytest.mark.slow
def test_highway_raw_density_is_kittis() -> None:
    drive = _SceneDrive("highway", seed=0, frames=11, camera=Camera.kitti())
    scan = scan_frame(
        drive.ray_caster(5),
        drive.camera,
        drive.world_from_cam(5),
        drive.cam_from_lidar,
        rng=frame_rng(0, 5),
    )
    meta = scan.metadata()
    assert _within(meta["density_full"], KITTI_DENSITY["raw"]["full"])
    assert _within(meta["density_garg"], KITTI_DENSITY["raw"]["garg"])


# Measured before the local agreement (1242x375: raw 0.32, annotated 0.34 of the points near a
# > 2 m jump more than 1 m off; 416x128: 0.10 and 0.11): the highway's far road and terrain.
@pytest.mark.slow
@pytest.mark.parametrize("size", [(1242, 375), (416, 128)])
def test_highway_annotated_is_cleaner_than_raw_near_jumps(size: tuple[int, int]) -> None:
    from rsd.sensors import edge_errors

    camera = Camera.kitti(*size)
    drive = _SceneDrive("highway", seed=0, frames=11, camera=camera)
    caster_at, built = drive_sweeps(drive)  # type: ignore[arg-type]
    poses = [drive.world_from_cam(j) for j in range(11)]
    exact = drive.exact(5, camera)
    raw = scan_frame(
        drive.ray_caster(5),
        camera,
        poses[5],
        drive.cam_from_lidar,
        rng=frame_rng(0, 5),
        exact_depth=exact,
    )
    ann = scan_annotated(
        caster_at, camera, poses, drive.cam_from_lidar, 5, seed=0, built=built, exact_depth=exact
    )
    raw_share, raw_n = edge_errors(raw.depth, exact)
    ann_share, ann_n = edge_errors(ann.depth, exact)
    assert raw_n > 100 and ann_n > raw_n
    assert ann_share < 0.7 * raw_share
    assert ann.extra["local_edge_pixels"] > 0
