"""The suite objects: frozen, validated specs of what a benchmark runs (built by :mod:`.parse`)."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from rsd.results import names

if TYPE_CHECKING:
    from rsd.calib import CalibrationOptions

__all__ = [
    "EXTRA_LABEL_SOURCES",
    "GT_KINDS",
    "RELATIVE_OUTPUTS",
    "SENSOR_MODES",
    "SPLITS",
    "ArtifactSpec",
    "CalibrationSpec",
    "DriveGroup",
    "EvaluationSpec",
    "FrameRef",
    "KittiSpec",
    "OutlierSetting",
    "StudentSpec",
    "Suite",
    "TeacherSpec",
]

SENSOR_MODES = ("raw", "annotated")
SPLITS = ("train", "test")
#: Ground truths a prediction is scored against: exact rendered depth, or a LiDAR mode.
GT_KINDS = ("exact", "lidar_raw", "lidar_annotated")
#: What the relative teacher's one map per frame is affine in: "disparity" (Depth Anything / MiDaS,
#: the default) or "depth" (a teacher that outputs depth: a named analysis hypothesis).
RELATIVE_OUTPUTS = ("disparity", "depth")
#: Label sources a student can train on besides the calibration methods.
EXTRA_LABEL_SOURCES = ("exact",)


@dataclass(frozen=True)
class DriveGroup:
    """A group of drives: one drive per seed of one recipe, all in one split."""

    recipe: str
    seeds: tuple[int, ...]
    frames: int
    split: str


@dataclass(frozen=True, order=True)
class FrameRef:
    """One frame of the suite: drive (recipe, seed), index and split."""

    recipe: str
    seed: int
    index: int
    split: str

    @property
    def frame_id(self) -> str:
        """``'<recipe>/s<seed>/f<index:06d>'``, the store's frame id."""
        return names.frame_id(self.recipe, self.seed, self.index)


@dataclass(frozen=True, order=True)
class OutlierSetting:
    """One point of the relative teacher's outlier grid; ``("none", 0.0)`` means no outliers."""

    model: str
    rate: float

    @property
    def label(self) -> str:
        return "clean" if self.model == "none" else f"{self.model} {self.rate:g}"


@dataclass(frozen=True)
class TeacherSpec:
    """A registered teacher and its parameters: ``rsd.teachers.create(name, **params)``."""

    preset: str  # the registry name, e.g. "metric-emulator"
    params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class CalibrationSpec:
    """Methods × fit spaces × fit regions, and parameters passed to every ``calibrate`` call."""

    methods: tuple[str, ...]
    spaces: tuple[str, ...]
    params: Mapping[str, Any] = field(default_factory=dict)
    #: Fit regions (:mod:`rsd.calib.regions`); the first is the headline one.
    fit_regions: tuple[str, ...] = ("uncapped",)

    def options(self, **per_task: Any) -> CalibrationOptions:
        """The typed options of one task: ``params`` plus ``method``, ``space``, ... of the task.

        ``params`` stays the suite's plain table (its content hash, the tasks' parameters); this
        is its validated view, :class:`rsd.calib.CalibrationOptions`.
        """
        from rsd.calib import CalibrationOptions

        return CalibrationOptions.from_mapping({**self.params, **per_task})


@dataclass(frozen=True)
class EvaluationSpec:
    """What predictions are scored against and how they are broken down."""

    gt: tuple[str, ...]
    metrics: tuple[str, ...]
    crop: str
    classes: tuple[str, ...]
    bands: tuple[tuple[float, float], ...]
    #: Ground truths the class/band breakdowns are computed for ("all" always is, for every gt).
    breakdown_gt: tuple[str, ...]
    #: Breakdowns at every outlier setting, or only at the clean one (they cost most of the
    #: evaluation time).
    breakdown_all_outliers: bool = False
    #: Width (m) of the bins of the error-vs-distance curve: AbsRel per bin of ground-truth depth
    #: (regions ``bin:<lo>-<hi>``) for the ``breakdown_gt`` ground truths; None = no curve.
    curve_bin_m: float | None = None
    #: The curve's bins cover ``[0, curve_max_m)`` m (a whole number of bins).
    curve_max_m: float = 80.0


@dataclass(frozen=True)
class ArtifactSpec:
    """Preview arrays for the report's qualitative panels."""

    frames: int  # frames with previews (test frames first), 0 = none
    all_outliers: bool  # previews for every outlier setting, or only the clean one


@dataclass(frozen=True)
class StudentSpec:
    """Students to train: one per label source, on the train split, scored on the test split."""

    preset: str
    label_sources: tuple[str, ...]
    space: str
    outlier: OutlierSetting
    params: Mapping[str, Any] = field(default_factory=dict)
    #: torch CPU threads of training; fixed by the suite (not by the executor) because the
    #: thread count changes float reductions, and results must not depend on where they ran.
    threads: int = 1
    #: At most this many students train at once on a local pool (None: as many as the cores hold
    #: by their threads). Where a student runs, not what it computes: no task key depends on it.
    at_once: int | None = None


