"""Batched torch calibration against the numpy engine: lsq exactly, ransac by inlier set and consensus."""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import numpy as np
import pytest
import torch

from rsd._validate import RsdInputError
from rsd.calib import CalibrationFallbackWarning, UnknownNameError, calibrate
from rsd.calib.torch import BATCHED_METHODS, calibrate_batch, to_numpy
from tests.factories import make_calibration_frame, make_separated_outlier_frame

CUDA = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")


@pytest.fixture(autouse=True, scope="module")
def _one_thread() -> Iterator[None]:
    # torch's intra-op pool on a shared, loaded machine costs far more than it gains at these sizes.
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _numpy(metric: np.ndarray, relative: np.ndarray, **kw):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationFallbackWarning)
        return [calibrate(m, r, **kw) for m, r in zip(metric, relative)]


#: Thresholds under which RANSAC rejects the separated outliers (the disparity default, 0.1 1/m, keeps
#: every pixel as the paper's RANSAC did; docs/calibration.md).
ROBUST_THRESHOLD = {"depth": 0.1, "disparity": 1e-3}


def _separated_batch(space: str, *, invalid: tuple[float, ...] = (0.0, 0.3, 0.6)):  # type: ignore[no-untyped-def]
    # 0.5 % outliers: the percentile support gathers them (their metric depth is 3-4x too far), and
    # still most 50-point samples of the support are clean.
    frames = [
        make_separated_outlier_frame(
            space=space, outlier_fraction=0.005, invalid_fraction=f, seed=i
        )
        for i, f in enumerate(invalid)
    ]
    return (
        np.stack([f[0] for f in frames]),
        np.stack([f[1] for f in frames]),
        np.stack([f[2] for f in frames]),
    )


def test_batched_methods_are_the_paper_lsq_and_ransac_ones() -> None:
    assert set(BATCHED_METHODS) == {"mse", "masked_mse", "ransac", "masked_ransac"}


# --------------------------------------------------------------------------- lsq: equal to numpy


@pytest.mark.parametrize("space", ["depth", "disparity"])
@pytest.mark.parametrize("method", ["mse", "masked_mse"])
def test_lsq_equals_numpy_with_different_valid_counts(method: str, space: str) -> None:
    # Frames with 0 %, 30 % and 70 % invalid pixels (padding differs per frame), one with NaN.
    frames = [make_calibration_frame(height=60, width=200, space=space, seed=s) for s in range(3)]
    metric = np.stack([f.metric for f in frames])
    relative = np.stack([f.relative for f in frames])
    rng = np.random.default_rng(0)
    metric[1][rng.random(metric[1].shape) < 0.3] = 0.0
    metric[2][rng.random(metric[2].shape) < 0.7] = 0.0
    relative[2, 0, :5] = np.nan
    with pytest.warns(Warning):
        expected = [calibrate(m, r, method=method, space=space) for m, r in zip(metric, relative)]
    with pytest.warns(Warning, match="NaN/inf"):
        got = calibrate_batch(metric, relative, method=method, space=space, device="cpu")
    arrays = to_numpy(got)
    for i, exp in enumerate(expected):
        assert arrays["ok"][i] and not exp.fallback
        assert arrays["scale"][i] == pytest.approx(exp.scale, rel=1e-5)
        assert arrays["shift"][i] == pytest.approx(exp.shift, rel=1e-5, abs=1e-7)
        assert arrays["n_valid"][i] == exp.n_valid and arrays["n_support"][i] == exp.n_support
        assert arrays["n_nonfinite"][i] == exp.n_nonfinite
        np.testing.assert_array_equal(arrays["support"][i], exp.support)
        np.testing.assert_allclose(arrays["depth"][i], exp.depth, rtol=1e-5, atol=1e-6)
        assert got.inlier_fraction[i].item() == pytest.approx(exp.inlier_fraction, abs=2e-4)
    assert len({int(n) for n in arrays["n_support"]}) == 3


def test_percentile_support_is_identical_on_large_frames() -> None:
    # 375x400 frames: more than 4·8192 valid values, so the bracketed order statistics are used.
    frames = [make_calibration_frame(height=375, width=400, seed=s) for s in (5, 6)]
    metric = np.stack([f.metric for f in frames])
    relative = np.stack([f.relative for f in frames])
    got = calibrate_batch(metric, relative, method="masked_mse", device="cpu", space="depth")
    for i, exp in enumerate(_numpy(metric, relative, method="masked_mse")):
        np.testing.assert_array_equal(got.support[i].numpy(), exp.support)


