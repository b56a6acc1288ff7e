"""Markdown rendering of a :class:`~rsd.report.document.Report` (GitHub-flavoured, readable on a code host).

Tables are pipe tables; figures are referenced relatively as ``figures/<name>.png|jpg`` (with a link
to the SVG). Collapsible groups (:class:`~rsd.report.document.Details`) do not stay in
``report.md``: it links each to its heading in ``details.md`` (:func:`render_details_markdown`), so
the main document stays short enough to read on a code host.
"""

from __future__ import annotations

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

__all__ = ["DETAILS_FILE", "render_details_markdown", "render_markdown"]

DETAILS_FILE = "details.md"


def _text(text: str) -> str:
    return text.replace("<", "&lt;").replace(">", "&gt;")


def _cell(text: str) -> str:
    return _text(text).replace("|", "\\|").replace("\n", " ")


def _table(t: Table) -> list[str]:
    lines = []
    if t.anchor:
        lines += [f'<a id="{t.anchor}"></a>', ""]
    if t.caption:
        lines += [f"**{_text(t.caption)}**", ""]
    if not t.rows:
        return [*lines, "_(empty table)_", ""]
    lines.append("| " + " | ".join(_cell(h) if h else " " for h in t.header) + " |")
    lines.append("|" + "|".join(" --- " for _ in t.header) + "|")
    for row in t.rows:
        cells = [f"**{_cell(c.full_text)}**" if c.best else _cell(c.full_text) for c in row]
        lines.append("| " + " | ".join(cells) + " |")
    return [*lines, ""]


class _Detached:
    """Collects the :class:`Details` groups of ``report.md`` for ``details.md``, each with a unique anchor."""

    def __init__(self) -> None:
        self.groups: list[tuple[str, Details]] = []
        self._seen: dict[str, int] = {}

    def add(self, d: Details) -> str:
        slug = "".join(c if c.isalnum() else "-" for c in d.summary.lower()).strip("-")
        slug = "-".join(filter(None, slug.split("-")))[:60] or "details"
        n = self._seen.get(slug, 0)
        self._seen[slug] = n + 1
        anchor = f"details-{slug}" + (f"-{n + 1}" if n else "")
        self.groups.append((anchor, d))
        return anchor


def _blocks(blocks: list[Block], detached: _Detached | None = None) -> list[str]:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Paragraph):
            out += [_text(b.text), ""]
        elif isinstance(b, Note):
            out += [f"> **Note.** {_text(b.text)}", ""]
        elif isinstance(b, Code):
            fence = "````" if "```" in b.text else "```"
            out += [f"{fence}{b.language}", b.text, fence, ""]
        elif isinstance(b, Table):
            out += _table(b)
        elif isinstance(b, Figure):
            link = f" ([SVG](figures/{b.name}.svg))" if b.svg is not None else ""
            out += [
                f"![{_text(b.alt or b.caption)}](figures/{b.file})",
                "",
                f"_{_text(b.caption)}_{link}",
                "",
            ]
        elif isinstance(b, SideBySide):
            out += _blocks(b.blocks, detached)
        elif isinstance(b, Details) and detached is not None:
            out += [
                f"- {_text(b.summary)}: [in {DETAILS_FILE}]({DETAILS_FILE}#{detached.add(b)})",
                "",
            ]
        elif isinstance(b, Details):
            out += [
                "<details>",
                f"<summary>{_text(b.summary)}</summary>",
                "",
                *_blocks(b.blocks),
                "</details>",
                "",
            ]
    return out


def _section(s: Section, level: int, detached: _Detached) -> list[str]:
    out = [f'<a id="{s.anchor}"></a>', "", f"{'#' * level} {_text(s.title)}", ""]
    out += _blocks(s.blocks, detached)
    for sub in s.subsections:
        out += _section(sub, level + 1, detached)
    return out


def _main(report: Report) -> tuple[list[str], _Detached]:
    detached = _Detached()
    lines = [f"# {_text(report.title)}", ""]
    lines += _blocks(report.intro, detached)
    lines += ["**Contents**", ""]
    for s in report.sections:
        lines.append(f"- [{_text(s.title)}](#{s.anchor})")
        for sub in s.subsections:
            lines.append(f"  - [{_text(sub.title)}](#{sub.anchor})")
    lines.append("")
    for s in report.sections:
        lines += _section(s, 2, detached)
    return lines, detached


def _join(lines: list[str]) -> str:
    while lines and lines[-1] == "":
        lines.pop()
    return "\n".join(lines) + "\n"


def render_markdown(report: Report) -> str:
    """The report as one Markdown document with a table of contents; its collapsible groups are
    links into :data:`DETAILS_FILE` (:func:`render_details_markdown`)."""
    return _join(_main(report)[0])


def render_details_markdown(report: Report) -> str:
    """``details.md``: every collapsible group of the report under its own heading, in document order."""
    groups = _main(report)[1].groups
    lines = [
        f"# {_text(report.title)}: details",
        "",
        "The long tables of [report.md](report.md), in the order it links them.",
        "",
    ]
    if not groups:
        lines += ["_(the report has no detail groups)_", ""]
    for anchor, d in groups:
        lines += [f'<a id="{anchor}"></a>', "", f"## {_text(d.summary)}", "", *_blocks(d.blocks)]
    return _join(lines)
