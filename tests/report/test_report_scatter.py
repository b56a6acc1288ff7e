"""The calibration scatter (issue 17): drawn from ``scatter:<method>:<space>`` artifacts."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np

from rsd.bench.stages import scatter_sample
from rsd.calib import calibrate
from rsd.report import build_report
from tests.factories import make_results_store

FRAME = "urban/s7/f000000"


def _with_scatter(store: Path, *, readable: bool = True) -> Path:
    """Add a depth-space masked_ransac scatter of a known affine map (s = 2, t = 3) to ``store``."""
    rng = np.random.default_rng(0)
    relative = rng.uniform(1.0, 10.0, size=(40, 60)).astype(np.float32)
    metric = (2.0 * relative + 3.0).astype(np.float32)
    metric[rng.random(metric.shape) < 0.1] += 5.0  # outliers
    result = calibrate(
        metric, relative, method="masked_ransac", space="depth", seed=0, iterations=50
    )
    sample = scatter_sample(
        metric, relative, result, {"space": "depth", "scale": 2.0, "shift": 3.0}, seed=1
    )
    assert sample["metric"].size == 2400 and abs(float(sample["scale"]) - 2.0) < 1e-3
    assert (
        sample["inlier"].sum() / sample["support"].sum() == result.inlier_fraction < 1.0
    )  # outliers flagged
    assert 0 < sample["support"].sum() < sample["metric"].size  # a percentile support
    path = store / "artifacts" / "scatter.npz"
    if readable:
        np.savez_compressed(path, **sample)
    else:
        path.write_bytes(b"not an npz")
    with sqlite3.connect(store / "results.sqlite") as conn:
        conn.execute(
            "INSERT INTO artifacts (frame_id, kind, outlier_model, outlier_rate, path) VALUES (?, ?, 'none', 0, ?)",
            (FRAME, "scatter:masked_ransac:depth", "artifacts/scatter.npz"),
        )
    return store


def _store(tmp_path: Path) -> Path:
    return make_results_store(
        tmp_path / "r",
        outlier_models=(),
        artifact_frames=1,
        students=(),
        methods=("baseline", "masked_ransac"),
        spaces=("depth",),
    )


def test_scatter_figure_from_the_artifact(tmp_path: Path) -> None:
    out = build_report(_with_scatter(_store(tmp_path)), tmp_path / "out")
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "figures/scatter.png" in md and "Calibration scatter of masked_ransac" in md
    assert (out / "figures" / "scatter.png").is_file()
    svg = (out / "figures" / "scatter.svg").read_text(encoding="utf-8")
    assert "metric teacher depth (m)" in svg and "relative teacher (no unit)" in svg


def test_no_scatter_artifact_and_an_unreadable_one_are_said(tmp_path: Path) -> None:
    out = build_report(_store(tmp_path), tmp_path / "out")
    assert "no calibration-scatter artifacts" in (out / "report.md").read_text(encoding="utf-8")
    out = build_report(_with_scatter(_store(tmp_path / "b"), readable=False), tmp_path / "out2")
    md = (out / "report.md").read_text(encoding="utf-8")
    assert f"`{FRAME}` masked_ransac (depth): unreadable (scatter.npz" in md
    assert not (out / "figures" / "scatter.png").exists()
