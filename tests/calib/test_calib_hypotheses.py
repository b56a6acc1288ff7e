"""Hypothesis core: sampling without replacement, batched fits, scoring, preemptive selection."""

from __future__ import annotations

import numpy as np
import pytest

from rsd.calib._hypotheses import (
    _design,
    draw_hypotheses,
    draw_samples,
    score_hypotheses,
    select_hypothesis,
)
from rsd.calib._linear import lsq_fit_samples
from tests.factories import make_affine_points


@pytest.mark.parametrize("n_points", [50, 51, 80, 4999, 5000, 93_000])
def test_samples_have_distinct_indices_in_range(n_points: int) -> None:
    idx = draw_samples(n_points, iterations=300, sample_size=50, rng=np.random.default_rng(0))
    assert idx.shape == (300, 50)
    assert idx.min() >= 0 and idx.max() < n_points
    srt = np.sort(idx, axis=1)
    assert not (srt[:, 1:] == srt[:, :-1]).any()


@pytest.mark.parametrize("n_points", [60, 10_000])
def test_samples_are_uniform_over_points(n_points: int) -> None:
    idx = draw_samples(n_points, iterations=4000, sample_size=50, rng=np.random.default_rng(1))
    counts = np.bincount(idx.ravel(), minlength=n_points)
    expected = 4000 * 50 / n_points
    # Chi-square statistic of a uniform multinomial: mean n_points - 1, sd ~ sqrt(2·n_points).
    chi2 = float(((counts - expected) ** 2 / expected).sum())
    assert abs(chi2 - (n_points - 1)) < 6 * np.sqrt(2 * n_points)


def test_sampling_is_deterministic_per_seed() -> None:
    a = draw_samples(10_000, iterations=100, sample_size=50, rng=np.random.default_rng(7))
    b = draw_samples(10_000, iterations=100, sample_size=50, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)


def test_batched_fit_equals_polyfit_per_row_and_flags_constant_rows() -> None:
    rng = np.random.default_rng(2)
    xs = rng.random((5, 50))
    ys = 3.0 * xs - 2.0 + 0.1 * rng.standard_normal((5, 50))
    xs[3] = 0.7  # a constant row
    scale, shift, ok = lsq_fit_samples(xs, ys)
    np.testing.assert_array_equal(ok, [True, True, True, False, True])
    for i in (0, 1, 2, 4):
        np.testing.assert_allclose((scale[i], shift[i]), np.polyfit(xs[i], ys[i], 1), rtol=1e-10)
    assert np.isnan(scale[3])


def test_scores_count_inliers_and_msac_reward_by_hand() -> None:
    x = np.array([0.0, 1.0, 2.0, 3.0], dtype=np.float32)
    y = np.array([0.0, 1.05, 2.0, 9.0], dtype=np.float32)
    scale = np.array([1.0, 1.0])
    shift = np.array([0.0, 0.08])
    design = _design(x, y)
    counts = score_hypotheses(scale, shift, design, threshold=0.1, loss="ransac")
    np.testing.assert_array_equal(
        counts, [3, 3]
    )  # residuals (0, .05, 0, 6) and (.08, .03, .08, 5.92)
    reward = score_hypotheses(scale, shift, design, threshold=0.1, loss="msac")
    want = [3 * 0.01 - 0.05**2, 3 * 0.01 - (0.08**2 + 0.03**2 + 0.08**2)]
    np.testing.assert_allclose(reward, want, rtol=1e-5)
    assert reward[0] > reward[1]  # equal counts, MSAC prefers the tighter hypothesis


def test_scores_do_not_depend_on_blocking() -> None:
    x, y, _ = make_affine_points(300_000, outlier_fraction=0.3, noise=0.05, seed=1)
    hyp = draw_hypotheses(x, y, iterations=300, sample_size=2, rng=np.random.default_rng(0))
    design = _design(x.astype(np.float32), y.astype(np.float32))
    got = score_hypotheses(hyp.scale[:7], hyp.shift[:7], design, threshold=0.1, loss="ransac")
    r = np.abs(
        design[2]
        - (
            hyp.scale[:7, None].astype(np.float32) * design[0]
            + hyp.shift[:7, None].astype(np.float32)
        )
    )
    np.testing.assert_array_equal(got, (r <= np.float32(0.1)).sum(axis=1))


