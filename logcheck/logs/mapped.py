"""Reading a memory-mapped log without keeping all of it resident: page release and bounded slices.

The kernel maps a page-cache page in with its neighbours (64 KiB at a time), so even a few thousand
offsets spread over a whole mapped file make all of it resident.  Both binary readers
(:mod:`logcheck.logs.dataflash_bin`, :mod:`logcheck.logs.tlog_tables`) therefore gather by
:func:`spans` of the sorted record offsets and hand the pages of each slice back with
:class:`PageRelease` once it is read.
"""

from __future__ import annotations

import mmap

import numpy as np

__all__ = ["PageRelease", "spans"]

#: Bytes of the file one slice of :func:`spans` covers by default.
SPAN = 1 << 23


class PageRelease:
    """Hand the pages of a memory-mapped log back to the system (a no-op for a log held as bytes,
    or where ``mmap`` has no ``madvise``).

    The file stays mapped; a page read again is mapped in again from the page cache.
    """

    def __init__(self, data):
        self._mm = data if isinstance(data, mmap.mmap) and hasattr(data, "madvise") else None
        self._page = mmap.PAGESIZE
        self._advice = getattr(mmap, "MADV_DONTNEED", None)

    def __call__(self, start: int = 0, end: int | None = None) -> None:
        if self._mm is None or self._advice is None:
            return
        size = len(self._mm)
        end = size if end is None else min(end, size)
        start = (max(0, start) // self._page) * self._page
        if end > start:
            try:
                self._mm.madvise(self._advice, start, end - start)
            except (OSError, ValueError):  # pragma: no cover - a closed map: nothing resident
                pass


def spans(offsets: np.ndarray, span: int = SPAN, rows: int | None = None):
    """``(a, b)`` slices of the sorted ``offsets``, in order, each covering less than ``span`` bytes of the
    file and, with ``rows``, holding at most that many entries.

    Nearly sorted offsets (ends of messages) are fine too: the cuts are kept non-decreasing, so every
    offset still falls in exactly one slice.
    """
    m = len(offsets)
    if m == 0:
        return
    lo, hi = int(offsets[0]), int(offsets[-1])
    cuts = [] if hi - lo < span else np.maximum.accumulate(
        np.searchsorted(offsets, np.arange(lo + span, hi + 1, span))).tolist()
    step = m if rows is None else int(rows)
    a = 0
    for b in cuts + [m]:
        for c in range(a, b, step):
            yield c, min(b, c + step)
        a = max(a, b)
