"""The teacher protocol shared by emulators and real models, and what a prediction returns."""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from rsd.camera import Camera

__all__ = [
    "FRAME_INPUTS",
    "AffineMap",
    "Teacher",
    "TeacherFrame",
    "TeacherOutput",
    "frame_seed_rng",
    "teacher_needs",
]

Kind = Literal["metric", "relative"]
#: The arrays a :class:`TeacherFrame` can carry (:attr:`Teacher.needs` lists a subset).
FRAME_INPUTS: tuple[str, ...] = ("rgb", "depth", "semantics")
Space = Literal["depth", "disparity"]


@dataclass(frozen=True)
class TeacherFrame:
    """What a teacher may look at for one frame. Emulators need ``depth`` (and ``semantics`` for
    semantic outliers); image models need ``rgb``; file teachers need ``name``.

    Attributes
    ----------
    name : str
        Frame name (``"000000"``), used to match files.
    index : int
        Frame index in its drive (seeds are derived from it).
    rgb : ndarray of shape (H, W, 3), uint8, optional
    depth : ndarray of shape (H, W), float32, metres, 0 = sky / invalid, optional
        Exact depth (emulators only).
    semantics : ndarray of shape (H, W), uint8 class ids (:mod:`rsd.classes`), optional
    camera : Camera, optional
    """

    name: str
    index: int = 0
    rgb: NDArray[np.uint8] | None = None
    depth: NDArray[np.float32] | None = None
    semantics: NDArray[np.uint8] | None = None
    camera: Camera | None = None

    @classmethod
    def read(
        cls,
        drive: Any,
        index: int,
        needs: Collection[str] = FRAME_INPUTS,
        *,
        depth: NDArray[np.float32] | None = None,
        semantics: NDArray[np.uint8] | None = None,
    ) -> TeacherFrame:
        """Frame ``index`` of a rendered drive (:class:`rsd.datasets.rendered.RenderedDrive`)
        with only the arrays in ``needs`` (a teacher's :attr:`Teacher.needs`) read from disk;
        ``depth`` and ``semantics``, when given, are the frame's, already read by the caller."""
        names = drive.frame_names
        if "depth" in needs and depth is None:
            depth = drive.read_depth(index)
        if "semantics" in needs and semantics is None:
            semantics = drive.read_semantics(index)
        return cls(
            name=names[index] if index < len(names) else f"{index:06d}",
            index=index,
            rgb=drive.read_rgb(index) if "rgb" in needs else None,
            depth=depth if "depth" in needs else None,
            semantics=semantics if "semantics" in needs else None,
            camera=drive.camera,
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the frame, from whichever array is present."""
        for arr in (self.depth, self.rgb, self.semantics):
            if arr is not None:
                return int(arr.shape[0]), int(arr.shape[1])
        if self.camera is not None:
            return self.camera.shape
        raise ValueError(f"frame {self.name!r}: no array or camera gives its size")


@dataclass(frozen=True)
class AffineMap:
    """The true calibration of a relative prediction: ``target ≈ scale·relative + shift``.

    ``target`` is depth (metres) when ``space == "depth"`` and inverse depth (1/m) when
    ``space == "disparity"`` — the same direction as :func:`rsd.calib.fit_scale_shift` fits, so a
    fitted ``(scale, shift)`` compares with this one directly.
    """

    scale: float
    shift: float
    space: Space

    def apply(self, relative: NDArray[np.floating]) -> NDArray[np.float64]:
        """Metric depth from a relative map (``1/(s·r + t)`` in disparity space; ≤ 0 → 0)."""
        target = self.scale * np.asarray(relative, dtype=np.float64) + self.shift
        if self.space == "depth":
            return np.where(target > 0, target, 0.0)
        with np.errstate(divide="ignore"):
            return np.where(target > 0, 1.0 / np.where(target > 0, target, 1.0), 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {"scale": self.scale, "shift": self.shift, "space": self.space}


@dataclass(frozen=True)
class TeacherOutput:
    """One prediction and what the teacher did to make it.

    Attributes
    ----------
    prediction : ndarray of shape (H, W), float32
        Metric depth in metres (``kind == "metric"``), or the relative map (unitless;
        inverse-depth-like when ``space == "disparity"``).
    kind : {"metric", "relative"}
    space : {"depth", "disparity"}
        What the prediction is affine in (metric predictions: ``"depth"``).
    affine : AffineMap, optional
        The true calibration (emulators of relative teachers only).
    outliers : ndarray of shape (H, W), bool, optional
        Pixels replaced by gross errors (emulators).
    population : ndarray of shape (H, W), bool, optional
        Pixels the outlier rate refers to (``n_valid = population.sum()``).
    info : dict
        JSON-ready record: parameters, per-frame draws, counts.
    """

    prediction: NDArray[np.float32]
    kind: Kind
    space: Space = "depth"
    affine: AffineMap | None = None
    outliers: NDArray[np.bool_] | None = None
    population: NDArray[np.bool_] | None = None
    info: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Teacher(Protocol):
    """A depth teacher: an emulator or a real model behind one interface."""

    #: Registry name of the teacher (``"metric-emulator"``, ``"transformers"``, ...).
    name: str
    #: ``"metric"`` or ``"relative"``.
    kind: Kind
    #: Which :class:`TeacherFrame` arrays it reads: any of ``"rgb"``, ``"depth"``, ``"semantics"``.
    needs: tuple[str, ...]

    def predict(self, frame: TeacherFrame, *, seed: int = 0) -> TeacherOutput:
        """Predict one frame; ``seed`` is the run seed (emulators derive the frame's from it)."""
        ...

    def predict_batch(
        self, frames: Sequence[TeacherFrame], *, seed: int = 0
    ) -> list[TeacherOutput]:
        """Predict several frames (models batch them; emulators loop)."""
        ...

    def params(self) -> dict[str, Any]:
        """The resolved parameters, JSON-ready (recorded with every run)."""
        ...


def teacher_needs(teacher: object) -> frozenset[str]:
    """The frame arrays ``teacher`` reads (:attr:`Teacher.needs`; all of them if it declares none)."""
    return frozenset(getattr(teacher, "needs", FRAME_INPUTS))


def frame_seed_rng(seed: int, index: int, stream: int) -> np.random.Generator:
    """Generator for frame ``index`` of a run with ``seed``; ``stream`` separates teachers."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), int(stream)]))
