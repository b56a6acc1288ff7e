"""Unit traps: declared depth encodings (KITTI /256, Virtual KITTI 2 centimetres, EXR channels),
sidecars that carry them, and teacher outputs that declare their kind and space to ``rsd calibrate``."""

from __future__ import annotations

import json

import numpy as np
import OpenEXR
import pytest
from PIL import Image

from rsd.cli import main
from rsd.io import DEPTH_ENCODINGS, read_depth, read_json, write_depth
from tests.factories import relative_inverse_depth, road_depth, write_street_drive


def _write_png16(path, values) -> None:
    Image.fromarray(np.asarray(values, dtype=np.uint16)).save(path)


def test_vkitti2_png_is_centimetres(tmp_path, capsys) -> None:
    stored = np.full((32, 64), 1000, dtype=np.uint16)  # 10 m in cm
    stored[:8] = 65535  # Virtual KITTI 2's sky
    _write_png16(tmp_path / "gt.png", stored)
    depth = read_depth(tmp_path / "gt.png", encoding=DEPTH_ENCODINGS["vkitti2"])
    assert depth[20, 20] == pytest.approx(10.0) and (depth[:8] == 0).all()
    assert read_depth(tmp_path / "gt.png")[20, 20] == pytest.approx(
        1000 / 256
    )  # KITTI's reading: 3.9 m
    write_depth(tmp_path / "pred.exr", np.full((32, 64), 10.0, np.float32))
    base = [
        "eval",
        "--pred",
        str(tmp_path / "pred.exr"),
        "--gt",
        str(tmp_path / "gt.png"),
        "--crop",
        "none",
        "--out",
        str(tmp_path / "r.json"),
    ]
    assert main([*base, "--depth-format", "vkitti2"]) == 0
    assert read_json(tmp_path / "r.json")["aggregate"]["abs_rel"] == pytest.approx(0.0, abs=1e-6)
    assert main([*base, "--depth-scale", "100"]) == 0  # the same, spelled as a scale
    assert read_json(tmp_path / "r.json")["aggregate"]["abs_rel"] == pytest.approx(0.0, abs=1e-6)


def test_exr_channel_option(tmp_path, capsys) -> None:
    depth = road_depth((32, 96), seed=0)
    for name in ("pred", "gt"):
        with OpenEXR.File(
            {"type": OpenEXR.scanlineimage}, {"R": depth, "G": depth, "B": depth}
        ) as f:
            f.write(str(tmp_path / f"{name}.exr"))
    base = ["eval", "--pred", str(tmp_path / "pred.exr"), "--gt", str(tmp_path / "gt.exr")]
    assert main(base) == 2
    assert "expected an EXR channel 'Z'" in capsys.readouterr().err
    assert main([*base, "--channel", "R"]) == 0


