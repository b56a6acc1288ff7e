"""Training data for the student: (RGB, pseudo-label) samples, their sources and a torch Dataset.

A *sample source* is anything with ``len()`` and integer indexing that yields
:class:`StudentSample` — a plain list, or :class:`FolderSamples` reading a rendered drive's
frames with label files from any label source (a pseudo-labeling method's output, exact depth,
LiDAR). :class:`StudentDataset` validates the samples and resizes them to the network's input
resolution.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import Tensor
from torch.utils.data import Dataset

from rsd import io
from rsd._validate import RsdInputError, check_array

__all__ = [
    "LABEL_SUFFIXES",
    "FolderSamples",
    "SampleSource",
    "StudentDataset",
    "StudentSample",
    "check_sample",
    "resize_label",
    "resize_rgb",
]

#: A spill records its progress every this many frames (see :class:`StudentDataset`).
_SPILL_EVERY = 256

#: Label file formats, in the order they are looked for (see :func:`rsd.io.read_depth`).
LABEL_SUFFIXES = (".exr", ".npy", ".png")


@dataclass(frozen=True)
class StudentSample:
    """One training frame.

    Parameters
    ----------
    rgb : ndarray of shape (H, W, 3), uint8
        The image.
    label : ndarray of shape (H, W), float32, metres, 0 = invalid
        The depth label (pseudo-label, exact depth or LiDAR); at least one pixel > 0.
    name : str
        Where it came from (a file or a frame name), for error messages.
    """

    rgb: NDArray[np.uint8]
    label: NDArray[np.float32]
    name: str = ""


@runtime_checkable
class SampleSource(Protocol):
    """A sequence of samples: ``len(source)`` and ``source[i] -> StudentSample``."""

    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> StudentSample: ...


def check_sample(sample: StudentSample, *, name: str | None = None) -> StudentSample:
    """Validate one sample; errors name the sample and say what was expected.

    RGB must be (H, W, 3) uint8; the label (H, W) with the RGB's H and W, finite, >= 0, and with
    at least one valid (> 0) pixel.
    """
    where = name or sample.name or "sample"
    rgb = check_array(sample.rgb, name="rgb", ndim=3, dtype_kind="u", source=where)
    if rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise RsdInputError(f"{where}: rgb: expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    label = check_array(sample.label, name="label", ndim=2, dtype_kind="fiu", source=where)
    if label.shape != rgb.shape[:2]:
        raise RsdInputError(
            f"{where}: label: expected shape {rgb.shape[:2]} (the frame's H, W), got {label.shape}"
        )
    label = label.astype(np.float32, copy=False)
    if not np.isfinite(label).all():
        raise RsdInputError(
            f"{where}: label: expected finite depth (0 = invalid), got "
            f"{int((~np.isfinite(label)).sum())} NaN/inf pixels"
        )
    if (label < 0).any():
        raise RsdInputError(
            f"{where}: label: expected depth >= 0, got minimum {float(label.min())}"
        )
    if not (label > 0).any():
        raise RsdInputError(
            f"{where}: label: empty valid mask (no pixel > 0); expected at least one"
        )
    return StudentSample(rgb=rgb, label=label, name=sample.name or where)


def resize_rgb(rgb: Tensor, size: tuple[int, int]) -> Tensor:
    """Resize (B, 3, H, W) float RGB to ``size`` = (h, w), bilinear with antialiasing."""
    if tuple(rgb.shape[-2:]) == tuple(size):
        return rgb
    return F.interpolate(rgb, size=size, mode="bilinear", align_corners=False, antialias=True)


def resize_label(label: Tensor, size: tuple[int, int]) -> Tensor:
    """Resize (B, H, W) depth labels to ``size`` by nearest neighbour (never blends 0 = invalid)."""
    if tuple(label.shape[-2:]) == tuple(size):
        return label
    return F.interpolate(label[:, None], size=size, mode="nearest-exact")[:, 0]


def _to_tensors(sample: StudentSample, size: tuple[int, int]) -> tuple[Tensor, Tensor]:
    # Copies: arrays read from files may be read-only, which torch does not support.
    rgb = torch.from_numpy(np.array(sample.rgb, copy=True)).permute(2, 0, 1)[None].float() / 255.0
    label = torch.from_numpy(np.array(sample.label, dtype=np.float32, copy=True))[None]
    return resize_rgb(rgb, size)[0], resize_label(label, size)[0]


class StudentDataset(Dataset[tuple[Tensor, Tensor]]):
    """Samples resized to the network's input size, as tensors.

    Item ``i`` is ``(rgb, label)``: rgb (3, h, w) float32 in [0, 1], label (h, w) float32 metres
    with 0 = invalid, where ``(h, w) = size``. Each sample is validated with :func:`check_sample`
    when loaded; with ``preload=True`` (the default) all are loaded, validated and resized once at
    construction, so bad input fails before training starts.

    With ``spill`` (a folder), the preloaded samples go to two memory-mapped files there instead
    of RAM (``rgb.u8``: N×3×h×w uint8, ``label.f32``: N×h×w float32, ``spill.json``: what they
    hold), so memory stays flat whatever the number of frames and each epoch reads resized
    samples, not the full-size images. The files are written once, in order, and ``spill.json``
    records how many are done: an interrupted build continues where it stopped, and a complete
    one for the same frames and size is reused as it is.

    Parameters
    ----------
    source : sequence of StudentSample or SampleSource
        The frames.
    size : (int, int)
        Network input ``(height, width)``.
    preload : bool
        Keep every resized sample in memory (RGB as uint8).
    spill : path, optional
        With ``preload``, keep them in memory-mapped files in this folder instead (see above).
    names : sequence of str, optional
        The frames' names, recorded in ``spill.json`` so a spill of other frames is not reused.
    show_progress : bool
        Show a progress bar while spilling.
    """

    def __init__(
        self,
        source: Sequence[StudentSample] | SampleSource,
        *,
        size: tuple[int, int],
        preload: bool = True,
        spill: str | Path | None = None,
        names: Sequence[str] | None = None,
        show_progress: bool = True,
    ) -> None:
        if len(source) == 0:
            raise RsdInputError("training data: expected at least one sample, got none")
        self.source = source
        self.size = (int(size[0]), int(size[1]))
        self._rgb: Tensor | None = None
        self._label: Tensor | None = None
        self._maps: tuple[np.memmap[Any, Any], np.memmap[Any, Any]] | None = None
        if preload and spill is not None:
            self._maps = self._spill(Path(spill), names, show_progress)
        elif preload:
            rgbs, labels = [], []
            for i in range(len(source)):
                rgb, label = self._load(i)
                rgbs.append(torch.round(rgb * 255.0).to(torch.uint8))
                labels.append(label)
            self._rgb = torch.stack(rgbs)
            self._label = torch.stack(labels)

    def _spill(
        self, folder: Path, names: Sequence[str] | None, show: bool
    ) -> tuple[np.memmap[Any, Any], np.memmap[Any, Any]]:
        import hashlib
        import json

        from rsd._progress import progress_bar

        n, (h, w) = len(self.source), self.size
        digest = hashlib.sha256("\n".join(names or []).encode()).hexdigest()[:16] if names else None
        want = {"frames": n, "size": [h, w], "names": digest}
        info_path = folder / "spill.json"
        done = 0
        if info_path.is_file():
            try:
                info = json.loads(info_path.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError):
                info = {}
            if {k: info.get(k) for k in want} == want:
                done = int(info.get("done", 0))
        folder.mkdir(parents=True, exist_ok=True)
        mode: Literal["r+", "w+"] = "r+" if done else "w+"
        rgb = np.memmap(folder / "rgb.u8", dtype=np.uint8, mode=mode, shape=(n, 3, h, w))
        label = np.memmap(folder / "label.f32", dtype=np.float32, mode=mode, shape=(n, h, w))
        if done < n:
            for i in progress_bar(
                range(done, n),
                desc="resizing frames",
                total=n,
                initial=done,
                unit="frame",
                disable=not show,
            ):
                r, lab = self._load(i)
                rgb[i] = torch.round(r * 255.0).to(torch.uint8).numpy()
                label[i] = lab.numpy()
                if (i + 1) % _SPILL_EVERY == 0 or i + 1 == n:
                    rgb.flush()
                    label.flush()
                    io.write_json_atomic(info_path, {**want, "done": i + 1})
        return np.memmap(
            folder / "rgb.u8", dtype=np.uint8, mode="r", shape=(n, 3, h, w)
        ), np.memmap(folder / "label.f32", dtype=np.float32, mode="r", shape=(n, h, w))

    def _load(self, index: int) -> tuple[Tensor, Tensor]:
        sample = check_sample(self.source[index], name=None)
        rgb, label = _to_tensors(sample, self.size)
        if not (label > 0).any():
            raise RsdInputError(
                f"{sample.name}: label: no valid pixel left after resizing to {self.size}; "
                "expected at least one (use a denser label or a larger input size)"
            )
        return rgb, label

    def __len__(self) -> int:
        return len(self.source)

    def __getitem__(self, index: int) -> tuple[Tensor, Tensor]:
        if self._rgb is not None and self._label is not None:
            return self._rgb[index].float() / 255.0, self._label[index]
        if self._maps is not None:
            rgb, label = self._maps
            return torch.from_numpy(np.array(rgb[index])).float() / 255.0, torch.from_numpy(
                np.array(label[index])
            )
        return self._load(index)


class FolderSamples:
    """Frames of a folder of RGB images paired with label files of the same name.

    Frame ``rgb_dir/NNNNNN.png`` is paired with ``labels_dir/NNNNNN.{exr,npy,png}`` (read with
    :func:`rsd.io.read_depth`; two label files for one frame are an error). A frame without a
    label is an error at construction that lists the missing ones; extra labels are ignored.

    Parameters
    ----------
    rgb_dir : path
        Folder of 8-bit RGB PNGs (a rendered drive's ``rgb/``).
    labels_dir : path
        Folder of labels named like the frames.
    frames : sequence of str, optional
        Frame names (file stems) to use; default every PNG in ``rgb_dir``.
    """

    def __init__(
        self, rgb_dir: str | Path, labels_dir: str | Path, *, frames: Sequence[str] | None = None
    ) -> None:
        self.rgb_dir = Path(rgb_dir)
        self.labels_dir = Path(labels_dir)
        if not self.rgb_dir.is_dir():
            raise RsdInputError(f"{self.rgb_dir}: expected a folder of RGB frames (*.png)")
        if not self.labels_dir.is_dir():
            raise RsdInputError(
                f"{self.labels_dir}: expected a folder of labels named like the frames"
            )
        rgb_files = io.list_frames(self.rgb_dir, suffixes=(".png",))
        if frames is not None:
            absent = [f for f in frames if f not in rgb_files]
            if absent:
                raise RsdInputError(f"{self.rgb_dir}: frames not found: {', '.join(absent[:5])}")
            rgb_files = {f: rgb_files[f] for f in frames}
        if not rgb_files:
            raise RsdInputError(f"{self.rgb_dir}: expected RGB frames (*.png), found none")
        match = io.match_frames(rgb_files, io.list_frames(self.labels_dir, suffixes=LABEL_SUFFIXES))
        if match.only_left:
            missing = match.only_left
            shown = ", ".join(missing[:5]) + (", ..." if len(missing) > 5 else "")
            raise RsdInputError(
                f"{self.labels_dir}: {len(missing)} of {len(rgb_files)} frames have no label "
                f"(expected NAME{{{','.join(LABEL_SUFFIXES)}}} for each frame of {self.rgb_dir}): {shown}"
            )
        self.names = [stem for stem, _, _ in match.pairs]
        self.rgb_paths = [rgb for _, rgb, _ in match.pairs]
        self.label_paths = [label for _, _, label in match.pairs]

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, index: int) -> StudentSample:
        rgb_path = self.rgb_paths[index]
        label_path = self.label_paths[index]
        rgb = io.read_rgb(rgb_path)
        label = io.read_depth(label_path)
        if label.shape != rgb.shape[:2]:
            raise RsdInputError(
                f"{label_path}: label: expected shape {rgb.shape[:2]} (the size of {rgb_path}), "
                f"got {label.shape}"
            )
        return StudentSample(rgb=rgb, label=label, name=str(label_path))

    def describe(self) -> dict[str, Any]:
        """Where the samples come from, for the run's config."""
        return {
            "rgb_dir": str(self.rgb_dir),
            "labels_dir": str(self.labels_dir),
            "frames": len(self),
        }
