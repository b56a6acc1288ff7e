from __future__ import annotations

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.camera import Camera
from rsd.sensors import hdl64e_elevations, hdl64e_pattern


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
