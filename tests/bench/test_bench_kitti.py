"""A suite's [kitti] part on a KITTI-layout fixture written here (no real KITTI on this machine).

The fixture holds the first three frames of the Eigen benchmark split at 64×24 (S_rect_02 sets the
size): calibration files, images, annotated depth PNGs, and the user's precomputed teacher outputs
as .npy (metric = 1.1 × depth with noise; relative = an affine map of inverse depth). The third
frame has no relative prediction: it is reported and skipped.
"""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.bench.plan import build_plan
from rsd.bench.runner import run_suite, suite_status
from rsd.bench.suite import Suite, load_suite, suite_from_dict
from rsd.datasets.kitti import KittiFrame, read_split
from rsd.io import read_depth, read_rgb
from rsd.metrics import compute
from rsd.report import build_report
from rsd.results.writer import ResultsStore
from tests.factories import KITTI_FIXTURE_SIZE, write_kitti_root
from tests.report.report_parsing import html_tables

W, H = KITTI_FIXTURE_SIZE

SUITE = Path(__file__).parent / "suites" / "tiny_kitti.toml"


@pytest.fixture
def kitti_root(tmp_path: Path) -> tuple[Path, list[KittiFrame]]:
    frames = read_split("eigen_benchmark")[:3]
    root = tmp_path / "kitti"
    write_kitti_root(root, frames, skip_relative=frozenset({2}))
    return root, frames


def test_kitti_table_is_validated_and_round_trips() -> None:
    suite = load_suite(SUITE)
    assert suite.kitti is not None and suite.kitti.gt_name == "lidar_annotated"
    assert suite_from_dict(suite.to_dict()).kitti == suite.kitti
    data = suite.to_dict()
    data["kitti"]["colour"] = 1
    with pytest.raises(RsdInputError, match=r"'kitti\.colour': unknown key"):
        suite_from_dict(data)
    data = suite.to_dict()
    data["kitti"]["gt"] = "stereo"
    with pytest.raises(RsdInputError, match=r"kitti\.gt"):
        suite_from_dict(data)
    data = suite.to_dict()
    del data["kitti"]["metric_predictions"]
    with pytest.raises(RsdInputError, match=r"'kitti\.metric_predictions': required"):
        suite_from_dict(data)


def test_without_a_root_nothing_changes(tiny_suite: Suite) -> None:
    suite = load_suite(SUITE)
    data = suite.to_dict()
    del data["kitti"]
    plain = suite_from_dict(data)
    assert plain.content_hash != suite.content_hash
    without_root = build_plan(suite)
    assert without_root.count() == build_plan(plain).count() and without_root.kitti is None
    assert any("no KITTI root" in n for n in without_root.notes)
    with pytest.raises(RsdInputError, match=r"no \[kitti\] table"):
        build_plan(tiny_suite, kitti_root=Path("/"))


def test_missing_prediction_folder_is_an_error_before_running(tmp_path: Path) -> None:
    write_kitti_root(tmp_path, read_split("eigen_benchmark")[:1])
    shutil.rmtree(tmp_path / "predictions" / "relative")
    with pytest.raises(RsdInputError, match="relative_predictions"):
        build_plan(load_suite(SUITE), kitti_root=tmp_path)


