"""Teacher registry: :data:`TEACHERS` (:class:`rsd._registry.Registry`) and its functions.

``create(name, **params)`` builds a teacher, ``names()`` lists them, ``has(name)`` checks one,
``register(name, factory)`` adds one. The built-in teachers are lazy ``"module:attr"`` entries:
this module imports none of the teacher modules (and they do not import it), so listing the
names loads neither torch nor transformers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rsd._registry import Registry
from rsd._validate import RsdInputError
from rsd.teachers.base import Teacher

__all__ = ["TEACHERS", "create", "describe", "has", "names", "register"]

#: Teacher factories by name (called as ``factory(**params)``).
TEACHERS: Registry[Callable[..., Teacher]] = Registry("teacher")
for _name, _target, _summary in (
    (
        "files",
        "rsd.teachers.files:FilesTeacher",
        "predictions read from a folder (EXR, KITTI PNG, NPY) by frame name",
    ),
    (
        "metric-emulator",
        "rsd.teachers.metric:MetricTeacherEmulator",
        "metric teacher emulator: smooth errors, band bias, capped at 80 m (sky at the cap)",
    ),
    (
        "relative-emulator",
        "rsd.teachers.relative:RelativeTeacherEmulator",
        "relative teacher emulator: affine-invariant, sharp, controlled outliers",
    ),
    (
        "transformers",
        "rsd.teachers.hf:TransformersTeacher",
        "Depth Anything V1/V2 or any transformers depth-estimation model, local files only",
    ),
):
    TEACHERS.register(_name, _target, summary=_summary)


def register(name: str, factory: Callable[..., Teacher] | str, *, description: str = "") -> None:
    """Register a teacher factory (or a lazy ``"module:attr"``) under ``name``."""
    TEACHERS.register(name, factory, summary=description)


def names() -> list[str]:
    """Names of the registered teachers, sorted."""
    return sorted(TEACHERS)


def describe() -> dict[str, str]:
    """``name -> one-line description`` of every registered teacher, sorted by name."""
    summaries = TEACHERS.describe()
    return {k: summaries[k] for k in sorted(summaries)}


def has(name: str) -> bool:
    """Whether ``name`` is a registered teacher."""
    return name in TEACHERS


def create(name: str, **params: Any) -> Teacher:
    """Build the teacher ``name`` with ``params`` (e.g. ``preset="kitti-vkitti2"``).

    Raises
    ------
    RsdInputError
        Unknown name (the message lists the known ones) or bad parameters.
    """
    factory = TEACHERS[name]
    try:
        return factory(**params)
    except TypeError as exc:
        raise RsdInputError(f"teacher {name!r}: {exc}") from exc
