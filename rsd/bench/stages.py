"""The stage functions of a benchmark suite: each ``fn(ctx) -> rows`` a pure function of its inputs.

Every function reads its inputs' cache folders (``ctx.input(name)``), writes its outputs into
``ctx.out`` and returns the rows for the results store. They call the project's modules and never
reimplement them: rendering (:mod:`rsd.datasets.rendered`), LiDAR (:mod:`rsd.sensors`), teachers
(:mod:`rsd.teachers`), calibration (:func:`rsd.calib.calibrate`), metrics
(:func:`rsd.metrics.compute`) and the student (:mod:`rsd.student`).
The evaluation stage and the scoring the fused task shares with it are
:mod:`rsd.bench.scoring`, one fit and its rows :mod:`rsd.bench.fits`, the student stage
:mod:`rsd.bench.student_stage`; the names they export are importable from here as well.

Files of a cache entry (names fixed here, read by the next stage):

==============  ================================================================================
stage           files
==============  ================================================================================
render          a rendered drive folder (``docs/dataset-layout.md``)
sensors         ``lidar_<mode>.npy`` (float32 m, 0 = none), ``parallax_<mode>.npy``, ``lidar.json``
teachers        metric: ``metric.npy`` (the relative teacher runs inside the fused pseudo-label task;
                :func:`run_relative_teacher`, its task of the unfused graph, writes ``relative.npy``,
                ``outliers.npy``, ``truth.json``)
pseudo_labels   fused (:func:`calibrate_frame`): ``label_<method>_<space>_<region>.npy`` (m, 0 = invalid)
                only for the labels a student trains on (float32) or a panel shows (float16), and
                ``relative.npy`` for a panel;
                KITTI (:func:`make_pseudo_label`): ``label.npy``
student         ``run/`` (the student's run folder: ``model.pt``, its config and log; the training
                states ``last.pt``/``best.pt`` are dropped once it is done)
==============  ================================================================================
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd.bench._stage_io import SOURCE_FILE, Rows, read_teacher_output
from rsd.bench._stage_io import artifact_row as _artifact
from rsd.bench._stage_io import rendered_drive as _drive
from rsd.bench._stage_io import save_npy as _save
from rsd.bench._stage_io import sweep_memo as _sweep_memo
from rsd.bench.fits import SCATTER_METHOD, SCATTER_PIXELS, scatter_sample
from rsd.bench.fits import calibrate_fit as _calibrate
from rsd.bench.fits import calibration_row as _calibration_row
from rsd.bench.scoring import evaluate_prediction, region_masks, score_prediction, score_regions
from rsd.bench.scoring import ground_truths as _ground_truths
from rsd.bench.scoring import oracle_prediction as _oracle
from rsd.bench.student_stage import student_config, student_row, torch_threads, train_student
from rsd.bench.tasks import StageContext
from rsd.results import names

__all__ = [
    "SCATTER_METHOD",
    "SCATTER_PIXELS",
    "SOURCE_FILE",
    "calibrate_frame",
    "evaluate_prediction",
    "label_file",
    "make_pseudo_label",
    "read_teacher_output",
    "region_masks",
    "relative_teacher_output",
    "render_drive",
    "run_metric_teacher",
    "run_relative_teacher",
    "scan_lidar",
    "scatter_sample",
    "score_prediction",
    "score_regions",
    "student_config",
    "student_row",
    "torch_threads",
    "train_student",
]


# -- render ----------------------------------------------------------------------------------------
def render_drive(ctx: StageContext) -> Rows:
    """Render (or finish rendering) one drive into ``ctx.out``; previews point at its files."""
    from rsd.camera import Camera
    from rsd.datasets.rendered import frame_name
    from rsd.datasets.rendered import render_drive as render
    from rsd.scene import load_recipe

    p = ctx.params
    camera = Camera.kitti().scaled(p["width"], p["height"])
    render(
        ctx.out,
        load_recipe(p["recipe"]),
        seed=p["seed"],
        frames=p["frames"],
        camera=camera,
        spp=p["spp"],
    )
    rows = []
    for i in p["previews"]:
        frame_id = names.frame_id(p["recipe"], p["seed"], i)
        name = frame_name(i)
        rows += [
            _artifact(ctx, frame_id, "rgb", f"rgb/{name}.png"),
            _artifact(ctx, frame_id, "depth", f"depth/{name}.exr"),
            _artifact(ctx, frame_id, "semantics", f"semantics/{name}.png"),
        ]
    return {"artifacts": rows}


# -- sensors ---------------------------------------------------------------------------------------
def scan_lidar(ctx: StageContext) -> Rows:
    """LiDAR scans of one frame in every suite mode (raw and/or annotated).

    ``lidar.json`` holds, per mode, the densities (output image and the native 1242×375 scan), the
    counts, the artefact rates (:func:`rsd.sensors.artefact_rates`: bleeding, through glass,
    dropouts) and the edge errors against the exact depth (:func:`rsd.sensors.edge_errors`).
    """
    from rsd.sensors import (
        LidarParams,
        drive_sweeps,
        edge_errors,
        scan_annotated,
        scan_frame,
    )

    p = ctx.params
    drive = _drive(ctx.input("render"))
    i = p["index"]
    options = dict(p["params"])
    window = int(options.pop("window", 5))
    rounding = options.pop("rounding", "kitti")
    params = LidarParams(**options)
    exact = drive.read_depth(i)
    poses = [drive.world_from_cam(j) for j in range(int(drive.metadata["frames"]))]
    meta: dict[str, Any] = {}
    rows = []
    memo = _sweep_memo(ctx.input("render"))  # the raw sweep of frame i is the annotated maps' too
    for mode in p["modes"]:
        if mode == "raw":  # frame_rng(seed, i), the generator of the drive's sweep i
            scan = scan_frame(
                drive.ray_caster(i), drive.camera, poses[i], drive.cam_from_lidar,
                seed=p["seed"], frame=i, params=params, exact_depth=exact, rounding=rounding,
                memo=memo,
            )  # fmt: skip
        else:  # +-window sweeps along the drive's trajectory, rendered frames or not
            caster_at, built = drive_sweeps(drive, len(poses))
            scan = scan_annotated(
                caster_at, drive.camera, poses, drive.cam_from_lidar, i, seed=p["seed"],
                window=window, params=params, exact_depth=exact, rounding=rounding, built=built,
                memo=memo,
            )  # fmt: skip
        _save(ctx.out / f"lidar_{mode}.npy", scan.depth.astype(np.float32))
        _save(ctx.out / f"parallax_{mode}.npy", scan.parallax)
        summary = scan.metadata()
        keys = (
            "density_garg",
            "density_full",
            "pixels",
            "parallax_pixels",
            "through_glass_pixels",
            "points",
            "artefacts",
            "native_shape",
            "native_density_garg",
            "native_density_full",
            "resample",
        )
        meta[mode] = {k: summary[k] for k in keys}
        share, near = edge_errors(scan.depth, exact)
        meta[mode]["edge_errors"] = {"share": share, "points": near}
        if mode == "annotated":
            meta[mode]["frames"] = summary["frames"]
        if p["preview"]:
            rows.append(_artifact(ctx, p["frame_id"], f"lidar_{mode}", f"lidar_{mode}.npy"))
    (ctx.out / "lidar.json").write_text(json.dumps(meta, sort_keys=True), encoding="utf-8")
    return {"artifacts": rows}


# -- teachers --------------------------------------------------------------------------------------
def run_metric_teacher(ctx: StageContext) -> Rows:
    """The metric teacher's depth of one frame (``metric.npy``)."""
    from rsd.teachers import create
    from rsd.teachers.base import TeacherFrame, teacher_needs

    p = ctx.params
    teacher = create(p["teacher"], **p["params"])
    frame = TeacherFrame.read(_drive(ctx.input("render")), p["index"], teacher_needs(teacher))
    out = teacher.predict(frame, seed=p["seed"])
    _save(ctx.out / "metric.npy", np.asarray(out.prediction, dtype=np.float32))
    rows = [_artifact(ctx, p["frame_id"], "teacher_metric", "metric.npy")] if p["preview"] else []
    return {"artifacts": rows}


