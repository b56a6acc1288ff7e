"""Every number in the report's tables equals what the store holds (HTML and Markdown)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rsd.metrics import aggregate
from rsd.report.paper import PAPER_PSEUDO_LABELS, PAPER_STUDENTS
from tests.factories import REPORT_METHODS, make_results_store
from tests.report.report_parsing import StoreTruth, html_tables, markdown_tables, numbers

METRIC_COLUMNS = {
    "δ1 ↑": "d1",
    "δ2 ↑": "d2",
    "δ3 ↑": "d3",
    "AbsRel ↓": "abs_rel",
    "RMSE ↓": "rmse",
    "RMSE log ↓": "rmse_log",
    "SqRel ↓": "sq_rel",
}
HIGHER = {"d1", "d2", "d3"}


def _anchor(*parts: object) -> str:
    text = "-".join(str(p) for p in parts).lower()
    return "".join(c if c.isalnum() else "-" for c in text).strip("-")


def _interval(values: list[float]) -> tuple[float, float]:
    agg = aggregate([{"v": v, "n_valid": 1} for v in values], keys=("v",), seed=0, n_boot=1000)
    lo, hi = agg["v_ci"]
    return lo, hi


def _check_quality_table(html, md, truth, *, subject, gt, setting, row_fields=("method", "space")):  # type: ignore[no-untyped-def]
    tid = _anchor(
        f"{'pseudo-labels' if subject == 'pseudo_label' else 'students'}-table", gt, *setting
    )
    assert tid in html, f"table {tid} missing; have {sorted(html)}"
    th, tm = html[tid], md[tid]
    assert th.header == tm.header
    assert len(th.rows) == len(tm.rows) > 0
    metric_cols = [(i, METRIC_COLUMNS[h]) for i, h in enumerate(th.header) if h in METRIC_COLUMNS]
    assert len(metric_cols) == 6
    base_row = next((r for r in th.rows if r[0].text == "baseline"), None)
    checked = 0
    for hrow, mrow in zip(th.rows, tm.rows):
        method, space = hrow[0].text, hrow[1].text
        assert (mrow[0].text, mrow[1].text) == (method, space)
        frames = int(hrow[th.column("frames")].text.split()[0])
        for i, metric in metric_cols:
            values = truth.values(
                subject=subject, method=method, space=space, gt=gt, metric=metric, setting=setting
            )
            assert frames >= len(values) > 0
            mean = sum(values) / len(values)
            assert hrow[i].value == pytest.approx(mean, abs=1e-12)
            shown = numbers(mrow[i].text)
            assert shown[0] == pytest.approx(round(mean, 3), abs=1e-9), mrow[i].text
            lo, hi = _interval(values)
            assert shown[1:3] == pytest.approx([round(lo, 3), round(hi, 3)], abs=1e-9)
            assert hrow[i].text == mrow[i].text
            if base_row is not None and method != "baseline":
                base = next(b for b in [base_row] if b)
                ref = base[i].value
                assert ref is not None
                change = 100 * (mean - ref) / ref
                assert shown[3] == pytest.approx(round(change, 1), abs=0.051), mrow[i].text
            checked += 1
    for i, metric in metric_cols:  # the best mean per column is marked, and only it
        vals = [r[i].value for r in th.rows]
        best = max(vals) if metric in HIGHER else min(vals)  # type: ignore[type-var]
        assert [r[i].best for r in th.rows] == [v == best for v in vals]
        assert [r[i].best for r in tm.rows] == [v == best for v in vals]
    return checked


def test_pseudo_label_tables_equal_the_store_at_every_setting(
    full_store: Path, full_report: Path
) -> None:
    html = html_tables(full_report / "report.html")
    md = markdown_tables(full_report / "report.md")
    truth = StoreTruth(full_store)
    settings = truth.settings()
    assert ("none", 0.0) in settings and len(settings) == 4
    total = 0
    for setting in settings:
        for gt in ("exact", "lidar_raw"):
            total += _check_quality_table(
                html, md, truth, subject="pseudo_label", gt=gt, setting=setting
            )
    # 9 rows (baseline + 4 methods × 2 spaces) × 6 metrics × 2 ground truths × 4 settings
    assert total == 9 * 6 * 2 * 4


def test_student_tables_equal_the_store(full_store: Path, full_report: Path) -> None:
    html = html_tables(full_report / "report.html")
    md = markdown_tables(full_report / "report.md")
    truth = StoreTruth(full_store)
    for gt in ("exact", "lidar_raw"):
        n = _check_quality_table(html, md, truth, subject="student", gt=gt, setting=("none", 0.0))
        assert n == 2 * 6


def test_ranking_disagreement_line_names_the_swapped_methods(full_report: Path) -> None:
    # The full disagreement is in details.md; report.md says in how many columns the orders agree.
    text = (full_report / "details.md").read_text()
    summary = next(
        ln
        for ln in (full_report / "report.md").read_text().splitlines()
        if ln.startswith("**Ranking against LiDAR:**")
    )
    # The factory swaps mse and ransac against LiDAR: exact ranks mse ahead, LiDAR ransac.
    line = next(
        ln
        for ln in text.splitlines()
        if ln.startswith("**Ranking: exact depth vs LiDAR (raw) disagree.**")
    )
    named = line.split(", exact depth puts")[0]
    swapped = sum(label in named for label in METRIC_COLUMNS if label != "SqRel ↓")
    assert (
        swapped >= 1
        and f"LiDAR (raw) orders the rows as exact depth does in {6 - swapped} of 6 columns"
        in summary
    )
    assert "mse (depth) ahead of ransac (depth)" in line
    assert "LiDAR (raw) orders" in line


@pytest.mark.parametrize("family", ["class", "band"])
def test_breakdown_tables_equal_the_store(full_store: Path, full_report: Path, family: str) -> None:
    html = html_tables(full_report / "report.html")
    md = markdown_tables(full_report / "report.md")
    truth = StoreTruth(full_store)
    regions = [
        r[0]
        for r in truth.query(
            "SELECT DISTINCT region FROM metrics WHERE substr(region, 1, ?) = ?",
            (len(family) + 1, family + ":"),
        )
    ]
    checked = 0
    for gt in ("exact", "lidar_raw"):
        for metric in METRIC_COLUMNS.values():
            if metric == "sq_rel":
                continue
            tid = _anchor("breakdown", f"{family}:", gt, metric)
            th, tm = html[tid], md[tid]
            for hrow, mrow in zip(th.rows, tm.rows):
                for region in regions:
                    name = region.split(":", 1)[1]
                    label = name if family == "class" else f"{name.replace('-', '–')} m"
                    i = th.column(label)
                    values = truth.values(
                        subject="pseudo_label",
                        method=hrow[0].text,
                        space=hrow[1].text,
                        gt=gt,
                        metric=metric,
                        region=region,
                    )
                    mean = sum(values) / len(values)
                    assert hrow[i].value == pytest.approx(mean, abs=1e-12)
                    shown = numbers(mrow[i].text)  # mean [low, high]
                    assert shown[0] == pytest.approx(round(mean, 3), abs=1e-9)
                    lo, hi = _interval(values)
                    assert shown[1:] == pytest.approx([round(lo, 3), round(hi, 3)], abs=1e-9)
                    checked += 1
    assert checked == 2 * 6 * 9 * len(regions)


def test_undefined_values_are_left_out_of_the_mean(full_store: Path, full_report: Path) -> None:
    truth = StoreTruth(full_store)
    n_null = truth.query(
        "SELECT COUNT(*) FROM metrics WHERE region = 'class:glass' AND value IS NULL"
    )[0][0]
    assert n_null > 0  # frame 0 has no glass
    html = html_tables(full_report / "report.html")
    row = html["breakdown-class--exact-abs-rel"].rows[0]
    glass = truth.values(
        subject="pseudo_label",
        method="baseline",
        space="-",
        gt="exact",
        metric="abs_rel",
        region="class:glass",
    )
    assert len(glass) == 5
    assert row[html["breakdown-class--exact-abs-rel"].column("glass")].value == pytest.approx(
        sum(glass) / 5
    )


def test_paper_rows_are_the_papers_and_ours_are_the_store(
    full_store: Path, full_report: Path
) -> None:
    html = html_tables(full_report / "report.html")
    truth = StoreTruth(full_store)
    for tid, paper, subject in (
        ("paper-pseudo-label", PAPER_PSEUDO_LABELS, "pseudo_label"),
        ("paper-student", PAPER_STUDENTS, "student"),
    ):
        t = html[tid]
        assert t.header[:2] == ["source", "method"]
        sources = {r[0].text for r in t.rows}
        assert sources == {"paper (real KITTI)", "ours (synthetic)"}
        for row in t.rows:
            method = row[1].text
            for i, h in enumerate(t.header[2:], start=2):
                metric = METRIC_COLUMNS[h]
                if row[0].text == "paper (real KITTI)":
                    assert row[i].value == paper[method][metric]
                elif row[i].text == "not run":
                    assert row[i].value is None
                else:
                    space = "-" if (subject == "pseudo_label" and method == "baseline") else "depth"
                    mean = truth.mean(
                        subject=subject, method=method, space=space, gt="lidar_raw", metric=metric
                    )
                    assert row[i].value == pytest.approx(mean, abs=1e-12)


def test_breakdown_points_follow_their_definition(full_store: Path, full_report: Path) -> None:
    html = html_tables(full_report / "report.html")
    truth = StoreTruth(full_store)
    table = html["breakdown-points"]
    base = truth.mean(
        subject="pseudo_label", method="baseline", space="-", gt="exact", metric="abs_rel"
    )
    rates = [0.0, 0.1, 0.3, 0.6]
    seen = 0
    for row in table.rows:
        method, space, model = row[0].text, row[1].text, row[2].text
        means = [
            truth.mean(
                subject="pseudo_label",
                method=method,
                space=space,
                gt="exact",
                metric="abs_rel",
                setting=("none", 0.0) if r == 0 else (model, r),
            )
            for r in rates
        ]
        expected = next(
            (r for r, m in zip(rates[1:], means[1:]) if m > base or m > 2 * means[0]), None
        )
        text = row[3].text
        assert text == ("none up to 60 %" if expected is None else f"{100 * expected:g} %"), (
            method,
            space,
        )
        assert row[5].value == pytest.approx(means[0]) and row[6].value == pytest.approx(means[-1])
        seen += 1
    assert seen == 8
    # The factory's mse grows fastest: it must break down, masked_ransac must not.
    by = {(r[0].text, r[1].text): r[3].text for r in table.rows}
    assert by[("mse", "depth")] == "30 %" and by[("masked_ransac", "depth")].startswith("none")


def test_fit_error_table_is_the_median_of_stored_fits(full_store: Path, full_report: Path) -> None:
    html = html_tables(full_report / "report.html")
    truth = StoreTruth(full_store)
    t = html["fit-error-table"]
    for row in t.rows:
        method, space, model, rate = (
            row[0].text,
            row[1].text,
            row[2].text,
            float(row[3].text.split()[0]) / 100,
        )
        fits = truth.query(
            "SELECT scale, true_scale, shift, true_shift FROM calibrations WHERE method=? AND space=? AND "
            "outlier_model=? AND abs(outlier_rate - ?) < 1e-9 AND status != 'failed'",
            (method, space, model, rate),
        )
        scale = sorted(abs(s / ts - 1) for s, ts, _, _ in fits)  # type: ignore[operator]
        mid = len(scale) // 2
        median = scale[mid] if len(scale) % 2 else (scale[mid - 1] + scale[mid]) / 2
        assert row[4].value == pytest.approx(median, abs=1e-12)
        assert int(row[6].text) == len(fits)


def test_run_facts_equal_the_store(full_store: Path, full_report: Path) -> None:
    html = html_tables(full_report / "report.html")
    truth = StoreTruth(full_store)
    timings = {r[1].text: r[3].value for r in html["stage-timings"].rows}
    for stage, wall in truth.query("SELECT stage, wall_s FROM stage_timings"):
        assert timings[stage] == wall
    frames = {(r[0].text, r[1].text): int(r[2].text) for r in html["frames"].rows}
    assert frames == {
        (d, s): n
        for d, s, n in truth.query("SELECT dataset, split, COUNT(*) FROM frames GROUP BY 1, 2")
    }
    facts = {r[0].text: r[1].text for r in html[_anchor("run", "20261213T000000Z-test00")].rows}
    assert facts["env: commit"] == "abc1234"
    assert facts["env: mitsuba variant"] == "scalar_rgb"
    assert facts["seeds"] == "recipes[0].seed = 7"
    assert facts["suite"].startswith("test-suite")


def test_extra_metrics_on_request(tmp_path: Path) -> None:
    from rsd.report import build_report

    store = make_results_store(tmp_path / "r", outlier_models=(), artifact_frames=0, students=())
    out = build_report(store, tmp_path / "out", metrics=["sq_rel", "abs_rel"])
    table = html_tables(out / "report.html")["pseudo-labels-table-exact-none-0-0"]
    assert table.header == ["method", "space", "frames", "SqRel ↓", "AbsRel ↓"]
    truth = StoreTruth(store)
    for row in table.rows:
        mean = truth.mean(
            subject="pseudo_label",
            method=row[0].text,
            space=row[1].text,
            gt="exact",
            metric="sq_rel",
        )
        assert row[3].value == pytest.approx(mean)


def test_comparison_of_two_runs_shows_the_differences(tmp_path: Path) -> None:
    from rsd.report import build_report

    a = make_results_store(tmp_path / "a", outlier_models=(), artifact_frames=0, seed=0)
    b = make_results_store(
        tmp_path / "b", outlier_models=(), artifact_frames=0, seed=1, methods=REPORT_METHODS[:3]
    )
    out = build_report(a, tmp_path / "out", against=b)
    html = html_tables(out / "report.html")
    t = html["comparison-pseudo-label"]
    ta, tb = StoreTruth(a), StoreTruth(b)
    label_to_metric = METRIC_COLUMNS
    compared = only_one = 0
    for row in t.rows:
        method, space, metric = row[0].text, row[1].text, label_to_metric[row[2].text]
        ma = ta.mean(subject="pseudo_label", method=method, space=space, gt="exact", metric=metric)
        assert row[3].value == pytest.approx(ma, abs=1e-12)
        if method in REPORT_METHODS[:3]:
            mb = tb.mean(
                subject="pseudo_label", method=method, space=space, gt="exact", metric=metric
            )
            assert row[4].value == pytest.approx(mb, abs=1e-12)
            assert row[5].value == pytest.approx(ma - mb, abs=1e-12)
            compared += 1
        else:
            assert row[5].text == "only in one run"
            only_one += 1
    assert compared and only_one
    text = (out / "report.md").read_text()
    assert "Comparison with `b`" in text
    assert "Pseudo-labels only in this run: ransac (depth)" in text
    assert math.isfinite(compared)


def test_students_table_names_each_students_training_precision(
    tmp_path: Path, full_report: Path
) -> None:
    from rsd.report.sections.students import training_precision

    md = (full_report / "report.md").read_text()
    header = next(ln for ln in md.splitlines() if ln.startswith("| student | label source"))
    assert "| preset | precision | status |" in header
    (tmp_path / "bf16").mkdir()
    (tmp_path / "bf16" / "config.json").write_text('{"train": {"precision": "bf16"}}')
    (tmp_path / "old").mkdir()  # written before the setting existed: float32
    (tmp_path / "old" / "config.json").write_text('{"train": {"epochs": 8}}')
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "config.json").write_text("{not json")
    assert training_precision(tmp_path / "bf16") == "bf16"
    assert training_precision(tmp_path / "old") == "fp32"
    assert training_precision(tmp_path / "broken") == "–"
    assert training_precision(tmp_path / "missing") == "–"
    assert training_precision(None) == "–"
