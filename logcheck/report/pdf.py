"""Render a :class:`logcheck.report.Report` to PDF with matplotlib only.

The same blocks as the HTML report are laid out in order on A4 portrait pages
(:class:`matplotlib.backends.backend_pdf.PdfPages`): headings, wrapped
paragraphs, key/value lists, tables (split over pages with the header
repeated, cells wrapped, marks shaded like the HTML) and figures (the PNG that
the HTML inlines, scaled into the text column with its caption).  Fonts are
embedded as TrueType (``pdf.fonttype = 42``) so that the text can be searched
and extracted (e.g. with pypdf); in a PDF, a page's strings are set in one text object
from cached glyph metrics (:mod:`logcheck.report.pdf_text`), and the font subsets leave out
the layout tables a PDF never reads (:mod:`logcheck.report.pdf_fonts`).  All text goes through
:func:`logcheck.report.figures.plain`, so ``$`` in log strings cannot switch on
mathtext.  No dependency beyond matplotlib.

Public API
----------
``render_pdf(report, path) -> int``
    Write the PDF to ``path`` and return the number of pages.
``PAGE_SIZE_IN``
    ``(8.27, 11.69)``: A4 portrait, inches.

Size: about 450 lines of code: one renderer (page layout, tables, text runs, bookmarks) whose parts
share the page state.
"""

from __future__ import annotations

import io
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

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
)
from .figures import clip, plain
from .pdf_png import PngArtist, PngPassthrough, parse_png
from .pdf_text import TextRun

__all__ = ["render_pdf", "PAGE_SIZE_IN"]

PAGE_SIZE_IN = (8.27, 11.69)
_MARGIN_X = 0.7
_MARGIN_TOP = 0.75
_MARGIN_BOTTOM = 0.8
# Average advance width of DejaVu Sans, in em; a little generous so that wrapped
# lines never overrun the column.
_EM_CHAR = 0.56
_MARK_FILL = {"fail": "#fdecea", "na": "#f1f1f1", "warn": "#fff6dd"}
_MARK_TEXT = {"fail": "#b3261e", "na": "#5b6573", "ok": "#1e6b3a"}
_HEAD_SIZES = {2: 14.5, 3: 12.0, 4: 10.5}


def _char_w(size_pt: float, bold: bool = False) -> float:
    return _EM_CHAR * (1.07 if bold else 1.0) * size_pt / 72.0


def _wrap(text: str, width_in: float, size_pt: float, bold: bool = False) -> list[str]:
    n = max(int(width_in / _char_w(size_pt, bold)), 4)
    lines: list[str] = []
    for para in str(text).splitlines() or [""]:
        lines.extend(textwrap.wrap(para, n, break_long_words=True, break_on_hyphens=False) or [""])
    return lines


#: A heading that asks for a new page gets one only when the current page is fuller than this
#: (otherwise the page would hold just the previous section's last lines).
NEW_PAGE_MIN_FILL = 0.35
#: Smallest type in the PDF (points): a table too wide at this size is split by columns.
MIN_TABLE_PT = 7.0


#: A cell longer than this that has several words is prose (it may wrap, and may become a note
#: under the table); shorter cells and numbers such as "0.253 [0.243, 0.263]" never wrap.
PROSE_MIN_CHARS = 18
#: A header wraps between words only beyond this many characters.
HEADER_MIN_CHARS = 9
#: A column whose cells are longer than this wraps even without spaces (paths, long names).
NOWRAP_MAX_CHARS = 40


def _natural_width(header, cells: list[str]) -> int:
    """Characters a column needs without wrapping a cell: its longest cell, or its header's longest
    word and at least :data:`HEADER_MIN_CHARS` of it (a short header such as "start (s)" stays on one line)."""
    words = str(header).split()
    head = max([len(w) for w in words] + [min(len(" ".join(words)), HEADER_MIN_CHARS)])
    return max([int(head * 1.1) + 1] + [len(c) for c in cells])


def _is_prose(cells: list[str]) -> bool:
    """Whether a column holds running text (which may wrap) rather than numbers or names."""
    return any((len(c) > PROSE_MIN_CHARS and c.count(" ") >= 3) or len(c) > NOWRAP_MAX_CHARS for c in cells)


