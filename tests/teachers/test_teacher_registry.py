from __future__ import annotations

import numpy as np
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


class _CountingDrive:
    """A drive whose reads are counted (the arrays are tiny constants)."""

    camera = None

    def __init__(self) -> None:
        self.frame_names = ["000000", "000001"]
        self.reads: list[str] = []

    def read_rgb(self, i: int) -> np.ndarray:
        self.reads.append("rgb")
        return np.zeros((2, 3, 3), np.uint8)

    def read_depth(self, i: int) -> np.ndarray:
        self.reads.append("depth")
        return np.ones((2, 3), np.float32)

    def read_semantics(self, i: int) -> np.ndarray:
        self.reads.append("semantics")
        return np.zeros((2, 3), np.uint8)


def test_a_teacher_frame_reads_only_what_the_teacher_needs() -> None:
    from rsd.teachers.base import FRAME_INPUTS, TeacherFrame, teacher_needs

    assert teacher_needs(teachers.create("relative-emulator")) == {"depth", "semantics"}
    assert teacher_needs(teachers.create("metric-emulator")) == {"depth"}
    assert teacher_needs(object()) == set(FRAME_INPUTS)  # a teacher that declares nothing
    drive = _CountingDrive()
    frame = TeacherFrame.read(drive, 1, {"depth"})
    assert drive.reads == ["depth"] and frame.name == "000001" and frame.index == 1
    assert frame.rgb is None and frame.semantics is None and frame.depth is not None
    drive.reads.clear()
    given = np.full((2, 3), 5.0, np.float32)
    frame = TeacherFrame.read(drive, 7, {"depth", "semantics"}, depth=given)
    assert drive.reads == ["semantics"] and frame.depth is given and frame.name == "000007"
    drive.reads.clear()
    frame = TeacherFrame.read(drive, 0, {"rgb"}, depth=given)  # given but not needed: left out
    assert drive.reads == ["rgb"] and frame.depth is None
