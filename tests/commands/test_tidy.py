"""Tidy outputs: ``make quick`` and ``rsd bench run`` write under runs/ (git-ignored), never into the
committed reports/; ``rsd bench gc`` removes cache entries no results store refers to."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rsd.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _recipe(target: str) -> str:
    text = (ROOT / "Makefile").read_text()
    match = re.search(rf"^{re.escape(target)}:.*\n((?:\t.*\n?)*)", text, re.M)
    assert match, target
    return match.group(1)


def test_make_quick_writes_only_under_runs() -> None:
    assert "reports/" not in _recipe("quick") and "--out runs/quick" in _recipe("quick")
    assert "--out reports/quick" in _recipe("reference-report")
    assert "/runs/" in (ROOT / ".gitignore").read_text().split()


def test_bench_run_puts_the_report_inside_its_results(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import rsd.bench.runner as runner

    seen: dict = {}

    class Done:
        status = "done"

        def format(self) -> str:
            return "ok"

    def fake_run_suite(suite, results, **kwargs):  # type: ignore[no-untyped-def]
        seen.update(results=results, **kwargs)
        return Done()

    monkeypatch.setattr(runner, "run_suite", fake_run_suite)
    monkeypatch.chdir(tmp_path)
    assert main(["bench", "run", "quick"]) == 0
    assert seen["results"] == Path("runs/quick") and seen["report_out"] == Path("runs/quick/report")
    assert main(["bench", "run", "quick", "--out", str(tmp_path / "r")]) == 0
    assert seen["report_out"] == tmp_path / "r" / "report"
    assert (
        main(["bench", "run", "quick", "--results", str(tmp_path / "old")]) == 0
    )  # the old name still works
    assert seen["results"] == tmp_path / "old"
