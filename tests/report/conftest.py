"""Stores and reports shared by the report tests (built once per module: building takes seconds)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rsd.report import build_report
from tests.factories import make_results_store


@pytest.fixture(scope="package")
def full_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every section populated: 2 ground truths, an outlier sweep, students, artifacts, one failed frame."""
    return make_results_store(tmp_path_factory.mktemp("full") / "results", failed_frames=(4,))


@pytest.fixture(scope="package")
def full_report(full_store: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_report(full_store, tmp_path_factory.mktemp("full-report") / "report")
