"""Package namespaces that import their modules on first use (PEP 562 ``__getattr__``).

A package ``__init__`` that imports every submodule makes ``import rsd.pkg.light`` pay for the
heavy ones too (trimesh ~1.6 s, Mitsuba's wrappers): Python runs the package's ``__init__``
before any submodule. :func:`lazy_names` keeps the public names in the package and loads each
one's module when the name is first read.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_names(
    package: str, homes: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, whose name ``n`` lives in ``package.homes[n]``."""

    def __getattr__(name: str) -> Any:
        if name in homes:
            return getattr(importlib.import_module(f"{package}.{homes[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(homes)

    return __getattr__, __dir__
