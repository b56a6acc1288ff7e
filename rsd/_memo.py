"""A small least-recently-used memo: values computed once per key, the last ``maxsize`` kept.

For in-process reuse of arrays that are costly to compute and whose keys are plain tuples (the
LiDAR sweeps a drive's frames share, the relative teacher's noise-free target an outlier sweep
reuses across settings). ``functools.lru_cache`` does not fit: its arguments must be the key,
and these computations take arrays and generators that are not.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

from rsd._validate import check_range

__all__ = ["LruMemo"]

T = TypeVar("T")


class LruMemo(Generic[T]):
    """Values by key, computed by the caller's function on a miss; the least recently used go
    first beyond ``maxsize``. ``hits`` and ``misses`` count the lookups."""

    def __init__(self, maxsize: int) -> None:
        check_range(maxsize, name="maxsize", low=1)
        self.maxsize = int(maxsize)
        self._items: OrderedDict[Hashable, T] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def get(self, key: Hashable, compute: Callable[[], T]) -> T:
        """The value under ``key``, from ``compute()`` when it is not held."""
        if key in self._items:
            self._items.move_to_end(key)
            self.hits += 1
            return self._items[key]
        self.misses += 1
        value = compute()
        self._items[key] = value
        while len(self._items) > self.maxsize:
            self._items.popitem(last=False)
        return value
