"""Figure PNGs placed in the PDF reports without decoding them: the PNG's image data becomes the image XObject.

The figures of a report are 8-bit RGB, non-interlaced PNGs
(:func:`logcheck.report.figures.figure_png`).  Their concatenated ``IDAT``
chunks are a zlib stream of rows, each led by its PNG filter byte, which is
exactly what a PDF image XObject with ``/Filter /FlateDecode`` and
``/DecodeParms << /Predictor 10 /Colors 3 /Columns w >>`` holds (ISO 32000-1,
7.4.4.4: predictor values of 10 and over mean "PNG filters, chosen per row").
Drawn the usual way (``Axes.imshow`` of the decoded pixels), matplotlib's PDF
writer instead decodes the PNG (PIL), copies the pixels, counts the colours
and encodes a new PNG to take its ``IDAT`` again.

:func:`parse_png` reads and checks a PNG (signature, chunk CRCs, an 8-bit grey
or RGB non-interlaced header, the inflated size and the row filter bytes) and
returns ``None`` for anything else, which is then drawn as before.
:class:`PngPassthrough` draws a 1x1 stand-in image through matplotlib's
public ``draw_image`` (so the page content, the clip state and the
``/XObject`` resources are matplotlib's own) and, when matplotlib writes the
document's images at the end, writes the PNG's data as that image object
instead of the stand-in.  It relies on two internals of matplotlib's
``PdfFile`` (``_images``, a dict of ``(image, name, object)``, and
``writeImages``); :meth:`PngPassthrough.for_pages` checks them and returns
``None`` when they are not as expected, and the figures are drawn with
``imshow``.

Measured on the committed comparison report (7 figures, 12 pages), CPU time of
the main process in one session: placing and writing the figures fell from
1.1 s (PIL decoding and ``imshow`` 0.55 s, ``writeImages`` 0.56 s) to 0.15 s,
0.12 s of which is :func:`parse_png` inflating the rows to check them; the
images in the PDF have the same pixels (read back with pypdf in
``tests/test_report_pdf_png.py``), stored top row first as in the PNG (matplotlib
stores them bottom row first and flips them when drawing).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

from matplotlib.artist import Artist

__all__ = ["PngArtist", "PngData", "PngPassthrough", "parse_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Colour type of the PNG header -> colour components (0: grey, 2: RGB; no palette, no alpha).
_COLORS = {0: 1, 2: 3}
#: Largest image accepted, pixels (a report figure is about 1,800 x 1,000).
MAX_PIXELS = 40_000_000


@dataclass(frozen=True)
class PngData:
    """An 8-bit grey or RGB non-interlaced PNG: its size, colour components and zlib-compressed rows."""

    width: int
    height: int
    colors: int
    idat: bytes


def parse_png(data: bytes) -> PngData | None:
    """The image data of a PNG that can be embedded as it is.

    Parameters
    ----------
    data : bytes
        A PNG file.

    Returns
    -------
    PngData or None
        ``None`` unless every check passes: the signature, every chunk's length and CRC,
        one header (8 bits per component, grey or RGB, compression and filter method 0,
        not interlaced) before the consecutive ``IDAT`` chunks, ``IEND`` at the end, no
        other critical chunk but a palette suggestion in an RGB image, and rows that
        inflate to the header's size with filter bytes 0-4.  Ancillary chunks (gamma,
        colour profile, transparency key, text) are ignored, as the decoding path ignores
        them.  Inflating the rows to check them is most of the cost: 0.12 s for the seven
        1760-pixel-wide figures of the committed comparison report, against 1.1 s for
        decoding and re-encoding them.
    """
    try:
        return _parse(memoryview(bytes(data)))
    except (ValueError, struct.error, zlib.error, IndexError):
        return None


def _parse(mv: memoryview) -> PngData | None:
    if bytes(mv[:8]) != _SIGNATURE:
        return None
    pos, n = 8, len(mv)
    header = None
    idat: list[bytes] = []
    idat_done = False
    while True:
        if pos + 12 > n:
            return None
        length, = struct.unpack(">I", mv[pos:pos + 4])
        kind = bytes(mv[pos + 4:pos + 8])
        end = pos + 8 + length
        if length > 0x7FFFFFFF or end + 4 > n:
            return None
        body = mv[pos + 8:end]
        crc, = struct.unpack(">I", mv[end:end + 4])
        if zlib.crc32(body, zlib.crc32(kind)) != crc:
            return None
        pos = end + 4
        if header is None:
            if kind != b"IHDR" or length != 13:
                return None
            w, h, depth, ctype, comp, filt, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or ctype not in _COLORS or comp or filt or interlace or not 0 < w * h <= MAX_PIXELS:
                return None
            header = (w, h, _COLORS[ctype])
        elif kind == b"IDAT":
            if idat_done:
                return None
            idat.append(bytes(body))
        elif kind == b"IEND":
            break
        else:
            idat_done = idat_done or bool(idat)
            if kind[0] & 0x20 == 0 and not (kind == b"PLTE" and header[2] == 3):
                return None  # an unknown critical chunk
    if header is None or not idat:
        return None
    w, h, c = header
    stream = b"".join(idat)
    stride = 1 + w * c
    d = zlib.decompressobj()
    rows = d.decompress(stream, h * stride + 1)
    if len(rows) != h * stride or d.unconsumed_tail or not d.eof or max(rows[::stride]) > 4:
        return None
    return PngData(w, h, c, stream)


class PngPassthrough:
    """Writes PNG figures of one ``PdfPages`` document as image XObjects without re-encoding them."""

    def __init__(self, pdf_file):
        self.file = pdf_file
        self._pending: dict[int, tuple[object, PngData]] = {}
        self._write_others = pdf_file.writeImages
        pdf_file.writeImages = self._write_images  # this document only

    @classmethod
    def for_pages(cls, pages) -> "PngPassthrough | None":
        """A passthrough for a :class:`matplotlib.backends.backend_pdf.PdfPages`, or ``None`` when its
        ``PdfFile`` does not have the internals this class relies on."""
        import inspect

        try:
            from matplotlib.backends.backend_pdf import PdfFile

            if getattr(pages, "_file", None) is None and callable(getattr(pages, "infodict", None)):
                pages.infodict()  # PdfPages opens its PdfFile when first used; this opens it now
            f = getattr(pages, "_file", None)
            if not isinstance(f, PdfFile) or not isinstance(getattr(f, "_images", None), dict):
                return None
            if "png" not in inspect.signature(f.beginStream).parameters:
                return None
            if not all(callable(getattr(f, m, None)) for m in ("writeImages", "reserveObject", "endStream",
                                                               "imageObject")):
                return None
        except (ImportError, TypeError, ValueError):
            return None
        return cls(f)

    def draw(self, renderer, gc, x: float, y: float, w: float, h: float, png: PngData) -> None:
        """Place ``png`` with its lower left corner at ``(x, y)`` and size ``w`` x ``h`` (display units)."""
        import numpy as np
        from matplotlib.transforms import Affine2D

        if getattr(renderer, "file", None) is not self.file:
            raise RuntimeError("a PNG figure is drawn into another document than its own")
        stand_in = np.zeros((1, 1, 3), dtype=np.uint8)  # one object per figure: matplotlib keys images by id
        self._pending[id(stand_in)] = (stand_in, png)
        # With a transform, the image is drawn into the unit square it maps to the page.
        renderer.draw_image(gc, x, y, stand_in, transform=Affine2D().scale(w, h))

    def _write_images(self) -> None:
        from matplotlib.backends.backend_pdf import Name

        f = self.file
        everything = f._images
        others = {}
        for key, entry in everything.items():
            hit = self._pending.get(id(entry[0]))
            if hit is None or hit[0] is not entry[0]:
                others[key] = entry
                continue
            png, ob = hit[1], entry[2]
            extra = {"Type": Name("XObject"), "Subtype": Name("Image"), "Width": png.width, "Height": png.height,
                     "ColorSpace": Name("DeviceRGB" if png.colors == 3 else "DeviceGray"), "BitsPerComponent": 8}
            f.beginStream(ob.id, f.reserveObject("length of image stream"), extra,
                          png={"Predictor": 10, "Colors": png.colors, "Columns": png.width})
            f.currentstream.write(png.idat)
            f.endStream()
        f._images = others
        try:
            self._write_others()
        finally:
            f._images = everything


class PngArtist(Artist):
    """A figure PNG on a report page, written by a :class:`PngPassthrough`; position and size in inches
    (``x_in``, ``y_in``: lower left corner from the page's lower left)."""

    def __init__(self, passthrough: PngPassthrough, png: PngData, x_in: float, y_in: float, w_in: float,
                 h_in: float):
        super().__init__()
        self.set_zorder(0)  # where the axes of an imshow would be: under the page's shading, rules and text
        self.passthrough, self.png = passthrough, png
        self.box = (x_in, y_in, w_in, h_in)

    def draw(self, renderer) -> None:
        scale = renderer.points_to_pixels(72.0)  # display units per inch
        x, y, w, h = (v * scale for v in self.box)
        gc = renderer.new_gc()
        try:
            self.passthrough.draw(renderer, gc, x, y, w, h, self.png)
        finally:
            gc.restore()
