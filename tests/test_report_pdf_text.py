"""The PDF's text set from cached glyph metrics (logcheck.report.pdf_text): extractable, placed as matplotlib
places it, and handed to matplotlib when a string needs shaping."""

from __future__ import annotations

import io

import numpy as np
import pytest

pypdf = pytest.importorskip("pypdf")

from logcheck.report import FigureBlock, PageBreak, Report  # noqa: E402
from logcheck.report import pdf_text  # noqa: E402
from logcheck.report.pdf import render_pdf  # noqa: E402

def _fast_path_internals() -> bool:
    """Whether this matplotlib has the internals the fast text path writes through (3.10+)."""
    from matplotlib import font_manager, ft2font

    return hasattr(font_manager, "FontPath") and hasattr(ft2font, "LoadFlags") and hasattr(ft2font.FT2Font, "_layout")


needs_fast_path = pytest.mark.skipif(
    not _fast_path_internals(),
    reason="this matplotlib lacks the internals of the fast text path: every string is drawn by matplotlib")

SAMPLES = [
    "λ_max ± 0.05 ≤ 0.2 → stable — ok",
    "AVAT Wave: office affluent fluffy ffi ffl fifty",
    "Offline flight-config ─ • … “quoted” ‘x’ ° µ Σ|%| ↑ ↓",
    "Ωμέγα, Кириллица, naïve café, 12:34:56.789",
]


def _report(strings, bold_heading=True) -> Report:
    r = Report(title="Text check", subtitle=strings[0])
    if bold_heading:
        r.heading(strings[1])
    for s in strings:
        r.paragraph(s)
    r.table(["name", "value"], [[s[:20], s[-12:]] for s in strings], align=["l", "r"])
    return r


def _text(path) -> str:
    return "\n".join(p.extract_text() for p in pypdf.PdfReader(str(path)).pages)


def _count_draw_text(monkeypatch):
    from matplotlib.backends import backend_pdf

    calls = []
    orig = backend_pdf.RendererPdf.draw_text

    def counting(self, gc, x, y, s, *a, **k):
        calls.append(s)
        return orig(self, gc, x, y, s, *a, **k)

    monkeypatch.setattr(backend_pdf.RendererPdf, "draw_text", counting)
    return calls


@needs_fast_path
def test_simple_strings_are_set_without_matplotlib_layout_and_extract_unchanged(tmp_path, monkeypatch):
    calls = _count_draw_text(monkeypatch)
    fast = tmp_path / "fast.pdf"
    render_pdf(_report(SAMPLES), fast)
    assert calls == [], "every sample string is simple: none should go through draw_text"
    text = _text(fast)
    for s in SAMPLES:
        assert s in text, s

    # The same document drawn entirely by matplotlib extracts to the same text.
    monkeypatch.setattr(pdf_text, "writer_for", lambda renderer, cache: None)
    slow = tmp_path / "slow.pdf"
    render_pdf(_report(SAMPLES), slow)
    assert len(calls) >= 15
    assert _text(slow) == text


@needs_fast_path
def test_a_string_that_needs_shaping_goes_to_matplotlib(tmp_path, monkeypatch):
    calls = _count_draw_text(monkeypatch)
    mixed = ["plain first line", "e\u0301t\u0301e\u0301 combining accents", "plain last line"]
    out = tmp_path / "m.pdf"
    render_pdf(_report(mixed, bold_heading=False), out)
    assert any("\u0301" in s for s in calls)
    assert not any(s.startswith("plain") for s in calls)
    text = _text(out)
    assert "plain first line" in text and "plain last line" in text


@needs_fast_path
def test_glyphs_and_kerning_agree_with_harfbuzz():
    from matplotlib.ft2font import LoadFlags

    for bold in (False, True):
        face = pdf_text.face_metrics(bold)
        font = face.font
        if not hasattr(font, "_layout"):
            pytest.skip("this matplotlib does not shape with libraqm")
        size = 9.3
        font.clear()
        font.set_size(size, 72)
        for s in SAMPLES + ["AVAVAV To Ty Yo LT", "0.253 [0.243, 0.263]", "Benjamini-Hochberg"]:
            run = face.shape(s)
            items = list(font._layout(s, LoadFlags.NO_HINTING))
            assert [g for _, g, _, _ in run] == [it.glyph_index for it in items], s
            # The kerning before each glyph, in points, to HarfBuzz's 1/64 px rounding.
            kerns = np.array([k for *_, k in run]) * size / face.upem
            assert np.abs(kerns[1:] - np.array([it.prev_kern for it in items])[1:]).max() < 1 / 64 + 1e-9, s
            # The advance width, as matplotlib measures it (drift of rounded advances: < 1/128 pt a glyph).
            font.set_text(s, 0.0, flags=LoadFlags.NO_HINTING)
            w = font.get_width_height()[0] / 64
            assert abs(face.advance(run) * size / face.upem - w) <= len(run) / 128 + 0.02, s


