"""One validation helper for the public boundary (loaders, CLI, public functions).

Messages say what was expected and what came, and name the file or field when there is one.
Inside the numeric core, trust the types.
"""

from __future__ import annotations

import difflib
import errno
import numbers
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "RsdError",
    "RsdInputError",
    "RsdLimitError",
    "RsdOutputError",
    "check_array",
    "check_choice",
    "check_range",
    "did_you_mean",
    "output_error",
    "where",
]


class RsdError(Exception):
    """Base class of the errors rsd raises on purpose."""


class RsdInputError(RsdError, ValueError):
    """Bad input: a file, a field or an argument that is not what was expected."""


class RsdLimitError(RsdInputError):
    """A count, size or iteration number above its named limit (see :mod:`rsd._limits`)."""


class RsdOutputError(RsdError, OSError):
    """An output could not be written: disk full, read-only, no permission, not a folder, ...

    The message names the path and the cause; nothing partial is left at the path.
    """


#: Causes of a failed write by errno, in words a user can act on.
_OS_CAUSES = {
    errno.ENOSPC: "disk full (no space left on the device)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EISDIR: "is a folder, expected a file",
    errno.ENOTDIR: "a parent path is a file, not a folder",
    errno.ENAMETOOLONG: "file name too long",
    errno.EFBIG: "file too large for the file system",
    errno.EIO: "input/output error",
}


def _nearly_full(path: Path) -> bool:
    """True when the file system holding ``path`` has (almost) no space left for us."""
    for folder in (path, *path.parents):
        try:
            st = os.statvfs(folder)
        except (OSError, AttributeError):
            continue
        return st.f_bavail * st.f_frsize < 64 * 1024
    return False


def output_error(path: str | Path, exc: OSError, *, action: str = "cannot write") -> RsdOutputError:
    """The :class:`RsdOutputError` for an ``OSError`` raised while writing ``path``.

    ``"out/c.exr: cannot write: disk full (no space left on the device)"``.
    """
    cause = _OS_CAUSES.get(exc.errno or -1) or exc.strerror or str(exc)
    if exc.errno is None and _nearly_full(Path(path)):
        # numpy's tofile says "N requested and M written", without an errno, on a full disk
        cause = f"{_OS_CAUSES[errno.ENOSPC]}; {exc}"
    err = RsdOutputError(f"{path}: {action}: {cause}")
    err.errno = exc.errno
    return err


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
        raise RsdInputError(
            f"{prefix}{name}: expected an array, got {type(value).__name__}"
        ) from exc
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else ndim
        if arr.ndim not in allowed:
            raise RsdInputError(
                f"{prefix}{name}: expected {' or '.join(f'{n}-D' for n in allowed)} array, "
                f"got shape {arr.shape}"
            )
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape)
        ):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise RsdInputError(f"{prefix}{name}: expected shape {want}, got {arr.shape}")
    if dtype_kind is not None and arr.dtype.kind not in dtype_kind:
        raise RsdInputError(
            f"{prefix}{name}: expected dtype kind in {dtype_kind!r}, got {arr.dtype}"
        )
    return arr


def check_choice(
    value: Any, choices: Iterable[Any], *, name: str, source: str | Path | None = None
) -> Any:
    """Check that ``value`` is one of ``choices``; the error lists the known ones."""
    known = list(choices)
    if value not in known:
        hint = did_you_mean(value, [str(k) for k in known])
        raise RsdInputError(
            f"{where(source)}{name}: unknown value {value!r}{hint}; known: {', '.join(map(str, known))}"
        )
    return value


def did_you_mean(name: object, known: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``known`` to ``name`` (difflib), else ``""``."""
    if not isinstance(name, str):
        return ""
    near = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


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
    """Check ``low <= value <= high`` (or open bounds); the error gives the allowed range.

    A value that is not a real number (a string, None, a bool) raises as well.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise RsdInputError(
            f"{where(source)}{name}: expected a number, got {type(value).__name__} {value!r:.40}"
        )
    v = value if isinstance(value, int | float) else float(value)  # numpy scalars, Fraction, ...
    lo_ok = low is None or (v > low if low_open else v >= low)
    hi_ok = high is None or (v < high if high_open else v <= high)
    if not (lo_ok and hi_ok):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        rng = f"{'(' if low_open else '['}{lo}, {hi}{')' if high_open else ']'}"
        raise RsdInputError(f"{where(source)}{name}: {value!r} is outside the allowed range {rng}")
    return value
