"""The bad-input matrix of issue 16 through ``rsd.cli.main``: every case ends as one line
``rsd CMD: error: ...`` with exit status 2 — no traceback, no output file left behind."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rsd.cli import main
from rsd.io import write_depth
from tests.factories import relative_inverse_depth, road_depth

SHAPE = (30, 80)


@pytest.fixture
def inputs(tmp_path: Path) -> Path:
    """metric.exr / relative.npy / gt.png of one frame, and a results store-less folder."""
    depth = road_depth(SHAPE, seed=0)
    write_depth(tmp_path / "metric.exr", depth)
    write_depth(tmp_path / "gt.png", depth)
    write_depth(
        tmp_path / "relative.npy",
        relative_inverse_depth(depth, scale=0.5, shift=0.005),
        negative="keep",
    )
    np.save(tmp_path / "empty.npy", np.zeros((0, 0), np.float32))
    (tmp_path / "a-file").write_text("not a folder")
    (tmp_path / "a-folder").mkdir()
    return tmp_path


def _eval(d: Path, *extra: str) -> list[str]:
    return ["eval", "--pred", str(d / "metric.exr"), "--gt", str(d / "gt.png"), *extra]


def _calibrate(
    d: Path, *extra: str, metric: str = "metric.exr", relative: str = "relative.npy"
) -> list[str]:
    return [
        "calibrate",
        "--metric",
        str(d / metric),
        "--relative",
        str(d / relative),
        "--method",
        "mse",
        *extra,
    ]


def _train(d: Path, *extra: str) -> list[str]:
    return [
        "train",
        "--dataset",
        str(d / "drive"),
        "--labels",
        "exact",
        "--out",
        str(d / "run"),
        *extra,
    ]


# (case id, argv builder, the output paths that must not exist afterwards, message fragment)
CASES: list[tuple[str, Callable[[Path], list[str]], tuple[str, ...], str]] = [
    (
        "eval --json is a folder",
        lambda d: _eval(d, "--json", str(d / "a-folder")),
        (),
        "is a folder",
    ),
    (
        "eval --json below a file",
        lambda d: _eval(d, "--json", str(d / "a-file" / "x.json")),
        (),
        "not a folder",
    ),
    (
        "eval --seed -1",
        lambda d: _eval(d, "--seed", "-1", "--json", str(d / "e.json")),
        ("e.json",),
        "--seed",
    ),
    ("eval --n-boot 1e9", lambda d: _eval(d, "--n-boot", "1000000000"), (), "RSD_MAX_N_BOOT"),
    (
        "calibrate --out is a folder",
        lambda d: _calibrate(d, "--out", str(d / "a-folder")),
        (),
        "a-folder",
    ),
    (
        "calibrate --out below a file",
        lambda d: _calibrate(d, "--out", str(d / "a-file" / "c.exr")),
        (),
        "not a folder",
    ),
    (
        "calibrate --seed -1",
        lambda d: _calibrate(d, "--seed", "-1", "--out", str(d / "c.exr")),
        ("c.exr", "c.json"),
        "--seed",
    ),
    (
        "calibrate --iterations 1e9",
        lambda d: _calibrate(d, "--iterations", "1000000000", "--out", str(d / "c.exr")),
        ("c.exr",),
        "RSD_MAX_ITERATIONS",
    ),
    (
        "calibrate 0x0 inputs",
        lambda d: _calibrate(
            d, "--out", str(d / "c.npy"), metric="empty.npy", relative="empty.npy"
        ),
        ("c.npy", "c.json"),
        "non-empty",
    ),
    (
        "render --out is a file",
        lambda d: ["render", "--frames", "1", "--size", "64x24", "--out", str(d / "a-file")],
        (),
        "a-file",
    ),
    (
        "render --path-length -2",
        lambda d: [
            "render",
            "--integrator",
            "path",
            "--path-length",
            "-2",
            "--frames",
            "1",
            "--size",
            "64x24",
            "--out",
            str(d / "drive"),
        ],
        ("drive",),
        "--path-length",
    ),
    (
        "render --size 100000x100000",
        lambda d: ["render", "--size", "100000x100000", "--out", str(d / "drive")],
        ("drive",),
        "RSD_MAX_SIDE",
    ),
    (
        "train --out is a file",
        lambda d: ["train", "--dataset", str(d), "--labels", "exact", "--out", str(d / "a-file")],
        (),
        "a-file",
    ),
    ("train --seed -1", lambda d: _train(d, "--seed", "-1"), ("run",), "--seed"),
    ("train --threads 0", lambda d: _train(d, "--threads", "0"), ("run",), "--threads"),
    ("train --device bogus", lambda d: _train(d, "--device", "bogus"), ("run",), "unknown device"),
    ("train --device cuda:7", lambda d: _train(d, "--device", "cuda:7"), ("run",), "cuda:7"),
    (
        "train --epochs 1e9",
        lambda d: _train(d, "--epochs", "1000000000"),
        ("run",),
        "RSD_MAX_EPOCHS",
    ),
    ("train --resume without a checkpoint", lambda d: _train(d, "--resume"), ("run",), "last.pt"),
    (
        "report of an empty file",
        lambda d: ["report", str(d / "gt.png"), "--out", str(d / "rep")],
        ("rep",),
        "results store",
    ),
    (
        "bench run --results is a file",
        lambda d: [
            "bench",
            "run",
            str(Path(__file__).parents[1] / "bench" / "suites" / "tiny.toml"),
            "--results",
            str(d / "a-file"),
            "--no-report",
        ],
        (),
        "a-file",
    ),
    (
        "bench run --workers -2",
        lambda d: [
            "bench",
            "run",
            str(Path(__file__).parents[1] / "bench" / "suites" / "tiny.toml"),
            "--workers",
            "-2",
            "--results",
            str(d / "res"),
        ],
        ("res",),
        "--workers",
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_leaves_nothing(
    inputs: Path, case, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    name, argv, must_not_exist, fragment = case
    before = {p: p.stat().st_size for p in inputs.rglob("*") if p.is_file()}
    rc = main(argv(inputs))
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    command = argv(inputs)[0]
    lines = [ln for ln in err.splitlines() if ln.startswith(f"rsd {command}: error:")]
    assert len(lines) == 1 and fragment in lines[0], err
    for rel in must_not_exist:
        assert not (inputs / rel).exists(), f"{name}: left {rel}"
    after = {p: p.stat().st_size for p in inputs.rglob("*") if p.is_file()}
    assert after == before, f"{name}: files changed: {set(after) ^ set(before)}"


def test_full_disk_calibrate_and_eval_leave_nothing(
    inputs: Path, full_disk: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(_calibrate(inputs, "--out", str(full_disk / "c.exr"))) == 2
    assert main(_eval(inputs, "--json", str(full_disk / "e.json"))) == 2
    err = capsys.readouterr().err
    assert err.count("disk full") == 2 and "Traceback" not in err
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler"]


def test_read_only_outputs(
    inputs: Path, readonly_fs: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(_calibrate(inputs, "--out", str(readonly_fs / "c.exr"))) == 2
    assert main(_eval(inputs, "--json", str(readonly_fs / "e.json"))) == 2
    err = capsys.readouterr().err
    assert err.count("read-only file system") == 2 and "Traceback" not in err


def test_warnings_are_one_line(inputs: Path, capfd: pytest.CaptureFixture[str]) -> None:
    depth = road_depth(SHAPE, seed=0)
    depth[0, :3] = np.nan
    np.save(inputs / "nan.npy", depth)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])}
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "rsd.cli",
            "eval",
            "--pred",
            str(inputs / "nan.npy"),
            "--gt",
            str(inputs / "gt.png"),
            "--n-boot",
            "10",
        ],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    warn = [ln for ln in done.stderr.splitlines() if "NaN/inf" in ln]
    assert warn and all(ln.startswith("rsd: warning: ") for ln in warn), done.stderr
    assert "read_depth(" not in done.stderr and ".py:" not in done.stderr


def test_debug_shows_the_traceback(inputs: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])}
    argv = [sys.executable, "-m", "rsd.cli", *_eval(inputs, "--json", str(inputs / "a-folder"))]
    quiet = subprocess.run(argv, capture_output=True, text=True, env=env, check=False)
    loud = subprocess.run(
        argv, capture_output=True, text=True, env={**env, "RSD_DEBUG": "1"}, check=False
    )
    assert quiet.returncode == loud.returncode == 2
    assert "Traceback" not in quiet.stderr and "Traceback" in loud.stderr
    for where in ("before", "after"):
        words = ["--debug", *argv[3:]] if where == "before" else [*argv[3:], "--debug"]
        flag = subprocess.run(
            [sys.executable, "-m", "rsd.cli", *words],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
        assert flag.returncode == 2 and "Traceback" in flag.stderr, (where, flag.stderr)


@pytest.mark.parametrize("frames_done, kept", [(0, False), (1, True)])
def test_failed_render_removes_its_new_folder_unless_frames_are_done(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    frames_done: int,
    kept: bool,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import rsd.datasets.rendered as rendered
    from rsd._validate import RsdInputError

    def failing_render(out, recipe, **kwargs):  # type: ignore[no-untyped-def]
        Path(out, "rgb").mkdir(parents=True)
        (Path(out) / "dataset.json").write_text("{}")  # what a render writes before its frames
        for i in range(frames_done):
            (Path(out) / "rgb" / f"{i:06d}.png").write_bytes(b"frame")
        raise RsdInputError("emulated failure inside the renderer")

    monkeypatch.setattr(rendered, "render_drive", failing_render)
    out = tmp_path / "drive"
    assert main(["render", "--frames", "2", "--size", "64x24", "--out", str(out)]) == 2
    assert "rsd render: error: emulated failure" in capsys.readouterr().err
    # Nothing finished: no leftover that would make the next render into it refuse. A finished
    # frame is kept: the rerun resumes from it.
    assert out.exists() is kept
