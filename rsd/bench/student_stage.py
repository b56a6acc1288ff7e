"""The student stage: train a student on a suite's labels and score it on the test frames."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rsd.bench._stage_io import Rows
from rsd.bench._stage_io import artifact_row as _artifact
from rsd.bench._stage_io import load_npy as _load
from rsd.bench._stage_io import rendered_drive as _drive
from rsd.bench._stage_io import save_npy as _save
from rsd.bench.scoring import ground_truths, score_prediction
from rsd.bench.tasks import StageContext
from rsd.results import names

__all__ = ["student_config", "student_row", "torch_threads", "train_student"]


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """torch's CPU thread count set to ``threads`` inside the block (a suite's student threads)."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def train_student(ctx: StageContext) -> Rows:
    """Train a student on the train frames' labels (resuming from its checkpoint) and score it on
    the test frames against every ground truth; its predictions on the preview test frames
    (``params["previews"]``) are artifacts of kind ``student:<label source>:<space>``."""
    p = ctx.params
    with torch_threads(p["threads"]):  # training and prediction: the suite's thread count
        return _train_and_score(ctx, p)


def _train_and_score(ctx: StageContext, p: Mapping[str, Any]) -> Rows:
    from rsd.student.data import StudentSample
    from rsd.student.prediction import predict
    from rsd.student.training import train

    drives = {(r, s): _drive(path) for (r, s), path in zip(p["drives"], ctx.inputs("renders"))}
    labels = ctx.inputs("labels") if "labels" in ctx.spec.input_dirs else None
    samples = []
    for j, (recipe, seed, index, frame_id) in enumerate(p["train"]):
        drive = drives[(recipe, seed)]
        label = (
            drive.read_depth(index)
            if labels is None
            else _load(labels[j] / p.get("label_file", "label.npy"))
        )
        samples.append(
            StudentSample(
                rgb=drive.read_rgb(index), label=np.asarray(label, np.float32), name=frame_id
            )
        )
    start = time.perf_counter()
    result = train(
        samples, ctx.out / "run", config=student_config(p), resume=True, show_progress=False,
        threads=p["threads"], data_description={"label_source": p["label_source"], "frames": len(samples)},
    )  # fmt: skip
    train_s = time.perf_counter() - start
    sensors = ctx.inputs("sensors") if "sensors" in ctx.spec.input_dirs else []
    metrics: list[dict[str, Any]] = []
    artifacts: list[dict[str, Any]] = []
    previews = set(p.get("previews", ()))
    for j, (recipe, seed, index, frame_id) in enumerate(p["test"]):
        drive = drives[(recipe, seed)]
        pred = predict(result.model, drive.read_rgb(index))
        if frame_id in previews:  # the report's Fig. 3-style panel: the student's prediction
            relative = f"predictions/{j:06d}.npy"
            (ctx.out / "predictions").mkdir(parents=True, exist_ok=True)
            _save(ctx.out / relative, np.asarray(pred, dtype=np.float32))
            kind = f"student:{p['label_source']}:{p['space']}"
            artifacts.append(
                _artifact(ctx, frame_id, kind, relative, (p["outlier_model"], p["outlier_rate"]))
            )
        gts = ground_truths(drive, index, p["gt"], sensors[j : j + 1])
        identity = {
            "frame_id": frame_id, "subject": "student", "method": p["label_source"], "space": p["space"],
            "fit_region": p.get("fit_region", "-"),
            "outlier_model": p["outlier_model"], "outlier_rate": p["outlier_rate"],
        }  # fmt: skip
        metrics += score_prediction(
            np.asarray(pred), gts, drive.read_semantics(index), identity=identity, params=p
        )
    _drop_train_states(ctx.out / "run")
    return {
        "students": [student_row(ctx, result.model, n_train=len(samples), train_s=train_s)],
        "metrics": metrics, "artifacts": artifacts,
    }  # fmt: skip


def _drop_train_states(run: Path) -> None:
    """Delete a finished run's training states (``last.pt``, ``best.pt``: weights + optimizer, 3×
    ``model.pt``): a done cache entry is never resumed, and the report reads ``model.pt`` only."""
    if (run / "model.pt").is_file():
        for name in ("last.pt", "best.pt"):
            (run / name).unlink(missing_ok=True)


def student_config(p: Mapping[str, Any]) -> Any:
    """The :class:`~rsd.student.config.TrainConfig` of a student task: its preset, overrides and
    seed (the suite's derived seed, unless ``[student] params`` sets ``seed`` for every student)."""
    from rsd.student.config import get_preset

    overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in p["overrides"].items()}
    overrides.setdefault("seed", p["seed"])
    return get_preset(p["preset"]).with_overrides(**overrides)


def student_row(
    ctx: StageContext, model: Any, *, n_train: int, train_s: float, dataset: str = "synthetic"
) -> dict[str, Any]:
    """The ``students`` row of a trained student task (``dataset``: the frames it trained on)."""
    from rsd.student.model import count_parameters

    p = ctx.params
    return {
        "student_id": names.student_id(p["label_source"], p["space"], p["preset"], dataset=dataset), "dataset": dataset,
        "label_source": p["label_source"],
        "space": p["space"], "preset": p["preset"], "status": "done", "train_s": train_s,
        "n_train": n_train, "n_params": count_parameters(model), "run_dir": ctx.artifact_path("run"),
        "error": None,
    }  # fmt: skip
