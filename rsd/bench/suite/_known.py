"""Names the suite's keys may take, from the stages' registries (imported lazily: ``rsd.bench`` loads without them)."""

from __future__ import annotations


def calib_methods() -> tuple[str, ...]:
    from rsd.calib import METHODS

    return tuple(METHODS)


def calib_spaces() -> tuple[str, ...]:
    from rsd.calib import SPACES

    return tuple(SPACES)


def metric_names() -> tuple[str, ...]:
    from rsd.metrics import METRIC_KEYS

    return (*METRIC_KEYS, "n_valid")


def fit_regions() -> tuple[str, ...]:
    from rsd.calib import FIT_REGIONS

    return tuple(FIT_REGIONS)


def crops() -> tuple[str, ...]:
    from rsd.metrics import CROPS

    return tuple(CROPS)


def class_names() -> tuple[str, ...]:
    from rsd.classes import CLASS_NAMES

    return tuple(CLASS_NAMES.values())


def recipes() -> tuple[str, ...]:
    from rsd.scene import list_recipes

    return tuple(list_recipes())


def teacher_names() -> tuple[str, ...]:
    from rsd.teachers import registry

    return tuple(registry.names())


def outlier_models() -> tuple[str, ...]:
    from rsd.teachers.outliers import OUTLIER_MODELS

    return tuple(OUTLIER_MODELS)


def student_presets() -> tuple[str, ...]:
    from rsd.student.config import PRESETS

    return tuple(PRESETS)
