"""The first screen: the verdict table and three findings, every number a direct computation on
the store; the size budgets; the headline tables of the paper's five methods."""

from __future__ import annotations

import shutil
import sqlite3
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rsd.metrics import paired_bootstrap
from rsd.report import build_report
from rsd.report.paper import PAPER_METHODS
from rsd.report.verdict import PAPER_CLAIMS
from tests.factories import REPORT_METHODS, make_results_store
from tests.report.report_parsing import html_tables, markdown_tables, numbers

CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None
)
OTHERS = (
    "masked_huber",
    "masked_lo_ransac",
    "masked_msac",
    "masked_theil_sen",
    "msac",
    "theil_sen",
    "lo_ransac",
    "huber",
)
HTML_BUDGET = 1_500_000  # bytes: the quick report's budget
MD_BUDGET = 40_000


def _absrel(
    store: Path, method: str, space: str | None, subject: str = "pseudo_label"
) -> dict[str, float]:
    """Per-frame AbsRel against exact depth, no outliers; ``space=None``: any space (students)."""
    con = sqlite3.connect(store / "results.sqlite")
    rows = con.execute(
        "SELECT frame_id, value FROM metrics WHERE subject = ? AND method = ? "
        "AND (? IS NULL OR space = ? OR space = '-') "
        "AND gt = 'exact' AND region = 'all' AND metric = 'abs_rel' AND outlier_model = 'none' "
        "AND value IS NOT NULL",
        (subject, method, space, space),
    ).fetchall()
    con.close()
    return dict(rows)


def _paired(a: dict[str, float], b: dict[str, float]):  # type: ignore[no-untyped-def]
    frames = sorted(set(a) & set(b))
    return paired_bootstrap([a[f] for f in frames], [b[f] for f in frames])


