from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.teachers import PredictionResizedWarning, TeacherFrame, create
from tests.factories import write_depth_folder

DEPTH = (np.arange(40 * 60, dtype=np.float32).reshape(40, 60) % 97 + 1.0) / 4.0


@pytest.mark.parametrize("ext", [".npy", ".png", ".exr"])
def test_reads_predictions_by_frame_name(tmp_path: Path, ext: str) -> None:
    write_depth_folder(tmp_path, {"000003": DEPTH}, ext=ext)
    t = create("files", folder=tmp_path)
    out = t.predict(TeacherFrame("000003", 3, depth=np.ones_like(DEPTH)))
    tol = 1 / 256 if ext == ".png" else 1e-6
    assert out.kind == "metric" and np.allclose(out.prediction, DEPTH, atol=tol)
    assert out.info["file"].endswith("000003" + ext)


def test_missing_prediction_is_a_clear_error(tmp_path: Path) -> None:
    write_depth_folder(tmp_path, {"000000": DEPTH})
    t = create("files", folder=tmp_path)
    with pytest.raises(RsdInputError, match=r"no prediction for frame '000001'.*000001\.exr"):
        t.predict(TeacherFrame("000001", 1, depth=DEPTH))
    with pytest.raises(RsdInputError, match="not a folder"):
        create("files", folder=tmp_path / "nope")


def test_mis_sized_prediction_errors_or_resizes_by_policy(tmp_path: Path) -> None:
    write_depth_folder(tmp_path, {"000000": DEPTH})
    frame = TeacherFrame("000000", 0, depth=np.ones((80, 120), np.float32))
    with pytest.raises(RsdInputError, match=r"40x60.*80x120.*size_policy='resize'"):
        create("files", folder=tmp_path).predict(frame)
    with pytest.warns(PredictionResizedWarning, match="resized"):
        out = create("files", folder=tmp_path, size_policy="resize").predict(frame)
    assert out.prediction.shape == (80, 120) and out.info["resized_from"] == [40, 60]
    assert out.prediction.min() >= DEPTH.min() - 1e-4 and out.prediction.max() <= DEPTH.max() + 1e-4


def test_relative_files_keep_negative_values(tmp_path: Path) -> None:
    np.save(tmp_path / "000000.npy", DEPTH - 5.0)  # write_depth refuses negative depths
    out = create("files", folder=tmp_path, kind="relative").predict(
        TeacherFrame("000000", depth=DEPTH)
    )
    assert out.kind == "relative" and out.space == "disparity" and out.prediction.min() < 0
