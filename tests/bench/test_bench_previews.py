"""Which frames get preview artifacts (:func:`rsd.bench.plan.preview_frames`): spread over drives."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import tomllib

from rsd.bench.plan import preview_frames
from rsd.bench.suite import Suite, suite_from_dict
from rsd.results import names

TINY = Path(__file__).parent / "suites" / "tiny.toml"


def _suite(frames: int) -> Suite:
    """The tiny suite with one train drive (2 frames) and three test drives (3, 1 and 3 frames)."""
    data: dict[str, Any] = tomllib.loads(TINY.read_text())
    data["drives"] = [
        {"recipe": "urban", "seeds": [0], "frames": 2, "split": "train"},
        {"recipe": "urban", "seeds": [1, 2], "frames": 3, "split": "test"},
        {"recipe": "urban", "seeds": [3], "frames": 1, "split": "test"},
    ]
    data["artifacts"] = {"frames": frames}
    return suite_from_dict(data, source="test")


def _ids(*frames: tuple[int, int]) -> set[str]:
    return {names.frame_id("urban", seed, index) for seed, index in frames}


def test_one_preview_per_test_drive_first() -> None:
    # Before: the first three test frames, all of drive s1.
    assert preview_frames(_suite(3)) == _ids((1, 0), (2, 0), (3, 0))


def test_drives_take_turns_then_train_frames() -> None:
    assert preview_frames(_suite(5)) == _ids((1, 0), (2, 0), (3, 0), (1, 1), (2, 1))
    # Drive s3 has one frame only; the others go on taking turns, and train frames come last.
    assert preview_frames(_suite(8)) == _ids(
        (1, 0), (2, 0), (3, 0), (1, 1), (2, 1), (1, 2), (2, 2), (0, 0)
    )
    assert len(preview_frames(_suite(20))) == 9