@pytest.fixture(scope="module")
def big(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A store shaped like the quick suite's: 13 methods x 2 spaces, 3 ground truths, a sweep."""
    store = make_results_store(
        tmp_path_factory.mktemp("big") / "results",
        methods=(*REPORT_METHODS, *OTHERS),
        n_frames=8,
        gts=("exact", "lidar_annotated", "lidar_raw"),
        outlier_models=("patches",),
        outlier_rates=(0.2, 0.4),
        size=(90, 300),
    )
    return store, build_report(store, tmp_path_factory.mktemp("big-report") / "report")


def test_verdict_cells_equal_a_direct_paired_bootstrap(big: tuple[Path, Path]) -> None:
    store, out = big
    verdict = html_tables(out / "report.html")["verdict"]
    assert [r[0].text for r in verdict.rows] == [c.text for c in PAPER_CLAIMS]
    checked = 0
    for col, space in ((3, "disparity"), (4, "depth")):
        assert verdict.header[col] == f"ours, {space}-space fits"
        base = _absrel(store, "baseline", space)
        pairs = {
            f"{m} beats the baseline": (m, "baseline")
            for m in ("mse", "masked_mse", "ransac", "masked_ransac")
        }
        pairs |= {
            "masked_mse beats mse": ("masked_mse", "mse"),
            "masked_ransac beats ransac": ("masked_ransac", "ransac"),
            "RANSAC ≈ MSE": ("ransac", "mse"),
        }
        for row in verdict.rows:
            cell = row[col]
            if row[0].text == "baseline AbsRel":
                assert numbers(cell.text)[0] == pytest.approx(
                    round(np.mean(list(base.values())), 4), abs=1e-9
                )
            elif row[0].text in pairs:
                a, b = pairs[row[0].text]
                d = _paired(
                    _absrel(store, a, space), base if b == "baseline" else _absrel(store, b, space)
                )
                assert cell.value == d.mean
                assert numbers(cell.text)[:3] == pytest.approx(
                    [round(d.mean, 4), round(d.lo, 4), round(d.hi, 4)], abs=1e-9
                )
                assert f"(n={d.n})" in cell.text
                if row[0].text == "RANSAC ≈ MSE":
                    expected = "PASS" if abs(d.mean) <= 0.005 else "FAIL"
                else:
                    expected = ("PASS" if d.hi < 0 else "FAIL") if d.resolved else "not resolved"
                assert cell.text.startswith(expected), cell.text
                checked += 1
    assert checked == 2 * 7


def test_three_findings_quote_the_direct_intervals(big: tuple[Path, Path]) -> None:
    store, out = big
    text = (out / "report.md").read_text(encoding="utf-8")
    line = next(ln for ln in text.splitlines() if ln.startswith("**Findings**"))
    assert (
        line.count("(1) ") == line.count("(2) ") == line.count("(3) ") == 1 and "(4) " not in line
    )
    base = _absrel(store, "baseline", "disparity")
    diffs = {
        m: _paired(_absrel(store, m, "disparity"), base)
        for m in ("mse", "masked_mse", "ransac", "masked_ransac")
    }
    best = min(diffs, key=lambda m: diffs[m].mean)
    d = diffs[best]
    assert (
        f"`{best}`, changes AbsRel against the baseline by {d.mean:+.4f} [{d.lo:+.4f}, {d.hi:+.4f}]"
        in line
    )
    mask = _paired(
        _absrel(store, "masked_ransac", "disparity"), _absrel(store, "ransac", "disparity")
    )
    assert f"{mask.mean:+.4f} [{mask.lo:+.4f}, {mask.hi:+.4f}] over {mask.n} frames" in line
    student = _paired(
        _absrel(store, "masked_ransac", None, "student"),
        _absrel(store, "baseline", None, "student"),
    )
    assert f"{student.mean:+.4f} [{student.lo:+.4f}, {student.hi:+.4f}]" in line


def test_paired_differences_table_equals_a_direct_computation(big: tuple[Path, Path]) -> None:
    store, out = big
    table = markdown_tables(out / "report.md")["pseudo-labels-paired"]
    assert table.rows
    for row in table.rows:
        name, space = row[0].text, row[1].text
        a, b = (x.strip() for x in name.split("−"))
        d = _paired(_absrel(store, a, space), _absrel(store, b, space))
        assert numbers(row[2].text) == pytest.approx([round(d.mean, 4)], abs=1e-9)
        assert numbers(row[3].text) == pytest.approx([round(d.lo, 4), round(d.hi, 4)], abs=1e-9)
        assert int(row[4].text) == d.n


def test_size_budgets_of_a_quick_shaped_report(big: tuple[Path, Path]) -> None:
    _, out = big
    html, md = (out / "report.html").stat().st_size, (out / "report.md").stat().st_size
    assert html <= HTML_BUDGET, f"report.html is {html} bytes"
    assert md <= MD_BUDGET, f"report.md is {md} bytes"
    assert (out / "details.md").is_file()
    # panels are JPEG at display size, not PNG
    panels = sorted((out / "figures").glob("panel-*"))
    assert panels and all(p.suffix == ".jpg" for p in panels)
    for p in panels:
        with Image.open(p) as im:
            assert im.format == "JPEG" and im.size[0] <= 1600


def test_headline_tables_are_the_papers_five_methods(big: tuple[Path, Path]) -> None:
    _, out = big
    for tables in (html_tables(out / "report.html"), markdown_tables(out / "report.md")):
        head = tables["pseudo-labels-table-exact-none-0-0"]
        assert {r[0].text for r in head.rows} == set(PAPER_METHODS)
        others = tables["pseudo-labels-table-exact-none-0-0-others"]
        assert {r[0].text for r in others.rows} == {"baseline", *OTHERS}
        # no stacked 26-row tables: the long ones are the other estimators' (9 rows x 2 spaces)
        # (two long-format lists stay collapsed in the details: the fitted (s, t) per setting and
        # the other estimators' paired differences)
        long = {
            k: len(t.rows)
            for k, t in tables.items()
            if len(t.rows) > 2 * (len(OTHERS) + 1)
            and k not in ("fit-error-table", "pseudo-labels-paired-others")
        }
        assert not long, long
    md = (out / "report.md").read_text(encoding="utf-8")
    # against LiDAR the tables are in details.md, not stacked in report.md
    assert "pseudo-labels-table-lidar-raw-none-0-0" not in md
    assert "pseudo-labels-table-lidar-raw-none-0-0" in (out / "details.md").read_text(
        encoding="utf-8"
    )


_VERDICT_MARK = (255, 0, 255)  # drawn over the verdict table's bottom-right corner
_FINDINGS_MARK = (0, 255, 255)  # ... and over the end of the findings paragraph


def _first_screen(page: Path, tmp_path: Path, name: str) -> np.ndarray:
    """A 1400x900 headless-Chromium screenshot of a copy of ``page`` in which a script (the report
    itself has none) draws a 16-px square of a marker colour inside the bottom-right corner of the
    verdict table and of the findings paragraph: a marker in the screenshot means that corner is
    on the first screen, without scrolling."""
    probe = tmp_path / f"{name}.html"
    script = (
        "<script>window.addEventListener('load', () => {"
        "const mark = (el, colour) => { const r = el.getBoundingClientRect();"
        "const d = document.createElement('div');"
        "d.style.cssText = `position:absolute;left:${r.right + scrollX - 18}px;top:${r.bottom + scrollY - 18}px;"
        "width:16px;height:16px;background:${colour};z-index:9`; document.body.appendChild(d); };"
        "mark(document.getElementById('verdict'), 'rgb(255,0,255)');"
        "mark([...document.querySelectorAll('p')].find(p => p.textContent.startsWith('Findings')), 'rgb(0,255,255)');"
        "});</script>"
    )
    probe.write_text(
        page.read_text(encoding="utf-8").replace("</body>", script + "</body>"), encoding="utf-8"
    )
    shot = tmp_path / f"{name}.png"
    assert CHROMIUM is not None
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--hide-scrollbars",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / ('profile-' + name)}",
        f"--screenshot={shot}",
        "--window-size=1400,900",
        "--virtual-time-budget=5000",
        probe.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with Image.open(shot) as im:
        return np.asarray(im.convert("RGB"), dtype=np.int16)


def _has(pixels: np.ndarray, colour: tuple[int, int, int]) -> bool:
    return (
        int((np.abs(pixels - np.array(colour)).sum(axis=2) < 30).sum()) >= 100
    )  # most of a 16x16 square


@pytest.mark.skipif(
    CHROMIUM is None, reason="chromium not installed (.ci/system-deps installs Debian's chromium)"
)
def test_verdict_and_findings_are_on_the_first_screen(
    big: tuple[Path, Path], tmp_path: Path
) -> None:
    _, out = big
    pixels = _first_screen(out / "report.html", tmp_path, "first")
    assert pixels.shape[:2] == (900, 1400)
    assert _has(pixels, _VERDICT_MARK), "the verdict table's bottom edge is below the first screen"
    assert _has(pixels, _FINDINGS_MARK), "the findings end below the first screen"


@pytest.mark.skipif(
    CHROMIUM is None, reason="chromium not installed (.ci/system-deps installs Debian's chromium)"
)
def test_first_screen_check_catches_a_verdict_pushed_down(
    big: tuple[Path, Path], tmp_path: Path
) -> None:
    # The check must be able to fail: 1000 px of filler above the verdict push it off the screen.
    _, out = big
    page = tmp_path / "pushed.html"
    text = (out / "report.html").read_text(encoding="utf-8")
    page.write_text(
        text.replace("<nav>", '<div style="height:1000px">filler</div><nav>', 1), encoding="utf-8"
    )
    pixels = _first_screen(page, tmp_path, "pushed")
    assert not _has(pixels, _VERDICT_MARK) and not _has(pixels, _FINDINGS_MARK)
