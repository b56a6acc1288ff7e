from __future__ import annotations

import numpy as np
import pytest

from rsd.camera import CAMERA_HEIGHT, Camera, cam_from_lidar_kitti, world_from_cam_pose
from rsd.sensors import LidarParams, consistency_filter, frame_rng, scan_annotated, scan_frame
from tests.factories import step_caster, street_frames

POSES = [world_from_cam_pose((-5.0 + i, 0.0, CAMERA_HEIGHT)) for i in range(11)]


def test_consistency_filter_drops_a_far_point_among_near_ones() -> None:
    depth = np.zeros((9, 9), dtype=np.float32)
    depth[2:7, 2:7] = 10.0
    depth[4, 4] = 30.0  # seen behind the foreground
    depth[0, 8] = 5.0  # isolated: no support
    keep = consistency_filter(depth, radius=2, rel_tol=0.1, min_support=2)
    assert not keep[4, 4] and not keep[0, 8]
    assert keep[2:7, 2:7].sum() == 24


def test_annotated_accumulates_neighbours_and_filters_parallax() -> None:
    cam = Camera.kitti(621, 188)
    caster = step_caster(box_x=8.0)
    coarse = LidarParams(azimuth_step_deg=0.2)  # keeps the test fast
    scan = scan_annotated(lambda j: caster, cam, POSES, cam_from_lidar_kitti(), 5, seed=1, params=coarse)
    raw = scan_frame(caster, cam, POSES[5], cam_from_lidar_kitti(), rng=frame_rng(1, 5), params=coarse)
    assert scan.mode == "annotated" and scan.extra["frames"] == list(range(-5, 6))
    assert sorted(set(scan.frame_offset.tolist())) == list(range(-5, 6))
    assert scan.status.shape[0] == 11
    assert scan.density > 1.5 * raw.density
    # Sweep 5 inside the accumulation is the raw scan of frame 5 (same generator).
    own = scan.frame_offset == 0
    assert np.allclose(scan.points_lidar[own], raw.points_lidar, atol=1e-5)
    # The filter removes points seen behind the box edge; what is left has fewer such errors.
    unfiltered = scan_annotated(lambda j: caster, cam, POSES, cam_from_lidar_kitti(), 5, seed=1, params=coarse,
                                filter_rel_tol=np.inf, filter_min_support=0)
    assert scan.extra["filtered_out_pixels"] > 0
    assert np.count_nonzero(scan.parallax) < 0.5 * np.count_nonzero(unfiltered.parallax)


def test_annotated_window_clipped_at_the_drive_start() -> None:
    cam = Camera.kitti(310, 94)
    scan = scan_annotated(lambda j: step_caster(), cam, POSES, cam_from_lidar_kitti(), 1, seed=0, window=3,
                          params=LidarParams(azimuth_step_deg=0.5))
    assert scan.extra["frames"] == [-1, 0, 1, 2, 3]


@pytest.mark.slow
def test_annotated_density_on_the_street() -> None:
    camera, caster, poses, depths, _ = street_frames(11, seed=0)
    scan = scan_annotated(lambda j: caster, camera, poses, cam_from_lidar_kitti(), 5, seed=0, exact_depth=depths[5])
    raw = scan_frame(caster, camera, poses[5], cam_from_lidar_kitti(), rng=frame_rng(0, 5), exact_depth=depths[5])
    assert 2.0 * raw.density < scan.density < 0.9
