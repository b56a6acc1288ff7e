"""The results contract (rsd.results): names, schema version, the reader's dataset column and tables."""

from __future__ import annotations

import importlib
import sqlite3
from pathlib import Path
from typing import Any

import pytest

from rsd._validate import RsdInputError
from rsd.results import names
from rsd.results.reader import open_results
from rsd.results.writer import SCHEMA_PATH, ResultsStore
from tests.factories import make_results_store


def test_ids_have_one_format() -> None:
    assert names.frame_id("urban", 3, 12) == "urban/s3/f000012"
    assert names.student_id("masked_ransac", "depth", "tiny") == "masked_ransac/depth/tiny"
    assert names.student_id("baseline", "-", "quick", dataset="kitti") == "kitti:baseline/-/quick"
    with pytest.raises(
        RsdInputError,
        match=r"dataset: unknown value 'vkitti' \(did you mean 'kitti'\?\); known: synthetic, kitti",
    ):
        names.student_id("baseline", "-", "quick", dataset="vkitti")


def test_the_stage_order_is_the_benchs() -> None:
    from rsd.bench.tasks import STAGES

    assert STAGES is names.STAGES and STAGES[0] == "render" and STAGES[-1] == "report"


def test_the_schema_ships_with_the_package_and_declares_the_dataset_of_students() -> None:
    assert SCHEMA_PATH.parent == Path(names.__file__).parent
    con = sqlite3.connect(":memory:")
    con.executescript(SCHEMA_PATH.read_text(encoding="utf-8"))
    columns = {r[1]: r for r in con.execute("PRAGMA table_info(students)")}
    assert columns["dataset"][3] == 1  # NOT NULL: every student says which frames it belongs to


def _with_version(results: Path, version: str) -> Path:
    con = sqlite3.connect(results / names.STORE_NAME)
    con.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (version,))
    con.commit()
    con.close()
    return results


def test_a_store_of_the_previous_schema_version_is_refused_by_writer_and_reader(
    tmp_path: Path,
) -> None:
    old = _with_version(make_results_store(tmp_path / "old"), str(int(names.SCHEMA_VERSION) - 1))
    with pytest.raises(RsdInputError, match="use a new --out directory"):
        ResultsStore(old)
    with pytest.raises(RsdInputError, match=f"this rsd reads version {names.SCHEMA_VERSION}"):
        open_results(old)


def test_students_are_told_apart_by_their_dataset_column_not_their_id(tmp_path: Path) -> None:
    results = make_results_store(tmp_path / "r", students=("baseline", "masked_ransac"))
    con = sqlite3.connect(results / names.STORE_NAME)
    # A KITTI student whose id carries no prefix, and a synthetic one whose id looks like KITTI's.
    con.execute("UPDATE students SET dataset = 'kitti' WHERE label_source = 'baseline'")
    con.execute(
        "UPDATE students SET student_id = 'kitti:lookalike' WHERE label_source = 'masked_ransac'"
    )
    con.commit()
    con.close()
    with open_results(results) as res:
        assert [s.label_source for s in res.students(dataset="kitti")] == ["baseline"]
        assert [s.student_id for s in res.students(dataset="synthetic")] == ["kitti:lookalike"]
        assert len(res.students()) == 2


def test_to_arrow_holds_the_tables_rows(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    with open_results(make_results_store(tmp_path / "r", n_frames=2)) as res:
        cols, rows = res.table("calibrations")
        table = res.to_arrow("calibrations")
        assert table.column_names == cols and table.num_rows == len(rows) > 0
        assert table.to_pylist()[0] == dict(zip(cols, rows[0]))
        with pytest.raises(
            RsdInputError,
            match=r"table: unknown value 'calibration' \(did you mean 'calibrations'\?\); known: artifacts",
        ):
            res.to_arrow("calibration")


def test_to_pandas_holds_the_tables_rows(tmp_path: Path) -> None:
    pytest.importorskip("pandas")
    with open_results(make_results_store(tmp_path / "r", n_frames=2)) as res:
        cols, rows = res.table("metrics")
        frame = res.to_pandas("metrics")
        assert list(frame.columns) == cols and len(frame) == len(rows) > 0


@pytest.mark.parametrize(("method", "module"), [("to_pandas", "pandas"), ("to_arrow", "pyarrow")])
def test_without_the_optional_library_the_error_says_what_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, method: str, module: str
) -> None:
    real = importlib.import_module

    def missing(name: str, *args: Any) -> Any:
        if name == module:
            raise ImportError(f"No module named {name!r}")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", missing)
    with open_results(make_results_store(tmp_path / "r", n_frames=2)) as res:
        with pytest.raises(
            RsdInputError,
            match=f"needs {module}, which is not installed here; 'pip install {module}'",
        ):
            getattr(res, method)("metrics")
