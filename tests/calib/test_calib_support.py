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
