"""select_support and percentiles: exact p_low/p_high selection, validity, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rsd._validate import RsdInputError
from rsd.calib import SUPPORTS, UnknownNameError, percentiles, select_support
from tests.factories import make_calibration_frame


def _reference(
    depth: np.ndarray, low: float, high: float, valid: np.ndarray | None = None
) -> np.ndarray:
    ok = np.isfinite(depth) & (depth > 0)
    if valid is not None:
        ok &= valid
    p_low, p_high = np.percentile(depth[ok].astype(np.float64), [low, high])
    return ok & ((depth <= p_low) | (depth >= p_high))


def test_percentile_support_on_a_hand_made_frame() -> None:
    depth = np.arange(1.0, 21.0).reshape(4, 5)  # 1..20; p10 = 2.9, p90 = 18.1
    mask = select_support(depth)
    assert mask.dtype == np.bool_ and mask.shape == (4, 5)
    np.testing.assert_array_equal(np.flatnonzero(mask), [0, 1, 18, 19])


@pytest.mark.parametrize(
    ("low", "high"), [(10, 90), (5, 95), (25, 75), (0, 100), (50, 50), (33.3, 66.7)]
)
def test_percentile_support_selects_exactly_the_pixels_at_or_beyond_the_bounds(
    low: float, high: float
) -> None:
    frame = make_calibration_frame(seed=1)
    mask = select_support(frame.metric, low=low, high=high)
    np.testing.assert_array_equal(mask, _reference(frame.metric, low, high))


def test_support_includes_pixels_equal_to_the_bound() -> None:
    depth = np.array([[1.0, 2.0, 2.0, 2.0, 3.0, 4.0, 5.0, 5.0, 5.0, 9.0]])
    p_low, p_high = np.percentile(depth, [10, 90])
    mask = select_support(depth)
    np.testing.assert_array_equal(mask, (depth <= p_low) | (depth >= p_high))


def test_invalid_and_non_finite_pixels_are_never_support_and_do_not_shift_percentiles() -> None:
    frame = make_calibration_frame(height=60, width=200, seed=2)
    depth = frame.metric.copy()
    depth[:10] = 0.0
    depth[10, :5] = np.nan
    depth[11, :5] = np.inf
    depth[12, :5] = -3.0
    mask = select_support(depth)
    np.testing.assert_array_equal(mask, _reference(depth, 10, 90))
    assert not mask[:13, :5].any()


def test_caller_valid_mask_restricts_the_percentile_population() -> None:
    frame = make_calibration_frame(height=80, width=300, seed=3)
    valid = np.zeros(frame.metric.shape, dtype=bool)
    valid[:, :150] = True
    mask = select_support(frame.metric, valid)
    np.testing.assert_array_equal(mask, _reference(frame.metric, 10, 90, valid))


def test_all_strategy_is_every_valid_pixel() -> None:
    depth = np.array([[0.0, 1.0], [np.nan, 5.0]])
    np.testing.assert_array_equal(
        select_support(depth, strategy="all"), [[False, True], [False, True]]
    )


@pytest.mark.parametrize("strategy", list(SUPPORTS))
def test_no_valid_pixel_gives_an_all_false_mask(strategy: str) -> None:
    mask = select_support(np.zeros((4, 6)), strategy=strategy)
    assert mask.shape == (4, 6) and not mask.any()


def test_single_valid_pixel_is_its_own_support() -> None:
    depth = np.zeros((3, 3))
    depth[1, 1] = 7.0
    assert select_support(depth).sum() == 1


@settings(max_examples=60, deadline=None)
@given(
    values=hnp.arrays(np.float32, st.integers(1, 400), elements=st.floats(0.5, 100.0, width=32)),
    low=st.floats(0.0, 100.0),
    high=st.floats(0.0, 100.0),
)
def test_percentiles_equal_numpy(values: np.ndarray, low: float, high: float) -> None:
    np.testing.assert_array_equal(
        percentiles(values, (low, high)), np.percentile(values.astype(np.float64), [low, high])
    )


@pytest.mark.parametrize("order", ["random", "sorted", "reversed", "ties"])
def test_percentiles_equal_numpy_on_large_arrays_in_any_order(order: str) -> None:
    rng = np.random.default_rng(0)
    values = (rng.random(400_000) * 80).astype(np.float32)
    if order == "sorted":
        values.sort()
    elif order == "reversed":
        values = np.sort(values)[::-1].copy()
    elif order == "ties":
        values = np.round(values).astype(np.float32)
    qs = (10.0, 90.0, 0.0, 100.0, 0.001, 99.999)
    np.testing.assert_array_equal(
        percentiles(values, qs), np.percentile(values.astype(np.float64), qs)
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"strategy": "nope"}, "known: all, percentile"),
        ({"low": -1}, "low"),
        ({"high": 101}, "high"),
        ({"low": 60, "high": 40}, "low <= high"),
    ],
)
def test_bad_options_raise(kwargs: dict, match: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(RsdInputError, match=match):
        select_support(np.ones((3, 3)), **kwargs)


def test_bad_arrays_raise() -> None:
    with pytest.raises(RsdInputError, match="2-D"):
        select_support(np.ones(5))
    with pytest.raises(RsdInputError, match="shape"):
        select_support(np.ones((3, 3)), np.ones((2, 3), dtype=bool))
    with pytest.raises(RsdInputError, match="dtype"):
        select_support(np.ones((3, 3)), np.ones((3, 3)))
    with pytest.raises(UnknownNameError):
        select_support(np.ones((3, 3)), strategy="median")


# --------------------------------------------------------------------------- exact percentile paths


def _numpy(values: np.ndarray, qs: tuple[float, ...]) -> np.ndarray:
    return np.percentile(values.astype(np.float64), qs)


_QS = (0.0, 0.001, 10.0, 12.5, 50.0, 87.5, 90.0, 99.999, 100.0)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 4 * 8192, 4 * 8192 + 1, 60_000])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("kind", ["random", "all_equal", "two_values", "ties", "negative"])
def test_percentiles_equal_numpy_on_adversarial_data(n: int, dtype: type, kind: str) -> None:
    rng = np.random.default_rng(n)
    if kind == "random":
        values = rng.random(n) * 50
    elif kind == "all_equal":
        values = np.full(n, 7.25)
    elif kind == "two_values":  # p10 and p90 fall on a tie run, the bracket is a single value
        values = np.where(rng.random(n) < 0.5, 1.0, 2.0)
    elif kind == "ties":
        values = np.round(rng.random(n) * 4)
    else:
        values = rng.normal(size=n) * 1e3
    values = values.astype(dtype)
    np.testing.assert_array_equal(percentiles(values, _QS), _numpy(values, _QS))


def test_partition_ranks_equals_sorting() -> None:
    from rsd.calib.support import _partition_ranks

    rng = np.random.default_rng(3)
    values = np.round(rng.random(1000) * 30).astype(np.float32)  # many ties
    want = np.sort(values)
    for ranks in ([0], [999], [998, 999], [0, 1, 500, 501, 998, 999], [5, 5, 6], [3, 700, 4]):
        got = _partition_ranks(values, ranks)
        assert got == {k: float(want[k]) for k in ranks}


def test_bracket_miss_falls_back_to_the_full_partition(monkeypatch: pytest.MonkeyPatch) -> None:
    # The strided subsample (every 12th value of 100 000) sees only zeros, so its bracket for
    # p10 and p90 is [0, 0] (one merged bracket): far too few values inside; the counts must
    # catch it.
    import rsd.calib.support as support

    n = 100_000
    step = n // support._SUBSAMPLE
    rng = np.random.default_rng(4)
    values = (1.0 + rng.random(n) * 50).astype(np.float32)
    values[::step] = 0.0
    sizes: list[int] = []
    real = support._partition_ranks

    def spy(v: np.ndarray, ranks: list[int]) -> dict[int, float]:
        sizes.append(v.shape[0])
        return real(v, ranks)

    monkeypatch.setattr(support, "_partition_ranks", spy)
    qs = (10.0, 90.0)
    np.testing.assert_array_equal(percentiles(values, qs), _numpy(values, qs))
    assert sizes == [n]  # the bracket missed: the whole array was partitioned


def test_brackets_are_used_on_ordinary_data(monkeypatch: pytest.MonkeyPatch) -> None:
    import rsd.calib.support as support

    n = 200_000
    values = np.random.default_rng(5).random(n).astype(np.float32)
    sizes: list[int] = []
    real = support._partition_ranks

    def spy(v: np.ndarray, ranks: list[int]) -> dict[int, float]:
        sizes.append(v.shape[0])
        return real(v, ranks)

    monkeypatch.setattr(support, "_partition_ranks", spy)
    qs = (10.0, 90.0)
    np.testing.assert_array_equal(percentiles(values, qs), _numpy(values, qs))
    assert len(sizes) == 2 and max(sizes) < 0.05 * n  # only the bracketed few percent


def test_overlapping_brackets_are_merged() -> None:
    values = np.random.default_rng(6).random(300_000).astype(np.float32)
    qs = (49.99, 50.0, 50.01, 50.5)  # neighbouring ranks whose brackets overlap
    np.testing.assert_array_equal(percentiles(values, qs), _numpy(values, qs))
