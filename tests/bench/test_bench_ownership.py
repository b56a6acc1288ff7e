"""No silent deletion: a results directory belongs to one suite configuration; plain suite names;
a refused run creates nothing; an unrelated SQLite file is not taken for a store."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from rsd._validate import RsdInputError
from rsd.bench.runner import ResultsOwnedError, check_owner, run_suite
from rsd.bench.suite import Suite, suite_from_dict
from rsd.cli import main
from rsd.results.writer import ResultsStore

TINY = Path(__file__).parent / "suites" / "tiny.toml"


def _store_with(root: Path, *, suite: str, keys: dict[str, str]) -> ResultsStore:
    store = ResultsStore(root)
    store.start_run(
        run_id="r0", suite=suite, suite_hash="0123abcd", command="rsd bench run", config={}, env={}
    )
    for key, stage in keys.items():
        store.write_task(
            {
                "key": key,
                "stage": stage,
                "label": key,
                "status": "done",
                "run_id": "r0",
                "finished_at": "2026-01-01T00:00:00+00:00",
            }
        )
    return store


def test_another_suite_is_refused_unless_replace(tmp_path: Path, tiny_suite: Suite) -> None:
    with _store_with(
        tmp_path / "r", suite="standard", keys={"a": "evaluation", "b": "evaluation"}
    ) as store:
        with pytest.raises(
            ResultsOwnedError, match=r"holds suite 'standard', not 'tiny'.*delete 2 task.*--replace"
        ):
            check_owner(store, tiny_suite, ["c"], replace=False)
        assert len(store.task_status()) == 2  # nothing changed
        check_owner(store, tiny_suite, ["c"], replace=True)


def test_changed_configuration_is_refused_but_a_new_report_folder_is_not(
    tmp_path: Path, tiny_suite: Suite
) -> None:
    keys = {"a": "evaluation", "rep": "report"}
    with _store_with(tmp_path / "r", suite="tiny", keys=keys) as store:
        check_owner(store, tiny_suite, ["a"], replace=False)  # only an old report task: fine
        check_owner(store, tiny_suite, ["a", "rep", "more"], replace=False)  # only additions: fine
        with pytest.raises(
            ResultsOwnedError,
            match=r"1 task\(s\) of an earlier configuration of suite 'tiny'.*1 evaluation",
        ):
            check_owner(store, tiny_suite, ["other"], replace=False)


def test_suite_names_are_plain_names(tiny_suite: Suite) -> None:
    data = tiny_suite.to_dict()
    for bad in ("..", ".", ".hidden", "a/b", "a b", "", "x" * 200):
        data["suite"]["name"] = bad
        with pytest.raises(RsdInputError, match="expected a plain name"):
            suite_from_dict(data)
    for good in ("quick", "outlier-sweep", "tiny_kitti", "v1.2"):
        data["suite"]["name"] = good
        assert suite_from_dict(data).name == good


def test_bad_workers_create_no_store_and_no_lock(
    tmp_path: Path, tiny_suite: Suite, capsys: pytest.CaptureFixture[str]
) -> None:
    results = tmp_path / "results"
    with pytest.raises(RsdInputError, match="workers"):
        run_suite(tiny_suite, results, workers=-2)
    assert not results.exists()
    assert main(["bench", "run", str(TINY), "--workers", "-2", "--results", str(results)]) == 2
    assert "rsd bench: error: --workers" in capsys.readouterr().err
    assert not results.exists()


def _unrelated_sqlite(tmp_path: Path) -> Path:
    """A folder holding a results.sqlite that is some other program's database."""
    root = tmp_path / "r"
    root.mkdir()
    conn = sqlite3.connect(root / "results.sqlite")
    conn.execute("CREATE TABLE photos (id INTEGER)")
    conn.commit()
    conn.close()
    return root


def test_unrelated_sqlite_file_is_not_taken_for_a_store(tmp_path: Path) -> None:
    root = _unrelated_sqlite(tmp_path)
    with pytest.raises(RsdInputError, match="not an rsd results store"):
        ResultsStore(root)
    (root / "results.sqlite").write_bytes(b"this is not a database at all, just text" * 10)
    with pytest.raises(RsdInputError, match="not an rsd results store"):
        ResultsStore(root)


def test_suite_limits_are_checked_before_planning(
    tiny_suite: Suite, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from rsd._validate import RsdLimitError
    from rsd.bench.runner import check_suite_limits

    data = tiny_suite.to_dict()
    data["drives"][0]["frames"] = 1_000_000_000
    huge = suite_from_dict(data)
    with pytest.raises(RsdLimitError, match=r"frames x seeds.*RSD_MAX_FRAMES"):
        run_suite(huge, tmp_path / "results")  # refused in milliseconds, not after GBs of planning
    assert not (tmp_path / "results").exists()
    data = tiny_suite.to_dict()
    data["student"]["params"] = {
        "epochs": 1_000_000_000
    }  # an int: a float epoch count is a type error at load
    with pytest.raises(RsdLimitError, match=r"student\.params\.epochs.*RSD_MAX_EPOCHS"):
        check_suite_limits(suite_from_dict(data))
    monkeypatch.setenv("RSD_MAX_EPOCHS", "2000000000")  # raised deliberately
    check_suite_limits(suite_from_dict(data))
    check_suite_limits(tiny_suite)


def test_a_task_failing_on_a_full_disk_is_recorded_as_disk_full() -> None:
    import errno

    import numpy as np

    from rsd.bench.tasks import _error_summary

    def numpy_full() -> None:  # what np.save says on a full disk: no errno, only byte counts
        raise OSError("53248 requested and 37856 written")

    for raise_it in (
        numpy_full,
        lambda: (_ for _ in ()).throw(OSError(errno.ENOSPC, "No space left on device")),
    ):
        try:
            raise_it()
        except OSError as exc:
            assert _error_summary(exc).startswith(
                "disk full (no space left on the device): OSError"
            )
    try:
        np.zeros(3) @ np.zeros(4)
    except ValueError as exc:
        assert _error_summary(exc).startswith("ValueError: ")


def test_status_of_a_folder_with_an_unrelated_sqlite_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _unrelated_sqlite(tmp_path)
    with pytest.raises(RsdInputError, match="not an rsd results store"):
        ResultsStore(root, readonly=True)
    assert main(["bench", "status", str(root)]) == 2
    err = capsys.readouterr().err
    assert (
        "rsd bench: error:" in err and "not an rsd results store" in err and "Traceback" not in err
    )
