"""Suite files: parsing, validation errors naming file and key, the registry, the task graph."""

from __future__ import annotations

import copy
import sys
from pathlib import Path
from typing import Any

import pytest

from rsd._validate import RsdInputError
from rsd.bench.plan import build_plan
from rsd.bench.suite import OutlierSetting, list_suites, load_suite, suite_from_dict, suite_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TINY = Path(__file__).parent / "suites" / "tiny.toml"


def tiny_data() -> dict[str, Any]:
    return tomllib.loads(TINY.read_text())


def test_committed_suites_load_and_plan() -> None:
    names = list_suites()
    assert {"quick", "standard", "outlier-sweep", "paper"} <= set(names)
    for name in names:
        suite = load_suite(name)
        assert suite.name == name
    plan = build_plan(load_suite("quick"))  # the large suites take seconds to plan; quick is enough
    suite = plan.suite
    n_frames, n_settings = len(suite.frames()), len(suite.outlier_settings())
    cal = suite.calibration
    n_fit = len(cal.methods) - ("baseline" in cal.methods)
    n_combos = len(cal.spaces) * (("baseline" in cal.methods) + n_fit * len(cal.fit_regions))
    assert suite.relative_output == "disparity"  # one relative map per frame and setting
    assert plan.count() == {
        "render": sum(len(d.seeds) for d in suite.drives),
        "sensors": n_frames,
        "teachers": n_frames,  # metric
        "pseudo_labels": n_frames
        * n_settings,  # fused: the relative teacher, every method x space x region
        "evaluation": n_frames,
        "student": 3,  # the metric teacher; labels and oracles are scored in the fused task
    }
    fused = [t for t in plan.tasks if t.stage == "pseudo_labels"]
    assert {len(t.params["fits"]) for t in fused} == {n_combos}
    # Unfused, a frame had sensors, teachers (1 + n_settings), the metric teacher's evaluation, and per
    # setting an oracle evaluation and a calibration and an evaluation task per label: >= 10x more.
    unfused = 3 + n_settings * (2 * n_combos + 2)
    assert unfused / ((len(plan.tasks) - plan.count()["render"] - 3) / n_frames) >= 10


def test_relative_output_is_one_declared_space_for_every_fit() -> None:
    suite = load_suite("quick")
    plan = build_plan(suite)
    relative = {
        t.key: t.params["relative_teacher"]["params"]["space"]
        for t in plan.tasks
        if t.stage == "pseudo_labels"
    }
    assert set(relative.values()) == {"disparity"}
    labels = [t for t in plan.tasks if t.stage == "pseudo_labels"]
    assert {fit[1] for t in labels for fit in t.params["fits"]} == set(suite.calibration.spaces)
    data = suite.to_dict()
    data["teachers"]["relative_output"] = "depth"  # the depth-affine hypothesis
    hypothesis = build_plan(suite_from_dict(data))
    assert {
        t.params["relative_teacher"]["params"]["space"]
        for t in hypothesis.tasks
        if t.stage == "pseudo_labels"
    } == {"depth"}
    data["teachers"]["relative_output"] = "metric"
    with pytest.raises(RsdInputError, match=r"teachers\.relative_output.*known: disparity, depth"):
        suite_from_dict(data)


def test_outlier_sweep_covers_the_grid() -> None:
    suite = load_suite("outlier-sweep")
    from rsd.calib import METHODS
    from rsd.teachers.outliers import OUTLIER_MODELS

    assert suite.outlier_rates == (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6)
    assert set(suite.outlier_models) == set(OUTLIER_MODELS)
    assert set(suite.calibration.methods) == set(METHODS)
    assert set(suite.calibration.spaces) == {"depth", "disparity"}
    # Rate 0 is one clean setting shared by every model.
    assert suite.outlier_settings()[0] == OutlierSetting("none", 0.0)
    assert len(suite.outlier_settings()) == 1 + 7 * len(OUTLIER_MODELS)


def test_round_trip_through_the_stored_config() -> None:
    suite = load_suite(TINY)
    again = suite_from_dict(suite.to_dict(), source="stored")
    assert again.to_dict() == suite.to_dict()
    assert again.content_hash == suite.content_hash


