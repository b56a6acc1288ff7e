"""rsd.provenance: one key set of environment facts for ``rsd info``, the runner and bench/ scripts."""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path

import pytest

from rsd.provenance import FULL_KEYS, KEYS, environment, git_commit

ROOT = Path(__file__).resolve().parents[1]


def test_environment_has_exactly_the_documented_keys() -> None:
    env = environment()
    assert tuple(env) == KEYS
    assert isinstance(env["cpu_count"], int) and env["cpu_count"] >= 1
    assert len(env["load"]) == 3 and all(isinstance(v, float) for v in env["load"])
    assert env["numpy"] != "not installed"


def test_commit_is_the_checkouts_or_unknown_outside_git(tmp_path: Path) -> None:
    assert git_commit(tmp_path) == "unknown"
    commit = git_commit(ROOT / "rsd")
    if (ROOT / ".git").exists():
        assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", commit), commit


@pytest.mark.slow
def test_full_environment_adds_the_variant_and_torch_facts() -> None:
    env = environment(full=True)
    assert tuple(env) == KEYS + FULL_KEYS
    assert env["torch device"] in ("cpu", "cuda")


def test_rsd_info_prints_every_key(capsys: pytest.CaptureFixture[str]) -> None:
    from rsd.cli import main

    assert main(["info"]) == 0
    printed = {line.split("  ")[0].strip() for line in capsys.readouterr().out.splitlines()}
    assert printed == set(KEYS)


def test_the_runner_records_the_same_keys(monkeypatch: pytest.MonkeyPatch) -> None:
    import rsd.provenance
    from rsd.bench.runner import collect_env

    monkeypatch.setattr(rsd.provenance, "full_facts", lambda: dict.fromkeys(FULL_KEYS, "x"))
    env = collect_env()
    assert tuple(env) == KEYS + FULL_KEYS
    assert not any(isinstance(v, float) and math.isnan(v) for v in env["load"])


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
    return found


@pytest.mark.parametrize("script", sorted((ROOT / "bench").glob("*.py")), ids=lambda p: p.name)
def test_bench_scripts_import_nothing_from_tests(script: Path) -> None:
    bad = sorted(m for m in _imports(script) if m == "tests" or m.startswith("tests."))
    assert not bad, f"{script.name} imports {bad}; shared fixtures belong in rsd.testing"


@pytest.mark.parametrize("script", sorted((ROOT / "bench").glob("perf_*.py")), ids=lambda p: p.name)
def test_perf_scripts_take_their_environment_from_provenance(script: Path) -> None:
    text = script.read_text(encoding="utf-8")
    assert "rsd.provenance" in _imports(script) and "environment(" in text
    assert "getloadavg" not in text and "rev-parse" not in text, "hand-rolled provenance"
