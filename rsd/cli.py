"""The ``rsd`` command: one entry point, one sub-command per module in :mod:`rsd.commands`.

Each module in ``rsd/commands/`` defines ``register(subparsers)`` which adds its parser and sets
``func`` (called with the parsed namespace, returning an exit code). Commands are discovered, so
a new one is a new file.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from rsd import __version__
from rsd._validate import RsdError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every discovered sub-command."""
    parser = argparse.ArgumentParser(
        prog="rsd",
        description=(
            "RANSAC-Scaled Depth: render synthetic drives, emulate LiDAR and depth teachers, "
            "calibrate relative depth to metric scale, evaluate, train students, report."
        ),
        epilog="Run 'rsd COMMAND --help' for a command's options and an example.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"rsd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    import rsd.commands as commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"rsd.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``rsd`` command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except RsdError as exc:
        print(f"rsd {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"rsd {args.command}: interrupted; finished work is kept", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
