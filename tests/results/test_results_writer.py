"""The results store: schema, atomic idempotent task writes, pruning, the run lock, export."""

from __future__ import annotations

import csv
import importlib.util
import os
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rsd._validate import RsdInputError
from rsd.results.lock import RunLock, RunLockedError
from rsd.results.writer import SCHEMA_VERSION, ResultsStore


def _task(key: str, status: str = "done", stage: str = "pseudo_labels") -> dict[str, object]:
    return {
        "key": key,
        "stage": stage,
        "label": f"task {key}",
        "status": status,
        "error": None,
        "wall_s": 0.1,
        "worker": "w",
        "run_id": "r1",
        "finished_at": "2026-01-01T00:00:00+00:00",
    }


def _calib(frame: str, rate: float, scale: float) -> dict[str, object]:
    return {
        "frame_id": frame,
        "method": "mse",
        "space": "depth",
        "fit_region": "all",
        "outlier_model": "uniform",
        "outlier_rate": rate,
        "status": "ok",
        "scale": scale,
        "shift": 0.0,
    }


def test_schema_matches_contract_and_is_versioned(tmp_path: Path) -> None:
    with ResultsStore(tmp_path) as store:
        tables = set(store.tables())
        assert {
            "meta",
            "runs",
            "tasks",
            "frames",
            "calibrations",
            "metrics",
            "students",
            "stage_timings",
            "artifacts",
        } <= tables
        assert store.meta()["schema_version"] == SCHEMA_VERSION
        mode = store.query("PRAGMA journal_mode")[0][0]
        assert mode == "wal"
        # The columns the report builder reads (rsd/results/schema.sql) are all there.
        assert store.columns("metrics")[:11] == [
            "frame_id",
            "subject",
            "method",
            "space",
            "fit_region",
            "outlier_model",
            "outlier_rate",
            "gt",
            "region",
            "metric",
            "value",
        ]
    # Reopening is harmless (CREATE IF NOT EXISTS) and keeps the version.
    with ResultsStore(tmp_path) as store:
        assert store.meta()["schema_version"] == SCHEMA_VERSION


def test_other_schema_version_is_refused(tmp_path: Path) -> None:
    ResultsStore(tmp_path).close()
    con = sqlite3.connect(tmp_path / "results.sqlite")
    con.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    con.commit()
    con.close()
    with pytest.raises(RsdInputError, match="schema version 99"):
        ResultsStore(tmp_path)


def test_write_task_is_idempotent_and_replaces_earlier_rows(tmp_path: Path) -> None:
    with ResultsStore(tmp_path) as store:
        rows = {"calibrations": [_calib("f0", 0.1, 2.0), _calib("f0", 0.2, 3.0)]}
        store.write_task(_task("k1"), rows)
        store.write_task(_task("k1"), rows)  # a resumed run writing the same task again
        assert len(store.dump("calibrations")) == 2
        assert len(store.dump("tasks")) == 1
        # A second attempt with fewer rows leaves none of the first attempt's extra rows.
        store.write_task(_task("k1"), {"calibrations": [_calib("f0", 0.1, 2.5)]})
        assert [r[7] for r in store.dump("calibrations")] == [2.5]  # scale


def test_a_failed_then_blocked_then_done_task_leaves_exactly_its_last_rows(tmp_path: Path) -> None:
    """Old rows go only with a done attempt (the only kind that writes rows): a failure after a
    done attempt drops them, a retry after a failure adds to nothing."""
    with ResultsStore(tmp_path) as store:
        store.write_task(_task("k1"), {"calibrations": [_calib("f0", 0.1, 2.0)]})
        store.write_task(_task("k1", status="failed"))
        assert store.dump("calibrations") == []
        store.write_blocked([_task("k1", status="failed")])
        store.write_task(_task("k1"), {"calibrations": [_calib("f0", 0.2, 3.0)]})
        store.write_task(_task("k2"), {"calibrations": [_calib("f1", 0.2, 4.0)]})
        assert sorted(r[7] for r in store.dump("calibrations")) == [3.0, 4.0]  # scale
        store.write_blocked([_task("k2", status="failed")])  # its upstream failed on a rerun
        assert [r[7] for r in store.dump("calibrations")] == [3.0]


def test_metrics_carry_no_task_index_and_an_old_store_loses_it(tmp_path: Path) -> None:
    """An index on metrics(task_key) of a WITHOUT ROWID table copies the whole primary key: half
    the store. New stores do not have it; opening an older store drops it."""

    def indexes() -> set[str]:
        with sqlite3.connect(tmp_path / "results.sqlite") as con:
            return {
                r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'index'")
            }

    ResultsStore(tmp_path).close()
    assert "metrics_task" not in indexes() and "calibrations_task" in indexes()
    with sqlite3.connect(tmp_path / "results.sqlite") as con:
        con.execute("CREATE INDEX metrics_task ON metrics (task_key)")
    assert "metrics_task" in indexes()
    ResultsStore(tmp_path).close()
    assert "metrics_task" not in indexes()


