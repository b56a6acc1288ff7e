"""Frame folders: the depth files of a folder keyed by stem, and two folders matched by stem."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from rsd._validate import RsdInputError
from rsd.io.formats import DEPTH_FORMATS
from rsd.io.paths import PathLike, _path


def list_frames(
    folder: PathLike, *, suffixes: Sequence[str] = tuple(DEPTH_FORMATS)
) -> dict[str, Path]:
    """Files of ``folder`` with one of ``suffixes``, keyed by stem, sorted by stem.

    Hidden files (a leading dot, e.g. unfinished atomic writes) and sub-folders are ignored. Two
    files with the same stem (``0001.png`` and ``0001.exr``) raise, naming both.
    """
    d = _path(folder, name="folder")
    if not d.is_dir():
        raise RsdInputError(f"{d}: no such folder")
    wanted = {s.lower() for s in suffixes}
    frames: dict[str, Path] = {}
    for entry in sorted(d.iterdir()):
        if entry.name.startswith(".") or not entry.is_file() or entry.suffix.lower() not in wanted:
            continue
        if entry.stem in frames:
            raise RsdInputError(
                f"{d}: two files for frame {entry.stem!r}: {frames[entry.stem].name} and {entry.name}"
            )
        frames[entry.stem] = entry
    return dict(sorted(frames.items()))


@dataclass(frozen=True)
class FrameMatch:
    """Frames matched by stem between two folders."""

    pairs: list[tuple[str, Path, Path]]
    """(stem, left file, right file) for every stem in both, sorted by stem."""
    only_left: list[str]
    """Stems found only on the left."""
    only_right: list[str]
    """Stems found only on the right."""

    @property
    def complete(self) -> bool:
        """True when every frame has its partner."""
        return not self.only_left and not self.only_right


def match_frames(left: Mapping[str, Path], right: Mapping[str, Path]) -> FrameMatch:
    """Match two :func:`list_frames` results by stem."""
    pairs = [(stem, left[stem], right[stem]) for stem in sorted(left) if stem in right]
    return FrameMatch(
        pairs=pairs,
        only_left=sorted(set(left) - set(right)),
        only_right=sorted(set(right) - set(left)),
    )
