"""calibrate / pseudo_label: methods, spaces, degenerate input, invalidation counts, determinism."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.calib import (
    METHODS,
    CalibrationFallbackWarning,
    NonFiniteInputWarning,
    UnknownNameError,
    calibrate,
    pseudo_label,
    select_support,
)
from tests.factories import make_calibration_frame


@pytest.fixture(scope="module")
def frame():  # type: ignore[no-untyped-def]
    return make_calibration_frame(height=120, width=400, seed=0)


@pytest.fixture(scope="module")
def exact_frame():  # type: ignore[no-untyped-def]
    """Metric teacher equal to the truth: every method must reproduce it."""
    f = make_calibration_frame(height=90, width=300, metric_noise=0.0, outlier_fraction=0.0, seed=1)
    return f


@pytest.mark.parametrize("method", [m for m in METHODS if m != "baseline"])
def test_every_method_recovers_exact_depth_affine_data(exact_frame, method: str) -> None:  # type: ignore[no-untyped-def]
    result = calibrate(exact_frame.metric, exact_frame.relative, method=method, space="depth")
    assert not result.fallback, result.reason
    assert result.scale == pytest.approx(exact_frame.scale, rel=1e-4)
    assert result.shift == pytest.approx(exact_frame.shift, abs=1e-3)
    np.testing.assert_allclose(result.depth, exact_frame.true_depth, rtol=1e-5, atol=1e-4)
    assert result.depth.dtype == np.float32 and result.depth.shape == exact_frame.metric.shape
    assert result.inlier_fraction == pytest.approx(1.0)


def test_disparity_space_round_trip_recovers_depth_exactly() -> None:
    f = make_calibration_frame(
        height=90, width=300, space="disparity", metric_noise=0.0, outlier_fraction=0.0, seed=2
    )
    for method in ("mse", "masked_ransac", "masked_lo_ransac", "huber"):
        result = calibrate(f.metric, f.relative, method=method, space="disparity")
        assert result.threshold == pytest.approx(0.1)  # the disparity default: 0.1 1/m
        assert result.scale == pytest.approx(f.scale, rel=1e-4)
        assert result.shift == pytest.approx(f.shift, rel=1e-3, abs=1e-6)
        np.testing.assert_allclose(result.depth, f.true_depth, rtol=1e-4)
        assert result.n_invalidated == 0


def test_inverse_depth_relative_input_is_exact_in_disparity_space() -> None:
    depth = np.linspace(2.0, 80.0, 50 * 60, dtype=np.float32).reshape(50, 60)
    out = pseudo_label(depth, 1.0 / depth, method="ransac", space="disparity")
    np.testing.assert_allclose(out, depth, rtol=1e-5)


def test_baseline_is_the_metric_teacher_unchanged(frame) -> None:  # type: ignore[no-untyped-def]
    result = calibrate(frame.metric, frame.relative, method="baseline", space="depth")
    np.testing.assert_array_equal(result.depth, frame.metric)
    assert result.fit is None and result.support is None and result.scale is None
    assert not result.fallback


def test_masked_ransac_recovers_the_frames_map(frame) -> None:  # type: ignore[no-untyped-def]
    result = calibrate(frame.metric, frame.relative, space="depth", fit_region="all")
    assert (
        result.method == "masked_ransac" and result.space == "depth" and result.fit_region == "all"
    )
    assert result.scale == pytest.approx(frame.scale, rel=0.05)
    np.testing.assert_array_equal(result.support, select_support(frame.metric))
    assert result.n_support == int(result.support.sum())
    assert 0.0 < result.inlier_fraction <= 1.0
    assert set(result.timings) == {"support", "fit", "apply", "total"}
    assert result.summary()["consensus"] == result.fit.consensus


@pytest.mark.parametrize("method", ["masked_ransac", "huber", "theil_sen", "masked_msac"])
def test_same_seed_gives_identical_bytes(frame, method: str) -> None:  # type: ignore[no-untyped-def]
    a = pseudo_label(frame.metric, frame.relative, method=method, seed=11, space="depth")
    b = pseudo_label(frame.metric, frame.relative, method=method, seed=11, space="depth")
    assert a.tobytes() == b.tobytes()


# --------------------------------------------------------------------------- invalid outputs


def test_non_positive_after_inversion_is_zeroed_and_counted() -> None:
    depth = np.linspace(2.0, 60.0, 40 * 50, dtype=np.float32).reshape(40, 50)
    relative = 1.0 / depth
    metric = depth.copy()
    metric[0, :7] = 0.0  # no metric value there: the fit ignores them, the output covers them
    relative[0, :7] = -1.0  # 1/d = -1 is not a depth
    relative[1, :3] = 1e-39  # 1/1e-39 overflows float32
    metric[1, :3] = 0.0
    result = calibrate(metric, relative, method="mse", space="disparity")
    assert result.n_nonpositive == 7
    assert result.n_overflow == 3
    assert result.n_invalidated == 10
    assert (result.depth[0, :7] == 0).all() and (result.depth[1, :3] == 0).all()
    assert np.isfinite(result.depth).all() and (result.depth >= 0).all()
    np.testing.assert_allclose(result.depth[2:], depth[2:], rtol=1e-5)


def test_non_positive_depth_space_values_are_zeroed_and_counted() -> None:
    depth = np.linspace(2.0, 60.0, 40 * 50, dtype=np.float32).reshape(40, 50)
    relative = depth / 2.0
    metric = depth.copy()
    metric[5, :4] = 0.0
    relative[5, :4] = -3.0
    result = calibrate(metric, relative, method="mse", space="depth")
    assert result.n_nonpositive == 4 and result.n_overflow == 0
    assert (result.depth[5, :4] == 0).all()


def test_restrict_to_valid_zeroes_pixels_without_metric_value() -> None:
    depth = np.linspace(2.0, 60.0, 40 * 50, dtype=np.float32).reshape(40, 50)
    metric = depth.copy()
    metric[:5] = 0.0
    full = calibrate(metric, depth, method="mse", space="depth").depth
    restricted = calibrate(metric, depth, method="mse", space="depth", restrict_to_valid=True).depth
    np.testing.assert_allclose(full[:5], depth[:5], rtol=1e-5)
    assert (restricted[:5] == 0).all()
    np.testing.assert_array_equal(restricted[5:], full[5:])


# --------------------------------------------------------------------------- degenerate input


def _fallback(metric, relative, **kw):  # type: ignore[no-untyped-def]
    with pytest.warns(CalibrationFallbackWarning) as caught:
        result = calibrate(metric, relative, **{"space": "depth", **kw})
    assert result.fallback and result.reason
    assert result.reason in str(caught[0].message)
    return result


def test_all_zero_metric_falls_back_with_a_warning() -> None:
    result = _fallback(np.zeros((20, 30), np.float32), np.ones((20, 30), np.float32))
    assert "no valid pixels" in result.reason
    assert not result.depth.any()


def test_all_false_valid_mask_falls_back() -> None:
    depth = np.linspace(1, 50, 600, dtype=np.float32).reshape(20, 30)
    result = _fallback(depth, depth, valid=np.zeros((20, 30), bool), method="mse")
    np.testing.assert_array_equal(result.depth, depth)


@pytest.mark.parametrize("method", ["mse", "masked_ransac", "huber", "theil_sen", "lo_ransac"])
def test_constant_relative_falls_back_to_the_metric_teacher(method: str) -> None:
    depth = np.linspace(1, 50, 3000, dtype=np.float32).reshape(50, 60)
    result = _fallback(depth, np.full_like(depth, 0.3), method=method)
    assert "constant" in result.reason
    np.testing.assert_array_equal(result.depth, depth)


def test_fewer_support_pixels_than_a_sample_falls_back() -> None:
    depth = np.linspace(1, 50, 100, dtype=np.float32).reshape(10, 10)  # 20 support pixels
    result = _fallback(depth, depth, method="masked_ransac")
    assert "sample_size" in result.reason
    assert calibrate(depth, depth, method="masked_mse", space="depth").scale == pytest.approx(1.0)


def test_non_finite_pixels_are_invalid_counted_and_warned(frame) -> None:  # type: ignore[no-untyped-def]
    metric, relative = frame.metric.copy(), frame.relative.copy()
    metric[3, :10] = np.nan
    relative[4, :5] = np.inf
    relative[5, :5] = -np.inf
    with pytest.warns(NonFiniteInputWarning, match="20 pixel"):
        result = calibrate(metric, relative, method="masked_mse", space="depth")
    assert result.n_nonfinite == 20
    assert (result.depth[4:6, :5] == 0).all()  # no relative value: nothing to calibrate
    # no metric value: calibrated from the relative value like any pixel without a metric value
    np.testing.assert_allclose(result.depth[3, :10], result.fit.apply(relative[3, :10]), rtol=1e-6)
    assert np.isfinite(result.depth).all()
    # The fit equals the one with those pixels masked out explicitly.
    valid = np.isfinite(metric) & np.isfinite(relative)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonFiniteInputWarning)
        masked = calibrate(
            np.where(valid, metric, 0),
            np.where(valid, relative, 0),
            method="masked_mse",
            space="depth",
            valid=valid,
        )
    assert result.scale == pytest.approx(masked.scale, rel=1e-12)
    with pytest.warns(NonFiniteInputWarning):
        base = calibrate(metric, relative, method="baseline", space="depth")
    assert (base.depth[3, :10] == 0).all() and np.isfinite(base.depth).all()


def test_all_nan_relative_falls_back() -> None:
    depth = np.linspace(1, 50, 600, dtype=np.float32).reshape(20, 30)
    with pytest.warns(NonFiniteInputWarning), pytest.warns(CalibrationFallbackWarning):
        result = calibrate(depth, np.full_like(depth, np.nan), method="mse", space="depth")
    assert result.fallback and result.n_nonfinite == depth.size
    assert not result.depth.any()  # no pixel has a usable value in both inputs


# --------------------------------------------------------------------------- API misuse


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"method": "nope"}, UnknownNameError, "masked_ransac"),
        ({"space": "log"}, UnknownNameError, "disparity"),
        ({"low": 70, "high": 30}, RsdInputError, "low <= high"),
        ({"threshold": -0.1}, RsdInputError, "threshold"),
        ({"iterations": 0}, RsdInputError, "iterations"),
        ({"valid": np.ones((2, 2), bool)}, RsdInputError, "shape"),
        ({"nonsense": 3}, RsdInputError, "known:"),
    ],
)
def test_bad_arguments_raise(kwargs: dict, error: type, match: str) -> None:  # type: ignore[type-arg]
    depth = np.ones((4, 5), np.float32)
    with pytest.raises(error, match=match):
        calibrate(depth, depth, **kwargs)


def test_bad_arrays_raise() -> None:
    with pytest.raises(RsdInputError, match="2-D"):
        pseudo_label(np.ones(5), np.ones(5))
    with pytest.raises(RsdInputError, match="shape"):
        pseudo_label(np.ones((4, 5)), np.ones((5, 4)))
    with pytest.raises(RsdInputError, match="dtype"):
        pseudo_label(np.ones((2, 2)), np.array([["a", "b"], ["c", "d"]]))


def test_depth_space_overflow_is_zeroed_and_counted() -> None:
    depth = np.linspace(2.0, 60.0, 40 * 50, dtype=np.float32).reshape(40, 50)
    metric = depth.copy()
    relative = depth * 0.5
    metric[0, :2] = 0.0
    relative[0, :2] = 3e38  # 2·3e38 overflows float32
    result = calibrate(metric, relative, method="mse", space="depth")
    assert result.scale == pytest.approx(2.0, rel=1e-5)
    assert result.n_overflow == 2 and (result.depth[0, :2] == 0).all()
    assert np.isfinite(result.depth).all()