def test_kitti_part_runs_calibrates_evaluates_and_reports(
    tmp_path: Path, tiny_cache: Path, kitti_root: tuple[Path, list[KittiFrame]]
) -> None:
    root, frames = kitti_root
    suite = load_suite(SUITE)
    results = tmp_path / "results"
    plan = build_plan(suite, kitti_root=root)
    assert plan.kitti is not None
    notes = "\n".join(plan.notes)
    assert "3 of 652 frames usable" in notes and "2 frame(s) calibrated and evaluated" in notes
    assert "1 frame(s) have no relative prediction" in notes and frames[2].file_stem in notes
    summary = run_suite(
        suite,
        results,
        workers=1,
        report_out=tmp_path / "report",
        report=build_report,
        kitti_root=root,
    )
    assert summary.status == "done", summary.format()
    assert "no relative prediction" in summary.format()

    methods, spaces = suite.calibration.methods, suite.calibration.spaces
    used = [f.name for f in frames[:2]]
    with ResultsStore(results) as store:
        q = store.query
        kitti = q(
            "SELECT frame_id, split, width, height FROM frames WHERE dataset = 'kitti' ORDER BY frame_id"
        )
        assert kitti == sorted((f, "test", W, H) for f in used)
        assert q("SELECT COUNT(*) FROM frames WHERE dataset = 'synthetic'")[0][0] == 4
        cal = q(
            "SELECT frame_id, method, space, status, true_scale FROM calibrations WHERE frame_id LIKE 'kitti/%'"
        )
        assert {(f, m, s) for f, m, s, _, _ in cal} == {
            (f, m, s) for f in used for m in methods for s in spaces
        }
        assert all(st in ("ok", "fallback") and ts is None for *_, st, ts in cal)
        gts = {r[0] for r in q("SELECT DISTINCT gt FROM metrics WHERE frame_id LIKE 'kitti/%'")}
        assert gts == {"lidar_annotated"}
        regions = {
            r[0] for r in q("SELECT DISTINCT region FROM metrics WHERE frame_id LIKE 'kitti/%'")
        }
        assert regions == {"all", "band:0-20", "band:20-80"}
        # Stored values are rsd.metrics.compute of the stored label against the KITTI ground truth.
        for f in frames[:2]:
            gt = read_depth(f.annotated_paths(root)[0])
            for method, space in (("mse", "depth"), ("masked_ransac", "disparity")):
                label = np.load(
                    results
                    / "cache"
                    / "pseudo_labels"
                    / plan.kitti.labels[(f.name, method, space)].key
                    / "label.npy"
                )
                expected = compute(label, gt, crop="garg")
                stored = dict(
                    q(
                        "SELECT metric, value FROM metrics WHERE frame_id = ? AND subject = 'pseudo_label' "
                        "AND method = ? AND space = ? AND region = 'all'",
                        (f.name, method, space),
                    )
                )
                assert set(stored) == set(expected)
                for k, v in expected.items():
                    assert stored[k] == pytest.approx(float(v), rel=1e-12)
            metric = np.load(root / "predictions" / "metric" / f"{f.file_stem}.npy")
            stored_m = q(
                "SELECT value FROM metrics WHERE frame_id = ? AND subject = 'teacher_metric' "
                "AND region = 'all' AND metric = 'abs_rel'",
                (f.name,),
            )[0][0]
            assert stored_m == pytest.approx(compute(metric, gt, crop="garg")["abs_rel"], rel=1e-12)
        # The calibration recovers the relative teacher's scale: masked RANSAC in disparity space beats
        # nothing being fitted (AbsRel well under the baseline's 10 % bias).
        ransac = q(
            "SELECT AVG(value) FROM metrics WHERE frame_id LIKE 'kitti/%' AND method = 'masked_ransac' "
            "AND space = 'disparity' AND region = 'all' AND metric = 'abs_rel'"
        )[0][0]
        assert ransac < 0.2
        assert frames[2].name not in {r[0] for r in q("SELECT frame_id FROM frames")}
        run = store.last_run()
        assert run is not None and run["env"]["kitti_root"] == str(root)

    _, stages, failed = suite_status(results)
    assert all(s.left == 0 for s in stages.values()) and not failed

    text = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "## Real KITTI" in text and "KITTI was not provided" not in text
    tables = html_tables(tmp_path / "report" / "report.html")
    table = tables["kitti-pseudo-labels-table-lidar-annotated-none-0-0"]
    col = table.column("AbsRel ↓")
    mean = (
        sqlite3.connect(results / "results.sqlite")
        .execute(
            "SELECT AVG(value) FROM metrics WHERE frame_id LIKE 'kitti/%' AND subject = 'pseudo_label' AND "
            "method = 'mse' AND space = 'depth' AND region = 'all' AND metric = 'abs_rel'"
        )
        .fetchone()[0]
    )
    row = next(r for r in table.rows if r[0].text == "mse" and r[1].text == "depth")
    assert row[col].value == pytest.approx(mean)
    sources = {r[0].text for r in tables["kitti-paper-pseudo-label"].rows}
    assert sources == {"paper (real KITTI)", "ours (real KITTI)"}

    # A rerun with the same KITTI root finds everything done.
    again = run_suite(suite, results, workers=1, kitti_root=root)
    assert sum(s.computed + s.cached for s in again.stages.values()) == 0


