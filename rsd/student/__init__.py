"""The student: a compact metric depth network trained on pseudo-labels, and its evaluation.

Public API
----------
StudentConfig, StudentNet, build_student(config, *, seed)        the network (config.py, model.py)
TrainConfig, PRESETS, get_preset(name)                           settings (config.py)
StudentSample, StudentDataset, FolderSamples, drive_samples(...) data (data.py, targets.py)
LOSSES, get_loss(name)                                           losses (losses.py)
train(source, run_dir, *, config, resume, ...) -> TrainResult    training (training.py)
load_student(path) -> StudentNet                                 checkpoints (checkpoint.py)
predict(model, images, ...) -> depth at frame size               prediction (prediction.py)
evaluate(model_or_run, images, gts, ...), evaluate_run(run_dir, dataset_dirs, *, gt=...)
                                                                 evaluation (evaluation.py)

Names are imported on first use (PEP 562), so ``import rsd.student.config`` (the presets, for
``rsd --help`` and suite validation) does not import torch. See docs/student.md.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rsd.student.checkpoint import CHECKPOINT_FORMAT, load_checkpoint, load_student
    from rsd.student.config import (
        LOSSES,
        PRECISIONS,
        PRESETS,
        StudentConfig,
        TrainConfig,
        get_preset,
    )
    from rsd.student.data import (
        FolderSamples,
        SampleSource,
        StudentDataset,
        StudentSample,
        check_sample,
    )
    from rsd.student.evaluation import (
        GT_SOURCES,
        StudentEvaluation,
        evaluate,
        evaluate_run,
        iter_run_predictions,
    )
    from rsd.student.losses import get_loss
    from rsd.student.model import (
        StudentNet,
        architecture_fingerprint,
        build_student,
        count_parameters,
    )
    from rsd.student.precision import SlowPrecisionWarning
    from rsd.student.prediction import predict
    from rsd.student.targets import drive_samples, resolve_label_folder
    from rsd.student.training import TrainResult, train

#: Public name -> the submodule defining it.
_WHERE: dict[str, str] = {
    "CHECKPOINT_FORMAT": "checkpoint",
    "load_checkpoint": "checkpoint",
    "load_student": "checkpoint",
    "PRECISIONS": "config",
    "PRESETS": "config",
    "StudentConfig": "config",
    "TrainConfig": "config",
    "get_preset": "config",
    "FolderSamples": "data",
    "SampleSource": "data",
    "StudentDataset": "data",
    "StudentSample": "data",
    "check_sample": "data",
    "GT_SOURCES": "evaluation",
    "StudentEvaluation": "evaluation",
    "evaluate": "evaluation",
    "evaluate_run": "evaluation",
    "iter_run_predictions": "evaluation",
    "drive_samples": "targets",
    "resolve_label_folder": "targets",
    "LOSSES": "config",
    "get_loss": "losses",
    "StudentNet": "model",
    "architecture_fingerprint": "model",
    "build_student": "model",
    "count_parameters": "model",
    "predict": "prediction",
    "SlowPrecisionWarning": "precision",
    "TrainResult": "training",
    "train": "training",
}

__all__ = [
    "CHECKPOINT_FORMAT",
    "GT_SOURCES",
    "LOSSES",
    "PRECISIONS",
    "PRESETS",
    "FolderSamples",
    "SampleSource",
    "SlowPrecisionWarning",
    "StudentConfig",
    "StudentDataset",
    "StudentEvaluation",
    "StudentNet",
    "StudentSample",
    "TrainConfig",
    "TrainResult",
    "architecture_fingerprint",
    "build_student",
    "check_sample",
    "count_parameters",
    "drive_samples",
    "evaluate",
    "evaluate_run",
    "get_loss",
    "get_preset",
    "iter_run_predictions",
    "load_checkpoint",
    "load_student",
    "predict",
    "resolve_label_folder",
    "train",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
