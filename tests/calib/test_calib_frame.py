"""FrameCalibrator: one frame checked once, fitted many times, each fit equal to calibrate()."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from rsd.calib import METHODS, FrameCalibrator, calibrate
from rsd.testing import make_calibration_frame


def _same(a, b) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(a.depth, b.depth)
    assert (a.scale, a.shift, a.n_valid, a.n_support, a.fallback, a.reason) == (
        b.scale, b.shift, b.n_valid, b.n_support, b.fallback, b.reason,
    )  # fmt: skip
    assert (a.n_nonfinite, a.n_nonpositive, a.n_clipped, a.inlier_fraction) == (
        b.n_nonfinite, b.n_nonpositive, b.n_clipped, b.inlier_fraction,
    )  # fmt: skip
    if a.support is None:
        assert b.support is None
    else:
        np.testing.assert_array_equal(a.support, b.support)


@pytest.mark.parametrize("nonfinite", [False, True])
def test_every_method_space_and_region_equals_calibrate_to_the_bit(nonfinite: bool) -> None:
    f = make_calibration_frame(height=48, width=160, seed=3)
    metric, relative = f.metric.copy(), f.relative.copy()
    if nonfinite:
        metric[0, :7] = np.nan
        relative[5, 3:9] = np.inf
    region = np.zeros(metric.shape, bool)
    region[20:, 10:150] = True
    valid = np.ones(metric.shape, bool)
    valid[:, :4] = False
    frame = FrameCalibrator(metric, relative, valid=valid, region=region)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for fit_region in ("uncapped", "all", "eval"):
            for method in METHODS:
                for space in ("disparity", "depth"):
                    opts = {"method": method, "space": space, "fit_region": fit_region, "seed": 7,
                            "iterations": 50, "sample_size": 10}  # fmt: skip
                    alone = calibrate(metric, relative, valid=valid, region=region, **opts)
                    _same(frame.calibrate(**opts), alone)


def test_the_caller_s_arrays_stay_writable_and_the_shared_ones_are_read_only() -> None:
    f = make_calibration_frame(height=32, width=96, seed=1)
    metric, relative = f.metric.astype(np.float32), f.relative.astype(np.float32)
    frame = FrameCalibrator(metric, relative)
    first = frame.calibrate(method="masked_mse")
    second = frame.calibrate(method="masked_ransac", iterations=20, sample_size=5)
    assert metric.flags.writeable and relative.flags.writeable
    assert first.support is second.support  # the same support, selected once
    with pytest.raises(ValueError):
        first.support[0, 0] = True
    first.depth[0, 0] = 1.0  # each label is its own array


def test_bad_inputs_are_refused_by_the_constructor_as_calibrate_refuses_them() -> None:
    f = make_calibration_frame(height=16, width=32, seed=0)
    with pytest.raises(Exception, match="relative"):
        FrameCalibrator(f.metric, f.relative[:, :-1])
    frame = FrameCalibrator(f.metric, f.relative)
    with pytest.raises(Exception, match="region"):
        frame.calibrate(method="masked_mse", fit_region="eval")


def _fit_fields(r):  # type: ignore[no-untyped-def]
    f = r.fit
    inl = None if f.inliers is None else f.inliers.tobytes()
    return (f.scale, f.shift, inl, f.consensus, f.hypothesis, f.iterations, f.extra, f.n_points)


@pytest.mark.parametrize(
    "order",
    [
        ("ransac", "msac", "lo_ransac"),
        ("lo_ransac", "msac", "ransac"),
        ("msac", "lo_ransac", "ransac"),
    ],
)
def test_consensus_fits_sharing_hypotheses_equal_their_own_fits_in_any_order(order) -> None:  # type: ignore[no-untyped-def]
    f = make_calibration_frame(height=60, width=200, seed=5)
    frame = FrameCalibrator(f.metric, f.relative)
    for threshold in (0.1, 0.01, 0.002):  # a different threshold shares the draws only
        for prefix in ("", "masked_"):
            for space in ("disparity", "depth"):
                for method in order:
                    opts = {"method": prefix + method, "space": space, "seed": 11,
                            "iterations": 80, "sample_size": 12, "threshold": threshold}  # fmt: skip
                    alone = calibrate(f.metric, f.relative, **opts)
                    shared = frame.calibrate(**opts)
                    _same(shared, alone)
                    assert _fit_fields(shared) == _fit_fields(alone)


def test_consensus_fits_of_one_support_draw_their_hypotheses_once(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from rsd.calib import _fits

    calls = {"draw": 0, "select": 0}
    draw, select = _fits.draw_hypotheses, _fits.select_hypothesis

    def counting_draw(*a, **k):  # type: ignore[no-untyped-def]
        calls["draw"] += 1
        return draw(*a, **k)

    def counting_select(*a, **k):  # type: ignore[no-untyped-def]
        calls["select"] += 1
        return select(*a, **k)

    monkeypatch.setattr(_fits, "draw_hypotheses", counting_draw)
    monkeypatch.setattr(_fits, "select_hypothesis", counting_select)
    f = make_calibration_frame(height=40, width=120, seed=2)
    frame = FrameCalibrator(f.metric, f.relative)
    for method in ("masked_ransac", "masked_msac", "masked_lo_ransac"):
        frame.calibrate(method=method, iterations=40, sample_size=8)
    # lo_ransac reuses ransac's selection; msac its hypotheses with a selection of its own
    assert calls == {"draw": 1, "select": 2}
    frame.calibrate(method="masked_ransac", iterations=40, sample_size=8, seed=1)  # another seed
    assert calls == {"draw": 2, "select": 3}
    rng = np.random.default_rng(0)  # a generator: its state is the caller's, nothing is shared
    frame.calibrate(method="masked_ransac", iterations=40, sample_size=8, seed=rng)
    frame.calibrate(method="masked_lo_ransac", iterations=40, sample_size=8, seed=rng)
    assert calls == {"draw": 4, "select": 5}


def test_every_result_owns_its_inlier_mask_when_consensus_fits_share_their_work() -> None:
    f = make_calibration_frame(height=40, width=120, seed=4)
    opts = {"iterations": 40, "sample_size": 8}
    frame = FrameCalibrator(f.metric, f.relative)
    first = frame.calibrate(method="masked_ransac", **opts)
    want = first.fit.inliers.copy()
    first.fit.inliers[:] = False  # a caller may change its result's mask...
    again = frame.calibrate(method="masked_ransac", **opts)
    lo = frame.calibrate(method="masked_lo_ransac", **opts)
    np.testing.assert_array_equal(again.fit.inliers, want)  # ...without changing the next fit's
    assert again.fit.inliers.flags.writeable and lo.fit.inliers.flags.writeable
    alone = calibrate(f.metric, f.relative, method="masked_lo_ransac", **opts)
    np.testing.assert_array_equal(lo.fit.inliers, alone.fit.inliers)
