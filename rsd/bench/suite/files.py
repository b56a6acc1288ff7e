"""Finding suite files: the shipped ones (package data) by name, or a path; loading them."""

from __future__ import annotations

import sys
from pathlib import Path

from rsd._registry import unknown_name_message
from rsd._validate import RsdInputError
from rsd.bench.suite.parse import suite_from_dict
from rsd.bench.suite.spec import Suite

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["SUITES_DIR", "list_suites", "load_suite", "suite_path"]

#: The shipped suites (package data: ``rsd/data/suites/``).
SUITES_DIR = Path(__file__).resolve().parents[2] / "data" / "suites"


def list_suites(folder: Path | None = None) -> list[str]:
    """Names of the suites in ``folder`` (default :data:`SUITES_DIR`), sorted."""
    folder = SUITES_DIR if folder is None else folder
    return sorted(p.stem for p in folder.glob("*.toml"))


def suite_path(name_or_path: str | Path, *, folder: Path | None = None) -> Path:
    """Resolve a suite name (``rsd/data/suites/<name>.toml``) or a path to an existing TOML file."""
    folder = SUITES_DIR if folder is None else folder
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.is_file():
        if not candidate.is_file():
            raise RsdInputError(f"{candidate}: no such suite file")
        return candidate
    named = folder / f"{name_or_path}.toml"
    if not named.is_file():
        raise RsdInputError(
            f"{unknown_name_message('suite', str(name_or_path), list_suites(folder))} "
            f"(in {folder}), or give a path to a .toml file"
        )
    return named


def load_suite(name_or_path: str | Path, *, folder: Path | None = None) -> Suite:
    """Load and validate a suite by name or path (see :func:`suite_from_dict`)."""
    path = suite_path(name_or_path, folder=folder)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise RsdInputError(f"{path}: not valid TOML: {exc}") from exc
    return suite_from_dict(data, source=str(path))
