"""Evaluation against several ground truths side by side, and of a run on rendered drives."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rsd import metrics
from rsd._validate import RsdInputError
from rsd.student import (
    StudentConfig,
    build_student,
    evaluate,
    evaluate_run,
    iter_run_predictions,
    load_student,
    predict,
    train,
)
from tests.factories import sparse_lidar
from tests.student.conftest import as_samples, tiny_config, write_drive


def test_rows_and_aggregates_match_rsd_metrics(
    heldout_frames: list, monkeypatch: pytest.MonkeyPatch
) -> None:
    import rsd.student.evaluation as evaluation

    seen: list[list[np.ndarray]] = []

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        out = predict(*args, **kwargs)
        seen.append([np.array(x, copy=True) for x in out])
        return out

    monkeypatch.setattr(evaluation, "predict", spy)
    model = build_student(
        StudentConfig(base_width=8, max_width=16, levels=2, input_height=32, input_width=96)
    )
    images = [rgb for rgb, _ in heldout_frames[:4]]
    exact = [d for _, d in heldout_frames[:4]]
    lidar = [sparse_lidar(d, density=0.2, seed=i) for i, d in enumerate(exact)]
    result = evaluate(model, images, {"exact": exact, "lidar": lidar}, crop="none", n_boot=20)
    assert len(result.rows) == 8 and {r["gt"] for r in result.rows} == {"exact", "lidar"}
    assert list(result.aggregates) == ["exact", "lidar"]
    # Rows equal rsd.metrics on the predictions evaluate made. Untrained, the student predicts
    # about init_depth = 10 m everywhere, but not bit-exactly: in some full pytest-xdist runs the
    # first batch of a fresh model came out ~7e-5 relative off while the same call moments later
    # gave exactly 10 (cause not found; see the closing note of issue 8).
    assert len(seen) == 1
    for row, pred, gt in zip(result.rows[:4], seen[0], exact):
        np.testing.assert_allclose(pred, 10.0, rtol=1e-3)
        expected = metrics.compute(pred, gt, crop="none")
        assert row["abs_rel"] == pytest.approx(expected["abs_rel"], rel=1e-12)
        assert row["n_valid"] == expected["n_valid"]
    assert result.aggregates["lidar"]["n_valid"] < result.aggregates["exact"]["n_valid"]
    table = result.table()
    assert "| exact | 4 |" in table and "| lidar | 4 |" in table
    json.dumps(result.to_dict())


def test_bad_evaluation_input(heldout_frames: list) -> None:
    model = build_student(StudentConfig(base_width=8, max_width=16, levels=2))
    images = [rgb for rgb, _ in heldout_frames[:2]]
    with pytest.raises(RsdInputError, match=r"gts\['exact'\]: expected 2 depth maps"):
        evaluate(model, images, {"exact": [heldout_frames[0][1]]})
    with pytest.raises(RsdInputError, match=r"frame 1: expected shape \(32, 96\)"):
        evaluate(model, images, {"exact": [heldout_frames[0][1], np.ones((5, 5), np.float32)]})
    with pytest.raises(RsdInputError, match="at least one ground truth"):
        evaluate(model, images, {})
    with pytest.raises(RsdInputError, match="crop"):
        evaluate(model, images, {"exact": [d for _, d in heldout_frames[:2]]}, crop="square")


def test_evaluate_run_on_held_out_drives(
    tmp_path, train_frames: list, heldout_frames: list
) -> None:
    run = train(
        as_samples(train_frames[:16]), tmp_path / "run", config=tiny_config(epochs=2), threads=1
    )
    drive_a = write_drive(tmp_path / "drive_a", heldout_frames[:3], seed=10)
    drive_b = write_drive(tmp_path / "drive_b", heldout_frames[3:5], seed=20)
    out = tmp_path / "eval.json"
    result = evaluate_run(
        tmp_path / "run", [drive_a, drive_b], gt="both", crop="none", out=out, n_boot=20
    )
    assert (
        result.aggregates["exact"]["n_frames"] == 5 and result.aggregates["lidar"]["n_frames"] == 5
    )
    assert [r["frame"] for r in result.rows[:5]] == [
        "drive_a/000000",
        "drive_a/000001",
        "drive_a/000002",
        "drive_b/000000",
        "drive_b/000001",
    ]
    # Same numbers as predicting by hand and scoring with rsd.metrics.
    pred = predict(run.model, heldout_frames[0][0])
    expected = metrics.compute(pred, heldout_frames[0][1], crop="none")
    assert result.rows[0]["abs_rel"] == pytest.approx(expected["abs_rel"], rel=1e-5)
    saved = json.loads(out.read_text())
    assert saved["config"]["drives"] == [str(drive_a), str(drive_b)] and len(saved["rows"]) == 10
    only_exact = evaluate_run(tmp_path / "run", drive_a, gt="exact", crop="none", n_boot=20)
    assert list(only_exact.aggregates) == ["exact"]
    with pytest.raises(RsdInputError, match="gt"):
        evaluate_run(tmp_path / "run", drive_a, gt="radar")
    with pytest.raises(
        RsdInputError, match=r"lidar[/\\]annotated: expected the drive's 'lidar' ground truth"
    ):
        evaluate_run(tmp_path / "run", drive_a, gt="lidar", lidar_mode="annotated")
    with pytest.raises(RsdInputError, match="frame 000009 lacks rgb"):
        evaluate_run(tmp_path / "run", drive_a, gt="exact", frames=["000009"])


def test_iter_run_predictions_yields_eval_tuples(
    tmp_path, train_frames: list, heldout_frames: list
) -> None:
    train(as_samples(train_frames[:8]), tmp_path / "run", config=tiny_config(epochs=1), threads=1)
    drive = write_drive(tmp_path / "drive", heldout_frames[:3])
    items = list(iter_run_predictions(tmp_path / "run", drive, gt="lidar", batch_size=2))
    assert [name for name, *_ in items] == ["drive/000000", "drive/000001", "drive/000002"]
    _, model_file, pred, gt_path, gt = items[2]
    assert (
        model_file == tmp_path / "run" / "model.pt"
        and gt_path == drive / "lidar" / "raw" / "000002.png"
    )
    assert pred.shape == gt.shape == (32, 96)
    np.testing.assert_allclose(
        pred, predict(load_student(tmp_path / "run"), heldout_frames[2][0]), rtol=1e-5
    )
    with pytest.raises(RsdInputError, match="expected one ground truth"):
        next(iter_run_predictions(tmp_path / "run", drive, gt="both"))
