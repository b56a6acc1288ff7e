"""``rsd info`` and ``rsd bench list`` answer without importing the heavy stack or planning suites."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("torch", "ray", "transformers", "mitsuba", "drjit", "trimesh")


def _imports_after(argv: list[str]) -> tuple[list[str], str]:
    code = (
        "import sys, contextlib, io\n"
        "from rsd.cli import main\n"
        "out = io.StringIO()\n"
        "with contextlib.redirect_stdout(out):\n"
        f"    rc = main({argv!r})\n"
        f"print(rc, [m for m in {HEAVY!r} if m in sys.modules])\n"
        "print(out.getvalue())\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True
    )
    first, _, rest = done.stdout.partition("\n")
    return ast.literal_eval(first.split(" ", 1)[1]), rest


def test_info_imports_nothing_heavy_by_default() -> None:
    heavy, out = _imports_after(["info"])
    assert heavy == []
    assert "numpy" in out and "torch" in out  # versions from package metadata


def test_bench_list_does_not_plan_or_import_heavy_modules() -> None:
    heavy, out = _imports_after(["bench", "list"])
    assert heavy == []
    assert "quick" in out and "standard" in out


def test_bench_list_agrees_with_the_validated_suites() -> None:
    from rsd.bench.suite import SUITES_DIR, list_suites, load_suite
    from rsd.commands.bench import _SUITES_DIR, describe_suite_file

    assert _SUITES_DIR == SUITES_DIR
    for name in list_suites():
        suite = load_suite(name)
        light = describe_suite_file(SUITES_DIR / f"{name}.toml")
        assert (light["frames"], light["res"]) == (
            len(suite.frames()),
            f"{suite.width}x{suite.height}",
        )


def test_a_closed_output_pipe_ends_quietly() -> None:
    # `rsd bench list | head -1`: the reader has gone when rsd writes; no error, no traceback.
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        done = subprocess.run(
            [sys.executable, "-m", "rsd", "bench", "list"], stdout=write_end,
            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)},
            cwd=ROOT, check=False,
        )  # fmt: skip
    finally:
        os.close(write_end)
    assert done.returncode == 141, done.stderr
    assert done.stderr == ""
