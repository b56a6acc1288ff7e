from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rsd.cli import main
from rsd.datasets.rendered import RenderedDrive
from rsd.io import read_depth, read_labels
from tests.factories import street_caster, write_street_drive


@pytest.fixture()
def drive(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    # The fake drive has no recipe to rebuild a Mitsuba scene from; its frames come from the
    # analytic street, so the analytic caster stands in for the drive's ray caster.
    caster = street_caster(seed=0)
    monkeypatch.setattr(RenderedDrive, "ray_caster", lambda self, frame: caster)
    return write_street_drive(tmp_path / "street", n=3, seed=0, width=310, height=94)


@pytest.mark.parametrize("mode", ["raw", "annotated"])
def test_lidar_command_writes_kitti_pngs_masks_and_json(drive: Path, mode: str) -> None:
    assert (
        main(
            [
                "sensors",
                "lidar",
                str(drive),
                "--mode",
                mode,
                "--seed",
                "2",
                "--azimuth-step",
                "0.3",
                "--window",
                "1",
            ]
        )
        == 0
    )
    out = drive / "lidar" / mode
    record = json.loads((out / "lidar.json").read_text())
    assert (
        record["mode"] == mode
        and record["seed"] == 2
        and record["params"]["azimuth_step_deg"] == 0.3
    )
    assert record["pattern"]["beams"] == 64 and sorted(record["frames"]) == [
        "000000",
        "000001",
        "000002",
    ]
    for name, frame in record["frames"].items():
        sparse = read_depth(out / f"{name}.png")
        mask = read_labels(out / "parallax" / f"{name}.png") > 0
        assert np.count_nonzero(sparse) == frame["pixels"] > 0
        assert mask.sum() == frame["parallax_pixels"] and not np.any(mask & (sparse == 0))
        exact = read_depth(drive / "depth" / f"{name}.exr")
        ok = (sparse > 0) & ~mask & (exact > 0)
        assert np.median(np.abs(sparse[ok] / exact[ok] - 1)) < 0.02
    assert 0 < record["density_garg_mean"] < 1


def test_lidar_command_rejects_a_bad_frame_range(
    drive: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        main(["sensors", "lidar", str(drive), "--frame-range", "x:y"])
    err = capsys.readouterr().err
    assert "--frame-range" in err and "expected START:STOP" in err
    assert main(["sensors", "lidar", str(drive), "--frame-range", "50:60"]) == 2
    assert "select no frame" in capsys.readouterr().err
