"""The reader's metric index, kept in a cache folder for the next reader of the same store."""

from __future__ import annotations

from pathlib import Path

from rsd.results.reader import open_results
from rsd.results.writer import ResultsStore


def _metric(frame: str, method: str, value: float) -> dict[str, object]:
    return {
        "frame_id": frame, "subject": "pseudo_label", "method": method, "space": "depth",
        "fit_region": "uncapped", "outlier_model": "none", "outlier_rate": 0.0, "gt": "exact",
        "region": "all", "metric": "abs_rel", "value": value,
    }  # fmt: skip


def _write(
    results: Path, key: str, rows: list[dict[str, object]], *, run_id: str = "r1",
    stage: str = "pseudo_labels", finished_at: str = "2026-01-01T00:00:00+00:00",
) -> None:  # fmt: skip
    task = {
        "key": key, "stage": stage, "label": key, "status": "done", "error": None,
        "wall_s": 0.1, "worker": "w", "run_id": run_id, "finished_at": finished_at,
    }  # fmt: skip
    with ResultsStore(results) as store:
        if not store.query("SELECT run_id FROM runs WHERE run_id = ?", (run_id,)):
            store.start_run(
                run_id=run_id, suite="t", suite_hash="h", command="test", config={}, env={}
            )
        store.write_task(task, {"metrics": rows} if rows else None)


def _series(results: Path, cache: Path | None) -> dict[object, object]:
    with open_results(results, cache_dir=cache) as res:
        return res.metric_series(subject="pseudo_label", dataset="synthetic", metrics=["abs_rel"])


def test_a_cached_index_gives_the_same_series_and_a_write_invalidates_it(tmp_path: Path) -> None:
    results, cache = tmp_path / "run", tmp_path / "cache"
    _write(results, "t1", [_metric("f0", "mse", 0.2), _metric("f1", "mse", 0.3)])
    fresh = _series(results, None)
    assert _series(results, cache) == fresh  # builds and keeps the index
    (kept,) = cache.glob("metric-index-*")
    assert _series(results, cache) == fresh  # read from the cache
    _write(results, "t2", [_metric("f0", "masked_mse", 0.1)])
    after = _series(results, cache)
    assert after == _series(results, None) and after != fresh
    assert list(cache.glob("metric-index-*")) != [kept]  # the stale one was replaced
    assert len(list(cache.glob("metric-index-*"))) == 1


def test_a_damaged_or_unwritable_cache_is_rebuilt_or_skipped(tmp_path: Path) -> None:
    results, cache = tmp_path / "run", tmp_path / "cache"
    _write(results, "t1", [_metric("f0", "mse", 0.2)])
    fresh = _series(results, None)
    _series(results, cache)
    (kept,) = cache.glob("metric-index-*")
    kept.write_bytes(b"not a pickle")
    assert _series(results, cache) == fresh
    blocked = tmp_path / "file"
    blocked.write_text("a file where the cache folder would be")
    assert _series(results, blocked) == fresh


def test_a_new_run_row_keeps_the_index_and_a_changed_value_replaces_it(tmp_path: Path) -> None:
    results, cache = tmp_path / "run", tmp_path / "cache"
    _write(results, "t1", [_metric("f0", "mse", 0.2), _metric("f1", "mse", 0.3)])
    _series(results, cache)
    (kept,) = cache.glob("metric-index-*")
    # What every rerun writes, with nothing to compute: its runs row and its report task's row.
    _write(results, "report", [], run_id="r2", stage="report")
    _write(results, "report", [], run_id="r3", stage="report", finished_at="2026-01-02T00:00:00")
    _series(results, cache)
    assert list(cache.glob("metric-index-*")) == [kept]
    _write(results, "t1", [_metric("f0", "mse", 0.25), _metric("f1", "mse", 0.3)])  # same count
    changed = _series(results, cache)
    assert changed == _series(results, None)
    assert list(cache.glob("metric-index-*")) != [kept]


def test_a_rewrite_that_keeps_the_count_and_the_sum_replaces_the_index(tmp_path: Path) -> None:
    """Two values swapped (or changed below the sum's rounding) by a later run of the task: the
    count and the sum are the same, the task's run is not, and the cached index is rebuilt (it was
    read back stale: a report rebuilt into the same folder showed the old values)."""
    results, cache = tmp_path / "run", tmp_path / "cache"
    _write(results, "t1", [_metric("f0", "mse", 0.2), _metric("f1", "mse", 0.3)])
    before = _series(results, cache)
    _write(results, "t1", [_metric("f0", "mse", 0.3), _metric("f1", "mse", 0.2)], run_id="r2")
    after = _series(results, cache)
    assert after == _series(results, None) != before


def test_one_setting_s_series_are_the_all_settings_series_at_that_setting(tmp_path: Path) -> None:
    """The index groups rows by setting too; a query for one setting gives exactly its rows, in
    the store's order."""
    results, cache = tmp_path / "run", tmp_path / "cache"
    rows = []
    for model, rate in (("none", 0.0), ("uniform", 0.1), ("uniform", 0.3), ("edges", 0.1)):
        for frame in ("f1", "f0"):
            for method in ("mse", "baseline"):
                row = _metric(frame, method, rate + (0.01 if frame == "f0" else 0.02))
                rows.append({**row, "outlier_model": model, "outlier_rate": rate})
    _write(results, "t1", rows)
    with open_results(results, cache_dir=cache) as res:
        every = res.metric_series(subject="pseudo_label", dataset="synthetic", metrics=["abs_rel"])
        for model, rate in (("uniform", 0.1), ("edges", 0.1), ("none", 0.0)):
            one = res.metric_series(
                subject="pseudo_label", dataset="synthetic", metrics=["abs_rel"],
                setting=(model, rate),
            )  # fmt: skip
            assert one == {k: v for k, v in every.items() if k.setting == (model, rate)}
            assert all([f for f, _ in v] == ["f0", "f1"] for v in one.values())
        assert not res.metric_series(
            subject="pseudo_label", dataset="synthetic", metrics=["abs_rel"], setting=("edges", 0.3)
        )


