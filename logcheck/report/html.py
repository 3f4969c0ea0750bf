"""Render a :class:`logcheck.report.Report` to one self-contained HTML file.

The output has inline CSS (``report.css`` beside this module), figures as
``data:image/png;base64`` images, internal ``#anchor`` links only, no
JavaScript and no external URL, so it opens offline in any browser and can be
mailed as one file.

Every text field of every block is escaped with :func:`html.escape`
(``quote=True``), so strings that come from a log render as text.  Nothing in a
block is ever treated as markup.

Public API
----------
``render_html(report) -> str``
    The whole document.
``render_block(block) -> str``
    One block's HTML fragment (for tests or custom layouts).
``inline_css() -> str``
    The stylesheet text that :func:`render_html` inlines.
``slug(text) -> str``
    The anchor id derived from a heading's text (``[a-z0-9-]`` only).
"""

from __future__ import annotations

import base64
import html
import re
from importlib import resources

from . import (
    BulletList,
    Cell,
    Details,
    FigureBlock,
    Heading,
    KeyValues,
    PageBreak,
    Paragraph,
    Report,
    Table,
    _clip,
)

__all__ = ["render_html", "render_block", "inline_css", "slug"]

_MARK_CLASSES = {"fail": "mark-fail", "ok": "mark-ok", "na": "mark-na", "warn": "mark-warn"}
_STYLES = {"normal", "note", "warning", "small"}


def esc(text) -> str:
    """Escape any value as HTML text (quotes included), bounding its length."""
    return html.escape(_clip(text), quote=True)


def slug(text: str) -> str:
    """A safe anchor id for ``text``."""
    s = re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-")
    return s[:60] or "section"


def inline_css() -> str:
    """The report stylesheet (shipped as package data)."""
    return resources.files("logcheck.report").joinpath("report.css").read_text(encoding="utf-8")


def _style(style: str) -> str:
    return style if style in _STYLES else "normal"


def _table(t: Table) -> str:
    align = t.align or []
    out = ['<div class="table-wrap"><table>']
    if t.caption:
        out.append(f"<caption>{esc(t.caption)}</caption>")
    out.append("<thead><tr>" + "".join(f'<th scope="col">{esc(c)}</th>' for c in t.columns) + "</tr></thead><tbody>")
    rows = t.visible_rows()
    for row in rows:
        tds = []
        for j, cell in enumerate(row):
            cls = []
            a = align[j] if j < len(align) else "l"
            if a in ("r", "c"):
                cls.append(a)
            if cell.mark in _MARK_CLASSES:
                cls.append(_MARK_CLASSES[cell.mark])
            attrs = f' class="{" ".join(cls)}"' if cls else ""
            if cell.title:
                attrs += f' title="{esc(cell.title)}"'
            tds.append(f"<td{attrs}>{esc(cell.text)}</td>")
        out.append("<tr>" + "".join(tds) + "</tr>")
    out.append("</tbody></table></div>")
    notes = []
    if t.max_rows is not None and len(t.rows) > t.max_rows:
        notes.append(f"Showing the first {t.max_rows} of {len(t.rows)} rows.")
    if t.note:
        notes.append(t.note)
    if notes:
        out.append(f'<p class="table-note">{esc(" ".join(notes))}</p>')
    return "".join(out)


def _figure(f: FigureBlock) -> str:
    data = base64.b64encode(f.png).decode("ascii")
    w = int(round(f.width_in * f.dpi))
    h = int(round(f.height_in * f.dpi))
    return (
        f'<figure><img src="data:image/png;base64,{data}" alt="{esc(f.alt)}" width="{w}" height="{h}">'
        f"<figcaption>{esc(f.caption)}</figcaption></figure>"
    )


def _unique(anchor: str, used: set[str] | None) -> str:
    if used is None:
        return anchor
    base, k = anchor, 2
    while anchor in used:
        anchor = f"{base}-{k}"
        k += 1
    used.add(anchor)
    return anchor


def render_block(b, _used: set[str] | None = None) -> str:
    """HTML for one block."""
    if isinstance(b, Heading):
        level = min(max(int(b.level), 2), 4)
        anchor = _unique(slug(b.anchor or b.text), _used)
        return f'<h{level} id="{esc(anchor)}">{esc(b.text)}</h{level}>'
    if isinstance(b, Paragraph):
        return f'<p class="{_style(b.style)}">{esc(b.text)}</p>'
    if isinstance(b, BulletList):
        items = "".join(f"<li>{esc(i)}</li>" for i in b.items)
        return f'<ul class="{_style(b.style)}">{items}</ul>'
    if isinstance(b, KeyValues):
        items = "".join(f"<dt>{esc(k)}</dt><dd>{esc(v)}</dd>" for k, v in b.items)
        return f'<dl class="kv">{items}</dl>'
    if isinstance(b, Table):
        return _table(b)
    if isinstance(b, FigureBlock):
        return _figure(b)
    if isinstance(b, Details):
        inner = "".join(render_block(x, _used) for x in b.blocks)
        return f"<details><summary>{esc(b.summary)}</summary>{inner}</details>"
    if isinstance(b, PageBreak):
        return ""
    if isinstance(b, Cell):
        return esc(b.text)
    raise TypeError(f"unknown report block {type(b).__name__}")


def render_html(report: Report) -> str:
    """The complete, self-contained HTML document for ``report``."""
    # Anchors are made unique in document order; the TOC predicts the same ids.
    seen: set[str] = set()
    top = {id(b) for b in report.blocks}
    toc = []
    for b in report.iter_blocks():
        if isinstance(b, Heading):
            a = _unique(slug(b.anchor or b.text), seen)
            if b.level == 2 and id(b) in top:
                toc.append((a, b.text))
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f'<meta name="generator" content="{esc(report.meta.get("generator", "logcheck"))}">',
        f"<title>{esc(report.title)}</title>",
        f"<style>{inline_css()}</style>",
        "</head><body><main>",
        '<header class="report-head">',
        f"<h1>{esc(report.title)}</h1>",
    ]
    if report.subtitle:
        parts.append(f"<p>{esc(report.subtitle)}</p>")
    parts.append("</header>")
    if len(toc) > 2:
        parts.append('<nav class="toc"><strong>Contents</strong><ol>')
        parts.extend(f'<li><a href="#{esc(a)}">{esc(t)}</a></li>' for a, t in toc)
        parts.append("</ol></nav>")
    used: set[str] = set()
    parts.extend(render_block(b, used) for b in report.blocks)
    footer = report.meta.get("footer")
    if footer:
        parts.append(f"<footer>{esc(footer)}</footer>")
    parts.append("</main></body></html>\n")
    return "\n".join(parts)
