"""Leaner TrueType subsets in the PDF: the OpenType layout tables are left out.

matplotlib embeds each font of a PDF as a subset made by fontTools'
subsetter, which keeps the layout tables (``GSUB``, ``GPOS``, ``GDEF``) and so
has to parse them: for DejaVu Sans that was 0.3 s of a 0.35 s subset, about
1 s of a one-analysis report's 3 s (four fonts).  A PDF never reads those
tables: its text is placed glyph by glyph (glyph ids, widths and positions
are in the page content and the font dictionary), and text extraction uses
the ``ToUnicode`` map.  Inside :func:`lean_font_subsets` the subsetter is
told to drop them before they are parsed; 0.035 s a font, and smaller files.

The hook wraps :func:`fontTools.subset.load_font` (public fontTools API, which
matplotlib calls with the options it then subsets with) once per process; it
changes nothing outside the context, in another thread's PDF, or when
fontTools lacks the function (then the subsets are made as before).
"""

from __future__ import annotations

import contextlib
import contextvars
import threading

__all__ = ["LAYOUT_TABLES", "lean_font_subsets"]

#: OpenType tables that a PDF's embedded TrueType font does not need.
LAYOUT_TABLES = ("GSUB", "GPOS", "GDEF")

_active: contextvars.ContextVar[bool] = contextvars.ContextVar("logcheck_lean_font_subsets", default=False)
_installed = False
_lock = threading.Lock()


def _install() -> None:
    global _installed
    with _lock:
        if _installed:
            return
        try:
            from fontTools import subset
        except ImportError:
            return
        original = getattr(subset, "load_font", None)
        if not callable(original):
            return

        def load_font(fontfile, options, *args, **kwargs):
            if _active.get():
                drop = getattr(options, "drop_tables", None)
                if isinstance(drop, list):
                    drop.extend(t for t in LAYOUT_TABLES if t not in drop)
            return original(fontfile, options, *args, **kwargs)

        load_font.__wrapped__ = original
        subset.load_font = load_font
        _installed = True


@contextlib.contextmanager
def lean_font_subsets():
    """Within this context (this thread), fonts embedded by matplotlib's PDF backend leave out the layout tables."""
    _install()
    token = _active.set(True)
    try:
        yield
    finally:
        _active.reset(token)
