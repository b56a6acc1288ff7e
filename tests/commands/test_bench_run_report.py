"""``rsd bench run`` chains run → report: it hands rsd.report's builder to the runner, which does
not import rsd.report itself (tests/test_import_direction.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from rsd.cli import main


def _capture_run_suite(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    import rsd.bench.runner as runner

    seen: dict[str, Any] = {}

    class Done:
        status = "done"

        def format(self) -> str:
            return "ok"

    def fake_run_suite(suite: Any, results: Path, **kwargs: Any) -> Done:
        seen.clear()
        seen.update(kwargs)
        return Done()

    monkeypatch.setattr(runner, "run_suite", fake_run_suite)
    return seen


def test_bench_run_passes_the_report_builder_and_no_report_drops_it(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from rsd.report import build_report

    seen = _capture_run_suite(monkeypatch)
    monkeypatch.chdir(tmp_path)
    assert main(["bench", "run", "quick"]) == 0
    assert seen["report"] is build_report
    assert main(["bench", "run", "quick", "--no-report"]) == 0
    assert seen["report"] is None