def test_cli_kitti_flag(
    tmp_path: Path, tiny_cache: Path, kitti_root: tuple[Path, list[KittiFrame]]
) -> None:
    from rsd.cli import main

    root, _ = kitti_root
    rc = main(
        [
            "bench",
            "run",
            str(SUITE),
            "--results",
            str(tmp_path / "results"),
            "--workers",
            "1",
            "--no-report",
            "--kitti",
            str(root),
        ]
    )
    assert rc == 0
    with ResultsStore(tmp_path / "results") as store:
        assert store.query("SELECT COUNT(*) FROM frames WHERE dataset = 'kitti'")[0][0] == 2


def _run_kitti_tasks(tmp_path: Path, suite: Suite, root: Path, executor=None):  # type: ignore[no-untyped-def]
    """Only the KITTI tasks of the plan (the synthetic part is tested elsewhere)."""
    from rsd.bench.cache import StageCache
    from rsd.bench.executors import InlineExecutor
    from rsd.bench.runner import new_run_id, run_tasks

    plan = build_plan(suite, kitti_root=root)
    tasks = [t for t in plan.tasks if t.params.get("dataset") == "kitti"]
    results = tmp_path / "results"
    with ResultsStore(results) as store:
        summary = run_tasks(
            tasks,
            results_dir=results,
            store=store,
            cache=StageCache(results / "cache"),
            executor=executor or InlineExecutor(),
            run_id=new_run_id(),
        )
    return plan, results, summary


def test_velodyne_ground_truth_is_the_projected_scan(tmp_path: Path) -> None:
    from rsd.datasets.kitti import KittiCalibration, project_velodyne, read_velodyne

    frames = read_split("eigen_benchmark")[:1]
    root = tmp_path / "kitti"
    write_kitti_root(root, frames)
    f = frames[0]
    # Points on a wall 15 m ahead of the camera, in the LiDAR frame (x forward, y left, z up).
    ys, zs = np.meshgrid(np.linspace(-1.0, 1.0, 40), np.linspace(-1.0, 0.2, 20))
    pts = np.stack([np.full(ys.size, 15.27), ys.ravel(), zs.ravel(), np.ones(ys.size)], axis=1)
    f.velodyne_path(root).parent.mkdir(parents=True, exist_ok=True)
    pts.astype(np.float32).tofile(f.velodyne_path(root))
    data = load_suite(SUITE).to_dict()
    data["kitti"]["gt"] = "velodyne"
    suite = suite_from_dict(data)
    plan, results, summary = _run_kitti_tasks(tmp_path, suite, root)
    assert summary.n_failed == 0, summary.format()
    assert plan.kitti is not None
    gt = project_velodyne(
        read_velodyne(f.velodyne_path(root)), KittiCalibration.from_dir(f.calib_dir(root))
    )
    assert np.count_nonzero(gt) > 0
    label = np.load(
        results
        / "cache"
        / "pseudo_labels"
        / plan.kitti.labels[(f.name, "mse", "depth")].key
        / "label.npy"
    )
    with ResultsStore(results) as store:
        rows = dict(
            store.query(
                "SELECT metric, value FROM metrics WHERE frame_id = ? AND method = 'mse' AND "
                "space = 'depth' AND gt = 'lidar_raw' AND region = 'all'",
                (f.name,),
            )
        )
    expected = compute(label, gt, crop="garg")
    assert rows["n_valid"] == expected["n_valid"] > 0
    assert rows["abs_rel"] == pytest.approx(expected["abs_rel"], rel=1e-12)


