"""Teacher ``files``: predictions read from a folder, matched to frames by name.

A frame named ``000042`` takes ``FOLDER/000042.exr``, ``.png`` (KITTI uint16, value/256) or
``.npy`` (first found in that order), read with :func:`rsd.io.read_depth`.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from rsd._validate import RsdInputError, check_choice
from rsd.teachers.base import TeacherFrame, TeacherOutput

__all__ = ["FilesTeacher", "PredictionResizedWarning", "resize_prediction"]

EXTENSIONS = (".exr", ".png", ".npy")


class PredictionResizedWarning(UserWarning):
    """A prediction file's size differed from its frame and was resized (``size_policy="resize"``)."""


def resize_prediction(pred: NDArray[np.floating], shape: tuple[int, int]) -> NDArray[np.float32]:
    """Bilinear resize of an (h, w) float map to ``shape = (H, W)``."""
    img = Image.fromarray(np.asarray(pred, dtype=np.float32), mode="F")
    return np.asarray(img.resize((shape[1], shape[0]), Image.Resampling.BILINEAR), dtype=np.float32)


class FilesTeacher:
    """Predictions from files.

    Parameters
    ----------
    folder : path
        Folder of ``NAME.exr|.png|.npy``.
    kind : {"metric", "relative"}
        What the files hold: metric depth (metres) or a relative map.
    space : {"depth", "disparity"}
        For relative files: what they are affine in (default disparity, as Depth Anything).
    size_policy : {"error", "resize"}
        A file whose size differs from the frame raises, or is resized with a
        :class:`PredictionResizedWarning`.
    """

    name = "files"
    #: Frame inputs the teacher reads (besides the name).
    needs: tuple[str, ...] = ()

    def __init__(
        self,
        folder: str | Path,
        *,
        kind: Literal["metric", "relative"] = "metric",
        space: Literal["depth", "disparity"] | None = None,
        size_policy: Literal["error", "resize"] = "error",
    ) -> None:
        check_choice(kind, ("metric", "relative"), name="kind")
        check_choice(size_policy, ("error", "resize"), name="size_policy")
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise RsdInputError(f"files teacher: {self.folder} is not a folder of predictions")
        self.kind: Literal["metric", "relative"] = kind
        self.space: Literal["depth", "disparity"] = space or (
            "depth" if kind == "metric" else "disparity"
        )
        check_choice(self.space, ("depth", "disparity"), name="space")
        if kind == "metric" and self.space != "depth":
            raise RsdInputError("files teacher: metric predictions are depth (space='depth')")
        self.size_policy = size_policy

    def params(self) -> dict[str, Any]:
        return {
            "teacher": self.name,
            "folder": str(self.folder),
            "kind": self.kind,
            "space": self.space,
            "size_policy": self.size_policy,
        }

    def path_for(self, name: str) -> Path:
        """The prediction file of frame ``name``; a clear error when there is none."""
        for ext in EXTENSIONS:
            p = self.folder / f"{name}{ext}"
            if p.is_file():
                return p
        raise RsdInputError(
            f"files teacher: no prediction for frame {name!r} in {self.folder} "
            f"(looked for {', '.join(name + e for e in EXTENSIONS)})"
        )

    def predict(self, frame: TeacherFrame, *, seed: int = 0) -> TeacherOutput:
        from rsd.io import read_depth

        path = self.path_for(frame.name)
        pred = read_depth(path, negative="keep" if self.kind == "relative" else "zero")
        info: dict[str, Any] = {"file": str(path), "frame": frame.name}
        try:
            want = frame.shape
        except ValueError:
            want = pred.shape  # nothing to compare with
        if pred.shape != want:
            if self.size_policy == "error":
                raise RsdInputError(
                    f"{path}: prediction is {pred.shape[0]}x{pred.shape[1]} (HxW) but frame {frame.name!r} is "
                    f"{want[0]}x{want[1]}; pass size_policy='resize' to resize it"
                )
            warnings.warn(
                f"{path}: resized prediction from {pred.shape} to {want}",
                PredictionResizedWarning,
                stacklevel=2,
            )
            info["resized_from"] = list(pred.shape)
            pred = resize_prediction(pred, want)
        return TeacherOutput(pred.astype(np.float32), self.kind, self.space, info=info)

    def predict_batch(
        self, frames: Sequence[TeacherFrame], *, seed: int = 0
    ) -> list[TeacherOutput]:
        return [self.predict(f, seed=seed) for f in frames]
