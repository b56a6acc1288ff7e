"""The teachers stage over a rendered drive: predict every frame, write predictions and records.

Output (``docs/dataset-layout.md``)::

    DRIVE/teachers/<name>/<run-id>/NNNNNN.exr           prediction, float32 (metres, or relative)
    DRIVE/teachers/<name>/<run-id>/outliers/NNNNNN.png  8-bit mask, 255 = outlier (emulators)
    DRIVE/teachers/<name>/<run-id>/run.json             command, teacher parameters, seed, per frame:
                                                        affine map, outlier counts, draws
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rsd.teachers.base import Teacher, TeacherFrame, teacher_needs

__all__ = ["default_run_id", "run_teacher"]


def default_run_id(teacher: Teacher, seed: int) -> str:
    """``<preset-or-name>-<8 hex of the parameters and seed>``: the same settings, the same folder."""
    params = teacher.params()
    digest = hashlib.sha1(
        json.dumps({"params": params, "seed": seed}, sort_keys=True, default=str).encode()
    ).hexdigest()[:8]
    label = str(params.get("preset") or teacher.name)
    return f"{re.sub(r'[^A-Za-z0-9._-]+', '-', label)}-{digest}"


def run_teacher(
    drive: Any,
    teacher: Teacher,
    *,
    seed: int = 0,
    run_id: str | None = None,
    frames: Sequence[int] | None = None,
    batch_size: int = 4,
    command: str | None = None,
    wrap: Callable[[Sequence[Any]], Any] | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Run ``teacher`` on frames of a :class:`rsd.datasets.rendered.RenderedDrive`.

    Returns the run folder and its ``run.json`` record. ``wrap`` may wrap the batches' frame
    indices (a progress bar).
    """
    from rsd import __version__
    from rsd.io import write_depth, write_json_atomic, write_labels

    run_id = run_id or default_run_id(teacher, seed)
    out = Path(drive.path) / "teachers" / teacher.name / run_id
    indices = list(range(len(drive.frame_names))) if frames is None else list(frames)
    needs = teacher_needs(teacher)
    per_frame: dict[str, Any] = {}
    batches = [indices[i : i + batch_size] for i in range(0, len(indices), batch_size)]
    for batch in wrap(batches) if wrap else batches:
        inputs = [TeacherFrame.read(drive, i, needs) for i in batch]
        for frame, result in zip(inputs, teacher.predict_batch(inputs, seed=seed)):
            write_depth(out / f"{frame.name}.exr", result.prediction, negative="keep")
            if result.outliers is not None:
                write_labels(
                    out / "outliers" / f"{frame.name}.png", result.outliers.astype(np.uint8) * 255
                )
            per_frame[frame.name] = {
                "kind": result.kind,
                "space": result.space,
                "affine": result.affine.to_dict() if result.affine else None,
                "info": result.info,
            }
    record = {
        "teacher": teacher.name,
        "run_id": run_id,
        "kind": teacher.kind,
        "seed": seed,
        "command": command,
        "params": teacher.params(),
        "rsd": __version__,
        "frames": per_frame,
    }
    path = out / "run.json"
    if path.is_file():
        from rsd.io import read_json

        old = read_json(path)
        if (
            old.get("params") == json.loads(json.dumps(record["params"], default=str))
            and old.get("seed") == seed
        ):
            record["frames"] = {**old.get("frames", {}), **per_frame}
    write_json_atomic(path, record)
    return out, record
