"""What a local pool's worker process does when it starts and when it exits.

:class:`~rsd.bench.executors.LocalExecutor` passes :func:`init_worker` as each pool's initializer.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import os
import signal
import sys

__all__ = ["init_worker"]


def init_worker(parent: int) -> None:
    """Make this worker die with the runner: a ``kill -9`` of the runner must not leave workers
    behind (Linux ``PR_SET_PDEATHSIG``; elsewhere workers exit when their pipe closes); and let
    it leave without the interpreter's teardown (:func:`_exit_without_teardown`)."""
    atexit.register(_exit_without_teardown)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the runner died before prctl took effect
        os._exit(1)


def _exit_without_teardown() -> None:
    """A worker's exit, once the pool has told it to stop and it has sent its last result.

    Registered when the worker starts, before any task imports torch or Mitsuba, so their exit
    handlers (registered later) still run first; what it skips is the interpreter's teardown,
    which frees every module's objects one by one: 0.5–0.8 s for a worker that holds torch and
    Mitsuba, during which the runner waits (it reaps its workers before the report, so that
    their CPU time is not counted as the report's). A finished worker holds nothing that needs it:
    its results, files and store rows are written by then.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(0)
