"""The ``rsd`` command: one entry point, one sub-command per module in :mod:`rsd.commands`.

Each module in ``rsd/commands/`` defines ``register(subparsers)`` which adds its parser and sets
``func`` (called with the parsed namespace, returning an exit code). Commands are discovered, so
a new one is a new file.

Failures a user can cause (a bad value, a bad file, an output path that cannot be written, a
limit exceeded) end as one line ``rsd COMMAND: error: ...`` with exit status 2 and no traceback
(``--debug`` or ``RSD_DEBUG=1`` shows it). Options common to several commands (``--seed``,
``--threads``, ``--device``, counts and sizes) are checked here, from :data:`OPTION_CHECKS`,
before the command starts. A command that fails removes the output paths it created (``--out``,
``--json``), so no partial output is left behind — unless they hold finished work a rerun resumes
from (:data:`RESUMABLE_OUTPUTS`: rendered frames, a training checkpoint, predicted frames). Warnings are shown as one
line ``rsd: warning: ...``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import math
import os
import pkgutil
import re
import shutil
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from rsd import __version__
from rsd._limits import check_limit, check_memory
from rsd._validate import RsdError, RsdInputError, output_error

__all__ = [
    "OPTION_CHECKS",
    "OUTPUT_OPTIONS",
    "RESUMABLE_OUTPUTS",
    "build_parser",
    "check_options",
    "main",
]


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
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the Python traceback of a failure (also: env RSD_DEBUG=1)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    import rsd.commands as commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"rsd.commands.{info.name}")
        module.register(sub)
    _add_debug(parser, top=True)
    return parser


def _add_debug(parser: argparse.ArgumentParser, *, top: bool = False) -> None:
    """``--debug`` on every (sub-)command too, so ``rsd eval ... --debug`` works as well."""
    if not top:
        parser.add_argument(
            "--debug",
            action="store_true",
            default=argparse.SUPPRESS,
            help="show the Python traceback of a failure (also: env RSD_DEBUG=1)",
        )
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):
                _add_debug(child)


# -- checks of options shared by several commands -------------------------------------------------


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _at_least(low: int) -> Callable[[Any, str], None]:
    def check(value: Any, option: str) -> None:
        if isinstance(value, int) and value < low:
            raise RsdInputError(f"{option}: expected an integer >= {low}, got {value}")

    return check


def _count(name: str, low: int) -> Callable[[Any, str], None]:
    """An integer in ``[low, limit name]``."""

    def check(value: Any, option: str) -> None:
        if isinstance(value, int):
            _at_least(low)(value, option)
            check_limit(name, value, option=option)

    return check


def _check_seed(value: Any, option: str) -> None:
    if isinstance(value, int) and not 0 <= value < 2**63:
        raise RsdInputError(f"{option}: expected an integer in [0, 2**63), got {value}")


def _check_max_depth(value: Any, option: str) -> None:
    # An int is a path length (render: -1 = unlimited, as in Mitsuba); a float is metres.
    if isinstance(value, int) and not (value >= 1 or value == -1):
        raise RsdInputError(
            f"{option}: expected a path length >= 1 (or -1: unlimited), got {value}"
        )
    if isinstance(value, float) and not (math.isfinite(value) and value > 0):
        raise RsdInputError(f"{option}: expected a positive depth in metres, got {value}")


_SIZE = re.compile(r"\s*(\d+)\s*[xX]\s*(\d+)\s*")


def _check_size(value: Any, option: str) -> None:
    if isinstance(value, str):
        m = _SIZE.fullmatch(value)
        if m is None:
            return  # the command's own parser reports the format
        sides = (int(m.group(1)), int(m.group(2)))
    elif isinstance(value, tuple) and len(value) == 2:
        sides = value
    else:
        return
    for side in sides:
        if side < 1:
            raise RsdInputError(f"{option}: expected positive sides, got {value!r}")
        check_limit("side", side, option=option)
    # A render film and its buffers: ~64 bytes per pixel (RGB, depth, labels, AOVs, float32).
    check_memory(64.0 * sides[0] * sides[1], what=f"{option} {sides[0]}x{sides[1]}")


_DEVICE = re.compile(r"(cpu|cuda|mps)(:(\d+))?")


def _check_device(value: Any, option: str) -> None:
    if not isinstance(value, str) or value == "auto":
        return
    m = _DEVICE.fullmatch(value)
    if m is None:
        raise RsdInputError(f"{option}: unknown device {value!r}; expected cpu, cuda or cuda:N")
    if m.group(1) == "cpu":
        return
    import torch

    if m.group(1) == "mps":
        if not (getattr(torch.backends, "mps", None) and torch.backends.mps.is_available()):
            raise RsdInputError(f"{option}: {value!r} is not available on this machine")
        return
    n = torch.cuda.device_count() if torch.cuda.is_available() else 0
    index = int(m.group(3) or 0)
    if index >= n:
        have = f"{n} CUDA device(s)" if n else "no CUDA device"
        raise RsdInputError(f"{option}: {value!r} is not available; this machine has {have}")


#: Checks of parsed options by ``dest`` (run before the command): each raises RsdInputError.
OPTION_CHECKS: dict[str, Callable[[Any, str], None]] = {
    "seed": _check_seed,
    "threads": _count("workers", 1),
    "workers": _count("workers", 1),
    "frames": _count("frames", 0),
    "max_frames": _count("frames", 1),
    "epochs": _count("epochs", 1),
    "n_boot": _count("n_boot", 0),
    "iterations": _count("iterations", 1),
    "batch_size": _count("batch_size", 1),
    "spp": _count("spp", 1),
    "max_depth": _check_max_depth,
    "path_length": _check_max_depth,
    "size": _check_size,
    "device": _check_device,
}


def check_options(args: argparse.Namespace) -> None:
    """Run :data:`OPTION_CHECKS` on the options ``args`` has (``None``: not given)."""
    for dest, check in OPTION_CHECKS.items():
        value = getattr(args, dest, None)
        if value is not None and not isinstance(value, bool):
            check(value, _flag(dest))


# -- outputs of a failed command ------------------------------------------------------------------

#: Output options (``dest``) whose path a failed command removes again when it created it.
#: (``bench run --results`` is not one: a failed run keeps its finished tasks, to resume.)
OUTPUT_OPTIONS = ("out", "json")


def _has_files(folder: Path) -> bool:
    return folder.is_dir() and any(f.is_file() for f in folder.iterdir())


#: Commands whose output, once it holds finished work, a rerun resumes from: a failure keeps it
#: then (a rendered frame, a per-epoch checkpoint, a predicted frame), and removes it otherwise.
RESUMABLE_OUTPUTS: dict[str, Callable[[Path], bool]] = {
    "render": lambda out: _has_files(out / "rgb"),
    "train": lambda out: (out / "last.pt").is_file(),
    "kitti": _has_files,  # kitti predict: one finished .npy per frame
}


def _new_outputs(args: argparse.Namespace) -> list[Path]:
    """Output paths given in ``args`` that do not exist yet (a failure removes them again)."""
    out = []
    for dest in OUTPUT_OPTIONS:
        value = getattr(args, dest, None)
        if isinstance(value, str | os.PathLike) and not os.path.lexists(value):
            out.append(Path(value))
    return out


def _remove_outputs(paths: Sequence[Path]) -> None:
    for path in paths:
        with contextlib.suppress(OSError):
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            elif path.exists() or path.is_symlink():
                path.unlink()


@contextlib.contextmanager
def _one_line_warnings() -> Iterator[None]:
    """Format warnings as ``rsd: warning: MESSAGE`` (no file, line or source)."""
    previous = warnings.formatwarning

    def one_line(message: Any, category: Any, filename: str, lineno: int, line: Any = None) -> str:
        return "rsd: warning: " + " ".join(str(message).split()) + "\n"

    warnings.formatwarning = one_line
    try:
        yield
    finally:
        warnings.formatwarning = previous


def _error_text(exc: BaseException) -> str:
    """The one-line message of an expected failure."""
    if isinstance(exc, OSError) and not isinstance(exc, RsdError):
        if exc.filename is None:
            return " ".join(str(exc).split()) or type(exc).__name__
        return str(output_error(exc.filename, exc, action="cannot read or write"))
    if isinstance(exc, MemoryError):
        return f"out of memory ({exc or 'allocation failed'}); use smaller sizes or counts"
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``rsd`` command line; returns the process exit code."""
    from rsd._alloc import tune_allocator

    tune_allocator()  # numpy's arrays reused from the heap, not mapped anew (rsd._alloc)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    debug = bool(args.debug) or os.environ.get("RSD_DEBUG", "") not in ("", "0")
    name = args.command
    created = _new_outputs(args)
    with _one_line_warnings():
        try:
            check_options(args)
            return int(args.func(args) or 0)
        except BrokenPipeError:
            # The reader of stdout went away (`rsd bench list | head`): not the command's
            # failure, so nothing it wrote is removed and no error is printed. What is still
            # buffered for stdout goes to devnull, so the interpreter's exit does not fail again.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return 141  # 128 + SIGPIPE, as a shell reports a command a closed pipe stopped
        except (RsdError, OSError, MemoryError) as exc:
            resumable = RESUMABLE_OUTPUTS.get(args.command)
            _remove_outputs([p for p in created if resumable is None or not resumable(p)])
            if debug:
                traceback.print_exc()
            print(f"rsd {name}: error: {_error_text(exc)}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"rsd {name}: interrupted; finished work is kept", file=sys.stderr)
            return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
