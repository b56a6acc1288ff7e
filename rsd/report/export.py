"""Exports of the report: every table as CSV and as a LaTeX (booktabs) fragment, and ``report.tex``.

A table with an anchor is written as ``tables/<anchor>.csv`` and ``tables/<anchor>.tex``. The CSV
holds the shown text of each cell and, for numeric cells, the full-precision number in a second
column (``<header> value``), so a spreadsheet gets the stored means, not rounded text. The LaTeX
fragment is a ``table`` float with ``booktabs`` rules (``\\toprule``, ``\\midrule``,
``\\bottomrule``), its caption and a ``\\label{tab:<anchor>}``; ``report.tex`` is a standalone
document that puts the sections' text, tables (``\\input``) and figures (the PNG/JPEG files
beside it) in report order.
"""

from __future__ import annotations

import csv
import io
import re

from rsd.report.document import (
    Block,
    Code,
    Details,
    Figure,
    Note,
    Paragraph,
    Report,
    Section,
    SideBySide,
    Table,
)

__all__ = ["render_latex", "table_csv", "table_latex", "tables_of"]

_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}
_LATEX_UNICODE = {
    "δ": r"$\delta$",
    "↑": r"$\uparrow$",
    "↓": r"$\downarrow$",
    "−": "$-$",
    "–": "--",
    "—": "---",
    "×": r"$\times$",
    "±": r"$\pm$",
    "≤": r"$\leq$",
    "≥": r"$\geq$",
    "≈": r"$\approx$",
    "Δ": r"$\Delta$",
    "·": r"$\cdot$",
}
_MARKUP = re.compile(r"\*\*(.+?)\*\*|`([^`]+)`|\[([^\]]+)\]\(#[\w-]+\)")


def _escape(text: str) -> str:
    out = "".join(_LATEX_SPECIAL.get(ch, ch) for ch in text)
    return "".join(_LATEX_UNICODE.get(ch, ch) for ch in out)


def _inline(text: str) -> str:
    """``**bold**``, ```code``` and link text as LaTeX; everything else escaped."""
    parts: list[str] = []
    pos = 0
    for m in _MARKUP.finditer(text):
        parts.append(_escape(text[pos : m.start()]))
        if m.group(1) is not None:
            parts.append(r"\textbf{" + _escape(m.group(1)) + "}")
        elif m.group(2) is not None:
            parts.append(r"\texttt{" + _escape(m.group(2)) + "}")
        else:  # an in-page link: its text
            parts.append(_escape(m.group(3)))
        pos = m.end()
    parts.append(_escape(text[pos:]))
    return "".join(parts)


def tables_of(report: Report) -> list[Table]:
    """Every table with an anchor, in document order (inside collapsed groups too)."""
    found: list[Table] = []

    def walk(blocks: list[Block]) -> None:
        for b in blocks:
            if isinstance(b, Table) and b.anchor:
                found.append(b)
            elif isinstance(b, (SideBySide, Details)):
                walk(b.blocks)

    def walk_section(s: Section) -> None:
        walk(s.blocks)
        for sub in s.subsections:
            walk_section(sub)

    walk(report.intro)
    for s in report.sections:
        walk_section(s)
    return found


def table_csv(t: Table) -> str:
    """The table as CSV: shown text, plus a ``<header> value`` column where a column has numbers."""
    numeric = [
        any(i < len(r) and r[i].value is not None for r in t.rows) for i in range(len(t.header))
    ]
    header: list[str] = []
    for h, num in zip(t.header, numeric, strict=True):
        header += [h, f"{h} value"] if num else [h]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in t.rows:
        out: list[str] = []
        for i, num in enumerate(numeric):
            cell = row[i] if i < len(row) else None
            out.append("" if cell is None else cell.full_text)
            if num:
                out.append("" if cell is None or cell.value is None else repr(cell.value))
        w.writerow(out)
    return buf.getvalue()


def table_latex(t: Table) -> str:
    """The table as a LaTeX ``table`` float with booktabs rules; best cells in bold."""
    cols = "".join(
        "r" if any(i < len(r) and r[i].value is not None for r in t.rows) else "l"
        for i in range(len(t.header))
    )
    lines = [r"\begin{table}[htbp]", r"\centering\small"]
    if t.caption:
        lines.append(r"\caption{" + _inline(t.caption) + "}")
    if t.anchor:
        lines.append(r"\label{tab:" + t.anchor + "}")
    lines += [
        r"\begin{tabular}{" + cols + "}",
        r"\toprule",
        " & ".join(_escape(h) for h in t.header) + r" \\",
        r"\midrule",
    ]
    for row in t.rows:
        cells = []
        for c in row:
            text = _escape(c.full_text)
            cells.append(r"\textbf{" + text + "}" if c.best else text)
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}", ""]
    return "\n".join(lines)


def _latex_blocks(blocks: list[Block]) -> list[str]:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Paragraph):
            out += [_inline(b.text), ""]
        elif isinstance(b, Note):
            out += [r"\paragraph{Note.} " + _inline(b.text), ""]
        elif isinstance(b, Code):
            out += [r"\begin{verbatim}", b.text, r"\end{verbatim}", ""]
        elif isinstance(b, Table):
            out += (
                [r"\input{tables/" + b.anchor + ".tex}", ""] if b.anchor else [table_latex(b), ""]
            )
        elif isinstance(b, Figure):
            out += [
                r"\begin{figure}[htbp]\centering",
                r"\includegraphics[width=\linewidth]{figures/" + b.file + "}",
                r"\caption{" + _inline(b.caption) + "}",
                r"\end{figure}",
                "",
            ]
        elif isinstance(b, SideBySide):
            out += _latex_blocks(b.blocks)
        elif isinstance(b, Details):
            out += [r"\subsubsection*{" + _inline(b.summary) + "}", *_latex_blocks(b.blocks)]
    return out


def render_latex(report: Report) -> str:
    """``report.tex``: a standalone article (booktabs, graphicx) of the whole report."""
    lines = [
        r"\documentclass[10pt]{article}",
        r"\usepackage[margin=2cm,landscape]{geometry}",
        r"\usepackage[T1]{fontenc}",
        r"\usepackage[utf8]{inputenc}",
        r"\usepackage{booktabs,graphicx}",
        r"\title{" + _inline(report.title) + "}",
        r"\date{}",
        r"\begin{document}",
        r"\maketitle",
        "",
        *_latex_blocks(report.intro),
    ]

    def section(s: Section, level: int) -> None:
        cmd = ("section", "subsection", "subsubsection")[min(level, 2)]
        lines.extend([f"\\{cmd}{{{_inline(s.title)}}}\\label{{sec:{s.anchor}}}", ""])
        lines.extend(_latex_blocks(s.blocks))
        for sub in s.subsections:
            section(sub, level + 1)

    for s in report.sections:
        section(s, 0)
    lines += [r"\end{document}", ""]
    return "\n".join(lines)
