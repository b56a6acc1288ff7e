"""File and drive helpers every stage function shares: ``.npy`` I/O, the per-process caches of
a drive (its reader, its traced LiDAR sweeps), the ``artifacts`` row of a cache file and the
teacher outputs of a cache entry."""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd.bench.tasks import StageContext

__all__ = [
    "SOURCE_FILE",
    "Rows",
    "artifact_row",
    "drive_stamp",
    "load_npy",
    "read_teacher_output",
    "rendered_drive",
    "save_npy",
    "sweep_memo",
]

#: A stage's rows for the results store: ``{table: [row, ...]}``.
Rows = dict[str, list[dict[str, Any]]]


def save_npy(path: Path, array: NDArray[Any]) -> None:
    np.save(path, np.ascontiguousarray(array), allow_pickle=False)


def load_npy(path: Path) -> NDArray[Any]:
    return np.load(path, allow_pickle=False)


#: A teacher task that validated a user's file instead of copying it writes this (KITTI).
SOURCE_FILE = "source.json"


def read_teacher_output(folder: Path, kind: str) -> NDArray[np.float32]:
    """The ``kind`` ('metric' or 'relative') map of a teacher task's cache entry: its ``.npy``, or
    the user's prediction file that :data:`SOURCE_FILE` points at (float32)."""
    path = folder / f"{kind}.npy"
    if path.is_file():
        return load_npy(path)
    from rsd.io import read_depth

    source = json.loads((folder / SOURCE_FILE).read_text(encoding="utf-8"))
    pred = read_depth(Path(source["file"]), negative=source["negative"])
    return np.ascontiguousarray(pred, dtype=np.float32)


@functools.lru_cache(maxsize=2)
def _drive_reader(folder: str, stamp: float) -> Any:
    from rsd.datasets.rendered import RenderedDrive

    return RenderedDrive(folder)


def rendered_drive(folder: Path) -> Any:
    """The drive's reader, kept per process for the next task of the same drive: its scene and
    Mitsuba scene (seconds to build) are then built once per worker, not once per frame."""
    return _drive_reader(str(folder), drive_stamp(folder))


def drive_stamp(folder: Path) -> float:
    """When the drive in ``folder`` was last written (its manifest's mtime): the per-process
    caches of a drive are keyed by folder and stamp, so a re-rendered drive is not served stale."""
    manifest = folder / "manifest.json"
    return manifest.stat().st_mtime if manifest.exists() else 0.0


@functools.lru_cache(maxsize=2)
def _sweep_memo(folder: str, stamp: float) -> Any:
    from rsd.sensors import SweepMemo

    return SweepMemo(maxsize=24)


def sweep_memo(folder: Path) -> Any:
    """Traced LiDAR sweeps of the drive in ``folder``, kept per process for the drive's next
    frames' windows (frame ``i + 1``'s ±5 sweeps are frame ``i``'s but one;
    :class:`rsd.sensors.SweepMemo`)."""
    return _sweep_memo(str(folder), drive_stamp(folder))


def artifact_row(
    ctx: StageContext,
    frame_id: str,
    kind: str,
    relative: str,
    setting: tuple[str, float] = ("none", 0.0),
) -> dict[str, Any]:
    return {
        "frame_id": frame_id, "kind": kind, "outlier_model": setting[0],
        "outlier_rate": float(setting[1]), "path": ctx.artifact_path(relative),
    }  # fmt: skip
