"""One CLI grammar: every flag name means one thing in every command (walks the argparse tree)."""

from __future__ import annotations

import argparse
from collections import defaultdict

import pytest

from rsd.cli import build_parser, main


def _parsers(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def _meaning(action: argparse.Action) -> tuple[str, str, str, str]:
    """What a flag takes: its action kind, value type, metavar and count (not its help wording)."""
    kind = type(action).__name__
    typ = getattr(action.type, "__name__", repr(action.type)) if action.type is not None else "str"
    if action.choices is not None:
        typ = "str"  # a choice of names is a name; which names depends on the command
    if isinstance(
        action,
        (
            argparse._StoreTrueAction,
            argparse._StoreFalseAction,
            argparse._VersionAction,
            argparse._HelpAction,
        ),
    ):
        typ = "-"
    metavar = action.metavar if isinstance(action.metavar, str) else ""
    return kind, typ, metavar, str(action.nargs)


def _flag_table() -> dict[str, dict[tuple[str, ...], list[str]]]:
    table: dict[str, dict[tuple[str, ...], list[str]]] = defaultdict(lambda: defaultdict(list))
    for path, parser in _parsers(build_parser()):
        for action in parser._actions:
            for flag in action.option_strings:
                if flag.startswith("--"):
                    table[flag][_meaning(action)].append(" ".join(("rsd", *path)))
    return table


def test_no_flag_name_has_two_meanings() -> None:
    conflicts = {
        flag: {" / ".join(m): cmds for m, cmds in meanings.items()}
        for flag, meanings in _flag_table().items()
        if len(meanings) > 1
    }
    assert not conflicts, "flags used with two meanings:\n" + "\n".join(
        f"{flag}: {detail}" for flag, detail in sorted(conflicts.items())
    )


def test_outputs_are_out_and_sizes_are_width_by_height() -> None:
    table = _flag_table()
    # every output flag is --out; no command has --output/--results-out style synonyms in help
    assert {m[2] for m in table["--size"]} == {"WIDTHxHEIGHT"}
    assert {m[2] for m in table["--frames"]} == {"N"}
    assert {m[2] for m in table["--frame-range"]} == {"START:STOP"}
    assert "--batch" not in table or all(m[1] == "int" for m in table["--batch"])
    for path, parser in _parsers(build_parser()):
        names = {f for a in parser._actions for f in a.option_strings}
        assert not names & {"--output", "--output-dir", "--outdir"}, path


@pytest.mark.parametrize(
    "argv",
    [
        ["sensors", "lidar", "d", "--frames", "0:2"],
        ["teachers", "run", "--teacher", "metric-emulator", "d", "--frames", "0:2"],
    ],
)
def test_frames_slice_points_to_frame_range(argv: list[str], capsys) -> None:
    with pytest.raises(SystemExit):
        main(argv)
    assert "--frame-range" in capsys.readouterr().err