def test_distance_curve_option_reaches_the_scoring_tasks() -> None:
    quick = load_suite("quick")  # the packaged suites draw the curve
    assert (quick.evaluation.curve_bin_m, quick.evaluation.curve_max_m) == (2.0, 80.0)
    data = tiny_data()
    plain = suite_from_dict(copy.deepcopy(data), source="tiny")
    assert plain.evaluation.curve_bin_m is None  # off unless asked for: old suites keep their hash
    assert "curve_bin_m" not in plain.to_dict()["evaluation"]
    data["evaluation"].update(curve_bin_m=2.5, curve_max_m=40)
    suite = suite_from_dict(data, source="tiny")
    again = suite_from_dict(suite.to_dict(), source="stored")
    assert again.evaluation == suite.evaluation and again.content_hash == suite.content_hash
    assert suite.content_hash != plain.content_hash
    plan = build_plan(suite)
    scoring = [t for t in plan.tasks if t.stage in ("pseudo_labels", "evaluation", "student")]
    assert scoring and {tuple(t.params["curve"]) for t in scoring} == {(2.5, 40.0)}
    assert all("curve" not in t.params for t in build_plan(plain).tasks)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda d: d["render"].update(colour=1),
            r"tiny\.toml: field 'render\.colour': unknown key; known keys here: height, spp, width",
        ),
        (lambda d: d.update(extra={}), r"field 'extra': unknown key"),
        (
            lambda d: d["render"].update(width="wide"),
            r"field 'render\.width': expected int, got str",
        ),
        (
            lambda d: d["render"].update(width=4),
            r"'render\.width'.*outside the allowed range \[16, 8192\]",
        ),
        (
            lambda d: d["calibration"].update(methods=["ransack"]),
            r"calibration\.methods.*unknown value 'ransack' \(did you mean 'ransac'\?\); known: baseline, mse, masked_mse, ransac, masked_ransac",
        ),
        (
            lambda d: d["calibration"].update(spaces=["log"]),
            r"calibration\.spaces.*known: depth, disparity",
        ),
        (
            lambda d: d["outliers"].update(models=["gaussian"]),
            r"outliers\.models.*unknown value 'gaussian'; known: uniform",
        ),
        (
            lambda d: d["outliers"].update(rates=[0.0, 1.5]),
            r"outliers\.rates\[1\].*outside the allowed range \[0, 0\.9\]",
        ),
        (
            lambda d: d["outliers"].update(models=[]),
            r"rates above 0 need at least one outlier model",
        ),
        (
            lambda d: d["evaluation"].update(crop="centre"),
            r"evaluation\.crop.*known: garg, eigen, none",
        ),
        (
            lambda d: d["evaluation"].update(metrics=["accuracy"]),
            r"evaluation\.metrics.*known: d1, d2",
        ),
        (
            lambda d: d["evaluation"].update(gt=["lidar_annotated"]),
            r"needs sensor mode 'annotated'",
        ),
        (
            lambda d: d["evaluation"].update(classes=["sky_scraper"]),
            r"evaluation\.classes.*known: sky, road",
        ),
        (
            lambda d: d["evaluation"].update(bands=[[20, 10]]),
            r"evaluation\.bands\[0\]': expected 0 <= low < high",
        ),
        (
            lambda d: d["evaluation"].update(curve_bin_m=0),
            r"tiny\.toml: field 'evaluation\.curve_bin_m': 0 is outside the allowed range \(0, inf\]",
        ),
        (
            lambda d: d["evaluation"].update(curve_bin_m="2 m"),
            r"field 'evaluation\.curve_bin_m': expected float, got str",
        ),
        (
            lambda d: d["evaluation"].update(curve_bin_m=2.0, curve_max_m=81),
            r"field 'evaluation\.curve_max_m': expected a whole number of 2 m bins, got 81 m",
        ),
        (
            lambda d: d["evaluation"].update(curve_bin_m=2.0, curve_max_m=1.0),
            r"field 'evaluation\.curve_max_m': 1\.0 is outside the allowed range \[2, inf\]",
        ),
        (
            lambda d: d["evaluation"].update(curve_bin_m=0.1),
            r"field 'evaluation\.curve_bin_m': 80 m / 0\.1 m is 800 bins; at most 200",
        ),
        (
            lambda d: d["evaluation"].update(curve_bin_m=2.0, metrics=["rmse"]),
            r"field 'evaluation\.curve_bin_m': the curve is AbsRel per bin: add 'abs_rel'",
        ),
        (
            lambda d: d["evaluation"].update(curve_max_m=60.0),
            r"field 'evaluation\.curve_max_m': given without 'evaluation\.curve_bin_m'",
        ),
        (lambda d: d["drives"][0].update(split="val"), r"drives\[0\]\.split.*known: train, test"),
        (lambda d: d["drives"][1].update(seeds=[0]), r"drive urban/s0 is already listed"),
        (
            lambda d: d["drives"][0].update(recipe="moon"),
            r"drives\[0\]\.recipe.*unknown value 'moon'",
        ),
        (
            lambda d: d["drives"][0].pop("frames"),
            r"field 'drives\[0\]\.frames': required key is missing",
        ),
        (lambda d: d["student"].update(preset="huge"), r"student\.preset.*known: quick"),
        (
            lambda d: d["student"].update(label_sources=["lidar"]),
            r"student\.label_sources.*known: baseline, mse, masked_ransac, exact",
        ),
        (lambda d: d["sensors"].update(modes=["sonar"]), r"sensors\.modes.*known: raw, annotated"),
        (
            lambda d: d["sensors"].update(params={"range_nosie": 0.1}),
            r"sensors\.params\.range_nosie': unknown sensor parameter \(did you mean 'range_noise'\?\); known: ",
        ),
        (lambda d: d["sensors"].update(params={"base_drop": 2.0}), r"sensors\.params.*base_drop"),
        (
            lambda d: d["teachers"].update(metric="oracle-teacher"),
            r"teachers\.metric.*unknown value 'oracle-teacher'; known: .*metric-emulator",
        ),
        (
            lambda d: d["teachers"].update(metric_params={"preset": "kitti"}),
            r"teachers\.metric_params.*known: default, kitti-vkitti2",
        ),
        (
            lambda d: d["teachers"].update(relative_params={"outlier_rate": 0.1}),
            r"'outlier_rate' is set by the \[outliers\] grid",
        ),
        (lambda d: d["student"].update(params={"epochz": 1}), r"student\.params.*epochz"),
        (lambda d: d["suite"].update(name="a b"), r"suite\.name"),
    ],
)
def test_bad_values_name_file_key_and_allowed(edit: Any, message: str) -> None:
    data = copy.deepcopy(tiny_data())
    edit(data)
    with pytest.raises(RsdInputError, match=message):
        suite_from_dict(data, source=str(TINY))