def test_wrong_size_prediction_fails_its_frame_only(tmp_path: Path) -> None:
    frames = read_split("eigen_benchmark")[:3]
    root = tmp_path / "kitti"
    write_kitti_root(root, frames)
    np.save(
        root / "predictions" / "metric" / f"{frames[1].file_stem}.npy",
        np.ones((H, W + 1), np.float32),
    )
    data = load_suite(SUITE).to_dict()
    data["kitti"]["frames"] = 2  # the third frame is not planned
    plan, results, summary = _run_kitti_tasks(tmp_path, suite_from_dict(data), root)
    assert any("the first 2 of 3 usable frames" in n for n in plan.notes)
    assert plan.kitti is not None and [r["frame_id"] for r in plan.kitti.frame_rows] == [
        f.name for f in frames[:2]
    ]
    bad = [f for f in summary.failures if frames[1].name in f[1]]
    assert bad and all(frames[0].name not in f[1] for f in summary.failures)
    assert any("prediction is 24x65" in err for _, _, err in bad)
    with ResultsStore(results) as store:
        ok = store.query("SELECT COUNT(*) FROM calibrations WHERE frame_id = ?", (frames[0].name,))[
            0
        ][0]
    assert ok == 6


def _student_suite(**kitti: object) -> Suite:
    data = load_suite(SUITE).to_dict()
    data["student"] = {
        "preset": "quick", "label_sources": ["baseline", "masked_ransac"], "space": "depth",
        "params": {"epochs": 2, "batch_size": 2, "input_size": [24, 64]},
    }  # fmt: skip
    data["kitti"].update(kitti)
    return suite_from_dict(data)


def test_students_train_on_kitti_pseudo_labels_and_score_on_the_test_split(
    tmp_path: Path, tiny_cache: Path
) -> None:
    from rsd.student import load_student, predict

    test, train = read_split("eigen_benchmark")[:2], read_split("eigen_train")[:4]
    root = tmp_path / "kitti"
    write_kitti_root(
        root, [*test, *train], skip_relative=frozenset({3})
    )  # train[1] lacks its relative file
    suite = _student_suite(
        train_split="eigen_train", train_frames=3, train_sides="lr"
    )  # r, r, l, r
    assert suite_from_dict(suite.to_dict()).kitti == suite.kitti
    plan = build_plan(suite, kitti_root=root)
    assert plan.kitti is not None
    notes = "\n".join(plan.notes)
    assert "the first 3 of 4 usable frames" in notes and train[1].file_stem in notes
    assert "2 training frame(s) pseudo-labeled for 2 student(s)" in notes
    used = [train[0], train[2]]
    assert plan.kitti.train_frames == [f.name for f in used]
    # Training frames get pseudo-labels of the label sources only, and no evaluation tasks.
    assert {k for k in plan.kitti.labels if k[0] == used[0].name} == {
        (used[0].name, "baseline", "depth"),
        (used[0].name, "masked_ransac", "depth"),
    }
    assert not [
        t
        for t in plan.tasks
        if t.stage == "evaluation" and t.params.get("frame_id") == used[0].name
    ]

    results = tmp_path / "results"
    summary = run_suite(
        suite,
        results,
        workers=1,
        report_out=tmp_path / "report",
        report=build_report,
        kitti_root=root,
    )
    assert summary.status == "done", summary.format()
    with ResultsStore(results) as store:
        q = store.query
        assert q(
            "SELECT frame_id, split FROM frames WHERE dataset = 'kitti' AND split = 'train' ORDER BY frame_id"
        ) == sorted((f.name, "train") for f in used)
        students = {r[0]: r[1:] for r in q("SELECT student_id, status, n_train FROM students")}
        assert students["kitti:baseline/-/quick"] == ("done", 2)
        assert students["kitti:masked_ransac/depth/quick"] == ("done", 2)
        assert "masked_ransac/depth/quick" in students  # the synthetic student, apart
        for source, space in (("baseline", "-"), ("masked_ransac", "depth")):
            task = plan.kitti.students[source]
            run = results / "cache" / "student" / task.key / "run"
            assert not (
                run.parent / "spill"
            ).exists()  # the resized frames are removed once trained
            model = load_student(run / "model.pt")
            for f in test:
                gt = read_depth(f.annotated_paths(root)[0])
                pred = np.asarray(predict(model, read_rgb(f.image_path(root))))
                expected = compute(pred, gt, crop="garg")
                stored = dict(
                    q(
                        "SELECT metric, value FROM metrics WHERE frame_id = ? AND subject = 'student' AND "
                        "method = ? AND space = ? AND region = 'all' AND gt = 'lidar_annotated'",
                        (f.name, source, space),
                    )
                )
                assert stored["n_valid"] == expected["n_valid"] > 0
                assert stored["abs_rel"] == pytest.approx(float(expected["abs_rel"]), rel=1e-5)
    text = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    kitti_part = text[text.index("## Real KITTI") :]
    assert "No student metrics for kitti frames" not in kitti_part
    tables = html_tables(tmp_path / "report" / "report.html")
    kitti_students = {r[0].text for r in tables["kitti-students-students"].rows}
    assert kitti_students == {"kitti:baseline/-/quick", "kitti:masked_ransac/depth/quick"}
    assert "kitti:baseline/-/quick" not in {r[0].text for r in tables["students-students"].rows}

    again = run_suite(suite, results, workers=1, kitti_root=root)
    assert sum(s.computed + s.cached for s in again.stages.values()) == 0