def relative_teacher_output(
    p: Mapping[str, Any],
    drive: Any,
    index: int,
    outlier: tuple[str, float],
    *,
    depth: NDArray[np.float32] | None = None,
    semantics: NDArray[np.uint8] | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.bool_], dict[str, Any]]:
    """The relative teacher's map of one frame at one outlier setting, its outlier mask and its true
    map (``{"space", "scale", "shift"}``, scale/shift None when unknown).

    ``p`` holds ``teacher`` (preset), ``params`` (with the suite's ``space``) and ``seed``;
    ``outlier`` is ``(model, rate)``; ``depth`` and ``semantics``: the frame's, when the caller
    has read them (the teacher reads only what it needs, :meth:`TeacherFrame.read`).
    """
    from rsd.teachers import create
    from rsd.teachers.base import TeacherFrame, teacher_needs

    options = dict(p["params"])
    emulated = p["teacher"].endswith("-emulator")
    if emulated:  # the emulator draws the outliers and is told which space its one map is affine in
        if outlier[0] != "none":
            options.update(outlier_model=outlier[0], outlier_rate=outlier[1])
        else:
            options.update(outlier_rate=0.0)
    else:  # a real teacher declares its own space (Depth Anything: disparity) and has no synthetic outliers
        options.pop("space", None)
    teacher = create(p["teacher"], **options)
    frame = TeacherFrame.read(
        drive, index, teacher_needs(teacher), depth=depth, semantics=semantics
    )
    out = teacher.predict(frame, seed=p["seed"])
    if not emulated and out.space != p["params"].get("space", out.space):
        from rsd._validate import RsdInputError

        raise RsdInputError(
            f"relative teacher {p['teacher']!r} declares its output affine in {out.space}, but the suite's "
            f'teachers.relative_output is {p["params"]["space"]!r}; set relative_output = "{out.space}"'
        )
    outliers = out.outliers if out.outliers is not None else np.zeros(out.prediction.shape, bool)
    truth: dict[str, Any] = {"space": out.space, "scale": None, "shift": None}
    if out.affine is not None:
        truth = {
            "space": out.affine.space,
            "scale": float(out.affine.scale),
            "shift": float(out.affine.shift),
        }
    return np.asarray(out.prediction, dtype=np.float32), np.asarray(outliers, dtype=bool), truth