def test_student_needs_both_splits() -> None:
    data = tiny_data()
    data["drives"][1]["split"] = "train"
    with pytest.raises(RsdInputError, match="needs train and test drives"):
        suite_from_dict(data, source="x.toml")


def test_suite_registry_by_name_or_path(tmp_path: Path) -> None:
    assert suite_path("quick").name == "quick.toml"
    assert suite_path(TINY) == TINY
    with pytest.raises(RsdInputError, match=r"unknown suite 'nope'; known: .*quick"):
        suite_path("nope")
    with pytest.raises(RsdInputError, match="no such suite file"):
        suite_path(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[suite\nname=1")
    with pytest.raises(RsdInputError, match=r"bad\.toml: not valid TOML"):
        load_suite(bad)


def test_changing_a_rate_changes_only_what_depends_on_it() -> None:
    data = tiny_data()
    before = build_plan(suite_from_dict(data))
    data["outliers"]["rates"] = [0.0, 0.4]
    after = build_plan(suite_from_dict(data))
    old = {t.key: t for t in before.tasks}
    new = {t.key: t for t in after.tasks}
    kept = {t.stage for k, t in new.items() if k in old}
    changed = [t for k, t in new.items() if k not in old]
    assert {t.stage for t in changed} == {"pseudo_labels"}
    assert all("0.4" in t.label for t in changed)  # only the new rate's tasks
    assert {"render", "sensors", "teachers", "student"} <= kept
    assert all(t.key in old for t in after.tasks if t.stage == "teachers")


def test_seeds_come_from_task_identity_not_position() -> None:
    data = tiny_data()
    plan = build_plan(suite_from_dict(data))
    data["drives"].reverse()
    reordered = build_plan(suite_from_dict(data))
    seeds = {t.label: t.params.get("seed") for t in plan.tasks}
    assert seeds == {t.label: t.params.get("seed") for t in reordered.tasks}
    fused = [t for t in plan.tasks if t.stage == "pseudo_labels" and "urban/s0/f000000" in t.label]
    assert len(fused) == 2 and fused[0].params["outlier_rate"] != fused[1].params["outlier_rate"]
    # the same relative-teacher draw and calibration seeds at every outlier setting
    assert len({t.params["relative_teacher"]["seed"] for t in fused}) == 1
    assert fused[0].params["fits"] == fused[1].params["fits"]
