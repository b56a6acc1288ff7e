"""The emulated stereo estimate and KITTI's consistency check against it."""

from __future__ import annotations

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.camera import Camera
from rsd.sensors import StereoCheck, stereo_consistent, stereo_disparity

CAM = Camera.kitti()
EXACT = StereoCheck(blur_radius_px=0, noise_px=0.0)


def _step(near: float = 5.0, far: float = 30.0, edge: int = 600) -> np.ndarray:
    depth = np.full(CAM.shape, far, dtype=np.float32)
    depth[:, edge:] = near  # foreground on the right
    return depth


def test_disparity_is_fx_baseline_over_depth_and_sky_has_none() -> None:
    depth = _step()
    depth[:50] = 0.0
    disp = stereo_disparity(depth, CAM, EXACT, np.random.default_rng(0))
    assert np.allclose(disp[100, 700:], CAM.fx * 0.54 / 5.0, rtol=1e-5)
    assert np.allclose(disp[100, 100:400], CAM.fx * 0.54 / 30.0, rtol=1e-5)
    assert np.all(disp[:50] == 0)


def test_background_hidden_from_the_right_camera_is_invalid() -> None:
    # The right camera sees the foreground shifted left by d_near, the background by d_far: the
    # background just left of the edge, d_near − d_far pixels wide, is hidden from it.
    disp = stereo_disparity(_step(), CAM, EXACT, np.random.default_rng(0))
    band = CAM.fx * 0.54 / 5.0 - CAM.fx * 0.54 / 30.0
    row = disp[200]
    hidden = 100 + np.flatnonzero(row[100:600] == 0)
    assert hidden.min() >= 600 - np.ceil(band) - 1 and hidden.max() == 599
    assert len(hidden) == pytest.approx(band, abs=2)
    # Left border: columns whose match would fall left of the right image.
    assert np.all(row[: int(CAM.fx * 0.54 / 30.0) - 1] == 0)


def test_smoothing_blends_the_two_sides_of_a_jump_and_noise_is_seeded() -> None:
    # Foreground on the left: the background right of its edge is seen by both cameras.
    depth = np.full(CAM.shape, 6.0, dtype=np.float32)
    depth[:, :600] = 5.0
    disp = stereo_disparity(
        depth, CAM, StereoCheck(blur_radius_px=2, noise_px=0.0), np.random.default_rng(0)
    )
    near, far = CAM.fx * 0.54 / 5.0, CAM.fx * 0.54 / 6.0
    assert far < disp[200, 599] < near and far < disp[200, 600] < near
    assert disp[200, 596] == pytest.approx(near, rel=1e-5) and disp[200, 603] == pytest.approx(
        far, rel=1e-5
    )
    noisy = [
        stereo_disparity(_step(), CAM, StereoCheck(), np.random.default_rng(s)) for s in (1, 1, 2)
    ]
    assert np.array_equal(noisy[0], noisy[1]) and not np.array_equal(noisy[0], noisy[2])
    with pytest.raises(RsdInputError, match="tolerance_px"):
        StereoCheck(tolerance_px=-1.0)


def test_consistency_keeps_agreeing_points_and_drops_the_rest() -> None:
    disp = stereo_disparity(_step(), CAM, EXACT, np.random.default_rng(0))
    lidar = np.zeros(CAM.shape, dtype=np.float32)
    lidar[200, 700] = 5.01  # agrees
    lidar[200, 701] = 30.0  # background seen past the edge onto the foreground
    lidar[200, 300] = 30.2  # agrees (0.07 px)
    lidar[200, 590] = 30.0  # hidden from the right camera: no stereo there
    keep = stereo_consistent(lidar, disp, CAM, EXACT)
    assert keep[200, 700] and keep[200, 300]
    assert not keep[200, 701] and not keep[200, 590]
    assert np.count_nonzero(keep) == 2