def _column_groups(widths: list[float], room: float) -> list[list[int]]:
    """Consecutive column groups (each shown with column 0 in front) that fit ``room`` inches."""
    groups: list[list[int]] = []
    cur: list[int] = []
    used = widths[0]
    for j in range(1, len(widths)):
        if cur and used + widths[j] > room:
            groups.append(cur)
            cur, used = [], widths[0]
        cur.append(j)
        used += widths[j]
    if cur:
        groups.append(cur)
    return groups or [[0]]


#: Cell padding of PDF tables (inches), and the characters per line a wrapped text column gets at least.
_TABLE_PAD = 0.06
_LONG_FLOOR = 26


@dataclass
class _TableLayout:
    """How a table is set: its type size and column widths (inches), the notes its prose
    columns became, or the column groups it is split into (``groups``, then the rest is unused)."""

    size: float = 7.6
    widths: list = field(default_factory=list)
    footnotes: list = field(default_factory=list)
    groups: list | None = None


def _needed_width(longest: list, long_cols: list, size: float) -> float:
    """Width (inches) of a table whose short columns never wrap and whose prose columns get the floor."""
    c = _char_w(size)
    need = sum((longest[j] + 1) * c + 2 * _TABLE_PAD for j in range(len(longest)) if j not in long_cols)
    return need + sum(min(longest[j], _LONG_FLOOR) * c + 2 * _TABLE_PAD for j in long_cols)


def _to_notes(rows: list, j: int, footnotes: list) -> None:
    """Replace the texts of column ``j`` by note numbers (identical texts share one)."""
    index: dict[str, int] = {}
    for r in rows:
        txt = r[j].text.strip()
        if txt:
            if txt not in index:
                footnotes.append(txt)
                index[txt] = len(footnotes)
            r[j] = Cell(f"[{index[txt]}]", mark=r[j].mark)


def _layout_table(t: Table, rows: list, col_w: float) -> _TableLayout:
    """Type size, column widths and notes of a table on a ``col_w`` inch column.

    Short columns (numbers, intervals, names) keep their natural width and never wrap; prose
    columns share what is left, in proportion to their (capped) natural width.  A header wraps
    between its words, so only its longest word sets a column's width.  A prose column that
    cannot get ``_LONG_FLOOR`` characters even at the smallest type becomes numbered notes
    under the table when that makes the table fit; a table too wide even then is split into
    column groups, each of which gives its text columns the room they need.
    """
    ncol = len(t.columns)
    pad = _TABLE_PAD
    longest = [_natural_width(t.columns[j], [r[j].text for r in rows]) for j in range(ncol)]
    long_cols = [j for j in range(ncol) if _is_prose([r[j].text for r in rows])]

    def fits_as_notes() -> bool:  # the table with every prose column reduced to note numbers
        c = _char_w(MIN_TABLE_PT)
        return sum((longest[j] if j not in long_cols else 6) * c + c + 2 * pad for j in range(ncol)) <= col_w

    lay = _TableLayout()
    while long_cols and _needed_width(longest, long_cols, MIN_TABLE_PT) > col_w and fits_as_notes():
        j = long_cols.pop()
        _to_notes(rows, j, lay.footnotes)
        longest[j] = _natural_width(t.columns[j], [r[j].text for r in rows])
    for size in (7.6, MIN_TABLE_PT):
        if _needed_width(longest, long_cols, size) <= col_w:
            break
    else:
        widths_min = [(min(longest[j], _LONG_FLOOR) if j in long_cols else longest[j] + 1) * _char_w(MIN_TABLE_PT)
                      + 2 * pad for j in range(ncol)]
        groups = _column_groups(widths_min, col_w)
        if len(groups) > 1:
            lay.groups = groups
            return lay
    lay.size = size
    lay.widths = _column_widths(longest, long_cols, size, col_w)
    return lay


