"""Fit regions: which pixels a calibration may use, and percentiles taken over them."""

from __future__ import annotations

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.calib import DEFAULT_FIT_REGION, FIT_REGIONS, calibrate, fit_region_mask, pseudo_label
from rsd.calib.support import percentiles

CAP = 80.0


def _frame(seed: int = 0, h: int = 48, w: int = 64, sky_rows: int = 12):
    """A frame with sky on top: exact depth 0 there, the metric teacher at its cap, the relative
    teacher's disparity ~0 (as Depth Anything); elsewhere relative = a/d + b exactly."""
    rng = np.random.default_rng(seed)
    depth = rng.uniform(2.0, 60.0, (h, w)).astype(np.float32)
    depth[:sky_rows] = 0.0
    sky = depth == 0
    metric = np.where(sky, CAP, depth).astype(np.float32)
    a, b = 20.0, 0.3
    relative = np.where(sky, b, a / np.where(sky, 1.0, depth) + b).astype(np.float32)
    return depth, metric, relative, sky, (a, b)


def test_default_is_uncapped():
    assert DEFAULT_FIT_REGION == "uncapped"
    assert set(FIT_REGIONS) == {"all", "uncapped", "eval"}
    assert FIT_REGIONS["eval"].oracle and not FIT_REGIONS["uncapped"].oracle


def test_sky_never_enters_uncapped():
    _, metric, relative, sky, _ = _frame()
    for method in ("mse", "masked_mse", "ransac", "masked_ransac"):
        res = calibrate(metric, relative, method=method, space="disparity")
        assert res.fit_region == "uncapped"
        assert res.support is not None
        assert not (res.support & sky).any()
        assert res.n_valid == int((~sky).sum())
        assert res.summary()["fit_region"] == "uncapped"


def test_all_includes_sky():
    _, metric, relative, sky, _ = _frame()
    res = calibrate(metric, relative, method="mse", space="disparity", fit_region="all")
    assert res.n_valid == metric.size
    assert res.support[sky].all()


def test_percentiles_over_the_fit_region():
    _, metric, relative, sky, _ = _frame(seed=3)
    res = calibrate(metric, relative, method="masked_mse", space="disparity")
    lo, hi = percentiles(metric[~sky], (10.0, 90.0))
    expected = ~sky & ((metric <= lo) | (metric >= hi))
    np.testing.assert_array_equal(res.support, expected)
    # over the whole frame (fit_region="all") the 90th percentile is the cap: sky is the top support
    res_all = calibrate(metric, relative, method="masked_mse", space="disparity", fit_region="all")
    lo_a, hi_a = percentiles(metric.ravel(), (10.0, 90.0))
    np.testing.assert_array_equal(res_all.support, (metric <= lo_a) | (metric >= hi_a))
    assert hi_a == CAP


def test_uncapped_recovers_the_exact_map_that_all_misses():
    depth, metric, relative, sky, (a, b) = _frame(seed=1, sky_rows=20)
    exact = calibrate(metric, relative, method="masked_mse", space="disparity")
    # target 1/d = (1/a)·rel − b/a
    assert exact.scale == pytest.approx(1.0 / a, rel=1e-4)
    assert exact.shift == pytest.approx(-b / a, rel=1e-3)
    np.testing.assert_allclose(exact.depth[~sky], depth[~sky], rtol=1e-3)
    polluted = calibrate(metric, relative, method="masked_mse", space="disparity", fit_region="all")
    assert abs(polluted.scale / (1.0 / a) - 1.0) > 0.05


def test_eval_region_needs_a_mask_and_uses_it():
    _, metric, relative, _sky, _ = _frame()
    with pytest.raises(RsdInputError, match="eval"):
        calibrate(metric, relative, method="mse", fit_region="eval")
    region = np.zeros(metric.shape, bool)
    region[30:, :32] = True
    res = calibrate(
        metric, relative, method="mse", space="disparity", fit_region="eval", region=region
    )
    assert res.n_valid == int(region.sum())
    assert not (res.support & ~region).any()


def test_unknown_region_lists_known():
    _, metric, relative, _, _ = _frame()
    with pytest.raises(RsdInputError, match="uncapped"):
        calibrate(metric, relative, fit_region="sky-free")


def test_metric_cap_is_configurable():
    _, metric, relative, _sky, _ = _frame()
    res = calibrate(metric, relative, method="mse", space="disparity", metric_cap=30.0)
    assert res.n_valid == int((metric < 30.0).sum())
    with pytest.raises(RsdInputError, match="metric_cap"):
        calibrate(metric, relative, method="mse", metric_cap=0.0)


def test_fit_region_mask_matches_calibrate():
    _, metric, _relative, sky, _ = _frame()
    valid = metric > 0
    np.testing.assert_array_equal(fit_region_mask("uncapped", metric, valid), ~sky)
    np.testing.assert_array_equal(fit_region_mask("all", metric, valid), valid)


def test_pseudo_label_passes_the_region():
    depth, metric, relative, sky, _ = _frame(seed=2)
    label = pseudo_label(
        metric, relative, method="masked_mse", space="disparity", fit_region="uncapped"
    )
    np.testing.assert_allclose(label[~sky], depth[~sky], rtol=1e-3)


def test_calibrated_depths_stay_within_the_metric_teachers_range():
    depth, metric, relative, sky, _ = _frame(seed=4)
    relative = relative.copy()
    relative[sky] = 0.3 + 1e-4  # sky just above the shift: 1/(s·rel + t) of a few 10^4 m
    res = calibrate(metric, relative, method="masked_mse", space="disparity")
    assert res.depth.max() <= CAP and res.n_clipped == int(sky.sum())
    np.testing.assert_allclose(res.depth[~sky], depth[~sky], rtol=1e-3)
    free = calibrate(metric, relative, method="masked_mse", space="disparity", clip_to_cap=False)
    assert free.depth[sky].min() > 1e4 and free.n_clipped == 0
