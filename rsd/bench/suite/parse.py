"""Suite data (the TOML layout of ``docs/bench.md``) validated into a :class:`~.spec.Suite`.

:func:`suite_from_dict` reads the tables in file order; the parameter tables (teacher, sensor,
calibration and student params) are checked as typed options by :mod:`.options`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from rsd._validate import RsdInputError, check_choice, check_range, where
from rsd.bench.suite import _known as known
from rsd.bench.suite._table import Table, check_type, read_int, read_names, read_params
from rsd.bench.suite.options import (
    calibration_options,
    check_sensor_params,
    check_student_params,
    check_teacher_params,
)
from rsd.bench.suite.spec import (
    EXTRA_LABEL_SOURCES,
    GT_KINDS,
    RELATIVE_OUTPUTS,
    SENSOR_MODES,
    SPLITS,
    ArtifactSpec,
    CalibrationSpec,
    DriveGroup,
    EvaluationSpec,
    KittiSpec,
    OutlierSetting,
    StudentSpec,
    Suite,
    TeacherSpec,
)

__all__ = ["suite_from_dict"]


def _parse_drives(data: Any, source: str, recipes: tuple[str, ...]) -> tuple[DriveGroup, ...]:
    if not isinstance(data, list) or not data:
        raise RsdInputError(
            f"{where(source, 'drives')}expected a non-empty array of tables [[drives]]"
        )
    drives = []
    seen: dict[tuple[str, int], str] = {}
    for i, item in enumerate(data):
        t = Table(item, path=f"drives[{i}]", source=source)
        recipe = t.get("recipe", kind=str)
        check_choice(recipe, recipes, name=f"field {t.key('recipe')!r}", source=source)
        seeds_value = t.get("seeds", kind=list)
        if not seeds_value:
            raise RsdInputError(f"{where(source, t.key('seeds'))}expected at least one seed")
        seeds = []
        for j, s in enumerate(seeds_value):
            check_type(s, int, source=source, key=f"{t.key('seeds')}[{j}]")
            check_range(s, name=f"field {t.key('seeds')}[{j}]", low=0, source=source)
            if (recipe, s) in seen:
                raise RsdInputError(
                    f"{where(source, t.key('seeds'))}drive {recipe}/s{s} is already listed in "
                    f"{seen[(recipe, s)]}; a drive belongs to one split"
                )
            seen[(recipe, s)] = t.path
            seeds.append(int(s))
        frames = read_int(t, "frames", low=1)
        split = t.get("split", kind=str)
        check_choice(split, SPLITS, name=f"field {t.key('split')!r}", source=source)
        t.finish()
        drives.append(DriveGroup(recipe, tuple(seeds), frames, split))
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
    root = Table(dict(data), path="", source=source)

    head = root.table("suite", required=True)
    name = head.get("name", kind=str)
    if not _PLAIN_NAME.fullmatch(name):  # it names folders (runs/<name>, reports/<name>)
        raise RsdInputError(
            f"{where(source, 'suite.name')}expected a plain name (letters, digits, '_', '-', '.', "
            f"starting with a letter, digit or '_'), got {name!r}"
        )
    description = head.get("description", "", kind=str)
    seed = read_int(head, "seed", 0, low=0)
    head.finish()

    render = root.table("render", required=True)
    width = read_int(render, "width", low=16, high=8192)
    height = read_int(render, "height", low=16, high=8192)
    spp = read_int(render, "spp", 4, low=1, high=4096)
    render.finish()

    drives = _parse_drives(root.get("drives"), source, known.recipes())

    sensors_t = root.table("sensors")
    sensors = read_names(
        sensors_t, "modes", ["raw", "annotated"], known=SENSOR_MODES, allow_empty=True
    )
    sensor_params = read_params(sensors_t, "params")
    sensors_t.finish()
    check_sensor_params(sensor_params, source=source)

    teachers_t = root.table("teachers", required=True)
    metric = TeacherSpec(
        _teacher_name(teachers_t, "metric"), read_params(teachers_t, "metric_params")
    )
    relative = TeacherSpec(
        _teacher_name(teachers_t, "relative"), read_params(teachers_t, "relative_params")
    )
    relative_output = teachers_t.get("relative_output", "disparity", kind=str)
    if relative_output == "match":
        raise RsdInputError(
            f"{where(source, 'teachers.relative_output')}'match' was removed: it built a different "
            "relative teacher per fit space, so depth and disparity rows did not compare the same "
            "model. Now the teacher gives one map per frame and every fit space interprets it; set "
            'relative_output = "disparity" (Depth Anything\'s output, the default) or "depth" '
            "(a depth-affine teacher, an analysis hypothesis)"
        )
    check_choice(
        relative_output, RELATIVE_OUTPUTS, name="field 'teachers.relative_output'", source=source
    )
    if "space" in relative.params:
        raise RsdInputError(
            f"{where(source, 'teachers.relative_params.space')}set the relative teacher's output "
            "space with teachers.relative_output (disparity | depth) instead"
        )
    teachers_t.finish()
    for kind, spec in (("metric", metric), ("relative", relative)):
        check_teacher_params(
            spec.preset, spec.params, source=source, table=f"teachers.{kind}_params"
        )

    calib_t = root.table("calibration", required=True)
    methods = read_names(calib_t, "methods", known=known.calib_methods(), allow_all=True)
    spaces = read_names(
        calib_t, "spaces", ["depth", "disparity"], known=known.calib_spaces(), allow_all=True
    )
    fit_regions = read_names(
        calib_t, "fit_regions", ["uncapped"], known=known.fit_regions(), allow_all=True
    )
    calibration = CalibrationSpec(methods, spaces, read_params(calib_t, "params"), fit_regions)
    calib_t.finish()
    calibration_options(calibration.params, source=source)

    out_t = root.table("outliers")
    models = read_names(
        out_t, "models", [], known=known.outlier_models(), allow_all=True, allow_empty=True
    )
    rates_value = out_t.get("rates", [0.0], kind=list)
    rates: list[float] = []
    for i, r in enumerate(rates_value):
        key = f"outliers.rates[{i}]"
        check_type(r, float, source=source, key=key)
        check_range(r, name=f"field {key!r}", low=0.0, high=0.9, source=source)
        if float(r) in rates:
            raise RsdInputError(f"{where(source, 'outliers.rates')}{r!r} is listed twice")
        rates.append(float(r))
    if not rates:
        raise RsdInputError(
            f"{where(source, 'outliers.rates')}expected at least one rate (0 = clean)"
        )
    if any(r > 0 for r in rates) and not models:
        raise RsdInputError(
            f"{where(source, 'outliers.models')}rates above 0 need at least one outlier model; "
            f"known: {', '.join(known.outlier_models())}"
        )
    out_t.finish()
    if any(r > 0 for r in rates) and not relative.preset.endswith("-emulator"):
        raise RsdInputError(
            f"{where(source, 'outliers.rates')}outlier rates above 0 are drawn by the relative-teacher "
            f"emulator; {relative.preset!r} is a real teacher (its outliers are its own): use rates = [0.0]"
        )

    eval_t = root.table("evaluation")
    gt_default = ["exact", *(f"lidar_{m}" for m in sensors)]
    gt = read_names(eval_t, "gt", gt_default, known=GT_KINDS)
    for g in gt:
        if g.startswith("lidar_") and g[len("lidar_") :] not in sensors:
            raise RsdInputError(
                f"{where(source, 'evaluation.gt')}{g!r} needs sensor mode {g[6:]!r} in sensors.modes"
            )
    metric_names = read_names(eval_t, "metrics", "all", known=known.metric_names(), allow_all=True)
    crop = eval_t.get("crop", "garg", kind=str)
    check_choice(crop, known.crops(), name="field 'evaluation.crop'", source=source)
    classes = read_names(eval_t, "classes", [], known=known.class_names(), allow_empty=True)
    bands = _parse_bands(eval_t.get("bands", [], kind=list), source)
    breakdown_gt = read_names(eval_t, "breakdown_gt", list(gt), known=gt, allow_empty=True)
    breakdown_outliers = eval_t.get("breakdown_outliers", "none", kind=str)
    check_choice(
        breakdown_outliers,
        ("none", "all"),
        name="field 'evaluation.breakdown_outliers'",
        source=source,
    )
    curve_bin, curve_max = _parse_curve(eval_t, metric_names)
    eval_t.finish()
    evaluation = EvaluationSpec(
        gt, metric_names, crop, classes, bands, breakdown_gt, breakdown_outliers == "all",
        curve_bin_m=curve_bin, curve_max_m=curve_max,
    )  # fmt: skip

    art_t = root.table("artifacts")
    art_frames = read_int(art_t, "frames", 2, low=0)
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


def _parse_kitti(root: Table, source: str) -> KittiSpec | None:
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
    frames = read_int(t, "frames", 0, low=0)
    folders = []
    for key in ("metric_predictions", "relative_predictions"):
        value = t.get(key, kind=str)
        if not value:
            raise RsdInputError(
                f"{where(source, t.key(key))}expected a folder (relative to the KITTI root)"
            )
        folders.append(value)
    space = t.get("relative_space", "disparity", kind=str)
    check_choice(space, ("disparity", "depth"), name="field 'kitti.relative_space'", source=source)
    train_split = t.get("train_split", None, kind=str)
    if train_split is not None and not train_split:
        raise RsdInputError(
            f"{where(source, t.key('train_split'))}expected a split name (e.g. 'eigen_train') or a split file"
        )
    train_frames = read_int(t, "train_frames", 0, low=0)
    if train_frames and train_split is None:
        raise RsdInputError(
            f"{where(source, t.key('train_frames'))}given without 'kitti.train_split'"
        )
    sides = t.get("train_sides", "l", kind=str)
    check_choice(sides, ("l", "r", "lr"), name="field 'kitti.train_sides'", source=source)
    t.finish()
    return KittiSpec(
        split,
        gt,
        frames or None,
        folders[0],
        folders[1],
        space,
        train_split,
        train_frames or None,
        sides,
    )


def _teacher_name(t: Table, kind: str) -> str:
    value = t.get(kind, kind=str)
    check_choice(value, known.teacher_names(), name=f"field 'teachers.{kind}'", source=t.source)
    return str(value)


#: Sensor options the runner handles itself; the rest are :class:`rsd.sensors.LidarParams` fields.
def _parse_bands(value: list[Any], source: str) -> tuple[tuple[float, float], ...]:
    bands = []
    for i, b in enumerate(value):
        key = f"evaluation.bands[{i}]"
        if not (isinstance(b, list) and len(b) == 2):
            raise RsdInputError(f"{where(source, key)}expected [low, high] in metres, got {b!r}")
        for v in b:
            check_type(v, float, source=source, key=key)
        lo, hi = float(b[0]), float(b[1])
        if not 0 <= lo < hi:
            raise RsdInputError(f"{where(source, key)}expected 0 <= low < high, got {b!r}")
        bands.append((lo, hi))
    return tuple(bands)


#: At most this many bins in the error-vs-distance curve (rows per prediction and ground truth).
MAX_CURVE_BINS = 200


def _parse_curve(t: Table, metrics: tuple[str, ...]) -> tuple[float | None, float]:
    """``evaluation.curve_bin_m`` (None: no curve) and ``curve_max_m``, metres, checked."""
    raw_bin = t.get("curve_bin_m", None, kind=float)
    raw_max = t.get("curve_max_m", 80.0, kind=float)
    if raw_bin is None:
        if "curve_max_m" in t.data:
            raise RsdInputError(
                f"{where(t.source, t.key('curve_max_m'))}given without 'evaluation.curve_bin_m'"
            )
        return None, float(raw_max)
    check_range(
        raw_bin, name=f"field {t.key('curve_bin_m')!r}", low=0, low_open=True, source=t.source
    )
    check_range(raw_max, name=f"field {t.key('curve_max_m')!r}", low=raw_bin, source=t.source)
    bin_m, max_m = float(raw_bin), float(raw_max)
    n = max_m / bin_m
    if abs(n - round(n)) > 1e-9 * n:
        raise RsdInputError(
            f"{where(t.source, t.key('curve_max_m'))}expected a whole number of {bin_m:g} m bins, "
            f"got {max_m:g} m ({n:.3g} bins)"
        )
    if round(n) > MAX_CURVE_BINS:
        raise RsdInputError(
            f"{where(t.source, t.key('curve_bin_m'))}{max_m:g} m / {bin_m:g} m is {round(n)} bins; "
            f"at most {MAX_CURVE_BINS} (each is a metric row per prediction and frame)"
        )
    if "abs_rel" not in metrics:
        raise RsdInputError(f"{where(t.source, t.key('curve_bin_m'))}the curve is AbsRel per bin: "
                            "add 'abs_rel' to evaluation.metrics or remove curve_bin_m")  # fmt: skip
    return bin_m, max_m


def _parse_student(
    root: Table,
    source: str,
    methods: tuple[str, ...],
    spaces: tuple[str, ...],
    models: tuple[str, ...],
    rates: list[float],
    drives: tuple[DriveGroup, ...],
) -> StudentSpec | None:
    if "student" not in root.data:
        root.used.add("student")
        return None
    t = root.table("student")
    preset = t.get("preset", kind=str)
    check_choice(preset, known.student_presets(), name="field 'student.preset'", source=source)
    sources = read_names(t, "label_sources", known=(*methods, *EXTRA_LABEL_SOURCES))
    space = t.get("space", spaces[0], kind=str)
    check_choice(space, spaces, name="field 'student.space'", source=source)
    model = t.get("outlier_model", "none", kind=str)
    check_choice(model, ("none", *models), name="field 'student.outlier_model'", source=source)
    rate = float(t.get("outlier_rate", 0.0, kind=float))
    if model == "none":
        if rate != 0.0:
            raise RsdInputError(
                f"{where(source, 'student.outlier_rate')}must be 0 with outlier_model 'none'"
            )
    elif rate not in rates or rate == 0.0:
        raise RsdInputError(
            f"{where(source, 'student.outlier_rate')}{rate!r} is not a positive rate of outliers.rates "
            f"({', '.join(f'{r:g}' for r in rates)})"
        )
    if model == "none" and 0.0 not in rates:
        raise RsdInputError(f"{where(source, 'student')}clean labels need rate 0 in outliers.rates")
    params = read_params(t, "params")
    threads = read_int(t, "threads", 1, low=1, high=256)
    at_once = read_int(t, "at_once", low=1, high=256) if "at_once" in t.data else None
    t.finish()
    if (splits := {d.split for d in drives}) != set(SPLITS):
        raise RsdInputError(
            f"{where(source, 'drives')}a suite with a [student] needs train and test drives, "
            f"got splits: {', '.join(sorted(splits))}"
        )
    check_student_params(preset, params, source=source)
    return StudentSpec(preset, sources, space, OutlierSetting(model, rate), params, threads,
                       at_once)  # fmt: skip
