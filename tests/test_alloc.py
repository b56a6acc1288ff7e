"""The allocator settings (rsd._alloc): applied once per process, off with RSD_MALLOC_TUNING=0."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

_PROBE = (
    "import rsd._alloc as a; first = a.tune_allocator(); print(first, a.tune_allocator() is first)"
)


def _probe(**env: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], env={**os.environ, **env}, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    return out.stdout.strip()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_the_settings_take_effect_once_per_process_on_glibc() -> None:
    assert _probe(RSD_MALLOC_TUNING="") == "True True"


def test_rsd_malloc_tuning_0_keeps_the_c_library_defaults() -> None:
    assert _probe(RSD_MALLOC_TUNING="0") == "False True"


def test_every_task_applies_them(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import rsd.bench.tasks as tasks

    calls: list[int] = []
    monkeypatch.setattr(tasks, "tune_allocator", lambda: bool(calls.append(1)))
    task = tasks.Task("k", "report", "a task", "rsd.no_such_module:fn", {}, {}, cached=False)
    result = tasks.execute_task(tasks.TaskSpec(task, str(tmp_path), str(tmp_path), {}))
    assert calls == [1] and result.status == "failed"  # applied before anything else ran
