"""The error-vs-distance figure: AbsRel per curve bin (``bin:`` rows) of every method, the
paper's five with a bootstrap band; a store without bin rows falls back to the stored bands."""

from __future__ import annotations

import sqlite3
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest

from rsd.report import build_report
from rsd.report import figures as figs
from rsd.report.paper import PAPER_SPACE
from rsd.report.stats import summarize
from tests.factories import REPORT_METHODS, make_results_store

OTHERS = ("masked_huber", "masked_msac")


def _drawn(monkeypatch: pytest.MonkeyPatch, store: Path, out: Path) -> list[dict[str, Any]]:
    """The curves the report passes to figs.distance_figure, and the figure is still drawn."""
    calls: list[dict[str, Any]] = []
    real = figs.distance_figure

    def spy(curves: Any, **kw: Any) -> Any:
        calls.append({"curves": {m: list(v) for m, v in curves.items()}, **kw})
        return real(curves, **kw)

    monkeypatch.setattr(figs, "distance_figure", spy)
    monkeypatch.setenv("RSD_REPORT_WORKERS", "1")  # drawn in this process, where the spy records
    build_report(store, out, formats="md")
    assert (out / "figures" / "error-vs-distance.png").is_file()
    return calls


def _direct(store: Path, prefix: str, metric: str, methods: set[str]) -> dict[str, Any]:
    """Mean and bootstrap interval per method and distance region, straight from the store."""
    values: dict[tuple[str, str], list[float | None]] = defaultdict(list)
    with sqlite3.connect(store / "results.sqlite") as conn:
        for method, region, value in conn.execute(
            "SELECT m.method, m.region, m.value FROM metrics m JOIN frames f USING (frame_id) "
            "WHERE f.dataset = 'synthetic' AND m.subject = 'pseudo_label' AND m.gt = 'exact' "
            "AND m.metric = ? AND m.region LIKE ? AND m.outlier_model = 'none' "
            "AND (m.space = ? OR m.method = 'baseline') ORDER BY m.frame_id",
            (metric, prefix + "%", PAPER_SPACE),
        ):
            if method in methods:
                values[(method, region)].append(value)
    out: dict[str, Any] = defaultdict(list)
    for (method, region), vs in values.items():
        s = summarize(vs)
        if s is not None:
            lo, hi = (float(x) for x in region[len(prefix) :].split("-"))
            out[method].append((lo, hi, s))
    return {m: sorted(v, key=lambda p: p[0]) for m, v in out.items()}


def test_the_figure_draws_the_bin_rows_of_every_method(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    methods = (*REPORT_METHODS, *OTHERS)
    store = make_results_store(tmp_path / "r", methods=methods, curve_bins=40, outlier_rates=(0.3,))
    (call,) = _drawn(monkeypatch, store, tmp_path / "report")
    assert call["metric"] == "abs_rel" and call["space"] == PAPER_SPACE
    curves = {m: sorted(v, key=lambda p: p[0]) for m, v in call["curves"].items()}
    assert curves == _direct(store, "bin:", "abs_rel", set(methods))
    assert set(curves) == set(methods)  # the other estimators too (drawn thin)
    lows = [lo for lo, _, _ in curves["masked_ransac"]]
    assert lows == [2.0 * k for k in range(1, 40)]  # bin 0-2 is NULL on every frame: left out
    last = curves["masked_ransac"][-1][2]
    assert last.n == 5 and last.n_undefined == 1  # NULL on frame 0 is left out of the mean
    text = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "against exact depth per 2 m bin of that depth, every method" in text


def test_a_store_without_bin_rows_falls_back_to_the_bands(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = make_results_store(tmp_path / "r", methods=(*REPORT_METHODS, *OTHERS))
    (call,) = _drawn(monkeypatch, store, tmp_path / "report")
    curves = {m: sorted(v, key=lambda p: p[0]) for m, v in call["curves"].items()}
    assert curves == _direct(store, "band:", call["metric"], set(REPORT_METHODS))
    assert {(lo, hi) for lo, hi, _ in curves["mse"]} == {(0, 10), (10, 30), (30, 80)}
    text = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "the store holds no curve bins: bands only" in text


def test_gaps_break_the_line() -> None:
    from rsd.report.stats import Summary

    s = Summary(0.1, 0.05, 0.15, 3)
    pts = figs._with_gaps([(4.0, 6.0, s), (0.0, 2.0, s)])
    assert [p[0] for p in pts] == [1.0, 2.0, 5.0]  # the missing 2-4 m bin is a NaN point
    assert pts[1][1] != pts[1][1]
