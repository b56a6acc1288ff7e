"""rsd's one registry type: an ordered name → object mapping with lazy ``"module:attr"`` entries.

Every pluggable set of rsd is a :class:`Registry`: calibration estimators, support strategies, fit
spaces, fit regions and methods (:mod:`rsd.calib`), evaluation crops (:data:`rsd.crops.CROPS`),
teachers (:data:`rsd.teachers.TEACHERS`), student losses and presets, bench executors.

* ``REG.register(name, item)`` adds an object; ``REG.register(name, "package.module:attr")``
  adds a *lazy* entry that is imported on first lookup, so listing names (``REG.names()``,
  ``name in REG``) never imports the module (``import rsd`` stays free of torch and friends).
* Looking up an unknown name raises :class:`UnknownNameError` (both an ``RsdInputError`` and a
  ``KeyError``) whose message lists the known names and, when one is close, says "did you mean".
* Each entry may carry a one-line ``summary`` for ``--help`` and listings (:meth:`Registry.describe`).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Iterator, Mapping
from typing import Any, Generic, TypeVar

from rsd._validate import RsdInputError, did_you_mean

__all__ = ["Registry", "UnknownNameError", "did_you_mean", "unknown_name_message"]

T = TypeVar("T")


class UnknownNameError(RsdInputError, KeyError):
    """A registry lookup with a name that is not registered; the message lists the known names."""

    def __str__(self) -> str:  # KeyError would print the repr of the message
        return str(self.args[0]) if self.args else ""


def unknown_name_message(kind: str, name: object, known: Iterable[str]) -> str:
    """``"unknown <kind> 'x' (did you mean 'y'?); known: a, b, c"``."""
    names = list(known)
    return f"unknown {kind} {name!r}{did_you_mean(name, names)}; known: {', '.join(names)}"


class _Lazy:
    """A ``"module:attr"`` entry not imported yet."""

    __slots__ = ("target",)

    def __init__(self, target: str) -> None:
        module, sep, attr = target.partition(":")
        if not (module and sep and attr):
            raise RsdInputError(f"lazy registry entry: expected 'module:attr', got {target!r}")
        self.target = target

    def load(self) -> Any:
        module, _, attr = self.target.partition(":")
        obj: Any = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
        return obj


class Registry(Mapping[str, T], Generic[T]):
    """An ordered, read-mostly mapping from names to registered objects.

    Parameters
    ----------
    kind : str
        What the registry holds ("estimator", "teacher", ...), used in error messages.

    Notes
    -----
    Iterating, ``len``, ``in`` and :meth:`names` never resolve lazy entries; ``REG[name]``,
    ``REG.get(name)``, ``values()`` and ``items()`` do (each entry is imported once).
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, Any] = {}
        self._summaries: dict[str, str] = {}

    @classmethod
    def of(cls, kind: str, items: Mapping[str, T]) -> Registry[T]:
        """A registry holding ``items`` (plain values, never lazy), in their order."""
        reg: Registry[T] = cls(kind)
        for name, item in items.items():
            reg.register(name, item, lazy=False)
        return reg

    def register(
        self, name: str, item: T | str, *, summary: str = "", lazy: bool | None = None
    ) -> T | str:
        """Register ``item`` under ``name``; a name may be registered only once.

        ``item`` may be a ``"module:attr"`` string, imported on first lookup (a lazy entry);
        ``lazy=False`` registers a string as a plain value. Returns ``item``.
        """
        if not isinstance(name, str) or not name:
            raise RsdInputError(f"{self.kind}: expected a non-empty name, got {name!r}")
        if name in self._items:
            raise RsdInputError(f"{self.kind} {name!r} is already registered")
        is_lazy = isinstance(item, str) if lazy is None else lazy
        self._items[name] = _Lazy(item) if is_lazy else item  # type: ignore[arg-type]
        self._summaries[name] = summary or str(getattr(item, "summary", "") or "")
        return item

    def __getitem__(self, name: str) -> T:
        try:
            item = self._items[name]
        except (KeyError, TypeError):
            raise UnknownNameError(unknown_name_message(self.kind, name, self._items)) from None
        if isinstance(item, _Lazy):
            item = self._items[name] = item.load()
            if not self._summaries.get(name):
                self._summaries[name] = str(getattr(item, "summary", "") or "")
        return item  # type: ignore[no-any-return]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order (no lazy entry is imported)."""
        return tuple(self._items)

    def describe(self) -> dict[str, str]:
        """``name -> one-line summary`` of every entry, in registration order."""
        return {name: self._summaries.get(name, "") for name in self._items}

    def check(self, name: object, *, where: str = "") -> str:
        """Return ``name`` if registered, else raise :class:`UnknownNameError` (prefixed by ``where``).

        Nothing is imported: a cheap validity check for loaders.
        """
        if isinstance(name, str) and name in self._items:
            return name
        raise UnknownNameError(where + unknown_name_message(self.kind, name, self._items))

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._items)})"
