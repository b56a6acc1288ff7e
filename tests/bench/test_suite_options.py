"""The suite's parameter tables are typed options: a misspelled key, a wrong type or a value out of
range fails at load, naming the file, the table and the key (one test per options type)."""

from __future__ import annotations

import copy
import sys
from pathlib import Path
from typing import Any

import pytest

from rsd._validate import RsdInputError
from rsd.bench.suite import suite_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

TINY = Path(__file__).parent / "suites" / "tiny.toml"


def _load(edit: Any) -> None:
    data = copy.deepcopy(tomllib.loads(TINY.read_text()))
    edit(data)
    suite_from_dict(data, source="bench/x.toml")


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (
            {"treshold": 0.1},
            r"bench/x\.toml: field 'calibration\.params\.treshold': unknown calibration option \(did you mean 'threshold'\?\); known: ",
        ),
        (
            {"iterations": -5},
            r"bench/x\.toml: field 'calibration\.params\.iterations': -5 is outside the allowed range \[1, inf\]",
        ),
        (
            {"iterations": 2.5},
            r"bench/x\.toml: field 'calibration\.params\.iterations': expected an int, got float 2\.5",
        ),
        (
            {"threshold": "0.1"},
            r"field 'calibration\.params\.threshold': expected a number or none, got str",
        ),
        ({"clip_to_cap": 1}, r"field 'calibration\.params\.clip_to_cap': expected a bool"),
        (
            {"low": 70, "high": 30},
            r"bench/x\.toml: field 'calibration\.params': low, high: expected low <= high",
        ),
        (
            {"method": "mse"},
            r"field 'calibration\.params\.method': unknown calibration option",
        ),  # set per task
        ({"sample_sise": 10}, r"did you mean 'sample_size'"),
    ],
)
def test_calibration_params(params: dict[str, Any], message: str) -> None:
    with pytest.raises(RsdInputError, match=message):
        _load(lambda d: d["calibration"].update(params=params))


@pytest.mark.parametrize("kind", ["metric", "relative"])
def test_teacher_params(kind: str) -> None:
    from dataclasses import fields

    from rsd.teachers import MetricTeacherParams, RelativeTeacherParams

    cls = MetricTeacherParams if kind == "metric" else RelativeTeacherParams
    name = next(f.name for f in fields(cls) if f.type == "float")
    typo = name[:-1]
    with pytest.raises(
        RsdInputError,
        match=rf"bench/x\.toml: field 'teachers\.{kind}_params\.{typo}': unknown .*teacher parameter \(did you mean '{name}'\?\)",
    ):
        _load(lambda d: d["teachers"].update({f"{kind}_params": {typo: 1.0}}))
    with pytest.raises(
        RsdInputError, match=rf"field 'teachers\.{kind}_params\.{name}': expected a number, got str"
    ):
        _load(lambda d: d["teachers"].update({f"{kind}_params": {name: "big"}}))


def test_sensor_params() -> None:
    with pytest.raises(
        RsdInputError,
        match=r"bench/x\.toml: field 'sensors\.params\.max_rnage': unknown sensor parameter \(did you mean 'max_range'\?\)",
    ):
        _load(lambda d: d["sensors"].update(params={"max_rnage": 80.0}))
    with pytest.raises(
        RsdInputError, match=r"field 'sensors\.params\.max_range': expected a number, got str"
    ):
        _load(lambda d: d["sensors"].update(params={"max_range": "far"}))
    with pytest.raises(
        RsdInputError,
        match=r"field 'sensors\.params\.window': -1 is outside the allowed range \[0, inf\]",
    ):
        _load(lambda d: d["sensors"].update(params={"window": -1}))


def test_student_params() -> None:
    with pytest.raises(
        RsdInputError,
        match=r"bench/x\.toml: field 'student\.params\.epoch': unknown student parameter \(did you mean 'epochs'\?\)",
    ):
        _load(lambda d: d["student"].update(params={"epoch": 1}))
    with pytest.raises(
        RsdInputError, match=r"field 'student\.params\.epochs': expected an int, got float"
    ):
        _load(lambda d: d["student"].update(params={"epochs": 1.5}))
    with pytest.raises(RsdInputError, match=r"field 'student\.params\.lr'"):
        _load(lambda d: d["student"].update(params={"lr": -1.0}))
    with pytest.raises(
        RsdInputError,
        match=r"field 'student\.params\.precision': expected one of fp32, bf16, got 'fp16'",
    ):
        _load(lambda d: d["student"].update(params={"precision": "fp16"}))


def test_student_precision_and_seed_reach_the_training_config() -> None:
    from rsd.bench.plan import build_plan
    from rsd.bench.student_stage import student_config

    def configs(params: dict) -> list:
        data = copy.deepcopy(tomllib.loads(TINY.read_text()))
        data["student"]["params"] = params
        plan = build_plan(suite_from_dict(data, source="bench/x.toml"))
        return [student_config(t.params) for t in plan.tasks if t.stage == "student"]

    derived = configs({})
    assert derived and all(c.precision == "fp32" for c in derived)
    assert len({c.seed for c in derived}) == len(derived)  # each student its own derived seed
    pinned = configs({"precision": "bf16", "seed": 7})
    assert [c.precision for c in pinned] == ["bf16"] * len(derived)
    assert [c.seed for c in pinned] == [7] * len(derived)


def test_student_at_once_reaches_the_student_tasks_and_not_their_keys() -> None:
    from rsd.bench.plan import build_plan

    def plan_of(edit: Any) -> Any:
        data = copy.deepcopy(tomllib.loads(TINY.read_text()))
        edit(data)
        suite = suite_from_dict(data, source="bench/x.toml")
        return suite, build_plan(suite)

    suite, plan = plan_of(lambda d: None)
    limited_suite, limited = plan_of(lambda d: d["student"].update(at_once=1))
    assert suite.student is not None and suite.student.at_once is None
    assert "at_once" not in suite.to_dict()["student"]  # unset: a suite's hash is as before
    assert limited_suite.to_dict()["student"]["at_once"] == 1
    students = [t for t in limited.tasks if t.stage == "student"]
    assert students and all(t.at_once == 1 for t in students)
    assert all(t.at_once is None for t in limited.tasks if t.stage != "student")
    assert [t.key for t in limited.tasks] == [t.key for t in plan.tasks]  # where, not what
    for bad, message in (
        (0, r"0 is outside the allowed range \[1, 256\]"),
        (1.5, "expected int, got float"),
    ):
        with pytest.raises(
            RsdInputError, match=r"bench/x\.toml: field 'student\.at_once': " + message
        ):
            _load(lambda d, bad=bad: d["student"].update(at_once=bad))


def test_good_params_give_the_typed_options() -> None:
    data = copy.deepcopy(tomllib.loads(TINY.read_text()))
    data["calibration"]["params"] = {"threshold": 0.05, "iterations": 200, "schedule": [[64, 8]]}
    suite = suite_from_dict(data, source="bench/x.toml")
    opts = suite.calibration.options(method="masked_mse", space="depth")
    assert (
        opts.inlier_threshold == 0.05
        and opts.fit.iterations == 200
        and opts.fit.schedule == ((64, 8),)
    )
    assert opts.method == "masked_mse" and opts.fit_config.threshold == 0.05
    assert (
        dict(suite.calibration.params) == data["calibration"]["params"]
    )  # the plain table is kept
