"""Missing methods, failed frames and tasks, empty stores and absent KITTI: the report says so."""

from __future__ import annotations

import hashlib
import sqlite3
from pathlib import Path

import pytest

from rsd._validate import RsdInputError
from rsd.report import build_report
from tests.factories import make_results_store
from tests.report.report_parsing import html_tables


def _md(out: Path) -> str:
    return (out / "report.md").read_text(encoding="utf-8")


def test_failures_and_missing_methods_are_reported(tmp_path: Path) -> None:
    store = make_results_store(
        tmp_path / "r",
        methods=("baseline", "masked_ransac"),
        failed_frames=(1, 3),
        failed_student=True,
        configured_methods=("baseline", "mse", "masked_ransac"),
        outlier_models=(),
        artifact_frames=0,
    )
    out = build_report(store, tmp_path / "out")
    text = _md(out)
    assert "This run is incomplete: 2 failed task(s)" in text
    assert "failed student(s)" in text and "RuntimeError: loss is NaN" in text
    assert "Methods without pseudo-label metrics in the store" in text and "`mse`" in text
    assert "4 calibration(s) failed, on 2 frame(s)" in text  # 2 frames × 2 fit spaces
    assert (
        "masked_ransac (depth) 4 of 6" in text
    )  # fewer frames behind the rows of the failed frames
    assert "No outlier sweep in this store" in text
    assert "The store records no artifacts" in text
    html = html_tables(out / "report.html")
    failed = html["failed-tasks"]
    assert [r[0].text for r in failed.rows] == ["pseudo_labels", "pseudo_labels"]
    assert all(r[2].text == "RsdError: no valid pixels" for r in failed.rows)
    paper = html["paper-pseudo-label"]
    ours_mse = next(r for r in paper.rows if r[0].text == "ours (synthetic)" and r[1].text == "mse")
    assert {c.text for c in ours_mse[2:]} == {"not run"}
    # The student that failed has no row; the one that trained has.
    students = html["students-table-exact-none-0-0"]
    assert [r[0].text for r in students.rows] == ["baseline"]


def test_empty_store_builds_a_report_that_says_it_is_empty(tmp_path: Path) -> None:
    from rsd.results.writer import ResultsStore

    root = tmp_path / "empty"
    with ResultsStore(root) as store:  # a run that recorded nothing yet
        store.start_run(
            run_id="r1",
            suite="quick",
            suite_hash="h",
            command="rsd bench run quick",
            config={},
            env={},
        )
    text = _md(build_report(root, tmp_path / "out"))
    assert "No pseudo-label metrics for synthetic frames in the store." in text
    assert "No student metrics" in text
    assert "No stage timings recorded." in text
    assert "KITTI was not provided" in text
    assert "not run" in text  # the paper's rows stand alone


def test_store_without_optional_tables_still_builds(tmp_path: Path) -> None:
    store = make_results_store(tmp_path / "r", outlier_models=(), artifact_frames=0, students=())
    conn = sqlite3.connect(store / "results.sqlite")
    for table in ("artifacts", "students", "stage_timings", "tasks", "calibrations"):
        conn.execute(f"DROP TABLE {table}")
    conn.commit()
    conn.close()
    out = build_report(store, tmp_path / "out")
    assert "pseudo-labels-table-exact-none-0-0" in html_tables(out / "report.html")


def test_kitti_absent_says_how_to_provide_it(full_report: Path) -> None:
    text = _md(full_report)
    assert "KITTI was not provided" in text
    assert "--kitti PATH" in text and "RSD_KITTI_ROOT" in text


def test_kitti_frames_get_their_own_section_beside_the_paper(tmp_path: Path) -> None:
    store = make_results_store(
        tmp_path / "r", kitti_frames=3, outlier_models=(), artifact_frames=0, students=()
    )
    out = build_report(store, tmp_path / "out")
    text = _md(out)
    assert "KITTI was not provided" not in text
    assert "## Real KITTI" in text and "### Pseudo-label quality on real KITTI" in text
    html = html_tables(out / "report.html")
    kitti = html["kitti-pseudo-labels-table-exact-none-0-0"]
    synthetic = html["pseudo-labels-table-exact-none-0-0"]
    assert int(kitti.rows[0][2].text) == 3 and int(synthetic.rows[0][2].text) == 6
    conn = sqlite3.connect(store / "results.sqlite")
    mean = conn.execute(
        "SELECT AVG(value) FROM metrics m JOIN frames f USING (frame_id) WHERE f.dataset = 'kitti' AND "
        "subject = 'pseudo_label' AND method = 'baseline' AND gt = 'exact' AND region = 'all' AND metric = 'abs_rel'"
    ).fetchone()[0]
    col = kitti.column("AbsRel ↓")
    assert kitti.rows[0][col].value == pytest.approx(mean)
    sources = {r[0].text for r in html["kitti-paper-pseudo-label"].rows}
    assert sources == {"paper (real KITTI)", "ours (real KITTI)"}


