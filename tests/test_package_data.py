"""Suites and recipes are package data: a wheel holds them, so `rsd bench list` works anywhere."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from rsd.bench.suite import SUITES_DIR, list_suites
from rsd.scene import RECIPE_DIR, list_recipes

ROOT = Path(__file__).resolve().parents[1]


def test_suites_and_recipes_live_in_the_package() -> None:
    import rsd

    package = Path(rsd.__file__).resolve().parent
    assert SUITES_DIR.is_relative_to(package) and RECIPE_DIR.is_relative_to(package)
    assert {"quick", "standard", "outlier-sweep", "paper", "paper-repro"} <= set(list_suites())
    assert {"urban", "residential", "highway"} <= set(list_recipes())


def _build_wheel(tmp_path: Path) -> Path:
    """``pip wheel`` of a copy of the checkout (an in-place build would leave build/ and
    *.egg-info in it); returns the wheel."""
    import shutil

    src = tmp_path / "src"
    shutil.copytree(ROOT / "rsd", src / "rsd", ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    pip_wheel = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
    subprocess.run(
        [*pip_wheel, "-w", str(tmp_path / "dist"), str(src)],
        check=True,
        timeout=600,
    )
    (wheel,) = (tmp_path / "dist").glob("rsd-*.whl")
    return wheel


@pytest.mark.slow
def test_the_wheel_carries_them(tmp_path: Path) -> None:
    wheel = _build_wheel(tmp_path)
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {
        "rsd/data/suites/quick.toml",
        "rsd/data/recipes/urban.toml",
        "rsd/results/schema.sql",
    } <= names


@pytest.mark.slow
def test_the_installed_wheel_lists_and_runs_suites_from_an_empty_directory(tmp_path: Path) -> None:
    """A wheel installed outside the checkout finds its suites and runs quick from an empty folder."""
    import os

    wheel = _build_wheel(tmp_path)
    site = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "-q",
            "--target",
            str(site),
            str(wheel),
        ],
        check=True,
        timeout=600,
    )
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "RSD_BENCH_COSTS": "0"}

    def rsd(*args: str) -> str:
        done = subprocess.run(
            [sys.executable, "-m", "rsd", *args],
            cwd=empty,
            env=env,
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert done.returncode == 0, done.stderr
        return done.stdout

    where = subprocess.run(
        [sys.executable, "-c", "import rsd; print(rsd.__file__)"],
        cwd=empty,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert Path(where.strip()).is_relative_to(site)  # the installed copy, not the checkout
    listed = rsd("bench", "list")
    for suite in ("quick", "standard", "outlier-sweep", "paper"):
        assert suite in listed
    # The packaged quick suite by name (its recipes too come from the wheel), as a newcomer runs it.
    rsd("bench", "run", "quick", "--out", "runs/quick")
    report = empty / "runs" / "quick" / "report"
    assert (report / "report.md").is_file() and (report / "report.html").is_file()
    assert "Reproduction verdict" in (report / "report.md").read_text(encoding="utf-8")