def test_lsq_recovers_exact_affine_data() -> None:
    f = make_calibration_frame(height=40, width=120, metric_noise=0.0, outlier_fraction=0.0, seed=2)
    got = calibrate_batch(f.metric, f.relative, method="mse", device="cpu", space="depth")
    assert got.scale.item() == pytest.approx(f.scale, rel=1e-5)
    assert got.shift.item() == pytest.approx(f.shift, abs=1e-3)
    np.testing.assert_allclose(got.depth[0].numpy(), f.true_depth, rtol=1e-5)


# --------------------------------------------------------------------------- ransac


@pytest.mark.parametrize("space", ["depth", "disparity"])
@pytest.mark.parametrize("method", ["ransac", "masked_ransac"])
def test_ransac_finds_the_numpy_inlier_set_on_separated_outliers(method: str, space: str) -> None:
    metric, relative, is_outlier = _separated_batch(space)
    thr = ROBUST_THRESHOLD[space]
    got = calibrate_batch(
        metric, relative, method=method, space=space, device="cpu", seed=3, threshold=thr
    )
    expected = _numpy(metric, relative, method=method, space=space, seed=3, threshold=thr)
    for i, exp in enumerate(expected):
        mine = got.scale_shift(i)
        assert mine and exp.fit
        assert mine.inliers is not None and exp.fit.inliers is not None
        np.testing.assert_array_equal(mine.inliers, exp.fit.inliers)
        # the inliers are exactly the valid support pixels that are not outliers
        np.testing.assert_array_equal(got.inliers[i].numpy(), exp.support & ~is_outlier[i])
        assert mine.consensus == exp.fit.consensus == exp.fit.n_inliers
        assert mine.scale == pytest.approx(exp.fit.scale, rel=1e-5)
        assert mine.shift == pytest.approx(exp.fit.shift, rel=1e-5, abs=1e-8)
        np.testing.assert_allclose(got.depth[i].numpy(), exp.depth, rtol=1e-5)


@pytest.mark.parametrize("method", ["ransac", "masked_ransac"])
def test_ransac_consensus_within_half_a_percent_of_numpy_on_hard_data(method: str) -> None:
    # Hard data: 15 % of the pixels in biased rectangles and 3 % noise; with 50-point samples
    # almost every hypothesis is contaminated, so which one wins depends on the random stream.
    # Compared: the consensus summed over 3 frames × 3 seeds (each path with its own stream).
    frames = [make_calibration_frame(height=120, width=400, seed=s) for s in (0, 2, 3)]
    metric = np.stack([f.metric for f in frames])
    relative = np.stack([f.relative for f in frames])
    ours, theirs, ours_in, theirs_in = 0, 0, 0, 0
    for seed in range(3):  # fit_region "all": the far outliers are the point of the test
        got = calibrate_batch(
            metric,
            relative,
            method=method,
            device="cpu",
            seed=seed,
            fit_region="all",
            space="depth",
        )
        ours += int(got.consensus.sum())
        ours_in += int(got.n_inliers.sum())
        for exp in _numpy(
            metric, relative, method=method, seed=seed, fit_region="all", space="depth"
        ):
            theirs += int(exp.fit.consensus)
            theirs_in += int(exp.fit.n_inliers)
    assert abs(ours / theirs - 1.0) < 0.005, (ours, theirs)
    assert abs(ours_in / theirs_in - 1.0) < 0.005, (ours_in, theirs_in)


def test_ransac_small_frames_and_exhaustive_schedule() -> None:
    # 60 and 300 valid points: sample_size-sized sets and the random-key sampler; brute force.
    metric, relative, is_outlier = make_separated_outlier_frame(height=20, width=30, seed=4)
    batch_m = np.stack([metric, metric.copy()])
    batch_m[0].reshape(-1)[60:] = 0.0
    batch_m[1].reshape(-1)[300:] = 0.0
    batch_r = np.stack([relative, relative])
    for schedule in [(), ((1024, 160), (8192, 40))]:
        got = calibrate_batch(
            batch_m,
            batch_r,
            method="ransac",
            device="cpu",
            schedule=schedule,
            fit_region="all",
            space="depth",
        )
        assert got.ok.all()
        for i in range(2):
            valid = batch_m[i] > 0
            np.testing.assert_array_equal(got.inliers[i].numpy(), valid & ~is_outlier)
            assert int(got.n_support[i]) == [60, 300][i]


