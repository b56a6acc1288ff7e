"""Cost estimates: the documented constants without measurements, calibrated by measured runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rsd.bench import cost
from rsd.bench.cost import estimate_cost, load_measurements, plan_shape
from rsd.bench.plan import build_plan
from rsd.bench.runner import run_suite
from rsd.bench.suite import Suite, load_suite, suite_from_dict


def test_without_measurements_the_constants_are_used_and_said(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from rsd.cli import main

    monkeypatch.setenv("RSD_BENCH_COSTS", str(tmp_path / "costs.json"))
    plan = build_plan(load_suite("quick"))
    plain = estimate_cost(plan)
    assert plain.measured == () and plain.wall_factor == 1.0
    assert (
        estimate_cost(plan, measurements=load_measurements()).wall_s == plain.wall_s
    )  # nothing measured yet
    # The fused task: a fit and a scored prediction per method x space, plus the oracle.
    shape = plan_shape(plan)
    assert shape.n_fits == 30 * 2 * 18 and shape.n_scored == shape.n_fits + 60
    assert plain.disk_per_frame > 0
    assert main(["bench", "list", "--count"]) == 0
    out = capsys.readouterr().out
    assert "No measured run on this machine" in out and "disk/frame" in out
    # The shapes are remembered: a second listing plans nothing.
    monkeypatch.setattr("rsd.bench.plan.build_plan", lambda *a, **k: pytest.fail("planned again"))
    assert main(["bench", "list", "--count"]) == 0


def test_a_run_calibrates_the_estimate_of_its_own_plan(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    costs = tmp_path / "costs.json"
    monkeypatch.setenv("RSD_BENCH_COSTS", str(costs))
    data = tiny_suite.to_dict()
    del data["student"]
    suite = suite_from_dict(data, source="tiny without student")
    summary = run_suite(suite, tmp_path / "results", workers=1)
    assert summary.status == "done"
    (run,) = json.loads(costs.read_text())["runs"]
    assert run["machine"] == cost.machine() and run["suite"] == "tiny" and run["frames"] == 4
    assert run["other_cpus"] >= 0.0  # the cores other processes used meanwhile (/proc/stat)
    stages = run["stages"]
    assert (
        stages["render"]["tasks"] == 0 and "cpu" not in stages["render"]
    )  # cached: no rate, but its bytes
    assert stages["render"]["disk"] > 0 and stages["store"]["disk"] > 0
    assert stages["pseudo_labels"]["cpu"] == pytest.approx(summary.stages["pseudo_labels"].cpu_s)
    measurements = load_measurements()
    # Too small to calibrate anything with the default floor: its fixed per-task costs would set the rates.
    assert measurements.rate("pseudo_labels") is None and measurements.wall_factor() is None
    monkeypatch.setattr(cost, "MIN_MODEL_CPU_S", 0.0)
    est = estimate_cost(build_plan(suite), workers=1, measurements=measurements)
    # The measured stages' estimates are what they cost; an unmeasured one keeps its constant.
    assert "pseudo_labels" in est.measured and "render" not in est.measured
    assert est.cpu_s["pseudo_labels"] == pytest.approx(summary.stages["pseudo_labels"].cpu_s)
    assert est.cpu_s["render"] == estimate_cost(build_plan(suite), workers=1).cpu_s["render"]
    # Another machine's runs are kept in the file but not used here.
    monkeypatch.setattr(cost, "machine", lambda: {"host": "elsewhere", "cpus": 64})
    assert load_measurements().runs == [] and len(load_measurements().other_runs) == 1


def test_a_cold_run_calibrates_the_wall_time(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A run that computed everything: the estimate of its plan is its wall time."""
    monkeypatch.setenv("RSD_BENCH_COSTS", str(tmp_path / "costs.json"))
    measurements = load_measurements()
    plan = build_plan(load_suite("quick"))
    model = estimate_cost(plan, workers=2)
    stages = {
        name: {"tasks": 1.0, "cpu": 2.0 * v, "model_cpu": v} for name, v in model.cpu_s.items()
    }
    measured_cpu = {k: 2.0 * v for k, v in model.cpu_s.items()}
    model_wall = cost._wall(measured_cpu, model.n_tasks, 2)
    measurements.runs.append(
        {
            "machine": cost.machine(),
            "suite": "quick",
            "finished": "-",
            "wall_s": 1.5 * model_wall,
            "model_wall_s": model_wall,
            "stages": stages,
            "cost_constants": cost.CONSTANTS_ID,
        }
    )
    assert model_wall >= cost.MIN_MODEL_WALL_S
    est = estimate_cost(plan, workers=2, measurements=measurements)
    # Every stage the constants put at >= 1 CPU-s is measured at twice that, the wall at 1.5x the model's.
    scaled = {k: 2.0 * v if v >= cost.MIN_MODEL_CPU_S else v for k, v in model.cpu_s.items()}
    assert set(est.measured) == {k for k, v in model.cpu_s.items() if v >= cost.MIN_MODEL_CPU_S}
    assert est.wall_s == pytest.approx(1.5 * cost._wall(scaled, model.n_tasks, 2))


