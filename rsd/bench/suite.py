"""Benchmark suites: TOML files parsed into frozen, validated :class:`Suite` objects.

A suite says *what* to run, never *where* (paths come from flags): the drives to render (recipe,
seeds, frame count, split), the resolution and samples per pixel, the LiDAR modes, the two teacher
presets, the calibration methods and fit spaces, the relative teacher's outlier models × rate
grid, what to evaluate against and how (crop, metrics, class and distance-band breakdowns), the
preview artifacts for the report and the students to train. Every key is checked on load; an
unknown key or a bad value raises :class:`~rsd._validate.RsdInputError` naming the file, the key
and what is allowed. See ``docs/bench.md`` for the file format.

Suites are found by name in the package's ``rsd/data/suites/`` folder (package data, so a wheel
install has them too) or given as
a path (:func:`load_suite`).
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from rsd._validate import RsdInputError, check_choice, check_range, where

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "GT_KINDS",
    "SENSOR_MODES",
    "SPLITS",
    "SUITES_DIR",
    "ArtifactSpec",
    "CalibrationSpec",
    "DriveSpec",
    "EvaluationSpec",
    "FrameRef",
    "KittiSpec",
    "OutlierSetting",
    "StudentSpec",
    "Suite",
    "TeacherSpec",
    "list_suites",
    "load_suite",
    "suite_from_dict",
    "suite_path",
]

#: The shipped suites (package data: ``rsd/data/suites/``).
SUITES_DIR = Path(__file__).resolve().parents[1] / "data" / "suites"

SENSOR_MODES = ("raw", "annotated")
SPLITS = ("train", "test")
#: Ground truths a prediction is scored against: exact rendered depth, or a LiDAR mode.
GT_KINDS = ("exact", "lidar_raw", "lidar_annotated")
#: What the relative teacher's one map per frame is affine in: "disparity" (Depth Anything / MiDaS,
#: the default) or "depth" (a teacher that outputs depth: a named analysis hypothesis).
RELATIVE_OUTPUTS = ("disparity", "depth")
#: Label sources a student can train on besides the calibration methods.
EXTRA_LABEL_SOURCES = ("exact",)


# -- registries of the stages' modules (imported lazily: rsd.bench loads without them) ----------
def _calib_methods() -> tuple[str, ...]:
    from rsd.calib import METHODS

    return tuple(METHODS)


def _calib_spaces() -> tuple[str, ...]:
    from rsd.calib import SPACES

    return tuple(SPACES)


def _metric_names() -> tuple[str, ...]:
    from rsd.metrics import METRIC_KEYS

    return (*METRIC_KEYS, "n_valid")


def _fit_regions() -> tuple[str, ...]:
    from rsd.calib import FIT_REGIONS

    return tuple(FIT_REGIONS)


def _check_calibration_params(params: Mapping[str, Any], source: str) -> None:
    """Unknown ``[calibration] params`` keys and bad values fail at load, not after rendering."""
    import difflib
    import inspect

    from rsd.calib import calibrate
    from rsd.calib.estimators import FitConfig, make_config

    # calibrate's own keywords (less those each task sets) plus the estimator options it passes on
    per_task = {"method", "space", "fit_region", "seed", "valid", "region"}
    keywords = {n for n, prm in inspect.signature(calibrate).parameters.items() if prm.kind is prm.KEYWORD_ONLY}
    estimator = set(FitConfig.__dataclass_fields__)
    allowed = (keywords - per_task) | estimator
    for key in params:
        if key not in allowed:
            near = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise RsdInputError(
                f"{where(source, f'calibration.params.{key}')}unknown calibration parameter{hint}; "
                f"known: {', '.join(sorted(allowed))}"
            )
    config = {k: v for k, v in params.items() if k in estimator}
    try:
        make_config(**{"threshold": 0.1, **config})
    except RsdInputError as exc:
        raise RsdInputError(f"{where(source, 'calibration.params')}{exc}") from None
    for key in ("low", "high"):
        if key in params:
            check_range(params[key], name=f"field 'calibration.params.{key}'", low=0.0, high=100.0, source=source)
    if "metric_cap" in params:
        check_range(params["metric_cap"], name="field 'calibration.params.metric_cap'", low=0.0, low_open=True, source=source)


def _crops() -> tuple[str, ...]:
    from rsd.metrics import CROPS

    return tuple(CROPS)


def _class_names() -> tuple[str, ...]:
    from rsd.classes import CLASS_NAMES

    return tuple(CLASS_NAMES.values())


def _recipes() -> tuple[str, ...]:
    from rsd.scene import list_recipes

    return tuple(list_recipes())


def _teacher_names() -> tuple[str, ...]:
    from rsd.teachers import registry

    return tuple(registry.names())


def _outlier_models() -> tuple[str, ...]:
    from rsd.teachers.outliers import OUTLIER_MODELS

    return tuple(OUTLIER_MODELS)


def _student_presets() -> tuple[str, ...]:
    from rsd.student.config import PRESETS

    return tuple(PRESETS)


# -- the suite objects ---------------------------------------------------------------------------
@dataclass(frozen=True)
class DriveSpec:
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
        return f"{self.recipe}/s{self.seed}/f{self.index:06d}"

    @property
    def drive_id(self) -> str:
        return f"{self.recipe}/s{self.seed}"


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
    drives: tuple[DriveSpec, ...]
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
        return d

    @property
    def content_hash(self) -> str:
        """SHA-256 (hex, 16 chars) of the resolved suite, independent of where it was loaded from."""
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


# -- parsing -------------------------------------------------------------------------------------
class _Table:
    """A TOML table being read: every key must be consumed, the rest are errors."""

    def __init__(self, data: Any, *, path: str, source: str) -> None:
        if not isinstance(data, dict):
            raise RsdInputError(f"{where(source, path)}expected a table, got {type(data).__name__}")
        self.data = data
        self.path = path
        self.source = source
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def get(self, name: str, default: Any = ..., *, kind: type | tuple[type, ...] | None = None) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is ...:
                raise RsdInputError(f"{where(self.source, self.key(name))}required key is missing")
            return default
        value = self.data[name]
        if kind is not None:
            _check_type(value, kind, source=self.source, key=self.key(name))
        return value

    def table(self, name: str, *, required: bool = False) -> _Table:
        if required or name in self.data:
            return _Table(self.get(name), path=self.key(name), source=self.source)
        self.used.add(name)
        return _Table({}, path=self.key(name), source=self.source)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            known = ", ".join(sorted(self.used))
            raise RsdInputError(
                f"{where(self.source, self.key(unknown[0]))}unknown key; known keys here: {known}"
            )


def _type_name(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(k.__name__ for k in kinds)


def _check_type(value: Any, kind: type | tuple[type, ...], *, source: str, key: str) -> None:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    ok = isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        ok = True
    if not ok:
        raise RsdInputError(
            f"{where(source, key)}expected {_type_name(kind)}, got {type(value).__name__} {value!r}"
        )


def _int(t: _Table, name: str, default: Any = ..., *, low: int | None = None, high: int | None = None) -> int:
    value = t.get(name, default, kind=int)
    check_range(value, name=f"field {t.key(name)!r}", low=low, high=high, source=t.source)
    return int(value)


def _names(
    t: _Table,
    name: str,
    default: Any = ...,
    *,
    known: Iterable[str] | None,
    allow_all: bool = False,
    allow_empty: bool = False,
) -> tuple[str, ...]:
    value = t.get(name, default, kind=(list, str))
    known_list = None if known is None else list(known)
    if isinstance(value, str):
        if allow_all and value == "all" and known_list is not None:
            return tuple(known_list)
        value = [value]
    out: list[str] = []
    for i, item in enumerate(value):
        _check_type(item, str, source=t.source, key=f"{t.key(name)}[{i}]")
        if known_list is not None:
            check_choice(item, known_list, name=f"field {t.key(name)!r}", source=t.source)
        if item in out:
            raise RsdInputError(f"{where(t.source, t.key(name))}{item!r} is listed twice")
        out.append(item)
    if not out and not allow_empty:
        raise RsdInputError(f"{where(t.source, t.key(name))}expected at least one name, got none")
    return tuple(out)


def _params(t: _Table, name: str) -> Mapping[str, Any]:
    """A parameter table, read-only (the suite is immutable)."""
    value = t.get(name, {}, kind=dict)
    return MappingProxyType(copy.deepcopy(value))


def _parse_drives(data: Any, source: str, recipes: tuple[str, ...]) -> tuple[DriveSpec, ...]:
    if not isinstance(data, list) or not data:
        raise RsdInputError(f"{where(source, 'drives')}expected a non-empty array of tables [[drives]]")
    drives = []
    seen: dict[tuple[str, int], str] = {}
    for i, item in enumerate(data):
        t = _Table(item, path=f"drives[{i}]", source=source)
        recipe = t.get("recipe", kind=str)
        check_choice(recipe, recipes, name=f"field {t.key('recipe')!r}", source=source)
        seeds_value = t.get("seeds", kind=list)
        if not seeds_value:
            raise RsdInputError(f"{where(source, t.key('seeds'))}expected at least one seed")
        seeds = []
        for j, s in enumerate(seeds_value):
            _check_type(s, int, source=source, key=f"{t.key('seeds')}[{j}]")
            check_range(s, name=f"field {t.key('seeds')}[{j}]", low=0, source=source)
            if (recipe, s) in seen:
                raise RsdInputError(
                    f"{where(source, t.key('seeds'))}drive {recipe}/s{s} is already listed in "
                    f"{seen[(recipe, s)]}; a drive belongs to one split"
                )
            seen[(recipe, s)] = t.path
            seeds.append(int(s))
        frames = _int(t, "frames", low=1)
        split = t.get("split", kind=str)
        check_choice(split, SPLITS, name=f"field {t.key('split')!r}", source=source)
        t.finish()
        drives.append(DriveSpec(recipe, tuple(seeds), frames, split))
    return tuple(drives)


_PLAIN_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}")


def suite_from_dict(data: Mapping[str, Any], *, source: str = "<suite>") -> Suite:
    """Validate suite data (the TOML layout, see ``docs/bench.md``) into a :class:`Suite`.

    Raises
    ------
    RsdInputError
        On an unknown key or a bad value; the message names ``source``, the key and the
        allowed values.
    """
    root = _Table(dict(data), path="", source=source)

    head = root.table("suite", required=True)
    name = head.get("name", kind=str)
    if not _PLAIN_NAME.fullmatch(name):  # it names folders (runs/<name>, reports/<name>)
        raise RsdInputError(
            f"{where(source, 'suite.name')}expected a plain name (letters, digits, '_', '-', '.', "
            f"starting with a letter, digit or '_'), got {name!r}"
        )
    description = head.get("description", "", kind=str)
    seed = _int(head, "seed", 0, low=0)
    head.finish()

    render = root.table("render", required=True)
    width = _int(render, "width", low=16, high=8192)
    height = _int(render, "height", low=16, high=8192)
    spp = _int(render, "spp", 4, low=1, high=4096)
    render.finish()

    drives = _parse_drives(root.get("drives"), source, _recipes())

    sensors_t = root.table("sensors")
    sensors = _names(sensors_t, "modes", ["raw", "annotated"], known=SENSOR_MODES, allow_empty=True)
    sensor_params = _params(sensors_t, "params")
    sensors_t.finish()
    _check_sensor_params(sensor_params, source)

    teachers_t = root.table("teachers", required=True)
    metric = TeacherSpec(
        _teacher_name(teachers_t, "metric"), _params(teachers_t, "metric_params")
    )
    relative = TeacherSpec(
        _teacher_name(teachers_t, "relative"), _params(teachers_t, "relative_params")
    )
    relative_output = teachers_t.get("relative_output", "disparity", kind=str)
    if relative_output == "match":
        raise RsdInputError(
            f"{where(source, 'teachers.relative_output')}'match' was removed: it built a different "
            "relative teacher per fit space, so depth and disparity rows did not compare the same "
            "model. Now the teacher gives one map per frame and every fit space interprets it; set "
            "relative_output = \"disparity\" (Depth Anything's output, the default) or \"depth\" "
            "(a depth-affine teacher, an analysis hypothesis)"
        )
    check_choice(relative_output, RELATIVE_OUTPUTS, name="field 'teachers.relative_output'", source=source)
    if "space" in relative.params:
        raise RsdInputError(
            f"{where(source, 'teachers.relative_params.space')}set the relative teacher's output "
            "space with teachers.relative_output (disparity | depth) instead"
        )
    teachers_t.finish()
    for kind, spec in (("metric", metric), ("relative", relative)):
        _check_teacher(spec, f"teachers.{kind}_params", source)

    calib_t = root.table("calibration", required=True)
    methods = _names(calib_t, "methods", known=_calib_methods(), allow_all=True)
    spaces = _names(calib_t, "spaces", ["depth", "disparity"], known=_calib_spaces(), allow_all=True)
    fit_regions = _names(calib_t, "fit_regions", ["uncapped"], known=_fit_regions(), allow_all=True)
    calibration = CalibrationSpec(methods, spaces, _params(calib_t, "params"), fit_regions)
    calib_t.finish()
    _check_calibration_params(calibration.params, source)

    out_t = root.table("outliers")
    models = _names(out_t, "models", [], known=_outlier_models(), allow_all=True, allow_empty=True)
    rates_value = out_t.get("rates", [0.0], kind=list)
    rates: list[float] = []
    for i, r in enumerate(rates_value):
        key = f"outliers.rates[{i}]"
        _check_type(r, float, source=source, key=key)
        check_range(r, name=f"field {key!r}", low=0.0, high=0.9, source=source)
        if float(r) in rates:
            raise RsdInputError(f"{where(source, 'outliers.rates')}{r!r} is listed twice")
        rates.append(float(r))
    if not rates:
        raise RsdInputError(f"{where(source, 'outliers.rates')}expected at least one rate (0 = clean)")
    if any(r > 0 for r in rates) and not models:
        raise RsdInputError(
            f"{where(source, 'outliers.models')}rates above 0 need at least one outlier model; "
            f"known: {', '.join(_outlier_models())}"
        )
    out_t.finish()
    if any(r > 0 for r in rates) and not relative.preset.endswith("-emulator"):
        raise RsdInputError(
            f"{where(source, 'outliers.rates')}outlier rates above 0 are drawn by the relative-teacher "
            f"emulator; {relative.preset!r} is a real teacher (its outliers are its own): use rates = [0.0]"
        )

    eval_t = root.table("evaluation")
    gt_default = ["exact", *(f"lidar_{m}" for m in sensors)]
    gt = _names(eval_t, "gt", gt_default, known=GT_KINDS)
    for g in gt:
        if g.startswith("lidar_") and g[len("lidar_") :] not in sensors:
            raise RsdInputError(
                f"{where(source, 'evaluation.gt')}{g!r} needs sensor mode {g[6:]!r} in sensors.modes"
            )
    metric_names = _names(eval_t, "metrics", "all", known=_metric_names(), allow_all=True)
    crop = eval_t.get("crop", "garg", kind=str)
    check_choice(crop, _crops(), name="field 'evaluation.crop'", source=source)
    classes = _names(eval_t, "classes", [], known=_class_names(), allow_empty=True)
    bands = _parse_bands(eval_t.get("bands", [], kind=list), source)
    breakdown_gt = _names(eval_t, "breakdown_gt", list(gt), known=gt, allow_empty=True)
    breakdown_outliers = eval_t.get("breakdown_outliers", "none", kind=str)
    check_choice(breakdown_outliers, ("none", "all"), name="field 'evaluation.breakdown_outliers'", source=source)
    eval_t.finish()
    evaluation = EvaluationSpec(
        gt, metric_names, crop, classes, bands, breakdown_gt, breakdown_outliers == "all"
    )

    art_t = root.table("artifacts")
    art_frames = _int(art_t, "frames", 2, low=0)
    art_outliers = art_t.get("outliers", "none", kind=str)
    check_choice(art_outliers, ("none", "all"), name="field 'artifacts.outliers'", source=source)
    art_t.finish()
    artifacts = ArtifactSpec(art_frames, art_outliers == "all")

    student = _parse_student(root, source, methods, spaces, models, rates, drives)
    kitti = _parse_kitti(root, source)
    root.finish()
    return Suite(
        name=name,
        description=description,
        seed=seed,
        width=width,
        height=height,
        spp=spp,
        drives=drives,
        sensors=sensors,
        sensor_params=sensor_params,
        metric_teacher=metric,
        relative_teacher=relative,
        calibration=calibration,
        outlier_models=models,
        outlier_rates=tuple(rates),
        evaluation=evaluation,
        artifacts=artifacts,
        student=student,
        relative_output=relative_output,
        kitti=kitti,
        source=source,
    )


def _parse_kitti(root: _Table, source: str) -> KittiSpec | None:
    if "kitti" not in root.data:
        root.used.add("kitti")
        return None
    from rsd.datasets.kitti import GT_SOURCES

    t = root.table("kitti")
    split = t.get("split", "eigen_benchmark", kind=str)
    if not split:
        raise RsdInputError(f"{where(source, 'kitti.split')}expected a split name or a split file")
    gt = t.get("gt", "annotated", kind=str)
    check_choice(gt, GT_SOURCES, name="field 'kitti.gt'", source=source)
    frames = _int(t, "frames", 0, low=0)
    folders = []
    for key in ("metric_predictions", "relative_predictions"):
        value = t.get(key, kind=str)
        if not value:
            raise RsdInputError(f"{where(source, t.key(key))}expected a folder (relative to the KITTI root)")
        folders.append(value)
    space = t.get("relative_space", "disparity", kind=str)
    check_choice(space, ("disparity", "depth"), name="field 'kitti.relative_space'", source=source)
    train_split = t.get("train_split", None, kind=str)
    if train_split is not None and not train_split:
        raise RsdInputError(
            f"{where(source, t.key('train_split'))}expected a split name (e.g. 'eigen_train') or a split file"
        )
    train_frames = _int(t, "train_frames", 0, low=0)
    if train_frames and train_split is None:
        raise RsdInputError(f"{where(source, t.key('train_frames'))}given without 'kitti.train_split'")
    sides = t.get("train_sides", "l", kind=str)
    check_choice(sides, ("l", "r", "lr"), name="field 'kitti.train_sides'", source=source)
    t.finish()
    return KittiSpec(split, gt, frames or None, folders[0], folders[1], space, train_split, train_frames or None,
                     sides)


def _teacher_name(t: _Table, kind: str) -> str:
    value = t.get(kind, kind=str)
    check_choice(value, _teacher_names(), name=f"field 'teachers.{kind}'", source=t.source)
    return str(value)


#: Sensor options the runner handles itself; the rest are :class:`rsd.sensors.LidarParams` fields.
SCAN_OPTIONS = ("window", "rounding")


def _check_sensor_params(params: Mapping[str, Any], source: str) -> None:
    from dataclasses import fields

    from rsd.sensors import LidarParams

    known = [f.name for f in fields(LidarParams)]
    lidar = {k: v for k, v in params.items() if k not in SCAN_OPTIONS}
    for key in lidar:
        check_choice(key, [*known, *SCAN_OPTIONS], name="field 'sensors.params' key", source=source)
    try:
        LidarParams(**lidar)
    except (TypeError, RsdInputError) as exc:
        raise RsdInputError(f"{where(source, 'sensors.params')}{exc}") from None
    if "window" in params:
        _check_type(params["window"], int, source=source, key="sensors.params.window")
        check_range(params["window"], name="field 'sensors.params.window'", low=0, source=source)
    if "rounding" in params:
        check_choice(params["rounding"], ("kitti", "exact"), name="field 'sensors.params.rounding'", source=source)


def _check_teacher(spec: TeacherSpec, key: str, source: str) -> None:
    """Build emulators once to validate their parameters (real models are not loaded here)."""
    for name in ("outlier_rate", "outlier_model"):
        if name in spec.params:
            raise RsdInputError(f"{where(source, key)}{name!r} is set by the [outliers] grid, not here")
    if not spec.preset.endswith("-emulator"):
        return
    from rsd.teachers import create

    try:
        create(spec.preset, **spec.params)
    except RsdInputError as exc:
        raise RsdInputError(f"{where(source, key)}{exc}") from None


def _parse_bands(value: list[Any], source: str) -> tuple[tuple[float, float], ...]:
    bands = []
    for i, b in enumerate(value):
        key = f"evaluation.bands[{i}]"
        if not (isinstance(b, list) and len(b) == 2):
            raise RsdInputError(f"{where(source, key)}expected [low, high] in metres, got {b!r}")
        for v in b:
            _check_type(v, float, source=source, key=key)
        lo, hi = float(b[0]), float(b[1])
        if not 0 <= lo < hi:
            raise RsdInputError(f"{where(source, key)}expected 0 <= low < high, got {b!r}")
        bands.append((lo, hi))
    return tuple(bands)


def _parse_student(
    root: _Table,
    source: str,
    methods: tuple[str, ...],
    spaces: tuple[str, ...],
    models: tuple[str, ...],
    rates: list[float],
    drives: tuple[DriveSpec, ...],
) -> StudentSpec | None:
    if "student" not in root.data:
        root.used.add("student")
        return None
    t = root.table("student")
    preset = t.get("preset", kind=str)
    check_choice(preset, _student_presets(), name="field 'student.preset'", source=source)
    sources = _names(t, "label_sources", known=(*methods, *EXTRA_LABEL_SOURCES))
    space = t.get("space", spaces[0], kind=str)
    check_choice(space, spaces, name="field 'student.space'", source=source)
    model = t.get("outlier_model", "none", kind=str)
    check_choice(model, ("none", *models), name="field 'student.outlier_model'", source=source)
    rate = float(t.get("outlier_rate", 0.0, kind=float))
    if model == "none":
        if rate != 0.0:
            raise RsdInputError(f"{where(source, 'student.outlier_rate')}must be 0 with outlier_model 'none'")
    elif rate not in rates or rate == 0.0:
        raise RsdInputError(
            f"{where(source, 'student.outlier_rate')}{rate!r} is not a positive rate of outliers.rates "
            f"({', '.join(f'{r:g}' for r in rates)})"
        )
    if model == "none" and 0.0 not in rates:
        raise RsdInputError(f"{where(source, 'student')}clean labels need rate 0 in outliers.rates")
    params = _params(t, "params")
    threads = _int(t, "threads", 1, low=1, high=256)
    t.finish()
    splits = {d.split for d in drives}
    if splits != set(SPLITS):
        raise RsdInputError(
            f"{where(source, 'drives')}a suite with a [student] needs train and test drives, "
            f"got splits: {', '.join(sorted(splits))}"
        )
    try:
        from rsd.student.config import get_preset

        get_preset(preset).with_overrides(**{k: tuple(v) if isinstance(v, list) else v for k, v in params.items()})
    except (TypeError, RsdInputError) as exc:
        raise RsdInputError(f"{where(source, 'student.params')}{exc}") from None
    return StudentSpec(preset, sources, space, OutlierSetting(model, rate), params, threads)


# -- the registry of suite files -------------------------------------------------------------------
def list_suites(folder: Path | None = None) -> list[str]:
    """Names of the suites in ``folder`` (default :data:`SUITES_DIR`), sorted."""
    folder = SUITES_DIR if folder is None else folder
    return sorted(p.stem for p in folder.glob("*.toml"))


def suite_path(name_or_path: str | Path, *, folder: Path | None = None) -> Path:
    """Resolve a suite name (``rsd/data/suites/<name>.toml``) or a path to an existing TOML file."""
    folder = SUITES_DIR if folder is None else folder
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.is_file():
        if not candidate.is_file():
            raise RsdInputError(f"{candidate}: no such suite file")
        return candidate
    named = folder / f"{name_or_path}.toml"
    if not named.is_file():
        raise RsdInputError(
            f"unknown suite {str(name_or_path)!r}; known: {', '.join(list_suites(folder))} "
            f"(in {folder}), or give a path to a .toml file"
        )
    return named


def load_suite(name_or_path: str | Path, *, folder: Path | None = None) -> Suite:
    """Load and validate a suite by name or path (see :func:`suite_from_dict`)."""
    path = suite_path(name_or_path, folder=folder)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise RsdInputError(f"{path}: not valid TOML: {exc}") from exc
    return suite_from_dict(data, source=str(path))

