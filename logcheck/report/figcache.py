"""A cache of rendered report figures, keyed by everything that draws them.

A figure of a report is a deterministic function of its :class:`~logcheck.report.deferred.FigSpec`
(function and data), its resolution, logcheck's code, the library versions and matplotlib's
settings, so a report built again from the same results (``logcheck compare`` on logs whose
analyses are all cached) can take its PNGs from the cache instead of drawing them.  The key
is the SHA-256 of the pickled spec and dpi with :func:`logcheck.cache.code_versions` (the
analysis code's fingerprint and the versions), a fingerprint of this package's own sources
(:func:`report_fingerprint`: the analysis fingerprint leaves ``report/`` out, so an edited
figure function would otherwise be served stale under an unchanged version) and a digest of
``matplotlib.rcParams``; a spec that cannot be pickled is drawn and not cached.  Entries live in the result cache (kind ``"figure"``: checksummed, checked on
load, written atomically); ``--no-cache`` turns this off with the rest of the cache.
"""

from __future__ import annotations

import base64
import hashlib
import pickle
from typing import Any

__all__ = ["FigureCache", "report_fingerprint"]


def report_fingerprint() -> str:
    """SHA-256 over the sources of :mod:`logcheck.report`, which draw the figures."""
    from pathlib import Path

    from ..cache import code_fingerprint

    return code_fingerprint(Path(__file__).resolve().parent)


class FigureCache:
    """Rendered figures (``png``, ``width_in``, ``height_in``) in a :class:`~logcheck.cache.ResultCache`."""

    def __init__(self, cache: Any):
        self.cache = cache
        self._salt: str | None = None

    @property
    def enabled(self) -> bool:
        return bool(self.cache is not None and getattr(self.cache, "enabled", False))

    def _context(self) -> str:
        if self._salt is None:
            import matplotlib

            from ..cache import code_versions

            rc = hashlib.sha256(repr(sorted((k, repr(v)) for k, v in matplotlib.rcParams.items())).encode()).hexdigest()
            self._salt = repr((sorted(code_versions().items()), report_fingerprint(), rc))
        return self._salt

    def key(self, spec, dpi: int) -> str | None:
        """The entry key of ``spec`` drawn at ``dpi``; None when the spec cannot be pickled."""
        if not self.enabled:
            return None
        func = spec.func
        try:
            blob = pickle.dumps((spec.name, getattr(func, "__module__", None), getattr(func, "__qualname__", None),
                                 spec.args, spec.kwargs, int(dpi)), protocol=4)
        except Exception:  # noqa: BLE001 - anything unpicklable is simply not cached
            return None
        h = hashlib.sha256(self._context().encode())
        h.update(blob)
        return h.hexdigest()

    def get(self, key: str | None):
        """``(png, width_in, height_in)`` or None."""
        if key is None or not self.enabled:
            return None
        hit = self.cache.get(key, kind="figure")
        if hit is None:
            return None
        return base64.b64decode(hit["png_b64"]), float(hit["width_in"]), float(hit["height_in"])

    def put(self, key: str | None, png: bytes, width_in: float, height_in: float) -> None:
        """Store a drawn figure (nothing when ``key`` is None or the cache is off)."""
        if key is None or not self.enabled:
            return
        self.cache.put(key, {"png_b64": base64.b64encode(png).decode("ascii"), "width_in": float(width_in),
                             "height_in": float(height_in)}, meta={"what": "report figure"}, kind="figure")
