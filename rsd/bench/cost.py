"""Cost estimates of a suite's plan (``rsd bench list --count``), calibrated from measured runs.

The model
---------
Each stage's CPU seconds are a **shape** (what the plan asks for) times a **rate**:

=============  ==================================================================================
stage          shape (at 416×128; ``×px``: scaled by the frame's pixel count)
=============  ==================================================================================
render         per drive (scene set-up) + per frame × (frame + per-spp · spp) ×px
sensors        per frame × LiDAR sweeps of the suite's modes (raw: 1, annotated: 2·window + 1)
teachers       per task ×px
pseudo_labels  fused: per task (the relative teacher) + per fit (calibration) + per scored prediction
               (the labels and the oracle) ×px
evaluation     per task (the metric teacher scored) ×px
student        per epoch · training frame × the student's input pixels
report         per run
=============  ==================================================================================

:data:`COST_CONSTANTS` holds the documented rates (CPU seconds on the 2-core reference machine,
``bench/perf_bench.py``); :data:`DISK_CONSTANTS` the bytes each stage's cache entries take. The
wall time on ``workers`` cores is the parallel stages' CPU over the workers, plus the students
(at most two at once), the report (its process and its figure-drawing children, counted as two at
once) and the runner's per-task overhead.

Measurements
------------
Every completed ``rsd bench run`` appends to a small JSON file (:func:`costs_file`: ``$RSD_BENCH_COSTS``,
else ``$XDG_CACHE_HOME/rsd/bench_costs.json``, else ``~/.cache/rsd/bench_costs.json``; set
``RSD_BENCH_COSTS=0`` to neither read nor write it) the machine (host, CPU count), and per stage the
measured CPU seconds and cache bytes beside what the constants predicted for the tasks that ran,
and, for a run that computed everything (cold), its wall time beside the model's wall time from
the measured CPU. An estimate then multiplies each stage's constant by the measured/predicted ratio
of the last runs on *this* machine (:data:`HISTORY` of them; stages no run measured keep their
constant) and the wall time by the measured/modelled ratio of the last cold runs, taking the
suite's own runs when this machine ran it (a stage's ratio differs between suites: the sweep's
pseudo-labels ran at 0.44 of the constants, quick's at 0.65, on 2026-12-16) and every suite's
otherwise; of those, the runs that had the machine to themselves when there are any. Each record
says how many cores other processes used while it ran (``other_cpus``: the machine's CPU from
``/proc/stat`` minus the run's own, over its wall time); above :data:`QUIET_OTHER_CPUS` the run
shared the machine (two quick runs beside a test suite on 2026-12-17 took 161 and 181 s against 80–85 s
alone, and set the wall factor of every quick estimate after them). The file also
caches each planned suite's shape (by suite hash and stage versions), so ``rsd bench list --count``
need not plan the suites again.

Long because: the model's constants, the measurements that calibrate them and the estimate that
applies both are one calibrated model: a change to a stage's shape has to change its constant, the
recorded ratios and the estimate together, so they are kept in one place.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rsd.bench.plan import STAGE_VERSIONS, Plan
from rsd.results.names import STAGES

__all__ = [
    "COLD_ONLY_STAGES",
    "COST_CONSTANTS",
    "DISK_CONSTANTS",
    "HISTORY",
    "QUIET_OTHER_CPUS",
    "CostEstimate",
    "Measurements",
    "PlanShape",
    "costs_file",
    "cpu_snapshot",
    "disk_bytes",
    "estimate_cost",
    "is_quiet",
    "load_measurements",
    "plan_shape",
    "record_run",
    "suite_shape",
]

_REF_PIXELS = 416 * 128

#: CPU seconds at 416×128: render per drive (scene set-up) and per frame (+ per spp); LiDAR per
#: sweep; a teacher's map (the metric teacher's task; the relative teacher in each fused
#: pseudo-label task); pseudo-labels per fit and per scored prediction; the metric teacher's
#: evaluation per task; student per epoch·frame; the report per run; the runner per task. First
#: fitted on a cold ``quick`` run of the unfused runner (8becc51, 2026-12-16 10:26 UTC), which left
#: a new machine's first estimates 2–10x high once the stages got faster (``standard`` ~2.9 h
#: against 33 min measured). Each is now that constant times the geometric mean, over quiet cold
#: runs of ``quick``, ``outlier-sweep`` and ``standard`` at e49f176 (2026-12-17, the 2-core VM
#: at the targets' speed: ``bench/perf_bench.py --standard``), of the stage's measured over
#: predicted CPU: render 0.172, sensors 0.302, teachers 0.221, pseudo-labels 0.130, evaluation
#: 0.580, student 0.435, report 15 s (quick 5, the sweep 11, standard 55). On that machine the
#: constants alone then estimate quick at 34.3 s (−1 % of 34.7 s measured), the sweep at 112 s
#: (+11 %), standard at 37 min (+13 %); fitted on those runs, so a check of the fit, not a
#: held-out test. A machine's own runs calibrate them from its first run on.
COST_CONSTANTS: dict[str, float] = {
    "render_drive": 0.33,
    "render_frame": 0.14,
    "render_per_spp": 0.014,
    "sweep": 0.06,
    "teachers": 0.0095,
    "fit": 0.0021,
    "score": 0.0022,
    "evaluation": 0.0097,
    "student": 0.078,
    "report": 15.0,
    "overhead": 0.004,  # per task, in the runner's main process (store write, cache checks)
}

#: The CPU constants a run's ``model_cpu`` figures were computed with (a fingerprint stored in each
#: record): a measured/predicted ratio only means something against the constants it was taken
#: with, so a record of other constants (or none: before 2026-12-17) sets no CPU rate; its wall
#: factor, measured over modelled from the measured CPU, still counts.
CONSTANTS_ID = hashlib.sha256(json.dumps(COST_CONSTANTS, sort_keys=True).encode()).hexdigest()[:12]

#: Bytes at 416×128 (quick's cache): a rendered frame, a LiDAR mode's maps of a frame, a teacher's
#: map (float32: the metric teacher's, a relative map for a panel), a label written to disk (float32; a preview's float16 is half), a metric row in the
#: cache (compressed), an evaluation task's entry, a student's run folder, the report, a metric row
#: in the results store (SQLite, with its indexes).
DISK_CONSTANTS: dict[str, float] = {
    "render_frame": 180e3,
    "sensors_mode": 290e3,
    "teachers": 4.0 * _REF_PIXELS + 4e3,
    "label": 4.0 * _REF_PIXELS,
    "row_cache": 30.0,
    "rows_evaluation": 30e3,
    "student": 5.6e6,
    "report": 7e6,
    "row_store": 300.0,
}

_SHAPE_VERSION = 3

#: A stage measurement calibrates a rate only when the constants predicted at least this many CPU
#: seconds for it (and a cold run the wall time only past MIN_MODEL_WALL_S): in a tiny run the fixed
#: per-task costs (imports, a teacher's set-up) the model does not have would set the rates.
MIN_MODEL_CPU_S = 1.0
MIN_MODEL_WALL_S = 10.0  # bumped when PlanShape's fields or their meaning change

#: Measured runs kept in the file, and used per stage for a rate.
HISTORY = 8

#: Stages whose CPU rate only cold runs calibrate: a rerun's report reuses the metric index and
#: figures an earlier build cached (quick: 1.3 CPU-s instead of 15–21), and mixed in, those
#: reruns made a cold quick report's estimate 11 CPU-s (2026-12-17).
COLD_ONLY_STAGES = frozenset({"report"})

#: A run *shared the machine* when other processes used more than this many cores on average
#: while it ran (``other_cpus`` of its record, from ``/proc/stat``): its wall time and CPU rates
#: measure the contention as much as the suite. Such runs calibrate an estimate only when no quiet
#: run does (a run recorded before the field existed counts as shared).
QUIET_OTHER_CPUS = 0.25

_STAGE_ORDER = (*STAGES, "store")  # the stages in run order, then the store's own writes


@dataclass(frozen=True)
class PlanShape:
    """What a plan asks for, in the units of the cost model (see the module docstring)."""

    suite: str
    pixels: int
    spp: int
    n_frames: int
    counts: dict[str, int]
    n_fits: int = 0  # calibrations over all fused pseudo-label tasks
    n_scored: int = 0  # predictions scored in them (labels and oracles)
    n_labels: int = 0  # labels written to disk: students' train labels (float32)
    n_previews: int = 0  # ... and panels' labels (float16)
    n_rows: int = 0  # metric rows of the fused tasks
    n_relative_previews: int = 0  # relative maps written for panels
    sweeps: int = 0  # LiDAR sweeps per frame
    n_modes: int = 0
    student_units: float = 0.0  # epochs × training frames × input pixels / 416·128, summed
    n_students: int = 0

    @property
    def n_tasks(self) -> int:
        return sum(self.counts.values())


def plan_shape(plan: Plan) -> PlanShape:
    """The :class:`PlanShape` of ``plan``."""
    suite = plan.suite
    counts = plan.count()
    fused = [t for t in plan.tasks if t.stage == "pseudo_labels" and "fits" in t.params]
    window = int(suite.sensor_params.get("window", 5))
    units, n_students = 0.0, 0
    if suite.student is not None:
        from rsd.student.config import get_preset

        cfg = get_preset(suite.student.preset).with_overrides(**suite.student.params)
        n_train = sum(1 for f in suite.frames() if f.split == "train")
        if cfg.max_frames is not None:
            n_train = min(n_train, cfg.max_frames)
        px = cfg.model.input_height * cfg.model.input_width / _REF_PIXELS
        n_students = len(suite.student.label_sources)
        units = n_students * cfg.epochs * n_train * px
    return PlanShape(
        suite=suite.name, pixels=suite.width * suite.height, spp=suite.spp, n_frames=len(suite.frames()),
        counts=counts, n_fits=sum(len(t.params["fits"]) for t in fused),
        n_scored=sum(len(t.params["fits"]) + 1 for t in fused),
        n_labels=sum(len(t.params["keep"]) for t in fused),
        n_previews=sum(len({tuple(k) for k in t.params["previews"]} - {tuple(k) for k in t.params["keep"]})
                       for t in fused),
        n_rows=sum(_metric_rows(t.params) for t in fused),
        n_relative_previews=sum(bool(t.params.get("preview_relative")) for t in fused),
        sweeps=sum(1 if m == "raw" else 2 * window + 1 for m in suite.sensors), n_modes=len(suite.sensors),
        student_units=units, n_students=n_students,
    )  # fmt: skip


def _metric_rows(p: Mapping[str, Any]) -> int:
    """Metric rows a fused task records: per scored prediction, ground truth and region, each metric."""
    regions = bins = 0
    curve = p.get("curve") if "abs_rel" in p["metrics"] else None
    for gt in p["gt"]:
        regions += 1 + (p["outlier_model"] != "none")  # all (+ clean)
        if gt in p["breakdown_gt"]:
            regions += len(p["classes"]) + len(p["bands"])
            bins += round(curve[1] / curve[0]) if curve else 0  # one abs_rel row per bin
    return (len(p["fits"]) + 1) * (regions * len(p["metrics"]) + bins)


def _model_cpu(shape: PlanShape) -> dict[str, float]:
    """CPU seconds per stage from :data:`COST_CONSTANTS` (the whole plan)."""
    c = COST_CONSTANTS
    scale = shape.pixels / _REF_PIXELS
    n = shape.counts
    out = {
        "render": n.get("render", 0) * c["render_drive"]
        + shape.n_frames * (c["render_frame"] + c["render_per_spp"] * shape.spp) * scale,
        "sensors": n.get("sensors", 0) * c["sweep"] * shape.sweeps,
        "teachers": n.get("teachers", 0) * c["teachers"] * scale,
        "pseudo_labels": (
            n.get("pseudo_labels", 0) * c["teachers"]
            + shape.n_fits * c["fit"]
            + shape.n_scored * c["score"]
        )
        * scale,
        "evaluation": n.get("evaluation", 0) * c["evaluation"] * scale,
        "report": c["report"],
    }
    if shape.n_students:
        out["student"] = shape.student_units * c["student"]
    return out


def _model_disk(shape: PlanShape) -> dict[str, float]:
    """Bytes per stage from :data:`DISK_CONSTANTS` (the whole plan)."""
    d = DISK_CONSTANTS
    scale = shape.pixels / _REF_PIXELS
    n = shape.counts
    out = {
        "render": shape.n_frames * d["render_frame"] * scale,
        "sensors": n.get("sensors", 0) * shape.n_modes * d["sensors_mode"] * scale,
        "teachers": n.get("teachers", 0) * d["teachers"] * scale,
        "pseudo_labels": (shape.n_labels + shape.n_previews / 2) * d["label"] * scale
        + shape.n_rows * d["row_cache"]
        + shape.n_relative_previews * d["teachers"] * scale,
        "evaluation": n.get("evaluation", 0) * d["rows_evaluation"],
        "report": d["report"],
        "store": shape.n_rows * d["row_store"],
    }
    if shape.n_students:
        out["student"] = shape.n_students * d["student"]
    return out


def _wall(cpu: Mapping[str, float], n_tasks: int, workers: int) -> float:
    # The students train at most two at once; the report's process and its figure-drawing
    # children count as two at once too. Every other stage spreads over all workers.
    paired = ("student", "report")
    parallel = sum(v for k, v in cpu.items() if k not in paired)
    return (
        parallel / workers + cpu.get("student", 0.0) / min(workers, 2)
        + cpu.get("report", 0.0) / min(workers, 2)
        + n_tasks * COST_CONSTANTS["overhead"]
    )  # fmt: skip


# -- measurements ----------------------------------------------------------------------------------
def costs_file() -> Path | None:
    """Where measured runs are kept (see the module docstring); ``None`` when disabled."""
    given = os.environ.get("RSD_BENCH_COSTS")
    if given is not None:
        return None if given in ("", "0") else Path(given).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rsd" / "bench_costs.json"


def machine() -> dict[str, Any]:
    """The facts a measurement is tied to: host name and CPU count."""
    return {"host": socket.gethostname(), "cpus": os.cpu_count() or 1}


def is_quiet(run: Mapping[str, Any]) -> bool:
    """Whether a recorded run had the machine to itself (see :data:`QUIET_OTHER_CPUS`)."""
    other = run.get("other_cpus")
    return isinstance(other, (int, float)) and other <= QUIET_OTHER_CPUS


def cpu_snapshot() -> tuple[float, float] | None:
    """CPU seconds the whole machine has used since boot (``/proc/stat``: user, nice, system, irq,
    softirq; not idle, iowait or a VM's steal), and this process's with its waited-for children's;
    None where ``/proc/stat`` is not readable."""
    try:
        with open("/proc/stat", encoding="ascii") as f:
            fields = f.readline().split()
        ticks = sum(int(v) for v in fields[1:4]) + sum(int(v) for v in fields[6:8])
        machine_s = ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None
    t = os.times()
    return machine_s, t.user + t.system + t.children_user + t.children_system


def other_cpus(since: tuple[float, float], task_cpu_s: float, wall_s: float) -> float | None:
    """Cores other processes used on average since the :func:`cpu_snapshot` ``since``: the
    machine's CPU minus this run's (this process and its children, or the tasks' own CPU when
    that is more: an executor's workers that are not this process's children), over the wall."""
    now = cpu_snapshot()
    if now is None or wall_s <= 0.0:
        return None
    own = max(now[1] - since[1], task_cpu_s)
    return max(0.0, (now[0] - since[0] - own) / wall_s)


@dataclass
class Measurements:
    """The measured runs of this machine and the cached plan shapes (the costs file's content)."""

    path: Path | None
    runs: list[dict[str, Any]] = field(default_factory=list)
    shapes: dict[str, dict[str, Any]] = field(default_factory=dict)
    other_runs: list[dict[str, Any]] = field(
        default_factory=list
    )  # other machines' runs (kept, unused)

    def _runs_of(
        self, suite: str | None, keep: Callable[[dict[str, Any]], bool]
    ) -> list[dict[str, Any]]:
        """The runs ``keep`` accepts: of ``suite`` when this machine ran it, else of any suite;
        of those, the quiet ones (:data:`QUIET_OTHER_CPUS`) when there are any."""
        got = [r for r in self.runs if keep(r)]
        same = [r for r in got if suite is not None and r.get("suite") == suite] or got
        quiet = [r for r in same if is_quiet(r)]
        return (quiet or same)[-HISTORY:]

    def rate(self, stage: str, kind: str = "cpu", *, suite: str | None = None) -> float | None:
        """Measured/predicted ratio of ``stage`` over the last runs that computed it, or None.

        With ``suite``: over that suite's own runs when there are any (a stage's ratio differs
        between suites, e.g. with their scoring regions and methods), else over every suite's.
        """
        key = f"model_{kind}"
        floor = MIN_MODEL_CPU_S if kind == "cpu" else 0.0
        cold_only = kind == "cpu" and stage in COLD_ONLY_STAGES

        def computed(r: dict[str, Any]) -> bool:
            s = r.get("stages", {}).get(stage)
            if cold_only and "model_wall_s" not in r:
                return False
            if kind == "cpu" and r.get("cost_constants") != CONSTANTS_ID:
                return False  # a ratio to other constants (CONSTANTS_ID)
            return bool(s) and s.get(key, 0.0) >= floor

        got = [r["stages"][stage] for r in self._runs_of(suite, computed)]
        measured = sum(s.get(kind, 0.0) for s in got)
        model = sum(s.get(key, 0.0) for s in got)
        return measured / model if got and model > 0 and measured > 0 else None

    def calibrated(
        self, model: Mapping[str, float], kind: str = "cpu", *, suite: str | None = None
    ) -> tuple[dict[str, float], list[str]]:
        """``model``'s per-stage values (CPU seconds or bytes) times each stage's :meth:`rate`,
        and the stages that had one (the others keep the constants' value)."""
        out, measured = dict(model), []
        for name in out:
            rate = self.rate(name, kind, suite=suite)
            if rate is not None:
                out[name] *= rate
                measured.append(name)
        return out, measured

    def wall_factor(self, *, suite: str | None = None) -> float | None:
        """Measured/modelled wall time of the last cold runs (of ``suite`` when there are any),
        or None."""
        cold = self._runs_of(suite, lambda r: r.get("model_wall_s", 0.0) >= MIN_MODEL_WALL_S)
        if not cold:
            return None
        return sum(r["wall_s"] for r in cold) / sum(r["model_wall_s"] for r in cold)

    def save(self) -> None:
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        shapes = dict(list(self.shapes.items())[-64:])
        data = {
            "version": 1,
            "runs": (self.other_runs + self.runs)[-4 * HISTORY :],
            "shapes": shapes,
        }
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True), encoding="utf-8")
        os.replace(tmp, self.path)


