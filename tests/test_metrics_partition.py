"""LabelPartition: families of disjoint regions summed per joint cell, each family's values equal
compute() on its regions' masks (counts exactly), a family alone to the bit of one bincount."""

from __future__ import annotations

import numpy as np
import pytest

from rsd.metrics import PixelErrors, compute, region_index
from rsd.metrics.partition import MAX_CELLS, LabelPartition

_COUNTED = ("n_valid", "d1", "d2", "d3")


def _pixels(n: int = 5000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    g = rng.uniform(1.0, 80.0, n)
    p = np.clip(g * rng.uniform(0.6, 1.7, n), 1e-3, 80.0)  # every accuracy bin populated
    return p, g  # p clipped as compute() clips


def test_three_families_in_one_group_equal_compute_on_each_mask() -> None:
    p, g = _pixels()
    rng = np.random.default_rng(1)
    classes = rng.integers(-1, 6, p.size)  # -1 and 5: in no region
    bands = np.searchsorted([0.0, 10.0, 20.0, 40.0], g, side="right") - 1
    bins = np.floor(g / 2.0).astype(np.int64)  # 40 bins, all populated
    labels, counts = [classes, bands, bins], [5, 4, 40]
    index = [region_index(lab, n) for lab, n in zip(labels, counts, strict=True)]
    partition = LabelPartition.of(index, counts)
    assert len(partition.groups) == 1 and partition.groups[0].n_cells == 6 * 5 * 41
    out = PixelErrors.of(p, g).by_partition(partition)
    for family, lab, n in zip(out, labels, counts, strict=True):
        assert len(family) == n
        for k, values in enumerate(family):
            mask = lab == k
            ref = compute(p[None, :], g[None, :], crop="none", mask=mask[None, :])
            assert values["n_valid"] == ref["n_valid"] == int(np.count_nonzero(mask))
            assert {key: values[key] for key in _COUNTED} == {key: ref[key] for key in _COUNTED}
            assert values == pytest.approx(ref, rel=1e-12, nan_ok=True), (n, k)


def test_a_family_alone_is_one_bincount_to_the_bit() -> None:
    p, g = _pixels(seed=2)
    lab = np.random.default_rng(3).integers(0, 7, p.size)
    (family,) = PixelErrors.of(p, g).by_label([lab], [7])
    abs_rel = np.abs(g - p) / g
    sums = np.bincount(lab, weights=abs_rel, minlength=8)
    counts = np.bincount(lab, minlength=8)
    assert counts[:7].min() > 0
    assert [r["abs_rel"] for r in family] == [float(s) / int(c) for s, c in zip(sums[:7], counts)]


def test_families_beyond_the_cell_limit_start_a_new_group() -> None:
    p, g = _pixels(n=20_000, seed=4)
    rng = np.random.default_rng(5)
    wide = MAX_CELLS // 4  # (wide + 1) · 5 > MAX_CELLS: the second family cannot join
    labels = [rng.integers(0, wide, p.size), rng.integers(0, 4, p.size), rng.integers(0, 3, p.size)]
    counts = [wide, 4, 3]
    partition = LabelPartition.of(labels, counts, metrics=[{"abs_rel"}, None, {"d1", "rmse"}])
    assert [grp.families for grp in partition.groups] == [(0,), (1, 2)]
    grouped = PixelErrors.of(p, g).by_partition(partition)
    alone = [PixelErrors.of(p, g).by_label([lab], [n])[0] for lab, n in zip(labels, counts)]
    assert [r["n_valid"] for r in grouped[0]] == [r["n_valid"] for r in alone[0]]
    assert [r["abs_rel"] for r in grouped[0]] == pytest.approx(
        [r["abs_rel"] for r in alone[0]], nan_ok=True, rel=0, abs=0
    )  # alone in its group: the same bincount, the same bits
    assert set(grouped[2][0]) == {"d1", "rmse", "n_valid"}
    for k in range(3):
        assert grouped[2][k]["d1"] == alone[2][k]["d1"]
        assert grouped[2][k]["rmse"] == pytest.approx(alone[2][k]["rmse"], rel=1e-12)
    assert [r["n_valid"] for r in grouped[1]] == [int(np.sum(labels[1] == k)) for k in range(4)]


def test_keep_computes_only_the_metrics_asked_for() -> None:
    p, g = _pixels(seed=6)
    lab = region_index(np.random.default_rng(7).integers(0, 3, p.size), 3)
    partition = LabelPartition.of([lab], [3])
    (family,) = PixelErrors.of(p, g).by_partition(partition, keep={"abs_rel", "d2"})
    assert all(set(r) == {"abs_rel", "d2", "n_valid"} for r in family)


def test_a_region_without_pixels_is_nan_and_mismatched_inputs_are_refused() -> None:
    p, g = _pixels(n=100, seed=8)
    lab = np.zeros(p.size, dtype=np.int64)  # region 1 of 2 gets nothing
    ((full, empty),) = PixelErrors.of(p, g).by_label([lab], [2])
    assert full["n_valid"] == 100 and empty["n_valid"] == 0 and np.isnan(empty["abs_rel"])
    with pytest.raises(ValueError, match="2 label arrays for 1 counts"):
        LabelPartition.of([lab, lab], [2])
    with pytest.raises(ValueError, match="different lengths"):
        LabelPartition.of([lab, lab[:50]], [2, 2])


def test_sums_per_cell_equal_bincount_to_the_bit_on_runs_of_one_cell() -> None:
    rng = np.random.default_rng(9)
    runs = np.repeat(rng.integers(0, 6, 400), rng.integers(1, 60, 400))  # as an image's rows
    term = rng.standard_normal(runs.size) * 10.0 ** rng.integers(-8, 8, runs.size)
    (group,) = LabelPartition.of([runs], [6]).groups
    np.testing.assert_array_equal(
        group.per_cell(term), np.bincount(runs, weights=term, minlength=7)
    )
