"""The student: a compact metric depth network trained on pseudo-labels, and its evaluation.

Public API
----------
StudentConfig, StudentNet, build_student(config, *, seed)        the network (model.py)
TrainConfig, PRESETS, get_preset(name)                           settings (config.py)
StudentSample, StudentDataset, FolderSamples, drive_samples(...) data (data.py, labels.py)
LOSSES, get_loss(name)                                           losses (losses.py)
train(source, run_dir, *, config, resume, ...) -> TrainResult    training (train.py)
load_student(path) -> StudentNet                                 checkpoints (checkpoint.py)
predict(model, images, ...) -> depth at frame size               prediction (predict.py)
evaluate(model_or_run, images, gts, ...), evaluate_run(run_dir, dataset_dirs, *, gt=...)

See docs/student.md.
"""

from rsd.student.checkpoint import CHECKPOINT_FORMAT, load_checkpoint, load_student
from rsd.student.config import PRESETS, TrainConfig, get_preset
from rsd.student.data import (
    FolderSamples,
    SampleSource,
    StudentDataset,
    StudentSample,
    check_sample,
)
from rsd.student.evaluate import (
    GT_SOURCES,
    StudentEvaluation,
    evaluate,
    evaluate_run,
    iter_run_predictions,
)
from rsd.student.labels import drive_samples, resolve_label_folder
from rsd.student.losses import LOSSES, get_loss
from rsd.student.model import (
    StudentConfig,
    StudentNet,
    architecture_fingerprint,
    build_student,
    count_parameters,
)
from rsd.student.predict import predict
from rsd.student.train import TrainResult, train

__all__ = [
    "CHECKPOINT_FORMAT",
    "GT_SOURCES",
    "LOSSES",
    "PRESETS",
    "FolderSamples",
    "SampleSource",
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
