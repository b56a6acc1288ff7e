"""The runner's machinery on a toy graph: resume after kill -9, failures, fail-fast, executors."""

from __future__ import annotations

import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from bench_toy_stages import run_toy, toy_tasks

from rsd._validate import RsdInputError
from rsd.bench.cache import StageCache
from rsd.bench.executors import InlineExecutor, create_executor
from rsd.bench.runner import TaskFailedError, new_run_id, run_tasks, tasks_left
from rsd.results.writer import ResultsStore

RUN_COLUMNS = ("wall_s", "cpu_s", "worker", "run_id", "finished_at", "calib_ms")
HERE = Path(__file__).parent


def dump(results: Path) -> dict[str, list[tuple[object, ...]]]:
    """Every result table, without timing/run columns, sorted."""
    with ResultsStore(results) as store:
        return {
            t: store.dump(t, exclude=RUN_COLUMNS)
            for t in ("tasks", "frames", "calibrations", "metrics", "students", "artifacts")
        }


def test_rerun_does_nothing_and_deleted_rows_are_rewritten_from_cache(tmp_path: Path) -> None:
    first = run_toy(tmp_path)
    assert first.stages["evaluation"].computed == 6 and first.n_failed == 0
    again = run_toy(tmp_path)
    assert sum(s.earlier for s in again.stages.values()) == 15
    assert sum(s.computed + s.cached for s in again.stages.values()) == 0
    reference = dump(tmp_path)
    with ResultsStore(tmp_path) as store:  # lose the store rows of some tasks
        store.conn.execute("DELETE FROM tasks WHERE stage = 'pseudo_labels'")
    third = run_toy(tmp_path)
    assert third.stages["pseudo_labels"].cached == 6 and third.stages["pseudo_labels"].computed == 0
    assert dump(tmp_path) == reference


def test_missing_upstream_output_is_recomputed_when_needed(tmp_path: Path) -> None:
    run_toy(tmp_path)
    cache = StageCache(tmp_path / "cache")
    render = next(t for t in toy_tasks() if t.stage == "render")
    label = next(t for t in toy_tasks() if t.stage == "pseudo_labels" and t.deps() == [render.key])
    (cache.entry("render", render.key) / "depth.npy").unlink()
    with ResultsStore(tmp_path) as store:
        # Nothing needs the render: it is not rerun.
        assert tasks_left(toy_tasks(), store, cache) == set()
        store.conn.execute("DELETE FROM tasks WHERE key = ?", (label.key,))
        store.conn.execute("DELETE FROM metrics")
        assert render.key in tasks_left(toy_tasks(), store, cache)
    summary = run_toy(tmp_path)
    assert summary.stages["render"].computed == 1
    assert (cache.entry("render", render.key) / "depth.npy").is_file()


def test_failing_task_is_recorded_and_the_rest_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("RSD_TOY_FAIL", "toy/s0/f000001")
    summary = run_toy(tmp_path)
    assert summary.stages["pseudo_labels"].failed == 2
    assert summary.stages["evaluation"].blocked == 2
    assert summary.stages["evaluation"].computed == 4
    with ResultsStore(tmp_path) as store:
        failed = store.failed_tasks()
    errors = {label: err for _, label, err in failed}
    assert "RuntimeError: toy failure on toy/s0/f000001" in errors["label toy/s0/f000001 0.1"]
    assert "not run: upstream pseudo_labels task failed" in errors["eval toy/s0/f000001 0.1"]
    # Fixed: the rerun does only the failed tasks and their dependants.
    monkeypatch.delenv("RSD_TOY_FAIL")
    again = run_toy(tmp_path)
    assert again.stages["pseudo_labels"].computed == 2 and again.stages["evaluation"].computed == 2
    assert again.n_failed == 0
    clean = tmp_path / "clean"
    run_toy(clean)
    assert dump(tmp_path) == dump(clean)


def test_fail_fast_stops_at_the_first_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("RSD_TOY_FAIL", "toy/s0/f000000")
    with pytest.raises(TaskFailedError, match="toy failure on toy/s0/f000000"):
        run_toy(tmp_path, frames=3, fail_fast=True)
    with ResultsStore(tmp_path) as store:
        statuses = store.task_status()
    assert len(statuses) < len(toy_tasks(3))  # stopped before the rest


def test_pool_of_two_equals_inline(tmp_path: Path) -> None:
    run_toy(tmp_path / "one", workers=1, frames=4)
    run_toy(tmp_path / "two", workers=2, frames=4)
    assert dump(tmp_path / "one") == dump(tmp_path / "two")


