"""Helpers shared by the sub-commands: parser construction with an example in the epilog."""

from __future__ import annotations

import argparse
from typing import Any


def add_command(subparsers: Any, name: str, *, help: str, description: str, example: str) -> argparse.ArgumentParser:
    """Add a sub-command parser whose ``--help`` ends with a worked example."""
    return subparsers.add_parser(  # type: ignore[no-any-return]
        name,
        help=help,
        description=description,
        epilog=f"example:\n  {example}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def command_line(words: list[str], config: dict[str, Any]) -> list[str]:
    """The resolved command, every option spelled out, so a run can be repeated exactly.

    ``words`` is the command (``["rsd", "eval"]``); ``config`` maps option names (``min_depth``)
    to values: booleans become bare flags, other values ``--flag value``.
    """
    argv = list(words)
    for key, value in config.items():
        flag = "--" + key.replace("_", "-")
        if isinstance(value, bool):
            argv += [flag] if value else []
        else:
            argv += [flag, str(value)]
    return argv
