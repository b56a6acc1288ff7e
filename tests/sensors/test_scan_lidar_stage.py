"""The bench's sensors stage records densities, artefact rates and edge errors per mode."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from rsd.bench.stages import scan_lidar
from rsd.datasets.rendered import RenderedDrive
from tests.factories import street_caster, write_street_drive


def test_scan_lidar_writes_the_artefact_rates_per_mode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    caster = street_caster(seed=0)
    monkeypatch.setattr(RenderedDrive, "ray_caster", lambda self, frame: caster)
    drive = write_street_drive(tmp_path / "street", n=3, seed=0, width=310, height=94)
    out = tmp_path / "task"
    out.mkdir()
    ctx = SimpleNamespace(
        params={
            "index": 1,
            "seed": 0,
            "modes": ["raw", "annotated"],
            "params": {"window": 5, "azimuth_step_deg": 0.3},
            "preview": True,
            "frame_id": "street/000001",
        },
        out=out,
        input=lambda name: drive,
        artifact_path=lambda relative: relative,
    )
    rows = scan_lidar(ctx)  # type: ignore[arg-type]
    assert [r["kind"] for r in rows["artifacts"]] == ["lidar_raw", "lidar_annotated"]
    meta = json.loads((out / "lidar.json").read_text())
    for mode in ("raw", "annotated"):
        entry = meta[mode]
        depth = np.load(out / f"lidar_{mode}.npy")
        assert entry["density_full"] == pytest.approx(np.mean(depth > 0))
        assert entry["native_shape"] == [375, 1242] and entry["resample"] == "nearest"
        assert set(entry["artefacts"]) == {"bleeding", "through_glass", "dropouts"}
        assert entry["artefacts"]["bleeding"] == pytest.approx(
            entry["parallax_pixels"] / entry["pixels"]
        )
        assert 0 <= entry["edge_errors"]["share"] <= 1 and entry["edge_errors"]["points"] >= 0
    # The 3-frame drive's +-5 window is taken along its trajectory, past the frames it rendered.
    assert meta["annotated"]["frames"] == list(range(-5, 6))
    assert meta["annotated"]["density_full"] > meta["raw"]["density_full"]
