"""Training targets: where a rendered drive's depth targets live (``--labels`` names, resolved to folders).

Not to be confused with the semantic label images of :func:`rsd.io.read_labels` (class ids).


========================  ===========================================================
``--labels``              folder (inside the drive unless a path is given)
========================  ===========================================================
an existing folder        that folder (labels named like the frames)
``exact``                 ``DRIVE/depth`` — exact z-depth (an upper bound for the student)
``lidar``, ``lidar:MODE``  ``DRIVE/lidar/MODE`` — emulated LiDAR (MODE default ``raw``)
a calibration method      ``DRIVE/labels/METHOD`` — pseudo-labels written by
                          ``rsd calibrate ... --method METHOD --out DRIVE/labels/METHOD``
========================  ===========================================================
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rsd._validate import RsdInputError
from rsd.student.data import FolderSamples, StudentSample

__all__ = ["ConcatSamples", "drive_frame_names", "drive_samples", "resolve_label_folder"]


def _method_names() -> list[str]:
    from rsd.calib import METHODS

    return list(METHODS.names())


def resolve_label_folder(drive: str | Path, labels: str | Path) -> Path:
    """The folder holding ``labels`` for ``drive`` (see the module docstring)."""
    drive = Path(drive)
    as_path = Path(labels)
    if as_path.is_dir():
        return as_path
    name = str(labels)
    if name == "exact":
        return drive / "depth"
    if name == "lidar" or name.startswith("lidar:"):
        mode = name.partition(":")[2] or "raw"
        return drive / "lidar" / mode
    methods = _method_names()
    if name in methods:
        folder = drive / "labels" / name
        if not folder.is_dir():
            raise RsdInputError(
                f"{folder}: no {name!r} pseudo-labels for this drive; write them with "
                f"'rsd calibrate --metric ... --relative ... --method {name} --out {folder}'"
            )
        return folder
    raise RsdInputError(
        f"labels: {name!r} is neither a folder nor a known label source; expected a folder, "
        f"'exact', 'lidar[:MODE]' or a calibration method: {', '.join(methods)}"
    )


class ConcatSamples:
    """Several sample sources one after the other."""

    def __init__(self, sources: Sequence[FolderSamples]) -> None:
        self.sources = list(sources)
        self._index = [(s, i) for s, src in enumerate(self.sources) for i in range(len(src))]

    def __len__(self) -> int:
        return len(self._index)

    def __getitem__(self, index: int) -> StudentSample:
        s, i = self._index[index]
        return self.sources[s][i]


def drive_frame_names(drive: str | Path) -> list[str] | None:
    """The complete frames of a rendered drive (one with ``dataset.json``), else None.

    A drive written by ``rsd render`` is read with :class:`rsd.datasets.rendered.RenderedDrive`,
    which lists only frames whose files all exist; a plain folder with ``rgb/`` uses every PNG.
    """
    drive = Path(drive)
    if not (drive / "dataset.json").is_file():
        return None
    from rsd.datasets.rendered import RenderedDrive

    return RenderedDrive(drive).frame_names


def drive_samples(drives: str | Path | Sequence[str | Path], labels: str | Path) -> ConcatSamples:
    """Training samples of one or more rendered drives with the labels named by ``labels``.

    Each drive is a folder written by ``rsd render`` (its complete frames are used) or any folder
    with ``rgb/NAME.png`` frames; labels are resolved by :func:`resolve_label_folder`.
    """
    paths = [Path(drives)] if isinstance(drives, str | Path) else [Path(d) for d in drives]
    if not paths:
        raise RsdInputError("dataset: expected at least one rendered drive, got none")
    sources = []
    for drive in paths:
        if not (drive / "rgb").is_dir():
            raise RsdInputError(f"{drive}: expected a rendered drive with an rgb/ folder")
        sources.append(
            FolderSamples(
                drive / "rgb", resolve_label_folder(drive, labels), frames=drive_frame_names(drive)
            )
        )
    return ConcatSamples(sources)
