"""The report as data: sections of paragraphs, tables and figures, rendered to Markdown and HTML.

Both renderers walk the same tree, so the Markdown and the HTML report say the same things with
the same numbers. Inline text may use ``**bold**``, ```code``` and in-page links ``[text](#anchor)`` only;
renderers escape the rest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = [
    "Block",
    "Cell",
    "Code",
    "Details",
    "Figure",
    "Note",
    "Paragraph",
    "Report",
    "Section",
    "SideBySide",
    "Table",
]


@dataclass(frozen=True)
class Cell:
    """One table cell: its text, the number it shows (for machine checks) and whether it is best.

    ``detail`` (an interval, a change) follows the text: on the same line in Markdown, on a
    second, smaller line in HTML, so that wide tables stay narrow.
    """

    text: str
    value: float | None = None
    best: bool = False
    detail: str = ""

    @property
    def full_text(self) -> str:
        return f"{self.text} {self.detail}" if self.detail else self.text


@dataclass(frozen=True)
class Table:
    """A table with a header row; ``anchor`` is its in-page id."""

    header: list[str]
    rows: list[list[Cell]]
    caption: str = ""
    anchor: str = ""


@dataclass(frozen=True)
class Figure:
    """A figure written to ``figures/<name>.<ext>`` (``ext`` ``png`` for plots, ``jpg`` for image
    panels) and, for plots, ``figures/<name>.svg``."""

    name: str
    caption: str
    image: bytes
    svg: bytes | None = None
    alt: str = ""
    ext: str = "png"

    @property
    def file(self) -> str:
        """The raster file's name inside ``figures/``."""
        return f"{self.name}.{self.ext}"

    @property
    def mime(self) -> str:
        return "image/jpeg" if self.ext == "jpg" else f"image/{self.ext}"


@dataclass(frozen=True)
class Paragraph:
    text: str


@dataclass(frozen=True)
class Code:
    """Preformatted text (a configuration, a command), shown verbatim."""

    text: str
    language: str = ""


@dataclass(frozen=True)
class Note:
    """Something the reader must not miss: missing data, failures, caveats."""

    text: str


@dataclass(frozen=True)
class SideBySide:
    """Blocks shown next to each other in HTML, one after the other in Markdown."""

    blocks: list[Block]


@dataclass(frozen=True)
class Details:
    """A collapsible group (``<details>``, which code hosts also render in Markdown)."""

    summary: str
    blocks: list[Block]


Block = Paragraph | Code | Note | Table | Figure | SideBySide | Details


@dataclass
class Section:
    title: str
    anchor: str
    blocks: list[Block] = field(default_factory=list)
    subsections: list[Section] = field(default_factory=list)


@dataclass
class Report:
    title: str
    intro: list[Block]
    sections: list[Section]

    def figures(self) -> list[Figure]:
        """Every figure in document order."""
        found: list[Figure] = []

        def walk(blocks: list[Block]) -> None:
            for b in blocks:
                if isinstance(b, Figure):
                    found.append(b)
                elif isinstance(b, (SideBySide, Details)):
                    walk(b.blocks)

        walk(self.intro)

        def walk_section(s: Section) -> None:
            walk(s.blocks)
            for sub in s.subsections:
                walk_section(sub)

        for s in self.sections:
            walk_section(s)
        return found
