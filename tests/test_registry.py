"""rsd's one registry type: lazy "module:attr" entries, unknown names with "did you mean"."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from rsd._registry import Registry, UnknownNameError
from rsd._validate import RsdInputError

ROOT = Path(__file__).resolve().parents[1]


def test_lazy_entry_is_imported_on_first_lookup_only() -> None:
    reg: Registry[object] = Registry("thing")
    reg.register("dumps", "json:dumps", summary="JSON text")
    reg.register("plain", "a string value", lazy=False)
    assert reg.names() == ("dumps", "plain") and "dumps" in reg and len(reg) == 2
    import json

    assert reg["dumps"] is json.dumps
    assert reg["plain"] == "a string value"
    assert reg.describe()["dumps"] == "JSON text"


def test_unknown_name_says_did_you_mean_and_lists_the_known() -> None:
    reg: Registry[int] = Registry("estimator")
    reg.register("ransac", 1)
    reg.register("msac", 2)
    with pytest.raises(
        UnknownNameError,
        match=r"unknown estimator 'ransack' \(did you mean 'ransac'\?\); known: ransac, msac",
    ):
        reg["ransack"]
    with pytest.raises(KeyError):  # still a KeyError for Mapping users
        reg["zzz"]
    with pytest.raises(RsdInputError, match=r"suite\.toml: unknown estimator 'x'; known"):
        reg.check("x", where="suite.toml: ")
    assert reg.check("msac") == "msac"
    with pytest.raises(RsdInputError, match="already registered"):
        reg.register("msac", 3)
    with pytest.raises(RsdInputError, match="module:attr"):
        reg.register("bad", "no_colon_here")


def test_every_public_registry_is_the_one_type() -> None:
    from rsd.bench.executors import EXECUTORS
    from rsd.calib import ESTIMATORS, FIT_REGIONS, METHODS, SPACES, SUPPORTS
    from rsd.metrics import CROPS
    from rsd.student.config import LOSSES, PRESETS
    from rsd.teachers import TEACHERS

    for reg in (
        ESTIMATORS,
        FIT_REGIONS,
        METHODS,
        SPACES,
        SUPPORTS,
        CROPS,
        LOSSES,
        PRESETS,
        TEACHERS,
        EXECUTORS,
    ):
        assert isinstance(reg, Registry), reg


def test_no_teacher_module_imports_the_registry() -> None:
    """The registry names the teachers lazily; a teacher module importing it would close a circle."""
    for path in sorted((ROOT / "rsd" / "teachers").glob("*.py")):
        if path.name in ("registry.py", "__init__.py"):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert "rsd.teachers.registry" not in imported, path.name


def test_loss_names_are_known_without_torch() -> None:
    code = (
        "import sys; from rsd.student.config import LOSSES, TrainConfig; "
        "assert LOSSES.names() == ('silog', 'l1', 'log_l1', 'berhu'); TrainConfig(loss='l1'); "
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_unknown_loss_suggests_the_close_one() -> None:
    from rsd.student.config import TrainConfig

    with pytest.raises(
        RsdInputError, match=r"loss: unknown loss 'silg' \(did you mean 'silog'\?\)"
    ):
        TrainConfig(loss="silg")


def test_suite_and_recipe_lookups_say_did_you_mean() -> None:
    from rsd.bench.suite import suite_path
    from rsd.scene import load_recipe

    with pytest.raises(
        RsdInputError, match=r"unknown suite 'quik' \(did you mean 'quick'\?\); known: .*quick"
    ):
        suite_path("quik")
    with pytest.raises(
        RsdInputError,
        match=r"recipe: unknown name 'urbn' \(did you mean 'urban'\?\); known: .*urban",
    ):
        load_recipe("urbn")


def test_calibrate_keywords_and_options_are_one_thing() -> None:
    import numpy as np

    from rsd.calib import CalibrationOptions, calibrate

    metric = np.linspace(2.0, 60.0, 40 * 50, dtype=np.float32).reshape(40, 50)
    relative = 1.0 / metric * 3.0 + 0.01
    a = calibrate(metric, relative, method="masked_mse", threshold=0.05, iterations=10)
    b = calibrate(
        metric,
        relative,
        CalibrationOptions(method="masked_mse", threshold=0.05).updated(iterations=10),
    )
    assert np.array_equal(a.depth, b.depth) and a.threshold == b.threshold == 0.05
    with pytest.raises(
        RsdInputError,
        match=r"field 'treshold': unknown calibration option \(did you mean 'threshold'\?\)",
    ):
        calibrate(metric, relative, treshold=0.1)
    with pytest.raises(RsdInputError, match=r"field 'iterations': expected an int, got float"):
        calibrate(metric, relative, iterations=2.5)
