"""Progress bars for long work (tqdm), quiet when not on a terminal unless asked."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

from tqdm import tqdm

T = TypeVar("T")

__all__ = ["progress", "progress_bar"]


def progress(
    iterable: Iterable[T], *, desc: str, total: int | None = None, **kwargs: Any
) -> Iterator[T]:
    """Wrap ``iterable`` in a progress bar on stderr.

    Bars are shown on a terminal, or always when ``RSD_PROGRESS=1``; ``RSD_PROGRESS=0`` hides them.
    """
    yield from progress_bar(iterable, desc=desc, total=total, **kwargs)


def progress_bar(
    iterable: Iterable[T], *, desc: str, total: int | None = None, **kwargs: Any
) -> tqdm:
    """Like :func:`progress`, but return the ``tqdm`` object itself (for ``set_postfix``).

    ``disable=True`` in ``kwargs`` hides the bar whatever ``RSD_PROGRESS`` says.
    """
    forced_off = bool(kwargs.pop("disable", False))
    env = os.environ.get("RSD_PROGRESS")
    disable = forced_off or ((env == "0") if env is not None else not sys.stderr.isatty())
    return tqdm(iterable, desc=desc, total=total, disable=disable, dynamic_ncols=True, **kwargs)
