"""The runner's progress display: one overall bar and one bar per stage, each with an ETA (tqdm).

Bars come from :func:`rsd._progress.progress_bar`, so they follow its rule: shown on a terminal,
or always with ``RSD_PROGRESS=1``; ``RSD_PROGRESS=0`` hides them. When stderr is not a terminal
(a log file, CI) and ``RSD_PROGRESS`` is unset, plain lines are written instead: one per stage
at most every :data:`LINE_INTERVAL_S` seconds (``RSD_PROGRESS_INTERVAL`` overrides), plus one
when a stage finishes. Stages are shown in pipeline order (:data:`rsd.bench.tasks.STAGES`).

The ETA is a cost model with this run's history, not tqdm's overall rate (which jumps when a
cheap stage follows an expensive one): ``Σ over stages of remaining tasks × mean task seconds /
workers``, where a stage's mean comes from its tasks finished in this run. Stages with no finished
task yet are left out and the ETA is then marked as a lower bound (``eta ≥ …``).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Mapping
from typing import IO

from tqdm import tqdm

from rsd._progress import progress_bar

__all__ = ["LINE_INTERVAL_S", "Bars"]

#: Seconds between two progress lines of one stage in non-terminal output.
LINE_INTERVAL_S = 5.0


def _pipeline_order(stages: Mapping[str, tuple[int, int]]) -> list[str]:
    from rsd.bench.tasks import STAGES

    rank = {name: i for i, name in enumerate(STAGES)}
    return sorted(stages, key=lambda s: (rank.get(s, len(rank)), s))


class Bars:
    """Overall + per-stage bars; ``advance(stage)`` moves both. ``enabled=False`` shows none.

    ``lines`` picks plain progress lines instead of bars (default: when stderr is not a terminal
    and ``RSD_PROGRESS`` is unset); ``stream`` and ``clock`` are where they go and what times them.
    """

    def __init__(
        self,
        *,
        enabled: bool = True,
        lines: bool | None = None,
        stream: IO[str] | None = None,
        clock: Callable[[], float] = time.monotonic,
        interval: float | None = None,
    ) -> None:
        self.enabled = enabled
        if lines is None:
            lines = os.environ.get("RSD_PROGRESS") is None and not sys.stderr.isatty()
        self.lines = lines
        self._stream = stream
        self._clock = clock
        self._interval = (
            float(os.environ.get("RSD_PROGRESS_INTERVAL", LINE_INTERVAL_S))
            if interval is None
            else interval
        )
        self._overall: tqdm | None = None
        self._stages: dict[str, tqdm] = {}
        self._counts: dict[str, list[int]] = {}  # stage -> [done, total]
        self._last: dict[str, float] = {}
        self._start = 0.0
        self._task_s: dict[
            str, list[float]
        ] = {}  # stage -> [seconds of computed tasks, their count]
        self._workers = 1

    @classmethod
    def disabled(cls) -> Bars:
        return cls(enabled=False)

    def open(self, stages: Mapping[str, tuple[int, int]], *, workers: int = 1) -> None:
        """Open the bars: ``{stage: (total, already done)}``, shown in pipeline order."""
        if not self.enabled:
            return
        order = _pipeline_order(stages)
        self._workers = max(1, int(workers))
        self._task_s = {s: [0.0, 0] for s in order}
        self._counts = {s: [stages[s][1], stages[s][0]] for s in order}
        if self.lines:
            self._start = self._clock()
            self._last = {s: -float("inf") for s in order}
            return
        total = sum(t for t, _ in stages.values())
        done = sum(d for _, d in stages.values())
        width = max((len(s) for s in stages), default=5)
        self._overall = progress_bar(
            (), total=total, initial=done, desc=f"{'all':<{width}}", position=0, unit="task",
            file=sys.stderr,
        )  # fmt: skip
        for i, stage in enumerate(order, start=1):
            t, d = stages[stage]
            self._stages[stage] = progress_bar(
                (), total=t, initial=d, desc=f"{stage:<{width}}", position=i, unit="task",
                leave=True, file=sys.stderr,
            )  # fmt: skip

    def advance(self, stage: str, seconds: float = 0.0) -> None:
        """One task of ``stage`` finished; ``seconds`` is its wall time (0 for cached/blocked tasks)."""
        if stage in self._task_s and seconds > 0:
            self._task_s[stage][0] += seconds
            self._task_s[stage][1] += 1
        if self.lines and stage in self._counts:
            count = self._counts[stage]
            count[0] += 1
            now = self._clock()
            if count[0] >= count[1] or now - self._last[stage] >= self._interval:
                self._last[stage] = now
                self._line(stage, now)
            return
        if stage in self._counts:
            self._counts[stage][0] += 1
        if self._overall is not None:
            self._overall.update(1)
            eta = self.eta_text()
            if eta:
                self._overall.set_postfix_str(eta, refresh=False)
        bar = self._stages.get(stage)
        if bar is not None:
            bar.update(1)

    def eta(self) -> tuple[float, bool]:
        """``(seconds, complete)``: the remaining time from each stage's mean task time in this run;
        ``complete`` is False when a stage with tasks left has no finished task yet (a lower bound)."""
        left, complete = 0.0, True
        for stage, (done, total) in self._counts.items():
            remaining = total - done
            if remaining <= 0:
                continue
            spent, n = self._task_s.get(stage, [0.0, 0])
            if n == 0:
                complete = False
                continue
            left += remaining * spent / n
        return left / self._workers, complete

    def eta_text(self) -> str:
        seconds, complete = self.eta()
        if seconds <= 0 and complete:
            return ""
        return f"eta {'~' if complete else '≥ '}{seconds:.0f} s"

    def report(self, phase: str, seconds: float | None = None) -> None:
        """The report stage (built in the runner's process): a line when it starts and ends."""
        if not self.enabled:
            return
        stream = self._stream or sys.stderr
        text = (
            "building the report" if phase == "start" else f"report done in {seconds or 0.0:.1f} s"
        )
        print(f"progress report: {text}", file=stream, flush=True)

    def _line(self, stage: str, now: float) -> None:
        done, total = self._counts[stage]
        all_done = sum(c[0] for c in self._counts.values())
        all_total = sum(c[1] for c in self._counts.values())
        stream = self._stream or sys.stderr
        eta = self.eta_text()
        print(f"progress {stage}: {done}/{total} tasks; all stages {all_done}/{all_total}; "
              f"{now - self._start:.0f} s" + (f"; {eta}" if eta else ""), file=stream, flush=True)  # fmt: skip

    def close(self) -> None:
        for bar in self._stages.values():
            bar.close()
        if self._overall is not None:
            self._overall.close()
        self._stages.clear()
        self._overall = None
        self._counts.clear()
