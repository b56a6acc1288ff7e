"""valid_pixels + compute_at: compute's valid pixels found once, then compute to the bit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.metrics import (
    CROPS,
    EmptyFrameWarning,
    compute,
    compute_at,
    compute_by_label,
    compute_within,
    pixel_errors,
    region_index,
    valid_pixels,
)


def _frame(seed: int, h: int = 64, w: int = 200) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    gt = rng.uniform(0.5, 90.0, (h, w)).astype(np.float32)
    gt[rng.random((h, w)) < 0.6] = 0.0  # sparse, and some beyond max_depth
    pred = (gt * rng.uniform(0.7, 1.3, (h, w))).astype(np.float32)
    pred[rng.random((h, w)) < 0.05] = 0.0  # clipped up to min_depth
    mask = rng.random((h, w)) < 0.5
    return pred, gt, mask


@pytest.mark.parametrize("crop", sorted(CROPS))
@pytest.mark.parametrize("masked", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compute_at_equals_compute_to_the_bit(crop: str, masked: bool, seed: int) -> None:
    pred, gt, mask = _frame(seed)
    m = mask if masked else None
    pixels = valid_pixels(gt, crop=crop, mask=m, max_depth=80.0)
    assert compute_at(pred, pixels) == compute(pred, gt, crop=crop, mask=m)
    # the same pixels serve any prediction of the frame, float64 or a non-contiguous view too
    other = np.asfortranarray(pred.astype(np.float64) * 1.1)
    assert compute_at(other, pixels) == compute(other, gt, crop=crop, mask=m)


def test_an_empty_region_warns_as_compute_does_and_gives_nan() -> None:
    pred, gt, _ = _frame(3)
    none = np.zeros(gt.shape, bool)
    pixels = valid_pixels(gt, mask=none)
    with pytest.warns(EmptyFrameWarning, match="extra mask"):
        out = compute_at(pred, pixels)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EmptyFrameWarning)
        want = compute(pred, gt, mask=none)
    assert out["n_valid"] == want["n_valid"] == 0
    assert np.isnan(out["abs_rel"]) and np.isnan(want["abs_rel"])


def test_bad_predictions_are_refused_with_compute_s_errors() -> None:
    pred, gt, _ = _frame(4)
    pixels = valid_pixels(gt)
    with pytest.raises(RsdInputError, match="pred"):
        compute_at(pred[:, :-1], pixels)
    bad = pred.copy()
    bad[pixels.index[0] // gt.shape[1], pixels.index[0] % gt.shape[1]] = np.nan
    with pytest.raises(RsdInputError, match="NaN/inf"):
        compute_at(bad, pixels)
    with pytest.raises(ValueError):
        pixels.gt[0] = 1.0  # the found pixels are shared by every prediction: read-only


@pytest.mark.parametrize("crop", sorted(CROPS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_region_within_the_valid_pixels_is_scored_from_their_errors_to_the_bit(
    crop: str, seed: int
) -> None:
    pred, gt, mask = _frame(seed)
    everything = valid_pixels(gt, crop=crop)
    inside = everything.within(mask)
    alone = valid_pixels(gt, crop=crop, mask=mask)
    np.testing.assert_array_equal(inside.index, alone.index)
    np.testing.assert_array_equal(inside.gt, alone.gt)
    errors = pixel_errors(pred, everything)
    assert errors.metrics() == compute_at(pred, everything)
    assert compute_within(errors, inside) == compute(pred, gt, crop=crop, mask=mask)


def test_labels_scored_from_the_errors_equal_compute_by_label_to_the_bit() -> None:
    pred, gt, _ = _frame(5)
    rng = np.random.default_rng(5)
    classes = rng.integers(-1, 8, gt.shape)  # -1 and 7: in no region
    bins = rng.integers(0, 4, gt.shape)
    everything = valid_pixels(gt)
    errors = pixel_errors(pred, everything)
    at = [region_index(a.ravel().take(everything.index), n) for a, n in ((classes, 7), (bins, 4))]
    assert errors.by_label(at, [7, 4]) == compute_by_label(pred, gt, [classes, bins], [7, 4])


def test_an_empty_region_within_warns_and_gives_nan() -> None:
    pred, gt, _ = _frame(6)
    everything = valid_pixels(gt)
    inside = everything.within(np.zeros(gt.shape, bool))
    with pytest.warns(EmptyFrameWarning, match="extra mask"):
        out = compute_within(pixel_errors(pred, everything), inside)
    assert out["n_valid"] == 0 and np.isnan(out["abs_rel"])
    with pytest.raises(ValueError, match="within"):
        compute_within(pixel_errors(pred, everything), everything)


def test_by_label_computes_only_the_metrics_asked_and_the_same_values() -> None:
    pred, gt, _ = _frame(7)
    bins = region_index(np.random.default_rng(7).integers(0, 5, gt.shape).ravel(), 5)
    everything = valid_pixels(gt)
    errors = pixel_errors(pred, everything)
    at = [bins.take(everything.index)] * 2
    full, only = errors.by_label(at, [5, 5], metrics=[None, {"abs_rel", "silog"}])
    for whole, part in zip(full, only, strict=True):
        assert set(part) == {"abs_rel", "silog", "n_valid"}
        assert all(part[k] == whole[k] for k in part)
