"""The student on a tiny *rendered* set (Mitsuba): it learns and beats a constant predictor."""

from __future__ import annotations

import numpy as np
import pytest

from rsd import metrics
from rsd.student import drive_samples, evaluate_run, train
from tests.student.conftest import tiny_config

pytestmark = pytest.mark.slow


def test_student_learns_on_rendered_drives(tmp_path) -> None:
    pytest.importorskip("mitsuba")
    from rsd.camera import Camera
    from rsd.datasets.rendered import RenderedDrive, render_drive
    from rsd.scene import load_recipe

    camera = Camera.kitti().scaled(96, 32)
    recipe = load_recipe("urban")
    render_drive(tmp_path / "train", recipe, seed=0, frames=32, camera=camera, spp=4)
    render_drive(tmp_path / "test", recipe, seed=1, frames=8, camera=camera, spp=4)

    samples = drive_samples(tmp_path / "train", "exact")
    assert len(samples) == 32
    run = train(samples, tmp_path / "run", config=tiny_config(epochs=20), threads=1)
    losses = [r["loss"] for r in run.history]
    assert losses[-1] < 0.7 * losses[0]

    result = evaluate_run(tmp_path / "run", tmp_path / "test", gt="exact", crop="none", n_boot=20)
    train_depths = np.concatenate(
        [samples[i].label[samples[i].label > 0] for i in range(len(samples))]
    )
    test = RenderedDrive(tmp_path / "test")
    constant = metrics.aggregate(
        [
            metrics.compute(
                np.full(test.camera.shape, float(train_depths.mean()), np.float32),
                test.read_depth(n),
                crop="none",
            )
            for n in test.frame_names
        ],
        n_boot=20,
    )
    student = result.aggregates["exact"]["abs_rel"]
    print(
        f"rendered: student AbsRel {student:.3f}, constant {constant['abs_rel']:.3f}, losses {losses[0]:.3f} -> {losses[-1]:.3f}"
    )
    # Measured: student ≈ 0.19, constant ≈ 0.92.
    assert student < 0.5 * constant["abs_rel"], (student, constant["abs_rel"])
