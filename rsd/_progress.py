"""Progress bars for long work (tqdm), quiet when not on a terminal unless asked."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

from tqdm import tqdm

T = TypeVar("T")

__all__ = ["progress"]


def progress(iterable: Iterable[T], *, desc: str, total: int | None = None, **kwargs: Any) -> Iterator[T]:
    """Wrap ``iterable`` in a progress bar on stderr.

    Bars are shown on a terminal, or always when ``RSD_PROGRESS=1``; ``RSD_PROGRESS=0`` hides them.
    """
    env = os.environ.get("RSD_PROGRESS")
    disable = (env == "0") if env is not None else not sys.stderr.isatty()
    yield from tqdm(iterable, desc=desc, total=total, disable=disable, dynamic_ncols=True, **kwargs)
