"""The real-KITTI part of a suite: calibrate, evaluate and train students on the user's teacher outputs.

Planned only when the suite has a ``[kitti]`` table *and* a KITTI root is given
(``rsd bench run SUITE --kitti PATH`` or ``RSD_KITTI_ROOT``). Frames come from two splits of
:class:`rsd.datasets.kitti.KittiDataset` (frames with missing pieces are reported once): the
evaluation split (``split``, with ground truth) and, for a suite with a ``[student]``, the
training split (``train_split``, no ground truth needed). A frame is used when both teachers'
precomputed predictions exist (``<KittiFrame.file_stem>.{exr,png,npy}`` in the suite's two
prediction folders); frames lacking one are reported and skipped.

=============  ===================================  =========================================
stage          one task per                         does
=============  ===================================  =========================================
teachers       frame × {metric, relative}           validates the prediction file (shape,
                                                    finite) and points at it (``source.json``;
                                                    no copy: 23k frames would double the disk)
pseudo_labels  evaluation frame × method × space;   :func:`rsd.bench.stages.make_pseudo_label`
               training frame × label source
evaluation     evaluation frame × (method × space   scores against the KITTI ground truth
               + metric teacher)                    (annotated → ``lidar_annotated``, Velodyne
                                                    → ``lidar_raw``) with the suite's crop
student        label source of ``[student]``        trains on the training frames' labels
                                                    (:func:`train_kitti_student`), scores on
                                                    the evaluation frames
=============  ===================================  =========================================

Each task reads its own frame from disk, so memory stays flat whatever the number of frames; the
student streams its frames once into memory-mapped files (resized to its input size) and trains
from those. Task keys hash the input files' paths, sizes and modification times: a replaced
prediction or ground-truth file recomputes exactly the tasks that read it. Frames are stored with
``frames.dataset = 'kitti'`` and ``frame_id = KittiFrame.name``; the relative teacher's true map
is unknown on real data, so calibrations have no ``true_scale``/``true_shift``. KITTI students are
``students`` rows with ``dataset = 'kitti'`` (ids ``kitti:<label source>/<space>/<preset>``).

This module plans the tasks; their stage functions are in :mod:`rsd.bench.kitti_stages`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rsd._validate import RsdInputError

# The stage functions live in rsd.bench.kitti_stages; tasks name them as rsd.bench.kitti:<name>.
from rsd.bench.kitti_stages import (
    KittiTrainSamples,
    evaluate_kitti,
    load_kitti_prediction,
    read_kitti_gt,
    train_kitti_student,
)
from rsd.bench.tasks import Task, derive_seed, task_key

if TYPE_CHECKING:
    from rsd.bench.plan import Plan
    from rsd.bench.suite import Suite
    from rsd.datasets.kitti import KittiDataset, KittiFrame

__all__ = [
    "KittiPlan",
    "KittiTrainSamples",
    "add_kitti",
    "evaluate_kitti",
    "load_kitti_prediction",
    "read_kitti_gt",
    "train_kitti_student",
]

_FN = "rsd.bench.kitti"
#: Label sources a KITTI student cannot use: there is no exact depth of real frames.
_NO_KITTI_SOURCES = ("exact",)


def kitti_fit_region(suite: Suite) -> str:
    """The fit region of KITTI pseudo-labels: the suite's first region that needs no ground truth
    (an ``eval`` oracle is synthetic-only: the fit must not see the KITTI ground truth it is scored on)."""
    from rsd.calib import FIT_REGIONS

    return next((r for r in suite.calibration.fit_regions if not FIT_REGIONS[r].oracle), "uncapped")


@dataclass
class KittiPlan:
    """What the KITTI part of a plan holds: its frames, notes for the user and task lookups."""

    root: Path
    frame_rows: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    metric: dict[str, Task] = field(default_factory=dict)
    relative: dict[str, Task] = field(default_factory=dict)
    labels: dict[tuple[str, str, str], Task] = field(
        default_factory=dict
    )  # (frame_id, method, space)
    students: dict[str, Task] = field(default_factory=dict)  # label source -> task
    #: Frame names of the evaluation and training frames, in split order.
    test_frames: list[str] = field(default_factory=list)
    train_frames: list[str] = field(default_factory=list)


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


def _task(
    stage: str, label: str, fn: str, params: dict[str, Any], inputs: dict[str, Any], **kw: Any
) -> Task:
    from rsd.bench.plan import STAGE_VERSIONS

    params = {"dataset": "kitti", **params}
    return Task(
        key=task_key(stage, STAGE_VERSIONS[stage], params, inputs), stage=stage, label=label,
        fn=fn if ":" in fn else f"{_FN}:{fn}", params=params, inputs=inputs, **kw,
    )  # fmt: skip


def _gt_file(frame: KittiFrame, root: Path, gt: str) -> Path:
    if gt == "annotated":
        return next(p for p in frame.annotated_paths(root) if p.is_file())
    return frame.velodyne_path(root)


class _Planner:
    """Builds the KITTI tasks of one plan; shared teacher and label tasks are made once."""

    def __init__(self, plan: Plan, root: Path) -> None:
        from rsd.io import list_frames

        self.plan, self.suite = plan, plan.suite
        self.spec = plan.suite.kitti
        assert self.spec is not None
        self.kp = KittiPlan(Path(root))
        self.metric_dir = _folder(self.kp.root, self.spec.metric_predictions, "metric_predictions")
        self.relative_dir = _folder(
            self.kp.root, self.spec.relative_predictions, "relative_predictions"
        )
        self.metric_files = list_frames(self.metric_dir)
        self.relative_files = list_frames(self.relative_dir)
        self._rows: set[str] = set()

    def dataset(self, split: str, gt: str | None, sides: str = "l") -> KittiDataset:
        from rsd.datasets.kitti import KittiDataset

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the missing pieces go into the notes instead
            ds = KittiDataset(self.kp.root, split=_split(self.kp.root, split), gt=gt, sides=sides)
        self.kp.notes.append(ds.summary())
        return ds

    def usable(self, ds: KittiDataset, limit: int | None, key: str) -> list[KittiFrame]:
        """The frames of ``ds`` (at most ``limit``) that have both predictions; notes for the rest."""
        frames = list(ds.frames)
        if limit is not None and len(frames) > limit:
            self.kp.notes.append(
                f"KITTI: [kitti] {key} = {limit}: the first {limit} of {len(frames)} usable frames"
            )
            frames = frames[:limit]
        for what, files, folder in (
            ("metric", self.metric_files, self.metric_dir),
            ("relative", self.relative_files, self.relative_dir),
        ):
            absent = [f.file_stem for f in frames if f.file_stem not in files]
            if absent:
                shown = ", ".join(absent[:5]) + (
                    f", … and {len(absent) - 5} more" if len(absent) > 5 else ""
                )
                self.kp.notes.append(
                    f"KITTI {ds.split!s}: {len(absent)} frame(s) have no {what} prediction in {folder}; "
                    f"skipped: {shown}"
                )
        return [
            f
            for f in frames
            if f.file_stem in self.metric_files and f.file_stem in self.relative_files
        ]

    def frame_row(self, ds: KittiDataset, f: KittiFrame, split: str) -> list[int]:
        width, height = ds.calibration(f).image_size
        if f.name not in self._rows:
            self._rows.add(f.name)
            self.kp.frame_rows.append(
                {
                    "frame_id": f.name, "dataset": "kitti", "recipe": None, "seed": None,
                    "frame_index": f.index, "split": split, "width": width, "height": height,
                    "path": str(f.image_path(self.kp.root).parents[2]),
                }
            )  # fmt: skip
        return [height, width]

    def teachers(self, f: KittiFrame, shape: list[int]) -> tuple[Task, Task]:
        kp, spec = self.kp, self.spec
        assert spec is not None
        if f.name not in kp.metric:
            base = {"frame_id": f.name, "index": f.index, "shape": shape, "format": "source"}
            kp.metric[f.name] = self.plan.add(
                _task("teachers", f"{f.name} metric files", "load_kitti_prediction",
                      {**base, "kind": "metric", "file": _stamp(self.metric_files[f.file_stem])}, {})
            )  # fmt: skip
            kp.relative[f.name] = self.plan.add(
                _task("teachers", f"{f.name} relative files {spec.relative_space}", "load_kitti_prediction",
                      {**base, "kind": "relative", "space": spec.relative_space,
                       "file": _stamp(self.relative_files[f.file_stem])}, {})
            )  # fmt: skip
        return kp.metric[f.name], kp.relative[f.name]

    def label(self, f: KittiFrame, shape: list[int], method: str, space: str) -> Task:
        from rsd.calib import seed_family

        kp = self.kp
        if (f.name, method, space) not in kp.labels:
            metric, relative = self.teachers(f, shape)
            params = {
                "frame_id": f.name, "index": f.index, "method": method, "space": space,
                "fit_region": kitti_fit_region(self.suite),
                "outlier_model": "none", "outlier_rate": 0.0, "calib": dict(self.suite.calibration.params),
                "seed": derive_seed(self.suite.seed, "calib", f.name, seed_family(method), space), "preview": False,
            }  # fmt: skip
            kp.labels[(f.name, method, space)] = self.plan.add(
                _task("pseudo_labels", f"{f.name} {method} {space}", "rsd.bench.stages:make_pseudo_label", params,
                      {"metric": metric.key, "relative": relative.key})
            )  # fmt: skip
        return kp.labels[(f.name, method, space)]

    def eval_params(self) -> dict[str, Any]:
        spec, ev = self.spec, self.suite.evaluation
        assert spec is not None
        return {
            "gt_name": spec.gt_name, "gt_source": spec.gt, "metrics": list(ev.metrics), "crop": ev.crop,
            "bands": [list(b) for b in ev.bands],
        }  # fmt: skip

    def gt_params(self, f: KittiFrame) -> dict[str, Any]:
        spec = self.spec
        assert spec is not None
        return {
            "gt_file": _stamp(_gt_file(f, self.kp.root, spec.gt)), "calib_dir": str(f.calib_dir(self.kp.root)),
            "camera_id": f.camera_id,
        }  # fmt: skip


def add_kitti(plan: Plan, root: Path) -> KittiPlan:
    """Add the KITTI tasks of ``plan.suite`` (which has a ``[kitti]`` table) for KITTI at ``root``.

    Raises
    ------
    RsdInputError
        A prediction folder does not exist, or holds two files for one frame (before any task runs).
    """
    pl = _Planner(plan, root)
    suite, spec, kp = pl.suite, pl.spec, pl.kp
    assert spec is not None
    ds = pl.dataset(spec.split, spec.gt)
    test = pl.usable(ds, spec.frames, "frames")
    kp.notes.append(f"KITTI: {len(test)} frame(s) calibrated and evaluated (gt: {spec.gt_name})")
    split_name = "train" if "train" in str(spec.split) else "test"
    eval_params = pl.eval_params()
    tests: list[list[Any]] = []
    for f in test:
        shape = pl.frame_row(ds, f, split_name)
        metric, _ = pl.teachers(f, shape)
        base = {"frame_id": f.name, "index": f.index, "shape": shape}
        gt = pl.gt_params(f)
        gt_params = {**base, **eval_params, **gt}
        tests.append([f.name, f.index, _stamp(f.image_path(kp.root)), gt])
        kp.test_frames.append(f.name)
        plan.add(
            _task("evaluation", f"{f.name} teacher_metric", "evaluate_kitti",
                  {**gt_params, "subject": "teacher_metric", "method": "-", "space": "-", "fit_region": "-"},
                  {"prediction": metric.key})
        )  # fmt: skip
        for method in suite.calibration.methods:
            for space in suite.calibration.spaces:
                label = pl.label(f, shape, method, space)
                plan.add(
                    _task("evaluation", f"{f.name} {method} {space}", "evaluate_kitti",
                          {**gt_params, "subject": "pseudo_label", "method": method, "space": space,
                           "fit_region": "-" if method == "baseline" else kitti_fit_region(suite)},
                          {"prediction": label.key})
                )  # fmt: skip
    _add_students(pl, tests, eval_params)
    return kp


def _add_students(pl: _Planner, tests: list[list[Any]], eval_params: Mapping[str, Any]) -> None:
    suite, spec, kp = pl.suite, pl.spec, pl.kp
    assert spec is not None
    st = suite.student
    if spec.train_split is None:
        if st is not None:
            kp.notes.append(
                "KITTI: [kitti] has no train_split: the suite's students are not trained on KITTI "
                '(add train_split = "eigen_train" and its predictions; docs/kitti.md)'
            )
        return
    if st is None:
        kp.notes.append(
            f"KITTI: [kitti] train_split = {spec.train_split!r} but the suite has no [student]: "
            "nothing is trained on it"
        )
        return
    sources = []
    for s in st.label_sources:
        if s in _NO_KITTI_SOURCES:
            kp.notes.append(
                f"KITTI: student label source {s!r} has no KITTI counterpart (no exact depth of real "
                "frames); no KITTI student for it"
            )
        else:
            sources.append(s)
    if not tests:
        kp.notes.append("KITTI: no evaluation frame is usable, so no student is trained on KITTI")
        return
    # The Eigen training list names each frame once per camera; train_sides picks the cameras.
    ds = pl.dataset(spec.train_split, None, sides=spec.train_sides)
    train = pl.usable(ds, spec.train_frames, "train_frames")
    if not train:
        kp.notes.append(
            f"KITTI: no usable training frame in {spec.train_split!s}: no student is trained on KITTI"
        )
        return
    kp.notes.append(
        f"KITTI: {len(train)} training frame(s) pseudo-labeled for {len(sources)} student(s)"
    )
    shapes = [pl.frame_row(ds, f, "train") for f in train]
    kp.train_frames = [f.name for f in train]
    train_rows = [[f.name, _stamp(f.image_path(kp.root))] for f in train]
    for source in sources:
        # As for synthetic students: baseline labels are the metric teacher (fit space irrelevant).
        space = "-" if source == "baseline" else st.space
        label_space = st.space if source != "baseline" else suite.calibration.spaces[0]
        labels = tuple(
            pl.label(f, shape, source, label_space).key for f, shape in zip(train, shapes)
        )
        params = {
            "label_source": source, "space": space, "preset": st.preset, "overrides": dict(st.params),
            "threads": st.threads, "seed": derive_seed(suite.seed, "student", "kitti", source, space, st.preset),
            "train": train_rows, "test": tests, **eval_params,
        }  # fmt: skip
        kp.students[source] = pl.plan.add(
            _task("student", f"kitti student {source}/{space}/{st.preset} ({len(train)} frames)",
                  "train_kitti_student", params, {"labels": labels}, resumable=True,
                  at_once=st.at_once)
        )  # fmt: skip
