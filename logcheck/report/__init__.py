"""Report building blocks shared by ``logcheck analyze`` and ``logcheck compare``.

A report is described once, as a :class:`Report` holding a flat list of
*blocks*, and rendered twice: :func:`logcheck.report.html.render_html` gives one
self-contained HTML file (inline CSS, figures as inline base64 PNG, no external
URL, no JavaScript) and :func:`logcheck.report.pdf.render_pdf` gives a PDF with
the same content in the same order.  Because both renderers read the same
blocks, the two outputs cannot drift apart.

Every string in a block is *plain text*: the HTML renderer escapes all of it
(``html.escape``) and the PDF renderer draws it with mathtext disabled, so text
taken from a log (MSG text, mode names, parameter names, file names) can never
inject markup or break a renderer.

Public API
----------
Blocks (dataclasses; all text fields are plain, untrusted-safe strings):

``Heading(text, level=2, anchor=None)``
    Section title; level 2 headings form the HTML table of contents and start
    a new PDF page when ``new_page=True``.
``Paragraph(text, style="normal")``
    ``style`` is ``"normal"``, ``"note"`` (highlighted box), ``"warning"`` or ``"small"``.
``BulletList(items, style="normal")``
    One string per item.
``KeyValues(items)``
    Two-column definition list: ``[(key, value), ...]``.
``Cell(text, mark=None, title=None)``
    A table cell; ``mark`` is ``None``, ``"fail"`` (surrogate test failed /
    not significant), ``"ok"``, ``"na"`` (no value, reason given) or ``"warn"``.
``Table(columns, rows, caption=None, note=None, align=None, max_rows=None)``
    ``rows`` holds strings or :class:`Cell`; ``align`` per column ``"l"``/``"r"``/``"c"``.
``FigureBlock(png, caption, alt, width_in, height_in)``
    A rendered figure; build it with :meth:`FigureBlock.from_figure` from a
    matplotlib ``Figure`` (see :mod:`logcheck.report.figures`).
``Details(summary, blocks)``
    A collapsible group in HTML (``<details>``, works without JavaScript); in the
    PDF its blocks follow a small heading.
``PageBreak()``
    Forces a new PDF page (ignored in HTML).

``Report(title, subtitle=None, blocks=[], meta={})`` with helpers
``add(block)``, ``heading(...)``, ``paragraph(...)``, ``table(...)``,
``figure(fig, caption, alt=None)``, ``kv(items)``, ``bullets(items)``.

Writers
-------
``write_report_dir(outdir, report, formats, extra_files=None, force=False)``
    Render ``report`` into ``outdir`` atomically (via
    :func:`logcheck._atomic.atomic_output_dir`): ``index.html`` for ``"html"``,
    ``report.pdf`` for ``"pdf"``, plus ``extra_files`` (``{name: bytes | str}``,
    e.g. ``results.json`` and CSV tables).  Returns the list of written paths.
``parse_formats(text)``
    ``"html,pdf,json"`` -> ``("html", "pdf", "json")`` (validated; bad names raise
    :class:`~logcheck.errors.LogcheckError`).
``fmt_num(v, digits=3)``
    A number for a table cell: None/NaN -> em dash, very small or large values in
    scientific notation.

Renderers: :mod:`logcheck.report.html` (``render_html``), :mod:`logcheck.report.pdf`
(``render_pdf``), figures in :mod:`logcheck.report.figures`, CSV in
:mod:`logcheck.report.tables`.  In the PDF, a table text column too narrow to
wrap legibly becomes numbered notes under the table.

Example
-------
>>> from logcheck.report import Report, Table, Cell
>>> r = Report("Demo")
>>> r.heading("Numbers")
>>> r.table(["channel", "lambda"], [["x", Cell("0.12", mark="fail")]])
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

from logcheck.errors import LogcheckError

__all__ = [
    "Heading",
    "Paragraph",
    "BulletList",
    "KeyValues",
    "Cell",
    "Table",
    "FigureBlock",
    "Details",
    "PageBreak",
    "Report",
    "write_report_dir",
    "parse_formats",
    "KNOWN_FORMATS",
    "fmt_num",
]

#: Output formats understood by :func:`write_report_dir` and the CLI.
KNOWN_FORMATS = ("html", "pdf", "json")

#: Hard bound on any single text field rendered from untrusted input (characters).
MAX_TEXT = 4000


def _clip(text: Any, limit: int = MAX_TEXT) -> str:
    s = "" if text is None else str(text)
    if len(s) > limit:
        s = s[: limit - 1] + "\u2026"
    return s


@dataclass
class Heading:
    text: str
    level: int = 2
    anchor: str | None = None
    new_page: bool = False


@dataclass
class Paragraph:
    text: str
    style: str = "normal"


@dataclass
class BulletList:
    items: list[str]
    style: str = "normal"


@dataclass
class KeyValues:
    items: list[tuple[str, str]]


@dataclass
class Cell:
    text: str
    mark: str | None = None
    title: str | None = None

    def __str__(self) -> str:  # pragma: no cover - convenience
        return self.text


@dataclass
class Table:
    columns: list[str]
    rows: list[list[Any]]
    caption: str | None = None
    note: str | None = None
    align: list[str] | None = None
    max_rows: int | None = None

    def cell(self, i: int, j: int) -> Cell:
        """Row ``i``, column ``j`` as a :class:`Cell` (strings are wrapped)."""
        v = self.rows[i][j]
        return v if isinstance(v, Cell) else Cell(_clip(v))

    def visible_rows(self) -> list[list[Cell]]:
        """Rows as cells, cut to ``max_rows`` (the cut is stated in the note by the renderers)."""
        n = len(self.rows) if self.max_rows is None else min(len(self.rows), self.max_rows)
        return [[self.cell(i, j) for j in range(len(self.columns))] for i in range(n)]


@dataclass
class FigureBlock:
    png: bytes
    caption: str
    alt: str
    width_in: float
    height_in: float
    dpi: int = 110

    @classmethod
    def from_figure(cls, fig, caption: str, alt: str | None = None, dpi: int = 110) -> "FigureBlock":
        """Render a matplotlib ``Figure`` to PNG and wrap it (the figure is not kept)."""
        from .figures import figure_png

        w, h = fig.get_size_inches()
        png = figure_png(fig, dpi=dpi)
        return cls(png=png, caption=caption, alt=alt or caption, width_in=float(w), height_in=float(h), dpi=dpi)


@dataclass
class Details:
    summary: str
    blocks: list[Any] = field(default_factory=list)


@dataclass
class PageBreak:
    pass


@dataclass
class Report:
    """An ordered list of blocks plus a title; rendered by :mod:`.html` and :mod:`.pdf`."""

    title: str
    subtitle: str | None = None
    blocks: list[Any] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def add(self, block) -> Any:
        self.blocks.append(block)
        return block

    def heading(self, text: str, level: int = 2, anchor: str | None = None, new_page: bool = False) -> Heading:
        return self.add(Heading(text, level, anchor, new_page))

    def paragraph(self, text: str, style: str = "normal") -> Paragraph:
        return self.add(Paragraph(text, style))

    def bullets(self, items: Iterable[str], style: str = "normal") -> BulletList:
        return self.add(BulletList([str(i) for i in items], style))

    def kv(self, items: Sequence[tuple[str, Any]]) -> KeyValues:
        return self.add(KeyValues([(str(k), "" if v is None else str(v)) for k, v in items]))

    def table(self, columns, rows, caption=None, note=None, align=None, max_rows=None) -> Table:
        return self.add(Table(list(columns), [list(r) for r in rows], caption, note, align, max_rows))

    def figure(self, fig, caption: str, alt: str | None = None, dpi: int = 110) -> FigureBlock:
        return self.add(FigureBlock.from_figure(fig, caption, alt, dpi))

    def iter_blocks(self):
        """Depth-first over blocks, descending into :class:`Details`."""
        for b in self.blocks:
            yield b
            if isinstance(b, Details):
                yield from b.blocks


def fmt_num(v, digits: int = 3, na: str = "\u2014") -> str:
    """Format a number for a table: ``None``/NaN -> an em dash, small/large values in scientific notation.

    Between ``10**-digits`` and ``1e5`` values below 1 get ``digits`` decimals and larger ones
    ``digits`` significant digits with their trailing zeros (``1.00``, ``3.40``, ``12.0``, ``123``),
    so that a column's numbers show the same precision.  Integers (counts) are written as they are.
    """
    import math
    import numbers

    if v is None:
        return na
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):
        return str(int(v)) if abs(int(v)) < 10**5 else f"{float(v):.{max(digits - 1, 1)}e}"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if not math.isfinite(f):
        return na
    if f == 0:
        return "0"
    a = abs(f)
    if a < 10 ** (-digits) or a >= 1e5:
        return f"{f:.{max(digits - 1, 1)}e}"
    if a < 1:
        return f"{f:.{digits}f}"
    decimals = max(digits - 1 - int(math.floor(math.log10(a))), 0)
    out = f"{f:.{decimals}f}"
    if decimals and abs(float(out)) >= 10 ** (digits - decimals):  # rounded up to the next power of ten (9.996)
        out = f"{f:.{decimals - 1}f}"
    return out


def parse_formats(text: str | Sequence[str] | None) -> tuple[str, ...]:
    """Parse ``"html,pdf,json"`` into a tuple of known format names (order kept, duplicates dropped)."""
    if text is None:
        return KNOWN_FORMATS
    parts = text.split(",") if isinstance(text, str) else list(text)
    out: list[str] = []
    for p in parts:
        p = p.strip().lower()
        if not p:
            continue
        if p not in KNOWN_FORMATS:
            raise LogcheckError(f"--format: unknown format {p!r} (choose from {', '.join(KNOWN_FORMATS)})")
        if p not in out:
            out.append(p)
    if not out:
        raise LogcheckError("--format: no output format given")
    return tuple(out)


def write_report_dir(
    outdir: str | os.PathLike,
    report: Report | None,
    formats: Sequence[str],
    extra_files: dict[str, bytes | str] | None = None,
    force: bool = False,
) -> list[Path]:
    """Write ``index.html`` / ``report.pdf`` (as ``formats`` asks) and ``extra_files`` into ``outdir`` atomically.

    Nothing appears in ``outdir`` until everything has been rendered; an existing
    non-empty ``outdir`` is replaced only with ``force=True``.  File names in
    ``extra_files`` must be plain names (no directories).
    """
    from logcheck._atomic import atomic_output_dir

    outdir = Path(outdir)
    written: list[str] = []
    with atomic_output_dir(outdir, force=force) as tmp:
        # The PDF first: its figures may still be drawing in worker processes, and the PDF
        # reads them one at a time in document order, while the HTML needs them all at once.
        if "pdf" in formats and report is not None:
            from .pdf import render_pdf

            render_pdf(report, tmp / "report.pdf")
        if "html" in formats and report is not None:
            from .html import render_html

            (tmp / "index.html").write_text(render_html(report), encoding="utf-8")
        written.extend(n for f, n in (("html", "index.html"), ("pdf", "report.pdf"))
                       if f in formats and report is not None)
        for name, data in (extra_files or {}).items():
            if Path(name).name != name or name in ("", ".", ".."):
                raise ValueError(f"extra file name must be a plain name: {name!r}")
            p = tmp / name
            if isinstance(data, str):
                p.write_text(data, encoding="utf-8")
            else:
                p.write_bytes(data)
            written.append(name)
    return [outdir / n for n in written]
