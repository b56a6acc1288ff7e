"""Depth teachers: emulators of metric and relative teachers, and real ones (files, transformers).

Every teacher follows :class:`Teacher`; :func:`create` builds one by name, :func:`names` names them
(the registry :data:`TEACHERS`).
See ``docs/noise.md``.
"""

from rsd.teachers.base import AffineMap, Teacher, TeacherFrame, TeacherOutput
from rsd.teachers.files import FilesTeacher, PredictionResizedWarning
from rsd.teachers.metric import (
    METRIC_PRESETS,
    MetricTeacherEmulator,
    MetricTeacherParams,
    emulate_metric,
)
from rsd.teachers.outliers import OUTLIER_MODELS, select_outliers
from rsd.teachers.registry import TEACHERS, create, describe, has, names, register
from rsd.teachers.relative import (
    RELATIVE_PRESETS,
    RelativeTeacherEmulator,
    RelativeTeacherParams,
    emulate_relative,
)

__all__ = [
    "METRIC_PRESETS",
    "OUTLIER_MODELS",
    "RELATIVE_PRESETS",
    "TEACHERS",
    "AffineMap",
    "FilesTeacher",
    "MetricTeacherEmulator",
    "MetricTeacherParams",
    "PredictionResizedWarning",
    "RelativeTeacherEmulator",
    "RelativeTeacherParams",
    "Teacher",
    "TeacherFrame",
    "TeacherOutput",
    "create",
    "describe",
    "emulate_metric",
    "emulate_relative",
    "has",
    "names",
    "register",
    "select_outliers",
]
