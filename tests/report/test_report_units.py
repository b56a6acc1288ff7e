"""Known answers for the report's pieces: intervals, breakdown points, frame choice, the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsd.cli import main
from rsd.metrics import aggregate
from rsd.report.panels import choose_frames
from rsd.report.stats import Summary, summarize
from rsd.report.stress import breakdown_point, stress_curves
from tests.factories import make_results_store


def test_summarize_is_rsd_metrics_aggregate_on_the_defined_values() -> None:
    values = [0.1, None, 0.3, 0.2, 0.25, None, 0.15]
    s = summarize(values)
    assert s is not None
    defined = [v for v in values if v is not None]
    agg = aggregate([{"abs_rel": v, "n_valid": 1} for v in defined], keys=("abs_rel",))
    assert s.mean == pytest.approx(np.mean(defined)) == pytest.approx(agg["abs_rel"])
    assert (s.low, s.high) == pytest.approx(agg["abs_rel_ci"])
    assert s.n == 5 and s.n_undefined == 2
    assert s.low < s.mean < s.high
    assert summarize(values) == s  # seeded: the same interval every time
    assert summarize(values, seed=1) != s


def test_summarize_edge_cases() -> None:
    assert summarize([]) is None
    assert summarize([None, None]) is None
    assert summarize([0.4]) == Summary(0.4, 0.4, 0.4, 1, 0)
    same = summarize([0.2] * 10)
    assert same is not None and same.low == same.high == pytest.approx(0.2)


def test_breakdown_point_rules() -> None:
    rates = [0.0, 0.1, 0.2, 0.4]
    # Crosses the baseline (0.17) at 20 % before doubling its clean error.
    assert breakdown_point(rates, [0.10, 0.15, 0.18, 0.30], [0.17] * 4, metric="abs_rel") == (
        0.2,
        "worse than baseline",
    )
    # Doubles its clean error (0.05 -> 0.11) at 40 % while still better than the baseline.
    assert breakdown_point(rates, [0.05, 0.06, 0.08, 0.11], [0.17] * 4, metric="abs_rel") == (
        0.4,
        "2× its 0 % error",
    )
    # Never breaks down within the sweep.
    assert breakdown_point(rates, [0.10, 0.11, 0.12, 0.13], [0.17] * 4, metric="abs_rel") == (
        None,
        "",
    )
    # δ1 is higher-is-better: the error is 1 − δ1 (0.1 -> 0.25 is more than doubled at 40 %).
    assert breakdown_point(rates, [0.90, 0.88, 0.85, 0.75], [0.70] * 4, metric="d1") == (
        0.4,
        "2× its 0 % error",
    )
    # Without a 0 % point there is no reference.
    assert breakdown_point([0.1, 0.2], [0.1, 0.5], [0.17, 0.17], metric="abs_rel") == (None, "")


def test_stress_curves_take_the_clean_point_and_the_baseline_from_the_clean_setting() -> None:
    def s(v: float) -> Summary:
        return Summary(v, v, v, 3)

    sums = {
        ("baseline", "-", "none", 0.0): s(0.17),
        ("mse", "depth", "none", 0.0): s(0.12),
        ("mse", "depth", "uniform", 0.1): s(0.15),
        ("mse", "depth", "uniform", 0.3): s(0.2),
    }
    (curve,) = stress_curves(sums, metric="abs_rel")
    assert curve.rates == (0.0, 0.1, 0.3)
    assert curve.baseline == (0.17, 0.17, 0.17)
    assert (curve.breakdown, curve.reason) == (0.3, "worse than baseline")


def test_choose_frames_best_median_worst() -> None:
    values = {"a": 0.3, "b": 0.1, "c": 0.2, "d": 0.5, "e": 0.4}
    picks = choose_frames(values, metric="abs_rel")
    assert [(p.role, p.frame_id) for p in picks] == [("best", "b"), ("median", "a"), ("worst", "d")]
    picks = choose_frames(values, metric="d1")  # higher is better
    assert [(p.role, p.frame_id) for p in picks] == [("best", "d"), ("median", "a"), ("worst", "b")]
    assert [p.role for p in choose_frames({"only": 0.2}, metric="abs_rel")] == ["best"]
    assert choose_frames({}, metric="abs_rel") == []


def test_cli_builds_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = make_results_store(tmp_path / "r", outlier_models=(), artifact_frames=0, students=())
    assert main(["report", str(store), "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "report.md").is_file() and (
        tmp_path / "rep" / "report.html"
    ).is_file()
    assert "report.html" in capsys.readouterr().out
    assert (
        main(["report", str(store), "--out", str(tmp_path / "rep2"), "--metrics", "abs_rel,bogus"])
        == 2
    )
    assert "unknown value 'bogus'" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "results.sqlite" in capsys.readouterr().err


def test_cli_help_has_an_example(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["report", "--help"])
    out = capsys.readouterr().out
    assert "--against" in out and "example:" in out


def test_choose_frames_ranks_all_frames_and_shows_those_with_images() -> None:
    # Ten frames (ranked j0 best .. j9 worst), images for three of them only.
    values = {f"j{i}": 0.1 + 0.01 * i for i in range(10)}
    picks = choose_frames(values, metric="abs_rel", available={"j3", "j5", "j7"})
    assert [(p.role, p.frame_id, p.rank, p.of) for p in picks] == [
        ("best", "j3", 4, 10),
        ("median", "j5", 6, 10),
        ("worst", "j7", 8, 10),
    ]
    # Before, the values were restricted to the frames with images: no rank among all frames.
    two = choose_frames(values, metric="abs_rel", available={"j0", "j9"})
    assert [(p.role, p.frame_id) for p in two] == [("best", "j0"), ("worst", "j9")]
    assert choose_frames(values, metric="abs_rel", available=set()) == []
    assert [p.role for p in choose_frames({"a": 0.1, "b": 0.2}, metric="abs_rel")] == [
        "best",
        "worst",
    ]
