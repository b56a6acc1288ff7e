"""``rsd export kitti`` and ``rsd kitti check|eval`` through ``rsd.cli.main`` on an exported drive."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsd.cli import main
from rsd.datasets import RenderedDrive
from rsd.datasets.kitti import read_split
from rsd.io import read_depth as read_depth_file
from rsd.io import read_json, write_depth
from rsd.metrics import METRIC_KEYS, aggregate, compute
from tests.factories import make_drive_folder


@pytest.fixture()
def kitti(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path, Path]:
    monkeypatch.delenv("RSD_KITTI_ROOT", raising=False)
    drive = tmp_path / "drive"
    make_drive_folder(drive, frames=3, annotated=True)
    out = tmp_path / "kitti"
    assert main(["export", "kitti", str(drive), "--out", str(out)]) == 0
    return drive, out, out / "rsd_export_files.txt"


def _write_predictions(
    drive: Path, split: Path, folder: Path, *, skip: int | None = None
) -> list[dict]:
    native = RenderedDrive(drive)
    rows = []
    for k, frame in enumerate(read_split(split)):
        pred = native.read_depth(frame.index) * np.float32(1.1) + np.float32(0.5)
        gt = np.load(drive / "lidar" / "annotated" / f"{frame.index:06d}.npy")
        gt = (np.rint(gt.astype(np.float64) * 256) / 256).astype(np.float32)
        if k == skip:
            continue
        write_depth(folder / f"{frame.file_stem}.exr", pred)
        rows.append(compute(pred, gt))
    return rows


def test_export_prints_what_it_wrote(kitti, capsys) -> None:  # type: ignore[no-untyped-def]
    drive, out, split = kitti
    assert split.read_text().splitlines() == [
        f"2000_01_01/2000_01_01_drive_0001_sync {i} l" for i in range(3)
    ]
    assert (
        main(["export", "kitti", str(drive), "--out", str(out)]) == 2
    )  # an earlier export: refused
    assert "earlier KITTI export" in capsys.readouterr().err
    assert (
        main(
            [
                "export",
                "kitti",
                str(drive),
                "--out",
                str(out),
                "--overwrite",
                "--gt-source",
                "exact",
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    assert "3 frames, gt exact" in captured.out and "velodyne_points not written" in captured.err


def test_check_reports_present_and_missing(kitti, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    _, out, split = kitti
    assert main(["kitti", "check", "--kitti", str(out), "--split", str(split)]) == 0
    assert "all 3 frames present (gt: annotated)" in capsys.readouterr().out
    monkeypatch.setenv("RSD_KITTI_ROOT", str(out))
    assert main(["kitti", "check", "--split", str(split), "--gt-source", "velodyne"]) == 1
    captured = capsys.readouterr()
    assert (
        "0 of 3 frames usable" in captured.out and "missing velodyne scan: 3 frames" in captured.out
    )
    # the shipped Eigen benchmark split against this root: every drive absent
    assert main(["kitti", "check"]) == 1
    assert "652 without calibration files" in capsys.readouterr().out
    monkeypatch.delenv("RSD_KITTI_ROOT")
    assert main(["kitti", "check"]) == 2
    assert "RSD_KITTI_ROOT" in capsys.readouterr().err


def test_eval_scores_predictions_named_by_frame(kitti, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    drive, out, split = kitti
    preds = tmp_path / "preds"
    rows = _write_predictions(drive, split, preds)
    record_path = tmp_path / "kitti.json"
    code = main(
        [
            "kitti",
            "eval",
            "--pred",
            str(preds),
            "--kitti",
            str(out),
            "--split",
            str(split),
            "--json",
            str(record_path),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    expected = aggregate(rows)
    lines = {line.split()[0]: line.split() for line in printed.splitlines() if line.strip()}
    for key in METRIC_KEYS:
        assert float(lines[key][1]) == pytest.approx(expected[key], abs=5e-5)
    record = read_json(record_path)
    assert record["aggregate"]["abs_rel"] == expected["abs_rel"]
    assert [r["frame"] for r in record["frames"]] == [f.name for f in read_split(split)]
    assert record["command"][:3] == ["rsd", "kitti", "eval"] and record["dataset"]["usable"] == 3


def test_eval_stacked_predictions_in_split_order(kitti, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    drive, out, split = kitti
    rows = _write_predictions(drive, split, tmp_path / "preds")
    stack = np.stack(
        [read_depth_file(tmp_path / "preds" / f"{f.file_stem}.exr") for f in read_split(split)]
    )
    np.save(tmp_path / "stack.npy", stack)
    record_path = tmp_path / "k.json"
    assert (
        main(
            [
                "kitti",
                "eval",
                "--pred",
                str(tmp_path / "stack.npy"),
                "--kitti",
                str(out),
                "--split",
                str(split),
                "--out",
                str(record_path),
            ]
        )
        == 0
    )
    assert read_json(record_path)["aggregate"]["abs_rel"] == pytest.approx(
        aggregate(rows)["abs_rel"], rel=1e-6
    )
    np.save(tmp_path / "short.npy", stack[:2])
    assert (
        main(
            [
                "kitti",
                "eval",
                "--pred",
                str(tmp_path / "short.npy"),
                "--kitti",
                str(out),
                "--split",
                str(split),
            ]
        )
        == 2
    )
    assert "2 stacked predictions" in capsys.readouterr().err


def test_eval_missing_predictions(kitti, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    drive, out, split = kitti
    preds = tmp_path / "preds"
    rows = _write_predictions(drive, split, preds, skip=1)
    args = ["kitti", "eval", "--pred", str(preds), "--kitti", str(out), "--split", str(split)]
    assert main(args) == 2
    assert "2000_01_01_drive_0001_sync_0000000001_l" in capsys.readouterr().err
    record_path = tmp_path / "r.json"
    assert main([*args, "--allow-missing", "--json", str(record_path)]) == 0
    assert read_json(record_path)["aggregate"]["rmse"] == aggregate(rows)["rmse"]
    assert main(["kitti", "eval", "--pred", str(tmp_path / "none"), "--kitti", str(out)]) == 2


def test_kitti_predict_writes_what_a_kitti_suite_reads(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("transformers")
    import json

    from tests.factories import KITTI_FIXTURE_SIZE, tiny_depth_anything, write_kitti_root

    frames = read_split("eigen_benchmark")[:3]
    root = tmp_path / "kitti"
    write_kitti_root(root, frames)
    model = tiny_depth_anything(tmp_path / "tiny")
    out = root / "predictions" / "da"
    argv = [
        "kitti",
        "predict",
        "--kitti",
        str(root),
        "--teacher",
        "transformers",
        "--param",
        f"model={model}",
        "--param",
        "device=cpu",
        "--out",
        str(out),
        "--batch",
        "2",
    ]
    assert main(argv) == 0
    w, h = KITTI_FIXTURE_SIZE
    for f in frames:
        pred = np.load(out / f"{f.file_stem}.npy")
        assert pred.shape == (h, w) and pred.dtype == np.float32 and np.isfinite(pred).all()
    record = json.loads((out / "predict.json").read_text())
    assert record["kind"] == "relative" and record["space"] == "disparity" and record["frames"] == 3
    # rsd kitti eval does not score these relative maps as metres unless an alignment is given
    scored = ["kitti", "eval", "--pred", str(out), "--kitti", str(root)]
    assert main(scored) == 2
    assert main([*scored, "--align", "lsq-disparity", "--out", str(tmp_path / "k.json")]) == 0
    assert json.loads((tmp_path / "k.json").read_text())["config"]["pred_space"] == "disparity"
    # A rerun keeps what is there; a bad --param is an error that says what was expected.
    before = (out / f"{frames[0].file_stem}.npy").stat().st_mtime_ns
    assert main(argv) == 0
    assert (out / f"{frames[0].file_stem}.npy").stat().st_mtime_ns == before
    assert main([*argv[:-2], "--param", "oops"]) == 2


def test_kitti_predict_on_training_frames_needs_no_ground_truth(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("transformers")
    from tests.factories import tiny_depth_anything, write_kitti_root

    frames = read_split("eigen_train")[:3]  # cameras r, r, l
    root = tmp_path / "kitti"
    write_kitti_root(root, frames)
    for f in frames:  # training frames without annotated depth
        for p in f.annotated_paths(root):
            p.unlink(missing_ok=True)
    model = tiny_depth_anything(tmp_path / "tiny")
    argv = [
        "kitti",
        "predict",
        "--kitti",
        str(root),
        "--split",
        "eigen_train",
        "--teacher",
        "transformers",
        "--param",
        f"model={model}",
        "--param",
        "device=cpu",
        "--batch",
        "2",
    ]
    assert main([*argv, "--out", str(tmp_path / "left")]) == 0
    assert sorted(p.stem for p in (tmp_path / "left").glob("*.npy")) == [frames[2].file_stem]
    assert main([*argv, "--sides", "lr", "--out", str(tmp_path / "both")]) == 0
    assert sorted(p.stem for p in (tmp_path / "both").glob("*.npy")) == sorted(
        f.file_stem for f in frames
    )
    # With --gt annotated, frames without annotated depth are left out.
    assert main([*argv, "--gt", "annotated", "--sides", "lr", "--out", str(tmp_path / "gt")]) == 0
    assert not list((tmp_path / "gt").glob("*.npy"))


def test_deep_check_decodes_every_file(kitti, capsys) -> None:  # type: ignore[no-untyped-def]
    _, out, split = kitti
    assert main(["kitti", "check", "--kitti", str(out), "--split", str(split), "--deep"]) == 0
    assert "all 3 frames decode" in capsys.readouterr().out
    # a truncated PNG and a garbage calibration are "present" to the plain check, not to --deep
    image = sorted(out.rglob("image_02/data/*.png"))[0]
    image.write_bytes(image.read_bytes()[:100])
    assert main(["kitti", "check", "--kitti", str(out), "--split", str(split)]) == 0
    capsys.readouterr()
    assert main(["kitti", "check", "--kitti", str(out), "--split", str(split), "--deep"]) == 1
    err = capsys.readouterr().err
    assert "1 of 3 frames are present but unreadable" in err and image.name.split(".")[0] in err
    calib = sorted(out.rglob("calib_cam_to_cam.txt"))[0]
    calib.write_text("garbage\n")
    assert main(["kitti", "check", "--kitti", str(out), "--split", str(split), "--deep"]) == 1
    assert "3 of 3 frames are present but unreadable" in capsys.readouterr().err
