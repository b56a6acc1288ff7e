"""The presets' figures (docs/noise.md), reproduced on rendered default-recipe frames (slow) and,
as a fast sanity band, on the synthetic street of tests/factories.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsd.calib import fit_scale_shift
from rsd.metrics import aggregate, compute
from rsd.teachers import create
from rsd.teachers.base import TeacherFrame


def _metric_figures(depths: list[np.ndarray], draws: int = 2) -> dict[str, float]:
    t = create("metric-emulator", preset="kitti-vkitti2")
    rows = [
        compute(t.predict(TeacherFrame(f"{i:06d}", i, depth=d), seed=k).prediction, d)
        for i, d in enumerate(depths)
        for k in range(draws)
    ]
    agg = aggregate(rows, n_boot=1)
    return {k: float(agg[k]) for k in ("d1", "abs_rel", "rmse", "rmse_log")}


def _relative_figures(depths: list[np.ndarray], draws: int = 2) -> dict[str, float]:
    """Least-squares alignment in disparity on valid pixels, as relative-depth papers score."""
    t = create("relative-emulator", preset="depth-anything-v2-large")
    rows = []
    for i, d in enumerate(depths):
        for k in range(draws):
            rel = t.predict(TeacherFrame(f"{i:06d}", i, depth=d), seed=k).prediction.astype(
                np.float64
            )
            valid = (d > 1e-3) & (d < 80)
            fit = fit_scale_shift(rel[valid], 1.0 / d[valid], estimator="lsq")
            disp = fit.scale * rel + fit.shift
            rows.append(compute(np.where(disp > 0, 1 / np.maximum(disp, 1e-6), 80.0), d))
    agg = aggregate(rows, n_boot=1)
    return {k: float(agg[k]) for k in ("d1", "abs_rel", "rmse", "rmse_log")}


def test_presets_on_the_synthetic_street_stay_in_their_bands(small_street: tuple) -> None:  # type: ignore[type-arg]
    # Synthetic frames only: a sanity band, not the fitted figures (those need renders, below).
    _, _, _, depths, _ = small_street
    metric = _metric_figures(depths)
    relative = _relative_figures(depths)
    assert 0.10 < metric["abs_rel"] < 0.25 and 0.6 < metric["d1"] < 0.9
    assert 0.03 < relative["abs_rel"] < 0.12 and 0.9 < relative["d1"] < 0.99
    assert relative["abs_rel"] < 0.7 * metric["abs_rel"]  # the relative teacher is the sharper one


@pytest.mark.slow
def test_presets_reproduce_their_figures_on_default_recipe_renders(tmp_path: Path) -> None:
    from rsd.camera import Camera
    from rsd.datasets.rendered import RenderedDrive, render_drive
    from rsd.scene.recipe import load_recipe

    depths = []
    for recipe in ("urban", "residential", "highway"):
        for seed in (0, 1):
            folder = tmp_path / f"{recipe}{seed}"
            render_drive(
                folder,
                load_recipe(recipe),
                seed=seed,
                frames=2,
                camera=Camera.kitti(621, 188),
                spp=1,
            )
            drive = RenderedDrive(folder)
            depths += [drive.read_depth(n) for n in drive.frame_names]
    metric = _metric_figures(depths)
    relative = _relative_figures(depths)
    # Measured (docs/noise.md): metric d1 0.779 AbsRel 0.173 RMSE 4.06 RMSE log 0.201 on the fit
    # frames of bench/validate_paper.py (Table 2: 0.773, 0.171, 4.406, 0.199); relative d1 0.953 AbsRel 0.074 (DAv2-Large:
    # 0.946, 0.074). These frames are 2 per drive, so the tolerances allow for fewer frames.
    assert metric["abs_rel"] == pytest.approx(0.171, abs=0.03)
    assert metric["rmse"] == pytest.approx(4.406, abs=1.2)
    assert metric["rmse_log"] == pytest.approx(0.199, abs=0.03)
    assert metric["d1"] == pytest.approx(0.773, abs=0.08)
    assert relative["abs_rel"] == pytest.approx(0.074, abs=0.015)
    assert relative["d1"] == pytest.approx(0.946, abs=0.025)
