"""Figure PNGs embedded in the PDF without decoding (logcheck.report.pdf_png): same pixels, same place, and the
decoding path for any PNG that cannot be embedded as it is."""

from __future__ import annotations

import io
import shutil
import struct
import subprocess
import zlib

import numpy as np
import pytest

pypdf = pytest.importorskip("pypdf")
from PIL import Image  # noqa: E402

from logcheck.report import FigureBlock, PageBreak, Report  # noqa: E402
from logcheck.report import pdf_png  # noqa: E402
from logcheck.report.pdf import render_pdf  # noqa: E402


def _png(arr: np.ndarray, **save) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="png", **save)
    return buf.getvalue()


def _pil_png(im) -> bytes:
    buf = io.BytesIO()
    im.save(buf, format="png")
    return buf.getvalue()


def _noise(h=23, w=37, channels=3, seed=1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shape = (h, w, channels) if channels > 1 else (h, w)
    return rng.integers(0, 256, size=shape, dtype=np.uint8)


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))


def _hand_png(rows: bytes, w: int, h: int, ctype: int = 2, depth: int = 8, interlace: int = 0) -> bytes:
    ihdr = struct.pack(">IIBBBBB", w, h, depth, ctype, 0, 0, interlace)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(rows)) + _chunk(b"IEND", b"")


def _report(*pngs: bytes) -> Report:
    r = Report(title="Figures")
    for i, p in enumerate(pngs):
        r.blocks.append(PageBreak())
        r.blocks.append(FigureBlock(png=p, caption=f"Figure {i}", alt=f"f{i}", width_in=4.0, height_in=2.5, dpi=100))
    return r


def _images(path) -> list:
    """``(pixels, image dictionary)`` of each image XObject of the document (pypdf decodes the pixels)."""
    page = pypdf.PdfReader(str(path)).pages[0]
    return [(np.asarray(im.image), im.indirect_reference.get_object()) for im in page.images]


def test_figure_pngs_parse_as_rgb_with_their_idat():
    from logcheck.report.figures import figure_png, new_figure

    fig = new_figure(2.0, 1.0)
    fig.add_subplot().plot([0, 1], [1, 0])
    data = figure_png(fig, dpi=50)
    p = pdf_png.parse_png(data)
    assert p is not None and p.colors == 3
    assert (p.height, p.width) == np.asarray(Image.open(io.BytesIO(data))).shape[:2]
    assert zlib.decompress(p.idat)[:: 1 + 3 * p.width].count(b"\x05") == 0


def test_pngs_that_cannot_be_embedded_as_they_are_are_refused():
    rgb = _noise()
    ok_rows = b"".join(b"\x00" + rgb[i].tobytes() for i in range(rgb.shape[0]))
    assert pdf_png.parse_png(_hand_png(ok_rows, 37, 23)) is not None
    assert pdf_png.parse_png(_png(_noise(channels=1))).colors == 1
    refused = {
        "rgba": _png(_noise(channels=4)),
        "palette": _pil_png(Image.fromarray(rgb).convert("P")),
        "16-bit": _hand_png(b"\x00" * (23 * (1 + 37 * 6)), 37, 23, depth=16),
        "interlaced": _hand_png(ok_rows, 37, 23, interlace=1),
        "bad filter byte": _hand_png(b"\x07" + ok_rows[1:], 37, 23),
        "short rows": _hand_png(ok_rows[:-1], 37, 23),
        "long rows": _hand_png(ok_rows + b"\x00", 37, 23),
        "not a png": b"GIF89a" + bytes(50),
        "empty": b"",
    }
    good = _png(rgb)
    bad_crc = bytearray(good)
    bad_crc[40] ^= 0xFF  # inside the first IDAT (or IHDR): its CRC no longer matches
    refused["bad crc"] = bytes(bad_crc)
    refused["truncated"] = good[: len(good) // 2]
    for why, data in refused.items():
        assert pdf_png.parse_png(data) is None, why


def test_an_embedded_figure_keeps_its_pixels_and_its_compressed_data(tmp_path):
    rgb, grey = _noise(seed=2), _noise(h=31, w=17, channels=1, seed=3)
    pngs = (_png(rgb), _png(grey))
    out = tmp_path / "r.pdf"
    render_pdf(_report(*pngs), out)
    images = _images(out)
    assert len(images) == 2
    data = out.read_bytes()
    for src, png in zip((rgb, grey), pngs):
        img, obj = next((i, o) for i, o in images if i.shape[:2] == src.shape[:2])
        assert obj["/DecodeParms"]["/Predictor"] == 10
        assert pdf_png.parse_png(png).idat in data, "the PNG's own IDAT, not a re-encoding"
        assert np.array_equal(img.reshape(src.shape), src), "same pixels, first row at the top"
    text = "".join(p.extract_text() for p in pypdf.PdfReader(str(out)).pages)
    assert "Figure 0" in text and "Figure 1" in text


def test_a_png_that_needs_decoding_is_drawn_as_before(tmp_path):
    rgba = _noise(channels=4, seed=4)
    out = tmp_path / "r.pdf"
    render_pdf(_report(_png(rgba)), out)
    (img, obj), = _images(out)
    assert pdf_png.parse_png(_png(rgba)) is None
    # matplotlib stores the rows bottom first and flips them when drawing
    assert np.array_equal(img.reshape(23, 37, 3)[::-1], rgba[..., :3])


@pytest.mark.skipif(shutil.which("pdftoppm") is None, reason="needs poppler's pdftoppm")
def test_an_embedded_figure_looks_as_the_decoded_one(tmp_path, monkeypatch):
    rgb = np.zeros((40, 60, 3), np.uint8)
    rgb[:10] = (255, 0, 0)  # a red band on top, a blue square at the lower left: orientation shows
    rgb[25:, :15] = (0, 0, 255)
    r = _report(_png(rgb))
    fast, slow = tmp_path / "fast.pdf", tmp_path / "slow.pdf"
    render_pdf(r, fast)
    monkeypatch.setattr(pdf_png.PngPassthrough, "for_pages", classmethod(lambda cls, pages: None))
    render_pdf(_report(_png(rgb)), slow)
    pages = []
    for p in (fast, slow):
        subprocess.run(["pdftoppm", "-r", "60", "-f", "2", "-l", "2", "-png", str(p), str(p.with_suffix(""))],
                       check=True)
        png = next(tmp_path.glob(p.stem + "*.png"))
        pages.append(np.asarray(Image.open(png).convert("RGB")).astype(int))
    a, b = pages
    assert a.shape == b.shape
    assert np.abs(a - b).mean() < 0.5
    red = (a[..., 0] > 200) & (a[..., 1] < 60) & (a[..., 2] < 60)
    blue = (a[..., 2] > 200) & (a[..., 0] < 60) & (a[..., 1] < 60)
    assert red.any() and blue.any() and np.nonzero(red)[0].mean() < np.nonzero(blue)[0].mean()
