"""The tables of a tlog's vehicle messages, each column decoded from the log when it is first asked for.

:func:`logcheck.logs.tlog.read_tlog_file` frames every record and builds the
time base, but keeps of each vehicle message only where its record starts in
the file.  A field's column is decoded the first time it is read, from the
log (memory-mapped, or the bytes handed to :func:`~logcheck.logs.tlog.read_tlog`):
the field's bytes of every message are gathered, zero past the payload's
length as sent (MAVLink 2 truncation, pymavlink's rule), and viewed as the
field's wire type, exactly as :func:`logcheck.logs.mavlink_decode.decode_rows`
does from a whole payload.  Decoded columns are kept, so a column is decoded
once.  A ``Flight`` reads a few dozen of the hundreds of columns a tlog has.

``time_s`` is recomputed with the reader's arithmetic (``time_boot_ms / 1000``,
plus each reboot segment's shift, then made non-decreasing), so its values are
the same bits: from the type's own ``time_boot_ms`` column where it has one,
else from the ``time_boot_ms`` of the messages whose times its messages took
(kept as uint32 by the reader).  ``wall_unix_s`` is
recomputed from the records' 8-byte timestamps (``us / 1e6``), with the few
records whose timestamp was dropped (implausible or an isolated jump) given
the time the reader filled in.

A gather of the offsets of one type goes :data:`SPAN` bytes of the file at a
time and hands the pages it touched back to the system after each step
(``madvise(MADV_DONTNEED)``): the kernel maps 64 KiB around every page touched,
so one pass over a type spread over the whole file would otherwise leave the
whole file resident.
"""

from __future__ import annotations


import numpy as np

from .lazy import LazyMapping
from .mapped import PageRelease as Release
from .mapped import spans

#: Bytes of the file a gather covers before the pages it touched are handed back.
SPAN = 1 << 23
#: Most records a gather takes in one step (bounds its temporaries whatever the records' size on the wire).
ROWS = 1 << 15
#: Files smaller than this are read without trimming the heap.
TRIM_BYTES = 8 * 1024**2
#: A join of window pieces trims the heap each time it has copied this many bytes of them.
JOIN_TRIM_BYTES = 4 * 1024**2
#: Column gathers trim the heap once their temporaries add up to this many bytes.
GATHER_TRIM_BYTES = 1024**2


def _libc():
    """glibc's ``malloc_trim``, or False where there is none."""
    global _LIBC
    if _LIBC is None:
        try:
            import ctypes

            _LIBC = ctypes.CDLL("libc.so.6").malloc_trim
        except (OSError, AttributeError):  # pragma: no cover - not glibc
            _LIBC = False
    return _LIBC


_LIBC = None


def trim_heap(n: int) -> None:
    """Give freed heap memory back to the system (glibc ``malloc_trim``; nothing elsewhere) for large files.

    ``n`` is the file's size.  The streamed read leaves many small per-window
    arrays, and a gather its temporaries; once freed, their pages would stay
    resident (glibc keeps freed memory below its trim threshold, which rises
    with the largest block freed), inflating the peak resident size.
    """
    if n >= TRIM_BYTES:
        trim = _libc()
        if trim:
            trim(0)


def join(parts: list, dtype=None, trim_every: int | None = None) -> np.ndarray:
    """The pieces in ``parts`` joined into one array; ``parts`` is emptied as they are copied.

    Unlike ``np.concatenate`` the pieces are released one by one, so the
    pieces and the joined array are never all held at once.  With
    ``trim_every`` the freed heap is handed back to the system (see
    :func:`trim_heap`) each time that many bytes of pieces have been copied:
    freed pieces would otherwise stay resident until the join ends.
    """
    if dtype is None:
        dtype = parts[0].dtype
    if len(parts) == 1 and parts[0].dtype == dtype and parts[0].base is None:
        return parts.pop()  # one piece that owns its memory: nothing to copy
    shape = parts[0].shape[1:] if parts else ()
    total = sum(len(p) for p in parts)
    out = np.empty((total,) + shape, dtype=dtype)
    parts.reverse()
    a = done = 0
    while parts:
        piece = parts.pop()
        out[a : a + len(piece)] = piece
        a += len(piece)
        done += piece.nbytes
        del piece
        if trim_every is not None and done >= trim_every:
            trim_heap(TRIM_BYTES)
            done = 0
    return out


def gather_field(u8: np.ndarray, offsets: np.ndarray, md, name: str, release=None) -> np.ndarray:
    """The column ``name`` of the messages ``md`` whose records start at ``offsets`` (sorted, file order).

    Each record's packet header gives its payload's start (MAVLink 1 or 2)
    and length; the field's bytes past that length read as zero.
    """
    from .mavlink_decode import empty_field, field_bytes, field_values

    col, raw = empty_field(md, name, len(offsets))
    off = md.dtype.fields[name][1]
    for a, b in spans(offsets, SPAN, ROWS):
        r = offsets[a:b].astype(np.int64)
        hdr = _rows(u8, r + 8, 2)
        start = r + np.where(hdr[:, 0] == 0xFD, 18, 14)
        raw[a:b] = field_bytes(u8, start, hdr[:, 1], off, raw.shape[1])
        if release is not None:
            release(int(r[0]), int(r[-1]) + 8 + 18 + 255)
    return field_values(col, md, name)