def test_simple_char():
    assert all(pdf_text.simple_char(c) for c in "aZ09 λ±≤→—─•°µΣé")
    assert not any(pdf_text.simple_char(c) for c in "\u0301\u05d0\u0627\u200f\t\x85\u4e2d")


def _clip_active_at_text(content: bytes, reader) -> list[bool]:
    """For each BT in a page's content: whether a clip path is in force there."""
    ops = pypdf.generic.ContentStream(pypdf.generic.StreamObject(), reader)
    ops.set_data(content)
    stack = [False]
    out = []
    pending_clip = False
    for _operands, op in ops.operations:
        if op == b"q":
            stack.append(stack[-1])
        elif op == b"Q":
            stack.pop()
        elif op in (b"W", b"W*"):
            pending_clip = True
        elif op == b"n" and pending_clip:
            stack[-1] = True
            pending_clip = False
        elif op == b"BT":
            out.append(stack[-1])
    return out


def test_text_after_a_figure_is_not_clipped_to_it(tmp_path):
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (60, 30), (200, 30, 30)).save(buf, format="png")
    r = Report(title="Figure then text")
    r.blocks.append(PageBreak())  # a page with nothing but the figure and text (no rule drawn after the figure)
    r.blocks.append(FigureBlock(png=buf.getvalue(), caption="The caption under the figure", alt="fig",
                                width_in=3.0, height_in=1.5, dpi=100))
    r.paragraph("A paragraph after the figure.")
    out = tmp_path / "f.pdf"
    render_pdf(r, out)
    rd = pypdf.PdfReader(str(out))
    assert len(rd.pages) == 2
    page = rd.pages[1]
    flags = _clip_active_at_text(page.get_contents().get_data(), rd)
    assert flags and not any(flags)
    assert "A paragraph after the figure." in page.extract_text()



def _glyph_xs(path, needle_codes: int) -> list[list[float]]:
    """x positions (pt) of the glyphs of every TJ line with at least ``needle_codes`` glyphs, from the content
    stream and the embedded fonts' /W widths (how a PDF viewer places them)."""
    rd = pypdf.PdfReader(str(path))
    page = rd.pages[0]
    fonts = page["/Resources"]["/Font"].get_object()
    widths = {}
    for name, ref in fonts.items():
        desc = ref.get_object()["/DescendantFonts"][0].get_object()
        w, table = list(desc["/W"]), {}
        i = 0
        while i < len(w):
            first, ws = int(w[i]), w[i + 1]
            for k, v in enumerate(ws):
                table[first + k] = float(v)
            i += 2
        widths[name] = table
    ops = pypdf.generic.ContentStream(page.get_contents(), rd).operations
    lines, x, font, size, cur = [], 0.0, None, 0.0, None
    for operands, op in ops:
        if op == b"Tm":
            x = float(operands[4])
            cur = []
            lines.append(cur)
        elif op == b"Tf":
            font, size = operands[0], float(operands[1])
        elif op == b"TJ" and cur is not None:
            for el in operands[0]:
                if isinstance(el, (int, float, pypdf.generic.FloatObject, pypdf.generic.NumberObject)):
                    x -= float(el) / 1000 * size
                else:
                    data = bytes(el.original_bytes if hasattr(el, "original_bytes") else el)
                    for j in range(0, len(data), 2):
                        code = int.from_bytes(data[j:j + 2], "big")
                        cur.append(x)
                        x += widths[font][code] / 1000 * size
    return [ln for ln in lines if len(ln) >= needle_codes]


@needs_fast_path
def test_glyphs_land_where_harfbuzz_puts_them(tmp_path):
    from matplotlib.ft2font import LoadFlags

    s = "AVAVAV To Ty Yo LT WAW kerning pairs"
    r = Report(title="k")
    r.paragraph(s)
    out = tmp_path / "k.pdf"
    render_pdf(r, out)
    xs = _glyph_xs(out, len(s))
    assert len(xs) == 1 and len(xs[0]) == len(s)
    face = pdf_text.face_metrics(False)
    if not hasattr(face.font, "_layout"):
        pytest.skip("this matplotlib does not shape with libraqm")
    face.font.clear()
    face.font.set_size(9.3, 72)
    hb = np.array([it.x for it in face.font._layout(s, LoadFlags.NO_HINTING)])
    got = np.array(xs[0]) - xs[0][0]
    # HarfBuzz rounds each advance to 1/64 px; the PDF's widths are rounded to 1/1000 em.
    assert np.abs(got - hb).max() < len(s) * (1 / 128 + 9.3 / 2000)
    # ... and the kerning is applied with the right sign: "AV" is set tighter than the advances alone.
    a_w = face.glyph("A")[1] * 9.3 / face.upem
    assert got[1] - got[0] < a_w - 0.3
