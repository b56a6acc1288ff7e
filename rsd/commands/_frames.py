"""Pairing inputs of the frame-wise commands (``rsd calibrate``, ``rsd eval``): two files, or two
folders of frames matched by file stem. A folder in a dataset's own layout (Virtual KITTI 2,
:mod:`rsd.datasets.vkitti2`) lists its frames by the adapter's frame names."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from rsd._validate import RsdInputError
from rsd.io import list_frames, match_frames

__all__ = ["FramePairs", "describe_missing", "folder_frames", "pair_inputs"]

_SHOWN = 10


@dataclass(frozen=True)
class FramePairs:
    """Matched inputs: ``pairs`` of (frame name, left file, right file); ``folder`` mode or not."""

    pairs: list[tuple[str, Path, Path]]
    folder: bool


def describe_missing(stems: list[str], *, have: str, lack: str) -> str:
    """``"3 frames in A have no match in B: a, b, c"`` with at most ten names shown."""
    shown = ", ".join(stems[:_SHOWN]) + (
        f", … and {len(stems) - _SHOWN} more" if len(stems) > _SHOWN else ""
    )
    noun = "frame" if len(stems) == 1 else "frames"
    return f"{len(stems)} {noun} in {have} {'has' if len(stems) == 1 else 'have'} no match in {lack}: {shown}"


def folder_frames(folder: Path) -> dict[str, Path]:
    """Frame name -> depth file of a folder: a dataset layout's frames, else :func:`list_frames`."""
    from rsd.datasets.vkitti2 import VKitti2Dataset, is_vkitti2

    if is_vkitti2(folder):
        return VKitti2Dataset(folder).depth_files()
    return list_frames(folder)


def pair_inputs(
    left: Path,
    right: Path,
    *,
    left_flag: str,
    right_flag: str,
    allow_unmatched: bool,
) -> FramePairs:
    """Pair two files, or two folders of depth files by stem.

    Unmatched frames raise :class:`RsdInputError` listing them, unless ``allow_unmatched``: then
    they are reported on stderr and the common frames are kept. No common frame always raises.
    """
    for flag, path in ((left_flag, left), (right_flag, right)):
        if not path.exists():
            raise RsdInputError(f"{flag} {path}: no such file or folder")
    if left.is_dir() != right.is_dir():
        kinds = {p: "a folder" if p.is_dir() else "a file" for p in (left, right)}
        raise RsdInputError(
            f"{left_flag} {left} is {kinds[left]} but {right_flag} {right} is {kinds[right]}; "
            "give two files or two folders of matching frames"
        )
    if not left.is_dir():
        return FramePairs(pairs=[(left.stem, left, right)], folder=False)

    match = match_frames(folder_frames(left), folder_frames(right))
    problems = []
    if match.only_left:
        problems.append(
            describe_missing(
                match.only_left, have=f"{left_flag} {left}", lack=f"{right_flag} {right}"
            )
        )
    if match.only_right:
        problems.append(
            describe_missing(
                match.only_right, have=f"{right_flag} {right}", lack=f"{left_flag} {left}"
            )
        )
    if not match.pairs:
        detail = ("; " + "; ".join(problems)) if problems else ""
        raise RsdInputError(
            f"no frames to process: no depth file stem is in both {left} and {right}{detail}"
        )
    if problems:
        if not allow_unmatched:
            raise RsdInputError(
                "; ".join(problems) + " (use --allow-unmatched to process the common frames)"
            )
        for problem in problems:
            print(f"warning: {problem}; skipped", file=sys.stderr)
    return FramePairs(pairs=match.pairs, folder=True)