def _column_widths(longest: list, long_cols: list, size: float, col_w: float) -> list:
    """Column widths (inches): short columns at their natural width, prose columns sharing the rest."""
    cw = _char_w(size)
    pad = _TABLE_PAD
    ncol = len(longest)
    widths = [0.0] * ncol
    for j in range(ncol):
        if j not in long_cols:
            widths[j] = (longest[j] + 1) * cw + 2 * pad  # +1: never wrap a fitting cell
    left = col_w - sum(widths)
    if long_cols:
        want = {j: min(longest[j], 60) * cw + 2 * pad for j in long_cols}
        total_want = sum(want.values())
        scale = min(1.0, left / total_want) if total_want > 0 else 1.0
        floor = min(_LONG_FLOOR, 12) * cw + 2 * pad
        for j in long_cols:
            widths[j] = max(want[j] * scale, floor)
    total = sum(widths)
    if total > col_w and long_cols:
        # Take the excess from the wrapped text columns first (numbers must not wrap).
        excess = total - col_w
        room = {j: widths[j] - (6 * cw + 2 * pad) for j in long_cols}
        avail = sum(max(v, 0.0) for v in room.values())
        if avail > 0:
            cut = min(1.0, excess / avail)
            for j in long_cols:
                widths[j] -= max(room[j], 0.0) * cut
        total = sum(widths)
    if total > col_w:
        widths = [w * col_w / total for w in widths]
    return widths


