"""The stage functions of the real-KITTI part (:mod:`rsd.bench.kitti` plans their tasks).

``teachers`` (:func:`load_kitti_prediction`), ``evaluation`` (:func:`evaluate_kitti`, with
:func:`read_kitti_gt`) and ``student`` (:func:`train_kitti_student`, on
:class:`KittiTrainSamples`); the pseudo-labels are :func:`rsd.bench.stages.make_pseudo_label`'s.
Tasks name them as ``rsd.bench.kitti:<function>`` (re-exported there), so task keys and cached
results are the same as before they moved here.
"""

from __future__ import annotations

import json
import math
import shutil
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError
from rsd.bench.tasks import Rows, StageContext

if TYPE_CHECKING:
    from rsd.student.data import StudentSample

__all__ = [
    "KittiTrainSamples",
    "evaluate_kitti",
    "load_kitti_prediction",
    "read_kitti_gt",
    "train_kitti_student",
]


def load_kitti_prediction(ctx: StageContext) -> Rows:
    """Validate one precomputed teacher output of a KITTI frame and point the cache at it.

    Writes ``source.json`` (the file and how to read it; read back by
    :func:`rsd.bench.stages.read_teacher_output`), and for the relative teacher ``truth.json``
    (the output space; no true map on real data). The prediction itself is not copied.
    """
    from rsd.bench.stages import SOURCE_FILE, read_teacher_output

    p = ctx.params
    path = Path(p["file"][0])
    source = {"file": str(path), "negative": "keep" if p["kind"] == "relative" else "zero"}
    (ctx.out / SOURCE_FILE).write_text(json.dumps(source, sort_keys=True), encoding="utf-8")
    pred = read_teacher_output(ctx.out, p["kind"])
    if list(pred.shape) != list(p["shape"]):
        raise RsdInputError(
            f"{path}: prediction is {pred.shape[0]}x{pred.shape[1]} (HxW) but KITTI frame {p['frame_id']} "
            f"is {p['shape'][0]}x{p['shape'][1]}"
        )
    bad = int((~np.isfinite(pred)).sum())
    if bad:
        raise RsdInputError(
            f"{path}: {p['kind']} prediction has {bad} NaN/inf pixels; expected finite values"
        )
    if p["kind"] == "relative":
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


def _score(
    pred: NDArray[np.float32],
    gt: NDArray[np.float32],
    p: Mapping[str, Any],
    identity: Mapping[str, Any],
) -> list[dict[str, Any]]:
    """Metric rows of one prediction on a KITTI frame: overall and per distance band of the suite."""
    from rsd.metrics import EmptyFrameWarning, compute

    if pred.shape != gt.shape:
        raise RsdInputError(
            f"{identity['frame_id']}: prediction {pred.shape} and ground truth {gt.shape} differ in shape"
        )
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
                    **identity, "outlier_model": "none", "outlier_rate": 0.0, "gt": p["gt_name"],
                    "region": region, "metric": metric, "value": None if math.isnan(v) else v,
                })  # fmt: skip
    return rows


def evaluate_kitti(ctx: StageContext) -> Rows:
    """Metric rows of one prediction on a KITTI frame (overall, and per distance band of the suite)."""
    from rsd.bench.stages import read_teacher_output

    p = ctx.params
    folder = ctx.input("prediction")
    if p["subject"] == "pseudo_label":
        pred = np.load(folder / "label.npy", allow_pickle=False)
    else:
        pred = read_teacher_output(folder, "metric")
    identity = {
        "frame_id": p["frame_id"],
        "subject": p["subject"],
        "method": p["method"],
        "space": p["space"],
        "fit_region": p["fit_region"],
    }
    return {"metrics": _score(pred, read_kitti_gt(p), p, identity)}


class KittiTrainSamples:
    """A student's KITTI training frames, read one at a time: the image and its pseudo-label.

    Parameters
    ----------
    names : sequence of str
        Frame names (:attr:`KittiFrame.name`), for errors and the run's spill record.
    images : sequence of path
        The frames' RGB images.
    labels : sequence of path
        Each frame's label (``label.npy`` of its pseudo-label task, metres, 0 = invalid).
    """

    def __init__(
        self, names: Sequence[str], images: Sequence[Path], labels: Sequence[Path]
    ) -> None:
        if not len(names) == len(images) == len(labels):
            raise ValueError(f"{len(names)} names, {len(images)} images and {len(labels)} labels")
        self.names, self.images, self.labels = list(names), list(images), list(labels)

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, index: int) -> StudentSample:
        from rsd.io import read_rgb
        from rsd.student.data import StudentSample

        rgb = read_rgb(self.images[index])
        label = np.load(self.labels[index], allow_pickle=False)
        if label.shape != rgb.shape[:2]:
            raise RsdInputError(
                f"{self.labels[index]}: label is {label.shape} but image {self.images[index]} is {rgb.shape[:2]}"
            )
        return StudentSample(rgb=rgb, label=np.asarray(label, np.float32), name=self.names[index])


def train_kitti_student(ctx: StageContext) -> Rows:
    """Train a student on KITTI pseudo-labels (resuming from its checkpoint) and score it on the
    evaluation frames against the KITTI ground truth."""
    from rsd.bench.stages import student_config, student_row, torch_threads
    from rsd.io import read_rgb
    from rsd.student.prediction import predict
    from rsd.student.training import train

    p = ctx.params
    samples = KittiTrainSamples(
        [name for name, _ in p["train"]], [Path(stamp[0]) for _, stamp in p["train"]],
        [folder / "label.npy" for folder in ctx.inputs("labels")],
    )  # fmt: skip
    spill = ctx.out / "spill"
    with torch_threads(p["threads"]):
        start = time.perf_counter()
        result = train(
            samples, ctx.out / "run", config=student_config(p), resume=True, show_progress=False, threads=p["threads"],
            spill=spill, data_description={"dataset": "kitti", "label_source": p["label_source"],
                                           "frames": len(samples)},
        )  # fmt: skip
        train_s = time.perf_counter() - start
        metrics: list[dict[str, Any]] = []
        for name, _index, image, gt_params in p["test"]:
            pred = np.asarray(predict(result.model, read_rgb(Path(image[0]))), np.float32)
            gt = read_kitti_gt({**gt_params, "gt_source": p["gt_source"]})
            identity = {
                "frame_id": name,
                "subject": "student",
                "method": p["label_source"],
                "space": p["space"],
                "fit_region": "-",
            }
            metrics += _score(pred, gt, p, identity)
    shutil.rmtree(spill, ignore_errors=True)  # the resized frames: only needed while training
    student = student_row(ctx, result.model, n_train=len(samples), train_s=train_s, dataset="kitti")
    return {"students": [student], "metrics": metrics}
