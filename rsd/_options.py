"""Typed options from plain mappings (TOML tables, keyword arguments), with located errors.

rsd's settings are frozen dataclasses that validate their own ranges in ``__post_init__``
(:class:`rsd.calib.CalibrationOptions`, :class:`rsd.teachers.MetricTeacherParams`,
:class:`rsd.sensors.LidarParams`, :class:`rsd.student.TrainConfig`, ...). This module turns a
mapping into one of them so that every error names where the value came from:

* an unknown key is an error with a "did you mean" (difflib) and the known keys;
* a value of the wrong type (``iterations = 2.5``, ``threshold = "0.1"``, ``clip_to_cap = 1``)
  is an error naming the expected type, checked against the field's annotation;
* a range error raised by the dataclass (``iterations = -5``) is re-raised naming the key.

``"bench/x.toml: field 'calibration.params.iterations': expected an int >= 1, got -5"``
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from typing import Any, TypeVar, Union

from rsd._validate import RsdInputError, did_you_mean, where

__all__ = ["build_options", "check_keys", "check_type", "field_types", "locate_error", "located"]

T = TypeVar("T")


def located(source: str | None, table: str | None, key: str | None = None) -> str:
    """The message prefix of a key: ``"x.toml: field 'calibration.params.iterations': "``."""
    path = ".".join(p for p in (table, key) if p) or None
    return where(source, path)


def check_keys(
    data: Mapping[str, Any],
    known: Iterable[str],
    *,
    source: str | None = None,
    table: str | None = None,
    what: str = "option",
) -> None:
    """Raise on the first key of ``data`` not in ``known``, with a "did you mean" and the known keys."""
    names = sorted(known)
    for key in data:
        if key not in names:
            raise RsdInputError(
                f"{located(source, table, str(key))}unknown {what}{did_you_mean(key, names)}; "
                f"known: {', '.join(names)}"
            )


def field_types(cls: type) -> dict[str, Any]:
    """The resolved annotations of a dataclass's fields."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints.get(f.name, Any) for f in dataclasses.fields(cls)}


def _type_ok(value: Any, annotation: Any) -> bool | None:
    """Whether ``value`` fits ``annotation``; ``None`` when the annotation is not checked here."""
    if annotation is Any:
        return None
    origin = typing.get_origin(annotation)
    if origin in (Union, types.UnionType):
        answers = [_type_ok(value, a) for a in typing.get_args(annotation)]
        if any(a is True for a in answers):
            return True
        return None if any(a is None for a in answers) else False
    if origin is typing.Literal:
        return value in typing.get_args(annotation)
    if annotation is type(None):
        return value is None
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if annotation is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if annotation is str:
        return isinstance(value, str)
    if origin is tuple or annotation is tuple:
        if not isinstance(value, (list, tuple)):
            return False
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            checks = [_type_ok(v, args[0]) for v in value]
        elif args and len(args) == len(value):
            checks = [_type_ok(v, a) for v, a in zip(value, args)]
        elif args:
            return False
        else:
            checks = []
        return False if any(c is False for c in checks) else True
    return None


def _type_words(annotation: Any) -> str:
    origin = typing.get_origin(annotation)
    if origin in (Union, types.UnionType):
        return " or ".join(_type_words(a) for a in typing.get_args(annotation))
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(annotation))
    if annotation is type(None):
        return "none"
    if origin is tuple:
        return "an array"
    return {bool: "a bool (true/false)", int: "an int", float: "a number", str: "a string"}.get(
        annotation, getattr(annotation, "__name__", str(annotation))
    )


def check_type(value: Any, annotation: Any, *, prefix: str = "") -> None:
    """Raise when ``value`` does not fit ``annotation`` (``int``, ``float``, ``bool``, ``str``, unions, tuples)."""
    if _type_ok(value, annotation) is False:
        raise RsdInputError(
            f"{prefix}expected {_type_words(annotation)}, got {type(value).__name__} {value!r:.60}"
        )


def locate_error(
    exc: Exception, keys: Iterable[str], *, source: str | None, table: str | None
) -> RsdInputError:
    """An error raised while building options, re-raised naming the key it is about.

    Messages that start with a key (``"iterations: expected ..."``, the form of
    :func:`rsd._validate.check_range`) get that key's location; others the table's.
    """
    text = str(exc)
    kind = type(exc) if isinstance(exc, RsdInputError) else RsdInputError  # keeps UnknownNameError
    for key in sorted(keys, key=len, reverse=True):
        for head in (f"{key}: ", f"field {key!r}: "):
            if text.startswith(head):
                return kind(f"{located(source, table, key)}{text[len(head) :]}")
    return kind(f"{located(source, table)}{text}")


def build_options(
    cls: Callable[..., T],
    data: Mapping[str, Any],
    *,
    types_of: Mapping[str, Any],
    source: str | None = None,
    table: str | None = None,
    what: str = "option",
    extra: Mapping[str, Any] | None = None,
) -> T:
    """``cls(**data, **extra)`` after checking ``data``'s keys and types against ``types_of``.

    Parameters
    ----------
    cls : callable
        The options' constructor (a dataclass, or a function building one).
    data : mapping
        The user's values (a TOML table, keyword arguments).
    types_of : mapping of str to annotation
        The allowed keys and their types (:func:`field_types` of a dataclass, or a subset).
    source, table : str, optional
        Where ``data`` came from (a file, a TOML table such as ``"calibration.params"``).
    what : str
        What one key is ("calibration option", "parameter"), for the messages.
    extra : mapping, optional
        Values passed to ``cls`` that ``data`` may not set.
    """
    check_keys(data, types_of, source=source, table=table, what=what)
    for key, value in data.items():
        check_type(value, types_of[key], prefix=located(source, table, key))
    try:
        return cls(**dict(data), **dict(extra or {}))
    except (RsdInputError, TypeError) as exc:
        raise locate_error(exc, data, source=source, table=table) from None
