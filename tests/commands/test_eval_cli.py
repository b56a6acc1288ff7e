"""``rsd eval`` through ``rsd.cli.main``: single files, folders, JSON record, every bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from rsd.cli import main
from rsd.io import read_json, write_depth
from rsd.metrics import METRIC_KEYS, EmptyFrameWarning, aggregate, compute
from tests.factories import road_depth, sparse_lidar, write_depth_folder

SHAPE = (60, 200)


def _gt(seed: int) -> np.ndarray:
    return sparse_lidar(road_depth(SHAPE, seed=seed), density=0.4, seed=seed)


def test_single_files_print_the_table(tmp_path, capsys):
    gt = _gt(0)
    pred = road_depth(SHAPE, seed=0) * np.float32(1.1)  # same texture: every ratio is 1.1
    write_depth(tmp_path / "gt.png", gt)
    write_depth(tmp_path / "pred.exr", pred)
    assert (
        main(["eval", "--pred", str(tmp_path / "pred.exr"), "--gt", str(tmp_path / "gt.png")]) == 0
    )
    out = capsys.readouterr().out
    lines = {line.split()[0]: line.split() for line in out.splitlines() if line.strip()}
    assert set(METRIC_KEYS) <= set(lines)
    assert float(lines["d1"][1]) == 1.0
    assert float(lines["abs_rel"][1]) == pytest.approx(0.1, abs=2e-3)  # PNG quantisation of gt
    assert "needs ≥ 2 frames" in lines["rmse"][2] + " ".join(lines["rmse"][3:])
    assert "frames: 1 scored, 0 without valid pixels" in out


def test_folder_json_matches_the_library(tmp_path, capsys):
    gts = {f"{i:04d}": _gt(i) for i in range(4)}
    preds = {name: road_depth(SHAPE, seed=100 + i) for i, name in enumerate(gts)}
    write_depth_folder(tmp_path / "gt", gts, ext=".png")
    write_depth_folder(tmp_path / "pred", preds, ext=".npy")
    record_path = tmp_path / "eval" / "result.json"
    rc = main([
        "eval", "--pred", str(tmp_path / "pred"), "--gt", str(tmp_path / "gt"),
        "--crop", "eigen", "--max-depth", "50", "--json", str(record_path), "--seed", "7",
    ])  # fmt: skip
    assert rc == 0
    record = read_json(record_path)
    assert [f["frame"] for f in record["frames"]] == list(gts)
    expected_frames = []
    for name in gts:
        gt = (np.rint(gts[name].astype(np.float64) * 256) / 256).astype(
            np.float32
        )  # as read back from PNG
        expected_frames.append(compute(preds[name], gt, crop="eigen", max_depth=50.0))
    for row, expected in zip(record["frames"], expected_frames):
        for k in (*METRIC_KEYS, "n_valid"):
            assert row[k] == pytest.approx(expected[k], rel=1e-12)
    expected_agg = aggregate(expected_frames, seed=7)
    assert record["aggregate"]["n_frames"] == 4
    for k in METRIC_KEYS:
        assert record["aggregate"][k] == pytest.approx(expected_agg[k], rel=1e-12)
        assert record["aggregate"][f"{k}_ci"] == pytest.approx(
            list(expected_agg[f"{k}_ci"]), rel=1e-12
        )
    assert record["config"]["crop"] == "eigen" and record["config"]["max_depth"] == 50.0
    assert record["command"][:2] == ["rsd", "eval"] and "--crop" in record["command"]
    out = capsys.readouterr().out
    assert "frames: 4 scored" in out and "95% CI" in out


def test_unmatched_frames_fail_unless_allowed(tmp_path, capsys):
    write_depth_folder(tmp_path / "gt", {"a": _gt(0), "b": _gt(1), "c": _gt(2)}, ext=".png")
    write_depth_folder(tmp_path / "pred", {"a": _gt(0), "b": _gt(1), "z": _gt(2)})
    args = ["eval", "--pred", str(tmp_path / "pred"), "--gt", str(tmp_path / "gt")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "1 frame in --pred" in err and ": z" in err
    assert "1 frame in --gt" in err and ": c" in err
    assert "--allow-unmatched" in err
    assert main([*args, "--allow-unmatched"]) == 0
    captured = capsys.readouterr()
    assert "frames: 2 scored" in captured.out and "skipped" in captured.err


def test_no_common_frames(tmp_path, capsys):
    write_depth_folder(tmp_path / "gt", {"a": _gt(0)})
    write_depth_folder(tmp_path / "pred", {"b": _gt(0)})
    assert (
        main(
            [
                "eval",
                "--pred",
                str(tmp_path / "pred"),
                "--gt",
                str(tmp_path / "gt"),
                "--allow-unmatched",
            ]
        )
        == 2
    )
    assert "no frames to process" in capsys.readouterr().err


def test_mis_sized_frames_name_both_files_and_shapes(tmp_path, capsys):
    write_depth_folder(tmp_path / "gt", {"a": _gt(0), "b": np.ones((30, 40), dtype=np.float32)})
    write_depth_folder(tmp_path / "pred", {"a": _gt(0), "b": np.ones((40, 30), dtype=np.float32)})
    assert main(["eval", "--pred", str(tmp_path / "pred"), "--gt", str(tmp_path / "gt")]) == 2
    err = capsys.readouterr().err
    assert "frame 'b'" in err
    assert str(tmp_path / "pred" / "b.npy") in err and "(40, 30)" in err
    assert str(tmp_path / "gt" / "b.npy") in err and "(30, 40)" in err
    assert "--resize-to-gt" in err


def test_file_against_folder_is_an_error(tmp_path, capsys):
    write_depth(tmp_path / "p.npy", _gt(0))
    (tmp_path / "gt").mkdir()
    assert main(["eval", "--pred", str(tmp_path / "p.npy"), "--gt", str(tmp_path / "gt")]) == 2
    assert "is a file but --gt" in capsys.readouterr().err


def test_missing_and_corrupt_inputs(tmp_path, capsys):
    assert (
        main(["eval", "--pred", str(tmp_path / "none.exr"), "--gt", str(tmp_path / "gt.exr")]) == 2
    )
    assert "none.exr: no such file or folder" in capsys.readouterr().err
    write_depth(tmp_path / "p.png", _gt(0))
    (tmp_path / "gt.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 30)
    assert main(["eval", "--pred", str(tmp_path / "p.png"), "--gt", str(tmp_path / "gt.png")]) == 2
    assert "gt.png" in capsys.readouterr().err


def test_empty_frames_are_reported_and_all_empty_fails(tmp_path, capsys):
    write_depth_folder(tmp_path / "gt", {"a": _gt(0), "b": np.zeros(SHAPE, dtype=np.float32)})
    write_depth_folder(tmp_path / "pred", {"a": _gt(0), "b": _gt(1)})
    args = ["eval", "--pred", str(tmp_path / "pred"), "--gt", str(tmp_path / "gt")]
    with warnings.catch_warnings():
        warnings.simplefilter("error", EmptyFrameWarning)  # the command handles it, never leaks it
        assert main(args) == 0
    captured = capsys.readouterr()
    assert "1 frames have no valid ground-truth pixel and are skipped: b" in captured.err
    assert "frames: 1 scored, 1 without valid pixels" in captured.out
    write_depth(tmp_path / "gt" / "a.npy", np.zeros(SHAPE, dtype=np.float32))
    assert main(args) == 1
    assert "nothing was scored" in capsys.readouterr().err


def test_bad_options(tmp_path, capsys):
    write_depth(tmp_path / "p.npy", _gt(0))
    base = ["eval", "--pred", str(tmp_path / "p.npy"), "--gt", str(tmp_path / "p.npy")]
    assert main([*base, "--min-depth", "5", "--max-depth", "2"]) == 2
    assert "--min-depth" in capsys.readouterr().err
    assert main([*base, "--confidence", "95"]) == 2
    assert "--confidence: 95.0 is outside the allowed range (0, 1)" in capsys.readouterr().err
    assert main([*base, "--n-boot", "0"]) == 2
    assert "--n-boot" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main([*base, "--crop", "kitti"])
    assert exc.value.code == 2
    assert "garg" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--gt", str(tmp_path / "p.npy")])  # the prediction source is required
    assert exc.value.code == 2
    assert "--pred" in capsys.readouterr().err


def test_help_has_an_example(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "example:\n  rsd eval --pred" in out and "--crop" in out


def test_top_level_help_lists_the_commands(capsys):
    # argparse %-formats help strings; a stray "%" breaks `rsd --help` for every command.
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "eval" in out and "calibrate" in out


def test_folder_shows_a_progress_bar_when_asked(tmp_path, capsys, monkeypatch):
    write_depth_folder(tmp_path / "gt", {f"{i}": _gt(i) for i in range(3)})
    monkeypatch.setenv("RSD_PROGRESS", "1")
    assert main(["eval", "--pred", str(tmp_path / "gt"), "--gt", str(tmp_path / "gt")]) == 0
    err = capsys.readouterr().err
    assert "eval: 100%" in err and "3/3" in err