def test_write_task_is_atomic(tmp_path: Path) -> None:
    with ResultsStore(tmp_path) as store:
        bad = {"calibrations": [_calib("f0", 0.1, 2.0), {"frame_id": "f1", "nonsense": 1}]}
        with pytest.raises(RsdInputError, match="unknown columns"):
            store.write_task(_task("k1"), bad)
        assert store.dump("calibrations") == [] and store.dump("tasks") == []
        with pytest.raises(RsdInputError, match="result table"):
            store.write_task(_task("k2"), {"runs": [{}]})


def test_prune_drops_tasks_and_rows_of_other_configs(tmp_path: Path) -> None:
    with ResultsStore(tmp_path) as store:
        store.write_task(_task("keep"), {"calibrations": [_calib("f0", 0.1, 1.0)]})
        store.write_task(_task("old"), {"calibrations": [_calib("f0", 0.3, 1.0)]})
        assert store.prune(["keep"]) == 1
        assert [r[5] for r in store.dump("calibrations")] == [0.1]  # outlier_rate
        assert set(store.task_status()) == {"keep"}


def test_run_lock_refuses_a_second_holder_with_its_pid(tmp_path: Path) -> None:
    code = textwrap.dedent(f"""
        import sys, time
        from rsd.results.lock import RunLock
        with RunLock({str(tmp_path)!r}):
            print("locked", flush=True)
            time.sleep(30)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
        with pytest.raises(RunLockedError, match=rf"in use by another runner \(pid {proc.pid} "):
            RunLock(tmp_path).acquire()
    finally:
        proc.kill()  # SIGKILL: the kernel releases the lock with the process
        proc.wait()
    with RunLock(tmp_path):  # free again, no stale lock
        pass


def test_run_lock_wait_blocks_until_the_holder_is_gone(tmp_path: Path) -> None:
    code = textwrap.dedent(f"""
        import time
        from rsd.results.lock import RunLock
        with RunLock({str(tmp_path)!r}):
            print("locked", flush=True)
            time.sleep(1.0)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
        assert RunLock(tmp_path).held_by_other() is not None
        start = time.monotonic()
        with RunLock(tmp_path, wait=True):
            assert time.monotonic() - start > 0.5  # waited for the holder's second of work
            assert RunLock(tmp_path).holder().startswith(f"pid {os.getpid()} ")
    finally:
        proc.kill()
        proc.wait()
    assert RunLock(tmp_path).held_by_other() is None


def test_export_csv_round_trips(tmp_path: Path) -> None:
    with ResultsStore(tmp_path / "r") as store:
        store.write_task(_task("k1"), {"calibrations": [_calib("f0", 0.1, 2.0)]})
        files = store.export(tmp_path / "out", format="csv", tables=["calibrations", "tasks"])
    assert sorted(p.name for p in files) == ["calibrations.csv", "tasks.csv"]
    with (tmp_path / "out" / "calibrations.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["frame_id"] == "f0" and float(rows[0]["scale"]) == 2.0
    assert rows[0]["task_key"] == "k1"


def test_export_parquet_needs_pyarrow(tmp_path: Path) -> None:
    with ResultsStore(tmp_path / "r") as store:
        if importlib.util.find_spec("pyarrow") is None:
            with pytest.raises(RsdInputError, match="pip install pyarrow"):
                store.export(tmp_path / "out", format="parquet")
            assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
        else:
            store.write_task(_task("k1"), {"calibrations": [_calib("f0", 0.1, 2.0)]})
            files = store.export(tmp_path / "out", format="parquet", tables=["calibrations"])
            assert [p.name for p in files] == ["calibrations.parquet"]
            import pyarrow.parquet as pq

            row = pq.read_table(files[0]).to_pylist()[0]
            assert row["frame_id"] == "f0" and row["scale"] == 2.0 and row["task_key"] == "k1"
        with pytest.raises(RsdInputError, match="known: csv, parquet"):
            store.export(tmp_path / "out", format="xlsx")


def test_finish_run_merges_the_facts_collected_while_the_run_went_on(tmp_path: Path) -> None:
    with ResultsStore(tmp_path) as store:
        store.start_run(
            run_id="r1", suite="s", suite_hash="h", command="c", config={},
            env={"python": "3.11", "torch device": "pending"},
        )  # fmt: skip
        store.finish_run("r1", status="done", stage_walls={}, env={"torch device": "cpu"})
        run = store.last_run()
    assert run is not None and run["status"] == "done"
    assert run["env"] == {"python": "3.11", "torch device": "cpu"}