def gather_timestamps(u8: np.ndarray, offsets: np.ndarray, release=None) -> np.ndarray:
    """The 8-byte big-endian timestamps (us) of the records at ``offsets``, as uint64."""
    m = len(offsets)
    out = np.empty(m, dtype=np.uint64)
    for a, b in spans(offsets, SPAN, ROWS):
        r = offsets[a:b].astype(np.int64)
        out[a:b] = _rows(u8, r, 8).view(">u8").reshape(-1)
        if release is not None:
            release(int(r[0]), int(r[-1]) + 8)
    return out


def _rows(u8, start, width):
    from .mavlink_frame import rows_at

    return rows_at(u8, start, width)


class _Type:
    """What :class:`TlogTables` keeps of one message type until its columns are asked for."""

    __slots__ = ("md", "offsets", "time", "ms", "shifts", "wall_rows", "wall_values")

    def __init__(self, md, offsets, time, ms, shifts, wall_rows, wall_values):
        self.md = md
        self.offsets = offsets  # record starts in the file, file order
        self.time = time  # time_s as an array, or None: recomputed from `ms` and `shifts`
        self.ms = ms  # the time_boot_ms each row's time comes from; None: the type's own time_boot_ms
        self.shifts = shifts  # (first row, shift in s) of each reboot segment the type's rows fall in
        self.wall_rows = wall_rows  # rows whose tlog timestamp was dropped, and the receive time given them
        self.wall_values = wall_values


class TlogTable(LazyMapping):
    """One message type's table: the fields in pymavlink's order, then ``time_s`` and ``wall_unix_s``."""

    def __init__(self, owner: TlogTables, name: str):
        self._owner, self._name = owner, name
        md = owner.type_of(name).md
        cols = [f for f, _k, _n in md.fields] + ["time_s", "wall_unix_s"]
        super().__init__(cols, set(cols))

    def _load(self, col: str) -> np.ndarray:
        got = self._owner.column(self._name, col, self)
        self._owner.trim(len(got))
        return got


class TlogTables(LazyMapping):
    """``RawLog.tables`` of a tlog: the vehicle's message types in id order, columns decoded on first use.

    Parameters
    ----------
    u8 : numpy.ndarray of uint8
        The whole log (a view of its memory map, or of its bytes); kept.
    mm : mmap.mmap or None
        The map behind ``u8``, whose pages are handed back after each gather.
    """

    def __init__(self, u8: np.ndarray, mm=None):
        self._u8 = u8
        self._release = Release(mm)
        self._types: dict[str, _Type] = {}
        super().__init__(self._types)
        self._since_trim = 0

    def add(self, name: str, md, offsets: np.ndarray, time=None, ms=None, shifts=(), wall_rows=None,
            wall_values=None) -> None:
        """Register a type: its records' ``offsets`` and how its ``time_s`` is made (see :class:`_Type`)."""
        self._types[name] = _Type(md, offsets, time, ms, list(shifts), wall_rows, wall_values)

    def trim(self, rows: int) -> None:
        """Count a gather of ``rows`` records; once their temporaries (about 50 bytes a record) add up to
        :data:`GATHER_TRIM_BYTES`, hand the freed heap back to the system, for a large log (:func:`trim_heap`)."""
        self._since_trim += 50 * rows
        if self._since_trim >= GATHER_TRIM_BYTES:
            trim_heap(len(self._u8))
            self._since_trim = 0

    def type_of(self, name: str) -> _Type:
        return self._types[name]

    def column(self, name: str, col: str, table: TlogTable) -> np.ndarray:
        """Column ``col`` of type ``name``, decoded now (``table``: the type's table, for ``time_boot_ms``)."""
        ty = self._types[name]
        if col == "time_s":
            if ty.time is not None:
                return ty.time
            tt = (table["time_boot_ms"] if ty.ms is None else ty.ms).astype(np.float64)
            np.divide(tt, 1000.0, out=tt)
            ends = [r for r, _s in ty.shifts[1:]] + [len(tt)]
            for (row, shift), end in zip(ty.shifts, ends):
                tt[row:end] += shift
            if len(tt) and np.isfinite(tt).all():
                np.maximum.accumulate(tt, out=tt)
            return tt
        if col == "wall_unix_s":
            wall = gather_timestamps(self._u8, ty.offsets, self._release).astype(np.float64) / 1e6
            if ty.wall_rows is not None:
                wall[ty.wall_rows] = ty.wall_values
            return wall
        return gather_field(self._u8, ty.offsets, ty.md, col, self._release)

    def _load(self, name: str) -> TlogTable:
        return TlogTable(self, name)
