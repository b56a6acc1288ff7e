"""Mitsuba variant selection: ``cuda_ad_rgb`` > ``llvm_ad_rgb`` > ``scalar_rgb``.

Dr.Jit loads a libLLVM at import time and aborts the *process* inside LLVM when that library is
too old (Debian ships libLLVM 15 beside 19 here). So the choice is made without ever letting an
unsafe LLVM run:

1. ``RSD_MITSUBA_VARIANT`` set: use it (the reason says so).
2. Before drjit is first imported, ``DRJIT_LIBLLVM_PATH`` is pointed at the newest libLLVM found on
   the system (unless the user set it), so Dr.Jit never picks an older one by accident.
3. CUDA is probed in a subprocess (a broken driver cannot take this process down); it is only
   tried when a ``libcuda`` is present at all.
4. ``llvm_ad_rgb`` is used when ``drjit.detail.llvm_version()`` reports LLVM >= 16; the version
   query loads the library but runs no LLVM code, so it is safe in-process.
5. Otherwise ``scalar_rgb``: every result is the same, only slower.

The choice is cached for the process and passed to child processes through the environment
(``_RSD_MITSUBA_CHOICE``), so spawned render workers do not probe again.
"""

from __future__ import annotations

import ctypes.util
import glob
import logging
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from rsd._validate import check_choice

__all__ = [
    "KNOWN_VARIANTS",
    "MIN_LLVM_MAJOR",
    "VariantChoice",
    "describe_variant",
    "find_libllvm",
    "prepare_llvm",
    "select_variant",
    "use_variant",
]

log = logging.getLogger("rsd.render")

#: Variants rsd can run on (RGB rendering; depth and semantics are variant-independent).
KNOWN_VARIANTS = ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
#: Oldest LLVM major version Dr.Jit runs on without aborting.
MIN_LLVM_MAJOR = 16
_ENV_OVERRIDE = "RSD_MITSUBA_VARIANT"
_ENV_CHOICE = "_RSD_MITSUBA_CHOICE"
_LLVM_DIRS = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib",
    "/usr/local/lib",
    "/usr/lib/llvm-*/lib",
    "/opt/homebrew/opt/llvm/lib",
    "/usr/local/opt/llvm/lib",
)


@dataclass(frozen=True)
class VariantChoice:
    """The Mitsuba variant in use and why."""

    variant: str
    reason: str
    llvm: str = ""


def _llvm_file_version(path: str) -> tuple[int, ...]:
    match = re.search(r"LLVM(?:-|\.so\.)?(\d+(?:\.\d+)*)", os.path.basename(path))
    return tuple(int(p) for p in match.group(1).split(".")) if match else ()


def find_libllvm() -> str | None:
    """The path of the newest libLLVM shared library found in the usual places, or None."""
    found: dict[str, tuple[int, ...]] = {}
    for folder in _LLVM_DIRS:
        for path in glob.glob(os.path.join(folder, "libLLVM*.so*")) + glob.glob(
            os.path.join(folder, "libLLVM*.dylib")
        ):
            version = _llvm_file_version(path)
            if version and os.path.isfile(path):
                found[os.path.realpath(path)] = max(version, found.get(os.path.realpath(path), ()))
    if not found:
        return None
    return max(found, key=lambda p: found[p])


def prepare_llvm() -> None:
    """Point ``DRJIT_LIBLLVM_PATH`` at the newest libLLVM, if drjit is not imported yet and the
    user did not choose one. Dr.Jit loads LLVM when it is imported, so entry points that import
    drjit indirectly should call this first."""
    _point_drjit_at_newest_llvm()


def _point_drjit_at_newest_llvm() -> None:
    """Set DRJIT_LIBLLVM_PATH before drjit loads, unless the user chose one or drjit is loaded."""
    if "DRJIT_LIBLLVM_PATH" in os.environ or "drjit" in sys.modules:
        return
    path = find_libllvm()
    if path is not None:
        os.environ["DRJIT_LIBLLVM_PATH"] = path


