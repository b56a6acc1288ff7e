"""The run facts show what the LiDAR ground truths are (density, artefact rates)."""

from __future__ import annotations

import json
from pathlib import Path

from rsd.report import build_report
from tests.factories import make_results_store


def test_run_facts_show_the_lidar_artefact_rates(tmp_path: Path) -> None:
    store = make_results_store(tmp_path / "r", outlier_models=(), artifact_frames=2)
    for k, folder in enumerate(sorted((store / "artifacts").iterdir())):
        entry = {
            "density_garg": 0.06 + 0.02 * k,
            "density_full": 0.04,
            "edge_errors": {"share": 0.2, "points": 50},
            "artefacts": {"bleeding": 0.01, "through_glass": 0.1 + 0.1 * k, "dropouts": 0.12},
        }
        (folder / "lidar.json").write_text(json.dumps({"raw": entry}), encoding="utf-8")
    text = (build_report(store, tmp_path / "out") / "report.md").read_text(encoding="utf-8")
    facts = text[text.index("Run facts") :]
    assert "bleeding" in facts and "through glass" in facts and "dropouts" in facts
    row = next(line for line in facts.splitlines() if line.startswith("| raw"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[:8] == ["raw", "2", "7.0 %", "4.0 %", "1.0 %", "15.0 %", "12.0 %", "20.0 %"]


def test_run_facts_without_lidar_metadata_have_no_lidar_table(tmp_path: Path) -> None:
    store = make_results_store(tmp_path / "r", outlier_models=(), artifact_frames=2)
    text = (build_report(store, tmp_path / "out") / "report.md").read_text(encoding="utf-8")
    assert "What the LiDAR columns measure" not in text
