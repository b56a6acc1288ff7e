"""The local executor keeps a drive's tasks on the worker that holds the drive, and starts a
multi-threaded task only while the running ones' threads fit the cores (rsd.bench.dispatch)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bench_toy_stages import MOD

from rsd.bench.dispatch import fits_beside, pick_task, task_affinity, task_threads
from rsd.bench.executors import LocalExecutor
from rsd.bench.tasks import Task, TaskResult, TaskSpec, task_key


def _spec(name: str, drive: str | None, *, resumable: bool = False, sleep: float = 0.0,
          cache: str = "/nowhere") -> TaskSpec:  # fmt: skip
    params = {"frame": name, "rate": 0.0, "sleep": sleep}
    inputs = {"render": f"render-{drive}"} if drive is not None else {}
    task = Task(task_key("pseudo_labels", "1", params, inputs), "pseudo_labels", name,
                f"{MOD}:toy_label", params, inputs, resumable=resumable)  # fmt: skip
    dirs = {"render": drive} if drive is not None else {}
    return TaskSpec(task=task, cache_root=cache, results_dir=cache, input_dirs=dirs)


def _busy(
    name: str, threads: int, sleep: float, cache: str, *, at_once: int | None = None
) -> TaskSpec:
    """A toy task that declares ``threads`` (as a student does) and sleeps ``sleep`` seconds."""
    params = {"name": name, "threads": threads, "sleep": sleep}
    task = Task(task_key("student", "1", params, {}), "student", name, f"{MOD}:toy_busy", params,
                {}, resumable=True, at_once=at_once)  # fmt: skip
    return TaskSpec(task=task, cache_root=cache, results_dir=cache, input_dirs={})


def _drain(executor: LocalExecutor) -> list[TaskResult]:
    """Every result of what was submitted; the executor closed; each task done."""
    results: list[TaskResult] = []
    try:
        while executor.pending():
            results += executor.results()
    finally:
        executor.close()
    assert all(r.status == "done" for r in results), [r.error for r in results]
    return results


def _start_workers(executor: LocalExecutor, folder: str, cache: Path) -> None:
    """One task per worker, waited for: both workers are up, so that neither runs ahead of the
    other by its start-up time (a second or more on a busy machine)."""
    for i in range(executor.workers):
        executor.submit(_spec(f"warm{i}", folder, cache=str(cache)))
    while executor.pending():
        assert all(r.status == "done" for r in executor.results())


def test_task_affinity_is_the_render_input_folder() -> None:
    assert task_affinity(_spec("a", "/cache/render/k1")) == "/cache/render/k1"
    assert task_affinity(_spec("s", None)) is None


def test_pick_task_prefers_the_workers_drive_then_a_drive_nobody_holds() -> None:
    backlog = [_spec("a1", "A"), _spec("b1", "B"), _spec("c1", "C"), _spec("b2", "B")]
    assert pick_task(backlog, "B", {"A"}) == 1  # its own drive, though A's task is first
    assert pick_task(backlog, None, {"A"}) == 1  # a fresh worker: the first drive nobody holds
    assert pick_task(backlog, "D", {"A", "B"}) == 2
    assert pick_task(backlog, None, {"A", "B", "C"}) == 0  # every drive held: the first task
    assert pick_task([_spec("x", None), *backlog], None, {"A"}) == 0  # no drive: anyone's
    long_first = [_spec("student", None, resumable=True), *backlog]
    assert pick_task(long_first, "B", {"A"}) == 0  # a long resumable task starts first


def test_a_multithreaded_task_starts_only_while_the_running_ones_fit_the_cores() -> None:
    student, other = _busy("s1", 4, 0, "/c"), _busy("s2", 4, 0, "/c")
    single = _spec("a1", "A")
    assert task_threads(student) == 4 and task_threads(single) == 1
    assert fits_beside(student, [], 2)  # alone it may use more threads than cores
    assert not fits_beside(other, [student], 2)  # 8 threads on 2 cores: it waits
    assert fits_beside(other, [student], 8)
    assert fits_beside(single, [student], 2)  # single-threaded work is never held back
    assert fits_beside(student, [single, _spec("b1", "B")], 2)
    # a free worker skips the student that does not fit and takes the next task, or none
    assert pick_task([other, single], None, set(), [student], 2) == 1
    assert pick_task([other], None, set(), [student], 2) is None
    assert pick_task([other, single], None, set(), [student], 8) == 0


def test_a_task_whose_stage_has_a_limit_waits_while_that_many_of_its_stage_run() -> None:
    first, second = _busy("s1", 1, 0, "/c", at_once=1), _busy("s2", 1, 0, "/c", at_once=1)
    single = _spec("a1", "A")
    assert fits_beside(second, [single], 2)  # other stages do not count
    assert not fits_beside(second, [first, single], 2)  # one student already trains
    assert fits_beside(single, [first], 2)  # a stage without a limit is not held back
    two = _busy("s3", 1, 0, "/c", at_once=2)
    assert fits_beside(two, [first], 8) and not fits_beside(two, [first, second], 8)
    assert pick_task([second, single], None, set(), [first], 2) == 1
    assert pick_task([second], None, set(), [first], 2) is None
    # the limit is not part of what the task computes: the key is the same without it
    assert first.task.key == _busy("s1", 1, 0, "/c").task.key


@pytest.mark.parametrize(
    ("threads", "at_once", "overlap"), [(4, None, False), (1, None, True), (1, 1, False)]
)
def test_local_executor_runs_students_one_at_a_time_when_their_threads_exceed_the_cores(
    tmp_path: Path, threads: int, at_once: int | None, overlap: bool
) -> None:
    """Two 4-thread students on 2 cores train one after the other, and the second worker runs
    the single-threaded task meanwhile; 1-thread students run side by side, unless their stage
    allows one at a time (``[student] at_once = 1``)."""
    cache = str(tmp_path / "cache")
    executor = LocalExecutor(2)
    executor.cpus = 2
    for name in ("s1", "s2"):
        executor.submit(_busy(name, threads, 0.8, cache, at_once=at_once))
    executor.submit(_busy("single", 1, 0.2, cache))
    span = {r.rows["spans"][0]["name"]: r.rows["spans"][0] for r in _drain(executor)}
    s1, s2 = sorted((span["s1"], span["s2"]), key=lambda sp: sp["start"])
    assert (s2["start"] < s1["end"]) is overlap
    if not overlap:
        assert span["single"]["end"] <= s1["end"]  # it did not wait for the first student


def test_local_executor_runs_each_drives_tasks_on_one_worker(tmp_path: Path) -> None:
    drives = {}
    for name in ("A", "B", "W"):
        folder = tmp_path / "render" / name
        folder.mkdir(parents=True)
        np.save(folder / "depth.npy", np.ones((4, 4), np.float32))
        drives[name] = str(folder)
    executor = LocalExecutor(2)
    _start_workers(executor, drives["W"], tmp_path / "warm")
    for name in ("A", "B"):  # in graph order, a drive's frames together
        for i in range(4):
            executor.submit(
                _spec(f"{name}{i}", drives[name], sleep=0.2, cache=str(tmp_path / "cache"))
            )
    results = _drain(executor)
    workers: dict[str, list[str]] = {"A": [], "B": []}  # the warm-up's results are not here
    for r in results:  # in the order they finished
        workers[r.rows["calibrations"][0]["frame_id"][0]].append(r.worker)
    # A shared queue would give A's frames to both workers in turn (A0, A1 on different ones);
    # here each drive has a home worker, and only a worker with nothing left of its own drive
    # takes the other's last task rather than wait.
    home = {name: max(set(w), key=w.count) for name, w in workers.items()}
    assert home["A"] != home["B"]
    assert all(w.count(home[name]) >= 3 for name, w in workers.items()), workers


def test_after_a_failure_cancel_waiting_starts_nothing_more(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--fail-fast: the scheduler cancels the waiting tasks when it sees a failure; the task that
    was running finishes, none of those handed over but not started runs."""
    monkeypatch.setenv("RSD_TOY_FAIL", "bad")  # before the workers start: they inherit it
    folder = tmp_path / "render"
    folder.mkdir()
    np.save(folder / "depth.npy", np.ones((4, 4), np.float32))
    cache = str(tmp_path / "cache")
    executor = LocalExecutor(2)
    try:
        _start_workers(executor, str(folder), tmp_path / "warm")
        executor.submit(_spec("bad", str(folder), cache=cache))
        for i in range(6):
            executor.submit(_spec(f"slow{i}", str(folder), sleep=0.3, cache=cache))
        results = executor.results()
        while not any(r.status == "failed" for r in results):
            results += executor.results()
        executor.cancel_waiting()
        while executor.pending():
            results += executor.results()
    finally:
        executor.close()
    assert sorted(r.status for r in results) == ["done", "failed"]  # the failure and slow0