def run_relative_teacher(ctx: StageContext) -> Rows:
    """The relative teacher's output of one frame at one outlier setting, with its true map, as
    files (``relative.npy``, ``outliers.npy``, ``truth.json``): the unfused graph's teacher task
    (the fused pseudo-label task computes it in memory, :func:`calibrate_frame`)."""
    p = ctx.params
    setting = (p["outlier_model"], p["outlier_rate"])
    relative, outliers, truth = relative_teacher_output(
        p, _drive(ctx.input("render")), p["index"], setting
    )
    _save(ctx.out / "relative.npy", relative)
    _save(ctx.out / "outliers.npy", outliers)
    (ctx.out / "truth.json").write_text(json.dumps(truth, sort_keys=True), encoding="utf-8")
    rows = []
    if p["preview"]:
        rows.append(_artifact(ctx, p["frame_id"], "teacher_relative", "relative.npy", setting))
    return {"artifacts": rows}


# -- pseudo-labels ---------------------------------------------------------------------------------
def make_pseudo_label(ctx: StageContext) -> Rows:
    """Calibrate the relative teacher with one method, fit space and fit region (``label.npy``, a
    calibration row with the fit's error against the teacher's true map where one exists)."""

    p = ctx.params
    metric = read_teacher_output(ctx.input("metric"), "metric")
    rel_dir = ctx.input("relative")
    relative = read_teacher_output(rel_dir, "relative")
    truth = json.loads((rel_dir / "truth.json").read_text(encoding="utf-8"))
    region = p.get("fit_region", "uncapped")
    eval_region = None
    if region == "eval":
        from rsd.metrics import valid_mask  # the oracle fit region: crop and valid exact depth

        depth = _drive(ctx.input("render")).read_depth(p["index"])
        eval_region = valid_mask(np.asarray(depth, np.float32), crop=p.get("crop", "garg"))
    from rsd.calib import FrameCalibrator

    frame = FrameCalibrator(metric, relative, region=eval_region)
    result = _calibrate(frame, method=p["method"], space=p["space"], region=region, seed=p["seed"],
                        calib=p["calib"])  # fmt: skip
    _save(ctx.out / "label.npy", result.depth.astype(np.float32))
    row = _calibration_row(p, result, truth, method=p["method"], space=p["space"], region=region)
    rows: Rows = {"calibrations": [row]}
    if p["preview"]:
        kind = f"pseudo_label:{p['method']}:{p['space']}"
        rows["artifacts"] = [
            _artifact(
                ctx, p["frame_id"], kind, "label.npy", (p["outlier_model"], p["outlier_rate"])
            )
        ]
    return rows


def label_file(method: str, space: str, region: str) -> str:
    """The file name of one label in a fused pseudo-label task's cache entry."""
    return f"label_{method}_{space}_{region}.npy"


