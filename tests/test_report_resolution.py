"""Report figures are 2x-resolution PNGs: sharp on high-density screens, 200 dpi or more in the PDF."""

from __future__ import annotations

import io
import re

import pytest

from logcheck.report import FigureBlock, Report
from logcheck.report import figures as F
from logcheck.report.html import render_html
from logcheck.report.pdf import render_pdf


def _report() -> Report:
    r = Report(title="resolution")
    fig = F.exponent_errorbars(["x", "y"], [{"label": "flight", "values": [0.2, 0.3], "lo": [0.1, 0.2],
                                             "hi": [0.3, 0.4]}])
    r.figure(fig, "a figure", dpi=110)
    return r


def test_a_figure_holds_twice_the_pixels_it_is_shown_at():
    from PIL import Image

    r = _report()
    fb = next(b for b in r.blocks if isinstance(b, FigureBlock))
    im = Image.open(io.BytesIO(fb.png))
    assert im.mode == "RGB"  # opaque: no alpha channel to carry
    assert im.size == (round(fb.width_in * 110 * F.PNG_SCALE), round(fb.height_in * 110 * F.PNG_SCALE))
    assert F.PNG_SCALE >= 2
    html = render_html(r)
    w, h = map(int, re.search(r'<img [^>]*width="(\d+)" height="(\d+)"', html).groups())
    assert (w * F.PNG_SCALE, h * F.PNG_SCALE) == im.size  # shown at half its pixel size


def test_the_pdf_embeds_the_figure_at_200_dpi_or_more(tmp_path):
    pypdf = pytest.importorskip("pypdf")
    r = _report()
    fb = next(b for b in r.blocks if isinstance(b, FigureBlock))
    out = tmp_path / "r.pdf"
    render_pdf(r, out)
    images = [img for page in pypdf.PdfReader(str(out)).pages for img in page.images]
    assert len(images) == 1
    px_w = images[0].image.size[0]
    assert px_w / fb.width_in >= 200  # placed at most width_in wide