def _recorded_run(
    suite: str,
    wall_ratio: float,
    *,
    stage: str = "sensors",
    ratio: float | None = None,
    other: float | None = None,
    constants: str | None = cost.CONSTANTS_ID,
) -> dict[str, object]:
    """A cold run's record: wall time and ``stage``'s CPU at ``wall_ratio`` (or ``ratio``) of the
    model's; ``other``: the cores other processes used meanwhile (absent when None);
    ``constants``: the cost constants' fingerprint it was recorded with (absent when None)."""
    cpu = (wall_ratio if ratio is None else ratio) * 50.0
    run: dict[str, object] = {
        "machine": cost.machine(), "suite": suite, "finished": "-",
        "wall_s": wall_ratio * 100.0, "model_wall_s": 100.0,
        "stages": {stage: {"tasks": 1.0, "cpu": cpu, "model_cpu": 50.0}},
    }  # fmt: skip
    if constants is not None:
        run["cost_constants"] = constants
    if other is not None:
        run["other_cpus"] = other
    return run


def _quick_run(wall_ratio: float, other: float | None) -> dict[str, object]:
    return _recorded_run("quick", wall_ratio, other=other)


def test_a_suite_is_estimated_from_its_own_runs_when_there_are_any(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A stage's measured/predicted ratio differs between suites (their scoring regions and
    methods): a suite this machine ran is calibrated by its own runs, another by every suite's."""
    monkeypatch.setenv("RSD_BENCH_COSTS", str(tmp_path / "costs.json"))
    measurements = load_measurements()

    def run(suite: str, ratio: float, wall_ratio: float) -> dict[str, object]:
        return _recorded_run(suite, wall_ratio, stage="pseudo_labels", ratio=ratio)

    measurements.runs += [run("outlier-sweep", 0.4, 0.9), run("quick", 0.7, 1.2)]
    measurements.runs += [run("quick", 0.7, 1.2) for _ in range(cost.HISTORY)]
    assert measurements.rate("pseudo_labels", suite="outlier-sweep") == pytest.approx(0.4)
    assert measurements.wall_factor(suite="outlier-sweep") == pytest.approx(0.9)
    assert measurements.rate("pseudo_labels", suite="quick") == pytest.approx(0.7)
    # a suite never run here: the last HISTORY runs of any suite (the sweep's is older than those)
    assert measurements.rate("pseudo_labels", suite="paper") == pytest.approx(0.7)
    assert measurements.rate("pseudo_labels") == pytest.approx(0.7)
    sweep = build_plan(load_suite("outlier-sweep"))
    plain = estimate_cost(sweep, workers=2).cpu_s["pseudo_labels"]
    est = estimate_cost(sweep, workers=2, measurements=measurements)
    assert est.cpu_s["pseudo_labels"] == pytest.approx(0.4 * plain)
    assert est.wall_factor == pytest.approx(0.9)


def test_a_tasks_cpu_counts_the_children_it_waited_for() -> None:
    """The report draws its figures in child processes: their CPU is the task's."""
    import subprocess
    import sys

    from rsd.bench.tasks import cpu_seconds

    before = cpu_seconds()
    code = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.4: pass"
    subprocess.run([sys.executable, "-c", code], check=True)
    assert cpu_seconds() - before >= 0.35


