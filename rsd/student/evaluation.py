"""Scoring a student on held-out frames against several ground truths, side by side.

The paper scores its student against KITTI's LiDAR ground truth; on rendered drives rsd has both
the exact depth and an emulated LiDAR scan of the same frames, so it reports both: the first says
how good the student is, the second how a KITTI-style benchmark would see it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from rsd import io, metrics
from rsd._validate import RsdInputError, check_choice
from rsd.student.checkpoint import load_student, resolve_model_file
from rsd.student.data import StudentSample
from rsd.student.prediction import predict
from rsd.student.targets import drive_frame_names

__all__ = [
    "GT_SOURCES",
    "StudentEvaluation",
    "drive_ground_truth",
    "evaluate",
    "evaluate_run",
    "iter_run_predictions",
]


@dataclass
class StudentEvaluation:
    """Per-frame rows and per-ground-truth aggregates of a student evaluation.

    ``rows``: one dict per (frame, ground truth) with ``frame``, ``gt`` and every key of
    :func:`rsd.metrics.compute`. ``aggregates``: ground-truth name → :func:`rsd.metrics.aggregate`.
    """

    rows: list[dict[str, Any]]
    aggregates: dict[str, dict[str, Any]]
    config: dict[str, Any] = field(default_factory=dict)

    def table(
        self, keys: Sequence[str] = ("abs_rel", "sq_rel", "rmse", "rmse_log", "d1", "d2", "d3")
    ) -> str:
        """A Markdown table, one row per ground truth, columns = ``keys`` (means over frames)."""
        head = "| gt | frames | " + " | ".join(keys) + " |"
        sep = "|---|---:|" + "---:|" * len(keys)
        lines = [head, sep]
        for name, agg in self.aggregates.items():
            vals = " | ".join(f"{agg[k]:.4f}" if not math.isnan(agg[k]) else "nan" for k in keys)
            lines.append(f"| {name} | {agg['n_frames']} | {vals} |")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {"config": self.config, "rows": self.rows, "aggregates": self.aggregates}


def _as_model(model_or_run: nn.Module | str | Path, device: str | torch.device | None) -> nn.Module:
    if isinstance(model_or_run, nn.Module):
        return model_or_run
    return load_student(model_or_run, device=device or "cpu")


def evaluate(
    model_or_run: nn.Module | str | Path,
    images: Sequence[NDArray[np.uint8] | StudentSample],
    gts: Mapping[str, Sequence[NDArray[np.floating]]],
    *,
    names: Sequence[str] | None = None,
    crop: str = "garg",
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    batch_size: int = 8,
    device: str | torch.device | None = None,
    n_boot: int = 1000,
    seed: int = 0,
) -> StudentEvaluation:
    """Predict each frame with the student and score it against every ground truth.

    Parameters
    ----------
    model_or_run : nn.Module, or path of a run folder or ``.pt`` file
        The student (see :func:`rsd.student.load_student`).
    images : sequence of ndarray (H, W, 3) uint8, or of StudentSample (its ``rgb`` is used)
        Held-out frames.
    gts : mapping of str to sequence of ndarray (H, W), float32, metres, 0 = invalid
        Ground-truth name (e.g. ``"exact"``, ``"lidar"``) → one depth map per frame.
    names : sequence of str, optional
        Frame names for the rows (default ``"0"``, ``"1"``, ...).
    crop, min_depth, max_depth
        Evaluation protocol, as :func:`rsd.metrics.compute`.
    n_boot, seed
        Bootstrap of the aggregate intervals, as :func:`rsd.metrics.aggregate`.

    Returns
    -------
    StudentEvaluation
    """
    check_choice(crop, metrics.CROPS, name="crop")
    frames = [im.rgb if isinstance(im, StudentSample) else im for im in images]
    if not frames:
        raise RsdInputError("images: expected at least one held-out frame, got none")
    if not gts:
        raise RsdInputError(
            "gts: expected at least one ground truth (e.g. 'exact', 'lidar'), got none"
        )
    frame_names = (
        [str(n) for n in names] if names is not None else [str(i) for i in range(len(frames))]
    )
    if len(frame_names) != len(frames):
        raise RsdInputError(
            f"names: expected {len(frames)} names (one per frame), got {len(frame_names)}"
        )
    for gt_name, maps in gts.items():
        if len(maps) != len(frames):
            raise RsdInputError(
                f"gts[{gt_name!r}]: expected {len(frames)} depth maps (one per frame), got {len(maps)}"
            )
    model = _as_model(model_or_run, device)
    preds = predict(model, list(frames), batch_size=batch_size, device=device)
    rows: list[dict[str, Any]] = []
    aggregates: dict[str, dict[str, Any]] = {}
    for gt_name, maps in gts.items():
        per_frame = []
        for name, pred, gt in zip(frame_names, preds, maps):
            gt_arr = np.asarray(gt)
            if gt_arr.shape != pred.shape:
                raise RsdInputError(
                    f"gts[{gt_name!r}] frame {name}: expected shape {pred.shape} (the frame's H, W), "
                    f"got {gt_arr.shape}"
                )
            result = metrics.compute(
                pred, gt_arr, crop=crop, min_depth=min_depth, max_depth=max_depth
            )
            per_frame.append(result)
            rows.append({"frame": name, "gt": gt_name, **result})
        aggregates[gt_name] = metrics.aggregate(per_frame, n_boot=n_boot, seed=seed)
    config = {
        "crop": crop,
        "min_depth": min_depth,
        "max_depth": max_depth,
        "frames": len(frames),
        "gts": list(gts),
    }
    return StudentEvaluation(rows=rows, aggregates=aggregates, config=config)


def _exact_folder(drive: Path, lidar_mode: str) -> Path:
    return drive / "depth"


def _lidar_folder(drive: Path, lidar_mode: str) -> Path:
    return drive / "lidar" / lidar_mode


#: Ground-truth name → folder of a rendered drive holding it (see docs/dataset-layout.md).
GT_SOURCES: dict[str, Callable[[Path, str], Path]] = {
    "exact": _exact_folder,
    "lidar": _lidar_folder,
}


def drive_ground_truth(drive: str | Path, gt: str, *, lidar_mode: str = "raw") -> dict[str, Path]:
    """Frame name → ground-truth file of a rendered drive, for ``gt`` in :data:`GT_SOURCES`."""
    check_choice(gt, GT_SOURCES, name="gt")
    folder = GT_SOURCES[gt](Path(drive), lidar_mode)
    if not folder.is_dir():
        raise RsdInputError(f"{folder}: expected the drive's {gt!r} ground truth folder")
    return io.list_frames(folder)


def _resolve_gts(gt: str | Sequence[str]) -> list[str]:
    names = list(GT_SOURCES) if gt == "both" else ([gt] if isinstance(gt, str) else list(gt))
    for name in names:
        check_choice(name, [*GT_SOURCES, "both"], name="gt")
    return names


def evaluate_run(
    run_dir: str | Path,
    dataset_dirs: str | Path | Sequence[str | Path],
    *,
    gt: str | Sequence[str] = "both",
    lidar_mode: str = "raw",
    frames: Sequence[str] | None = None,
    crop: str = "garg",
    min_depth: float = 1e-3,
    max_depth: float = 80.0,
    batch_size: int = 8,
    device: str | torch.device | None = None,
    out: str | Path | None = None,
    n_boot: int = 1000,
    seed: int = 0,
) -> StudentEvaluation:
    """Evaluate a trained run on held-out rendered drives against exact depth and/or LiDAR.

    Parameters
    ----------
    run_dir : path
        A student run folder (``model.pt``, else ``last.pt``) or a ``.pt`` file.
    dataset_dirs : path or sequence of paths
        Rendered drives (``rgb/``, ``depth/``, ``lidar/<mode>/``; docs/dataset-layout.md),
        held out from training.
    gt : "exact", "lidar", "both" or a sequence of names
        Ground truths to score against; with several, every frame must have all of them.
    lidar_mode : str
        Which ``lidar/<mode>`` folder is the LiDAR ground truth (``raw`` or ``annotated``).
    frames : sequence of str, optional
        Frame names to use in every drive (default all frames with every ground truth).
    out : path, optional
        Write the config, the rows and the aggregates there as JSON.

    Returns
    -------
    StudentEvaluation
        Rows are named ``DRIVE/FRAME``.
    """
    drives = _as_drives(dataset_dirs)
    gt_names = _resolve_gts(gt)
    model = load_student(run_dir, device=device or "cpu")
    images: list[NDArray[np.uint8]] = []
    names: list[str] = []
    maps: dict[str, list[NDArray[np.float32]]] = {g: [] for g in gt_names}
    for name, rgb_path, gt_paths in _drive_items(
        drives, gt_names, lidar_mode=lidar_mode, frames=frames
    ):
        rgb = io.read_rgb(rgb_path)
        images.append(rgb)
        names.append(name)
        for g in gt_names:
            maps[g].append(io.read_depth(gt_paths[g], expected_shape=rgb.shape[:2]))
    if not images:
        raise RsdInputError(
            f"{', '.join(map(str, drives))}: no frame has every ground truth {gt_names}"
        )
    result = evaluate(
        model,
        images,
        maps,
        names=names,
        crop=crop,
        min_depth=min_depth,
        max_depth=max_depth,
        batch_size=batch_size,
        device=device,
        n_boot=n_boot,
        seed=seed,
    )
    result.config.update(run=str(run_dir), drives=[str(d) for d in drives], lidar_mode=lidar_mode)
    if out is not None:
        io.write_json_atomic(out, result.to_dict())
    return result


def _as_drives(dataset_dirs: str | Path | Sequence[str | Path]) -> list[Path]:
    drives = (
        [Path(dataset_dirs)]
        if isinstance(dataset_dirs, str | Path)
        else [Path(d) for d in dataset_dirs]
    )
    if not drives:
        raise RsdInputError("dataset_dirs: expected at least one rendered drive, got none")
    return drives


def _drive_items(
    drives: list[Path], gt_names: list[str], *, lidar_mode: str, frames: Sequence[str] | None
) -> list[tuple[str, Path, dict[str, Path]]]:
    """(``DRIVE/FRAME``, rgb file, {gt name: file}) of every frame to score, in order."""
    items = []
    for drive in drives:
        rgb_dir = drive / "rgb"
        if not rgb_dir.is_dir():
            raise RsdInputError(f"{drive}: expected a rendered drive with an rgb/ folder")
        rgb_files = io.list_frames(rgb_dir, suffixes=(".png",))
        gt_files = {g: drive_ground_truth(drive, g, lidar_mode=lidar_mode) for g in gt_names}
        complete = drive_frame_names(drive)
        wanted = (
            list(frames)
            if frames is not None
            else (complete if complete is not None else sorted(rgb_files))
        )
        for name in wanted:
            lacking = [g for g in gt_names if name not in gt_files[g]]
            if name not in rgb_files or lacking:
                if frames is None and name in rgb_files:
                    continue  # a frame without every ground truth is left out of the default set
                what = "rgb" if name not in rgb_files else ", ".join(lacking)
                raise RsdInputError(f"{drive}: frame {name} lacks {what}")
            items.append(
                (f"{drive.name}/{name}", rgb_files[name], {g: gt_files[g][name] for g in gt_names})
            )
    return items


def iter_run_predictions(
    run_dir: str | Path,
    dataset_dirs: str | Path | Sequence[str | Path],
    *,
    gt: str = "exact",
    lidar_mode: str = "raw",
    frames: Sequence[str] | None = None,
    batch_size: int = 8,
    device: str | torch.device | None = None,
) -> Iterator[tuple[str, Path, NDArray[np.float32], Path, NDArray[np.float32]]]:
    """Predict held-out drive frames with a trained run, one ground truth, lazily.

    Yields ``(name, model file, prediction, gt file, gt)`` per frame — the tuples ``rsd eval``
    scores — so ``rsd eval --model RUN --gt-drive D`` can reuse its table and JSON output.
    Predictions are made ``batch_size`` frames at a time; ``name`` is ``DRIVE/FRAME``.
    """
    gt_names = _resolve_gts(gt)
    if len(gt_names) != 1:
        raise RsdInputError(f"gt: expected one ground truth ({', '.join(GT_SOURCES)}), got {gt!r}")
    model_file = resolve_model_file(run_dir)
    model = load_student(model_file, device=device or "cpu")
    items = _drive_items(_as_drives(dataset_dirs), gt_names, lidar_mode=lidar_mode, frames=frames)
    for start in range(0, len(items), batch_size):
        chunk = items[start : start + batch_size]
        rgbs = [io.read_rgb(rgb_path) for _, rgb_path, _ in chunk]
        preds = predict(model, rgbs, batch_size=batch_size, device=device)
        for (name, _, gt_paths), rgb, pred in zip(chunk, rgbs, preds):
            gt_path = gt_paths[gt_names[0]]
            yield (
                name,
                model_file,
                pred,
                gt_path,
                io.read_depth(gt_path, expected_shape=rgb.shape[:2]),
            )
