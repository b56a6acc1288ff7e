"""KITTI adapter: raw drives, annotated depth, calibration files and the Eigen split lists.

Layout read (KITTI raw + the depth benchmark's annotated maps)::

    ROOT/<date>/calib_cam_to_cam.txt, calib_velo_to_cam.txt
    ROOT/<date>/<drive>_sync/image_02/data/<frame:010d>.png        (image_03 for the right camera)
    ROOT/<date>/<drive>_sync/velodyne_points/data/<frame:010d>.bin (float32 x, y, z, reflectance)
    ROOT/data_depth_annotated/{train,val}/<drive>_sync/proj_depth/groundtruth/image_02/<frame:010d>.png

The root comes from ``--kitti PATH`` or the ``RSD_KITTI_ROOT`` environment variable. Frames whose
pieces are missing are reported once, with what is missing and how many frames remain; they never
stop a run midway.

Ground truth is the annotated depth (default) or raw Velodyne projected into the camera exactly as
monodepth2's ``generate_depth_map`` does: ``P_rect_0c · R_rect_00 · velo_to_cam``, points with
x >= 0 (in front of the LiDAR), image coordinates rounded and shifted by one (``round(x) - 1``, the
devkit's 1-based heritage), nearest point wins per pixel, negative depths dropped. The
calibration files, the scans and that projection are :mod:`rsd.datasets.kitti_calib` (re-exported
here).
"""

from __future__ import annotations

import gzip
import os
import warnings
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError, check_choice
from rsd.camera import Camera
from rsd.datasets.kitti_calib import (
    KittiCalibration,
    project_velodyne,
    read_calib_file,
    read_velodyne,
)

__all__ = [
    "GT_SOURCES",
    "SPLITS",
    "KittiCalibration",
    "KittiDataset",
    "KittiFrame",
    "find_kitti_root",
    "project_velodyne",
    "read_calib_file",
    "read_split",
    "read_velodyne",
]

#: Split name -> package data file.
SPLITS: dict[str, str] = {
    "eigen_test": "eigen_test_files.txt",
    "eigen_benchmark": "eigen_benchmark_test_files.txt",
    "eigen_train": "eigen_full_train_files.txt.gz",
    "eigen_val": "eigen_full_val_files.txt",
}

GT_SOURCES = ("annotated", "velodyne")

_ENV_ROOT = "RSD_KITTI_ROOT"


@dataclass(frozen=True, order=True)
class KittiFrame:
    """One KITTI raw frame: ``2011_09_26/2011_09_26_drive_0002_sync 69 l``."""

    date: str
    drive: str  # e.g. "2011_09_26_drive_0002_sync"
    index: int
    side: str = "l"  # l = image_02, r = image_03

    @property
    def camera_id(self) -> int:
        """2 for the left colour camera, 3 for the right."""
        return 2 if self.side == "l" else 3

    @property
    def name(self) -> str:
        """A stable id: ``kitti/<drive>/<index:010d>/<side>``."""
        return f"kitti/{self.drive}/{self.index:010d}/{self.side}"

    @property
    def file_stem(self) -> str:
        """File stem of this frame's prediction in a flat folder: ``<drive>_<index:010d>_<side>``
        (``rsd kitti eval --pred``), e.g. ``2011_09_26_drive_0002_sync_0000000069_l``."""
        return f"{self.drive}_{self.index:010d}_{self.side}"

    def image_path(self, root: Path) -> Path:
        return (
            root
            / self.date
            / self.drive
            / f"image_0{self.camera_id}"
            / "data"
            / f"{self.index:010d}.png"
        )

    def velodyne_path(self, root: Path) -> Path:
        return root / self.date / self.drive / "velodyne_points" / "data" / f"{self.index:010d}.bin"

    def annotated_paths(self, root: Path) -> list[Path]:
        """Candidate annotated-depth files (train and val folders of the depth benchmark)."""
        rel = (
            Path(self.drive)
            / "proj_depth"
            / "groundtruth"
            / f"image_0{self.camera_id}"
            / f"{self.index:010d}.png"
        )
        return [root / "data_depth_annotated" / part / rel for part in ("train", "val")]

    def calib_dir(self, root: Path) -> Path:
        return root / self.date


def _split_lines(name: str) -> list[str]:
    check_choice(name, SPLITS, name="split")
    data = resources.files("rsd.data.kitti_splits").joinpath(SPLITS[name]).read_bytes()
    if SPLITS[name].endswith(".gz"):
        data = gzip.decompress(data)
    return data.decode().splitlines()


def parse_split_line(line: str, *, source: str = "split", lineno: int = 0) -> KittiFrame:
    """Parse ``<date>/<drive> <index> <l|r>`` into a :class:`KittiFrame`."""
    parts = line.split()
    if len(parts) != 3 or "/" not in parts[0] or parts[2] not in ("l", "r"):
        raise RsdInputError(
            f"{source}:{lineno}: expected '<date>/<drive> <index> <l|r>', got {line!r}"
        )
    date, drive = parts[0].split("/", 1)
    try:
        index = int(parts[1])
    except ValueError as exc:
        raise RsdInputError(
            f"{source}:{lineno}: frame index {parts[1]!r} is not an integer"
        ) from exc
    return KittiFrame(date, drive, index, parts[2])


