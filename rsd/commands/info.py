"""``rsd info``: what this machine gives rsd (versions, commit, CPU, load; with ``--full`` the
Mitsuba variant, LLVM, torch device). The facts are :func:`rsd.provenance.environment`.

Without ``--full`` nothing heavy is imported (versions come from the installed packages'
metadata), so it answers in well under a second.
"""

from __future__ import annotations

import argparse
from typing import Any

from rsd.commands._common import add_command


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "info",
        help="show versions, the Mitsuba variant rsd will use, torch device, Ray",
        description="Print rsd's view of this machine: versions of rsd and its dependencies; with "
        "--full also the Mitsuba variant and why, LLVM, torch device and threads (imports them: seconds).",
        example="rsd info --full",
    )
    p.add_argument(
        "--full",
        action="store_true",
        help="also import Mitsuba and torch to report the variant, LLVM, device and threads",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rsd.provenance import environment

    facts = environment(full=args.full)
    width = max(len(k) for k in facts)
    for key, value in facts.items():
        shown = " ".join(f"{v:.2f}" for v in value) if key == "load" else value
        print(f"{key:<{width}}  {shown}")
    return 0
