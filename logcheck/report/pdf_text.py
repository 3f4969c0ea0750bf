"""Text of the PDF reports set from cached glyph metrics and written straight into matplotlib's PDF page.

matplotlib 3.11 shapes every string it draws in a PDF with libraqm/HarfBuzz
(``RendererPdf.draw_text``: one ``ft2font._layout`` call, about 0.08 ms plus
0.02 ms a character, then a ``load_glyph`` and a ``track_glyph`` call per
character and a ``q cm BT ... ET Q`` block per string), and measures a
right-aligned or centred string by shaping it once more.  A report's strings
are short, plain Latin/Greek/symbol runs in one face (DejaVu Sans, regular or
bold), so the same result comes from a few numbers per glyph: the glyph index
and advance of each character and the kerning of each glyph pair, in font
units, read once per process from FreeType (public ``FT2Font`` calls) and
kept in :class:`FaceMetrics`.  :class:`PdfTextWriter` then sets all of a
page's strings in one ``BT ... ET`` text object (``Tm`` per string, ``TJ``
with the kerning), registering each glyph once per document with matplotlib's
glyph tracker, so the fonts are subset and embedded (with their ToUnicode
maps: the text stays extractable) by matplotlib exactly as before.

Measured on the committed comparison report (1,355 strings, 12 pages) in one
session, CPU time of the main process: drawing and measuring the text fell
from 1.65 s (``draw_text`` 1.35 s + ``get_text_width_height_descent`` 0.3 s)
to 0.09 s, and ``render_pdf`` as a whole from 3.1 s to 1.7 s (0.74 s with the
figures of :mod:`logcheck.report.pdf_png`).  Glyphs and kerning agree with
HarfBuzz's to its rounding of each advance to 1/64 px (these are exact; over a
100-character line the positions drift apart by at most 0.3 pt, checked on
every string of the committed reports); the Latin ligatures ff, fi, fl, ffi and
ffl are kept as HarfBuzz sets them in DejaVu Sans.  The extracted text of the
committed reports is the same on every page.

A string is set this way only when every character is "simple" (see
:func:`simple_char`: Latin, Greek, Cyrillic, punctuation, arrows, mathematical
and technical symbols, box drawing; no combining mark, right-to-left letter or
format character) and has a glyph in the face; any other string (e.g. Arabic
from a log file name) goes through ``renderer.draw_text`` as before, which
shapes it and warns about missing glyphs.  The writer relies on matplotlib's
PDF internals (``PdfFile._character_tracker.track_glyph(font, chars, glyph)``,
``PdfFile.fontName(FontPath, subset)``, TrueType fonts as Type 42 with 2-byte
codes); :func:`writer_for` checks for them and returns ``None`` otherwise, so
with another matplotlib release every string is drawn by matplotlib.
"""

from __future__ import annotations

import inspect
import threading
import unicodedata
from typing import Iterable

from matplotlib.artist import Artist

__all__ = ["FaceMetrics", "PdfTextWriter", "TextRun", "face_metrics", "simple_char", "writer_for"]

#: Code-point blocks set glyph by glyph: Latin, IPA, spacing modifiers, Greek, Cyrillic, Armenian
#: (below U+0590), phonetic extensions, Latin extended additional, Greek extended
#: (U+1D00-U+1FFF) and punctuation, super/subscripts, currency, letterlike symbols, number forms,
#: arrows, mathematical operators, technical symbols, box drawing, shapes, dingbats and
#: supplemental arrows/operators (U+2000-U+2BFF).
_SIMPLE_BLOCKS = ((0x20, 0x58F), (0x1D00, 0x1FFF), (0x2000, 0x2BFF))
#: Characters that need shaping or bidi handling, or are invisible controls.
_NOT_SIMPLE_CATEGORIES = {"Mn", "Mc", "Me", "Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"}
_NOT_SIMPLE_BIDI = {"R", "AL", "AN", "NSM", "LRE", "LRO", "RLE", "RLO", "PDF", "LRI", "RLI", "FSI", "PDI"}
#: Latin ligatures that HarfBuzz's default ``liga`` feature sets in DejaVu Sans, longest first,
#: with the Unicode compatibility code point through which the face's cmap names the glyph.
_LIGATURES = (("ffi", 0xFB03), ("ffl", 0xFB04), ("ff", 0xFB00), ("fi", 0xFB01), ("fl", 0xFB02))

