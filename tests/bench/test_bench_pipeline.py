"""The real stages end to end on the tiny suite: rows recorded, executors agree, reliability."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from rsd.bench.cache import StageCache
from rsd.bench.plan import build_plan
from rsd.bench.runner import (
    NOT_COLLECTED,
    PENDING,
    ResultsOwnedError,
    TaskFailedError,
    run_suite,
    suite_status,
)
from rsd.bench.suite import Suite, suite_from_dict
from rsd.provenance import FULL_KEYS
from rsd.report import build_report
from rsd.results.writer import ResultsStore

# Columns that record when/where/how long, not what: excluded when comparing two runs.
RUN_COLUMNS = ("wall_s", "cpu_s", "worker", "run_id", "finished_at", "calib_ms", "train_s")
TABLES = ("tasks", "frames", "calibrations", "metrics", "students", "artifacts")
TINY = Path(__file__).parent / "suites" / "tiny.toml"


def dump(results: Path) -> dict[str, list[tuple[object, ...]]]:
    with ResultsStore(results) as store:
        return {t: store.dump(t, exclude=RUN_COLUMNS) for t in TABLES}


def without_student(suite: Suite) -> Suite:
    data = suite.to_dict()
    del data["student"]
    return suite_from_dict(data, source="tiny without student")


def test_tiny_suite_records_every_figure(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path
) -> None:
    results = tmp_path / "results"
    summary = run_suite(
        tiny_suite, results, workers=1, report_out=tmp_path / "report", report=build_report
    )
    assert summary.status == "done", summary.format()
    assert summary.stages["render"].cached == 2 and summary.stages["sensors"].cached == 4
    # One fused task per frame and setting: every method x space, each label scored in memory.
    assert summary.stages["pseudo_labels"].computed == 8
    assert summary.stages["evaluation"].computed == 4  # the metric teacher, once per frame
    assert (tmp_path / "report" / "report.md").is_file() and (
        tmp_path / "report" / "report.html"
    ).is_file()
    report_md = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert (
        "Calibration scatter of masked_ransac" in report_md and "figures/scatter.png" in report_md
    )

    frames, settings = tiny_suite.frames(), tiny_suite.outlier_settings()
    methods, spaces = tiny_suite.calibration.methods, tiny_suite.calibration.spaces
    with ResultsStore(results) as store:
        q = store.query
        assert q("SELECT COUNT(*) FROM frames")[0][0] == 4
        assert {r[0] for r in q("SELECT split FROM frames")} == {"train", "test"}
        n_cal = len(frames) * len(settings) * len(methods) * len(spaces)
        assert q("SELECT COUNT(*) FROM calibrations")[0][0] == n_cal
        # A fitted method has (s, t), the true map in its teacher's space, inliers and a time.
        row = q(
            "SELECT scale, shift, true_scale, true_shift, inlier_fraction, calib_ms, status FROM calibrations "
            "WHERE method = 'masked_ransac' AND space = 'disparity' AND outlier_model = 'none' LIMIT 1"
        )[0]
        assert all(v is not None for v in row) and row[6] in ("ok", "fallback")
        assert (
            q("SELECT COUNT(*) FROM calibrations WHERE method = 'baseline' AND scale IS NOT NULL")[
                0
            ][0]
            == 0
        )
        # Metrics: every subject, every ground truth, regions at the clean setting.
        subjects = {r[0] for r in q("SELECT DISTINCT subject FROM metrics")}
        assert subjects == {"pseudo_label", "teacher_metric", "teacher_relative", "student"}
        assert {r[0] for r in q("SELECT DISTINCT gt FROM metrics")} == {"exact", "lidar_raw"}
        regions = {
            r[0] for r in q("SELECT DISTINCT region FROM metrics WHERE outlier_model = 'none'")
        }
        assert regions == {"all", "class:road", "class:building", "band:0-20", "band:20-80"}
        assert {
            r[0] for r in q("SELECT DISTINCT region FROM metrics WHERE outlier_model = 'uniform'")
        } == {"all", "clean"}
        n = q(
            "SELECT COUNT(*) FROM metrics WHERE subject = 'pseudo_label' AND region = 'all' AND metric = 'abs_rel'"
        )
        assert n[0][0] == n_cal * 2  # x 2 ground truths
        # The stored value is the metric of the stored label (nothing recomputed differently).
        from rsd.datasets.rendered import RenderedDrive
        from rsd.metrics import compute

        plan = build_plan(tiny_suite)
        f = frames[0]
        from rsd.bench.suite import OutlierSetting

        # A student's train label is on disk (the others stay in memory).
        f = next(f for f in frames if f.split == "train")
        label_task = plan.labels[
            (f.frame_id, OutlierSetting("none", 0.0), "masked_ransac", "depth", "uncapped")
        ]
        entry = results / "cache" / "pseudo_labels" / label_task.key
        label = np.load(entry / "label_masked_ransac_depth_uncapped.npy")
        assert not (entry / "label_mse_depth_uncapped.npy").exists()
        drive = RenderedDrive(results / "cache" / "render" / plan.renders[(f.recipe, f.seed)].key)
        expected = compute(label, drive.read_depth(f.index), crop="garg")["abs_rel"]
        stored = q(
            "SELECT value FROM metrics WHERE frame_id = ? AND subject = 'pseudo_label' AND method = 'masked_ransac' "
            "AND space = 'depth' AND outlier_model = 'none' AND gt = 'exact' AND region = 'all' "
            "AND metric = 'abs_rel'",
            (f.frame_id,),
        )[0][0]
        assert stored == pytest.approx(expected, rel=1e-12)
        # Student row and test-frame metrics.
        student = q("SELECT student_id, status, n_train, n_params, run_dir FROM students")
        assert student[0][:3] == ("masked_ransac/depth/quick", "done", 2) and student[0][3] > 0
        test_ids = {f.frame_id for f in frames if f.split == "test"}
        assert {
            r[0] for r in q("SELECT DISTINCT frame_id FROM metrics WHERE subject = 'student'")
        } == test_ids
        # Artifacts point at files, relative to the results directory.
        arts = q("SELECT kind, path FROM artifacts")
        kinds = {k for k, _ in arts}
        assert {
            "rgb",
            "depth",
            "semantics",
            "lidar_raw",
            "teacher_metric",
            "teacher_relative",
            "pseudo_label:masked_ransac:disparity",
        } <= kinds
        assert all(not Path(p).is_absolute() and (results / p).is_file() for _, p in arts)
        # The calibration scatter of the preview frame: masked_ransac in each space, its fitted
        # line the calibrations row's, its inlier flags the row's inlier fraction.
        scatters = q("SELECT frame_id, kind, path FROM artifacts WHERE kind LIKE 'scatter:%'")
        assert {k for _, k, _ in scatters} == {
            "scatter:masked_ransac:depth",
            "scatter:masked_ransac:disparity",
        }
        for frame_id, kind, path in scatters:
            space = kind.split(":")[2]
            cal = q(
                "SELECT scale, shift, true_scale, true_shift, inlier_fraction, n_support FROM calibrations "
                "WHERE frame_id = ? AND method = 'masked_ransac' AND space = ? AND outlier_model = 'none'",
                (frame_id, space),
            )
            assert len(cal) == 1
            scale, shift, true_scale, true_shift, inlier_fraction, n_support = cal[0]
            with np.load(results / path, allow_pickle=False) as z:
                assert (float(z["scale"]), float(z["shift"])) == (scale, shift)
                true = (float(z["true_scale"]), float(z["true_shift"]))
                assert true == (true_scale, true_shift) or (
                    true_scale is None and all(np.isnan(true))
                )
                n = z["metric"].size
                assert n == z["relative"].size == z["support"].size == z["inlier"].size
                assert n == min(5000, int(z["n_valid"]))  # 64 x 24 pixels: none left out
                assert int(z["support"].sum()) == n_support
                assert not (z["inlier"] & ~z["support"]).any()
                assert z["inlier"].sum() / z["support"].sum() == pytest.approx(
                    inlier_fraction, abs=1e-9
                )
                assert str(z["unit"]) == {"depth": "m", "disparity": "1/m"}[space]
        run = store.last_run()
        assert run is not None and run["status"] == "done" and run["config"] == tiny_suite.to_dict()
        assert {"commit", "numpy", "torch", "threads_per_task", "executor"} <= set(run["env"])
        timings = {
            r[0] for r in q("SELECT stage FROM stage_timings WHERE run_id = ?", (run["run_id"],))
        }
        assert {"render", "pseudo_labels", "evaluation", "student", "report"} <= timings

    _, stages, failed = suite_status(results)
    assert all(s.left == 0 for s in stages.values()) and not failed
    # this run computed: full facts, collected while its tasks ran, recorded when it ended
    assert run["env"]["mitsuba variant"] not in (NOT_COLLECTED, PENDING)
    assert run["env"]["torch device"] in ("cpu", "cuda")
    # A rerun finds everything done, and records that it imported neither Mitsuba nor torch.
    again = run_suite(tiny_suite, results, workers=1)
    assert sum(s.computed + s.cached for s in again.stages.values()) == 0
    with ResultsStore(results) as store:
        rerun = store.last_run()
    assert rerun is not None and rerun["run_id"] != run["run_id"]
    assert {rerun["env"][k] for k in FULL_KEYS} == {NOT_COLLECTED}
    assert rerun["env"]["torch"] == run["env"]["torch"]  # versions still come from metadata


def test_executors_agree(tmp_path: Path, tiny_suite: Suite, tiny_render_cache: Path) -> None:
    """Inline, a 2-process pool and a local Ray instance write the same rows."""
    pytest.importorskip("ray")
    dumps = {}
    for name, kind, workers in (("inline", "local", 1), ("pool", "local", 2), ("ray", "ray", 2)):
        results = tmp_path / name
        for stage in ("render", "sensors"):
            shutil.copytree(tiny_render_cache / stage, results / "cache" / stage)
        summary = run_suite(tiny_suite, results, workers=workers, executor=kind)
        assert summary.status == "done", summary.format()
        assert summary.stages["pseudo_labels"].computed == 8  # 4 frames x 2 settings, fused
        dumps[name] = dump(results)
    assert dumps["pool"] == dumps["inline"]
    assert dumps["ray"] == dumps["inline"]


def test_corrupt_cached_render_is_detected_and_recomputed(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path
) -> None:
    suite = without_student(tiny_suite)
    plan = build_plan(suite)
    render = next(iter(plan.renders.values()))
    exr = tiny_cache / "render" / render.key / "depth" / "000001.exr"
    good = exr.read_bytes()
    exr.write_bytes(good[: len(good) // 2])  # truncated
    assert StageCache(tiny_cache).bad_files("render", render.key) == ["depth/000001.exr"]
    summary = run_suite(suite, tmp_path / "results", workers=1)
    assert summary.status == "done", summary.format()
    assert summary.stages["render"].computed == 1 and summary.stages["render"].cached == 1
    assert exr.read_bytes() == good  # re-rendered, identical
    assert StageCache(tiny_cache).verify("render", render.key)


def test_failing_frame_is_recorded_and_the_suite_goes_on(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import rsd.bench.stages as stages

    suite = without_student(tiny_suite)
    real = stages.run_metric_teacher

    def flaky(ctx):  # type: ignore[no-untyped-def]
        if ctx.params["frame_id"] == "urban/s0/f000001":
            raise ValueError("emulated teacher crash")
        return real(ctx)

    monkeypatch.setattr(stages, "run_metric_teacher", flaky)
    results = tmp_path / "results"
    summary = run_suite(suite, results, workers=1)
    assert summary.status == "failed"
    assert summary.stages["teachers"].failed == 1
    per_frame = len(suite.outlier_settings())  # one fused task per setting
    assert summary.stages["pseudo_labels"].blocked == per_frame
    assert summary.stages["pseudo_labels"].computed == 3 * per_frame
    with ResultsStore(results) as store:
        failed = {label: err for _, label, err in store.failed_tasks()}
        assert (
            "ValueError: emulated teacher crash"
            in failed["urban/s0/f000001 metric metric-emulator"]
        )
        assert store.query("SELECT COUNT(DISTINCT frame_id) FROM calibrations")[0][0] == 3
    with pytest.raises(TaskFailedError, match="emulated teacher crash"):  # the retry fails again
        run_suite(suite, results, workers=1, fail_fast=True)
    # Fixed, the rerun completes only what was missing.
    monkeypatch.setattr(stages, "run_metric_teacher", real)
    again = run_suite(suite, results, workers=1)
    assert again.status == "done" and again.stages["teachers"].computed == 1
    assert again.stages["pseudo_labels"].computed == per_frame


def test_changing_one_rate_recomputes_only_its_tasks(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path
) -> None:
    suite = without_student(tiny_suite)
    results = tmp_path / "results"
    run_suite(suite, results, workers=1)
    data = suite.to_dict()
    data["outliers"]["rates"] = [0.0, 0.5]
    changed = suite_from_dict(data)
    with pytest.raises(
        ResultsOwnedError, match=r"earlier configuration of suite 'tiny'.*--replace"
    ):
        run_suite(changed, results, workers=1)  # refused: it would delete results
    summary = run_suite(changed, results, workers=1, replace=True)
    per_frame = (
        1  # one fused task per frame and setting: the relative teacher, every method x space
    )
    assert summary.pruned == 4 * per_frame  # the old rate's fused tasks
    assert summary.stages["render"].computed == summary.stages["sensors"].computed == 0
    assert (
        summary.stages["teachers"].computed == 0
    )  # the metric teacher does not depend on the rate
    assert summary.stages["pseudo_labels"].computed == 4 * per_frame
    with ResultsStore(results) as store:
        rates = {r[0] for r in store.query("SELECT DISTINCT outlier_rate FROM calibrations")}
    assert rates == {0.0, 0.5}


def test_second_runner_refuses_with_the_holders_pid(tmp_path: Path) -> None:
    results = tmp_path / "results"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            textwrap.dedent(f"""
            import time
            from rsd.results.lock import RunLock
            with RunLock({str(results)!r}):
                print("locked", flush=True)
                time.sleep(60)
        """),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        cli = subprocess.run(
            [
                sys.executable,
                "-m",
                "rsd.cli",
                "bench",
                "run",
                str(TINY),
                "--results",
                str(results),
                "--no-report",
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert cli.returncode == 2
        assert f"in use by another runner (pid {holder.pid} " in cli.stderr
        assert "--wait" in cli.stderr
        assert not (results / "results.sqlite").exists()  # refused before touching anything
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.slow
def test_real_resume_after_kill_equals_uninterrupted(
    tmp_path: Path, tiny_suite: Suite, tiny_render_cache: Path
) -> None:
    """SIGKILL `rsd bench run` at a random point; the resumed store equals an uninterrupted one."""

    def fresh(name: str) -> Path:
        results = tmp_path / name
        for stage in ("render", "sensors"):
            shutil.copytree(tiny_render_cache / stage, results / "cache" / stage)
        return results

    reference = fresh("reference")
    run_suite(tiny_suite, reference, workers=1)
    killed = fresh("killed")
    cmd = [
        sys.executable,
        "-m",
        "rsd.cli",
        "bench",
        "run",
        str(TINY),
        "--results",
        str(killed),
        "--workers",
        "2",
        "--no-report",
    ]
    proc = subprocess.Popen(
        cmd,
        env={**os.environ, "RSD_PROGRESS": "0"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    target = random.randint(5, 100)
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            with ResultsStore(killed, readonly=True) as store:
                if len(store.task_status()) >= target:
                    break
        except (sqlite3.OperationalError, Exception):
            pass
        time.sleep(0.05)
    workers = subprocess.run(
        ["pgrep", "-P", str(proc.pid), "-f", "multiprocessing.spawn"],
        capture_output=True,
        text=True,
    ).stdout.split()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    time.sleep(1.0)
    # The pool's workers die with the runner (seen left behind, blocked, before PR_SET_PDEATHSIG).
    assert not [
        w
        for w in workers
        if Path(f"/proc/{w}").exists()
        and Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    ]
    with ResultsStore(killed) as store:
        assert len(store.task_status()) < len(build_plan(tiny_suite).tasks)
    resumed = run_suite(tiny_suite, killed, workers=1)
    assert resumed.status == "done"
    assert dump(killed) == dump(reference)


def test_status_and_export_commands(tmp_path: Path, tiny_suite: Suite, tiny_cache: Path) -> None:
    from rsd.cli import main

    suite = without_student(tiny_suite)
    results = tmp_path / "results"
    run_suite(suite, results, workers=1)
    out = tmp_path / "export"
    assert main(["results", "export", str(results), "--format", "csv", "--out", str(out)]) == 0
    assert (out / "metrics.csv").read_text().splitlines()[0].startswith("frame_id,subject,method")
    assert main(["bench", "status", str(results)]) == 0
    # Without a student, only the preview frame's headline labels (3 methods x 2 spaces) and its
    # relative map are written, at the clean setting.
    manifests = [
        json.loads(m.read_text())
        for m in (results / "cache" / "pseudo_labels").glob("*/manifest.json")
    ]
    assert {m["stage"] for m in manifests} == {"pseudo_labels"}
    assert sum(name.startswith("label_") for m in manifests for name in m["files"]) == 6
    assert sum(name == "relative.npy" for m in manifests for name in m["files"]) == 1