def test_ransac_deterministic_per_seed() -> None:
    frames = [make_calibration_frame(height=60, width=200, seed=s) for s in (0, 1)]
    metric = np.stack([f.metric for f in frames])
    relative = np.stack([f.relative for f in frames])
    a = calibrate_batch(metric, relative, method="ransac", device="cpu", seed=7, space="depth")
    b = calibrate_batch(metric, relative, method="ransac", device="cpu", seed=7, space="depth")
    c = calibrate_batch(metric, relative, method="ransac", device="cpu", seed=8, space="depth")
    assert torch.equal(a.scale, b.scale) and torch.equal(a.depth, b.depth)
    assert not torch.equal(a.consensus, c.consensus) or not torch.equal(a.scale, c.scale)


# --------------------------------------------------------------------------- failures and bad input


def test_failed_frames_fall_back_with_numpy_reasons() -> None:
    metric, relative, _ = make_separated_outlier_frame(height=20, width=30, seed=1)
    batch_m = np.stack([metric, np.zeros_like(metric), metric, metric])
    batch_r = np.stack([relative, relative, np.full_like(relative, 0.5), relative])
    batch_m[3].reshape(-1)[40:] = 0.0  # 40 valid points < sample_size 50
    for method in ("ransac", "mse"):
        with pytest.warns(CalibrationFallbackWarning, match="fits failed"):
            got = calibrate_batch(batch_m, batch_r, method=method, device="cpu", space="depth")
        expected = _numpy(batch_m, batch_r, method=method, space="depth")
        assert got.ok.tolist() == [not e.fallback for e in expected]
        assert list(got.reasons) == [e.reason for e in expected]
        for i, exp in enumerate(expected):
            np.testing.assert_allclose(got.depth[i].numpy(), exp.depth, rtol=1e-5)
            assert got.summary(i)["fallback"] == exp.fallback


def test_restrict_to_valid_and_nonpositive_counts() -> None:
    metric, relative, _ = make_separated_outlier_frame(height=20, width=30, seed=2)
    relative = relative.copy()
    relative[0, :3] = -10.0  # calibrated to a negative depth
    metric[1, :4] = 0.0
    got = calibrate_batch(
        metric, relative, method="ransac", device="cpu", restrict_to_valid=True, space="depth"
    )
    exp = calibrate(metric, relative, method="ransac", restrict_to_valid=True, space="depth")
    assert int(got.n_nonpositive[0]) == exp.n_nonpositive == 3
    assert (got.depth[0, 1, :4] == 0).all() and (got.depth[0, 0, :3] == 0).all()


def test_bad_input_raises() -> None:
    m = np.ones((2, 8, 8), np.float32)
    with pytest.raises(RsdInputError, match=r"no batched implementation.*masked_ransac"):
        calibrate_batch(m, m, method="huber", device="cpu", space="depth")
    with pytest.raises(UnknownNameError, match="known"):
        calibrate_batch(m, m, method="nope", device="cpu", space="depth")
    with pytest.raises(UnknownNameError):
        calibrate_batch(m, m, space="log", device="cpu")
    with pytest.raises(RsdInputError, match="relative: expected shape"):
        calibrate_batch(m, m[:, :4], device="cpu", space="depth")
    with pytest.raises(RsdInputError, match=r"\(B, H, W\)"):
        calibrate_batch(m[None], m[None], device="cpu", space="depth")
    with pytest.raises(RsdInputError, match="one size"):
        calibrate_batch([m[0], m[0, :4]], [m[0], m[0, :4]], device="cpu", space="depth")
    with pytest.raises(RsdInputError, match="sample_size"):
        calibrate_batch(m, m, sample_size=1, device="cpu", space="depth")


# --------------------------------------------------------------------------- CUDA (lent GPUs)


@CUDA
def test_cuda_equals_cpu() -> None:
    metric, relative, _ = _separated_batch("depth")
    for method in ("masked_mse", "masked_ransac"):
        cpu = calibrate_batch(metric, relative, method=method, device="cpu", space="depth")
        gpu = calibrate_batch(
            torch.from_numpy(metric).cuda(),
            torch.from_numpy(relative).cuda(),
            method=method,
            device="cuda",
            space="depth",
        )
        assert gpu.device.type == "cuda"
        torch.testing.assert_close(gpu.scale.cpu(), cpu.scale, rtol=1e-6, atol=0)
        assert torch.equal(gpu.inliers.cpu(), cpu.inliers)
        assert torch.equal(gpu.support.cpu(), cpu.support)
