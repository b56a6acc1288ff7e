"""The calibration protocol of a suite: one relative map per frame, explicit fit regions, checked params."""

from __future__ import annotations

import copy

import pytest

from rsd._validate import RsdInputError
from rsd.bench.plan import build_plan
from rsd.bench.suite import Suite, suite_from_dict


def _data(tiny_suite: Suite) -> dict:
    return copy.deepcopy(tiny_suite.to_dict())


def test_one_relative_map_per_frame_and_setting_whatever_the_spaces(tiny_suite: Suite) -> None:
    plan = build_plan(tiny_suite)
    n_frames, n_settings = len(tiny_suite.frames()), len(tiny_suite.outlier_settings())
    # the fused task runs the relative teacher once per frame and setting
    relative = [t for t in plan.tasks if t.fn.endswith(":calibrate_frame")]
    assert len(relative) == n_frames * n_settings
    assert {t.params["relative_teacher"]["params"]["space"] for t in relative} == {"disparity"}
    # every fit space of a frame and setting interprets the same relative map (the same task)
    by_frame: dict[tuple[str, str], set[str]] = {}
    for (frame_id, setting, _method, _space, _region), task in plan.labels.items():
        by_frame.setdefault((frame_id, setting.label), set()).add(task.key)
    assert by_frame and all(len(keys) == 1 for keys in by_frame.values())
    assert {tuple(f[:2]) for t in relative for f in t.params["fits"] if f[0] != "baseline"} == {
        (m, sp)
        for m in tiny_suite.calibration.methods
        if m != "baseline"
        for sp in tiny_suite.calibration.spaces
    }


def test_fit_regions_multiply_the_fits_but_not_the_baseline(tiny_suite: Suite) -> None:
    data = _data(tiny_suite)
    data["calibration"]["fit_regions"] = ["uncapped", "all", "eval"]
    suite = suite_from_dict(data)
    plan = build_plan(suite)
    regions = {key[4] for key in plan.labels}
    assert regions == {"uncapped", "all", "eval"}
    assert {key[4] for key in plan.labels if key[2] == "baseline"} == {"uncapped"}
    evals = {t.key: t for k, t in plan.labels.items() if k[4] == "eval"}
    assert evals and all(
        "render" in t.inputs for t in evals.values()
    )  # the oracle region reads ground truth
    n_fits = len(suite.frames()) * len(suite.outlier_settings()) * len(suite.calibration.spaces)
    assert len(plan.labels) == n_fits * (
        1 + 2 * 3
    )  # baseline once, mse and masked_ransac per region
    fused = {t.key: t for t in plan.labels.values()}
    assert len(fused) == len(suite.frames()) * len(
        suite.outlier_settings()
    )  # one task holds them all
    assert all(len(t.params["fits"]) == len(suite.calibration.spaces) * 7 for t in fused.values())


def test_default_fit_region_is_uncapped(tiny_suite: Suite) -> None:
    assert tiny_suite.calibration.fit_regions == ("uncapped",)
    assert tiny_suite.relative_output == "disparity"


def test_match_is_refused_with_what_changed(tiny_suite: Suite) -> None:
    data = _data(tiny_suite)
    data["teachers"]["relative_output"] = "match"
    with pytest.raises(RsdInputError, match=r"'match' was removed.*one map per frame"):
        suite_from_dict(data, source="old.toml")


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"treshold": 0.1}, "did you mean 'threshold'"),
        ({"iterations": -5}, "iterations"),
        ({"low": 120}, "low"),
        ({"metric_cap": 0}, "metric_cap"),
    ],
)
def test_calibration_params_are_checked_at_load(
    tiny_suite: Suite, params: dict, match: str
) -> None:
    data = _data(tiny_suite)
    data["calibration"]["params"] = params
    with pytest.raises(RsdInputError, match=match) as info:
        suite_from_dict(data, source="typo.toml")
    assert "typo.toml" in str(info.value)


def test_unknown_fit_region_lists_the_known(tiny_suite: Suite) -> None:
    data = _data(tiny_suite)
    data["calibration"]["fit_regions"] = ["sky-free"]
    with pytest.raises(RsdInputError, match="uncapped"):
        suite_from_dict(data)


def test_the_oracle_has_zero_fit_error() -> None:
    """The relative teacher's true map scores 0 fit error, and a perfect fit recovers it."""
    import numpy as np

    from rsd.bench.scoring import oracle_prediction as _oracle
    from rsd.calib import calibrate
    from rsd.metrics import compute
    from rsd.teachers.relative import RELATIVE_PRESETS, emulate_relative

    rng = np.random.default_rng(0)
    depth = rng.uniform(3.0, 70.0, (40, 120)).astype(np.float32)
    depth[:8] = 0.0  # sky
    out = emulate_relative(depth, RELATIVE_PRESETS["exact"], np.random.default_rng(1))
    assert out.affine is not None and out.affine.space == "disparity"
    truth = {"space": "disparity", "scale": out.affine.scale, "shift": out.affine.shift}
    oracle = _oracle(out.prediction, truth)
    assert compute(oracle, depth, crop="none")["abs_rel"] < 1e-5
    metric = np.where(depth > 0, depth, 80.0).astype(
        np.float32
    )  # the metric teacher at its cap on sky
    fit = calibrate(metric, out.prediction, method="masked_ransac", space="disparity")
    assert fit.scale is not None and abs(fit.scale / out.affine.scale - 1.0) < 1e-4
