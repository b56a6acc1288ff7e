"""The fused pseudo-label task records the rows the unfused path (a relative-teacher task per
setting, one calibration task and one evaluation task per label, each map written to disk and read
back) records."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from rsd.bench.cost import _metric_rows
from rsd.bench.plan import build_plan
from rsd.bench.runner import run_suite
from rsd.bench.stages import evaluate_prediction, make_pseudo_label, run_relative_teacher
from rsd.bench.suite import Suite, suite_from_dict
from rsd.bench.tasks import StageContext, Task, TaskSpec
from rsd.results.writer import ResultsStore

_TIMES = ("calib_ms",)


def _fit_regions_suite(tiny_suite: Suite) -> Suite:
    data = tiny_suite.to_dict()
    del data["student"]
    data["calibration"]["fit_regions"] = ["uncapped", "eval"]  # the oracle region reads the render
    data["evaluation"]["curve_bin_m"] = 10.0  # the distance curve's bin:<lo>-<hi> rows too
    return suite_from_dict(data, source="tiny, two fit regions")


def _unfused_relative(task: Task, dirs: dict[str, Any], out: Path) -> str:
    """The unfused graph's relative-teacher task of the fused task's frame and setting, on disk."""
    p = task.params
    params = {**p["relative_teacher"], "frame_id": p["frame_id"], "index": p["index"], "preview": False,
              "outlier_model": p["outlier_model"], "outlier_rate": p["outlier_rate"]}  # fmt: skip
    out.mkdir()
    run_relative_teacher(
        StageContext(
            TaskSpec(Task("k", "teachers", "", "", params), "", "", {"render": dirs["render"]}), out
        )
    )
    return str(out)


def _unfused_rows(
    task: Task, dirs: dict[str, Any], fit: list[Any], out: Path
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The calibration row and metric rows of one fit the way the unfused runner made them."""
    method, space, region, seed = fit
    p = task.params
    label_params = {
        "frame_id": p["frame_id"], "index": p["index"], "method": method, "space": space, "fit_region": region,
        "outlier_model": p["outlier_model"], "outlier_rate": p["outlier_rate"], "calib": p["calib"],
        "seed": seed, "crop": p["crop"], "preview": False,
    }  # fmt: skip
    label_dirs = {k: dirs[k] for k in ("metric", "relative", "render")}
    out.mkdir()
    spec = TaskSpec(Task("k", "pseudo_labels", "", "", label_params), "", "", label_dirs)
    (cal,) = make_pseudo_label(StageContext(spec, out))["calibrations"]
    eval_params = {
        **{k: p[k] for k in ("frame_id", "index", "gt", "metrics", "crop", "classes", "bands", "breakdown_gt", "curve",
                            "outlier_model", "outlier_rate")},
        "subject": "pseudo_label", "method": method, "space": space,
        "fit_region": region if method != "baseline" else "-",
    }  # fmt: skip
    eval_dirs = {
        "render": dirs["render"],
        "sensors": dirs["sensors"],
        "prediction": str(out),
        "relative": dirs["relative"],
    }
    spec = TaskSpec(Task("k", "evaluation", "", "", eval_params), "", "", eval_dirs)
    return cal, evaluate_prediction(StageContext(spec, out))["metrics"]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return bool(a == b)


def test_fused_rows_equal_the_unfused_path(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path
) -> None:
    suite = _fit_regions_suite(tiny_suite)
    results = tmp_path / "results"
    summary = run_suite(suite, results, workers=1)
    assert summary.status == "done", summary.format()
    plan = build_plan(suite)
    fused = [t for t in plan.tasks if t.stage == "pseudo_labels"]
    n_settings = len(suite.outlier_settings())
    assert len(fused) == len(suite.frames()) * n_settings  # one task per frame and setting
    cache = results / "cache"
    stage_of = {t.key: t.stage for t in plan.tasks}
    with ResultsStore(results) as store:
        cols_c = [r[1] for r in store.query("PRAGMA table_info(calibrations)")]
        cols_m = [r[1] for r in store.query("PRAGMA table_info(metrics)")]
        checked = 0
        for task in fused:
            dirs = {name: str(cache / stage_of[key] / key) for name, key in task.inputs.items()}
            dirs["relative"] = _unfused_relative(task, dirs, tmp_path / f"{task.key}-relative")
            p = task.params
            oracle = {**{k: p[k] for k in ("frame_id", "index", "gt", "metrics", "crop", "classes", "bands",
                                          "breakdown_gt", "curve", "outlier_model", "outlier_rate")},
                      "subject": "teacher_relative", "method": "oracle", "space": "disparity", "fit_region": "-"}  # fmt: skip
            spec = TaskSpec(Task("k", "evaluation", "", "", oracle), "", "",
                            {"render": dirs["render"], "sensors": dirs["sensors"], "prediction": dirs["relative"],
                             "relative": dirs["relative"]})  # fmt: skip
            want_oracle = {
                (r["gt"], r["region"], r["metric"]): r["value"]
                for r in evaluate_prediction(StageContext(spec, tmp_path))["metrics"]
            }
            got_oracle = {
                (g, r, m): v
                for g, r, m, v in store.query(
                    "SELECT gt, region, metric, value FROM metrics WHERE frame_id = ? AND subject = 'teacher_relative' "
                    "AND outlier_model = ? AND outlier_rate = ?",
                    (p["frame_id"], p["outlier_model"], p["outlier_rate"]),
                )
            }
            assert want_oracle and got_oracle == want_oracle
            for i, fit in enumerate(task.params["fits"]):
                method, space, _, _ = fit
                cal, metrics = _unfused_rows(task, dirs, fit, tmp_path / f"{task.key}-{i}")
                stored = store.query(
                    "SELECT * FROM calibrations WHERE frame_id = ? AND method = ? AND space = ? AND fit_region = ? "
                    "AND outlier_model = ? AND outlier_rate = ?",
                    (
                        cal["frame_id"],
                        method,
                        space,
                        cal["fit_region"],
                        cal["outlier_model"],
                        cal["outlier_rate"],
                    ),
                )
                assert len(stored) == 1
                row = dict(zip(cols_c, stored[0]))
                assert all(_same(row[k], v) for k, v in cal.items() if k not in _TIMES), (row, cal)
                got = {
                    (r["gt"], r["region"], r["metric"]): r["value"]
                    for r in (dict(zip(cols_m, x)) for x in store.query(
                        "SELECT * FROM metrics WHERE frame_id = ? AND subject = 'pseudo_label' AND method = ? "
                        "AND space = ? AND fit_region = ? AND outlier_model = ? AND outlier_rate = ?",
                        (cal["frame_id"], method, space, cal["fit_region"], cal["outlier_model"], cal["outlier_rate"]),
                    ))
                }  # fmt: skip
                want = {(r["gt"], r["region"], r["metric"]): r["value"] for r in metrics}
                assert got == want  # bit-identical: the label is the same float32 array
                checked += 1
        assert checked == len(fused) * len(fused[0].params["fits"])
        # The oracle rows too: one set per frame and setting.
        n_oracle = store.query(
            "SELECT COUNT(DISTINCT frame_id || outlier_model || outlier_rate) FROM metrics "
            "WHERE subject = 'teacher_relative'"
        )[0][0]
        assert n_oracle == len(fused)
        n_bins = store.query("SELECT COUNT(*) FROM metrics WHERE region LIKE 'bin:%'")[0][0]
        assert n_bins > 0  # the curve is scored, and fused and unfused agree on it above
        for task in fused:  # the cost model's row count is what a fused task stores
            p = task.params
            stored = store.query(
                "SELECT COUNT(*) FROM metrics WHERE frame_id = ? AND outlier_model = ? AND outlier_rate = ? "
                "AND subject IN ('pseudo_label', 'teacher_relative')",
                (p["frame_id"], p["outlier_model"], p["outlier_rate"]),
            )[0][0]
            assert stored == _metric_rows(p)