def test_resume_after_kill_equals_uninterrupted(tmp_path: Path) -> None:
    """SIGKILL the runner at a random point, resume: same rows as a run never interrupted."""
    reference = tmp_path / "reference"
    run_toy(reference, frames=6, sleep=0.05)
    killed = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "bench_toy_stages.py"), str(killed), "6", "0.05"], env=env
    )
    store_file = killed / "results.sqlite"
    deadline = time.monotonic() + 30
    n_done = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if store_file.exists():
            try:
                with ResultsStore(killed, readonly=True) as store:
                    n_done = len(store.task_status())
            except (sqlite3.OperationalError, RsdInputError):  # the schema is being created
                n_done = 0
            if n_done >= 2:
                break
        time.sleep(0.02)
    time.sleep(random.uniform(0.0, 0.3))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with ResultsStore(killed) as store:
        partial = len(store.task_status())
    assert 2 <= partial < len(toy_tasks(6)), "the kill should land mid-run"
    summary = run_toy(killed, frames=6, sleep=0.05)
    assert summary.n_failed == 0
    assert dump(killed) == dump(reference)


def test_executor_factory() -> None:
    assert isinstance(create_executor("local", workers=1), InlineExecutor)
    from rsd._validate import RsdInputError

    with pytest.raises(RsdInputError, match="known: local, ray"):
        create_executor("slurm")
    with pytest.raises(RsdInputError, match="only meaningful with --executor ray"):
        create_executor("local", workers=1, address="ray://x:1")


def test_run_tasks_rejects_a_bad_graph(tmp_path: Path) -> None:
    from rsd._validate import RsdInputError

    tasks = toy_tasks(1)
    with ResultsStore(tmp_path) as store, pytest.raises(RsdInputError, match="needs unknown task"):
        run_tasks(
            tasks[1:],
            results_dir=tmp_path,
            store=store,
            cache=StageCache(tmp_path / "c"),
            executor=InlineExecutor(),
            run_id=new_run_id(),
        )


def test_killed_runner_leaves_no_workers(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "bench_toy_stages.py"), str(tmp_path / "r"), "20", "0.2", "2"],
        env=env,
    )
    deadline = time.monotonic() + 60
    workers: list[str] = []
    while time.monotonic() < deadline and len(workers) < 2:
        time.sleep(0.2)
        out = subprocess.run(
            ["pgrep", "-P", str(proc.pid), "-f", "multiprocessing.spawn"],
            capture_output=True,
            text=True,
        )
        workers = out.stdout.split()
    assert len(workers) >= 2, "the pool should have started"
    proc.send_signal(signal.SIGKILL)
    proc.wait()

    def alive(pid: str) -> bool:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return False
        return state != "Z"

    # A worker still starting up (spawn imports take seconds on a loaded machine) exits as soon as
    # its initializer sees the runner gone; none may outlive that.
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(alive(w) for w in workers):
        time.sleep(0.2)
    assert not [w for w in workers if alive(w)]


def test_environment_facts_come_from_a_student_worker_else_a_thread(monkeypatch) -> None:
    """A local worker that trained a student has torch (and Mitsuba) loaded: the run asks it for
    the environment facts instead of importing both in the runner; otherwise a thread does."""
    import rsd.provenance
    from rsd.bench.run_env import facts_later

    monkeypatch.setattr(rsd.provenance, "full_facts", lambda: {"torch device": "here"})

    class Local:
        def __init__(self) -> None:
            self.asked: list[set[str]] = []

        def call_where(self, stages, fn):  # type: ignore[no-untyped-def]
            self.asked.append(set(stages))
            return {"torch device": "worker"}

    class Gone(Local):
        def call_where(self, stages, fn):  # type: ignore[no-untyped-def]
            raise RuntimeError("worker died")

    class Other:  # an executor without workers to ask (inline, Ray)
        pass

    assert facts_later(Local(), set()) is None  # nothing to compute: nothing collected
    local = Local()
    later = facts_later(local, {"render", "student"})
    assert later is not None and later() == {"torch device": "worker"}
    assert local.asked == [{"render", "sensors", "student"}]
    for exe, stages in ((Local(), {"render", "sensors"}), (Other(), {"student"}),
                        (Gone(), {"student"})):  # fmt: skip
        later = facts_later(exe, stages)
        assert later is not None and later() == {"torch device": "here"}
