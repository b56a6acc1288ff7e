"""The stage functions of a benchmark suite: each ``fn(ctx) -> rows`` a pure function of its inputs.

Every function reads its inputs' cache folders (``ctx.input(name)``), writes its outputs into
``ctx.out`` and returns the rows for the results store. They call the project's modules and never
reimplement them: rendering (:mod:`rsd.datasets.rendered`), LiDAR (:mod:`rsd.sensors`), teachers
(:mod:`rsd.teachers`), calibration (:func:`rsd.calib.calibrate`), metrics
(:func:`rsd.metrics.compute`) and the student (:mod:`rsd.student`).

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

import contextlib
import functools
import json
import math
import time
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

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

Rows = dict[str, list[dict[str, Any]]]


def _save(path: Path, array: NDArray[Any]) -> None:
    np.save(path, np.ascontiguousarray(array), allow_pickle=False)


def _load(path: Path) -> NDArray[Any]:
    return np.load(path, allow_pickle=False)


#: A teacher task that validated a user's file instead of copying it writes this (KITTI).
SOURCE_FILE = "source.json"


def read_teacher_output(folder: Path, kind: str) -> NDArray[np.float32]:
    """The ``kind`` ('metric' or 'relative') map of a teacher task's cache entry: its ``.npy``, or
    the user's prediction file that :data:`SOURCE_FILE` points at (float32)."""
    path = folder / f"{kind}.npy"
    if path.is_file():
        return _load(path)
    from rsd.io import read_depth

    source = json.loads((folder / SOURCE_FILE).read_text(encoding="utf-8"))
    pred = read_depth(Path(source["file"]), negative=source["negative"])
    return np.ascontiguousarray(pred, dtype=np.float32)


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """torch's CPU thread count set to ``threads`` inside the block (a suite's student threads)."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


@functools.lru_cache(maxsize=2)
def _drive_reader(folder: str, stamp: float) -> Any:
    from rsd.datasets.rendered import RenderedDrive

    return RenderedDrive(folder)


def _drive(folder: Path) -> Any:
    """The drive's reader, kept per process for the next task of the same drive: its scene and
    Mitsuba scene (seconds to build) are then built once per worker, not once per frame."""
    return _drive_reader(str(folder), _stamp(folder))


def _stamp(folder: Path) -> float:
    """When the drive in ``folder`` was last written (its manifest's mtime): the per-process
    caches of a drive are keyed by folder and stamp, so a re-rendered drive is not served stale."""
    manifest = folder / "manifest.json"
    return manifest.stat().st_mtime if manifest.exists() else 0.0


@functools.lru_cache(maxsize=2)
def _sweep_memo(folder: str, stamp: float) -> Any:
    """Traced LiDAR sweeps of one drive, kept per process for the drive's next frames' windows
    (frame ``i + 1``'s ±5 sweeps are frame ``i``'s but one; :class:`rsd.sensors.SweepMemo`)."""
    from rsd.sensors import SweepMemo

    return SweepMemo(maxsize=24)


def _artifact(
    ctx: StageContext,
    frame_id: str,
    kind: str,
    relative: str,
    setting: tuple[str, float] = ("none", 0.0),
) -> dict[str, Any]:
    return {
        "frame_id": frame_id, "kind": kind, "outlier_model": setting[0],
        "outlier_rate": float(setting[1]), "path": ctx.artifact_path(relative),
    }  # fmt: skip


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
        frame_rng,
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
    for mode in p["modes"]:
        if mode == "raw":
            scan = scan_frame(
                drive.ray_caster(i), drive.camera, poses[i], drive.cam_from_lidar,
                rng=frame_rng(p["seed"], i), params=params, exact_depth=exact, rounding=rounding,
            )  # fmt: skip
        else:  # +-window sweeps along the drive's trajectory, rendered frames or not
            caster_at, built = drive_sweeps(drive, len(poses))
            memo = _sweep_memo(str(ctx.input("render")), _stamp(ctx.input("render")))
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
def _teacher_frame(drive: Any, i: int) -> Any:
    from rsd.teachers.base import TeacherFrame

    return TeacherFrame(
        name=drive.frame_names[i] if i < len(drive.frame_names) else f"{i:06d}", index=i,
        rgb=drive.read_rgb(i), depth=drive.read_depth(i), semantics=drive.read_semantics(i),
        camera=drive.camera,
    )  # fmt: skip


def run_metric_teacher(ctx: StageContext) -> Rows:
    """The metric teacher's depth of one frame (``metric.npy``)."""
    from rsd.teachers import create

    p = ctx.params
    teacher = create(p["teacher"], **p["params"])
    out = teacher.predict(_teacher_frame(_drive(ctx.input("render")), p["index"]), seed=p["seed"])
    _save(ctx.out / "metric.npy", np.asarray(out.prediction, dtype=np.float32))
    rows = [_artifact(ctx, p["frame_id"], "teacher_metric", "metric.npy")] if p["preview"] else []
    return {"artifacts": rows}


def relative_teacher_output(
    p: Mapping[str, Any], drive: Any, index: int, outlier: tuple[str, float]
) -> tuple[NDArray[np.float32], NDArray[np.bool_], dict[str, Any]]:
    """The relative teacher's map of one frame at one outlier setting, its outlier mask and its true
    map (``{"space", "scale", "shift"}``, scale/shift None when unknown).

    ``p`` holds ``teacher`` (preset), ``params`` (with the suite's ``space``) and ``seed``;
    ``outlier`` is ``(model, rate)``.
    """
    from rsd.teachers import create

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
    out = teacher.predict(_teacher_frame(drive, index), seed=p["seed"])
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


def _true_map(truth: Mapping[str, Any], space: str) -> tuple[float | None, float | None]:
    """The relative teacher's true ``target ≈ scale·rel + shift`` in ``space`` (None if not affine there)."""
    if truth.get("space") != space or truth.get("scale") is None:
        return None, None
    return float(truth["scale"]), float(truth["shift"])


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
    extra: dict[str, Any] = {}
    if region == "eval":  # the oracle region: crop and valid ground truth (exact depth)
        from rsd.metrics import valid_mask

        drive = _drive(ctx.input("render"))
        extra["region"] = valid_mask(
            np.asarray(drive.read_depth(p["index"]), np.float32), crop=p.get("crop", "garg")
        )
    result = _calibrate(
        metric,
        relative,
        method=p["method"],
        space=p["space"],
        region=region,
        seed=p["seed"],
        calib=p["calib"],
        extra=extra,
    )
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


def _calibrate(
    metric: NDArray[np.float32],
    relative: NDArray[np.float32],
    *,
    method: str,
    space: str,
    region: str,
    seed: int,
    calib: Mapping[str, Any],
    extra: Mapping[str, Any],
) -> Any:
    from rsd.calib import calibrate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # fallbacks are recorded in the row instead
        return calibrate(metric, relative, method=method, space=space, fit_region=region, seed=seed,
                         **extra, **calib)  # fmt: skip


def _calibration_row(
    p: Mapping[str, Any],
    result: Any,
    truth: Mapping[str, Any],
    *,
    method: str,
    space: str,
    region: str,
) -> dict[str, Any]:
    """The ``calibrations`` row of one fit (with its error against the teacher's true map)."""
    true_scale, true_shift = _true_map(truth, space)
    scale_error = None
    if true_scale and result.scale is not None:
        scale_error = result.scale / true_scale - 1.0
    return {
        "frame_id": p["frame_id"], "method": method, "space": space,
        "fit_region": "-" if method == "baseline" else region,
        "outlier_model": p["outlier_model"], "outlier_rate": p["outlier_rate"],
        "status": "fallback" if result.fallback else "ok",
        "scale": result.scale, "shift": result.shift,
        "true_scale": true_scale, "true_shift": true_shift, "scale_error": scale_error,
        "inlier_fraction": result.inlier_fraction, "n_support": result.n_support,
        "n_invalidated": result.n_invalidated,
        "calib_ms": 1000.0 * result.timings.get("total", 0.0), "error": result.reason,
    }  # fmt: skip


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
    relative, outliers, truth = relative_teacher_output(
        p["relative_teacher"], drive, p["index"], setting
    )
    artifacts = []
    if p["preview_relative"]:
        _save(ctx.out / "relative.npy", relative)
        artifacts.append(_artifact(ctx, p["frame_id"], "teacher_relative", "relative.npy", setting))
    sensors = ctx.inputs("sensors") if "sensors" in ctx.spec.input_dirs else []
    gts = _ground_truths(ctx, drive, p["index"], p["gt"], sensors)
    clean = ~outliers if p["outlier_model"] != "none" else None
    regions = region_masks(gts, drive.read_semantics(p["index"]), params=p, clean=clean)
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
    extra: dict[str, Any] = {}
    calibrations = []
    for method, space, region, seed in p["fits"]:
        if (
            region == "eval" and "region" not in extra
        ):  # the oracle region: crop and valid exact depth
            from rsd.metrics import valid_mask

            exact = np.asarray(drive.read_depth(p["index"]), np.float32)
            extra["region"] = valid_mask(exact, crop=p["crop"])
        result = _calibrate(metric, relative, method=method, space=space, region=region, seed=seed,
                            calib=p["calib"], extra=extra if region == "eval" else {})  # fmt: skip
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


#: The method whose preview fits get a calibration-scatter artifact (the paper's headline).
SCATTER_METHOD = "masked_ransac"
#: At most this many pixels in a scatter artifact.
SCATTER_PIXELS = 5000


def scatter_sample(
    metric: NDArray[np.float32],
    relative: NDArray[np.float32],
    result: Any,
    truth: Mapping[str, Any],
    *,
    seed: int,
) -> dict[str, Any]:
    """The arrays of a ``scatter:<method>:<space>`` artifact: one fit's points in its fit space.

    A uniform subsample (at most :data:`SCATTER_PIXELS`, seeded) of the pixels with a finite
    relative value and a finite metric depth > 0: ``metric`` (the metric teacher in the fit
    space's unit, m or 1/m), ``relative`` (no unit), ``support`` (the fit used the pixel) and
    ``inlier`` (a support pixel with ``|metric - (s·relative + t)| <= threshold``, the definition
    of the row's ``inlier_fraction``); the fitted ``scale``, ``shift`` (the ``calibrations`` row;
    NaN on fallback), the teacher's ``true_scale``, ``true_shift`` (NaN where it is not affine
    in this space), ``threshold``, ``n_valid`` (pixels sampled from), ``space`` and ``unit``.
    """
    from rsd.calib.spaces import SPACES

    fit_space = SPACES[result.space]
    with np.errstate(invalid="ignore", divide="ignore"):
        valid = np.isfinite(relative) & np.isfinite(metric) & (metric > 0)
    index = np.flatnonzero(valid)
    if index.size > SCATTER_PIXELS:
        index = np.sort(np.random.default_rng(seed).choice(index, SCATTER_PIXELS, replace=False))
    rel = relative.ravel()[index].astype(np.float64)
    target = fit_space.to_target(metric.ravel()[index].astype(np.float64))
    support = (
        result.support.ravel()[index] if result.support is not None else np.zeros(index.size, bool)
    )
    nan = float("nan")
    scale = nan if result.scale is None else float(result.scale)
    shift = nan if result.shift is None else float(result.shift)
    threshold = nan if result.threshold is None else float(result.threshold)
    inlier = support & (np.abs(target - (scale * rel + shift)) <= threshold)
    true_scale, true_shift = _true_map(truth, result.space)
    return {
        "metric": target.astype(np.float32), "relative": rel.astype(np.float32),
        "support": support.astype(bool), "inlier": inlier.astype(bool),
        "scale": np.float64(scale), "shift": np.float64(shift),
        "true_scale": np.float64(nan if true_scale is None else true_scale),
        "true_shift": np.float64(nan if true_shift is None else true_shift),
        "threshold": np.float64(threshold), "n_valid": np.int64(np.count_nonzero(valid)),
        "space": np.str_(result.space), "unit": np.str_(fit_space.unit),
    }  # fmt: skip


# -- evaluation ------------------------------------------------------------------------------------
def _regions(
    gt: NDArray[np.float32],
    semantics: NDArray[np.uint8],
    classes: Iterable[str],
    bands: Iterable[Sequence[float]],
    clean: NDArray[np.bool_] | None = None,
) -> list[tuple[str, NDArray[np.bool_] | None]]:
    from rsd.classes import CLASS_NAMES

    ids = {name: cid for cid, name in CLASS_NAMES.items()}
    out: list[tuple[str, NDArray[np.bool_] | None]] = [("all", None)]
    if (
        clean is not None
    ):  # pixels the relative teacher did not corrupt: robustness without the damage
        out.append(("clean", clean))
    out += [(f"class:{name}", semantics == ids[name]) for name in classes]
    for lo, hi in bands:
        out.append((f"band:{lo:g}-{hi:g}", (gt >= lo) & (gt < hi)))
    return out


Regions = dict[str, list[tuple[str, NDArray[np.bool_] | None]]]


def region_masks(
    gts: Mapping[str, NDArray[np.float32]],
    semantics: NDArray[np.uint8],
    *,
    params: Mapping[str, Any],
    clean: NDArray[np.bool_] | None = None,
) -> Regions:
    """The scored regions of each ground truth, ``{gt: [(region, mask or None), ...]}``: ``all``,
    ``clean`` (with ``clean``), and for ``params["breakdown_gt"]`` the classes and distance bands."""
    out = {}
    for gt_name, gt in gts.items():
        regions = _regions(gt, semantics, params["classes"], params["bands"], clean)
        if gt_name not in params["breakdown_gt"]:
            regions = regions[: 1 if clean is None else 2]
        out[gt_name] = regions
    return out


def score_regions(
    pred: NDArray[np.floating],
    gts: Mapping[str, NDArray[np.float32]],
    regions: Regions,
    *,
    identity: Mapping[str, Any],
    params: Mapping[str, Any],
) -> list[dict[str, Any]]:
    """Metric rows of one prediction against the ground truths ``gts`` over their ``regions``
    (:func:`region_masks`, built once per frame). Undefined metrics (no valid pixel) are NULL."""
    from rsd.metrics import EmptyFrameWarning, compute

    keep = set(params["metrics"])
    rows = []
    for gt_name, gt_regions in regions.items():
        gt = gts[gt_name]
        for region, mask in gt_regions:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", EmptyFrameWarning)
                values = compute(pred, gt, crop=params["crop"], mask=mask)
            for metric, value in values.items():
                if metric not in keep:
                    continue
                v = float(value)
                rows.append({**identity, "gt": gt_name, "region": region, "metric": metric,
                             "value": None if math.isnan(v) else v})  # fmt: skip
    return rows


def score_prediction(
    pred: NDArray[np.floating],
    gts: Mapping[str, NDArray[np.float32]],
    semantics: NDArray[np.uint8],
    *,
    identity: Mapping[str, Any],
    params: Mapping[str, Any],
    clean: NDArray[np.bool_] | None = None,
) -> list[dict[str, Any]]:
    """Metric rows of one prediction against every ground truth, overall and per region.

    ``identity`` fills the rows' frame_id, subject, method, space, fit_region, outlier_model,
    outlier_rate. With ``clean`` (pixels that are not relative-teacher outliers), a ``clean`` region
    is scored for every ground truth. Undefined metrics (no valid pixel in a region) are NULL.
    """
    regions = region_masks(gts, semantics, params=params, clean=clean)
    return score_regions(pred, gts, regions, identity=identity, params=params)


def _ground_truths(
    ctx: StageContext, drive: Any, index: int, names: Sequence[str], sensors: Sequence[Path]
) -> dict[str, NDArray[np.float32]]:
    out = {}
    for name in names:
        if name == "exact":
            out[name] = np.asarray(drive.read_depth(index), dtype=np.float32)
        else:
            mode = name[len("lidar_") :]
            (folder,) = sensors
            out[name] = _load(folder / f"lidar_{mode}.npy")
    return out


def _oracle(relative: NDArray[np.float32], truth: Mapping[str, Any]) -> NDArray[np.float32]:
    """The relative teacher mapped through the inverse of its true affine map (0 where not positive)."""
    target = relative.astype(np.float64) * float(truth["scale"]) + float(truth["shift"])
    if truth["space"] == "disparity":
        with np.errstate(divide="ignore"):
            target = np.where(target > 0, 1.0 / np.where(target > 0, target, 1.0), 0.0)
    return np.where(np.isfinite(target) & (target > 0), target, 0.0).astype(np.float32)


def evaluate_prediction(ctx: StageContext) -> Rows:
    """Metric rows of one prediction (pseudo-label, metric teacher, or relative-teacher oracle)."""
    p = ctx.params
    pred_dir = ctx.input("prediction")
    space = p["space"]
    if p["subject"] == "pseudo_label":
        pred = _load(pred_dir / "label.npy")
    elif p["subject"] == "teacher_metric":
        pred = _load(pred_dir / "metric.npy")
    else:
        truth = json.loads((pred_dir / "truth.json").read_text(encoding="utf-8"))
        if truth.get("scale") is None:  # a teacher without a known true map has no oracle
            return {"metrics": []}
        pred = _oracle(_load(pred_dir / "relative.npy"), truth)
        space = truth["space"]
    drive = _drive(ctx.input("render"))
    sensors = ctx.inputs("sensors") if "sensors" in ctx.spec.input_dirs else []
    gts = _ground_truths(ctx, drive, p["index"], p["gt"], sensors)
    identity = {
        "frame_id": p["frame_id"], "subject": p["subject"], "method": p["method"], "space": space,
        "fit_region": p.get("fit_region", "-"),
        "outlier_model": p["outlier_model"], "outlier_rate": p["outlier_rate"],
    }  # fmt: skip
    clean = None
    if p["outlier_model"] != "none" and "relative" in ctx.spec.input_dirs:
        clean = ~_load(ctx.input("relative") / "outliers.npy")
    rows = score_prediction(
        pred, gts, drive.read_semantics(p["index"]), identity=identity, params=p, clean=clean
    )
    return {"metrics": rows}


# -- student ---------------------------------------------------------------------------------------
def train_student(ctx: StageContext) -> Rows:
    """Train a student on the train frames' labels (resuming from its checkpoint) and score it on
    the test frames against every ground truth; its predictions on the preview test frames
    (``params["previews"]``) are artifacts of kind ``student:<label source>:<space>``."""
    p = ctx.params
    with torch_threads(p["threads"]):  # training and prediction: the suite's thread count
        return _train_and_score(ctx, p)


def _train_and_score(ctx: StageContext, p: Mapping[str, Any]) -> Rows:
    from rsd.student.data import StudentSample
    from rsd.student.prediction import predict
    from rsd.student.training import train

    drives = {(r, s): _drive(path) for (r, s), path in zip(p["drives"], ctx.inputs("renders"))}
    labels = ctx.inputs("labels") if "labels" in ctx.spec.input_dirs else None
    samples = []
    for j, (recipe, seed, index, frame_id) in enumerate(p["train"]):
        drive = drives[(recipe, seed)]
        label = (
            drive.read_depth(index)
            if labels is None
            else _load(labels[j] / p.get("label_file", "label.npy"))
        )
        samples.append(
            StudentSample(
                rgb=drive.read_rgb(index), label=np.asarray(label, np.float32), name=frame_id
            )
        )
    start = time.perf_counter()
    result = train(
        samples, ctx.out / "run", config=student_config(p), resume=True, show_progress=False,
        threads=p["threads"], data_description={"label_source": p["label_source"], "frames": len(samples)},
    )  # fmt: skip
    train_s = time.perf_counter() - start
    sensors = ctx.inputs("sensors") if "sensors" in ctx.spec.input_dirs else []
    metrics: list[dict[str, Any]] = []
    artifacts: list[dict[str, Any]] = []
    previews = set(p.get("previews", ()))
    for j, (recipe, seed, index, frame_id) in enumerate(p["test"]):
        drive = drives[(recipe, seed)]
        pred = predict(result.model, drive.read_rgb(index))
        if frame_id in previews:  # the report's Fig. 3-style panel: the student's prediction
            relative = f"predictions/{j:06d}.npy"
            (ctx.out / "predictions").mkdir(parents=True, exist_ok=True)
            _save(ctx.out / relative, np.asarray(pred, dtype=np.float32))
            kind = f"student:{p['label_source']}:{p['space']}"
            artifacts.append(
                _artifact(ctx, frame_id, kind, relative, (p["outlier_model"], p["outlier_rate"]))
            )
        gts = _ground_truths(ctx, drive, index, p["gt"], sensors[j : j + 1])
        identity = {
            "frame_id": frame_id, "subject": "student", "method": p["label_source"], "space": p["space"],
            "fit_region": p.get("fit_region", "-"),
            "outlier_model": p["outlier_model"], "outlier_rate": p["outlier_rate"],
        }  # fmt: skip
        metrics += score_prediction(
            np.asarray(pred), gts, drive.read_semantics(index), identity=identity, params=p
        )
    _drop_train_states(ctx.out / "run")
    return {
        "students": [student_row(ctx, result.model, n_train=len(samples), train_s=train_s)],
        "metrics": metrics, "artifacts": artifacts,
    }  # fmt: skip


def _drop_train_states(run: Path) -> None:
    """Delete a finished run's training states (``last.pt``, ``best.pt``: weights + optimizer, 3×
    ``model.pt``): a done cache entry is never resumed, and the report reads ``model.pt`` only."""
    if (run / "model.pt").is_file():
        for name in ("last.pt", "best.pt"):
            (run / name).unlink(missing_ok=True)


def student_config(p: Mapping[str, Any]) -> Any:
    """The :class:`~rsd.student.config.TrainConfig` of a student task: its preset, overrides and seed."""
    from rsd.student.config import get_preset

    overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in p["overrides"].items()}
    return get_preset(p["preset"]).with_overrides(**overrides, seed=p["seed"])


def student_row(
    ctx: StageContext, model: Any, *, n_train: int, train_s: float, dataset: str = "synthetic"
) -> dict[str, Any]:
    """The ``students`` row of a trained student task (``dataset``: the frames it trained on)."""
    from rsd.student.model import count_parameters

    p = ctx.params
    return {
        "student_id": names.student_id(p["label_source"], p["space"], p["preset"], dataset=dataset), "dataset": dataset,
        "label_source": p["label_source"],
        "space": p["space"], "preset": p["preset"], "status": "done", "train_s": train_s,
        "n_train": n_train, "n_params": count_parameters(model), "run_dir": ctx.artifact_path("run"),
        "error": None,
    }  # fmt: skip