_simple_cache: dict[str, bool] = {}


def simple_char(ch: str) -> bool:
    """Whether ``ch`` is set as one glyph with pair kerning only (no shaping, no bidi, not a control)."""
    r = _simple_cache.get(ch)
    if r is None:
        o = ord(ch)
        r = (any(lo <= o <= hi for lo, hi in _SIMPLE_BLOCKS) and not 0x7F <= o < 0xA0
             and unicodedata.category(ch) not in _NOT_SIMPLE_CATEGORIES
             and unicodedata.bidirectional(ch) not in _NOT_SIMPLE_BIDI)
        _simple_cache[ch] = r
    return r


class FaceMetrics:
    """Glyph indices, advances and pair kerning of one TrueType face, in font units, read lazily.

    ``font`` is a :class:`matplotlib.ft2font.FT2Font` (``matplotlib.font_manager.get_font``).
    Advances are FreeType's unscaled, unhinted ``horiAdvance``; kerning is FreeType's
    unscaled ``get_kerning`` (the face's ``kern`` table, which in DejaVu Sans holds the same
    pairs as the GPOS kerning that HarfBuzz applies).
    """

    def __init__(self, font):
        from matplotlib.ft2font import Kerning, LoadFlags

        self.font = font
        self.upem = float(font.units_per_EM)
        self._flags = LoadFlags.NO_SCALE | LoadFlags.NO_HINTING
        self._unscaled = Kerning.UNSCALED
        self._glyphs: dict[str, tuple[int, int] | None] = {}
        self._kern: dict[tuple[int, int], int] = {}
        self.ligatures = [(seq, gid) for seq, cp in _LIGATURES if (gid := font.get_char_index(cp))]

    def glyph(self, chars: str) -> tuple[int, int] | None:
        """``(glyph index, advance)`` of a character (or of a ligature's characters), ``None`` if the face lacks it."""
        g = self._glyphs.get(chars, False)
        if g is False:
            if len(chars) == 1:
                gid = self.font.get_char_index(ord(chars))
            else:
                gid = next((gi for seq, gi in self.ligatures if seq == chars), 0)
            g = None
            if gid:
                g = (gid, int(self.font.load_glyph(gid, flags=self._flags).horiAdvance))
            self._glyphs[chars] = g
        return g

    def kern(self, left: int, right: int) -> int:
        k = self._kern.get((left, right))
        if k is None:
            k = self._kern[(left, right)] = int(self.font.get_kerning(left, right, self._unscaled))
        return k

    def shape(self, s: str) -> list[tuple[str, int, int, int]] | None:
        """Glyphs of a string, as HarfBuzz sets it in this face.

        Parameters
        ----------
        s : str
            One line of text.

        Returns
        -------
        list of (str, int, int, int) or None
            ``(characters, glyph index, advance, kerning before the glyph)`` per glyph, in font
            units; the Latin ligatures take several characters.  ``None`` when ``s`` needs
            matplotlib's shaping: a character that is not :func:`simple_char` or has no glyph.
        """
        out: list[tuple[str, int, int, int]] = []
        prev = 0
        i, n = 0, len(s)
        ligs = self.ligatures
        while i < n:
            ch = s[i]
            chars = ch
            if ch == "f" and ligs:
                for seq, _ in ligs:
                    if s.startswith(seq, i):
                        chars = seq
                        break
            elif not simple_char(ch):
                return None
            g = self.glyph(chars)
            if g is None:
                return None
            gid, adv = g
            out.append((chars, gid, adv, self.kern(prev, gid) if prev else 0))
            prev = gid
            i += len(chars)
        return out

    @staticmethod
    def advance(run) -> int:
        """Width of a shaped run (advances and kerning), font units: what matplotlib's measurement returns."""
        return sum(a + k for _, _, a, k in run)


_faces: dict[tuple[bool, int], FaceMetrics] = {}


def face_metrics(bold: bool) -> FaceMetrics:
    """The metrics of the report's face, kept for the process.

    Parameters
    ----------
    bold : bool
        DejaVu Sans Bold rather than DejaVu Sans, as ``matplotlib.font_manager.findfont`` resolves it.

    Returns
    -------
    FaceMetrics
        One per face and thread (matplotlib keeps one ``FT2Font`` per thread, and a face's glyph
        slot is not shared between threads).  Looking it up is a dict access: building the
        ``FontProperties`` and calling ``findfont`` for each of 1,355 strings cost 0.05 s.
    """
    key = (bool(bold), threading.get_ident())
    m = _faces.get(key)
    if m is None:
        from matplotlib import font_manager

        prop = font_manager.FontProperties(family="DejaVu Sans", weight="bold" if bold else "normal")
        m = _faces[key] = FaceMetrics(font_manager.get_font(font_manager.findfont(prop)))
    return m