def test_runs_that_shared_the_machine_calibrate_only_without_quiet_ones(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two quick runs beside a test suite took twice their time alone: newer than the quiet runs,
    they must not set the estimate; without a quiet run every run counts."""
    monkeypatch.setenv("RSD_BENCH_COSTS", str(tmp_path / "costs.json"))
    m = load_measurements()
    m.runs += [_quick_run(1.1, None), _quick_run(1.8, None)]  # before the field: unknown
    assert m.wall_factor(suite="quick") == pytest.approx(1.45)
    assert m.rate("sensors", suite="quick") == pytest.approx(1.45)
    m.runs += [_quick_run(1.1, 0.05), _quick_run(2.0, 1.2), _quick_run(1.2, 0.2)]
    assert [cost.is_quiet(r) for r in m.runs] == [False, False, True, False, True]
    assert m.wall_factor(suite="quick") == pytest.approx(1.15)  # the two quiet runs
    assert m.rate("sensors", suite="quick") == pytest.approx(1.15)
    assert m.wall_factor(suite="paper") == pytest.approx(1.15)  # no run of its own: any suite's


def test_other_processes_cpu_is_measured_apart_from_the_runs_own() -> None:
    """A process that is not this one's (waited-for) child counts as another's load; the tasks'
    CPU stands in for workers that are not children."""
    import subprocess
    import sys
    import time

    since = cost.cpu_snapshot()
    assert since is not None  # Linux: /proc/stat
    t0 = time.perf_counter()
    code = (
        "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.6: pass\n"
        "print('done', flush=True)\ntime.sleep(30)"
    )
    other = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout is not None and other.stdout.readline().strip() == "done"
        wall = time.perf_counter() - t0
        assert cost.other_cpus(since, 0.0, wall) * wall >= 0.5  # not yet reaped: another's
        assert cost.other_cpus(since, 1e6, wall) == 0.0  # the tasks' CPU, when larger, is the run's
    finally:
        other.kill()
        other.wait()


def test_other_cpus_is_the_machines_cpu_less_the_runs_over_the_wall(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(cost, "cpu_snapshot", lambda: (130.0, 25.0))
    assert cost.other_cpus((100.0, 10.0), 5.0, 10.0) == pytest.approx(1.5)  # own: 15 s
    assert cost.other_cpus((100.0, 10.0), 20.0, 10.0) == pytest.approx(1.0)  # the tasks': 20 s
    assert cost.other_cpus((100.0, 10.0), 50.0, 10.0) == 0.0
    assert cost.other_cpus((100.0, 10.0), 5.0, 0.0) is None


def test_a_rerun_does_not_calibrate_the_cold_report(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A rerun's report reuses the cached metric index and figures: 1.3 CPU-s where a cold one
    takes 15-21. Only cold runs set the report's rate; other stages take any run that computed."""
    monkeypatch.setenv("RSD_BENCH_COSTS", str(tmp_path / "costs.json"))
    m = load_measurements()
    cold = _quick_run(1.0, 0.0)
    cold["stages"] = {"report": {"tasks": 1.0, "cpu": 18.0, "model_cpu": 17.0}}
    warm = {k: v for k, v in cold.items() if k != "model_wall_s"}
    warm["stages"] = {
        "report": {"tasks": 1.0, "cpu": 1.3, "model_cpu": 17.0},
        "sensors": {"tasks": 2.0, "cpu": 3.0, "model_cpu": 2.0},
    }
    m.runs += [cold, warm, warm]
    assert m.rate("report", suite="quick") == pytest.approx(18.0 / 17.0)
    assert m.rate("sensors", suite="quick") == pytest.approx(1.5)  # a partial run's stage counts


def test_the_listing_says_how_many_runs_were_quiet(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from rsd.cli import main

    monkeypatch.setenv("RSD_BENCH_COSTS", str(tmp_path / "costs.json"))
    m = load_measurements()
    m.runs += [_quick_run(1.1, 0.05), _quick_run(2.0, 1.2), _quick_run(1.0, None)]
    m.save()
    assert main(["bench", "list", "--count"]) == 0
    out = capsys.readouterr().out
    assert "from 3 measured run(s) on this machine" in out
    assert "<= 0.25 cores meanwhile), preferred: 1." in out


def test_runs_recorded_with_other_constants_set_no_cpu_rate_but_their_wall_factor(
    tmp_path: Path,
) -> None:
    """A measured/predicted CPU ratio is relative to the constants of its day: records made with
    other constants (or before the fingerprint existed) must not scale today's, while their wall
    time over the modelled wall time (from their measured CPU) is still a measurement."""
    path = tmp_path / "costs.json"
    old = [_recorded_run("quick", 1.2, ratio=0.2, constants=c) for c in ("0123456789ab", None)]
    path.write_text(json.dumps({"version": 1, "runs": old, "shapes": {}}))
    m = cost.load_measurements(path)
    assert m.rate("sensors", suite="quick") is None
    assert m.wall_factor(suite="quick") == pytest.approx(1.2)
    m.runs.append(_recorded_run("quick", 1.2, ratio=0.5))
    assert m.rate("sensors", suite="quick") == pytest.approx(0.5)
