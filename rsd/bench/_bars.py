"""The runner's progress display: one overall bar and one bar per stage, each with an ETA (tqdm).

Bars come from :func:`rsd._progress.progress_bar`, so they follow its rule: shown on a terminal,
or always with ``RSD_PROGRESS=1``; ``RSD_PROGRESS=0`` hides them.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping

from tqdm import tqdm

from rsd._progress import progress_bar

__all__ = ["Bars"]


class Bars:
    """Overall + per-stage bars; ``advance(stage)`` moves both. ``enabled=False`` shows none."""

    def __init__(self, *, enabled: bool = True) -> None:
        self.enabled = enabled
        self._overall: tqdm | None = None
        self._stages: dict[str, tqdm] = {}

    @classmethod
    def disabled(cls) -> Bars:
        return cls(enabled=False)

    def open(self, stages: Mapping[str, tuple[int, int]]) -> None:
        """Open the bars: ``{stage: (total, already done)}`` in display order."""
        if not self.enabled:
            return
        total = sum(t for t, _ in stages.values())
        done = sum(d for _, d in stages.values())
        width = max((len(s) for s in stages), default=5)
        self._overall = progress_bar(
            (), total=total, initial=done, desc=f"{'all':<{width}}", position=0, unit="task",
            file=sys.stderr,
        )  # fmt: skip
        for i, (stage, (t, d)) in enumerate(stages.items(), start=1):
            self._stages[stage] = progress_bar(
                (), total=t, initial=d, desc=f"{stage:<{width}}", position=i, unit="task",
                leave=True, file=sys.stderr,
            )  # fmt: skip

    def advance(self, stage: str) -> None:
        if self._overall is not None:
            self._overall.update(1)
        bar = self._stages.get(stage)
        if bar is not None:
            bar.update(1)

    def close(self) -> None:
        for bar in self._stages.values():
            bar.close()
        if self._overall is not None:
            self._overall.close()
        self._stages.clear()
        self._overall = None