def _by_sql(results: Path, *, subject: str, dataset: str, metrics: set[str], gt: str | None,
            region_prefix: str) -> dict[object, list[tuple[str, float | None]]]:  # fmt: skip
    """The definition of metric_series, as one ordered query: series in the store's order
    (method, space, setting, gt, region, metric), each its frames in order."""
    import sqlite3

    from rsd.results.rows import SeriesKey

    sql = (
        "SELECT CASE WHEN m.fit_region IN ('-', 'uncapped') THEN m.method "
        "ELSE m.method || ' [' || m.fit_region || ']' END AS meth, m.space, m.outlier_model, "
        "m.outlier_rate, m.gt, m.region, m.metric, m.frame_id, m.value FROM metrics m "
        "LEFT JOIN frames f ON f.frame_id = m.frame_id "
        "WHERE m.subject = ? AND COALESCE(f.dataset, 'synthetic') = ? "
        "ORDER BY meth, m.space, m.outlier_model, m.outlier_rate, m.gt, m.region, m.metric, "
        "m.frame_id"
    )
    out: dict[object, list[tuple[str, float | None]]] = {}
    with sqlite3.connect(results / "results.sqlite") as con:
        for *key, frame, value in con.execute(sql, (subject, dataset)):
            k = SeriesKey(*key)
            if k.metric in metrics and k.region.startswith(region_prefix) and gt in (None, k.gt):
                out.setdefault(k, []).append((frame, value))
    return out


def test_series_are_the_store_s_rows_in_its_order_per_subject_and_dataset(tmp_path: Path) -> None:
    """Every query of the index gives what one ordered SQL query of the store gives: the same
    series in the same order, frames in order, NULL as None, another fit region's method
    marked, subjects and datasets (a frame in ``frames`` as KITTI) kept apart."""
    results = tmp_path / "run"
    rows = []
    for frame in ("k1", "f2", "k0", "f0", "f1"):
        for subject in ("pseudo_label", "teacher_metric"):
            for method, region in (("mse", "uncapped"), ("mse", "all"), ("baseline", "-")):
                for gt in ("lidar_raw", "exact"):
                    for reg, metric in (("all", "abs_rel"), ("class:road", "d1"), ("all", "d1")):
                        value = None if (frame, metric, gt) == ("f1", "d1", "exact") else 0.5
                        row = {**_metric(frame, method, len(rows) * 1e-3 if value else 0.0)}
                        row.update(subject=subject, fit_region=region, gt=gt, region=reg,
                                   metric=metric, value=value and row["value"])  # fmt: skip
                        rows.append(row)
    _write(results, "t1", rows)
    kitti = [{"frame_id": f, "dataset": "kitti", "frame_index": i, "split": "test", "width": 4,
              "height": 4} for i, f in enumerate(("k0", "k1"))]  # fmt: skip
    with ResultsStore(results) as store:
        store.sync_frames(kitti)
    with open_results(results) as res:
        for subject in ("pseudo_label", "teacher_metric"):
            for dataset in ("synthetic", "kitti"):
                for gt in (None, "exact"):
                    for metrics, prefix in (({"abs_rel", "d1"}, ""), ({"d1"}, "class:")):
                        got = res.metric_series(
                            subject=subject, dataset=dataset, metrics=metrics, gt=gt,
                            region=None, region_prefix=prefix,
                        )  # fmt: skip
                        want = _by_sql(results, subject=subject, dataset=dataset,
                                       metrics=metrics, gt=gt, region_prefix=prefix)  # fmt: skip
                        assert list(got.items()) == list(want.items())
                        assert got  # every combination has rows
        assert res.methods(subject="pseudo_label", dataset="kitti") == [
            "baseline",
            "mse",
            "mse [all]",
        ]


def test_a_store_opened_for_some_metrics_holds_their_series_only(tmp_path: Path) -> None:
    import pytest

    results, cache = tmp_path / "run", tmp_path / "cache"
    silog = {**_metric("f0", "mse", 3.0), "metric": "silog"}
    _write(results, "t1", [_metric("f0", "mse", 0.2), _metric("f1", "mse", 0.3), silog])
    query = {"subject": "pseudo_label", "dataset": "synthetic"}
    with open_results(results) as res:
        every = res.metric_series(**query, metrics=["abs_rel", "silog"])
    for cache_dir in (None, cache, cache):  # built, then kept and read back
        with open_results(results, cache_dir=cache_dir, metrics=["abs_rel", "d1"]) as res:
            some = res.metric_series(**query, metrics=["abs_rel"])
            assert some == {k: v for k, v in every.items() if k.metric == "abs_rel"} != {}
            assert res.settings(**query) == [("none", 0.0)]
            with pytest.raises(ValueError, match=r"\['silog'\] not among the metrics"):
                res.metric_series(**query, metrics=["abs_rel", "silog"])
    # another metric set is another cached index, not the first one read back
    with open_results(results, cache_dir=cache, metrics=["silog"]) as res:
        assert res.metric_series(**query, metrics=["silog"]) == {
            k: v for k, v in every.items() if k.metric == "silog"
        }
    assert len(list(cache.glob("metric-index-*"))) == 1  # the newest only, as before