class _Pager:
    """Flow layout on A4 pages; ``y`` is the distance from the page top in inches."""

    def __init__(self, pdf, report: Report):
        self.pdf = pdf
        self.report = report
        self.page_no = 0
        self.outline: list[tuple[int, str, int]] = []  # (level, heading, page) for the bookmarks
        self.fills: list[float] = []  # share of each finished page's text area in use
        self.fig = None
        self._writers: dict = {}  # the document's text writer (see TextRun)
        self.images = PngPassthrough.for_pages(pdf)  # None: figures drawn with imshow
        self.y = 0.0
        self.W, self.H = PAGE_SIZE_IN
        self.col_w = self.W - 2 * _MARGIN_X
        self.new_page()

    # -- pages ---------------------------------------------------------------
    def _finish(self) -> None:
        if self.fig is None:
            return
        self.fills.append(self.filled())
        foot = clip(f"{self.report.title}  \u2014  page {self.page_no}", 160)  # drawn literally: no escaping
        self.text(_MARGIN_X, self.H - 0.45 - 7 / 72 * 1.2, foot, 7, color="#5b6573")
        self.pdf.savefig(self.fig)
        self.fig = None

    def new_page(self) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self._finish()
        self.fig = Figure(figsize=PAGE_SIZE_IN)
        FigureCanvasAgg(self.fig)
        self._run = None  # the page's text, drawn in one artist (see TextRun)
        self.page_no += 1
        self.y = _MARGIN_TOP

    def filled(self) -> float:
        """Share of the current page's text area used so far."""
        return (self.y - _MARGIN_TOP) / (self.H - _MARGIN_TOP - _MARGIN_BOTTOM)

    def room(self) -> float:
        return self.H - _MARGIN_BOTTOM - self.y

    def ensure(self, h: float) -> None:
        if h > self.room() and self.y > _MARGIN_TOP + 1e-6:
            self.new_page()

    def close(self) -> None:
        self._finish()

    # -- primitives ------------------------------------------------------------
    def text(self, x_in: float, y_in: float, s: str, size: float, bold=False, color="#1d2430", ha="left") -> None:
        if self._run is None:
            self._run = TextRun(self.H, self._writers)
            self.fig.add_artist(self._run)
        self._run.items.append((x_in, y_in, clip(s, 2000), float(size), bool(bold), color, ha))

    def rect(self, x_in, y_in, w_in, h_in, color, alpha=1.0) -> None:
        from matplotlib.patches import Rectangle

        self.fig.add_artist(Rectangle((x_in / self.W, 1 - (y_in + h_in) / self.H), w_in / self.W, h_in / self.H,
                                      transform=self.fig.transFigure, color=color, alpha=alpha, lw=0))

    def hline(self, x0, x1, y_in, color="#d5dae1", lw=0.6) -> None:
        from matplotlib.lines import Line2D

        self.fig.add_artist(Line2D([x0 / self.W, x1 / self.W], [1 - y_in / self.H] * 2,
                                   transform=self.fig.transFigure, color=color, lw=lw))

    # -- blocks ------------------------------------------------------------------
    def lines(self, lines, size, x_in=None, bold=False, color="#1d2430", lead=1.38) -> None:
        x_in = _MARGIN_X if x_in is None else x_in
        lh = lead * size / 72.0
        for ln in lines:
            self.ensure(lh)
            self.text(x_in, self.y, ln, size, bold, color)
            self.y += lh

    def title(self, title: str, subtitle: str | None) -> None:
        for ln in _wrap(title, self.col_w, 19, True):
            self.text(_MARGIN_X, self.y, ln, 19, bold=True)
            self.y += 0.36
        if subtitle:
            self.lines(_wrap(subtitle, self.col_w, 9.5), 9.5, color="#5b6573")
        self.y += 0.05
        self.hline(_MARGIN_X, self.W - _MARGIN_X, self.y, color="#2357a5", lw=2.0)
        self.y += 0.2

    def heading(self, b: Heading, following=None) -> None:
        level = min(max(int(b.level), 2), 4)
        size = _HEAD_SIZES[level]
        if b.new_page and self.filled() > NEW_PAGE_MIN_FILL:
            self.new_page()  # a section starts a page, unless the page so far holds only a spill-over
        lines = _wrap(b.text, self.col_w, size, True)
        lh = 1.3 * size / 72
        keep = 1.1
        if isinstance(following, FigureBlock) and following.width_in > 0:
            w = min(self.col_w, following.width_in)
            keep = min(w * following.height_in / following.width_in + 0.45, self.H - _MARGIN_TOP - _MARGIN_BOTTOM - 1.0)
        self.ensure(len(lines) * lh + keep)  # keep with what follows
        self.outline.append((level, b.text, self.page_no))
        self.y += 0.16 if level == 2 else 0.1
        self.lines(lines, size, bold=True, lead=1.3)
        if level == 2:
            self.hline(_MARGIN_X, self.W - _MARGIN_X, self.y + 0.02)
        self.y += 0.08

    def paragraph(self, b: Paragraph) -> None:
        size = 8.2 if b.style == "small" else 9.3
        indent = 0.14 if b.style in ("note", "warning") else 0.0
        lines = _wrap(b.text, self.col_w - 2 * indent, size)
        lh = 1.38 * size / 72
        color = "#5b6573" if b.style == "small" else "#1d2430"
        if b.style in ("note", "warning"):
            fill = "#eef3fb" if b.style == "note" else "#fff6dd"
            # Draw the box page by page as the lines flow.
            i = 0
            while i < len(lines):
                self.ensure(lh * min(2, len(lines) - i) + 0.1)
                fit = max(int((self.room() - 0.1) / lh), 1)
                chunk = lines[i: i + fit]
                h = len(chunk) * lh + 0.1
                self.rect(_MARGIN_X, self.y, self.col_w, h, fill)
                self.rect(_MARGIN_X, self.y, 0.04, h, "#2357a5" if b.style == "note" else "#d69e00")
                self.y += 0.05
                self.lines(chunk, size, x_in=_MARGIN_X + indent, color=color)
                self.y += 0.05
                i += len(chunk)
        else:
            self.lines(lines, size, color=color)
        self.y += 0.09

    def bullets(self, b: BulletList) -> None:
        size = 8.2 if b.style == "small" else 9.3
        for item in b.items:
            lines = _wrap(item, self.col_w - 0.22, size)
            lh = 1.38 * size / 72
            self.ensure(lh)
            self.text(_MARGIN_X + 0.06, self.y, "\u2022", size)
            self.lines(lines, size, x_in=_MARGIN_X + 0.22, color="#5b6573" if b.style == "small" else "#1d2430")
        self.y += 0.08

    def kv(self, b: KeyValues) -> None:
        size = 9.0
        if not b.items:
            return
        kw = min(max(len(k) for k, _ in b.items) * _char_w(size, True) + 0.2, 2.4)
        lh = 1.36 * size / 72
        for k, v in b.items:
            klines = _wrap(k, kw - 0.15, size, True)
            vlines = _wrap(v, self.col_w - kw, size)
            n = max(len(klines), len(vlines))
            self.ensure(min(n, 3) * lh)
            y0 = self.y
            self.lines(klines, size, bold=True, color="#5b6573")
            y1 = self.y
            self.y = y0
            self.lines(vlines, size, x_in=_MARGIN_X + kw)
            self.y = max(self.y, y1)
        self.y += 0.1

    def table(self, t: Table) -> None:
        rows = t.visible_rows()
        if not t.columns:
            return
        lay = _layout_table(t, rows, self.col_w)
        if lay.groups is not None:
            self._table_in_parts(t, rows, lay)
            return
        self._table_rows(t, rows, lay)
        self.y += 0.04
        self._table_notes(t, lay.footnotes)

    def _table_in_parts(self, t: Table, rows: list, lay: "_TableLayout") -> None:
        """A table too wide for the page: one table per column group, each repeating the key column."""
        for k, g in enumerate(lay.groups):
            cols = [0] + [j for j in g if j != 0]
            sub = Table([t.columns[j] for j in cols], [[r[j] for j in cols] for r in rows],
                        caption=(f"{t.caption} ({k + 1}/{len(lay.groups)})" if t.caption else None),
                        note=t.note if k == len(lay.groups) - 1 else None,
                        align=[(t.align or [])[j] if j < len(t.align or []) else "l" for j in cols])
            self.table(sub)
        for i, txt in enumerate(lay.footnotes, 1):
            self.lines(_wrap(f"[{i}] {txt}", self.col_w, 7.6), 7.6)

    def _table_rows(self, t: Table, rows: list, lay: "_TableLayout") -> None:
        """The caption, the header (again on every new page) and the rows, each cell wrapped in its column."""
        size, widths, pad = lay.size, lay.widths, _TABLE_PAD
        lh = 1.3 * size / 72
        align = t.align or []

        def wrapped(text, j, bold=False):
            return _wrap(text, widths[j] - 2 * pad, size, bold)

        head = [wrapped(c, j, True) for j, c in enumerate(t.columns)]
        head_h = max(len(h) for h in head) * lh + 2 * pad * 0.8
        if t.caption:
            cap = _wrap(t.caption, self.col_w, 9.0, True)
            self.ensure(len(cap) * 0.17 + head_h + lh * 2)
            self.lines(cap, 9.0, bold=True)
            self.y += 0.03

        def draw_header():
            self.rect(_MARGIN_X, self.y, sum(widths), head_h, "#f5f7fa")
            x = _MARGIN_X
            for j, h in enumerate(head):
                for k, ln in enumerate(h):
                    self.text(x + pad, self.y + pad * 0.8 + k * lh, ln, size, bold=True)
                x += widths[j]
            self.y += head_h
            self.hline(_MARGIN_X, _MARGIN_X + sum(widths), self.y, color="#9aa3ad", lw=0.8)

        self.ensure(head_h + lh * 2)
        draw_header()
        for r in rows:
            cells = [wrapped(c.text, j) for j, c in enumerate(r)]
            rh = max(len(c) for c in cells) * lh + 2 * pad * 0.7
            if rh > self.room():
                self.new_page()
                draw_header()
            x = _MARGIN_X
            for j, c in enumerate(r):
                if c.mark in _MARK_FILL:
                    self.rect(x, self.y, widths[j], rh, _MARK_FILL[c.mark])
                self._cell_lines(x, widths[j], cells[j], align[j] if j < len(align) else "l",
                                 _MARK_TEXT.get(c.mark, "#1d2430"), size, lh)
                x += widths[j]
            self.y += rh
            self.hline(_MARGIN_X, _MARGIN_X + sum(widths), self.y)

    def _cell_lines(self, x: float, w: float, lines: list, a: str, color: str, size: float, lh: float) -> None:
        pad = _TABLE_PAD
        for k, ln in enumerate(lines):
            y = self.y + pad * 0.7 + k * lh
            if a == "r":
                self.text(x + w - pad, y, ln, size, color=color, ha="right")
            elif a == "c":
                self.text(x + w / 2, y, ln, size, color=color, ha="center")
            else:
                self.text(x + pad, y, ln, size, color=color)

    def _table_notes(self, t: Table, footnotes: list) -> None:
        """The numbered notes of a table's prose column, the row limit and the table's own note."""
        for k, txt in enumerate(footnotes, 1):
            self.lines(_wrap(f"[{k}] {txt}", self.col_w, 7.6), 7.6)
        notes = []
        if t.max_rows is not None and len(t.rows) > t.max_rows:
            notes.append(f"Showing the first {t.max_rows} of {len(t.rows)} rows.")
        if t.note:
            notes.append(t.note)
        self.y += 0.05
        if notes:
            self.lines(_wrap(" ".join(notes), self.col_w, 7.8), 7.8, color="#5b6573")
        self.y += 0.12

    def figure(self, f: FigureBlock) -> None:
        png = parse_png(f.png) if self.images is not None else None
        if png is not None:
            h_px, w_px = png.height, png.width
        else:
            import numpy as np
            from PIL import Image

            # 8-bit RGB as the PNG holds it (matplotlib's imread would make float RGBA of it, and the
            # PDF writer would convert it back)
            img = np.asarray(Image.open(io.BytesIO(f.png)).convert("RGB"))
            h_px, w_px = img.shape[:2]
        w = min(self.col_w, f.width_in)
        h = w * h_px / max(w_px, 1)
        cap = _wrap(f.caption, self.col_w, 8.0)
        cap_h = len(cap) * 1.35 * 8.0 / 72 + 0.1
        max_h = self.H - _MARGIN_TOP - _MARGIN_BOTTOM - cap_h - 0.1
        if h > max_h:
            w, h = w * max_h / h, max_h
        self.ensure(h + cap_h + 0.05)
        if png is not None:  # the PNG's own data becomes the image (see pdf_png)
            self.fig.add_artist(PngArtist(self.images, png, _MARGIN_X, self.H - self.y - h, w, h))
        else:
            ax = self.fig.add_axes([_MARGIN_X / self.W, 1 - (self.y + h) / self.H, w / self.W, h / self.H])
            ax.imshow(img, interpolation="none", aspect="auto")  # embedded at its own resolution
            ax.set_axis_off()
        self.y += h + 0.06
        self.lines(cap, 8.0, color="#5b6573")
        self.y += 0.14

    def block(self, b, following=None) -> None:
        if isinstance(b, Heading):
            self.heading(b, following)
        elif isinstance(b, Paragraph):
            self.paragraph(b)
        elif isinstance(b, BulletList):
            self.bullets(b)
        elif isinstance(b, KeyValues):
            self.kv(b)
        elif isinstance(b, Table):
            self.table(b)
        elif isinstance(b, FigureBlock):
            self.figure(b)
        elif isinstance(b, Details):
            self.heading(Heading(b.summary, level=4))
            for x in b.blocks:
                self.block(x)
        elif isinstance(b, PageBreak):
            if self.y > _MARGIN_TOP + 1e-6:
                self.new_page()
        elif isinstance(b, Cell):
            self.paragraph(Paragraph(b.text))
        else:
            raise TypeError(f"unknown report block {type(b).__name__}")


def render_pdf(report: Report, path, fills: list | None = None) -> int:
    """Lay ``report`` out on A4 pages and write it to ``path``; return the page count.

    ``fills``, when given, receives the share of each page's text area in use.
    """
    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages

    path = Path(path)
    meta = {
        "Title": plain(report.title, 200),
        "Creator": plain(report.meta.get("generator", "logcheck"), 200),
        "Producer": None,
        "CreationDate": None,
    }
    from .pdf_fonts import lean_font_subsets

    with matplotlib.rc_context({"pdf.fonttype": 42, "font.family": "DejaVu Sans"}), lean_font_subsets():
        with PdfPages(path, metadata=meta) as pdf:
            pager = _Pager(pdf, report)
            pager.title(report.title, report.subtitle)
            for i, b in enumerate(report.blocks):
                pager.block(b, report.blocks[i + 1] if i + 1 < len(report.blocks) else None)
            pager.close()
            n = pager.page_no
    from .pdf_outline import add_outline

    add_outline(path, pager.outline)
    if fills is not None:
        fills.extend(pager.fills)
    return n