def read_split(name_or_path: str | Path) -> list[KittiFrame]:
    """Frames of a shipped split (``eigen_test``, ``eigen_benchmark``, ``eigen_train``,
    ``eigen_val``) or of a split file in the same one-line-per-frame format."""
    if str(name_or_path) in SPLITS:
        lines, source = _split_lines(str(name_or_path)), str(name_or_path)
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise RsdInputError(
                f"split: {name_or_path!r} is neither a known split ({', '.join(SPLITS)}) nor a file"
            )
        lines, source = path.read_text().splitlines(), str(path)
    return [
        parse_split_line(line, source=source, lineno=i + 1)
        for i, line in enumerate(lines)
        if line.strip()
    ]


def find_kitti_root(path: str | Path | None = None) -> Path | None:
    """The KITTI root from ``path`` or ``$RSD_KITTI_ROOT``; None when neither is given.

    Raises
    ------
    RsdInputError
        If a root is given but is not a directory.
    """
    given = path if path is not None else os.environ.get(_ENV_ROOT)
    if not given:
        return None
    root = Path(given).expanduser()
    if not root.is_dir():
        origin = "--kitti" if path is not None else _ENV_ROOT
        raise RsdInputError(f"{origin}: KITTI root {str(root)!r} is not a directory")
    return root


@dataclass
class KittiDataset:
    """KITTI frames of a split that are present under ``root``, with their ground truth.

    Parameters
    ----------
    root : Path
        KITTI root (see the module docstring for the layout).
    split : str or Path
        A shipped split name or a split file.
    gt : {"annotated", "velodyne"} or None
        Ground-truth source; None keeps frames without ground truth (training frames).
    sides : str
        Which cameras of the split to keep: ``"l"``, ``"r"`` or ``"lr"``.
    """

    root: Path
    split: str | Path = "eigen_benchmark"
    gt: str | None = "annotated"
    sides: str = "l"
    frames: list[KittiFrame] = field(init=False)
    missing: Counter[str] = field(init=False)
    _calib: dict[tuple[str, int], KittiCalibration] = field(
        init=False, default_factory=dict, repr=False
    )

    def __post_init__(self) -> None:
        self.root = Path(self.root)
        if self.gt is not None:
            check_choice(self.gt, GT_SOURCES, name="gt")
        listed = [f for f in read_split(self.split) if f.side in self.sides]
        self.frames, self.missing = [], Counter()
        for frame in listed:
            reason = self._missing_piece(frame)
            if reason:
                self.missing[reason] += 1
            else:
                self.frames.append(frame)
        self.n_listed = len(listed)
        if self.missing:
            parts = ", ".join(f"{n} without {what}" for what, n in sorted(self.missing.items()))
            warnings.warn(
                f"KITTI at {self.root}: {self.n_listed} frames in split {self.split!s}, {parts}; "
                f"{len(self.frames)} frames remain",
                stacklevel=2,
            )

    def _missing_piece(self, frame: KittiFrame) -> str | None:
        if not (frame.calib_dir(self.root) / "calib_cam_to_cam.txt").is_file():
            return "calibration files"
        if not frame.image_path(self.root).is_file():
            return "image (drive absent)"
        if self.gt == "annotated" and not any(
            p.is_file() for p in frame.annotated_paths(self.root)
        ):
            return "annotated depth"
        if self.gt == "velodyne" and not frame.velodyne_path(self.root).is_file():
            return "velodyne scan"
        return None

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self) -> Iterator[KittiFrame]:
        return iter(self.frames)

    def calibration(self, frame: KittiFrame) -> KittiCalibration:
        key = (frame.date, frame.camera_id)
        if key not in self._calib:
            self._calib[key] = KittiCalibration.from_dir(
                frame.calib_dir(self.root), frame.camera_id
            )
        return self._calib[key]

    def camera(self, frame: KittiFrame) -> Camera:
        return self.calibration(frame).camera()

    def read_rgb(self, frame: KittiFrame) -> NDArray[np.uint8]:
        from rsd.io import read_rgb

        return read_rgb(frame.image_path(self.root))

    def read_gt(self, frame: KittiFrame) -> NDArray[np.float32]:
        """Ground-truth depth of ``frame`` (annotated map, or projected Velodyne), metres, 0 = none."""
        if self.gt is None:
            raise RsdInputError(
                f"KITTI at {self.root}: this dataset was opened without ground truth (gt=None)"
            )
        if self.gt == "annotated":
            from rsd.io import read_depth

            path = next(p for p in frame.annotated_paths(self.root) if p.is_file())
            return read_depth(path)
        return project_velodyne(
            read_velodyne(frame.velodyne_path(self.root)), self.calibration(frame)
        )

    def summary(self) -> str:
        """One line: how many frames the split lists, how many are present, and what is missing."""
        if not self.missing:
            return f"KITTI {self.split!s}: all {self.n_listed} frames present (gt: {self.gt or 'none needed'})"
        parts = ", ".join(f"{n} without {what}" for what, n in sorted(self.missing.items()))
        return (
            f"KITTI {self.split!s}: {len(self.frames)} of {self.n_listed} frames usable "
            f"(gt: {self.gt or 'none needed'}); {parts}"
        )
