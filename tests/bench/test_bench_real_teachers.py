"""Real teachers inside a suite: a (tiny, randomly initialised) Depth Anything as the relative teacher."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from rsd._validate import RsdInputError
from rsd.bench.runner import run_suite
from rsd.bench.suite import Suite, suite_from_dict
from tests.factories import tiny_depth_anything

pytest.importorskip("transformers")


def _with_depth_anything(suite: Suite, model: Path, *, rates: list[float]) -> dict:
    data = suite.to_dict()
    data["teachers"]["relative"] = "transformers"
    data["teachers"]["relative_params"] = {"model": str(model), "device": "cpu"}
    data["outliers"] = {"models": [], "rates": rates}
    return data


def test_the_tiny_suite_runs_with_depth_anything_as_the_relative_teacher(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path
) -> None:
    model = tmp_path / "da-tiny"
    tiny_depth_anything(model)
    suite = suite_from_dict(_with_depth_anything(tiny_suite, model, rates=[0.0]), source="tiny-da")
    summary = run_suite(suite, tmp_path / "results", workers=1)
    assert summary.status == "done", summary.format()
    con = sqlite3.connect(tmp_path / "results" / "results.sqlite")
    spaces = {
        r[0]
        for r in con.execute("SELECT DISTINCT space FROM calibrations WHERE method != 'baseline'")
    }
    assert spaces == {"depth", "disparity"}  # both fit spaces interpret Depth Anything's one map
    # a real teacher has no known true map: no fit error, no oracle rows
    assert (
        con.execute("SELECT COUNT(*) FROM calibrations WHERE true_scale IS NOT NULL").fetchone()[0]
        == 0
    )
    assert (
        con.execute("SELECT COUNT(*) FROM metrics WHERE subject = 'teacher_relative'").fetchone()[0]
        == 0
    )
    students = con.execute("SELECT status FROM students").fetchall()
    assert students == [("done",)]
    n = con.execute(
        "SELECT COUNT(*) FROM metrics WHERE subject = 'pseudo_label' AND metric = 'abs_rel' "
        "AND gt = 'exact' AND region = 'all' AND value IS NOT NULL"
    ).fetchone()[0]
    assert n == len(suite.frames()) * (1 + 2) * 2  # baseline, mse, masked_ransac x 2 spaces
    con.close()


def test_a_real_teacher_with_synthetic_outliers_is_refused(
    tmp_path: Path, tiny_suite: Suite
) -> None:
    data = _with_depth_anything(tiny_suite, tmp_path / "m", rates=[0.0, 0.3])
    data["outliers"]["models"] = ["uniform"]
    with pytest.raises(RsdInputError, match="real teacher"):
        suite_from_dict(data, source="bad.toml")


def test_a_real_teacher_in_another_declared_space_is_an_error(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path
) -> None:
    model = tmp_path / "da-tiny"
    tiny_depth_anything(model)
    data = _with_depth_anything(tiny_suite, model, rates=[0.0])
    data["teachers"]["relative_output"] = "depth"
    del data["student"]
    summary = run_suite(
        suite_from_dict(data, source="tiny-da-depth"), tmp_path / "results", workers=1
    )
    assert summary.status != "done"
    con = sqlite3.connect(tmp_path / "results" / "results.sqlite")
    errors = [r[0] for r in con.execute("SELECT error FROM tasks WHERE status = 'failed'")]
    con.close()
    assert errors and any("declares its output affine in disparity" in e for e in errors)
