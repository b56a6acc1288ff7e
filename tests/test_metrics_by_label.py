"""compute_by_label: every region's metrics in one pass equal compute() on that region's mask."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.metrics import EmptyFrameWarning, compute, compute_by_label


def _frame(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    gt = rng.uniform(1.0, 90.0, (60, 200)).astype(np.float32)
    gt[rng.random(gt.shape) < 0.3] = 0.0  # sparse, as LiDAR
    pred = (gt * rng.uniform(0.7, 1.4, gt.shape)).astype(np.float32)
    pred[rng.random(gt.shape) < 0.05] = 0.0  # clipped to min_depth
    labels = rng.integers(-1, 7, gt.shape)  # -1: in no region; label 6 gets no pixel below
    labels[labels == 6] = 5
    return pred, gt, labels


@pytest.mark.parametrize("crop", ["garg", "none"])
def test_each_region_equals_compute_on_its_mask(crop: str) -> None:
    pred, gt, labels = _frame()
    mask = np.random.default_rng(1).random(gt.shape) < 0.8
    out = compute_by_label(pred, gt, labels, 7, crop=crop, mask=mask)
    assert len(out) == 7
    for k in range(6):
        ref = compute(pred, gt, crop=crop, mask=mask & (labels == k))
        assert out[k]["n_valid"] == ref["n_valid"] > 0
        for key, value in ref.items():
            assert out[k][key] == pytest.approx(value, rel=1e-12, abs=1e-15), (k, key)
    assert out[6]["n_valid"] == 0 and all(
        math.isnan(v) for key, v in out[6].items() if key != "n_valid"
    )


def test_an_empty_region_gives_nan_without_a_warning() -> None:
    pred, gt, _ = _frame()
    with warnings.catch_warnings():
        warnings.simplefilter("error", EmptyFrameWarning)
        out = compute_by_label(pred, gt, np.full(gt.shape, 3), 2)
    assert [o["n_valid"] for o in out] == [0, 0]


def test_bad_labels_and_predictions_are_named() -> None:
    pred, gt, labels = _frame()
    with pytest.raises(RsdInputError, match="labels"):
        compute_by_label(pred, gt, labels[:, :10], 7)
    with pytest.raises(RsdInputError, match="labels"):
        compute_by_label(pred, gt, labels.astype(np.float32), 7)
    bad = pred.copy()
    bad[gt > 0] = np.nan
    with pytest.raises(RsdInputError, match="finite"):
        compute_by_label(bad, gt, labels, 7)


_COUNTED = ("n_valid", "d1", "d2", "d3")


def test_families_share_one_pass_and_equal_separate_calls() -> None:
    pred, gt, labels = _frame(3)
    bins = np.clip((gt // 20).astype(np.int64), 0, 4)
    classes, distance = compute_by_label(pred, gt, [labels, bins], [7, 4])
    # Summed per joint cell, then across cells: the counts exact, the rest to float64 rounding.
    for joint, alone in ((classes, compute_by_label(pred, gt, labels, 7)),
                         (distance, compute_by_label(pred, gt, bins, 4))):  # fmt: skip
        assert [{k: r[k] for k in _COUNTED} for r in joint] == [
            {k: r[k] for k in _COUNTED} for r in alone
        ]
        for a, b in zip(joint, alone, strict=True):
            assert a == pytest.approx(b, rel=1e-12, nan_ok=True)
    with pytest.raises(RsdInputError, match="2 label maps for 1"):
        compute_by_label(pred, gt, [labels, bins], [7])
