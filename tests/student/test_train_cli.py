"""``rsd train``: a run from a drive folder, resume, and errors with exit code 2."""

from __future__ import annotations

import json

import pytest

from rsd.cli import main
from rsd.student import load_student
from tests.student.conftest import write_drive


@pytest.fixture
def drive(tmp_path, train_frames: list):  # type: ignore[no-untyped-def]
    return write_drive(tmp_path / "drive", train_frames[:6])


def test_train_resume_and_load(tmp_path, drive, capsys) -> None:
    run = tmp_path / "run"
    args = [
        "train",
        "--dataset",
        str(drive),
        "--labels",
        "exact",
        "--preset",
        "quick",
        "--out",
        str(run),
        "--epochs",
        "2",
        "--size",
        "96x32",
        "--batch-size",
        "4",
        "--threads",
        "1",
    ]
    assert main(args) == 0
    assert "trained 2 epochs on 6 frames" in capsys.readouterr().out
    config = json.loads((run / "config.json").read_text())
    assert config["train"]["epochs"] == 2 and config["train"]["model"]["input_height"] == 32
    assert config["data"]["labels"] == "exact" and config["data"]["preset"] == "quick"
    assert load_student(run).config.input_size == (32, 96)
    # Resuming a finished run is a no-op that succeeds; overrides with --resume are refused.
    assert (
        main(
            [
                "train",
                "--dataset",
                str(drive),
                "--labels",
                "exact",
                "--out",
                str(run),
                "--resume",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "train",
                "--dataset",
                str(drive),
                "--labels",
                "exact",
                "--out",
                str(run),
                "--resume",
                "--epochs",
                "3",
            ]
        )
        == 2
    )
    assert "drop --epochs" in capsys.readouterr().err
    # A second run into the same folder without --resume is refused.
    assert main(args) == 2
    assert "already holds a student run" in capsys.readouterr().err


def test_lidar_labels_and_bad_label_sources(tmp_path, drive, capsys) -> None:
    run = tmp_path / "lidar_run"
    assert (
        main(
            [
                "train",
                "--dataset",
                str(drive),
                "--labels",
                "lidar",
                "--out",
                str(run),
                "--epochs",
                "1",
                "--size",
                "96x32",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "train",
                "--dataset",
                str(drive),
                "--labels",
                "masked_ransac",
                "--out",
                str(tmp_path / "x"),
            ]
        )
        == 2
    )
    assert "rsd calibrate" in capsys.readouterr().err
    (drive / "depth" / "000003.exr").unlink()
    assert (
        main(["train", "--dataset", str(drive), "--labels", "exact", "--out", str(tmp_path / "y")])
        == 2
    )
    assert "000003" in capsys.readouterr().err


def test_size_is_width_by_height(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["train", "d", "--labels", "exact", "--out", "o", "--size", "128"])
    assert "expected WIDTHxHEIGHT" in capsys.readouterr().err
    # the old HEIGHTxWIDTH spelling (128 high, 416 wide) is caught, not trained as a portrait model
    assert main(["train", "d", "--labels", "exact", "--out", "o", "--size", "128x416"]) == 2
    err = capsys.readouterr().err
    assert "128 wide and 416 high" in err and "write 416x128" in err


def test_size_sets_height_and_width(tmp_path, drive) -> None:
    import json

    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                str(drive),
                "--labels",
                "exact",
                "--out",
                str(run),
                "--epochs",
                "1",
                "--size",
                "96x32",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    model = json.loads((run / "config.json").read_text())["train"]["model"]
    assert (model["input_width"], model["input_height"]) == (96, 32)


def test_eval_model_scores_a_student_against_exact_and_lidar(tmp_path, drive, capsys) -> None:
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--dataset",
                str(drive),
                "--labels",
                "exact",
                "--out",
                str(run),
                "--epochs",
                "1",
                "--size",
                "96x32",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    capsys.readouterr()
    out_json = tmp_path / "eval.json"
    assert (
        main(
            [
                "eval",
                "--model",
                str(run),
                "--gt",
                str(drive),
                "--gt-source",
                "both",
                "--json",
                str(out_json),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "against exact depth:" in printed and "against emulated LiDAR (raw):" in printed
    record = json.loads(out_json.read_text())
    exact, lidar = record["results"]["exact"], record["results"]["lidar"]
    assert exact["aggregate"]["n_frames"] == lidar["aggregate"]["n_frames"] == 6
    # The LiDAR ground truth is a subset of the exact depth: fewer valid pixels per frame.
    assert all(e["n_valid"] > li["n_valid"] > 0 for e, li in zip(exact["frames"], lidar["frames"]))
    # --model and --pred exclude each other.
    with pytest.raises(SystemExit):
        main(["eval", "--model", str(run), "--pred", str(drive), "--gt", str(drive)])
    # only annotated LiDAR emulated: --gt-source both takes it instead of failing after one table
    (drive / "lidar" / "raw").rename(drive / "lidar" / "annotated")
    assert (
        main(
            [
                "eval",
                "--model",
                str(run),
                "--gt",
                str(drive),
                "--gt-source",
                "both",
                "--n-boot",
                "10",
            ]
        )
        == 0
    )
    assert "against emulated LiDAR (annotated):" in capsys.readouterr().out
    # no LiDAR at all: refused before any table is printed
    (drive / "lidar" / "annotated").rename(drive / "no-lidar")
    assert main(["eval", "--model", str(run), "--gt", str(drive), "--gt-source", "both"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "rsd sensors lidar" in captured.err


def test_precision_flag_is_recorded(tmp_path, drive, monkeypatch) -> None:
    from rsd.student import precision

    monkeypatch.setattr(precision, "native_bf16", lambda device: True)  # no slow-path warning
    run = tmp_path / "run"
    args = ["train", "--dataset", str(drive), "--labels", "exact", "--preset", "quick",
            "--out", str(run), "--epochs", "1", "--size", "96x32", "--batch-size", "4",
            "--threads", "1", "--precision", "bf16"]  # fmt: skip
    assert main(args) == 0
    assert json.loads((run / "config.json").read_text())["train"]["precision"] == "bf16"
    with pytest.raises(SystemExit):
        main([*args[:-1], "fp16"])  # argparse: not a choice
