"""``rsd calibrate`` through ``rsd.cli.main``: single files, folders, sidecars, every bad input."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from rsd.calib import METHODS, calibrate
from rsd.cli import main
from rsd.io import DepthValueWarning, read_depth, read_json, write_depth
from tests.factories import relative_inverse_depth, road_depth, write_depth_folder

SHAPE = (60, 200)


def _pair(seed: int = 0, *, scale: float = 0.5, shift: float = 0.005):
    depth = road_depth(SHAPE, seed=seed)
    return depth, relative_inverse_depth(depth, scale=scale, shift=shift)


def test_single_file_disparity_recovers_exact_affine_map(tmp_path, capsys):
    depth, rel = _pair()
    write_depth(tmp_path / "metric.exr", depth)
    write_depth(tmp_path / "rel.npy", rel, negative="keep")
    out = tmp_path / "out" / "pseudo.exr"
    rc = main([
        "calibrate", "--metric", str(tmp_path / "metric.exr"), "--relative", str(tmp_path / "rel.npy"),
        "--method", "masked_ransac", "--space", "disparity", "--out", str(out), "--seed", "3",
        "--metric-cap", "1000",  # road_depth reaches 120 m: a metric map without the 80 m cap
    ])  # fmt: skip
    assert rc == 0
    pseudo = read_depth(out)
    valid = depth > 0
    np.testing.assert_allclose(pseudo[valid], depth[valid], rtol=1e-4)
    side = read_json(out.with_suffix(".json"))
    assert side["method"] == "masked_ransac" and side["space"] == "disparity" and side["seed"] == 3
    assert side["scale"] == pytest.approx(0.5, rel=1e-4)
    assert side["shift"] == pytest.approx(0.005, abs=1e-6)
    assert side["inlier_fraction"] == 1.0 and side["fallback"] is False
    assert side["frame"] == "metric" and side["output"] == str(
        out
    )  # single file: named after --metric
    assert side["metric"] == str(tmp_path / "metric.exr") and side["relative"] == str(
        tmp_path / "rel.npy"
    )
    assert "timings" not in side
    assert "calibrated 1 frame with masked_ransac in disparity space" in capsys.readouterr().out


def test_single_file_depth_space_with_negative_relative_values(tmp_path):
    depth = road_depth(SHAPE, seed=1)
    rel = (depth - 30.0) / 4.0  # affine in depth and partly negative: must be kept, not zeroed
    assert (rel < 0).any()
    write_depth(tmp_path / "m.npy", depth)
    write_depth(tmp_path / "r.npy", rel, negative="keep")
    out = tmp_path / "p.npy"
    assert main(["calibrate", "--metric", str(tmp_path / "m.npy"), "--relative", str(tmp_path / "r.npy"),
                 "--method", "mse", "--space", "depth", "--metric-cap", "1000", "--out", str(out)]) == 0  # fmt: skip
    side = read_json(tmp_path / "p.json")
    assert side["scale"] == pytest.approx(4.0, rel=1e-5) and side["shift"] == pytest.approx(
        30.0, rel=1e-5
    )
    assert side["inlier_fraction"] is not None
    pseudo = read_depth(out)
    np.testing.assert_allclose(pseudo[depth > 0], depth[depth > 0], rtol=1e-4)


def test_folder_matches_the_library_and_is_deterministic(tmp_path):
    frames = {f"{i:06d}": _pair(i) for i in range(3)}
    metric_noisy = {}
    for i, (name, (depth, _)) in enumerate(frames.items()):
        noise = np.random.default_rng(i).normal(1.0, 0.05, SHAPE).astype(np.float32)
        metric_noisy[name] = depth * noise
    write_depth_folder(tmp_path / "metric", metric_noisy, ext=".png")
    write_depth_folder(
        tmp_path / "rel", {n: r for n, (_, r) in frames.items()}, ext=".npy", negative="keep"
    )
    args = ["calibrate", "--metric", str(tmp_path / "metric"), "--relative", str(tmp_path / "rel"),
            "--method", "masked_ransac", "--space", "disparity", "--format", "npy"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "out1")]) == 0
    assert main([*args, "--out", str(tmp_path / "out2")]) == 0
    for name in frames:
        metric = read_depth(tmp_path / "metric" / f"{name}.png")
        rel = read_depth(tmp_path / "rel" / f"{name}.npy", negative="keep")
        expected = calibrate(metric, rel, method="masked_ransac", space="disparity", seed=0)
        got = read_depth(tmp_path / "out1" / f"{name}.npy")
        np.testing.assert_array_equal(got, expected.depth)
        side = read_json(tmp_path / "out1" / f"{name}.json")
        assert (
            side["scale"] == expected.scale and side["inlier_fraction"] == expected.inlier_fraction
        )
        for ext in (".npy", ".json"):
            a = (tmp_path / "out1" / f"{name}{ext}").read_bytes()
            b = (tmp_path / "out2" / f"{name}{ext}").read_bytes().replace(b"out2", b"out1")
            assert a == b


def test_folder_png_output_follows_the_kitti_rule(tmp_path):
    depth, rel = _pair(0)
    write_depth_folder(tmp_path / "m", {"a": depth})
    write_depth_folder(tmp_path / "r", {"a": rel}, negative="keep")
    assert main(["calibrate", "--metric", str(tmp_path / "m"), "--relative", str(tmp_path / "r"),
                 "--space", "disparity", "--out", str(tmp_path / "o"), "--format", "png"]) == 0  # fmt: skip
    raw = np.asarray(Image.open(tmp_path / "o" / "a.png"))
    expected = calibrate(depth, rel, space="disparity").depth
    np.testing.assert_array_equal(raw, np.rint(expected.astype(np.float64) * 256).astype(np.uint16))
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["a.json", "a.png"]


def test_default_folder_format_is_exr(tmp_path):
    depth, rel = _pair(0)
    write_depth_folder(tmp_path / "m", {"a": depth})
    write_depth_folder(tmp_path / "r", {"a": rel}, negative="keep")
    assert main(["calibrate", "--metric", str(tmp_path / "m"), "--relative", str(tmp_path / "r"),
                 "--out", str(tmp_path / "o")]) == 0  # fmt: skip
    assert (tmp_path / "o" / "a.exr").is_file() and (tmp_path / "o" / "a.json").is_file()


def test_unmatched_frames_fail_unless_allowed(tmp_path, capsys):
    depth, rel = _pair(0)
    write_depth_folder(tmp_path / "m", {"a": depth, "b": depth, "only_metric": depth})
    write_depth_folder(tmp_path / "r", {"a": rel, "b": rel, "only_rel": rel}, negative="keep")
    args = [
        "calibrate",
        "--metric",
        str(tmp_path / "m"),
        "--relative",
        str(tmp_path / "r"),
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "1 frame in --metric" in err and "only_metric" in err
    assert "1 frame in --relative" in err and "only_rel" in err
    assert not (tmp_path / "o").exists()
    assert main([*args, "--allow-unmatched"]) == 0
    assert sorted(p.stem for p in (tmp_path / "o").glob("*.exr")) == ["a", "b"]
    assert "skipped" in capsys.readouterr().err


def test_mis_sized_frames_name_both_files_and_shapes(tmp_path, capsys):
    write_depth(tmp_path / "m.npy", np.ones((20, 30)))
    write_depth(tmp_path / "r.npy", np.ones((30, 20)))
    assert main(["calibrate", "--metric", str(tmp_path / "m.npy"), "--relative", str(tmp_path / "r.npy"),
                 "--out", str(tmp_path / "o.exr")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert str(tmp_path / "m.npy") in err and "(20, 30)" in err
    assert str(tmp_path / "r.npy") in err and "(30, 20)" in err


def test_bad_out_and_format(tmp_path, capsys):
    depth, rel = _pair(0)
    write_depth(tmp_path / "m.npy", depth)
    write_depth(tmp_path / "r.npy", rel, negative="keep")
    base = ["calibrate", "--metric", str(tmp_path / "m.npy"), "--relative", str(tmp_path / "r.npy")]
    assert main([*base, "--out", str(tmp_path / "o.tif")]) == 2
    assert "expected a depth file name ending in .exr, .png, .npy" in capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "o.exr"), "--format", "png"]) == 2
    assert "--format png does not match" in capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "m.npy")]) == 2
    assert "would overwrite the input" in capsys.readouterr().err
    (tmp_path / "mf").mkdir()
    (tmp_path / "rf").mkdir()
    write_depth(tmp_path / "mf" / "a.npy", depth)
    write_depth(tmp_path / "rf" / "a.npy", rel, negative="keep")
    assert main(["calibrate", "--metric", str(tmp_path / "mf"), "--relative", str(tmp_path / "rf"),
                 "--out", str(tmp_path / "m.npy")]) == 2  # fmt: skip
    assert "expected a folder for folder inputs" in capsys.readouterr().err
    assert main(["calibrate", "--metric", str(tmp_path / "mf"), "--relative", str(tmp_path / "r.npy"),
                 "--out", str(tmp_path / "x")]) == 2  # fmt: skip
    assert "is a folder but --relative" in capsys.readouterr().err


def test_unknown_method_lists_the_registry(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(
            ["calibrate", "--metric", "m", "--relative", "r", "--out", "o.exr", "--method", "magic"]
        )
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "masked_ransac" in err and "baseline" in err


def test_nonfinite_relative_is_an_error_and_nonfinite_metric_a_warning(tmp_path, capsys):
    depth, rel = _pair(0)
    bad_rel = rel.copy()
    bad_rel[5, 5] = np.nan
    np.save(tmp_path / "r_nan.npy", bad_rel)
    write_depth(tmp_path / "m.npy", depth)
    assert main(["calibrate", "--metric", str(tmp_path / "m.npy"), "--relative", str(tmp_path / "r_nan.npy"),
                 "--out", str(tmp_path / "o.exr")]) == 2  # fmt: skip
    assert "r_nan.npy: depth: expected finite values, got 1 NaN/inf" in capsys.readouterr().err
    bad_metric = depth.copy()
    bad_metric[40, 10] = np.inf
    np.save(tmp_path / "m_inf.npy", bad_metric)
    write_depth(tmp_path / "r.npy", rel, negative="keep")
    with pytest.warns(DepthValueWarning, match="m_inf.npy: 1 NaN/inf"):
        assert main(["calibrate", "--metric", str(tmp_path / "m_inf.npy"), "--relative", str(tmp_path / "r.npy"),
                     "--space", "disparity", "--out", str(tmp_path / "o.exr")]) == 0  # fmt: skip
    assert np.isfinite(read_depth(tmp_path / "o.exr")).all()


def test_failed_fit_falls_back_and_is_reported(tmp_path, capsys):
    _, rel = _pair(0)
    write_depth(tmp_path / "m.npy", np.zeros(SHAPE, dtype=np.float32))  # no valid metric pixel
    write_depth(tmp_path / "r.npy", rel, negative="keep")
    assert main(["calibrate", "--metric", str(tmp_path / "m.npy"), "--relative", str(tmp_path / "r.npy"),
                 "--out", str(tmp_path / "o.npy")]) == 0  # fmt: skip
    side = read_json(tmp_path / "o.json")
    assert side["fallback"] is True and side["reason"] and side["scale"] is None
    assert (read_depth(tmp_path / "o.npy") == 0).all()
    assert (
        "1 frame(s) fell back to the metric teacher's map: m (no valid pixels)"
        in capsys.readouterr().err
    )


def test_baseline_copies_the_metric_teacher(tmp_path):
    depth, rel = _pair(0)
    write_depth(tmp_path / "m.npy", depth)
    write_depth(tmp_path / "r.npy", rel, negative="keep")
    assert main(["calibrate", "--metric", str(tmp_path / "m.npy"), "--relative", str(tmp_path / "r.npy"),
                 "--method", "baseline", "--out", str(tmp_path / "o.npy")]) == 0  # fmt: skip
    np.testing.assert_array_equal(read_depth(tmp_path / "o.npy"), depth)
    assert read_json(tmp_path / "o.json")["scale"] is None


def test_help_lists_methods_and_has_an_example(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "example:\n  rsd calibrate --metric" in out
    for name in METHODS.names():
        assert name in out


def test_folder_shows_a_progress_bar_when_asked(tmp_path, capsys, monkeypatch):
    frames = {f"{i}": _pair(i) for i in range(3)}
    write_depth_folder(tmp_path / "m", {n: d for n, (d, _) in frames.items()})
    write_depth_folder(tmp_path / "r", {n: r for n, (_, r) in frames.items()}, negative="keep")
    monkeypatch.setenv("RSD_PROGRESS", "1")
    assert main(["calibrate", "--metric", str(tmp_path / "m"), "--relative", str(tmp_path / "r"),
                 "--method", "masked_mse", "--out", str(tmp_path / "o")]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "calibrate: 100%" in err and "3/3" in err
