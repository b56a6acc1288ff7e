"""Drawing the report's figures in forked child processes while the report goes on.

A plot's drawing and saving (matplotlib's Agg raster and its pure-Python SVG writer) are most of a
cold report's time, and the sections that ask for them need nothing back but the bytes. A
:class:`FigureDrawer` forks one child per such figure (at most ``workers`` at once): the child
inherits the data the figure plots as it is at the moment of the call, draws it, writes the bytes
to a file and exits; the parent goes on with the next tables and collects every figure before the
report is rendered. The bytes are those of drawing in the parent (same code, same state, same
``svg.hashsalt``): a test builds the same report both ways and compares every file.

Forking is used only where it is safe and useful: on Linux, with more than one usable CPU, not in
a process that imported Ray (its gRPC threads), and unless ``RSD_REPORT_WORKERS=1``
(``RSD_REPORT_WORKERS=N`` sets the number of children). A child
that fails (or is killed) is not an error of its own: the parent draws that figure itself, so a
drawing error surfaces with its usual traceback.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["FigureDrawer", "drawer_workers"]

WORKERS_ENV = "RSD_REPORT_WORKERS"


def drawer_workers() -> int:
    """Children a report may draw figures in: ``$RSD_REPORT_WORKERS``, else the usable CPUs;
    0 (draw in this process) without ``os.fork``, off Linux, with one CPU, or (unless the
    variable says otherwise) in a process that imported Ray."""
    if not hasattr(os, "fork") or not sys.platform.startswith("linux"):
        return 0
    raw = os.environ.get(WORKERS_ENV, "").strip()
    if raw:
        try:
            n = int(raw)
        except ValueError:
            raise ValueError(f"{WORKERS_ENV}: expected a whole number, got {raw!r}") from None
    elif "ray" in sys.modules:  # a Ray process: its gRPC threads and fork() do not mix
        return 0
    else:
        n = len(os.sched_getaffinity(0))
    return n if n > 1 else 0


class FigureDrawer:
    """Runs ``draw()`` callables in forked children, at most ``workers`` at a time.

    :meth:`submit` returns a job number at once; :meth:`result` waits for that job and returns
    its bytes (drawing in this process when the child failed). Use as a context manager, or call
    :meth:`close`: children still running are then killed and reaped.
    """

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError(f"workers: expected >= 1, got {workers}")
        self.workers = workers
        self._dir: Path | None = None
        self._draws: list[Callable[[], Any]] = []
        self._running: dict[int, int] = {}  # job -> pid, in submission order
        self._status: dict[int, bool] = {}  # job -> the child exited cleanly

    def __enter__(self) -> FigureDrawer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _path(self, job: int) -> Path:
        if self._dir is None:
            self._dir = Path(tempfile.mkdtemp(prefix="rsd-figures-"))
        return self._dir / f"{job}.pickle"

    def submit(self, draw: Callable[[], Any]) -> int:
        """Start ``draw()`` in a child (after waiting for a free one); its job number. What it
        returns (a figure's bytes and what the section needs to know) must be picklable."""
        job = len(self._draws)
        self._draws.append(draw)
        path = self._path(job)
        while len(self._running) >= self.workers:
            self._reap(next(iter(self._running)))
        for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
            with contextlib.suppress(Exception):
                stream.flush()
        pid = os.fork()
        if pid == 0:  # the child: draw, write, leave without running the parent's clean-ups
            code = 1
            try:
                data = pickle.dumps(draw(), protocol=pickle.HIGHEST_PROTOCOL)
                tmp = path.with_suffix(".part")
                tmp.write_bytes(data)
                os.replace(tmp, path)
                code = 0
            finally:
                os._exit(code)
        self._running[job] = pid
        return job

    def _reap(self, job: int) -> None:
        pid = self._running.pop(job)
        _, status = os.waitpid(pid, 0)
        self._status[job] = os.waitstatus_to_exitcode(status) == 0

    def result(self, job: int) -> Any:
        """What job ``job``'s ``draw()`` returned (waiting for its child; called here if the
        child failed)."""
        if job in self._running:
            self._reap(job)
        path = self._path(job)
        if self._status.get(job):
            with contextlib.suppress(OSError, pickle.UnpicklingError, EOFError):
                drawn = pickle.loads(path.read_bytes())
                path.unlink(missing_ok=True)
                return drawn
        return self._draws[job]()

    def close(self) -> None:
        """Kill and reap the children still running; remove the transfer files."""
        for job, pid in list(self._running.items()):
            with contextlib.suppress(OSError):
                os.kill(pid, 9)
            with contextlib.suppress(OSError):
                os.waitpid(pid, 0)
            del self._running[job]
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None
