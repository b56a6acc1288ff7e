from __future__ import annotations

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.camera import Camera
from rsd.sensors import (
    KITTI_AZIMUTH_STEP_DEG,
    LIDAR_PRESETS,
    LidarParams,
    azimuth_step_at,
    hdl64e_elevations,
    hdl64e_pattern,
)


@pytest.mark.parametrize("layout", ["two-block", "uniform"])
def test_beam_table_has_64_beams_over_the_datasheet_range(layout: str) -> None:
    el = hdl64e_elevations(layout)  # type: ignore[arg-type]
    assert el.shape == (64,)
    assert el[0] == pytest.approx(2.0) and el[-1] == pytest.approx(-24.9)
    assert np.all(np.diff(el) < 0)


def test_two_block_layout_steps() -> None:
    steps = -np.diff(hdl64e_elevations("two-block"))
    assert np.allclose(steps[:31], (2.0 + 8.33) / 31)
    assert steps[31] == pytest.approx(0.5)  # the gap between the blocks
    assert np.allclose(steps[32:], (24.9 - 8.83) / 31)


def test_unknown_layout_lists_known_ones() -> None:
    with pytest.raises(RsdInputError, match="two-block"):
        hdl64e_elevations("spiral")  # type: ignore[arg-type]


def test_pattern_covers_the_camera_field_of_view_plus_margin() -> None:
    cam = Camera.kitti()
    p = hdl64e_pattern(cam, azimuth_step_deg=0.08, margin_deg=5.0)
    left = np.degrees(np.arctan2(cam.cx, cam.fx)) + 5.0
    right = -np.degrees(np.arctan2(cam.width - cam.cx, cam.fx)) - 5.0
    assert p.azimuth_deg[0] == pytest.approx(left)
    assert right <= p.azimuth_deg[-1] < right + 0.08
    assert np.allclose(np.diff(p.azimuth_deg), -0.08)
    assert p.shape == (64, len(p.azimuth_deg))
    dirs = p.directions()
    assert np.allclose(np.linalg.norm(dirs, axis=-1), 1.0)
    summary = p.to_dict()
    assert summary["beams"] == 64 and summary["azimuth_step_deg"] == pytest.approx(0.08)


def test_default_azimuth_step_is_the_hdl64e_at_kittis_10_hz() -> None:
    # 20 833 firings per laser and second (1.33 M points/s over 64 lasers): 360° · f / 20 833.
    assert azimuth_step_at(10.0) == KITTI_AZIMUTH_STEP_DEG == pytest.approx(0.1728)
    assert azimuth_step_at(5.0) == pytest.approx(0.0864) and azimuth_step_at(20.0) == pytest.approx(
        0.3456
    )
    assert LidarParams().azimuth_step_deg == KITTI_AZIMUTH_STEP_DEG
    p = hdl64e_pattern(Camera.kitti())
    assert np.allclose(np.diff(p.azimuth_deg), -KITTI_AZIMUTH_STEP_DEG)
    # A full turn: 64 × 2 083 ≈ 133 000 firings, KITTI's ~120 000 points per scan less the misses.
    assert 64 * 360.0 / KITTI_AZIMUTH_STEP_DEG == pytest.approx(133_333, rel=1e-3)


def test_presets_name_other_sensor_settings() -> None:
    assert LidarParams.preset() == LidarParams()
    assert LidarParams.preset("hdl64e-5hz").azimuth_step_deg == pytest.approx(0.0864)
    assert LidarParams.preset("hdl64e-20hz").azimuth_step_deg == pytest.approx(0.3456)
    assert LidarParams.preset("uniform-beams").layout == "uniform"
    legacy = LidarParams.preset("dense-legacy", range_noise=0.0)
    assert (
        legacy.azimuth_step_deg,
        legacy.native_width,
        legacy.native_height,
        legacy.range_noise,
    ) == (0.08, 0, 0, 0.0)
    assert set(LIDAR_PRESETS) >= {
        "kitti",
        "hdl64e-5hz",
        "hdl64e-20hz",
        "uniform-beams",
        "dense-legacy",
    }
    with pytest.raises(RsdInputError, match="kitti"):
        LidarParams.preset("hdl32")
    with pytest.raises(RsdInputError, match="both 0"):
        LidarParams(native_width=0)
