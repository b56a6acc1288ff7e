"""The HTML report is self-contained and renders in a browser; the output is reproducible."""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rsd.report import build_report

CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None
)


def test_html_has_no_external_references(full_report: Path) -> None:
    page = (full_report / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"https?://", page)
    assert not re.search(r"<(script|link|iframe|object|embed)\b", page, re.I)
    assert "@import" not in page and "url(" not in page
    refs = re.findall(r'\b(?:src|href)\s*=\s*"([^"]*)"', page)
    assert refs, "expected embedded figures and in-page links"
    for ref in refs:
        assert ref.startswith(("data:image/png;base64,", "data:image/jpeg;base64,", "#")), ref[:60]
    all_ids = re.findall(r'\bid="([^"]+)"', page)
    assert len(all_ids) == len(set(all_ids)), "duplicate element ids"
    ids = set(all_ids)
    for ref in refs:
        if ref.startswith("#"):
            assert ref[1:] in ids, f"dangling anchor {ref}"
    assert page.count("data:image/png;base64,") == 3  # stress, fit error, error vs distance
    assert page.count("data:image/jpeg;base64,") == 3  # 3 panels


def test_markdown_references_figures_relatively(full_report: Path) -> None:
    text = (full_report / "report.md").read_text(encoding="utf-8")
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    links = re.findall(r"\]\((figures/[^)]+)\)", text)
    assert len(images) == 6
    for ref in {*images, *links}:
        assert not ref.startswith(("/", "http")), ref
        assert (full_report / ref).is_file(), ref
    svgs = sorted(p.name for p in (full_report / "figures").glob("*.svg"))
    assert svgs == ["error-vs-distance.svg", "fit-error.svg", "outlier-stress.svg"]


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_rebuilding_gives_identical_bytes_and_drops_stale_figures(
    full_store: Path, full_report: Path, tmp_path: Path
) -> None:
    stale = tmp_path / "again" / "figures" / "old-figure.png"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"a figure an earlier report had")
    (stale.parent / ".rsd-figures.json").write_text(
        '["old-figure.png"]'
    )  # ... and listed as its own
    again = build_report(full_store, tmp_path / "again")
    assert not stale.exists()
    assert _digest(again) == _digest(full_report)
    svg = (again / "figures" / "outlier-stress.svg").read_text()
    assert "<dc:date>" not in svg and "Matplotlib v" not in svg


def _chromium(url: str, tmp_path: Path, shot: Path) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'chromium-profile'}",
        f"--screenshot={shot}",
        "--window-size=1280,2000",
        "--enable-logging=stderr",
        "--v=0",
        url,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)


def _page_errors(stderr: str) -> list[str]:
    """Console messages and failed loads of the page (Chromium's own D-Bus noise is ignored)."""
    return [
        ln
        for ln in stderr.splitlines()
        if ":CONSOLE" in ln
        or "Uncaught" in ln
        or "net::ERR" in ln
        or "Failed to load resource" in ln
    ]


@pytest.mark.skipif(
    CHROMIUM is None, reason="chromium not installed (.ci/system-deps installs Debian's chromium)"
)
def test_chromium_renders_the_report_without_console_errors(
    full_report: Path, tmp_path: Path
) -> None:
    shot = tmp_path / "shot.png"
    proc = _chromium((full_report / "report.html").resolve().as_uri(), tmp_path, shot)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert _page_errors(proc.stderr) == []
    with Image.open(shot) as im:
        pixels = np.asarray(im.convert("RGB"), dtype=np.float64)
    assert pixels.shape[:2] == (2000, 1280)
    non_white = (pixels < 235).any(axis=2).mean()
    assert non_white > 0.03, f"page looks blank: {non_white:.4f} of pixels are not white"
    assert pixels.std() > 20


@pytest.mark.skipif(
    CHROMIUM is None, reason="chromium not installed (.ci/system-deps installs Debian's chromium)"
)
def test_console_check_catches_a_broken_page(tmp_path: Path) -> None:
    # The console scan must be able to fail: a page with a script error is caught.
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><p>x</p><script>undefinedFunction();</script></body></html>")
    proc = _chromium(bad.resolve().as_uri(), tmp_path, tmp_path / "bad.png")
    assert any("Uncaught" in ln for ln in _page_errors(proc.stderr))