def test_sidecar_encoding_is_checked(tmp_path, capsys) -> None:
    depth = road_depth((60, 200), seed=0)
    write_depth(tmp_path / "metric.exr", depth)
    write_depth(tmp_path / "rel.npy", relative_inverse_depth(depth), negative="keep")
    out = tmp_path / "pseudo.png"
    assert (
        main(
            [
                "calibrate",
                "--metric",
                str(tmp_path / "metric.exr"),
                "--relative",
                str(tmp_path / "rel.npy"),
                "--space",
                "disparity",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    side = read_json(out.with_suffix(".json"))
    assert (
        side["depth_encoding"]["png_scale"] == 256
        and side["kind"] == "metric"
        and side["suspect"] == []
    )
    # the sidecar says /256: reading it as centimetres is refused, reading it plainly works
    assert (
        main(
            [
                "eval",
                "--pred",
                str(out),
                "--gt",
                str(tmp_path / "metric.exr"),
                "--depth-format",
                "vkitti2",
            ]
        )
        == 2
    )
    assert "records the encoding" in capsys.readouterr().err
    assert main(["eval", "--pred", str(out), "--gt", str(tmp_path / "metric.exr")]) == 0


def test_fit_in_the_wrong_space_is_flagged(tmp_path, capsys) -> None:
    depth = road_depth((60, 200), seed=0)
    write_depth(tmp_path / "metric.exr", depth)
    write_depth(tmp_path / "rel.npy", relative_inverse_depth(depth), negative="keep")
    out = tmp_path / "pseudo.exr"
    assert (
        main(
            [
                "calibrate",
                "--metric",
                str(tmp_path / "metric.exr"),
                "--relative",
                str(tmp_path / "rel.npy"),
                "--space",
                "depth",
                "--method",
                "mse",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    side = read_json(out.with_suffix(".json"))
    assert side["scale"] < 0 and any("negative scale" in s for s in side["suspect"])
    assert "WARNING: 1 of 1 fit(s) look wrong" in err


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory):
    return write_street_drive(tmp_path_factory.mktemp("drive") / "street", n=2)


def test_teacher_outputs_declare_kind_and_space_and_calibrate_checks_them(
    drive, tmp_path, capsys
) -> None:
    assert (
        main(["teachers", "run", "--teacher", "relative-emulator", "--run-id", "rel", str(drive)])
        == 0
    )
    assert (
        main(["teachers", "run", "--teacher", "metric-emulator", "--run-id", "met", str(drive)])
        == 0
    )
    rel = drive / "teachers" / "relative-emulator" / "rel"
    met = drive / "teachers" / "metric-emulator" / "met"
    assert json.loads((rel / "teacher.json").read_text())["kind"] == "relative"
    assert json.loads((rel / "teacher.json").read_text())["space"] == "disparity"
    assert json.loads((met / "teacher.json").read_text())["kind"] == "metric"
    capsys.readouterr()
    # the README tour's trap: --space depth on a disparity-affine teacher is refused ...
    argv = [
        "calibrate",
        "--metric",
        str(met),
        "--relative",
        str(rel),
        "--out",
        str(tmp_path / "labels"),
    ]
    assert main([*argv, "--space", "depth"]) == 2
    err = capsys.readouterr().err
    assert "affine in disparity" in err and "--space disparity" in err
    # ... and without --space the declared space is used
    assert main(argv) == 0
    sidecar = json.loads(next((tmp_path / "labels").glob("*.json")).read_text())
    assert sidecar["space"] == "disparity" and sidecar["fit_region"] == "uncapped"
    assert main([*argv, "--space", "disparity"]) == 0
    # without --out the labels go where 'rsd train --labels masked_ransac' reads them
    assert (
        main(["calibrate", "--metric", str(met), "--relative", str(rel), "--space", "disparity"])
        == 0
    )
    assert sorted(p.name for p in (drive / "labels" / "masked_ransac").glob("*.exr")) == [
        "000000.exr",
        "000001.exr",
    ]
    assert (
        main(
            [
                *argv,
                "--space",
                "depth",
                "--ignore-declared-space",
                "--out",
                str(tmp_path / "forced"),
            ]
        )
        == 0
    )
    assert "WARNING" in capsys.readouterr().err
    # metric and relative swapped: refused
    assert (
        main(
            [
                "calibrate",
                "--metric",
                str(rel),
                "--relative",
                str(met),
                "--out",
                str(tmp_path / "x"),
            ]
        )
        == 2
    )
    assert "expected metric depth" in capsys.readouterr().err


def test_teachers_frames_is_a_count(drive, capsys) -> None:
    # 'rsd teachers run --frames 2' used to mean frame index 2; it is a count, as in rsd render
    assert (
        main(
            [
                "teachers",
                "run",
                "--teacher",
                "metric-emulator",
                "--run-id",
                "two",
                "--frames",
                "2",
                str(drive),
            ]
        )
        == 0
    )
    out = drive / "teachers" / "metric-emulator" / "two"
    assert sorted(p.name for p in out.glob("*.exr")) == ["000000.exr", "000001.exr"]
    assert (
        main(
            [
                "teachers",
                "run",
                "--teacher",
                "metric-emulator",
                "--run-id",
                "one",
                "--frame-range",
                "1:",
                str(drive),
            ]
        )
        == 0
    )
    assert sorted(
        p.name for p in (drive / "teachers" / "metric-emulator" / "one").glob("*.exr")
    ) == ["000001.exr"]
