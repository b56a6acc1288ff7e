"""The row types :class:`rsd.results.reader.Results` returns: one frozen dataclass per kind of row."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["CalibrationRow", "RunInfo", "SeriesKey", "Setting", "StudentRow"]

Setting = tuple[str, float]
"""An outlier setting: ``(outlier_model, outlier_rate)``; ``("none", 0.0)`` means no outliers."""


@dataclass(frozen=True, order=True)
class SeriesKey:
    """What one list of per-frame metric values belongs to."""

    method: str
    space: str
    outlier_model: str
    outlier_rate: float
    gt: str
    region: str
    metric: str

    @property
    def setting(self) -> Setting:
        return (self.outlier_model, self.outlier_rate)


@dataclass(frozen=True)
class RunInfo:
    """One row of ``runs``, with its JSON columns parsed (``{}`` when unparsable)."""

    run_id: str
    suite: str
    suite_hash: str
    command: str
    config: dict[str, Any]
    env: dict[str, Any]
    started_at: str
    finished_at: str | None
    status: str


@dataclass(frozen=True)
class CalibrationRow:
    """One fitted (s, t) of ``calibrations``."""

    frame_id: str
    method: str
    space: str
    outlier_model: str
    outlier_rate: float
    status: str
    scale: float | None
    shift: float | None
    true_scale: float | None
    true_shift: float | None
    inlier_fraction: float | None
    error: str | None


@dataclass(frozen=True)
class StudentRow:
    """One row of ``students`` (``dataset``: ``synthetic`` or ``kitti``, see :data:`~rsd.results.names.DATASETS`)."""

    student_id: str
    dataset: str
    label_source: str
    space: str
    preset: str
    status: str
    train_s: float | None
    n_train: int | None
    n_params: int | None
    error: str | None
    #: The student's run folder (its ``config.json`` holds every training setting), resolved
    #: against the results directory; None when the row names none.
    run_dir: Path | None = None