def test_kitti_students_need_a_train_split_and_a_student(tmp_path: Path) -> None:
    write_kitti_root(tmp_path, read_split("eigen_benchmark")[:1])
    plan = build_plan(_student_suite(), kitti_root=tmp_path)
    assert (
        any("no train_split" in n for n in plan.notes)
        and plan.kitti is not None
        and not plan.kitti.students
    )
    data = load_suite(SUITE).to_dict()
    data["kitti"]["train_split"] = "eigen_train"
    plan = build_plan(suite_from_dict(data), kitti_root=tmp_path)
    assert any("has no [student]" in n for n in plan.notes)
    data["kitti"]["train_split"] = ""
    with pytest.raises(RsdInputError, match=r"kitti\.train_split"):
        suite_from_dict(data)
    data["kitti"]["train_split"] = "eigen_train"
    data["kitti"]["train_sides"] = "both"
    with pytest.raises(RsdInputError, match=r"kitti\.train_sides"):
        suite_from_dict(data)
    data["kitti"].pop("train_sides")
    data["kitti"].pop("train_split")
    data["kitti"]["train_frames"] = 5
    with pytest.raises(RsdInputError, match=r"kitti\.train_frames.*without"):
        suite_from_dict(data)
    # 'exact' labels have no KITTI counterpart: noted, no student for them.
    suite = _student_suite(train_split="eigen_train")
    data = suite.to_dict()
    data["student"]["label_sources"] = ["exact", "masked_ransac"]
    write_kitti_root(tmp_path, read_split("eigen_train")[:3])  # r, r, l
    plan = build_plan(suite_from_dict(data), kitti_root=tmp_path)
    assert plan.kitti is not None and set(plan.kitti.students) == {"masked_ransac"}
    assert plan.kitti.train_frames == [
        read_split("eigen_train")[2].name
    ]  # the left camera by default
    assert any("'exact' has no KITTI counterpart" in n for n in plan.notes)


def test_kitti_part_with_students_gives_the_same_rows_on_ray_as_inline(tmp_path: Path) -> None:
    """The 23k-frame path is meant for Ray or the local pool: same rows wherever tasks ran."""
    pytest.importorskip("ray")
    from rsd.bench.executors import create_executor
    from tests.bench.test_bench_pipeline import RUN_COLUMNS

    test, train = read_split("eigen_benchmark")[:2], read_split("eigen_train")[:6]
    root = tmp_path / "kitti"
    write_kitti_root(root, [*test, *train])
    suite = _student_suite(train_split="eigen_train")
    dumps = {}
    for name, kind, workers in (("inline", "local", 1), ("ray", "ray", 2)):
        executor = create_executor(kind, workers=workers)
        try:
            _, results, summary = _run_kitti_tasks(tmp_path / name, suite, root, executor)
        finally:
            executor.close()
        assert summary.n_failed == 0, summary.format()
        with ResultsStore(results) as store:
            dumps[name] = {
                t: store.dump(t, exclude=RUN_COLUMNS)
                for t in ("calibrations", "metrics", "students")
            }
    assert len(dumps["inline"]["students"]) == 2 and dumps["inline"]["metrics"]
    assert dumps["ray"] == dumps["inline"]
