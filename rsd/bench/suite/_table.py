"""Reading TOML tables: every key must be consumed, types and ranges checked, errors located."""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from types import MappingProxyType
from typing import Any

from rsd._validate import RsdInputError, check_choice, check_range, where

__all__ = ["Table", "check_type", "read_int", "read_names", "read_params"]


class Table:
    """A TOML table being read: every key must be consumed, the rest are errors."""

    def __init__(self, data: Any, *, path: str, source: str) -> None:
        if not isinstance(data, dict):
            raise RsdInputError(f"{where(source, path)}expected a table, got {type(data).__name__}")
        self.data = data
        self.path = path
        self.source = source
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def get(
        self, name: str, default: Any = ..., *, kind: type | tuple[type, ...] | None = None
    ) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is ...:
                raise RsdInputError(f"{where(self.source, self.key(name))}required key is missing")
            return default
        value = self.data[name]
        if kind is not None:
            check_type(value, kind, source=self.source, key=self.key(name))
        return value

    def table(self, name: str, *, required: bool = False) -> Table:
        if required or name in self.data:
            return Table(self.get(name), path=self.key(name), source=self.source)
        self.used.add(name)
        return Table({}, path=self.key(name), source=self.source)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            known = ", ".join(sorted(self.used))
            raise RsdInputError(
                f"{where(self.source, self.key(unknown[0]))}unknown key; known keys here: {known}"
            )


def _type_name(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(k.__name__ for k in kinds)


def check_type(value: Any, kind: type | tuple[type, ...], *, source: str, key: str) -> None:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    ok = isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        ok = True
    if not ok:
        raise RsdInputError(
            f"{where(source, key)}expected {_type_name(kind)}, got {type(value).__name__} {value!r}"
        )


def read_int(
    t: Table, name: str, default: Any = ..., *, low: int | None = None, high: int | None = None
) -> int:
    value = t.get(name, default, kind=int)
    check_range(value, name=f"field {t.key(name)!r}", low=low, high=high, source=t.source)
    return int(value)


def read_names(
    t: Table,
    name: str,
    default: Any = ...,
    *,
    known: Iterable[str] | None,
    allow_all: bool = False,
    allow_empty: bool = False,
) -> tuple[str, ...]:
    value = t.get(name, default, kind=(list, str))
    known_list = None if known is None else list(known)
    if isinstance(value, str):
        if allow_all and value == "all" and known_list is not None:
            return tuple(known_list)
        value = [value]
    out: list[str] = []
    for i, item in enumerate(value):
        check_type(item, str, source=t.source, key=f"{t.key(name)}[{i}]")
        if known_list is not None:
            check_choice(item, known_list, name=f"field {t.key(name)!r}", source=t.source)
        if item in out:
            raise RsdInputError(f"{where(t.source, t.key(name))}{item!r} is listed twice")
        out.append(item)
    if not out and not allow_empty:
        raise RsdInputError(f"{where(t.source, t.key(name))}expected at least one name, got none")
    return tuple(out)


def read_params(t: Table, name: str) -> Mapping[str, Any]:
    """A parameter table, read-only (the suite is immutable)."""
    value = t.get(name, {}, kind=dict)
    return MappingProxyType(copy.deepcopy(value))