def _num(v: float) -> bytes:
    s = b"%.3f" % v
    s = s.rstrip(b"0").rstrip(b".")
    return b"0" if s in (b"-0", b"") else s


class PdfTextWriter:
    """Sets strings on the pages of one matplotlib ``PdfFile``; see the module docstring.

    One writer serves every page of a document: it remembers, per face and glyph, the font
    resource and 2-byte code that matplotlib's glyph tracker gave it.
    """

    def __init__(self, pdf_file):
        from matplotlib.font_manager import FontPath

        self.file = pdf_file
        self._tracker = pdf_file._character_tracker
        self._font_path = FontPath
        self._codes: dict[tuple[tuple[str, int], str], tuple[bytes, bytes]] = {}
        self._colors: dict[str, bytes] = {}

    def _code(self, face: FaceMetrics, chars: str, gid: int) -> tuple[bytes, bytes] | None:
        key = ((face.font.fname, face.font.face_index), chars)
        c = self._codes.get(key)
        if c is None:
            from matplotlib.backends.backend_pdf import pdfRepr

            subset, code = self._tracker.track_glyph(face.font, chars, gid)
            if not 0 <= int(code) < 0x10000:
                return None
            name = self.file.fontName(self._font_path(face.font.fname, face.font.face_index), subset)
            c = self._codes[key] = (pdfRepr(name), b"%04x" % int(code))
        return c

    def _color(self, color: str) -> bytes:
        c = self._colors.get(color)
        if c is None:
            from matplotlib.colors import to_rgb

            c = self._colors[color] = b"%s %s %s rg" % tuple(_num(v) for v in to_rgb(color))
        return c

    def text_object(self, items: Iterable[tuple]) -> bytes | None:
        """One ``q BT ... ET Q`` block for ``items`` ``(x_pt, y_pt, s, size, bold, color, run)`` where ``run`` is
        the string shaped by :meth:`FaceMetrics.shape`; ``None`` if a glyph cannot be given a 2-byte code."""
        out = [b"q BT"]
        font_now = color_now = None
        for x, y, _s, size, bold, color, run in items:
            face = face_metrics(bold)
            col = self._color(color)
            if col != color_now:
                out.append(col)
                color_now = col
            out.append(b"1 0 0 1 %s %s Tm" % (_num(x), _num(y)))
            size_b = _num(size)
            arr: list[bytes] = []
            scale = 1000.0 / face.upem
            for chars, gid, _adv, kern in run:
                c = self._code(face, chars, gid)
                if c is None:
                    return None
                name, code = c
                if (name, size_b) != font_now:
                    if arr:
                        out.append(b"[" + b"".join(arr) + b"] TJ")
                        arr = []
                    out.append(b"%s %s Tf" % (name, size_b))
                    font_now = (name, size_b)
                if kern:
                    arr.append(b" %s " % _num(-kern * scale))
                arr.append(b"<" + code + b">")
            if arr:
                out.append(b"[" + b"".join(arr) + b"] TJ")
        out.append(b"ET Q\n")
        return b"\n".join(out)


def writer_for(renderer, cache: dict) -> PdfTextWriter | None:
    """The text writer of the document that ``renderer`` draws into.

    Parameters
    ----------
    renderer
        The renderer handed to an artist's ``draw``.
    cache : dict
        Holds the writer of each document (``id(PdfFile) -> (PdfFile, writer or None)``), so that
        the checks run once per document; the caller keeps one dict per document.

    Returns
    -------
    PdfTextWriter or None
        ``None`` when the renderer is not matplotlib's PDF renderer with the internals this
        module writes through, or fonts are not embedded as TrueType (``pdf.fonttype`` 42) or
        ``pdf.use14corefonts`` is on: then every string is drawn with ``renderer.draw_text``.
    """
    import matplotlib as mpl

    f = getattr(renderer, "file", None)
    if f is None:
        return None
    entry = cache.get(id(f))
    if entry is not None and entry[0] is f:
        return entry[1]
    truetype = mpl.rcParams["pdf.fonttype"] == 42 and not mpl.rcParams["pdf.use14corefonts"]
    w = PdfTextWriter(f) if truetype and _compatible(renderer, f) else None
    cache[id(f)] = (f, w)
    return w


