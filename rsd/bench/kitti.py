"""The real-KITTI part of a suite: calibrate and evaluate the user's teacher outputs on KITTI.

Planned only when the suite has a ``[kitti]`` table *and* a KITTI root is given
(``rsd bench run SUITE --kitti PATH`` or ``RSD_KITTI_ROOT``). For every usable frame of the split
(:class:`rsd.datasets.kitti.KittiDataset`; frames with missing pieces are reported once) that has
both precomputed predictions (``<KittiFrame.file_stem>.{exr,png,npy}`` in the suite's two
prediction folders; frames lacking one are reported and skipped):

=============  ===================================  =========================================
stage          one task per                         does
=============  ===================================  =========================================
teachers       frame × {metric, relative}           copies the prediction file into the cache
                                                    (``metric.npy`` / ``relative.npy``)
pseudo_labels  frame × method × space               :func:`rsd.bench.stages.make_pseudo_label`
evaluation     frame × (method × space + metric     scores against the KITTI ground truth
               teacher)                             (annotated → ``lidar_annotated``, Velodyne
                                                    → ``lidar_raw``) with the suite's crop
=============  ===================================  =========================================

Each task reads its own frame from disk, so memory stays flat whatever the number of frames.
Task keys hash the input files' paths, sizes and modification times: a replaced prediction or
ground-truth file recomputes exactly the tasks that read it. Frames are stored with
``frames.dataset = 'kitti'`` and ``frame_id = KittiFrame.name``; the relative teacher's true map
is unknown on real data, so calibrations have no ``true_scale``/``true_shift``.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError
from rsd.bench.tasks import StageContext, Task, derive_seed, task_key

if TYPE_CHECKING:
    from rsd.bench.plan import Plan
    from rsd.datasets.kitti import KittiFrame

__all__ = ["KittiPlan", "add_kitti", "evaluate_kitti", "load_kitti_prediction", "read_kitti_gt"]

Rows = dict[str, list[dict[str, Any]]]
_FN = "rsd.bench.kitti"


@dataclass
class KittiPlan:
    """What the KITTI part of a plan holds: its frames, notes for the user and task lookups."""

    root: Path
    frame_rows: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    metric: dict[str, Task] = field(default_factory=dict)
    relative: dict[str, Task] = field(default_factory=dict)
    labels: dict[tuple[str, str, str], Task] = field(default_factory=dict)  # (frame_id, method, space)


def _stamp(path: Path) -> list[Any]:
    """Path, size and mtime of a file: part of the task key, so a changed file is recomputed."""
    st = path.stat()
    return [str(path.resolve()), st.st_size, st.st_mtime_ns]


def _folder(root: Path, name: str, key: str) -> Path:
    folder = Path(name).expanduser()
    folder = folder if folder.is_absolute() else root / folder
    if not folder.is_dir():
        raise RsdInputError(
            f"suite [kitti] {key} = {name!r}: {folder} is not a folder (a folder relative to the "
            f"KITTI root {root}, or an absolute path, holding <drive>_<frame:010d>_<side>.npy|png|exr)"
        )
    return folder


def _split(root: Path, split: str) -> str | Path:
    from rsd.datasets.kitti import SPLITS

    if split in SPLITS:
        return split
    path = Path(split).expanduser()
    return path if path.is_absolute() else root / path


def _task(stage: str, label: str, fn: str, params: dict[str, Any], inputs: dict[str, Any]) -> Task:
    from rsd.bench.plan import STAGE_VERSIONS

    params = {"dataset": "kitti", **params}
    return Task(
        key=task_key(stage, STAGE_VERSIONS[stage], params, inputs), stage=stage, label=label,
        fn=fn if ":" in fn else f"{_FN}:{fn}", params=params, inputs=inputs,
    )  # fmt: skip


def _gt_file(frame: KittiFrame, root: Path, gt: str) -> Path:
    if gt == "annotated":
        return next(p for p in frame.annotated_paths(root) if p.is_file())
    return frame.velodyne_path(root)


def add_kitti(plan: Plan, root: Path) -> KittiPlan:
    """Add the KITTI tasks of ``plan.suite`` (which has a ``[kitti]`` table) for KITTI at ``root``.

    Raises
    ------
    RsdInputError
        A prediction folder does not exist, or holds two files for one frame (before any task runs).
    """
    from rsd.datasets.kitti import KittiDataset
    from rsd.io import list_frames

    suite = plan.suite
    spec = suite.kitti
    assert spec is not None
    kp = KittiPlan(Path(root))
    metric_dir = _folder(kp.root, spec.metric_predictions, "metric_predictions")
    relative_dir = _folder(kp.root, spec.relative_predictions, "relative_predictions")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the missing pieces go into the notes instead
        ds = KittiDataset(kp.root, split=_split(kp.root, spec.split), gt=spec.gt)
    kp.notes.append(ds.summary())
    frames = list(ds.frames)
    if spec.frames is not None and len(frames) > spec.frames:
        kp.notes.append(f"KITTI: [kitti] frames = {spec.frames}: the first {spec.frames} of {len(frames)} usable frames")
        frames = frames[: spec.frames]
    metric_files, relative_files = list_frames(metric_dir), list_frames(relative_dir)
    for what, files, folder in (("metric", metric_files, metric_dir), ("relative", relative_files, relative_dir)):
        absent = [f.file_stem for f in frames if f.file_stem not in files]
        if absent:
            shown = ", ".join(absent[:5]) + (f", … and {len(absent) - 5} more" if len(absent) > 5 else "")
            kp.notes.append(f"KITTI: {len(absent)} frame(s) have no {what} prediction in {folder}; skipped: {shown}")
    usable = [f for f in frames if f.file_stem in metric_files and f.file_stem in relative_files]
    kp.notes.append(f"KITTI: {len(usable)} frame(s) calibrated and evaluated (gt: {spec.gt_name})")

    ev = suite.evaluation
    eval_params = {
        "gt_name": spec.gt_name, "gt_source": spec.gt, "metrics": list(ev.metrics), "crop": ev.crop,
        "bands": [list(b) for b in ev.bands],
    }  # fmt: skip
    split_name = "train" if "train" in str(spec.split) else "test"
    for f in usable:
        calib = ds.calibration(f)
        width, height = calib.image_size
        kp.frame_rows.append(
            {
                "frame_id": f.name, "dataset": "kitti", "recipe": None, "seed": None,
                "frame_index": f.index, "split": split_name, "width": width, "height": height,
                "path": str(f.image_path(kp.root).parents[2]),
            }
        )  # fmt: skip
        base = {"frame_id": f.name, "index": f.index, "shape": [height, width]}
        kp.metric[f.name] = plan.add(
            _task("teachers", f"{f.name} metric files", "load_kitti_prediction",
                  {**base, "kind": "metric", "file": _stamp(metric_files[f.file_stem])}, {})
        )  # fmt: skip
        kp.relative[f.name] = plan.add(
            _task("teachers", f"{f.name} relative files {spec.relative_space}", "load_kitti_prediction",
                  {**base, "kind": "relative", "space": spec.relative_space,
                   "file": _stamp(relative_files[f.file_stem])}, {})
        )  # fmt: skip
        gt_params = {
            **base, **eval_params, "gt_file": _stamp(_gt_file(f, kp.root, spec.gt)),
            "calib_dir": str(f.calib_dir(kp.root)), "camera_id": f.camera_id,
        }  # fmt: skip
        plan.add(
            _task("evaluation", f"{f.name} teacher_metric", "evaluate_kitti",
                  {**gt_params, "subject": "teacher_metric", "method": "-", "space": "-"},
                  {"prediction": kp.metric[f.name].key})
        )  # fmt: skip
        for method in suite.calibration.methods:
            for space in suite.calibration.spaces:
                params = {
                    "frame_id": f.name, "index": f.index, "method": method, "space": space,
                    "outlier_model": "none", "outlier_rate": 0.0, "calib": dict(suite.calibration.params),
                    "seed": derive_seed(suite.seed, "calib", f.name, method, space), "preview": False,
                }  # fmt: skip
                label = kp.labels[(f.name, method, space)] = plan.add(
                    _task("pseudo_labels", f"{f.name} {method} {space}", "rsd.bench.stages:make_pseudo_label", params,
                          {"metric": kp.metric[f.name].key, "relative": kp.relative[f.name].key})
                )  # fmt: skip
                plan.add(
                    _task("evaluation", f"{f.name} {method} {space}", "evaluate_kitti",
                          {**gt_params, "subject": "pseudo_label", "method": method, "space": space},
                          {"prediction": label.key})
                )  # fmt: skip
    return kp


# -- stage functions (the pseudo-labels are rsd.bench.stages.make_pseudo_label's) --------------------
def load_kitti_prediction(ctx: StageContext) -> Rows:
    """Read one precomputed teacher output of a KITTI frame into the cache.

    Writes ``metric.npy`` (metres, 0 = invalid) or ``relative.npy`` with ``outliers.npy`` (none
    known) and ``truth.json`` (the output space; no true map on real data).
    """
    from rsd.io import read_depth

    p = ctx.params
    path = Path(p["file"][0])
    pred = read_depth(path, negative="keep" if p["kind"] == "relative" else "zero")
    if list(pred.shape) != list(p["shape"]):
        raise RsdInputError(
            f"{path}: prediction is {pred.shape[0]}x{pred.shape[1]} (HxW) but KITTI frame {p['frame_id']} "
            f"is {p['shape'][0]}x{p['shape'][1]}"
        )
    pred = np.ascontiguousarray(pred, dtype=np.float32)
    if p["kind"] == "metric":
        np.save(ctx.out / "metric.npy", pred, allow_pickle=False)
    else:
        np.save(ctx.out / "relative.npy", pred, allow_pickle=False)
        np.save(ctx.out / "outliers.npy", np.zeros(pred.shape, bool), allow_pickle=False)
        truth = {"space": p["space"], "scale": None, "shift": None}
        (ctx.out / "truth.json").write_text(json.dumps(truth, sort_keys=True), encoding="utf-8")
    return {}


def read_kitti_gt(params: Mapping[str, Any]) -> NDArray[np.float32]:
    """The ground truth an :func:`evaluate_kitti` task scores against (metres, 0 = none)."""
    from rsd.datasets.kitti import KittiCalibration, project_velodyne, read_velodyne
    from rsd.io import read_depth

    path = Path(params["gt_file"][0])
    if params["gt_source"] == "annotated":
        return read_depth(path)
    calib = KittiCalibration.from_dir(params["calib_dir"], params["camera_id"])
    return project_velodyne(read_velodyne(path), calib)


def evaluate_kitti(ctx: StageContext) -> Rows:
    """Metric rows of one prediction on a KITTI frame (overall, and per distance band of the suite)."""
    from rsd.metrics import EmptyFrameWarning, compute

    p = ctx.params
    name = "label.npy" if p["subject"] == "pseudo_label" else "metric.npy"
    pred = np.load(ctx.input("prediction") / name, allow_pickle=False)
    gt = read_kitti_gt(p)
    if pred.shape != gt.shape:
        raise RsdInputError(f"{p['frame_id']}: prediction {pred.shape} and ground truth {gt.shape} differ in shape")
    regions: list[tuple[str, NDArray[np.bool_] | None]] = [("all", None)]
    regions += [(f"band:{lo:g}-{hi:g}", (gt >= lo) & (gt < hi)) for lo, hi in p["bands"]]
    keep = set(p["metrics"])
    rows = []
    for region, mask in regions:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EmptyFrameWarning)
            values = compute(pred, gt, crop=p["crop"], mask=mask)
        for metric, value in values.items():
            if metric in keep:
                v = float(value)
                rows.append({
                    "frame_id": p["frame_id"], "subject": p["subject"], "method": p["method"],
                    "space": p["space"], "outlier_model": "none", "outlier_rate": 0.0,
                    "gt": p["gt_name"], "region": region, "metric": metric,
                    "value": None if math.isnan(v) else v,
                })  # fmt: skip
    return {"metrics": rows}