def calibrate_frame(ctx: StageContext) -> Rows:
    """Every fit of one frame at one outlier setting, each label scored in memory (the fused task).

    The relative teacher runs here (``params["relative_teacher"]``, :func:`relative_teacher_output`;
    its map is written only for a panel, ``params["preview_relative"]``); the metric teacher's map,
    the ground truths and the region masks are read and built once; for each
    ``[method, space, fit_region, seed]`` of ``params["fits"]`` the relative map is calibrated
    (:func:`rsd.calib.calibrate`, a ``calibrations`` row) and the label is scored against every
    ground truth and region (:func:`rsd.metrics.compute`, ``metrics`` rows), as are the relative
    teacher through its true map (the oracle). The rows equal those of one
    :func:`make_pseudo_label` and one :func:`evaluate_prediction` task per label: the label is the
    same float32 array, kept in memory instead of written and read back. Only the labels in
    ``params["keep"]`` (a student's train labels: float32, what the student reads is what was
    scored) and ``params["previews"]`` (panels, headline fit region: float16, a relative error of
    at most 2⁻¹¹ ≈ 4.9e-4 on depths clipped to the metric teacher's cap, invisible in a picture
    and never scored) are written (:func:`label_file`).
    """
    p = ctx.params
    setting = (p["outlier_model"], p["outlier_rate"])
    metric = read_teacher_output(ctx.input("metric"), "metric")
    drive = _drive(ctx.input("render"))
    # Read once for the relative teacher, the exact ground truth, the regions and the eval region
    depth = np.asarray(drive.read_depth(p["index"]), dtype=np.float32)
    semantics = drive.read_semantics(p["index"])
    depth.flags.writeable = semantics.flags.writeable = False  # shared: nobody may write them
    relative, outliers, truth = relative_teacher_output(
        p["relative_teacher"], drive, p["index"], setting, depth=depth, semantics=semantics
    )
    artifacts = []
    if p["preview_relative"]:
        _save(ctx.out / "relative.npy", relative)
        artifacts.append(_artifact(ctx, p["frame_id"], "teacher_relative", "relative.npy", setting))
    sensors = ctx.inputs("sensors") if "sensors" in ctx.spec.input_dirs else []
    gts = _ground_truths(drive, p["index"], p["gt"], sensors, depth=depth)
    clean = ~outliers if p["outlier_model"] != "none" else None
    regions = region_masks(gts, semantics, params=p, clean=clean)
    who = {
        "frame_id": p["frame_id"],
        "outlier_model": p["outlier_model"],
        "outlier_rate": p["outlier_rate"],
    }
    metrics: list[dict[str, Any]] = []
    if truth.get("scale") is not None:  # a teacher without a known true map has no oracle
        oracle = {
            **who,
            "subject": "teacher_relative",
            "method": "oracle",
            "space": truth["space"],
            "fit_region": "-",
        }
        metrics += score_regions(_oracle(relative, truth), gts, regions, identity=oracle, params=p)
    keep = {tuple(k) for k in p["keep"]}
    previews = {tuple(k) for k in p["previews"]}
    eval_region = None
    if any(region == "eval" for _, _, region, _ in p["fits"]):
        from rsd.metrics import valid_mask

        eval_region = valid_mask(depth, crop=p["crop"])
    from rsd.calib import FrameCalibrator

    # The frame's maps checked once; each fit region's pixels, each support and its points
    # computed once and shared by every method and space that fits on them.
    frame = FrameCalibrator(metric, relative, region=eval_region)
    calibrations = []
    for method, space, region, seed in p["fits"]:
        result = _calibrate(frame, method=method, space=space, region=region, seed=seed,
                            calib=p["calib"])  # fmt: skip
        calibrations.append(
            _calibration_row(p, result, truth, method=method, space=space, region=region)
        )
        identity = {**who, "subject": "pseudo_label", "method": method, "space": space,
                    "fit_region": region if method != "baseline" else "-"}  # fmt: skip
        metrics += score_regions(result.depth, gts, regions, identity=identity, params=p)
        name = label_file(method, space, region)
        if (method, space, region) in keep:  # a student trains on it: bit-identical float32
            _save(ctx.out / name, result.depth.astype(np.float32))
        elif (
            method,
            space,
            region,
        ) in previews:  # a panel shows it: float16 (relative error <= 2^-11)
            _save(ctx.out / name, result.depth.astype(np.float16))
        if (method, space, region) in previews:
            artifacts.append(
                _artifact(ctx, p["frame_id"], f"pseudo_label:{method}:{space}", name, setting)
            )
            if method == SCATTER_METHOD:  # the report's calibration scatter
                scatter = f"scatter_{method}_{space}_{region}.npz"
                np.savez_compressed(
                    ctx.out / scatter, **scatter_sample(metric, relative, result, truth, seed=seed)
                )
                artifacts.append(
                    _artifact(ctx, p["frame_id"], f"scatter:{method}:{space}", scatter, setting)
                )
    return {"calibrations": calibrations, "metrics": metrics, "artifacts": artifacts}
