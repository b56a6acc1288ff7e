"""Environment facts recorded with every measurement: one key set for ``rsd info``, the bench
runner (``runs.env_json``) and the perf scripts in ``bench/``.

:func:`environment` returns the keys of :data:`KEYS` always, plus those of :data:`FULL_KEYS`
with ``full=True``::

    rsd, python, platform, machine, cpu, cpu_count, host, python_executable, commit, load,
    numpy, scipy, scikit-learn, mitsuba, drjit, torch, ray, transformers     (always)
    mitsuba variant, variant reason, llvm, libllvm path, torch device, torch threads   (full)

Without ``full`` nothing heavy is imported: package versions come from their installed metadata,
so the call takes milliseconds (one ``git`` call at most). With ``full`` Mitsuba (through
:mod:`rsd.render.variant`) and torch are imported to report the variant, LLVM, device and threads.

``commit`` is the git commit of the checkout rsd is imported from, with ``+dirty`` when
``rsd/``, ``bench/`` or ``scenes/`` have uncommitted changes, or ``unknown`` outside a git
checkout (an installed wheel). ``load`` is the 1, 5 and 15 minute load average: above
``cpu_count``, other work shared the machine while it was measured.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import platform
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rsd import __version__

__all__ = [
    "FULL_KEYS", "KEYS", "PACKAGES", "environment", "full_facts", "full_facts_later", "git_commit", "load_average",
    "recorded_full_facts",
]  # fmt: skip

#: Distributions whose versions are recorded (``"not installed"`` when absent).
PACKAGES: tuple[str, ...] = (
    "numpy",
    "scipy",
    "scikit-learn",
    "mitsuba",
    "drjit",
    "torch",
    "ray",
    "transformers",
)

#: Keys :func:`environment` always returns, in order.
KEYS: tuple[str, ...] = (
    "rsd", "python", "platform", "machine", "cpu", "cpu_count", "host", "python_executable",
    "commit", "load", *PACKAGES,
)  # fmt: skip

#: Keys ``environment(full=True)`` adds (imports Mitsuba and torch).
FULL_KEYS: tuple[str, ...] = (
    "mitsuba variant", "variant reason", "llvm", "libllvm path", "torch device", "torch threads",
)  # fmt: skip

_NOT_INSTALLED = "not installed"


def git_commit(path: str | Path | None = None) -> str:
    """The git commit of the checkout holding ``path`` (default: this package), ``+dirty`` when
    ``rsd/``, ``bench/`` or ``scenes/`` have uncommitted changes; ``"unknown"`` outside git."""
    cwd = Path(path) if path is not None else Path(__file__).resolve().parent

    def git(*args: str) -> str:
        out = subprocess.run(
            ["git", *args], cwd=cwd, capture_output=True, text=True, timeout=5, check=False
        )
        return out.stdout.strip() if out.returncode == 0 else ""

    try:
        commit = git("rev-parse", "HEAD")
        if not commit:
            return "unknown"
        dirty = git("status", "--porcelain", "--", ":/rsd", ":/bench", ":/scenes")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load average (``[nan, nan, nan]`` where the OS has none)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return [float("nan")] * 3


def _cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux), else :func:`platform.processor`."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _installed(distribution: str) -> str:
    """The installed version from package metadata (no import), or ``"not installed"``."""
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return _NOT_INSTALLED


def full_facts() -> dict[str, str]:
    """The :data:`FULL_KEYS` facts: imports Mitsuba (variant, LLVM) and torch (device, threads)."""
    facts = dict.fromkeys(FULL_KEYS, "unknown")
    try:
        # Before anything imports drjit: point it at the newest libLLVM (an old one aborts).
        from rsd.render.variant import describe_variant, prepare_llvm

        prepare_llvm()
        facts.update(describe_variant())
    except ImportError:
        facts["mitsuba variant"] = "unknown (rsd.render not available)"
    try:
        torch: Any = importlib.import_module("torch")
    except ImportError:
        facts["torch device"] = facts["torch threads"] = _NOT_INSTALLED
    else:
        facts["torch device"] = "cuda" if torch.cuda.is_available() else "cpu"
        facts["torch threads"] = str(torch.get_num_threads())
    return facts


def environment(*, full: bool = False) -> dict[str, Any]:
    """Facts about this machine and installation, keyed as :data:`KEYS` (and :data:`FULL_KEYS`).

    Parameters
    ----------
    full : bool
        Also import Mitsuba and torch for the variant, LLVM, torch device and threads (seconds).

    Returns
    -------
    dict
        Strings, except ``cpu_count`` (int) and ``load`` (three floats).
    """
    facts: dict[str, Any] = {
        "rsd": __version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "host": platform.node(),
        "python_executable": sys.executable,
        "commit": git_commit(),
        "load": load_average(),
    }
    facts.update({name: _installed(name) for name in PACKAGES})
    if full:
        facts.update(full_facts())
    return facts


def recorded_full_facts() -> dict[str, str]:
    """:func:`full_facts`, or, when they cannot be had, each recorded as ``unknown (the error)``."""
    try:
        return full_facts()
    except Exception as exc:
        return dict.fromkeys(FULL_KEYS, f"unknown ({type(exc).__name__}: {exc})")


def full_facts_later() -> Callable[[], dict[str, Any]]:
    """Start collecting the Mitsuba and torch facts (:data:`rsd.provenance.FULL_KEYS`: seconds of
    imports) in a thread, so that the first tasks do not wait for them; the returned function
    waits for the facts and gives them. The thread ends before anything forks (the report's
    figure children), because the run waits for it before the report."""
    facts: dict[str, Any] = {}

    def collect() -> None:
        facts.update(recorded_full_facts())

    thread = threading.Thread(target=collect, name="rsd-environment-facts", daemon=True)
    thread.start()

    def result() -> dict[str, Any]:
        thread.join()
        return dict(facts)

    return result
