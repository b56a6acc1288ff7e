"""``rsd render`` end to end on a tiny drive, and its argument errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from rsd.cli import main
from rsd.datasets import RenderedDrive


def test_render_command_writes_a_drive(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "drive"
    argv = [
        "render",
        "--recipe",
        "highway",
        "--seed",
        "1",
        "--frames",
        "2",
        "--size",
        "64x24",
        "--spp",
        "1",
        "--path-length",
        "2",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert "2 frames rendered, 0 reused" in capsys.readouterr().out
    assert RenderedDrive(out).frame_names == ["000000", "000001"]
    assert main(argv) == 0
    assert "0 frames rendered, 2 reused" in capsys.readouterr().out


def test_render_command_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["render", "--recipe", "nowhere", "--out", str(tmp_path)]) == 2
    assert "unknown name 'nowhere'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["render", "--size", "64by24", "--out", str(tmp_path)])
    assert "WIDTHxHEIGHT" in capsys.readouterr().err
