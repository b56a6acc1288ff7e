"""ScaleShift: truthiness, apply, failure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rsd.calib import CalibrationError, ScaleShift


def test_success_is_truthy_and_applies_affine_map() -> None:
    fit = ScaleShift(2.0, -1.0, np.array([True, False, True]), estimator="ransac", n_points=3)
    assert fit and fit.ok
    assert fit.n_inliers == 2
    assert fit.inlier_fraction == pytest.approx(2 / 3)
    np.testing.assert_array_equal(fit.apply(np.array([0.0, 1.0, 2.5])), [-1.0, 1.0, 4.0])


def test_apply_keeps_float32_and_promotes_ints() -> None:
    fit = ScaleShift(2.0, 1.0)
    assert fit.apply(np.ones((2, 3), dtype=np.float32)).dtype == np.float32
    out = fit.apply(np.array([1, 2]))
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [3.0, 5.0])


def test_failure_is_falsy_with_reason_and_cannot_be_applied() -> None:
    fit = ScaleShift.failure("x is constant", estimator="lsq", n_points=5)
    assert not fit and not fit.ok
    assert math.isnan(fit.scale) and math.isnan(fit.shift)
    assert fit.reason == "x is constant"
    assert fit.inliers is None and fit.n_inliers is None and fit.inlier_fraction is None
    with pytest.raises(CalibrationError, match="x is constant"):
        fit.apply(np.zeros(3))
    assert "failed" in repr(fit)