def test_report_reads_the_store_without_changing_it(tmp_path: Path) -> None:
    store = make_results_store(tmp_path / "r", outlier_models=(), artifact_frames=0)
    before = hashlib.sha256((store / "results.sqlite").read_bytes()).hexdigest()
    (store / "results.sqlite").chmod(0o444)
    build_report(store, tmp_path / "out")
    assert hashlib.sha256((store / "results.sqlite").read_bytes()).hexdigest() == before
    assert not (store / "results.sqlite-wal").exists()


def test_missing_store_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(RsdInputError, match=r"results\.sqlite"):
        build_report(tmp_path / "nowhere", tmp_path / "out")
    with pytest.raises(RsdInputError, match="unknown value 'bogus'"):
        build_report(
            make_results_store(tmp_path / "r", outlier_models=(), artifact_frames=0),
            tmp_path / "o",
            metrics=["bogus"],
        )


def test_missing_and_unreadable_artifacts_are_named_in_the_panel(tmp_path: Path) -> None:
    store = make_results_store(
        tmp_path / "r",
        outlier_models=(),
        artifact_frames=1,
        students=(),
        methods=("baseline", "masked_ransac"),
        spaces=("depth",),
    )
    (store / "artifacts" / "f000000" / "lidar_raw.npy").unlink()
    (store / "artifacts" / "f000000" / "teacher_metric.npy").write_bytes(b"not an array")
    out = build_report(store, tmp_path / "out")
    text = _md(out)
    note = next(ln for ln in text.splitlines() if ln.startswith("> **Note.** `urban/s7/f000000`:"))
    assert "lidar_raw: file missing" in note and "teacher_metric: unreadable" in note
    assert (out / "figures" / "panel-0.jpg").is_file()


def test_report_built_inside_a_run_from_the_bench_store(tmp_path: Path) -> None:
    # The runner builds the report as the last stage, before it closes the run: status 'running'
    # and no stage_timings yet. Written with the runner's own store class.
    from rsd.results.writer import ResultsStore

    root = tmp_path / "results"
    with ResultsStore(root) as store:
        store.start_run(
            run_id="r1",
            suite="quick",
            suite_hash="h",
            command="rsd bench run quick",
            config={"calibration": {"methods": ["baseline", "ransac"]}},
            env={"commit": "c0ffee"},
        )
        store.sync_frames(
            [
                {
                    "frame_id": f"urban/s0/f{i:06d}",
                    "dataset": "synthetic",
                    "recipe": "urban",
                    "seed": 0,
                    "frame_index": i,
                    "split": "test",
                    "width": 32,
                    "height": 16,
                    "path": "d",
                }
                for i in range(3)
            ]
        )
        for i in range(3):
            fid = f"urban/s0/f{i:06d}"
            rows = [
                {
                    "frame_id": fid,
                    "subject": "pseudo_label",
                    "method": m,
                    "space": "depth",
                    "fit_region": "-" if m == "baseline" else "uncapped",
                    "outlier_model": "none",
                    "outlier_rate": 0.0,
                    "gt": "exact",
                    "region": "all",
                    "metric": k,
                    "value": v * (1 + i / 10),
                }
                for m, v0 in (("baseline", 0.2), ("ransac", 0.1))
                for k, v in (
                    ("abs_rel", v0),
                    ("d1", 1 - v0),
                    ("d2", 1 - v0 / 2),
                    ("d3", 1 - v0 / 4),
                    ("rmse", 20 * v0),
                    ("rmse_log", v0),
                )
            ]
            store.write_task(
                {
                    "key": f"eval-{i}",
                    "stage": "evaluation",
                    "label": fid,
                    "status": "done",
                    "error": None,
                    "wall_s": 0.5,
                    "worker": "w",
                    "run_id": "r1",
                    "finished_at": "2026-12-13T00:00:00Z",
                },
                {"metrics": rows},
            )
    out = build_report(root, tmp_path / "out")
    text = _md(out)
    assert "is still open (status 'running')" in text
    assert "This run is incomplete" not in text
    html = html_tables(out / "report.html")
    times = html["task-times"]
    assert [(r[1].text, r[2].text, r[3].value) for r in times.rows] == [("evaluation", "3", 1.5)]
    table = html["pseudo-labels-table-exact-none-0-0"]
    col = table.column("AbsRel ↓")
    assert table.rows[1][col].value == pytest.approx(0.1 * (1 + 1.1 + 1.2) / 3)