def _compatible(renderer, f) -> bool:
    try:
        from matplotlib import font_manager
        from matplotlib.backends.backend_pdf import PdfFile, RendererPdf

        # PdfPages draws through a MixedModeRenderer, which hands every call to the PDF renderer
        # unless an artist is rasterized (none of the report pages' artists is).
        inner = getattr(renderer, "_renderer", renderer)
        if not isinstance(inner, RendererPdf) or not isinstance(f, PdfFile) or inner.file is not f:
            return False
        if not hasattr(font_manager, "FontPath"):
            return False
        params = list(inspect.signature(f._character_tracker.track_glyph).parameters)
        if params[:3] != ["font", "chars", "glyph"]:
            return False
        if "subset" not in inspect.signature(f.fontName).parameters:
            return False
        return callable(getattr(f, "write", None)) and callable(getattr(inner, "check_gc", None))
    except (AttributeError, ImportError, TypeError, ValueError):
        return False


class TextRun(Artist):
    """Single-line strings of one page, drawn straight through the renderer.

    A matplotlib ``Text`` per string measures every string before drawing it (about
    1 ms each, and a report has some 1,700); here a string is placed by the font's
    line metrics ("lp", as ``Text`` does for one line set ``va="top"``) and measured
    only when it is right-aligned or centred.  Nothing is parsed as mathtext.  In a
    PDF the strings are set from cached glyph metrics in one text object per page
    (:class:`PdfTextWriter`); a string that needs shaping, and every string with
    another renderer, goes through ``renderer.draw_text``.
    """

    def __init__(self, page_h_in: float, writers: dict | None = None):
        super().__init__()
        self.set_zorder(3)  # as figure text: above the page's shading and rules
        self.page_h = page_h_in
        self.items: list[tuple] = []
        self.writers = {} if writers is None else writers  # shared by the pages of a document

    def draw(self, renderer) -> None:
        from matplotlib.font_manager import FontProperties

        scale = renderer.points_to_pixels(72.0)  # display units per inch
        writer = writer_for(renderer, self.writers) if scale == 72.0 else None
        metrics: dict = {}
        fast: list[tuple] = []
        gc = renderer.new_gc()

        def flush() -> None:
            block = writer.text_object(fast) if fast else b""
            if block is None:  # a glyph without a 2-byte code: let matplotlib draw these too
                for x, y, s, size, bold, color, _ in fast:
                    gc.set_foreground(color)
                    renderer.draw_text(gc, x, y, s, metrics[(size, bold)][0], 0.0, ismath=False)
            elif block:
                # Bring matplotlib's graphics state to this plain context first: that ends a clip
                # left set by an artist drawn before (a figure's axes), as draw_text would.
                gc.set_foreground("black")
                renderer.check_gc(gc, gc.get_rgb())
                writer.file.write(block)
            fast.clear()

        try:
            for x_in, y_in, s, size, bold, color, ha in self.items:
                if not s:
                    continue
                key = (size, bold)
                if key not in metrics:
                    prop = FontProperties(family="DejaVu Sans", size=size, weight="bold" if bold else "normal")
                    _, h, d = renderer.get_text_width_height_descent("lp", prop, ismath=False)
                    metrics[key] = (prop, h - d)
                prop, ascent = metrics[key]
                x = x_in * scale
                y = (self.page_h - y_in) * scale - ascent
                run = None
                if writer is not None:
                    face = face_metrics(bold)
                    run = face.shape(s)
                if run is not None:
                    if ha != "left":
                        w = face.advance(run) * size / face.upem
                        x -= w if ha == "right" else w / 2
                    fast.append((x, y, s, size, bold, color, run))
                    continue
                if fast:
                    flush()
                if ha != "left":
                    w = renderer.get_text_width_height_descent(s, prop, ismath=False)[0]
                    x -= w if ha == "right" else w / 2
                gc.set_foreground(color)
                renderer.draw_text(gc, x, y, s, prop, 0.0, ismath=False)
            if fast:
                flush()
        finally:
            gc.restore()
