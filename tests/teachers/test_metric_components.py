"""The metric emulator's components: cap and sky, band bias curve, thin structures, edge blur,
determinism and common random numbers, and old parameter sets."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.teachers import MetricTeacherParams, TeacherFrame, create, emulate_metric
from rsd.teachers.metric import METRIC_PRESETS, band_bias_curve

EXACT = dict(blur="none", scale_sigma=0.0, far_compression=0.0, field_sigma=0.0, artefact_rate=0.0)


def _ramp(h: int = 60, w: int = 200) -> np.ndarray:
    """Depth rising from 2 m to 150 m left to right, with the top 10 rows sky (0)."""
    d = np.tile(np.geomspace(2.0, 150.0, w), (h, 1))
    d[:10] = 0.0
    return d


@pytest.mark.parametrize("preset", sorted(METRIC_PRESETS))
def test_no_value_above_the_cap_and_sky_is_the_cap(preset: str, small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    params = METRIC_PRESETS[preset]
    assert params.max_depth_m == 80.0 and params.sky_m == 80.0
    for k, d in enumerate([*depths, _ramp()]):
        pred, _ = emulate_metric(
            d, replace(params, scale_bias=0.3), np.random.default_rng(k)
        )  # over-estimating
        assert pred.max() <= np.float32(80.0)
        assert np.all(pred[~(d > 0)] == np.float32(80.0))


def test_explicit_sky_depth_and_cap() -> None:
    d = _ramp()
    pred, _ = emulate_metric(
        d,
        MetricTeacherParams(**EXACT, max_depth_m=120.0, sky_depth_m=70.0),  # type: ignore[arg-type]
        np.random.default_rng(0),
    )
    assert np.all(pred[:10] == np.float32(70.0)) and pred.max() == np.float32(120.0)
    # a sky depth above the cap saturates at the cap
    assert MetricTeacherParams(sky_depth_m=200.0).sky_m == 80.0


def test_band_bias_curve_is_applied_per_band() -> None:
    bias = (0.3, 0.2, 0.1, 0.0, -0.1)
    params = MetricTeacherParams(**EXACT, band_bias=bias)  # type: ignore[arg-type]
    centres = np.array(params.band_depths_m)
    assert np.allclose(band_bias_curve(np.log(centres), params), bias)
    # at each centre the prediction is off by exactly that band's factor
    d = np.tile(centres, (4, 1))
    pred, _ = emulate_metric(d, params, np.random.default_rng(0))
    expected = np.minimum(centres * np.exp(bias), 80.0)
    assert np.allclose(pred[0], expected, rtol=1e-5)
    # constant beyond the outer centres, interpolated in ln d between them
    assert band_bias_curve(np.log([1.0, 500.0]), params) == pytest.approx([0.3, -0.1])
    mid = np.sqrt(centres[0] * centres[1])
    assert band_bias_curve(np.log([mid]), params)[0] == pytest.approx(0.25)


def test_band_bias_needs_one_value_per_band() -> None:
    with pytest.raises(RsdInputError, match="band_bias: expected one bias per band centre"):
        MetricTeacherParams(band_bias=(0.1, 0.2))
    with pytest.raises(RsdInputError, match="band_depths_m: expected increasing"):
        MetricTeacherParams(band_depths_m=(10.0, 5.0), band_bias=(0.0, 0.0))
    # lists (as a suite TOML gives them) become tuples
    p = MetricTeacherParams(band_depths_m=[5, 20], band_bias=[0.1, 0.0])  # type: ignore[arg-type]
    assert p.band_depths_m == (5.0, 20.0) and p.to_dict()["band_bias"] == [0.1, 0.0]


def test_thin_structures_take_the_background_depth() -> None:
    d = np.full((40, 1242), 30.0)  # at the reference width, so pixel sizes are taken as given
    d[:, 600:602] = 5.0  # a 2-px pole in front of a wall
    d[:, 200:220] = 5.0  # a 20-px wide object
    pred, _ = emulate_metric(
        d, MetricTeacherParams(**EXACT, thin_loss_px=12.0), np.random.default_rng(0)
    )  # type: ignore[arg-type]
    assert np.allclose(pred[:, 600:602], 30.0)  # the pole is gone
    assert np.allclose(pred[5:-5, 205:215], 5.0)  # the wide object stays


def test_edge_blur_makes_flying_pixels() -> None:
    d = np.full((40, 1242), 40.0)
    d[:, :600] = 5.0
    sharp, _ = emulate_metric(d, MetricTeacherParams(**EXACT), np.random.default_rng(0))  # type: ignore[arg-type]
    soft, _ = emulate_metric(
        d, MetricTeacherParams(**EXACT, edge_blur_px=8.0), np.random.default_rng(0)
    )  # type: ignore[arg-type]
    between = lambda p: int(np.count_nonzero((p > 6.0) & (p < 35.0)))  # noqa: E731
    assert between(sharp) == 0 and between(soft) >= 40 * 4
    assert np.allclose(soft[:, :20], 5.0, rtol=1e-3) and np.allclose(soft[:, -20:], 40.0, rtol=1e-3)


def test_deterministic_and_components_have_their_own_streams(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    params = METRIC_PRESETS["kitti-vkitti2"]
    a, da = emulate_metric(depths[0], params, np.random.default_rng(7))
    b, db = emulate_metric(depths[0], params, np.random.default_rng(7))
    assert a.tobytes() == b.tobytes() and da == db
    # switching the field off leaves the per-image scale draw unchanged (common random numbers)
    _, dc = emulate_metric(
        depths[0], replace(params, field_sigma=0.0, artefact_rate=0.0), np.random.default_rng(7)
    )
    assert dc["log_scale"] == da["log_scale"]


def test_old_parameter_sets_still_load(small_street: tuple) -> None:  # type: ignore[type-arg]
    _, _, _, depths, _ = small_street
    # the pre-cap kitti-vkitti2 preset, as a suite's metric_params would give it
    old = dict(
        preset="default",
        blur="edge-preserving",
        blur_radius_px=8.0,
        blur_eps=0.01,
        scale_bias=0.1234,
        scale_sigma=0.0340,
        far_pivot_m=20.0,
        far_compression=0.3170,
        field_sigma=0.1426,
        field_scale_px=150.0,
        artefact_rate=2.0,
        artefact_radius_px=30.0,
        artefact_sigma=1.0082,
        sky_depth_m=80.0,
        min_depth_m=0.5,
        max_depth_m=120.0,
    )
    t = create("metric-emulator", **old)
    out = t.predict(TeacherFrame("000000", 0, depth=depths[0]), seed=0)
    assert out.prediction.max() <= 120.0 and np.all(out.prediction[~(depths[0] > 0)] == 80.0)
    with pytest.raises(RsdInputError, match="unknown parameter"):
        create("metric-emulator", preset="kitti-vkitti2", sky_depth=80.0)