def test_consensus_methods_of_a_support_share_a_seed_and_the_others_keep_their_own(
    tiny_suite: Suite,
) -> None:
    """Common random numbers: msac and lo_ransac draw ransac's hypotheses (per support, space and
    frame); every other method, space and frame has a seed of its own, the same at every setting."""
    from rsd.calib import METHODS, seed_family

    assert seed_family("msac") == seed_family("lo_ransac") == "ransac"
    assert seed_family("masked_msac") == seed_family("masked_lo_ransac") == "masked_ransac"
    assert {seed_family(m) for m in ("baseline", "mse", "huber", "masked_theil_sen")} == {
        "baseline", "mse", "huber", "masked_theil_sen"
    }  # fmt: skip
    data = tiny_suite.to_dict()
    data["calibration"]["methods"] = list(METHODS.names())
    data["calibration"]["spaces"] = ["disparity", "depth"]
    plan = build_plan(suite_from_dict(data, source="tiny, every method"))
    fused = [t for t in plan.tasks if t.stage == "pseudo_labels" and "fits" in t.params]
    by_frame: dict[str, dict[tuple[str, str], int]] = {}
    for task in fused:
        seeds = {(m, sp): seed for m, sp, _, seed in task.params["fits"]}
        assert by_frame.setdefault(task.params["frame_id"], seeds) == seeds  # every setting
    for seeds in by_frame.values():
        for (method, space), seed in seeds.items():
            assert seed == seeds[(seed_family(method), space)]
        families = {(seed_family(m), sp) for m, sp in seeds}
        assert len({seeds[f] for f in families}) == len(families)  # otherwise all distinct
    assert len({tuple(sorted(s.values())) for s in by_frame.values()}) == len(by_frame)


def test_a_fused_task_reads_the_frame_once_and_not_its_rgb(
    tmp_path: Path, tiny_suite: Suite, tiny_cache: Path, monkeypatch
) -> None:
    """The relative teacher, the exact ground truth, the region masks and the oracle fit region
    share one read of the frame's depth and classes; the emulators never look at the RGB."""
    from rsd.bench.stages import calibrate_frame
    from rsd.datasets.rendered import RenderedDrive

    suite = _fit_regions_suite(tiny_suite)  # the eval region needs the exact depth as well
    results = tmp_path / "results"
    assert run_suite(suite, results, workers=1).status == "done"
    plan = build_plan(suite)
    stage_of = {t.key: t.stage for t in plan.tasks}
    task = next(
        t for t in plan.tasks if t.stage == "pseudo_labels" and t.params["outlier_model"] != "none"
    )
    reads: list[str] = []
    for name in ("rgb", "depth", "semantics"):
        original = getattr(RenderedDrive, f"read_{name}")

        def counted(self: Any, *args: Any, _name: str = name, _f: Any = original, **kw: Any) -> Any:
            reads.append(_name)
            return _f(self, *args, **kw)

        monkeypatch.setattr(RenderedDrive, f"read_{name}", counted)
    dirs = {n: str(results / "cache" / stage_of[k] / k) for n, k in task.inputs.items()}
    out = tmp_path / "out"
    out.mkdir()
    spec = TaskSpec(task, str(results / "cache"), str(results), dirs)
    rows = calibrate_frame(StageContext(spec, out))
    assert rows["calibrations"] and rows["metrics"]
    assert sorted(reads) == ["depth", "semantics"]
