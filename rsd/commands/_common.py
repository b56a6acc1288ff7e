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
