"""The run lock: one runner at a time per results directory.

:class:`RunLock` is an OS file lock (``flock``) on ``RESULTS/.lock``, released by the kernel when
its process dies, so a killed runner never leaves a stale lock behind. The lock file says who
holds it (pid, start time); ``rsd bench status`` and ``rsd bench gc`` read that.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from types import TracebackType

from rsd._validate import RsdError
from rsd.results.names import LOCK_NAME
from rsd.results.writer import utc_now

__all__ = ["RunLock", "RunLockedError"]


class RunLockedError(RsdError):
    """Another runner holds the results directory."""


class RunLock:
    """Exclusive lock on a results directory, held while a runner writes it.

    Parameters
    ----------
    results_dir : Path
        The results directory (created if missing).
    wait : bool
        Block until the holder finishes instead of raising :class:`RunLockedError`.
    """

    def __init__(self, results_dir: str | Path, *, wait: bool = False) -> None:
        self.path = Path(results_dir) / LOCK_NAME
        self.wait = wait
        self._fd: int | None = None

    def holder(self) -> str:
        """What the lock file says about its holder (pid, start time, command)."""
        try:
            return self.path.read_text(encoding="utf-8").strip() or "unknown"
        except OSError:
            return "unknown"

    def held_by_other(self) -> str | None:
        """The holder's description when another process holds the lock, else None."""
        if not self.path.exists():
            return None
        fd = os.open(self.path, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return self.holder()
        finally:
            os.close(fd)  # closing drops a lock we may have taken
        return None

    def acquire(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not self.wait:
                os.close(fd)
                raise RunLockedError(
                    f"{self.path.parent}: results directory is in use by another runner "
                    f"({self.holder()}); wait for it (--wait), or use another --out directory"
                ) from None
            fcntl.flock(fd, fcntl.LOCK_EX)
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} since {utc_now()}\n".encode())
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            # The file stays (unlinking it would race with a waiter that has it open).
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()
