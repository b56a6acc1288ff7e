"""Helpers shared by the sub-commands: parser construction with an example in the epilog, and
the options every command spells the same way."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_command(
    subparsers: Any, name: str, *, help: str, description: str, example: str
) -> argparse.ArgumentParser:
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


# ---------------------------------------------------------------------------------------------
# One grammar for every command (checked by tests/commands/test_grammar.py):
#   sizes are WIDTHxHEIGHT; --frames N is a count and --frame-range START:STOP a slice;
#   --batch-size B; --out OUT names every output file or folder; the thing a command works on
#   (a drive, a results folder) is positional, inputs with a role (--pred, --gt, --metric) are flags.


def width_height(text: str) -> tuple[int, int]:
    """``--size WIDTHxHEIGHT`` (e.g. ``1242x375``) → ``(width, height)``, both >= 1."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT, e.g. 1242x375, got {text!r}"
        ) from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"expected a positive WIDTHxHEIGHT, got {text!r}")
    return w, h


def frame_count(text: str) -> int:
    """``--frames N``: a count of frames (0 = all); ``START:STOP`` points to ``--frame-range``."""
    if ":" in text:
        raise argparse.ArgumentTypeError(
            f"--frames is a count of frames; for the slice {text} write --frame-range {text}"
        )
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number of frames N >= 0, got {text!r}"
        ) from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number of frames N >= 0, got {value}")
    return value


def frame_range(text: str) -> slice:
    """``--frame-range START:STOP`` (either side optional) as a :class:`slice`."""
    start, sep, stop = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return slice(int(start) if start else None, int(stop) if stop else None)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected START:STOP (either side optional), got {text!r}"
        ) from None


def add_frame_options(p: argparse.ArgumentParser) -> None:
    """``--frames N`` (count, default all) and ``--frame-range START:STOP`` (slice, default all)."""
    p.add_argument(
        "--frames",
        type=frame_count,
        default=0,
        metavar="N",
        help="process at most N frames, after --frame-range (default: all)",
    )
    p.add_argument(
        "--frame-range",
        type=frame_range,
        default=None,
        metavar="START:STOP",
        help="frame indices START…STOP-1, either side optional (default: all)",
    )


def select_frames(args: argparse.Namespace, n: int) -> list[int]:
    """The frame indices within ``0 … n-1`` chosen by :func:`add_frame_options`."""
    from rsd._validate import RsdInputError

    indices = list(range(n))
    if args.frame_range is not None:
        indices = indices[args.frame_range]
    if args.frames:
        indices = indices[: args.frames]
    if not indices:
        raise RsdInputError(f"--frame-range/--frames select no frame of the {n} there are")
    return indices


def add_out(
    p: argparse.ArgumentParser,
    *,
    help: str,
    required: bool = False,
    default: Any = None,
    aliases: tuple[str, ...] = (),
) -> None:
    """``--out OUT``, the one name of an output file or folder; ``aliases`` are old names kept
    working but hidden from ``--help``."""
    p.add_argument("--out", type=Path, required=required, default=default, metavar="OUT", help=help)
    for alias in aliases:
        p.add_argument(alias, type=Path, dest="out", metavar="OUT", help=argparse.SUPPRESS)


def add_batch_size(
    p: argparse.ArgumentParser, *, default: int | None, help: str, aliases: tuple[str, ...] = ()
) -> None:
    """``--batch-size B``; ``aliases`` (e.g. the old ``--batch``) are hidden."""
    p.add_argument("--batch-size", type=int, default=default, metavar="B", help=help)
    for alias in aliases:
        p.add_argument(alias, type=int, dest="batch_size", metavar="B", help=argparse.SUPPRESS)
