"""The PDF's embedded font subsets leave out the layout tables, and the text still reads back whole."""

from __future__ import annotations

import io

import pytest

pypdf = pytest.importorskip("pypdf")
ttLib = pytest.importorskip("fontTools.ttLib")

from logcheck.report import Heading, Paragraph, Report  # noqa: E402
from logcheck.report.pdf import render_pdf  # noqa: E402
from logcheck.report.pdf_fonts import LAYOUT_TABLES, lean_font_subsets  # noqa: E402


def _embedded_fonts(path):
    """(base font name, TTFont) of every TrueType program embedded in the PDF."""
    rd = pypdf.PdfReader(str(path))
    seen, out = set(), []
    for pg in rd.pages:
        fonts = pg.get("/Resources", {}).get("/Font", {})
        for ref in fonts.values():
            f = ref.get_object()
            desc = f.get("/FontDescriptor")
            if desc is None and "/DescendantFonts" in f:
                desc = f["/DescendantFonts"][0].get_object().get("/FontDescriptor")
            if desc is None or "/FontFile2" not in desc.get_object():
                continue
            stream = desc.get_object()["/FontFile2"].get_object()
            key = (str(f.get("/BaseFont")), id(stream))
            if key[0] in seen:
                continue
            seen.add(key[0])
            out.append((key[0], ttLib.TTFont(io.BytesIO(stream.get_data()))))
    return out


def test_the_report_fonts_have_no_layout_tables_and_the_text_reads_back(tmp_path):
    r = Report("Fonts: λ, σ and ± in a heading")
    r.add(Heading("Ünïcode and bold", 2))
    r.add(Paragraph("λ_max = 0.906 ± 0.01 per second; Kantz, Rosenstein, Theiler — 10 % noise."))
    out = tmp_path / "f.pdf"
    render_pdf(r, out)
    fonts = _embedded_fonts(out)
    assert fonts, "no TrueType font program was embedded"
    for name, tt in fonts:
        tables = set(tt.keys())
        assert "glyf" in tables and "cmap" in tables, name
        assert not tables & set(LAYOUT_TABLES), (name, sorted(tables & set(LAYOUT_TABLES)))
    text = "".join(p.extract_text() for p in pypdf.PdfReader(str(out)).pages)
    for s in ("λ_max = 0.906 ± 0.01 per second", "Kantz, Rosenstein, Theiler", "Ünïcode and bold"):
        assert s in text


def test_the_hook_changes_nothing_outside_its_context():
    from fontTools import subset
    from matplotlib import font_manager

    path = font_manager.findfont("DejaVu Sans")
    with lean_font_subsets():
        opts = subset.Options()
        subset.load_font(path, opts).close()
        assert set(LAYOUT_TABLES) <= set(opts.drop_tables)
    opts = subset.Options()
    before = list(opts.drop_tables)
    font = subset.load_font(path, opts)
    assert opts.drop_tables == before
    assert "GSUB" in font and "GPOS" in font  # the font itself is read as it is
    font.close()
