from __future__ import annotations

import pytest

import rsd.teachers as teachers
from rsd._validate import RsdInputError
from rsd.teachers import Teacher


def test_list_names_every_builtin_teacher() -> None:
    assert teachers.names() == ["files", "metric-emulator", "relative-emulator", "transformers"]
    assert all(teachers.has(n) for n in teachers.names()) and not teachers.has("nope")
    assert set(teachers.describe()) == set(teachers.names())


def test_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(
        RsdInputError, match="known: files, metric-emulator, relative-emulator, transformers"
    ):
        teachers.create("midas")


@pytest.mark.parametrize("name", ["metric-emulator", "relative-emulator"])
def test_emulators_follow_the_protocol(name: str) -> None:
    t = teachers.create(name)
    assert isinstance(t, Teacher)
    assert t.params()["teacher"] == name and t.params()["preset"] == "default"


def test_presets_and_overrides() -> None:
    t = teachers.create("relative-emulator", preset="depth-anything-v2-large", outlier_rate=0.2)
    assert t.params()["preset"] == "depth-anything-v2-large" and t.params()["outlier_rate"] == 0.2
    with pytest.raises(RsdInputError, match="preset"):
        teachers.create("metric-emulator", preset="nope")
    with pytest.raises(RsdInputError, match="unknown parameter"):
        teachers.create("metric-emulator", blurr=3)
    with pytest.raises(RsdInputError, match="outlier_rate"):
        teachers.create("relative-emulator", outlier_rate=0.95)


def test_register_refuses_a_taken_name() -> None:
    with pytest.raises(RsdInputError, match="already registered"):
        teachers.register("files", teachers.FilesTeacher)