@dataclass(frozen=True)
class KittiSpec:
    """The suite's real-KITTI part (``[kitti]``), planned only when a KITTI root is given.

    The folders are names relative to the KITTI root (or absolute paths) of the user's
    precomputed teacher outputs, one file per frame named ``<KittiFrame.file_stem>.{exr,png,npy}``.
    """

    split: str = "eigen_benchmark"  # a shipped split name, or a split file (relative to the root)
    gt: str = "annotated"  # annotated | velodyne
    frames: int | None = None  # at most this many usable frames (split order); None = all
    metric_predictions: str = ""
    relative_predictions: str = ""
    relative_space: str = "disparity"  # what the relative predictions are affine in
    #: Frames pseudo-labeled for the suite's students (``[student]``), e.g. ``"eigen_train"``;
    #: None = no student on KITTI. Students are scored on ``split``.
    train_split: str | None = None
    train_frames: int | None = None  # at most this many usable training frames; None = all
    #: Cameras of the training split: the Eigen list names each of its 22,600 frames once per
    #: camera; "l" (the default) is the paper's ~23k training images, "lr" uses both (45,200).
    train_sides: str = "l"

    @property
    def gt_name(self) -> str:
        """The ``metrics.gt`` label: KITTI's annotated maps or its raw Velodyne scans."""
        return "lidar_annotated" if self.gt == "annotated" else "lidar_raw"


@dataclass(frozen=True)
class Suite:
    """A validated benchmark suite (see the module docstring and ``docs/bench.md``)."""

    name: str
    description: str
    seed: int
    width: int
    height: int
    spp: int
    drives: tuple[DriveGroup, ...]
    sensors: tuple[str, ...]
    sensor_params: Mapping[str, Any]
    metric_teacher: TeacherSpec
    relative_teacher: TeacherSpec
    calibration: CalibrationSpec
    outlier_models: tuple[str, ...]
    outlier_rates: tuple[float, ...]
    evaluation: EvaluationSpec
    artifacts: ArtifactSpec
    student: StudentSpec | None
    #: What the relative teacher's one map per frame is affine in: "disparity" (Depth Anything /
    #: MiDaS) or "depth" (a depth-affine teacher: an analysis hypothesis). Every fit space
    #: interprets that same map.
    relative_output: str = "disparity"
    #: Real KITTI frames to calibrate and evaluate when a KITTI root is given (``[kitti]``).
    kitti: KittiSpec | None = None
    source: str = ""  # the file it came from (not part of the hash)

    # -- derived views ----------------------------------------------------------------------
    def frames(self) -> list[FrameRef]:
        """Every frame of the suite, in file order."""
        return [
            FrameRef(d.recipe, seed, i, d.split)
            for d in self.drives
            for seed in d.seeds
            for i in range(d.frames)
        ]

    def outlier_settings(self) -> list[OutlierSetting]:
        """The outlier grid, with rate 0 of every model collapsed into one ``("none", 0)``."""
        out: list[OutlierSetting] = []
        if 0.0 in self.outlier_rates or not self.outlier_models:
            out.append(OutlierSetting("none", 0.0))
        for model in self.outlier_models:
            out.extend(OutlierSetting(model, rate) for rate in self.outlier_rates if rate > 0)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The resolved suite as plain data (TOML layout; :func:`suite_from_dict` reads it back)."""
        d: dict[str, Any] = {
            "suite": {"name": self.name, "description": self.description, "seed": self.seed},
            "render": {"width": self.width, "height": self.height, "spp": self.spp},
            "drives": [
                {"recipe": d.recipe, "seeds": list(d.seeds), "frames": d.frames, "split": d.split}
                for d in self.drives
            ],
            "sensors": {"modes": list(self.sensors), "params": dict(self.sensor_params)},
            "teachers": {
                "metric": self.metric_teacher.preset,
                "metric_params": dict(self.metric_teacher.params),
                "relative": self.relative_teacher.preset,
                "relative_params": dict(self.relative_teacher.params),
                "relative_output": self.relative_output,
            },
            "calibration": {
                "methods": list(self.calibration.methods),
                "spaces": list(self.calibration.spaces),
                "fit_regions": list(self.calibration.fit_regions),
                "params": dict(self.calibration.params),
            },
            "outliers": {"models": list(self.outlier_models), "rates": list(self.outlier_rates)},
            "evaluation": {
                "gt": list(self.evaluation.gt),
                "metrics": list(self.evaluation.metrics),
                "crop": self.evaluation.crop,
                "classes": list(self.evaluation.classes),
                "bands": [list(b) for b in self.evaluation.bands],
                "breakdown_gt": list(self.evaluation.breakdown_gt),
                "breakdown_outliers": "all" if self.evaluation.breakdown_all_outliers else "none",
            },
            "artifacts": {
                "frames": self.artifacts.frames,
                "outliers": "all" if self.artifacts.all_outliers else "none",
            },
        }
        if self.evaluation.curve_bin_m is not None:  # absent: the hash of a suite without a curve
            d["evaluation"]["curve_bin_m"] = self.evaluation.curve_bin_m
            d["evaluation"]["curve_max_m"] = self.evaluation.curve_max_m
        if self.kitti is not None:
            k = self.kitti
            d["kitti"] = {
                "split": k.split, "gt": k.gt, "metric_predictions": k.metric_predictions,
                "relative_predictions": k.relative_predictions, "relative_space": k.relative_space,
                **({"frames": k.frames} if k.frames is not None else {}),
                **({"train_split": k.train_split} if k.train_split is not None else {}),
                **({"train_frames": k.train_frames} if k.train_frames is not None else {}),
                **({"train_sides": k.train_sides} if k.train_split is not None else {}),
            }  # fmt: skip
        if self.student is not None:
            s = self.student
            d["student"] = {
                "preset": s.preset,
                "label_sources": list(s.label_sources),
                "space": s.space,
                "outlier_model": s.outlier.model,
                "outlier_rate": s.outlier.rate,
                "params": dict(s.params),
                "threads": s.threads,
            }
            if s.at_once is not None:  # absent when unset: the suites' hashes stay as they were
                d["student"]["at_once"] = s.at_once
        return d

    @property
    def content_hash(self) -> str:
        """SHA-256 (hex, 16 chars) of the resolved suite, independent of where it was loaded from."""
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]
