"""The C allocator's settings for array work: keep freed memory in the process.

numpy takes every array from ``malloc``. With glibc's defaults a block above 128 kB is a fresh
``mmap`` (and heap memory above a 128 kB free top is handed back to the kernel), so an array of
a 621×188 frame (100k float64 values, 0.8 MB) is mapped, page-faulted in 4 kB at a time and
unmapped again on every numpy operation that makes one. rsd's stages make thousands of them per
frame (a fit's temporaries, a metric's per-pixel terms), and on a virtual machine the page faults
cost more than the arithmetic: the per-pixel error terms of a prediction took 63 ns per pixel
with the defaults and 15 ns with the settings below (2-vCPU KVM guest, 2026-12-16), and an
outlier-sweep's pseudo-label stage spent 10.5 of its 68 CPU seconds in the kernel.

:func:`tune_allocator` sets, with ``mallopt``, blocks below :data:`MMAP_THRESHOLD` from the heap
and a free heap top kept up to :data:`TRIM_THRESHOLD`: freed arrays are reused, not unmapped. It
changes where memory comes from, never a value: results are the same to the bit. The cost is
memory the process keeps after it has freed it (at most about :data:`TRIM_THRESHOLD` at the top
of the heap). The command line and every task (in any worker process) call it; set
``RSD_MALLOC_TUNING=0`` to keep the C library's defaults. It does nothing off glibc.
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "tune_allocator"]

#: Blocks up to this size come from the heap (glibc's ceiling for the setting: 32 MiB).
MMAP_THRESHOLD = 32 << 20
#: A free heap top up to this size is kept instead of returned to the kernel.
TRIM_THRESHOLD = 128 << 20

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3

_tuned: bool | None = None


def tune_allocator() -> bool:
    """Apply the settings of the module docstring once per process; True when they are in effect."""
    global _tuned
    if _tuned is not None:
        return _tuned
    _tuned = False
    if os.environ.get("RSD_MALLOC_TUNING", "").strip() == "0" or not sys.platform.startswith(
        "linux"
    ):
        return False
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (e.g. musl has no mallopt)
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    _tuned = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    )
    return _tuned