def _cuda_usable() -> tuple[bool, str]:
    candidates = (
        "/usr/lib/x86_64-linux-gnu",
        "/usr/lib64",
        "/usr/local/nvidia/lib64",
        "/usr/lib/wsl/lib",
    )
    if ctypes.util.find_library("cuda") is None and not any(
        glob.glob(os.path.join(d, "libcuda.so*")) for d in candidates
    ):
        return False, "no libcuda"
    code = (
        "import mitsuba as mi, drjit as dr, numpy as np\n"
        "mi.set_variant('cuda_ad_rgb')\n"
        "x = dr.arange(mi.Float, 8) * 2\n"
        "assert float(np.asarray(x)[3]) == 6.0\n"
    )
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, timeout=120, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"CUDA probe failed ({type(exc).__name__})"
    if proc.returncode != 0:
        tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:] or ["exit code"]
        return False, f"CUDA probe failed: {tail[0][:120]}"
    return True, "a CUDA GPU is usable"


def _llvm_version() -> tuple[int, ...] | None:
    import drjit as dr

    try:
        version = dr.detail.llvm_version()
    except Exception:
        return None
    return tuple(int(v) for v in version) if version else None


def _probe() -> VariantChoice:
    override = os.environ.get(_ENV_OVERRIDE)
    _point_drjit_at_newest_llvm()
    llvm = _llvm_version() if override != "scalar_rgb" else None
    llvm_text = ".".join(map(str, llvm)) if llvm else "none"
    if override:
        check_choice(override, KNOWN_VARIANTS, name=_ENV_OVERRIDE)
        if override == "llvm_ad_rgb" and (llvm is None or llvm[0] < MIN_LLVM_MAJOR):
            from rsd._validate import RsdInputError

            raise RsdInputError(
                f"{_ENV_OVERRIDE}=llvm_ad_rgb but the loaded libLLVM is {llvm_text}; "
                f"Dr.Jit needs >= {MIN_LLVM_MAJOR} (set DRJIT_LIBLLVM_PATH)"
            )
        return VariantChoice(override, f"set by {_ENV_OVERRIDE}", llvm_text)
    cuda_ok, cuda_reason = _cuda_usable()
    if cuda_ok:
        return VariantChoice("cuda_ad_rgb", cuda_reason, llvm_text)
    if llvm is not None and llvm[0] >= MIN_LLVM_MAJOR:
        path = os.environ.get(
            "DRJIT_LIBLLVM_PATH",
            "loaded by drjit's own search: drjit was imported before rsd chose",
        )
        return VariantChoice(
            "llvm_ad_rgb", f"{cuda_reason}; LLVM {llvm_text} ({path}) is safe", llvm_text
        )
    why = "no libLLVM found" if llvm is None else f"LLVM {llvm_text} is older than {MIN_LLVM_MAJOR}"
    return VariantChoice(
        "scalar_rgb", f"{cuda_reason}; {why}: using the slower scalar variant", llvm_text
    )


@lru_cache(maxsize=1)
def select_variant() -> VariantChoice:
    """Choose the Mitsuba variant once per process (see the module docstring); logs one line."""
    inherited = os.environ.get(_ENV_CHOICE)
    if inherited and not os.environ.get(_ENV_OVERRIDE):
        variant, _, rest = inherited.partition("|")
        llvm, _, reason = rest.partition("|")
        _point_drjit_at_newest_llvm()
        return VariantChoice(variant, reason, llvm)
    choice = _probe()
    os.environ[_ENV_CHOICE] = f"{choice.variant}|{choice.llvm}|{choice.reason}"
    log.info("rsd: Mitsuba variant %s (%s)", choice.variant, choice.reason)
    return choice


def use_variant() -> Any:
    """Select the variant, activate it in Mitsuba and return the ``mitsuba`` module."""
    choice = select_variant()
    import mitsuba as mi

    if mi.variant() != choice.variant:
        mi.set_variant(choice.variant)
    return mi


def describe_variant() -> dict[str, str]:
    """Facts for ``rsd info``: the variant, why, and the LLVM version Dr.Jit loaded."""
    choice = select_variant()
    return {
        "mitsuba variant": choice.variant,
        "variant reason": choice.reason,
        "llvm": choice.llvm,
        "libllvm path": os.environ.get("DRJIT_LIBLLVM_PATH", "(drjit default)"),
    }
