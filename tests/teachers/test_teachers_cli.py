from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rsd.cli import main
from rsd.io import read_depth, read_labels
from tests.factories import write_street_drive


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_street_drive(tmp_path_factory.mktemp("drive") / "street", n=2)


def test_relative_run_writes_predictions_masks_and_record(
    drive: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        "teachers",
        "run",
        "--teacher",
        "relative-emulator",
        "--preset",
        "depth-anything-v2-large",
        "--outlier-rate",
        "0.25",
        "--outlier-model",
        "patches",
        "--seed",
        "4",
        "--run-id",
        "r1",
        str(drive),
    ]
    assert main(argv) == 0
    out = drive / "teachers" / "relative-emulator" / "r1"
    record = json.loads((out / "run.json").read_text())
    assert record["params"]["outlier_rate"] == 0.25 and record["seed"] == 4
    assert sorted(record["frames"]) == ["000000", "000001"]
    for name, frame in record["frames"].items():
        pred = read_depth(out / f"{name}.exr", negative="keep")
        mask = read_labels(out / "outliers" / f"{name}.png") > 0
        depth = read_depth(drive / "depth" / f"{name}.exr")
        assert mask.sum() == frame["info"]["outliers"]["count"] == round(0.25 * (depth > 0).sum())
        affine = frame["affine"]
        clean = (depth > 0) & ~mask
        recovered = 1.0 / (affine["scale"] * pred[clean].astype(np.float64) + affine["shift"])
        # The preset's low-frequency offset dominates: a median error of ~0.1 on two frames.
        assert np.median(np.abs(recovered / depth[clean] - 1)) < 0.15
    assert "relative-emulator" in capsys.readouterr().out


def test_metric_run_default_run_id_and_list(
    drive: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(
            [
                "teachers",
                "run",
                "--teacher",
                "metric-emulator",
                "--preset",
                "kitti-vkitti2",
                str(drive),
            ]
        )
        == 0
    )
    runs = list((drive / "teachers" / "metric-emulator").iterdir())
    assert len(runs) == 1 and runs[0].name.startswith("kitti-vkitti2-")
    assert main(["teachers", "list"]) == 0
    assert "depth-anything-v2-large" in capsys.readouterr().out


def test_bad_teacher_options_are_clear_errors(
    drive: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(
            ["teachers", "run", "--teacher", "metric-emulator", "--outlier-rate", "0.2", str(drive)]
        )
        == 2
    )
    assert "unknown parameter" in capsys.readouterr().err
    assert main(["teachers", "run", "--teacher", "nope", str(drive)]) == 2
    assert "known: files" in capsys.readouterr().err
