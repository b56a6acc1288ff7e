"""Read a built report back: HTML and Markdown tables by id, and the truth from the store."""

from __future__ import annotations

import re
import sqlite3
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path

NUMBER = re.compile(r"[-+]?\d+\.\d+")


@dataclass
class ParsedCell:
    text: str
    value: float | None = None
    best: bool = False


@dataclass
class ParsedTable:
    header: list[str] = field(default_factory=list)
    rows: list[list[ParsedCell]] = field(default_factory=list)

    def column(self, name: str) -> int:
        return self.header.index(name)


class _TableParser(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, ParsedTable] = {}
        self._table: ParsedTable | None = None
        self._cell: ParsedCell | None = None
        self._in_th = False
        self._row: list[ParsedCell] | None = None
        self._buf: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "table":
            self._table = ParsedTable()
            self.tables[a.get("id") or f"_anon{len(self.tables)}"] = self._table
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._table is not None:
            self._buf = []
            self._in_th = tag == "th"
            value = a.get("data-value")
            self._cell = ParsedCell(
                "", None if value is None else float(value), "best" in (a.get("class") or "")
            )

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._buf.append(data)

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None and self._table is not None:
            self._cell.text = "".join(self._buf).strip()
            if self._in_th:
                self._table.header.append(self._cell.text)
            elif self._row is not None:
                self._row.append(self._cell)
            self._cell = None
        elif tag == "tr" and self._table is not None and self._row is not None:
            if self._row:
                self._table.rows.append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None


def html_tables(path: Path) -> dict[str, ParsedTable]:
    p = _TableParser()
    p.feed(path.read_text(encoding="utf-8"))
    return p.tables


def markdown_tables(path: Path) -> dict[str, ParsedTable]:
    """Pipe tables that follow an ``<a id="...">`` anchor, keyed by that id, in ``path`` and in
    the ``details.md`` beside it (where the report's collapsed groups go)."""
    tables: dict[str, ParsedTable] = {}
    current: str | None = None
    details = path.with_name("details.md")
    text = path.read_text(encoding="utf-8")
    if details.is_file() and details != path:
        text += "\n" + details.read_text(encoding="utf-8")
    for line in text.splitlines():
        m = re.fullmatch(r'<a id="([^"]+)"></a>', line.strip())
        if m:
            current = m.group(1)
            continue
        if current and line.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            table = tables.setdefault(current, ParsedTable())
            if not table.header:
                table.header = cells
            elif set("".join(cells)) <= set("- "):
                continue
            else:
                row = []
                for c in cells:
                    best = c.startswith("**") and c.endswith("**")
                    text = c[2:-2] if best else c
                    row.append(ParsedCell(text.replace("\\|", "|"), None, best))
                table.rows.append(row)
        elif current and tables.get(current) and tables[current].rows and not line.startswith("|"):
            current = None
    return tables


def numbers(text: str) -> list[float]:
    return [float(x) for x in NUMBER.findall(text)]


class StoreTruth:
    """Values straight from the store with plain SQL, to compare the report against."""

    def __init__(self, results_dir: Path) -> None:
        self.conn = sqlite3.connect(results_dir / "results.sqlite")

    def values(
        self,
        *,
        subject: str,
        method: str,
        space: str,
        gt: str,
        metric: str,
        setting: tuple[str, float] = ("none", 0.0),
        region: str = "all",
        dataset: str = "synthetic",
    ) -> list[float]:
        rows = self.conn.execute(
            "SELECT m.value FROM metrics m JOIN frames f ON f.frame_id = m.frame_id WHERE f.dataset = ? "
            "AND subject = ? AND method = ? AND space = ? AND gt = ? AND metric = ? AND outlier_model = ? "
            "AND outlier_rate = ? AND region = ? AND value IS NOT NULL ORDER BY m.frame_id",
            (dataset, subject, method, space, gt, metric, setting[0], setting[1], region),
        )
        return [r[0] for r in rows]

    def mean(self, **kw: object) -> float:
        v = self.values(**kw)  # type: ignore[arg-type]
        assert v, f"no store values for {kw}"
        return sum(v) / len(v)

    def settings(self, subject: str = "pseudo_label") -> list[tuple[str, float]]:
        return [
            tuple(r)
            for r in self.conn.execute(  # type: ignore[misc]
                "SELECT DISTINCT outlier_model, outlier_rate FROM metrics WHERE subject = ? ORDER BY 1, 2",
                (subject,),
            )
        ]

    def query(self, sql: str, params: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
        return list(self.conn.execute(sql, params))
