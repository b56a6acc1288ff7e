"""The suite's parameter tables as typed options, checked at load (before anything renders).

Each table is read with :func:`rsd._options.build_options`: an unknown key fails with a "did you
mean" and the known keys, a value of the wrong type or out of range fails naming the key, and
every message starts with the suite file and the table (``"x.toml: field
'calibration.params.iterations': expected an int >= 1, got -5"``).

===============================  ==========================================================
table                            options type
===============================  ==========================================================
``[calibration] params``         :class:`rsd.calib.CalibrationOptions` (less the per-task
                                 ``method``, ``space``, ``fit_region``, ``seed``)
``[teachers] metric_params``,    the emulator's parameters (:class:`rsd.teachers.MetricTeacherParams`,
``relative_params``              :class:`rsd.teachers.RelativeTeacherParams`) and ``preset``;
                                 a real teacher's constructor keywords
``[sensors] params``             :class:`rsd.sensors.LidarParams` and the scan options
                                 ``window`` (int >= 0) and ``rounding`` (``kitti`` | ``exact``)
``[student] params``             :class:`rsd.student.TrainConfig` fields and ``input_size``
===============================  ==========================================================
"""

from __future__ import annotations

import inspect
import typing
from collections.abc import Callable, Mapping
from typing import Any

from rsd._options import build_options, check_keys, field_types, located
from rsd._validate import RsdInputError, check_choice, check_range

__all__ = [
    "SCAN_OPTIONS",
    "calibration_options",
    "check_sensor_params",
    "check_student_params",
    "check_teacher_params",
]

#: Sensor options the runner handles itself; the rest are :class:`rsd.sensors.LidarParams` fields.
SCAN_OPTIONS: dict[str, Any] = {"window": int, "rounding": str}


def calibration_options(
    params: Mapping[str, Any], *, source: str | None, table: str = "calibration.params"
) -> Any:
    """The :class:`~rsd.calib.CalibrationOptions` of a ``[calibration] params`` table (validated)."""
    from rsd.calib.options import PER_TASK, CalibrationOptions

    return CalibrationOptions.from_mapping(params, source=source, table=table, exclude=PER_TASK)


def check_sensor_params(
    params: Mapping[str, Any], *, source: str | None, table: str = "sensors.params"
) -> None:
    """``[sensors] params``: :class:`~rsd.sensors.LidarParams` fields plus :data:`SCAN_OPTIONS`."""
    from rsd.sensors import LidarParams

    types_of = {**field_types(LidarParams), **SCAN_OPTIONS}
    build_options(
        lambda **kw: LidarParams(**{k: v for k, v in kw.items() if k not in SCAN_OPTIONS}),
        params, types_of=types_of, source=source, table=table, what="sensor parameter",
    )  # fmt: skip
    if "window" in params:
        check_range(params["window"], name=f"field '{table}.window'", low=0, source=source)
    if "rounding" in params:
        check_choice(
            params["rounding"], ("kitti", "exact"), name=f"field '{table}.rounding'", source=source
        )


def _teacher_types(factory: Callable[..., Any]) -> dict[str, Any] | None:
    """Keys and types a teacher factory takes; ``None`` when they cannot be told (``**kwargs``)."""
    settings = getattr(factory, "params_type", None)
    if settings is not None:
        return {"preset": str, **field_types(settings)}
    init: Callable[..., Any] = (
        getattr(factory, "__init__")  # noqa: B009 (mypy: __init__ of an instance is unsound)
        if isinstance(factory, type)
        else factory
    )
    signature = inspect.signature(init)
    try:
        hints = typing.get_type_hints(init)
    except (NameError, TypeError):  # pragma: no cover - an annotation that does not resolve
        hints = {}
    out: dict[str, Any] = {}
    for name, prm in signature.parameters.items():
        if name == "self":
            continue
        if prm.kind is prm.VAR_KEYWORD:
            return None
        if prm.kind in (prm.KEYWORD_ONLY, prm.POSITIONAL_OR_KEYWORD):
            out[name] = hints.get(name, Any)
    return out


def check_teacher_params(
    name: str, params: Mapping[str, Any], *, source: str | None, table: str
) -> None:
    """A teacher's params table: known keys and types; emulators are built to check the ranges.

    Real teachers (files, transformers) are not built here: that would read a folder or load a
    model; their keys and types are checked against the constructor's signature.
    """
    for key in ("outlier_rate", "outlier_model"):
        if key in params:
            raise RsdInputError(
                f"{located(source, table)}{key!r} is set by the [outliers] grid, not here"
            )
    from rsd.teachers import TEACHERS, create

    factory = TEACHERS[name]
    types_of = _teacher_types(factory)
    if types_of is None:
        return
    if not name.endswith("-emulator"):
        check_keys(params, types_of, source=source, table=table, what=f"{name} teacher parameter")
        return
    build_options(
        lambda **kw: create(name, **kw), params, types_of=types_of, source=source, table=table,
        what=f"{name} teacher parameter",
    )  # fmt: skip


def check_student_params(
    preset: str, params: Mapping[str, Any], *, source: str | None, table: str = "student.params"
) -> None:
    """``[student] params``: :class:`~rsd.student.TrainConfig` fields (not ``model``) and ``input_size``."""
    from rsd.student.config import TrainConfig, get_preset

    types_of = {k: v for k, v in field_types(TrainConfig).items() if k != "model"}
    types_of["input_size"] = tuple[int, int]
    base = get_preset(preset)
    build_options(
        lambda **kw: base.with_overrides(**{k: tuple(v) if isinstance(v, list) else v for k, v in kw.items()}),
        params, types_of=types_of, source=source, table=table, what="student parameter",
    )  # fmt: skip
