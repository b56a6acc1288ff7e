"""Self-contained HTML rendering of a :class:`~rsd.report.document.Report`.

One file, readable offline: CSS inline, figures embedded as base64 PNG/JPEG ``data:`` URIs, links only
to anchors in the page, no script, no font or stylesheet fetched from anywhere. Numeric cells
carry their full-precision value in ``data-value`` for tools that read the page.
"""

from __future__ import annotations

import base64
import html
import re

from rsd import __version__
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

__all__ = ["render_html"]

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif;
       margin: 0 auto; max-width: 1900px; padding: .8rem 2rem; color: #1d2430; line-height: 1.45; }
h1 { font-size: 1.5rem; border-bottom: 2px solid #d0d7de; padding-bottom: .2rem; margin: 0 0 .5rem; }
h2 { font-size: 1.35rem; margin-top: 2.2rem; border-bottom: 1px solid #d0d7de; padding-bottom: .2rem; }
h3 { font-size: 1.1rem; margin-top: 1.6rem; }
h4 { font-size: 1rem; }
nav { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 6px; padding: .3rem .8rem;
      font-size: .85rem; }
#reproducing-the-paper h2 { margin-top: 1rem; }
#reproducing-the-paper p { margin: .4rem 0; font-size: .9rem; }
#verdict td, #verdict th { padding: .15rem .4rem; }
#verdict td.num { text-align: left; }
table { border-collapse: collapse; margin: .4rem 0 1.2rem; font-size: .82rem; }
caption { caption-side: top; text-align: left; font-weight: 600; padding: .3rem 0; }
th, td { border: 1px solid #d0d7de; padding: .25rem .5rem; text-align: left; vertical-align: top; }
th { background: #f6f8fa; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.best { background: #e6f4ea; font-weight: 700; }
td .detail { font-size: .72rem; color: #57606a; font-weight: 400; }
.note { border-left: 4px solid #d29922; background: #fff8c5; padding: .5rem .8rem; margin: .8rem 0; }
.side { display: flex; flex-wrap: wrap; gap: 1.5rem; align-items: flex-start; }
.side > * { flex: 1 1 700px; min-width: 0; overflow-x: auto; }
figure { margin: 1rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eaeef2; }
figcaption { font-size: .85rem; color: #57606a; }
details { margin: .6rem 0; }
summary { cursor: pointer; font-weight: 600; }
code { background: #f6f8fa; padding: 0 .25rem; border-radius: 3px; font-size: .9em; }
pre { background: #f6f8fa; padding: .6rem .8rem; border-radius: 6px; overflow-x: auto; font-size: .8rem; }
pre code { padding: 0; }
p, .note, nav, figcaption { max-width: 1100px; }
footer { margin-top: 3rem; font-size: .8rem; color: #57606a; }
"""

_BOLD = re.compile(r"\*\*(.+?)\*\*")
_CODE = re.compile(r"`([^`]+)`")
_LINK = re.compile(r"\[([^\]]+)\]\((#[\w-]+)\)")


def _inline(text: str) -> str:
    out = html.escape(text, quote=False)
    out = _CODE.sub(r"<code>\1</code>", out)
    out = _LINK.sub(r'<a href="\2">\1</a>', out)
    return _BOLD.sub(r"<strong>\1</strong>", out)


def _table(t: Table) -> str:
    ident = f' id="{html.escape(t.anchor)}"' if t.anchor else ""
    parts = [f"<table{ident}>"]
    if t.caption:
        parts.append(f"<caption>{_inline(t.caption)}</caption>")
    parts.append(
        "<thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in t.header) + "</tr></thead>"
    )
    parts.append("<tbody>")
    if not t.rows:
        parts.append(f'<tr><td colspan="{max(len(t.header), 1)}">(empty table)</td></tr>')
    for row in t.rows:
        tds = []
        for c in row:
            cls = []
            attr = ""
            if c.value is not None:
                cls.append("num")
                attr = f' data-value="{c.value!r}"'
            if c.best:
                cls.append("best")
            klass = f' class="{" ".join(cls)}"' if cls else ""
            detail = f' <br><span class="detail">{html.escape(c.detail)}</span>' if c.detail else ""
            tds.append(f"<td{klass}{attr}>{html.escape(c.text)}{detail}</td>")
        parts.append("<tr>" + "".join(tds) + "</tr>")
    parts.append("</tbody></table>")
    return "\n".join(parts)


def _figure(f: Figure) -> str:
    data = base64.b64encode(f.image).decode("ascii")
    alt = html.escape(f.alt or f.caption)
    return (
        f'<figure id="fig-{html.escape(f.name)}"><img src="data:{f.mime};base64,{data}" alt="{alt}">'
        f"<figcaption>{_inline(f.caption)}</figcaption></figure>"
    )


def _blocks(blocks: list[Block]) -> str:
    out = []
    for b in blocks:
        if isinstance(b, Paragraph):
            out.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Note):
            out.append(f'<div class="note"><strong>Note.</strong> {_inline(b.text)}</div>')
        elif isinstance(b, Code):
            out.append(f"<pre><code>{html.escape(b.text, quote=False)}</code></pre>")
        elif isinstance(b, Table):
            out.append(_table(b))
        elif isinstance(b, Figure):
            out.append(_figure(b))
        elif isinstance(b, SideBySide):
            out.append(
                '<div class="side">'
                + "".join(f"<div>{_blocks([x])}</div>" for x in b.blocks)
                + "</div>"
            )
        elif isinstance(b, Details):
            out.append(
                f"<details><summary>{_inline(b.summary)}</summary>{_blocks(b.blocks)}</details>"
            )
    return "\n".join(out)


def _section(s: Section, level: int) -> str:
    h = min(level, 6)
    body = [
        f'<section id="{html.escape(s.anchor)}"><h{h}>{_inline(s.title)}</h{h}>',
        _blocks(s.blocks),
    ]
    body += [_section(sub, level + 1) for sub in s.subsections]
    body.append("</section>")
    return "\n".join(body)


def render_html(report: Report) -> str:
    """The report as one self-contained HTML page."""
    # One line of contents, so that the verdict is on the first screen.
    links = [f'<a href="#{html.escape(s.anchor)}">{_inline(s.title)}</a>' for s in report.sections]
    toc = ["<nav><strong>Contents:</strong> " + " · ".join(links) + "</nav>"]
    return (
        "\n".join(
            [
                "<!DOCTYPE html>",
                '<html lang="en">',
                "<head>",
                '<meta charset="utf-8">',
                '<meta name="viewport" content="width=device-width, initial-scale=1">',
                f"<title>{html.escape(report.title)}</title>",
                f"<style>{_CSS}</style>",
                "</head>",
                "<body>",
                f"<h1>{_inline(report.title)}</h1>",
                "\n".join(toc),
                _blocks(report.intro),
                *(_section(s, 2) for s in report.sections),
                f"<footer>Built by rsd {html.escape(__version__)} from the results store alone; "
                "no metric is recomputed.</footer>",
                "</body>",
                "</html>",
            ]
        )
        + "\n"
    )
