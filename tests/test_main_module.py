"""``python -m rsd`` runs the command line, as the installed ``rsd`` script does."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _python_m_rsd(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "rsd", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120, check=False)  # fmt: skip


def test_python_m_rsd_prints_the_version_and_help(tmp_path: Path) -> None:
    from rsd import __version__

    out = _python_m_rsd("--version", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert __version__ in out.stdout + out.stderr
    helped = _python_m_rsd("--help", cwd=tmp_path)
    assert helped.returncode == 0 and "bench" in helped.stdout and "usage: rsd" in helped.stdout


def test_python_m_rsd_exits_with_the_commands_status(tmp_path: Path) -> None:
    out = _python_m_rsd("report", str(tmp_path / "missing"), cwd=tmp_path)
    assert out.returncode == 2
    assert "rsd report: error:" in out.stderr