def test_preemptive_selection_finds_the_clear_winner() -> None:
    x, y, _ = make_affine_points(200_000, outlier_fraction=0.5, noise=0.02, seed=3)
    hyp = draw_hypotheses(x, y, iterations=1000, sample_size=2, rng=np.random.default_rng(1))
    x32, y32 = x.astype(np.float32), y.astype(np.float32)
    exact = score_hypotheses(hyp.scale, hyp.shift, _design(x32, y32), threshold=0.1, loss="ransac")
    exact[~hyp.ok] = -1
    chosen = select_hypothesis(
        hyp, x32, y32, threshold=0.1, loss="ransac", rng=np.random.default_rng(2)
    )
    assert chosen is not None
    index, score = chosen
    assert score == exact[index]
    assert score >= 0.995 * exact.max()


def test_selection_returns_none_when_every_sample_is_degenerate() -> None:
    x = np.full(100, 2.0)
    hyp = draw_hypotheses(x, x, iterations=10, sample_size=5, rng=np.random.default_rng(0))
    assert not hyp.ok.any()
    x32 = x.astype(np.float32)
    assert (
        select_hypothesis(hyp, x32, x32, threshold=0.1, loss="ransac", rng=np.random.default_rng(0))
        is None
    )


@pytest.mark.slow
@pytest.mark.parametrize("support", ["all", "percentile"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_consensus_is_within_half_a_percent_of_the_exhaustive_best_on_kitti_frames(
    support: str, seed: int
) -> None:
    from rsd.calib import fit_scale_shift, select_support
    from tests.factories import make_calibration_frame

    frame = make_calibration_frame(seed=seed)
    mask = select_support(frame.metric, strategy=support)
    x, y = frame.relative[mask], frame.metric[mask]
    fit = fit_scale_shift(x, y, seed=seed)  # the paper's settings, default preemptive schedule
    hyp = draw_hypotheses(x, y, iterations=1000, sample_size=50, rng=np.random.default_rng(seed))
    xd, yd = x.astype(np.float64), y.astype(np.float64)
    counts = np.array(
        [
            np.count_nonzero(np.abs(yd - (s * xd + t)) <= 0.1) if ok else -1
            for s, t, ok in zip(hyp.scale, hyp.shift, hyp.ok)
        ]
    )
    assert fit.hypothesis is not None
    assert counts[fit.hypothesis] >= 0.995 * counts.max()


@pytest.mark.parametrize("width", [8, 16, 2040, 2048, 4080, 4088, 21840, 21848])
def test_row_counts_equal_a_plain_sum(width: int) -> None:
    from rsd.calib._hypotheses import _row_counts

    rng = np.random.default_rng(width)
    for p in (0.0, 0.3, 1.0):  # all-True rows stress the byte lanes' carries
        mask = rng.random((5, width)) < p
        np.testing.assert_array_equal(_row_counts(mask), mask.sum(axis=1))


@pytest.mark.parametrize("n_points", [1, 5, 8, 13, 1030, 2041, 70_001])
@pytest.mark.parametrize("n_hyp", [1, 12, 130])
def test_scores_equal_brute_force_at_any_block_shape(n_points: int, n_hyp: int) -> None:
    rng = np.random.default_rng(n_points + n_hyp)
    x = rng.random(n_points).astype(np.float32) * 10
    y = (2 * x + rng.normal(0, 0.2, n_points)).astype(np.float32)
    scale, shift = rng.normal(2, 0.02, n_hyp), rng.normal(0, 0.1, n_hyp)
    design = _design(x, y)
    r = np.abs(scale[:, None].astype(np.float32) * x + shift[:, None].astype(np.float32) - y)
    got = score_hypotheses(scale, shift, design, threshold=0.1, loss="ransac")
    np.testing.assert_array_equal(got, (r <= np.float32(0.1)).sum(axis=1))
    reward = score_hypotheses(scale, shift, design, threshold=0.1, loss="msac")
    want = np.maximum(np.float32(0.01) - r.astype(np.float64) ** 2, 0).sum(axis=1)
    np.testing.assert_allclose(reward, want, rtol=1e-4, atol=1e-6)


def test_redrawing_keeps_rows_without_duplicates() -> None:
    # Rows are redrawn only while they hold a duplicate: with few points most rows do, and the
    # result is still a uniform sample without replacement per row.
    idx = draw_samples(5000, iterations=2000, sample_size=50, rng=np.random.default_rng(8))
    assert all(np.unique(row).size == 50 for row in idx)
    assert idx.min() >= 0 and idx.max() < 5000
