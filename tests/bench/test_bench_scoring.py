"""The distance curve's ``bin:<lo>-<hi>`` rows of rsd.bench.scoring: AbsRel per bin of
ground-truth depth, each bin the value rsd.metrics.compute gives with that bin as the mask."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

from rsd.bench.cost import _metric_rows
from rsd.bench.scoring import curve_edges, score_prediction
from rsd.metrics import EmptyFrameWarning, compute
from rsd.results.names import distance_edges
from tests.factories import road_depth, sparse_lidar

PARAMS: dict[str, Any] = {
    "metrics": ["abs_rel", "rmse"], "crop": "garg", "classes": ["road"], "bands": [[0, 20], [20, 80]],
    "breakdown_gt": ["exact"], "curve": [2.0, 80.0],
}  # fmt: skip
IDENTITY = {"frame_id": "f", "subject": "pseudo_label", "method": "mse", "space": "depth"}


def _frame() -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    exact = road_depth((96, 320), seed=3)
    exact[80, 100:104] = [2.0, 4.0, 40.0, 79.99]  # on bin edges, inside the Garg crop
    gts = {"exact": exact, "lidar_raw": sparse_lidar(exact, density=0.2, seed=4)}
    pred = (exact * np.random.default_rng(5).uniform(0.8, 1.3, exact.shape)).astype(np.float32)
    semantics = np.full(exact.shape, 1, np.uint8)
    return pred, gts, semantics


@pytest.mark.parametrize("curve", [[2.0, 80.0], [2.5, 40.0]])
def test_bin_rows_equal_compute_with_the_bin_mask(curve: list[float]) -> None:
    pred, gts, semantics = _frame()
    params = {**PARAMS, "curve": curve}
    rows = score_prediction(pred, gts, semantics, identity=IDENTITY, params=params)
    bins = [r for r in rows if r["region"].startswith("bin:")]
    n_bins = round(curve[1] / curve[0])
    assert len(bins) == n_bins  # [0, max) in equal bins, for the breakdown ground truth only
    assert {r["gt"] for r in bins} == {"exact"} and {r["metric"] for r in bins} == {"abs_rel"}
    w = curve[0]
    assert [r["region"] for r in bins[:2]] == [f"bin:0-{w:g}", f"bin:{w:g}-{2 * w:g}"]
    exact = gts["exact"]
    n_empty = 0
    for r in bins:
        assert r.items() >= IDENTITY.items()
        edges = distance_edges(r["region"])
        assert edges is not None
        lo, hi = edges
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EmptyFrameWarning)
            want = compute(pred, exact, crop="garg", mask=(exact >= lo) & (exact < hi))
        if want["n_valid"] == 0:
            assert r["value"] is None  # an empty bin is NULL like an empty region
            n_empty += 1
        else:
            assert r["value"] == pytest.approx(want["abs_rel"], abs=1e-6)
    assert n_empty < n_bins // 2  # the road reaches most bins
    assert (n_empty > 0) == (curve[1] == 80.0)  # not every bin out to 80 m: NULL rows checked


def test_no_curve_without_abs_rel_or_without_the_option() -> None:
    pred, gts, semantics = _frame()
    for params in ({**PARAMS, "metrics": ["rmse"]}, {k: v for k, v in PARAMS.items() if k != "curve"},
                   {**PARAMS, "breakdown_gt": []}):  # fmt: skip
        rows = score_prediction(pred, gts, semantics, identity=IDENTITY, params=params)
        assert rows and not [r for r in rows if r["region"].startswith("bin:")]


def test_the_cost_model_counts_the_bin_rows() -> None:
    pred, gts, semantics = _frame()
    rows = score_prediction(pred, gts, semantics, identity=IDENTITY, params=PARAMS)
    task = {**PARAMS, "gt": list(gts), "fits": [], "outlier_model": "none"}  # the oracle only
    assert _metric_rows(task) == len(rows)


def test_curve_edges_are_whole_bins() -> None:
    assert curve_edges(2.0, 80.0).tolist() == [2.0 * k for k in range(41)]
    assert len(curve_edges(0.5, 3.0)) == 7


@pytest.mark.parametrize(
    "bands",
    [[[0, 20], [20, 80]], [[20, 80], [0, 10]], [[0, 30], [20, 80]]],
    ids=["disjoint", "unsorted", "overlapping"],
)
def test_class_and_band_rows_equal_compute_with_their_masks(bands: list[list[float]]) -> None:
    """Classes and disjoint bands are scored in one compute_by_label pass, overlapping bands one
    mask each; every row is what compute gives with the region's mask (to 1e-12 relative)."""
    from rsd.classes import CLASS_NAMES

    pred, gts, _ = _frame()
    semantics = np.random.default_rng(8).choice([1, 2, 3], gts["exact"].shape).astype(np.uint8)
    classes = [CLASS_NAMES[1], CLASS_NAMES[3]]
    params = {**PARAMS, "metrics": ["abs_rel", "rmse", "d1", "silog", "n_valid"],
              "classes": classes, "bands": bands}  # fmt: skip
    rows = score_prediction(pred, gts, semantics, identity=IDENTITY, params=params)
    exact = gts["exact"]
    ids = {name: cid for cid, name in CLASS_NAMES.items()}
    masks = {f"class:{c}": semantics == ids[c] for c in classes}
    masks |= {f"band:{lo:g}-{hi:g}": (exact >= lo) & (exact < hi) for lo, hi in bands}
    scored = {(r["region"], r["metric"]): r["value"] for r in rows if r["gt"] == "exact"}
    assert {region for region, _ in scored} >= set(masks) | {"all"}
    for region, mask in masks.items():
        want = compute(pred, exact, crop="garg", mask=mask)
        for metric in params["metrics"]:
            assert scored[(region, metric)] == pytest.approx(want[metric], rel=1e-12), (
                region,
                metric,
            )
    assert scored[("all", "abs_rel")] == compute(pred, exact, crop="garg")["abs_rel"]  # bit for bit
    # The other ground truth has no breakdown.
    assert {r["region"] for r in rows if r["gt"] == "lidar_raw"} == {"all"}


@pytest.mark.parametrize(
    "missing", [("bands",), ("classes",), ("classes", "bands")], ids=["bands", "classes", "both"]
)
def test_a_suite_without_classes_or_bands_scores_the_rest(missing: tuple[str, ...]) -> None:
    """``[evaluation]`` may leave ``classes`` or ``bands`` out (both default to none): the other
    regions are scored as with them, and none of the missing family (it raised IndexError)."""
    pred, gts, semantics = _frame()
    full = score_prediction(pred, gts, semantics, identity=IDENTITY, params=PARAMS)
    params = {**PARAMS, **{key: [] for key in missing}}
    rows = score_prediction(pred, gts, semantics, identity=IDENTITY, params=params)
    gone = tuple({"classes": "class:", "bands": "band:"}[key] for key in missing)
    assert not [r for r in rows if r["region"].startswith(gone)]
    kept = [r for r in full if not r["region"].startswith(gone)]
    # The same rows; a family summed with one fewer beside it: equal to float64 rounding
    # (rsd.metrics.partition), its counts exactly.
    assert [{**r, "value": None} for r in rows] == [{**r, "value": None} for r in kept]
    for row, want in zip(rows, kept, strict=True):
        if want["value"] is None:
            assert row["value"] is None
        else:
            assert row["value"] == pytest.approx(want["value"], rel=1e-12)
        if row["metric"] in ("d1", "d2", "d3", "n_valid"):
            assert row["value"] == want["value"]
