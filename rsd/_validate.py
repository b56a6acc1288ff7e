"""One validation helper for the public boundary (loaders, CLI, public functions).

Messages say what was expected and what came, and name the file or field when there is one.
Inside the numeric core, trust the types.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["RsdError", "RsdInputError", "check_array", "check_choice", "check_range", "where"]


class RsdError(Exception):
    """Base class of the errors rsd raises on purpose."""


class RsdInputError(RsdError, ValueError):
    """Bad input: a file, a field or an argument that is not what was expected."""


def where(source: str | Path | None, field: str | None = None) -> str:
    """Format the location prefix of an error message: ``"file.exr: field 'Z': "``."""
    parts = []
    if source is not None:
        parts.append(str(source))
    if field is not None:
        parts.append(f"field {field!r}")
    return (": ".join(parts) + ": ") if parts else ""


def check_array(
    value: Any,
    *,
    name: str,
    ndim: int | tuple[int, ...] | None = None,
    shape: tuple[int | None, ...] | None = None,
    dtype_kind: str | None = None,
    source: str | Path | None = None,
) -> NDArray[Any]:
    """Return ``value`` as an ndarray after checking its dimensions, shape and dtype kind.

    Parameters
    ----------
    value : array_like
        The value to check.
    name : str
        Name used in the error message (an argument or a field).
    ndim : int or tuple of int, optional
        Allowed number(s) of dimensions.
    shape : tuple of (int or None), optional
        Expected shape; ``None`` entries match any size.
    dtype_kind : str, optional
        Allowed numpy dtype kinds, e.g. ``"fiu"`` for numbers, ``"b"`` for bool.
    source : str or Path, optional
        The file the value came from, for the message.
    """
    prefix = where(source)
    try:
        arr = np.asarray(value)
    except Exception as exc:  # pragma: no cover - numpy raises many kinds here
        raise RsdInputError(f"{prefix}{name}: expected an array, got {type(value).__name__}") from exc
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else ndim
        if arr.ndim not in allowed:
            raise RsdInputError(
                f"{prefix}{name}: expected {' or '.join(f'{n}-D' for n in allowed)} array, "
                f"got shape {arr.shape}"
            )
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise RsdInputError(f"{prefix}{name}: expected shape {want}, got {arr.shape}")
    if dtype_kind is not None and arr.dtype.kind not in dtype_kind:
        raise RsdInputError(f"{prefix}{name}: expected dtype kind in {dtype_kind!r}, got {arr.dtype}")
    return arr


def check_choice(value: Any, choices: Iterable[Any], *, name: str, source: str | Path | None = None) -> Any:
    """Check that ``value`` is one of ``choices``; the error lists the known ones."""
    known = list(choices)
    if value not in known:
        raise RsdInputError(
            f"{where(source)}{name}: unknown value {value!r}; known: {', '.join(map(str, known))}"
        )
    return value


def check_range(
    value: Any,
    *,
    name: str,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    source: str | Path | None = None,
) -> Any:
    """Check ``low <= value <= high`` (or open bounds); the error gives the allowed range."""
    lo_ok = low is None or (value > low if low_open else value >= low)
    hi_ok = high is None or (value < high if high_open else value <= high)
    if not (lo_ok and hi_ok):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        rng = f"{'(' if low_open else '['}{lo}, {hi}{')' if high_open else ']'}"
        raise RsdInputError(f"{where(source)}{name}: {value!r} is outside the allowed range {rng}")
    return value
