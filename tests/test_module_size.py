"""No module of ``rsd`` is over 400 lines unless its docstring says why.

A file over :data:`MAX_LINES` lines (counted as ``wc -l`` does) must hold one concept that is
long, and its module docstring must say so in a sentence starting ``Long because:``; a file that
holds several concepts is split into modules by concept instead. There is no exemption list.

Before the split of rsd issue 14 this test failed for 23 modules, ``rsd/io.py`` (901 lines),
``rsd/bench/stages.py`` (804) and ``rsd/scene/builder.py`` (707) the longest.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "rsd"
MAX_LINES = 400
REASON = "Long because:"


def line_count(text: str) -> int:
    """Lines as ``wc -l`` counts them: newline characters."""
    return text.count("\n")


def unexplained_long_modules(root: Path) -> list[str]:
    """``'path (N lines)'`` of every module over :data:`MAX_LINES` lines without a reason."""
    found = []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        n = line_count(text)
        if n <= MAX_LINES:
            continue
        doc = ast.get_docstring(ast.parse(text)) or ""
        if REASON not in doc:
            found.append(f"{path.relative_to(root.parent)} ({n} lines)")
    return found


def test_long_modules_say_why() -> None:
    bad = unexplained_long_modules(PACKAGE)
    assert not bad, (
        f"modules over {MAX_LINES} lines whose docstring has no {REASON!r} sentence "
        "(split them by concept, or say why they are one):\n" + "\n".join(bad)
    )


def test_the_checker_counts_lines_and_reads_only_the_module_docstring(tmp_path: Path) -> None:
    root = tmp_path / "rsd"
    (root / "pkg").mkdir(parents=True)
    body = "x = 1\n" * MAX_LINES
    (root / "short.py").write_text('"""Short."""\n' + "x = 1\n" * (MAX_LINES - 1))
    (root / "pkg" / "long.py").write_text('"""Long."""\n' + body)
    (root / "reasoned.py").write_text(f'"""One thing.\n\n{REASON} one table.\n"""\n' + body)
    # the phrase in a comment or a function's docstring does not count
    (root / "comment.py").write_text(f"# {REASON} no\ndef f():\n    '''{REASON} no'''\n" + body)
    assert unexplained_long_modules(root) == [
        f"rsd/comment.py ({MAX_LINES + 3} lines)",
        f"rsd/pkg/long.py ({MAX_LINES + 1} lines)",
    ]
