"""A suite's task graph: which stage tasks exist, their parameters and what each reads.

=============  =======================================  ==========================================
stage          one task per                             reads
=============  =======================================  ==========================================
render         drive (recipe, seed)                     —
sensors        frame                                    the drive's render
teachers       frame (the metric teacher)               the drive's render
pseudo_labels  frame × outlier setting (fused: the      the metric teacher's map, the render, the
               relative teacher, then every method ×    LiDAR scans
               space × fit region, each label scored
               in memory)
evaluation     frame (the metric teacher)               the teacher's map, the render, the scans
student        label source                             renders, train labels, test LiDAR scans
=============  =======================================  ==========================================

The fused ``pseudo_labels`` task (:func:`rsd.bench.stages.calibrate_frame`) runs the relative
teacher at its setting (one map per frame and setting, whatever the fit spaces), loads the metric
teacher's map, the ground truths and the region masks once, calibrates every method × space ×
fit region and scores each label (and the relative teacher through its true map, the oracle)
against every ground truth and region without writing it: it records the same ``calibrations``
and ``metrics`` rows as the unfused graph (a relative-teacher task per setting, one task per label
and one evaluation task per label). Maps go to disk only where something reads them: the train
labels of a student's label source and the preview frames' panels.

A task's key hashes its stage, the stage's code version (:data:`STAGE_VERSIONS`, bumped when a
stage's output changes), its parameters and its inputs' keys. So a task's key changes exactly
when something it depends on changes: a new outlier rate adds the pseudo-label tasks of that rate and leaves renders, LiDAR and the metric teacher alone.

With a KITTI root (``build_plan(suite, kitti_root=...)``), a suite's ``[kitti]`` table adds
teachers (prediction files), pseudo-label and evaluation tasks per real KITTI frame
(:mod:`rsd.bench.kitti`).

Seeds come from :func:`rsd.bench.tasks.derive_seed` over the suite seed and the task's identity.
The relative teacher and the calibration use the same seed at every outlier setting of a frame,
so a sweep varies the outliers and nothing else.

Long because: :func:`build_plan` builds one task graph, and each stage's tasks read the tasks of the
stages before it (the table above); cutting the function by stage would pass that whole graph state
between modules.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rsd.bench.stages import label_file
from rsd.bench.suite import FrameRef, OutlierSetting, Suite
from rsd.bench.tasks import Task, derive_seed, task_key
from rsd.results import names

if TYPE_CHECKING:
    from rsd.bench.kitti import KittiPlan

__all__ = ["STAGE_VERSIONS", "Plan", "build_plan", "preview_frames"]

#: Code version of each stage's outputs; bump one when its outputs change for the same inputs.
STAGE_VERSIONS: dict[str, str] = {
    "render": "1",
    "sensors": "2",
    "teachers": "3",
    "pseudo_labels": "6",  # 5: calibration-scatter artifacts (scatter:<method>:<space>) of the preview frames; 6: bin:<lo>-<hi> AbsRel rows (evaluation.curve_bin_m)
    "evaluation": "3",  # 3: bin:<lo>-<hi> AbsRel rows
    "student": "5",  # 2: students.dataset; 3: labels from the fused task, training states dropped when done; 4: predictions on the preview test frames (artifacts); 5: bin:<lo>-<hi> AbsRel rows
    "report": "1",
}

_FN = "rsd.bench.stages"


@dataclass
class Plan:
    """The tasks of a suite, in stage order, with lookups the runner and tests use."""

    suite: Suite
    tasks: list[Task] = field(default_factory=list)
    renders: dict[tuple[str, int], Task] = field(default_factory=dict)
    sensors: dict[str, Task] = field(default_factory=dict)
    metric: dict[str, Task] = field(default_factory=dict)
    #: (frame_id, setting, method, space, fit_region) -> pseudo-label task (baseline: headline region only)
    labels: dict[tuple[str, OutlierSetting, str, str, str], Task] = field(default_factory=dict)
    students: dict[str, Task] = field(default_factory=dict)
    #: The real-KITTI part (:mod:`rsd.bench.kitti`), when planned with a KITTI root.
    kitti: KittiPlan | None = None
    #: Things the user should know about the plan (KITTI frames skipped, ...), one line each.
    notes: list[str] = field(default_factory=list)

    def add(self, task: Task) -> Task:
        self.tasks.append(task)
        return task

    def frame_rows(self, cache_entry: Any) -> list[dict[str, Any]]:
        """``frames`` rows of the suite; ``cache_entry(stage, key)`` gives a drive's folder."""
        rows = []
        for f in self.suite.frames():
            render = self.renders[(f.recipe, f.seed)]
            rows.append(
                {
                    "frame_id": f.frame_id,
                    "dataset": "synthetic",
                    "recipe": f.recipe,
                    "seed": f.seed,
                    "frame_index": f.index,
                    "split": f.split,
                    "width": self.suite.width,
                    "height": self.suite.height,
                    "path": str(cache_entry("render", render.key)),
                }
            )
        if self.kitti is not None:
            rows += self.kitti.frame_rows
        return rows

    def count(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for t in self.tasks:
            out[t.stage] = out.get(t.stage, 0) + 1
        return out


def preview_frames(suite: Suite) -> set[str]:
    """Frame ids that get preview artifacts: ``artifacts.frames`` of them, spread over the drives.

    Test frames come first, then train frames; within a split the drives (recipe, seed) take
    turns in file order: each drive's first frame, then each drive's second frame, and so on. So
    with at least as many previews as test drives, every test drive has a preview frame and the
    report's best / median / worst panels can come from different drives.
    """
    ordered: list[FrameRef] = []
    frames = suite.frames()
    for test in (True, False):
        drives: dict[tuple[str, int], list[FrameRef]] = {}
        for f in frames:
            if (f.split == "test") == test:
                drives.setdefault((f.recipe, f.seed), []).append(f)
        for i in range(max((len(v) for v in drives.values()), default=0)):
            ordered += [v[i] for v in drives.values() if i < len(v)]
    return {f.frame_id for f in ordered[: suite.artifacts.frames]}


def _task(
    stage: str, label: str, fn: str, params: Mapping[str, Any], inputs: Mapping[str, Any], **kw: Any
) -> Task:
    return Task(
        key=task_key(stage, STAGE_VERSIONS[stage], params, inputs),
        stage=stage,
        label=label,
        fn=f"{_FN}:{fn}",
        params=dict(params),
        inputs=dict(inputs),
        **kw,
    )


def _frame_params(f: FrameRef) -> dict[str, Any]:
    return {"frame_id": f.frame_id, "index": f.index}


def build_plan(suite: Suite, *, kitti_root: str | Path | None = None) -> Plan:
    """Every task of ``suite`` (see the module docstring).

    With ``kitti_root``, the suite's ``[kitti]`` part is planned too (:mod:`rsd.bench.kitti`);
    without one, a ``[kitti]`` table adds nothing but a note.

    Raises
    ------
    RsdInputError
        ``kitti_root`` is given but the suite has no ``[kitti]`` table, or its prediction folders
        are missing.
    """
    plan = Plan(suite)
    ev = suite.evaluation
    previews = preview_frames(suite)
    settings = suite.outlier_settings()
    eval_params: dict[str, Any] = {
        "gt": list(ev.gt),
        "metrics": list(ev.metrics),
        "crop": ev.crop,
        "classes": list(ev.classes),
        "bands": [list(b) for b in ev.bands],
        "breakdown_gt": list(ev.breakdown_gt),
    }
    if ev.curve_bin_m is not None:  # the distance curve's bins (rsd.bench.scoring)
        eval_params["curve"] = [ev.curve_bin_m, ev.curve_max_m]

    def eval_at(s: OutlierSetting) -> dict[str, Any]:
        if s.model == "none" or ev.breakdown_all_outliers:
            return eval_params
        return {**eval_params, "breakdown_gt": []}

    for d in suite.drives:
        for seed in d.seeds:
            params = {
                "recipe": d.recipe,
                "seed": seed,
                "frames": d.frames,
                "width": suite.width,
                "height": suite.height,
                "spp": suite.spp,
                "previews": sorted(
                    i for i in range(d.frames) if names.frame_id(d.recipe, seed, i) in previews
                ),
            }
            plan.renders[(d.recipe, seed)] = plan.add(
                _task(
                    "render",
                    f"{d.recipe}/s{seed} ({d.frames} frames)",
                    "render_drive",
                    params,
                    {},
                    resumable=True,
                )
            )

    frames = suite.frames()
    for f in frames:
        render = plan.renders[(f.recipe, f.seed)]
        if suite.sensors:
            params = {
                **_frame_params(f),
                "modes": list(suite.sensors),
                "params": dict(suite.sensor_params),
                "seed": derive_seed(suite.seed, "lidar", f.recipe, f.seed),
                "preview": f.frame_id in previews,
            }
            plan.sensors[f.frame_id] = plan.add(
                _task(
                    "sensors",
                    f"{f.frame_id} lidar {'+'.join(suite.sensors)}",
                    "scan_lidar",
                    params,
                    {"render": render.key},
                )
            )
        mt = suite.metric_teacher
        params = {
            **_frame_params(f),
            "teacher": mt.preset,
            "params": dict(mt.params),
            "seed": derive_seed(suite.seed, "teacher_metric", f.frame_id),
            "preview": f.frame_id in previews,
        }
        plan.metric[f.frame_id] = plan.add(
            _task(
                "teachers",
                f"{f.frame_id} metric {mt.preset}",
                "run_metric_teacher",
                params,
                {"render": render.key},
            )
        )

    headline_region = suite.calibration.fit_regions[0]
    fits = [
        (m, sp, r)
        for m in suite.calibration.methods
        for sp in suite.calibration.spaces
        for r in suite.calibration.fit_regions
        if m != "baseline" or r == headline_region
    ]  # baseline: the metric teacher unchanged, one region
    kept = _student_labels(suite)
    rt = suite.relative_teacher
    pairs = sorted(
        {(m, sp) for m, sp, _ in fits},
        key=lambda ms: (suite.calibration.methods.index(ms[0]), ms[1]),
    )
    from rsd.calib import seed_family

    family = {m: seed_family(m) for m, _ in pairs}
    for f in frames:
        fid = f.frame_id
        render = plan.renders[(f.recipe, f.seed)]
        base: dict[str, Any] = {"render": render.key}
        if suite.sensors:
            base["sensors"] = plan.sensors[fid].key
        rows_of = {"frame_id": fid, "index": f.index}
        params = {
            **rows_of,
            **eval_params,
            "subject": "teacher_metric",
            "method": "-",
            "space": "-",
            "fit_region": "-",
            "outlier_model": "none",
            "outlier_rate": 0.0,
        }
        plan.add(
            _task(
                "evaluation",
                f"{fid} teacher_metric",
                "evaluate_prediction",
                params,
                {**base, "prediction": plan.metric[fid].key},
            )
        )
        # The same calibration seed at every setting of a frame: a sweep varies the outliers only;
        # and one seed for the consensus methods of a support (rsd.calib.seed_family).
        seeds = {(m, sp): derive_seed(suite.seed, "calib", fid, family[m], sp) for m, sp in pairs}
        fit_list = [[m, sp, r, seeds[(m, sp)]] for m, sp, r in fits]
        # One relative map per frame and setting, same seed at every setting; every fit space
        # interprets the same map.
        relative = {"teacher": rt.preset, "params": {**rt.params, "space": suite.relative_output},
                    "seed": derive_seed(suite.seed, "teacher_relative", fid)}  # fmt: skip
        for s in settings:
            # One fused task per frame and setting: every fit, its label scored in memory.
            preview = fid in previews and (suite.artifacts.all_outliers or s.model == "none")
            params = {
                **rows_of,
                **eval_at(s),
                "outlier_model": s.model,
                "outlier_rate": s.rate,
                "relative_teacher": relative,
                "preview_relative": preview,
                "calib": dict(suite.calibration.params),
                "fits": fit_list,
                "keep": sorted([m, sp, r] for m, sp, r in fits if (fid, s, m, sp, r) in kept)
                if kept
                else [],
                "previews": [[m, sp, r] for m, sp, r in fits if preview and r == headline_region],
            }
            task = plan.add(
                _task(
                    "pseudo_labels",
                    f"{fid} relative {rt.preset} + {len(fits)} fits {s.label}",
                    "calibrate_frame",
                    params,
                    {**base, "metric": plan.metric[fid].key},
                )
            )
            for m, sp, r in fits:
                plan.labels[(fid, s, m, sp, r)] = task

    if suite.student is not None:
        _add_students(plan, eval_params)
    _add_kitti(plan, kitti_root)
    return plan


def _student_labels(suite: Suite) -> set[tuple[str, OutlierSetting, str, str, str]]:
    """The labels a student trains on, ``(frame_id, setting, method, space, region)``: the only
    ones (with the previews) written to disk."""
    st = suite.student
    if st is None:
        return set()
    region = suite.calibration.fit_regions[0]
    out = set()
    for source in st.label_sources:
        if source == "exact":
            continue
        space = st.space if source != "baseline" else suite.calibration.spaces[0]
        out |= {
            (f.frame_id, st.outlier, source, space, region)
            for f in suite.frames()
            if f.split == "train"
        }
    return out


def _add_kitti(plan: Plan, kitti_root: str | Path | None) -> None:
    suite = plan.suite
    if kitti_root is None:
        if suite.kitti is not None:
            plan.notes.append(
                f"suite {suite.name} has a [kitti] table but no KITTI root was given "
                "(--kitti PATH or RSD_KITTI_ROOT): the real-KITTI part is not run"
            )
        return
    if suite.kitti is None:
        from rsd._validate import RsdInputError

        raise RsdInputError(
            f"{suite.source or suite.name}: a KITTI root was given but the suite has no [kitti] table "
            "naming the folders of precomputed teacher predictions (see docs/bench.md)"
        )
    from rsd.bench.kitti import add_kitti

    plan.kitti = add_kitti(plan, Path(kitti_root))
    plan.notes += plan.kitti.notes


def _add_students(plan: Plan, eval_params: Mapping[str, Any]) -> None:
    suite = plan.suite
    st = suite.student
    assert st is not None
    train = [f for f in suite.frames() if f.split == "train"]
    test = [f for f in suite.frames() if f.split == "test"]
    drives = sorted({(f.recipe, f.seed) for f in suite.frames()})
    previews = preview_frames(suite)
    for source in st.label_sources:
        space = "-" if source in ("exact", "baseline") else st.space
        setting = OutlierSetting("none", 0.0) if source == "exact" else st.outlier
        params = {
            "label_source": source,
            "space": space,
            "preset": st.preset,
            "overrides": dict(st.params),
            "fit_region": "-"
            if source in ("exact", "baseline")
            else suite.calibration.fit_regions[0],
            "threads": st.threads,
            "outlier_model": setting.model,
            "outlier_rate": setting.rate,
            "seed": derive_seed(suite.seed, "student", source, space, st.preset),
            "drives": [[r, s] for r, s in drives],
            "train": [[f.recipe, f.seed, f.index, f.frame_id] for f in train],
            "test": [[f.recipe, f.seed, f.index, f.frame_id] for f in test],
            "previews": sorted(f.frame_id for f in test if f.frame_id in previews),
            **{k: v for k, v in eval_params.items()},
        }
        inputs: dict[str, Any] = {"renders": tuple(plan.renders[d].key for d in drives)}
        if source != "exact":
            lab_space = st.space if source != "baseline" else suite.calibration.spaces[0]
            region = suite.calibration.fit_regions[0]
            inputs["labels"] = tuple(
                plan.labels[(f.frame_id, setting, source, lab_space, region)].key for f in train
            )
            params["label_file"] = label_file(source, lab_space, region)
        if plan.sensors:
            inputs["sensors"] = tuple(plan.sensors[f.frame_id].key for f in test)
        plan.students[source] = plan.add(
            _task(
                "student",
                f"student {source}/{space}/{st.preset}",
                "train_student",
                params,
                inputs,
                resumable=True,
                at_once=st.at_once,
            )
        )