def load_measurements(path: Path | None = None) -> Measurements:
    """The costs file's runs of this machine (an unreadable or missing file gives none)."""
    path = costs_file() if path is None else path
    if path is None or not path.is_file():
        return Measurements(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        runs = [r for r in data.get("runs", []) if isinstance(r, dict)]
        shapes = dict(data.get("shapes", {}))
    except (OSError, ValueError, AttributeError):
        return Measurements(path)
    here = machine()
    mine = [r for r in runs if r.get("machine") == here]
    return Measurements(path, mine, shapes, [r for r in runs if r.get("machine") != here])


def suite_shape(path: Path, measurements: Measurements) -> PlanShape:
    """The :class:`PlanShape` of the suite file ``path``: from the costs file when this file's bytes
    were planned before with the same stage versions, else loaded and planned now (and remembered
    on :meth:`Measurements.save`). A hit reads no suite module: ``rsd bench list --count`` stays
    well under a second."""
    versions = ",".join(f"{k}={v}" for k, v in sorted(STAGE_VERSIONS.items()))
    key = f"{path.stem}:{hashlib.sha256(path.read_bytes()).hexdigest()[:20]}:{versions}:shape{_SHAPE_VERSION}"
    stored = measurements.shapes.get(key)
    if stored is not None:
        try:
            return PlanShape(**stored)
        except TypeError:  # written by another version of this module
            pass
    from rsd.bench.plan import build_plan
    from rsd.bench.suite import load_suite

    shape = plan_shape(build_plan(load_suite(path)))
    measurements.shapes[key] = asdict(shape)
    return shape


def disk_bytes(folder: Path) -> int:
    """Bytes on disk (allocated blocks) of a folder's files, or of one file."""
    if folder.is_file():
        return os.stat(folder).st_blocks * 512
    total = 0
    for root, _, files in os.walk(folder):
        for name in files:
            try:
                total += os.stat(os.path.join(root, name)).st_blocks * 512
            except OSError:
                pass
    return total


def record_run(
    plan: Plan, summary: Any, cache: Any, *, workers: int, since: tuple[float, float] | None = None
) -> Path | None:
    """Append a finished run's per-stage measurements to the costs file; returns its path.

    ``since``: the :func:`cpu_snapshot` taken when the run started; the record then says how many
    cores other processes used meanwhile (``other_cpus``), and the estimates prefer quiet runs.

    ``summary`` is the run's :class:`~rsd.bench.runner.RunSummary`, ``cache`` its
    :class:`~rsd.bench.cache.StageCache`. Only stages with computed tasks give CPU rates; the
    cache bytes of every stage are measured (on disk, whoever computed them); a run that computed
    every task records its wall time against the model's. Nothing is recorded when the file is
    disabled or the run did not finish; a write error is ignored (the costs are a convenience).
    """
    path = costs_file()
    if path is None or summary.status != "done":
        return None
    shape = plan_shape(plan)
    model_cpu, model_disk = _model_cpu(shape), _model_disk(shape)
    by_stage: dict[str, list[Any]] = {}
    for t in plan.tasks:
        by_stage.setdefault(t.stage, []).append(t)
    stages: dict[str, dict[str, float]] = {}
    cold = True
    for name, st in summary.stages.items():
        if name not in model_cpu or st.total == 0:
            continue
        entry: dict[str, float] = {"tasks": float(st.computed)}
        if st.computed:
            entry["cpu"] = st.cpu_s
            entry["model_cpu"] = model_cpu[name] * st.computed / st.total
        if st.computed < st.total:
            cold = False
        if name == "report":
            if summary.report_dir is not None:
                entry["disk"] = float(disk_bytes(Path(summary.report_dir)))
                entry["model_disk"] = model_disk["report"]
        else:
            entry["disk"] = float(
                sum(disk_bytes(cache.entry(name, t.key)) for t in by_stage.get(name, []))
            )
            entry["model_disk"] = model_disk[name]
        stages[name] = entry
    store = sum(disk_bytes(p) for p in Path(summary.results_dir).glob("results.sqlite*"))
    stages["store"] = {"disk": float(store), "model_disk": model_disk["store"]}
    run: dict[str, Any] = {
        "machine": machine(), "suite": plan.suite.name, "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "workers": workers, "frames": shape.n_frames, "tasks": shape.n_tasks, "wall_s": summary.wall_s,
        "stages": stages, "cost_constants": CONSTANTS_ID,
    }  # fmt: skip
    if cold:
        measured = {k: v["cpu"] for k, v in stages.items() if "cpu" in v}
        run["model_wall_s"] = _wall(measured, shape.n_tasks, workers)
    if since is not None:
        task_cpu = sum(st.cpu_s for st in summary.stages.values())
        other = other_cpus(since, task_cpu, summary.wall_s)
        if other is not None:
            run["other_cpus"] = round(other, 3)
    try:
        measurements = load_measurements(path)
        measurements.runs.append(run)
        measurements.save()
    except OSError:
        return None
    return path


# -- estimates -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CostEstimate:
    """Estimated CPU seconds and cache bytes per stage, and wall seconds on ``workers`` cores."""

    cpu_s: dict[str, float]
    workers: int
    n_tasks: int = 0
    disk_bytes: dict[str, float] = field(default_factory=dict)
    n_frames: int = 1
    measured: tuple[str, ...] = ()  # stages whose rate comes from measured runs
    wall_factor: float = 1.0

    @property
    def wall_s(self) -> float:
        return _wall(self.cpu_s, self.n_tasks, self.workers) * self.wall_factor

    @property
    def disk_per_frame(self) -> float:
        """Bytes of the results directory per frame (cache entries and report)."""
        return sum(self.disk_bytes.values()) / max(self.n_frames, 1)

    def describe(self) -> str:
        return f"~{_fmt(self.wall_s)} (est.)"


def _fmt(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def fmt_bytes(n: float) -> str:
    """``n`` bytes as ``'3.2 MB'`` (decimal units)."""
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n:.0f} B"


def estimate_cost(
    plan: Plan | PlanShape, *, workers: int = 2, measurements: Measurements | None = None
) -> CostEstimate:
    """Estimate the cost of running ``plan`` (or its shape) from an empty cache on ``workers`` cores.

    With ``measurements`` (:func:`load_measurements`), each stage's constant is scaled by the
    measured/predicted ratio of this machine's last runs and the wall time by the measured/modelled
    ratio of its last cold runs; without, the documented constants alone.
    """
    shape = plan if isinstance(plan, PlanShape) else plan_shape(plan)
    cpu, disk = _model_cpu(shape), _model_disk(shape)
    measured: list[str] = []
    factor = 1.0
    if measurements is not None:
        cpu, measured = measurements.calibrated(cpu, suite=shape.suite)
        disk, _ = measurements.calibrated(disk, "disk", suite=shape.suite)
        factor = measurements.wall_factor(suite=shape.suite) or 1.0
    order = {s: i for i, s in enumerate(_STAGE_ORDER)}
    return CostEstimate(cpu, workers, shape.n_tasks, disk, shape.n_frames,
                        tuple(sorted(measured, key=lambda s: order.get(s, len(order)))), factor)  # fmt: skip
