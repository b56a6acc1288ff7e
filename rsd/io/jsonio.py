"""JSON files: strict text (NaN and ±inf become ``null``), atomic writes, reads naming the file."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rsd._validate import RsdInputError, where
from rsd.io.atomic import _atomic_target
from rsd.io.paths import PathLike, _existing, _path


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serialisable")


def _finite(obj: Any) -> Any:
    """``obj`` with NaN/inf floats (Python, numpy, inside containers and arrays) as ``None``."""
    if isinstance(obj, float | np.floating):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, Mapping):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def json_text(
    obj: Any, *, indent: int | None = 2, sort_keys: bool = False, source: PathLike | None = None
) -> str:
    """``obj`` as strict JSON text (RFC 8259): NaN and ±inf become ``null``.

    numpy scalars and arrays and paths are converted; anything else not JSON-serialisable
    raises :class:`~rsd._validate.RsdInputError` (naming ``source`` when given).
    """
    try:
        return json.dumps(
            _finite(obj), indent=indent, default=_json_default, sort_keys=sort_keys, allow_nan=False
        )
    except (TypeError, ValueError) as exc:
        raise RsdInputError(
            f"{where(None if source is None else Path(source))}cannot write as JSON: {exc}"
        ) from exc


def write_json_atomic(path: PathLike, obj: Any, *, indent: int | None = 2) -> Path:
    """Write ``obj`` as strict JSON atomically (see :func:`json_text`: NaN/inf become ``null``).

    Raises
    ------
    RsdInputError
        ``obj`` is not JSON-serialisable.
    RsdOutputError
        Disk full, read-only file system, no permission, or ``path`` is a folder.
    """
    p = _path(path)
    text = json_text(obj, indent=indent, source=p)
    with _atomic_target(p) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")
    return p


def read_json(path: PathLike) -> Any:
    """Read a JSON file; a missing file or a syntax error raises an error naming the file."""
    p = _existing(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise RsdInputError(
            f"{p}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from exc
    except UnicodeDecodeError as exc:
        raise RsdInputError(f"{p}: not a UTF-8 text file") from exc
