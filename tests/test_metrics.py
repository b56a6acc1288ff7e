"""rsd.metrics: hand-computed answers, crops, the validity/clipping protocol, invariances, aggregation."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rsd._validate import RsdInputError
from rsd.metrics import (
    CROPS,
    METRIC_KEYS,
    EmptyFrameWarning,
    aggregate,
    compute,
    crop_bounds,
    crop_mask,
    register_crop,
    silog_dav2,
    valid_mask,
)
from tests.factories import road_depth, sparse_lidar

# ---------------------------------------------------------------------------------------------
# known answers

# Four pixels (gt, pred): (2, 1), (4, 4), (5, 6), (10, 8).
GT = np.array([[2.0, 4.0], [5.0, 10.0]])
PRED = np.array([[1.0, 4.0], [6.0, 8.0]])
LN2, LN12, LN125 = math.log(2.0), math.log(1.2), math.log(1.25)


def test_hand_computed_values_on_four_pixels():
    m = compute(PRED, GT, crop="none")
    # ratios max(p/g, g/p): 2, 1, 1.2, 1.25; the 1.25 does not pass d1 (strict "<").
    assert m["d1"] == 0.5
    assert m["d2"] == 0.75  # 1.25 < 1.5625 passes; 2 does not
    assert m["d3"] == 0.75  # 2 > 1.953125
    assert m["abs_rel"] == pytest.approx((1 / 2 + 0 + 1 / 5 + 2 / 10) / 4)  # = 0.225
    assert m["abs_rel"] == pytest.approx(0.225)
    assert m["sq_rel"] == pytest.approx((1 / 2 + 0 + 1 / 5 + 4 / 10) / 4)  # = 0.275
    assert m["rmse"] == pytest.approx(math.sqrt((1 + 0 + 1 + 4) / 4))
    assert m["rmse_log"] == pytest.approx(math.sqrt((LN2**2 + LN12**2 + LN125**2) / 4))
    assert m["rmse_log"] == pytest.approx(0.375329, abs=1e-6)
    assert m["log10"] == pytest.approx(math.log10(3.0) / 4)  # log10(2) + log10(1.2) + log10(1.25)
    mean_e = (-LN2 + LN12 - LN125) / 4  # e = ln p - ln g
    mean_e2 = (LN2**2 + LN12**2 + LN125**2) / 4
    assert m["silog"] == pytest.approx(100 * math.sqrt(mean_e2 - mean_e**2))
    assert m["silog"] == pytest.approx(32.74177, abs=1e-4)
    assert m["n_valid"] == 4
    assert set(m) == {*METRIC_KEYS, "n_valid"}


def test_silog_dav2_is_the_other_definition():
    mean_e = (-LN2 + LN12 - LN125) / 4
    mean_e2 = (LN2**2 + LN12**2 + LN125**2) / 4
    assert silog_dav2(PRED, GT, crop="none") == pytest.approx(math.sqrt(mean_e2 - 0.5 * mean_e**2))
    assert silog_dav2(PRED, GT, crop="none") != pytest.approx(
        compute(PRED, GT, crop="none")["silog"] / 100
    )


def test_perfect_prediction():
    gt = road_depth((30, 40), seed=1)
    m = compute(gt, gt, crop="none")
    assert (m["d1"], m["d2"], m["d3"]) == (1.0, 1.0, 1.0)
    for key in ("abs_rel", "sq_rel", "rmse", "rmse_log", "log10", "silog"):
        assert m[key] == pytest.approx(0.0, abs=1e-9)


def test_validity_range_and_clipping():
    gt = np.array([[0.0, 1e-3, 80.0, 50.0], [10.0, 10.0, np.nan, np.inf]])
    pred = np.array([[5.0, 5.0, 5.0, 200.0], [0.0, 10.0, 5.0, 5.0]])
    m = compute(pred, gt, crop="none")
    # valid: (50 vs 200 -> clipped 80), (10 vs 0 -> clipped 1e-3), (10 vs 10); bounds are strict
    assert m["n_valid"] == 3
    assert m["abs_rel"] == pytest.approx((30 / 50 + 9.999 / 10 + 0) / 3)
    assert m["rmse"] == pytest.approx(math.sqrt((30**2 + 9.999**2) / 3))
    assert m["d1"] == pytest.approx(1 / 3)  # ratios 1.6, 10000, 1
    assert m["d2"] == pytest.approx(1 / 3)
    assert m["d3"] == pytest.approx(2 / 3)
    # the bounds compare in the array's dtype: a float32 1e-3 is not above min_depth either
    assert compute(pred.astype(np.float32), gt.astype(np.float32), crop="none")["n_valid"] == 3
    # custom range: only gt in (5, 20)
    m2 = compute(pred, gt, crop="none", min_depth=5.0, max_depth=20.0)
    assert m2["n_valid"] == 2
    assert m2["abs_rel"] == pytest.approx((10 - 5) / 10 / 2)  # pred 0 clipped to 5


def test_extra_mask_restricts_pixels():
    mask = np.array([[True, False], [False, True]])
    m = compute(PRED, GT, crop="none", mask=mask)
    assert m["n_valid"] == 2
    assert m["abs_rel"] == pytest.approx((1 / 2 + 2 / 10) / 2)
    assert m["d1"] == 0.0


# ---------------------------------------------------------------------------------------------
# crops


def test_crop_bounds_at_kitti_size():
    assert crop_bounds((375, 1242), "garg") == (153, 371, 44, 1197)
    assert crop_bounds((375, 1242), "eigen") == (124, 342, 44, 1197)
    assert crop_bounds((375, 1242), "none") == (0, 375, 0, 1242)
    # truncation, not rounding: 0.99189189 * 10 = 9.92 -> 9; 0.96405229 * 20 = 19.28 -> 19
    assert crop_bounds((10, 20), "garg") == (4, 9, 0, 19)


@pytest.mark.parametrize("crop", ["garg", "eigen", "none"])
def test_crop_mask_is_exactly_the_window(crop):
    top, bottom, left, right = crop_bounds((375, 1242), crop)
    mask = crop_mask((375, 1242), crop)
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    assert rows[0] == top and rows[-1] == bottom - 1
    assert cols[0] == left and cols[-1] == right - 1
    assert mask.sum() == (bottom - top) * (right - left)


def test_garg_crop_pixels_at_the_border():
    gt = np.full((375, 1242), 10.0, dtype=np.float32)
    pred = gt.copy()
    for r, c in [(152, 500), (371, 500), (200, 43), (200, 1197)]:  # just outside
        pred[r, c] = 20.0
    m = compute(pred, gt)
    assert m["n_valid"] == 218 * 1153
    assert m["abs_rel"] == 0.0
    for r, c in [(153, 44), (370, 1196)]:  # first and last pixel inside
        pred[r, c] = 20.0
    m = compute(pred, gt)
    assert m["abs_rel"] == pytest.approx(2 * 1.0 / (218 * 1153))


def test_eigen_crop_counts():
    gt = np.full((375, 1242), 10.0, dtype=np.float32)
    assert compute(gt, gt, crop="eigen")["n_valid"] == 218 * 1153
    assert compute(gt, gt, crop="none")["n_valid"] == 375 * 1242
    assert valid_mask(gt, crop="eigen")[124:342, 44:1197].all()
    assert valid_mask(gt, crop="eigen").sum() == 218 * 1153


def test_unknown_crop_lists_the_known_ones():
    with pytest.raises(RsdInputError, match="garg, eigen, none"):
        compute(PRED, GT, crop="kitti")


def test_register_crop_adds_a_name():
    name = "test_centre_half"
    if name not in CROPS:
        register_crop(name, (0.25, 0.75, 0.25, 0.75))
    assert crop_bounds((8, 8), name) == (2, 6, 2, 6)
    with pytest.raises(RsdInputError, match="already registered"):
        register_crop(name, None)
    with pytest.raises(RsdInputError):
        register_crop("test_bad_crop", (0.8, 0.2, 0.0, 1.0))


# ---------------------------------------------------------------------------------------------
# bad input and empty frames


def test_empty_frame_gives_nan_and_a_warning():
    gt = np.zeros((4, 4))
    with pytest.warns(EmptyFrameWarning, match="no valid"):
        m = compute(np.ones((4, 4)), gt, crop="none")
    assert m["n_valid"] == 0
    assert all(math.isnan(m[k]) for k in METRIC_KEYS)
    with pytest.warns(EmptyFrameWarning):
        assert math.isnan(silog_dav2(np.ones((4, 4)), gt, crop="none"))


def test_mask_that_removes_everything_is_an_empty_frame():
    with pytest.warns(EmptyFrameWarning, match="extra mask"):
        m = compute(PRED, GT, crop="none", mask=np.zeros((2, 2), dtype=bool))
    assert m["n_valid"] == 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"pred": np.ones((3, 3)), "gt": np.ones((2, 2))},
            r"pred: expected shape \(2, 2\), got \(3, 3\)",
        ),
        ({"pred": np.ones(4), "gt": np.ones(4)}, "gt: expected 2-D"),
        (
            {"pred": np.ones((2, 2)), "gt": np.array([["a", "b"], ["c", "d"]])},
            "gt: expected dtype kind",
        ),
        ({"pred": PRED, "gt": GT, "mask": np.ones((2, 2))}, "mask: expected dtype kind"),
        ({"pred": PRED, "gt": GT, "mask": np.ones((3, 2), dtype=bool)}, "mask: expected shape"),
        ({"pred": PRED, "gt": GT, "min_depth": 0.0}, "min_depth"),
        ({"pred": PRED, "gt": GT, "min_depth": 10.0, "max_depth": 5.0}, "max_depth"),
        ({"pred": np.array([[np.nan, 4.0], [6.0, 8.0]]), "gt": GT}, "1 NaN/inf"),
    ],
)
def test_bad_input_raises(kwargs, match):
    kwargs.setdefault("crop", "none")
    with pytest.raises(RsdInputError, match=match):
        compute(**kwargs)


def test_nonfinite_prediction_outside_valid_pixels_is_ignored():
    pred = PRED.copy()
    pred[0, 0] = np.inf
    gt = GT.copy()
    gt[0, 0] = 0.0
    assert compute(pred, gt, crop="none")["n_valid"] == 3


def test_float32_and_float64_agree_on_kitti_frame():
    gt = sparse_lidar(road_depth(seed=3), density=0.2, seed=4)
    pred = road_depth(seed=5)
    m32 = compute(pred, gt)
    m64 = compute(pred.astype(np.float64), gt.astype(np.float64))
    assert m32["n_valid"] == m64["n_valid"] > 1000
    for k in METRIC_KEYS:
        assert m32[k] == pytest.approx(m64[k], rel=1e-6)


# ---------------------------------------------------------------------------------------------
# invariances (hypothesis)

_SHAPES = st.tuples(st.integers(2, 6), st.integers(2, 6))


@st.composite
def _frames(draw):
    shape = draw(_SHAPES)
    gt = draw(arrays(np.float64, shape, elements=st.floats(1.0, 5.0)))
    ratio = draw(arrays(np.float64, shape, elements=st.floats(0.5, 2.0)))
    return gt * ratio, gt


@settings(max_examples=60, deadline=None)
@given(frame=_frames(), power=st.integers(-3, 3))
def test_thresholds_invariant_when_both_scale_by_a_power_of_two(frame, power):
    pred, gt = frame
    k = 2.0**power  # exact in binary, so the ratios are bit-identical
    a = compute(pred, gt, crop="none")
    b = compute(pred * k, gt * k, crop="none")
    assert (a["d1"], a["d2"], a["d3"]) == (b["d1"], b["d2"], b["d3"])


@settings(max_examples=60, deadline=None)
@given(frame=_frames(), k=st.floats(0.1, 7.0))
def test_relative_metrics_invariant_when_both_scale(frame, k):
    pred, gt = frame
    a = compute(pred, gt, crop="none")
    b = compute(pred * k, gt * k, crop="none")
    for key in ("abs_rel", "rmse_log", "log10"):
        assert b[key] == pytest.approx(a[key], rel=1e-9, abs=1e-12)
    assert b["silog"] == pytest.approx(a["silog"], abs=1e-4)
    # metre-valued errors scale with k
    assert b["rmse"] == pytest.approx(k * a["rmse"], rel=1e-9, abs=1e-12)
    assert b["sq_rel"] == pytest.approx(k * a["sq_rel"], rel=1e-9, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(frame=_frames(), k=st.floats(0.1, 7.0))
def test_silog_invariant_when_only_pred_scales(frame, k):
    pred, gt = frame
    a = compute(pred, gt, crop="none")["silog"]
    b = compute(pred * k, gt, crop="none")["silog"]
    assert b == pytest.approx(a, abs=1e-4)


@settings(max_examples=30, deadline=None)
@given(frame=_frames(), k=st.floats(1.3, 3.0))
def test_global_pred_scaling_is_not_free_for_abs_rel(frame, k):
    # A sanity counterpart: abs_rel and rmse_log do change when only pred is scaled.
    _, gt = frame
    gt_only = compute(gt, gt, crop="none")
    scaled = compute(gt * k, gt, crop="none")
    assert gt_only["abs_rel"] == 0.0
    assert scaled["abs_rel"] == pytest.approx(k - 1.0)
    assert scaled["rmse_log"] == pytest.approx(math.log(k))
    assert scaled["silog"] == pytest.approx(0.0, abs=1e-4)


# ---------------------------------------------------------------------------------------------
# aggregate


def _frame(value: float, n_valid: int = 100) -> dict[str, float]:
    return {**dict.fromkeys(METRIC_KEYS, value), "n_valid": n_valid}


def test_aggregate_mean_is_the_plain_mean_over_frames():
    agg = aggregate([_frame(0.1, n_valid=10), _frame(0.3, n_valid=1000)])
    for k in METRIC_KEYS:
        assert agg[k] == pytest.approx(0.2)  # not pixel-weighted
    assert agg["n_frames"] == 2 and agg["n_empty"] == 0 and agg["n_valid"] == 1010


def test_aggregate_two_value_bootstrap_interval():
    # Resamples of {0, 1} have means 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4, so the 2.5 and
    # 97.5 percentiles of 1000 resample means are 0 and 1.
    agg = aggregate([_frame(0.0), _frame(1.0)])
    assert agg["abs_rel_ci"] == (0.0, 1.0)


def test_aggregate_constant_frames_have_a_zero_width_interval():
    agg = aggregate([_frame(0.25)] * 7)
    assert agg["rmse"] == 0.25
    assert agg["rmse_ci"] == (0.25, 0.25)


def test_aggregate_interval_contains_mean_narrows_and_is_deterministic():
    rng = np.random.default_rng(0)
    small = [_frame(v) for v in rng.normal(0.15, 0.05, 10)]
    large = [_frame(v) for v in rng.normal(0.15, 0.05, 1000)]
    for frames in (small, large):
        agg = aggregate(frames)
        for k in METRIC_KEYS:
            lo, hi = agg[f"{k}_ci"]
            assert lo <= agg[k] <= hi
    w_small = np.subtract(*aggregate(small)["abs_rel_ci"][::-1])
    w_large = np.subtract(*aggregate(large)["abs_rel_ci"][::-1])
    assert 0 < w_large < w_small / 5  # width shrinks like 1/sqrt(n): sqrt(100) = 10
    assert aggregate(small, seed=3) == aggregate(small, seed=3)
    assert aggregate(small, seed=3)["abs_rel_ci"] != aggregate(small, seed=4)["abs_rel_ci"]


def test_aggregate_interval_covers_the_true_mean_about_95_percent():
    # Statistical pass/fail: 200 experiments of 40 normal frames each.
    rng = np.random.default_rng(1)
    hits = 0
    for trial in range(200):
        values = rng.normal(1.0, 0.3, 40)
        lo, hi = aggregate([_frame(v) for v in values], n_boot=500, seed=trial, keys=("abs_rel",))[
            "abs_rel_ci"
        ]
        hits += lo <= 1.0 <= hi
    assert 0.88 <= hits / 200 <= 0.99


def test_aggregate_confidence_level_changes_width():
    frames = [_frame(v) for v in np.random.default_rng(2).normal(0.0, 1.0, 50)]
    lo90, hi90 = aggregate(frames, confidence=0.90)["d1_ci"]
    lo99, hi99 = aggregate(frames, confidence=0.99)["d1_ci"]
    assert lo99 < lo90 < hi90 < hi99


def test_aggregate_skips_and_counts_empty_frames():
    gt = np.zeros((4, 4))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EmptyFrameWarning)
        empty = compute(np.ones((4, 4)), gt, crop="none")
    agg = aggregate([_frame(0.2), empty, _frame(0.4)])
    assert agg["n_frames"] == 2 and agg["n_empty"] == 1
    assert agg["abs_rel"] == pytest.approx(0.3)
    nothing = aggregate([empty])
    assert nothing["n_frames"] == 0 and math.isnan(nothing["abs_rel"])
    assert all(math.isnan(x) for x in nothing["abs_rel_ci"])
    assert aggregate([])["n_frames"] == 0


def test_aggregate_of_real_compute_results():
    frames = []
    for seed in range(5):
        gt = sparse_lidar(road_depth((60, 200), seed=seed), density=0.3, seed=seed)
        pred = road_depth((60, 200), seed=seed + 100)
        frames.append(compute(pred, gt))
    agg = aggregate(frames)
    assert agg["n_frames"] == 5
    assert agg["abs_rel"] == pytest.approx(np.mean([f["abs_rel"] for f in frames]))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"confidence": 1.0}, "confidence"),
        ({"confidence": 0.0}, "confidence"),
        ({"n_boot": 0}, "n_boot"),
    ],
)
def test_aggregate_bad_options(kwargs, match):
    with pytest.raises(RsdInputError, match=match):
        aggregate([_frame(0.1)], **kwargs)


def test_aggregate_missing_key_names_the_frame():
    bad = _frame(0.1)
    del bad["silog"]
    with pytest.raises(RsdInputError, match=r"per_frame\[1\]: missing keys \['silog'\]"):
        aggregate([_frame(0.1), bad])


# --------------------------------------------------------------------------- paired bootstrap


def test_paired_bootstrap_equals_a_direct_computation() -> None:
    from rsd.metrics import paired_bootstrap

    rng = np.random.default_rng(5)
    a = rng.uniform(0.1, 0.3, 40)
    b = a + rng.normal(0.01, 0.01, 40)
    got = paired_bootstrap(a, b, n_boot=500, seed=3)
    d = a - b
    idx = np.random.default_rng(3).integers(0, d.size, size=(500, d.size))
    means = d[idx].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    assert got.mean == pytest.approx(d.mean())
    assert (got.lo, got.hi) == (pytest.approx(lo), pytest.approx(hi))
    assert got.n == 40 and got.resolved and got.verdict == "a < b"


def test_paired_bootstrap_unresolved_and_nan_frames() -> None:
    from rsd.metrics import paired_bootstrap

    rng = np.random.default_rng(0)
    a = rng.normal(0.0, 1.0, 30)
    b = a + rng.normal(0.0, 1.0, 30)  # no systematic difference
    b[3] = np.nan
    got = paired_bootstrap(a, b, n_boot=400)
    assert got.n == 29
    assert got.lo < 0 < got.hi and not got.resolved
    assert got.verdict == "not resolved at 29 frames"
    empty = paired_bootstrap([np.nan], [1.0])
    assert empty.n == 0 and not empty.resolved


def test_paired_bootstrap_rejects_unpaired() -> None:
    from rsd.metrics import paired_bootstrap

    with pytest.raises(RsdInputError):
        paired_bootstrap([1.0, 2.0], [1.0])


def test_bootstrap_intervals_equal_the_chunked_draw_to_the_bit_cached_or_not() -> None:
    """The one-draw path (indices drawn once per seed and shape, kept) gives the intervals of
    drawing them afresh each call, chunk by chunk as for large frame counts; a caller cannot
    change the kept indices."""
    from rsd.metrics import stats

    def fresh(values: np.ndarray, n_boot: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(seed)
        idx = rng.integers(0, values.shape[0], size=(n_boot, values.shape[0]))
        means = values[idx].mean(axis=1)
        alpha = (1.0 - 0.95) / 2.0  # as the library computes it (not exactly 0.025)
        lo, hi = np.percentile(means, [100.0 * alpha, 100.0 * (1.0 - alpha)], axis=0)
        return lo, hi

    rng = np.random.default_rng(3)
    for n, k, seed in [(1, 1, 0), (7, 1, 0), (7, 3, 0), (30, 9, 5), (30, 1, 5), (7, 1, 0)]:
        values = rng.normal(size=(n, k))
        got = stats._bootstrap_interval(values, confidence=0.95, n_boot=1000, seed=seed)
        want = fresh(values, 1000, seed)
        assert all(np.array_equal(g, w) for g, w in zip(got, want, strict=True)), (n, k)
    assert stats._resample_indices.cache_info().hits >= 2
    with pytest.raises(ValueError):
        stats._resample_indices(0, 7, 1000)[0, 0] = 1
    # Above the one-draw size the chunked loop runs (not kept); it draws the same stream.
    values = rng.normal(size=(600, 2))
    before = stats._resample_indices.cache_info().currsize
    chunked = stats._bootstrap_interval(values, confidence=0.95, n_boot=1000, seed=2)
    assert stats._resample_indices.cache_info().currsize == before
    assert all(np.array_equal(c, w) for c, w in zip(chunked, fresh(values, 1000, 2), strict=True))
