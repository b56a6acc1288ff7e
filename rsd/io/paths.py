"""Path arguments: str or ``os.PathLike`` checked into a :class:`~pathlib.Path`, existing files, known suffixes."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rsd._validate import RsdInputError

PathLike = str | os.PathLike[str]


def _suffix(path: Path, known: Mapping[str, Any], what: str) -> str:
    ext = path.suffix.lower()
    if ext not in known:
        raise RsdInputError(
            f"{path}: unknown {what} format {ext or '(no extension)'!r}; known: {', '.join(known)}"
        )
    return ext


def _path(path: Any, *, name: str = "path") -> Path:
    """``path`` as a Path; anything but a str or an os.PathLike of str raises RsdInputError."""
    if isinstance(path, str) and path:
        return Path(path)
    if isinstance(path, os.PathLike):
        value = os.fspath(path)
        if isinstance(value, str) and value:
            return Path(value)
    raise RsdInputError(
        f"{name}: expected a file path (str or Path), got {type(path).__name__} {path!r:.40}"
    )


def _existing(path: PathLike) -> Path:
    p = _path(path)
    if not p.is_file():
        raise RsdInputError(f"{p}: no such file" if not p.exists() else f"{p}: not a regular file")
    return p