def test_close_leaves_no_worker_to_be_reaped_later(tmp_path: Path) -> None:
    """A task's CPU time counts the child processes reaped while it runs: the runner's report
    would be charged the workers' CPU if they were still exiting when it starts."""
    import multiprocessing

    folder = tmp_path / "render"
    folder.mkdir()
    np.save(folder / "depth.npy", np.ones((4, 4), np.float32))
    executor = LocalExecutor(2)
    for name in ("a", "b"):
        executor.submit(_spec(name, str(folder), cache=str(tmp_path / "cache")))
    done = []
    while executor.pending():
        done += executor.results()
    assert [r.status for r in done] == ["done", "done"]
    assert len(multiprocessing.active_children()) >= 2
    executor.close()
    assert multiprocessing.active_children() == []


def test_a_worker_runs_the_exit_handlers_of_its_tasks_but_not_the_teardown(
    tmp_path: Path,
) -> None:
    """Workers leave without the interpreter's teardown (0.5-0.8 s with torch and Mitsuba
    loaded, waited for before the report); exit handlers that tasks register still run."""
    params = {"folder": str(tmp_path)}
    task = Task(task_key("student", "1", params, {}), "student", "marks", f"{MOD}:toy_exit_marks",
                params, {})  # fmt: skip
    executor = LocalExecutor(1)
    executor.submit(TaskSpec(task=task, cache_root=str(tmp_path / "cache"),
                             results_dir=str(tmp_path), input_dirs={}))  # fmt: skip
    _drain(executor)
    assert (tmp_path / "at_exit").read_text() == "exit handler"
    assert not (tmp_path / "at_teardown").exists()


def test_call_where_runs_in_the_worker_that_ran_the_stage(tmp_path: Path) -> None:
    import os

    executor = LocalExecutor(2)
    try:
        assert executor.call_where({"student"}, os.getpid) is None  # no worker ran one yet
        executor.submit(_busy("s", 1, 0.0, str(tmp_path)))
        (result,) = executor.results()
        assert result.status == "done"
        pid = executor.call_where({"student", "render"}, os.getpid)
        assert pid is not None and result.worker.endswith(f":{pid}") and pid != os.getpid()
        assert executor.call_where({"render"}, os.getpid) is None
    finally:
        executor.close()
