"""Exports (CSV + LaTeX of every table, report.tex, --format), the figure cache and the figure style."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest

from rsd._validate import RsdInputError
from rsd.cli import main
from rsd.report import build_report
from rsd.report import figures as figs
from rsd.report.stress import FitError
from tests.report.report_parsing import html_tables


def test_every_table_is_exported_as_csv_and_booktabs_latex(full_report: Path) -> None:
    tables = {
        k: t
        for k, t in html_tables(full_report / "report.html").items()
        if not k.startswith("_anon")
    }
    assert "verdict" in tables and "pseudo-labels-table-exact-none-0-0" in tables
    for anchor, table in tables.items():
        rows = list(
            csv.reader(
                io.StringIO((full_report / "tables" / f"{anchor}.csv").read_text(encoding="utf-8"))
            )
        )
        header, body = rows[0], rows[1:]
        assert len(body) == len(table.rows), anchor
        for i, h in enumerate(table.header):
            col = header.index(h)
            values = [r[i].value for r in table.rows]
            if any(v is not None for v in values):  # the full-precision number beside the text
                got = [float(r[col + 1]) if r[col + 1] else None for r in body]
                assert got == values, (anchor, h)
        tex = (full_report / "tables" / f"{anchor}.tex").read_text(encoding="utf-8")
        assert tex.count(r"\toprule") == tex.count(r"\midrule") == tex.count(r"\bottomrule") == 1
        assert rf"\label{{tab:{anchor}}}" in tex
        assert tex.count(r" \\") == len(table.rows) + 1
        assert "%" not in tex.replace(r"\%", "")  # every percent sign escaped


def test_format_latex_writes_report_tex_and_only_the_asked_documents(
    full_store: Path, tmp_path: Path
) -> None:
    out = build_report(full_store, tmp_path / "tex", formats="latex")
    assert not (out / "report.md").exists() and not (out / "report.html").exists()
    tex = (out / "report.tex").read_text(encoding="utf-8")
    assert tex.startswith(r"\documentclass") and tex.rstrip().endswith(r"\end{document}")
    assert r"\usepackage{booktabs,graphicx}" in tex
    for name in [
        ln.split("{", 1)[1].rstrip("}") for ln in tex.splitlines() if ln.startswith(r"\input{")
    ]:
        assert (out / name).is_file(), name
    for ln in tex.splitlines():
        if ln.startswith(r"\includegraphics"):
            assert (out / ln.split("{")[-1].rstrip("}")).is_file(), ln
    with pytest.raises(RsdInputError, match="formats"):
        build_report(full_store, tmp_path / "bad", formats="md,pdf")


def test_cli_format_option(
    full_store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(
            ["report", str(full_store), "--out", str(tmp_path / "cli"), "--format", "md,html,latex"]
        )
        == 0
    )
    for name in ("report.md", "details.md", "report.html", "report.tex"):
        assert (tmp_path / "cli" / name).is_file(), name
    assert "report.tex" in capsys.readouterr().out


def test_warm_rebuild_draws_nothing_and_gives_the_same_bytes(
    full_store: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil

    store = tmp_path / "store"  # a copy: this test touches an artifact file
    shutil.copytree(full_store, store)
    full_store = store
    out = build_report(full_store, tmp_path / "warm")
    first = {p.name: p.read_bytes() for p in (out / "figures").iterdir()}
    html = (out / "report.html").read_bytes()

    def refuse(*args: object, **kwargs: object) -> object:
        raise AssertionError("a figure was drawn on a warm rebuild")

    monkeypatch.setattr(figs, "save_figure", refuse)
    monkeypatch.setattr("rsd.report.stats.aggregate", refuse)  # no bootstrap either
    again = build_report(full_store, tmp_path / "warm")
    assert {p.name: p.read_bytes() for p in (again / "figures").iterdir()} == first
    assert (again / "report.html").read_bytes() == html
    # a changed artifact file is a different panel: it is drawn again
    art = next(p for p in (full_store / "artifacts").rglob("pseudo_label*masked_ransac*"))
    art.touch()
    with pytest.raises(AssertionError, match="drawn on a warm rebuild"):
        build_report(full_store, tmp_path / "warm")


def test_each_method_has_its_own_colour_and_marker() -> None:
    methods = [
        "baseline",
        "mse",
        "masked_mse",
        "ransac",
        "masked_ransac",
        "oracle",
        "huber",
        "msac",
        "theil_sen",
        "lo_ransac",
        "masked_huber",
        "masked_msac",
        "masked_theil_sen",
        "masked_lo_ransac",
    ]
    styles = figs.method_styles(methods)
    assert (
        len({s.colour for s in styles.values()})
        == len({s.marker for s in styles.values()})
        == len(methods)
    )
    assert {m for m, s in styles.items() if s.emphasised} == {
        "baseline",
        "mse",
        "masked_mse",
        "ransac",
        "masked_ransac",
        "oracle",
    }
    # the same method keeps its style whatever else is drawn beside it
    assert figs.method_styles(["masked_ransac"])["masked_ransac"] == styles["masked_ransac"]


def test_fit_error_axes_have_one_unit_each() -> None:
    errors = [
        FitError(m, sp, "patches", r, 0.1 + r, 0.01 + r, 5, 0)
        for m in ("mse", "ransac")
        for sp in ("depth", "disparity")
        for r in (0.0, 0.2)
    ]
    fig = figs.calibration_error_figure(errors)
    labels = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]
    assert len(labels) == 3  # scale, shift in depth (m), shift in disparity (1/m)
    for label in labels:
        assert sum(unit in label for unit in ("(no unit)", "(m)", "(1/m)")) == 1, label


def test_student_panel_shows_each_students_prediction(tmp_path: Path) -> None:
    import sqlite3

    import numpy as np

    from tests.factories import make_results_store

    store = make_results_store(tmp_path / "r", outlier_models=(), artifact_frames=1)
    before = build_report(store, tmp_path / "before")
    assert "no student panel" in (before / "report.md").read_text(encoding="utf-8")
    con = sqlite3.connect(store / "results.sqlite")
    frame_id, depth = con.execute(
        "SELECT frame_id, path FROM artifacts WHERE kind = 'depth'"
    ).fetchone()
    exact = np.load(store / depth) if str(depth).endswith(".npy") else None
    shape = exact.shape if exact is not None else (24, 64)
    for source in ("baseline", "masked_ransac"):
        path = store / "artifacts" / f"student-{source}.npy"
        np.save(path, np.full(shape, 10.0 if source == "baseline" else 12.0, dtype=np.float32))
        con.execute(
            "INSERT INTO artifacts (frame_id, kind, outlier_model, outlier_rate, path) VALUES (?,?,?,?,?)",
            (frame_id, f"student:{source}:-", "none", 0.0, str(path.relative_to(store))),
        )
    con.commit()
    con.close()
    out = build_report(store, tmp_path / "after")
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "no student panel" not in md and "figures/student-panel.jpg" in md
    assert (out / "figures" / "student-panel.jpg").is_file()


def test_a_warm_rebuild_does_not_import_matplotlib(full_store: Path, tmp_path: Path) -> None:
    """Every figure cached: a fresh process rebuilds the report without loading matplotlib."""
    import subprocess
    import sys

    out = build_report(full_store, tmp_path / "report")
    code = (
        "import sys\n"
        "from rsd.report import build_report\n"
        f"build_report({str(full_store)!r}, {str(out)!r})\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported on a warm rebuild'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)
