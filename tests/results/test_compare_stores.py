"""bench/compare_stores.py: the "same results" check between two results stores."""

from __future__ import annotations

import importlib.util
import sqlite3
from pathlib import Path
from types import ModuleType

from tests.factories import make_results_store

KEY = (
    "frame_id, subject, method, space, fit_region, outlier_model, outlier_rate, gt, region, metric"
)
SCRIPT = Path(__file__).resolve().parents[2] / "bench" / "compare_stores.py"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("compare_stores", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_two_stores_of_the_same_rows_compare_same_despite_run_ids_and_times(tmp_path: Path) -> None:
    compare = _script()
    a = make_results_store(tmp_path / "a", n_frames=2)
    b = make_results_store(tmp_path / "b", n_frames=2)
    con = sqlite3.connect(b / "results.sqlite")
    con.execute(
        "UPDATE calibrations SET calib_ms = calib_ms + 7, task_key = 'other'"
    )  # volatile columns
    con.execute("ALTER TABLE students ADD COLUMN extra TEXT")
    con.commit()
    con.close()
    assert compare.main([str(a), str(b)]) == 0
    report = compare.compare(
        a / "results.sqlite", b / "results.sqlite", tables=["calibrations", "students"]
    )
    assert report["calibrations"]["compared"] > 0 and not report["calibrations"]["differ"]
    assert report["students"]["columns_only_new"] == ["extra"]


def test_a_changed_metric_value_is_a_difference(tmp_path: Path) -> None:
    compare = _script()
    a = make_results_store(tmp_path / "a", n_frames=2)
    b = make_results_store(tmp_path / "b", n_frames=2)
    con = sqlite3.connect(b / "results.sqlite")
    con.execute(
        "UPDATE metrics SET value = value * 1.000001 WHERE ("
        + KEY
        + ") IN (SELECT "
        + KEY
        + " FROM metrics WHERE value IS NOT NULL LIMIT 1)"
    )
    con.commit()
    con.close()
    assert compare.main([str(a), str(b)]) == 1
    report = compare.compare(a / "results.sqlite", b / "results.sqlite", tables=["metrics"])
    assert report["metrics"]["differ"] == 1
    assert compare.main([str(a), str(b), "--rtol", "1e-5"]) == 0  # within a stated tolerance
