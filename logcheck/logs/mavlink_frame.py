"""Vectorised framing of a MAVLink telemetry log (``.tlog``) and the MAVLink CRC.

A tlog is a sequence of records: an 8-byte big-endian timestamp (microseconds
since the Unix epoch, when the ground station received the packet) followed by
one MAVLink packet::

    v1:  FE len seq sys comp msgid payload[len] crc[2]
    v2:  FD len incompat compat seq sys comp msgid[3] payload[len] crc[2] (signature[13] if incompat & 1)

:func:`frame_tlog` finds every record with numpy, without a Python loop per
record: candidate records are the bytes 8 before a packet marker whose
timestamp is plausible (years 1990-2100); each candidate's length says where
its successor must start; the CRC (X.25 with the message's CRC_EXTRA) of every
candidate is checked at once by :func:`crc_x25`.  The accepted records are the
chain that starts at offset 0 (or at the first resynchronisation point) and
follows the lengths.  Where the chain breaks, reading resumes at the first
later candidate that has a valid CRC, a plausible timestamp and a successor
(or the end of the file) where its length says - the same rule the DataFlash
reader uses.  Three refinements make damaged files lose only what is damaged:

* a packet whose CRC fails is counted as bad; if nothing starts where its
  length points (the length byte itself may be the damaged byte), reading
  resumes at the first good candidate after its *first* byte, so the intact
  packet that follows is found even when the bad length pointed past it;
* a record exactly where the previous one ended, whose packet has a valid
  CRC but whose timestamp is implausible (a flipped byte in the timestamp),
  is kept with its timestamp marked bad (``ts_ok`` False);
* a record cut by the end of the file is reported as an incomplete tail.

The Python loop runs once per chain *break* (damage, or a false candidate
inside a payload), never per record, so a file of garbage or of zeros is
framed at numpy speed.
"""

from __future__ import annotations

from bisect import bisect_left
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

#: Plausible tlog timestamps: 1990-01-01 .. 2100-01-01 in microseconds since the epoch.
MIN_TS = 631152000 * 10**6
MAX_TS = 4102444800 * 10**6


def _crc_tables() -> tuple[np.ndarray, np.ndarray]:
    """Tables of the MAVLink X.25 (CRC-16/MCRF4XX) update: one byte (256 entries) and two bytes (65536)."""
    x = np.arange(256, dtype=np.uint16)
    tmp = (x ^ (x << 4)) & 0xFF
    t8 = ((tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)).astype(np.uint16)
    # two updates in one: with y = crc ^ (b0 | b1 << 8) the register after b0, b1 depends on y alone
    y = np.arange(65536, dtype=np.uint32)
    x0 = y & 0xFF
    x1 = ((y >> 8) ^ t8[x0]) & 0xFF
    t16 = ((t8[x0] >> 8) ^ t8[x1]).astype(np.uint16)
    return t8, t16


_T8, _T16 = _crc_tables()

#: Longest CRC input: MAVLink 2 header without the marker (9), 255 payload bytes and CRC_EXTRA.
_MAX_COVERED = 9 + 255 + 1


@lru_cache(maxsize=1)
def _crc_linear_tables() -> tuple[np.ndarray, np.ndarray]:
    """Tables of the X.25 CRC as a linear map (see :func:`_crc_linear`).

    The update ``crc <- (crc >> 8) ^ T8[(crc ^ byte) & 0xFF]`` is linear over
    GF(2) in the register and the byte together, so the CRC of ``b_0 .. b_{n-1}``
    from 0xFFFF is ``A[n] ^ B[n-1-0][b_0] ^ ... ^ B[0][b_{n-1}]``: ``A[n]`` is
    0xFFFF run through ``n`` zero bytes, ``B[p][v]`` a byte ``v`` from a zero
    register followed by ``p`` zero bytes.  Returns ``A`` (``_MAX_COVERED + 1``
    entries) and ``B`` flattened with its rows reversed (row ``_MAX_COVERED - 1 - p``
    is ``B[p]``, so a packet's bytes read consecutive rows).
    """
    b = np.empty((_MAX_COVERED, 256), dtype=np.uint16)
    b[0] = _T8
    for p in range(1, _MAX_COVERED):
        c = b[p - 1]
        b[p] = (c >> 8) ^ _T8[c & 0xFF]
    a = [0xFFFF]
    for _ in range(_MAX_COVERED):
        a.append((a[-1] >> 8) ^ int(_T8[a[-1] & 0xFF]))
    return np.array(a, dtype=np.uint16), b[::-1].reshape(-1).copy()


def _crc_linear(u8: np.ndarray, start: np.ndarray, length: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """CRC of few packets in a fixed number of numpy passes (the same values as :func:`_crc_sorted`).

    Every covered byte, and each packet's CRC_EXTRA, is looked up in the table
    of its distance from the packet's end (:func:`_crc_linear_tables`) and the
    lookups are XOR-reduced per packet.  About a dozen numpy calls whatever
    the packets' lengths, against some six per pair of byte positions of the
    longest packet in :func:`_crc_sorted`, but about 3 ns per byte against 1-2:
    on the 1,286 candidates of the 48 KB ac34dev tlog (46 KB covered, longest
    120 bytes) 0.17 ms against 0.40 ms; past some 100 KB of covered bytes the
    passes of :func:`_crc_sorted` win.
    """
    a_tab, b_tab = _crc_linear_tables()
    tot = np.asarray(length, dtype=np.int64) + 1  # covered bytes plus CRC_EXTRA
    ends = np.cumsum(tot)
    first = ends - tot
    at = np.arange(int(ends[-1]), dtype=np.int64)  # place of every byte in the concatenation of the packets
    src = np.repeat(np.asarray(start, dtype=np.int64) - first, tot)
    src += at
    byte = np.take(u8, src)
    byte[ends - 1] = extra
    # table row of each byte: _MAX_COVERED - 1 - (distance from its packet's last byte)
    idx = np.repeat((_MAX_COVERED - ends) << 8, tot)
    at <<= 8
    idx += at
    idx += byte
    # (np.take: a quarter quicker than indexing with `idx` here)
    return a_tab[tot] ^ np.bitwise_xor.reduceat(np.take(b_tab, idx), first)


def _at_every_byte(u8: np.ndarray, dtype) -> np.ndarray | None:
    """``u8`` seen as overlapping values of ``dtype``, one starting at every byte (None when ``u8`` is not
    contiguous or shorter than one value).  A gather from it copies whole values: the rows of
    :func:`rows_at`, the timestamps and the CRC bytes in one indexing each."""
    dt = np.dtype(dtype)
    n = len(u8) - dt.itemsize + 1
    if n < 1 or not u8.flags.c_contiguous:
        return None
    return np.ndarray((n,), dtype=dt, buffer=u8, strides=(1,))


def rows_at(u8: np.ndarray, start: np.ndarray, width: int) -> np.ndarray:
    """``(m, width)`` uint8 copy of the bytes from each ``start``; bytes past the end of ``u8`` are zero."""
    m, n = len(start), len(u8)
    if width == 0 or m == 0:
        return np.zeros((m, width), dtype=np.uint8)
    start = np.asarray(start, dtype=np.int64)
    lim = n - width  # last start whose row is inside the buffer
    if lim >= 0:
        # opaque records of `width` bytes, one starting at every byte: a gather copies `width` bytes per row
        # (some 3x quicker than indexing the rows of a (lim + 1, width) strided view, which numpy copies byte
        # by byte: 1,286 rows of 10-120 bytes 7-9 us against 25 us)
        win = _at_every_byte(u8, f"V{width}")
        if win is None:
            win = np.lib.stride_tricks.as_strided(u8, (lim + 1, width), (1, 1), writeable=False)
        inside = int(start.max()) <= lim  # every row inside the buffer: one gather is the answer
        rows = win[start if inside else np.minimum(start, lim)].view(np.uint8).reshape(m, width)
        if inside:
            return rows
    else:
        rows = np.zeros((m, width), dtype=np.uint8)
    for i in np.flatnonzero(start > lim).tolist():  # only rows that start within `width` bytes of the end
        s = int(start[i])
        chunk = u8[s : min(n, s + width)]
        rows[i] = 0
        rows[i, : len(chunk)] = chunk
    return rows


#: Covered bytes up to which :func:`crc_x25` uses :func:`_crc_linear` (faster below some 100 KB, measured).
_LINEAR_BYTES = 1 << 16


def crc_x25(u8: np.ndarray, start: np.ndarray, length: np.ndarray, extra: np.ndarray,
            chunk: int = 1 << 16) -> np.ndarray:
    """MAVLink CRC of many packets at once.

    Parameters
    ----------
    u8 : ndarray of uint8
        The whole buffer.
    start, length : ndarray of int
        First covered byte (the packet's length byte) and number of covered
        bytes (header without the marker, plus the payload) of every packet.
    extra : ndarray of uint8
        The CRC_EXTRA byte of every packet's message id, appended to its bytes.
    chunk : int
        Packets per pass (bounds the byte matrix to ``chunk * 266`` bytes).

    Returns
    -------
    ndarray of uint16
        The CRC of every packet, to compare with its two little-endian CRC bytes.

    Notes
    -----
    The byte update is the one of the MAVLink C library's ``crc_accumulate``
    (CRC-16/MCRF4XX, initial value 0xFFFF), table driven two bytes at a time.
    Packets are sorted by length, so step ``k`` updates a prefix of them: one
    numpy pass per pair of byte positions, not per packet.  Few packets
    (up to ``_LINEAR_BYTES`` covered bytes) go to :func:`_crc_linear` instead,
    whose number of numpy calls does not grow with the packets' length.  Checked
    bit-for-bit against pymavlink's ``x25crc`` (tests/test_logs_tlog_decode.py)
    and, through the packets it accepts, on every packet of the real tlogs.
    """
    m = len(start)
    out = np.full(m, 0xFFFF, dtype=np.uint16)
    if m == 0:
        return out
    ln_all = np.asarray(length, dtype=np.int64)
    if int(ln_all.sum()) + m <= _LINEAR_BYTES and int(ln_all.max()) < _MAX_COVERED:
        return _crc_linear(u8, start, ln_all, extra)
    order = np.argsort((1023 - np.minimum(ln_all, 1023)).astype(np.uint16), kind="stable")  # longest first
    ln_all = ln_all[order]
    st_all = np.asarray(start, dtype=np.int64)[order]
    ex_all = np.asarray(extra, dtype=np.uint8)[order]
    res = np.empty(m, dtype=np.uint16)
    # passes of at most `chunk` packets whose lengths are within a factor 2 (the byte matrix is the longest's width)
    # (few packets: one pass, fewer numpy calls matter more than the matrix's width)
    small = m * (int(ln_all[0]) + 2) <= 1 << 20
    halves = None if small else np.searchsorted(-ln_all, -(ln_all // 2), side="right")
    c0 = 0
    while c0 < m:
        c1 = m if small else int(min(m, c0 + chunk, max(int(halves[c0]), c0 + 1)))
        res[c0:c1] = _crc_sorted(u8, st_all[c0:c1], ln_all[c0:c1], ex_all[c0:c1])
        c0 = c1
    out[order] = res
    return out


def _crc_sorted(u8, st, ln, ex) -> np.ndarray:
    """CRC of packets sorted by decreasing length (see :func:`crc_x25`)."""
    k = len(st)
    tot = ln + 1  # covered bytes plus CRC_EXTRA
    width = int(tot[0]) + (int(tot[0]) & 1)
    mat = rows_at(u8, st, width)
    mat[np.arange(k), ln] = ex
    pairs = mat.view("<u2")
    neg = -tot
    steps = np.arange(width // 2)
    n_pair = np.searchsorted(neg, -(2 * steps + 2), side="right")  # tot >= 2s + 2: a whole pair at step s
    n_odd = np.searchsorted(neg, -(2 * steps + 1), side="right")  # tot == 2s + 1: one last byte at step s
    crc = np.full(k, 0xFFFF, dtype=np.uint16)
    for s_, a, b in zip(steps.tolist(), n_pair.tolist(), n_odd.tolist()):
        if a:
            c = crc[:a]
            np.bitwise_xor(c, pairs[:a, s_], out=c)
            crc[:a] = _T16[c]
        if b > a:
            c = crc[a:b]
            x = (c ^ mat[a:b, 2 * s_]) & 0xFF
            np.right_shift(c, 8, out=c)
            np.bitwise_xor(c, _T8[x], out=c)
        if b == 0:
            break
    return crc


@dataclass
class Frames:
    """The records of a tlog found by :func:`frame_tlog`, in file order.

    Attributes
    ----------
    pos : ndarray of int64
        Offset of each accepted record (its timestamp).
    v2 : ndarray of bool
        MAVLink 2 packet.
    plen, sysid, compid : ndarray of uint8
        Payload length (as sent: MAVLink 2 truncates trailing zero bytes), source system and component.
    msgid : ndarray of int32
    ts_us : ndarray of uint64
        The record's timestamp (meaningful where ``ts_ok``).
    ts_ok : ndarray of bool
        False where the timestamp is outside 1990-2100 but the packet's CRC is valid.
    ok : ndarray of bool
        The packet's CRC (with CRC_EXTRA) is valid, its id is in the dialect and its
        MAVLink 2 incompatibility flags are known.
    unknown : ndarray of bool
        A well-formed packet of an id the dialect does not define (pymavlink's
        ``UNKNOWN_<id>``: it checks no CRC for those).
    bytes_skipped, skip_places, tail_bytes : int
        Bytes outside every accepted record (in how many stretches), and the
        length of a record cut by the end of the file (0 if none).
    """

    pos: np.ndarray
    v2: np.ndarray
    plen: np.ndarray
    sysid: np.ndarray
    compid: np.ndarray
    msgid: np.ndarray
    ts_us: np.ndarray
    ts_ok: np.ndarray
    ok: np.ndarray
    unknown: np.ndarray
    bytes_skipped: int = 0
    skip_places: int = 0
    tail_bytes: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def payload_start(self) -> np.ndarray:
        return self.pos + np.where(self.v2, 18, 14)


def _timestamps(u8: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The big-endian 8-byte values at offsets ``r`` (each at most ``len(u8) - 8``).

    One gather from a view of the buffer as big-endian integers starting at
    every byte (0.008 ms for the 1,454 markers of the ac34dev tlog, against
    0.028 ms through :func:`rows_at` and a byte-swapping view).
    """
    win = _at_every_byte(u8, ">u8")
    return rows_at(u8, r, 8).view(">u8").reshape(-1) if win is None else win[r]


def _crc_bytes(u8: np.ndarray, cpos: np.ndarray) -> np.ndarray:
    """The little-endian uint16 at offsets ``cpos`` (each at most ``len(u8) - 2``): the packets' CRC bytes."""
    win = _at_every_byte(u8, "<u2")
    if win is None:
        return u8[cpos].astype(np.uint16) | (u8[cpos + 1].astype(np.uint16) << 8)
    return win[cpos].astype(np.uint16, copy=False)


def _marker_positions(u8: np.ndarray, lo: int = 0, hi: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Record starts r in [lo, hi) (marker at r + 8) with a plausible timestamp, and those timestamps."""
    n = len(u8)
    hi = n if hi is None else min(hi, n)
    a, b = lo + 8, min(hi + 8, n - 1)  # a marker needs its length byte after it
    if b <= a:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.uint64)
    blk = u8[a:b]
    m = np.flatnonzero(blk >= 0xFD)  # one comparison, then the few 0xFF bytes dropped
    m = m[blk[m] != 0xFF]
    if not len(m):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.uint64)
    r = m.astype(np.int64, copy=False) + lo
    ts = _timestamps(u8, r).astype(np.uint64)  # native order once, not in each comparison
    keep = (ts >= MIN_TS) & (ts <= MAX_TS)
    return r[keep], ts[keep]


#: A header row of :func:`_headers` (11 bytes from the marker) seen as the uint32 at its byte 7.
_ID24_ROW = np.dtype({"names": ["id"], "formats": ["<u4"], "offsets": [7], "itemsize": 11})


def _headers(u8: np.ndarray, r: np.ndarray) -> dict[str, np.ndarray]:
    """Header fields of the candidates at ``r`` (marker at r + 8), from one gather of 11 bytes each.

    Bytes past the end of the buffer read as zero; ``rlen`` is the record's
    total length (timestamp + packet) as its header declares it.
    """
    h = rows_at(u8, r + 8, 11)
    v2 = h[:, 0] == 0xFD
    plen = h[:, 1]
    inc = h[:, 2]
    if not v2.any():  # only MAVLink 1 candidates (an older log): the same arrays in a third of the numpy calls
        return {"v2": v2, "plen": plen, "sysid": h[:, 3], "compid": h[:, 4], "msgid": h[:, 5].astype(np.int32),
                "incompat": np.zeros(len(r), dtype=np.uint8), "rlen": plen.astype(np.int64) + 16}
    sysid = np.where(v2, h[:, 5], h[:, 3])
    compid = np.where(v2, h[:, 6], h[:, 4])
    # the MAVLink 2 id: bytes 7-9 of each row read as one little-endian integer with the byte after them
    id24 = np.frombuffer(h, dtype=_ID24_ROW)["id"] & 0xFFFFFF
    msgid = np.where(v2, id24.astype(np.int32), h[:, 5])
    p = plen.astype(np.int64)
    rlen = np.where(v2, p + 20 + 13 * (inc & 1), p + 16)
    return {"v2": v2, "plen": plen, "sysid": sysid, "compid": compid, "msgid": msgid,
            "incompat": np.where(v2, inc, 0).astype(np.uint8), "rlen": rlen}


#: Longest record: timestamp + MAVLink 2 header, 255 payload bytes, CRC and signature.
_MAX_RECORD = 8 + 10 + 255 + 2 + 13


def _window(u8: np.ndarray, lo: int, hi: int, crc_extra_of):
    """Candidates with start in [lo, hi) and everything the walk needs about them."""
    n = len(u8)
    r, ts = _marker_positions(u8, lo, hi)
    ts_ok = np.ones(len(r), dtype=bool)
    hd = _headers(u8, r)
    # rescue records whose timestamp is damaged: a packet marker exactly where a record ends
    for _ in range(4):
        if not len(r):
            break
        end = r + hd["rlen"]
        cand = end[np.append(end[:-1] != r[1:], True)]  # ends that are not simply the next candidate
        cand = cand[(cand + 9 < n) & (cand < hi)]
        if not len(cand):  # a clean stretch: every record ends where the next begins, the last at the end
            break
        # a packet marker where the record would start (most ends of false candidates fail this first)
        mk = u8[cand + 8]
        cand = cand[(mk == 0xFE) | (mk == 0xFD)]
        if not len(cand):
            break
        at = np.minimum(np.searchsorted(r, cand), len(r) - 1)
        cand = np.sort(cand[r[at] != cand])  # (the few ends of a clean file: np.unique costs more than this)
        if len(cand) > 1:
            cand = cand[np.append(True, cand[1:] != cand[:-1])]
        if not len(cand):
            break
        hc = _headers(u8, cand)
        keep = _crc_ok(u8, cand, hc, crc_extra_of)[0]
        if not keep.any():
            break
        cand = cand[keep]
        r = np.concatenate([r, cand])
        ts = np.concatenate([ts, _timestamps(u8, cand).astype(np.uint64)])
        ts_ok = np.concatenate([ts_ok, np.zeros(len(cand), bool)])
        o = np.argsort(r, kind="stable")
        r, ts, ts_ok = r[o], ts[o], ts_ok[o]
        hd = {k: np.concatenate([v, hc[k][keep]])[o] for k, v in hd.items()}
    N = len(r)
    end = r + hd["rlen"]
    crc_ok, unknown = _crc_ok(u8, r, hd, crc_extra_of)
    # successor of every candidate: in a clean stretch simply the next candidate
    j = np.arange(1, N + 1, dtype=np.int64)
    if N:
        rest = np.append(np.flatnonzero(r[1:] != end[:-1]), N - 1)
        j[rest] = np.searchsorted(r, end[rest])
    is_node = (j < N) & (r[np.minimum(j, max(N - 1, 0))] == end)
    # status: 0 successor is a candidate, 1 ends at EOF, 3 dead end, 4 cut by EOF
    status = np.full(N, 3, dtype=np.int8)
    status[is_node] = 0
    status[end == n] = 1
    status[end > n] = 4
    cols = {"r": r, "end": end, "ts": ts, "ts_ok": ts_ok, "crc_ok": crc_ok, "unknown": unknown,
            **{k: hd[k] for k in ("v2", "plen", "sysid", "compid", "msgid")}}
    return cols, j, status, is_node


class FrameStats:
    """Byte accounting of :func:`iter_frames`, complete once the iteration has ended."""

    def __init__(self, n: int):
        self.n = n
        self.covered = 0
        self.gaps = 0
        self.tail = 0
        self.safe_below = 0  # bytes before this offset are not read again by the framing
        self._last: tuple[int, int] | None = None  # (start, end) of the last record seen, not yet counted

    def add(self, pos: np.ndarray, end: np.ndarray) -> None:
        if not len(pos):
            return
        pend = np.minimum(end, self.n)
        if self._last is not None:
            s0, e0 = self._last
            self.covered += min(e0, int(pos[0])) - s0
            self.gaps += int(pos[0] > e0)
        elif pos[0] > 0:
            self.gaps += 1
        if len(pos) > 1:  # a bad packet whose length pointed past the next accepted record covers up to it
            inner = np.minimum(pend[:-1], pos[1:])
            self.covered += int((inner - pos[:-1]).sum())
            self.gaps += int((pos[1:] > inner).sum())
        self._last = (int(pos[-1]), int(pend[-1]))

    def finish(self, tail: int) -> None:
        self.tail = tail
        if self._last is not None:
            s0, e0 = self._last
            self.covered += e0 - s0
            if self.n - e0 - tail > 0:
                self.gaps += 1
        elif self.n - tail > 0:
            self.gaps = 1
        self._last = None

    @property
    def skipped(self) -> int:
        return self.n - self.covered - self.tail


def iter_frames(u8: np.ndarray, crc_extra_of, stats: FrameStats | None = None, window: int = 1 << 20):
    """Frame a tlog buffer window by window (see the module docstring).

    Yields, per window of ``window`` bytes of record starts, a dict of the
    accepted records' arrays: ``r`` (offset), ``end``, ``ts`` (uint64),
    ``ts_ok``, ``crc_ok``, ``unknown``, ``v2``, ``plen``, ``sysid``,
    ``compid``, ``msgid``.  ``stats`` (a :class:`FrameStats`) is complete
    when the iteration ends.  The temporaries are bounded by a fixed multiple
    of the window, whatever the content (a file dense with plausible-looking
    records costs no more than one window at a time), and a caller may drop
    the bytes of a window once it has used what was yielded.
    """
    n = len(u8)
    stats = stats if stats is not None else FrameStats(n)
    tail = 0
    mode, p = "start", 0  # "sync": a record starts exactly at p; "resync": look for one from p
    lo = 0
    while lo < n and mode != "done":
        hi = lo + window
        # candidates up to two records past the window, so that the status of those before hi is exact
        cols, j, status, is_node = _window(u8, lo, hi + 2 * _MAX_RECORD, crc_extra_of)
        r, end, ts_ok, crc_ok, unknown = cols["r"], cols["end"], cols["ts_ok"], cols["crc_ok"], cols["unknown"]
        N = len(r)
        nb = int(np.searchsorted(r, hi))  # candidates accepted in this pass start before hi
        trusted = nb if hi + _MAX_RECORD >= n else int(np.searchsorted(r, hi + _MAX_RECORD))
        good = np.flatnonzero(crc_ok[:trusted] & ts_ok[:trusted] & ((status[:trusted] == 0) | (status[:trusted] == 1)))
        brk = ~(is_node & (j == np.arange(1, N + 1)))
        if nb:
            brk[nb - 1] = True  # stop at the window's edge
        brk_idx = np.flatnonzero(brk).tolist()  # (searched from Python in the walk: a list and bisect)

        def resync(q: int) -> int:
            g = int(np.searchsorted(good, int(np.searchsorted(r, q))))
            return int(good[g]) if g < len(good) else N

        if mode == "start":
            k = 0 if (N and r[0] == 0) else resync(0)
        elif mode == "sync":
            k = int(np.searchsorted(r, p))
            if k >= N or r[k] != p:
                k = resync(p)
        else:
            k = resync(p)
        ranges: list[tuple[int, int]] = []
        mode, p = "resync", hi
        while k < nb:
            m = brk_idx[bisect_left(brk_idx, k)]
            s_ = int(status[m])
            if s_ == 4:
                if m > k:
                    ranges.append((k, m - 1))
                tail = n - int(r[m])
                mode = "done"
                break
            ranges.append((k, m))
            if s_ == 0:
                k = int(j[m])
                if k >= nb:
                    mode, p = "sync", int(r[k])
            elif s_ == 1:
                mode = "done"
                break
            elif n - int(end[m]) < 10 and (crc_ok[m] or unknown[m]):  # too few bytes left for a record
                tail = n - int(end[m])
                mode = "done"
                break
            else:  # dead end: resume after this record, or inside it when its own CRC failed
                q = int(end[m]) if crc_ok[m] or unknown[m] else int(r[m]) + 1
                k = resync(q)
                if k >= nb:
                    mode, p = "resync", max(q, hi)
        del j, status, is_node, good, brk, brk_idx
        if len(ranges) == 1:  # a clean window: one run of records
            a0, b0 = ranges[0]
            got = {key: arr[a0 : b0 + 1].copy() for key, arr in cols.items()}
        elif 1 < len(ranges) <= 64:  # a few runs (bad bytes here and there): their indices one after the other
            sel = np.concatenate([np.arange(a0, b0 + 1) for a0, b0 in ranges])
            got = {key: arr[sel] for key, arr in cols.items()}
        elif ranges:
            acc = np.zeros(N + 1, dtype=np.int32)
            a = np.asarray(ranges, dtype=np.int64)
            np.add.at(acc, a[:, 0], 1)
            np.add.at(acc, a[:, 1] + 1, -1)
            sel = np.flatnonzero(np.cumsum(acc[:-1]) > 0)
            del acc
            got = {key: arr[sel] for key, arr in cols.items()}
        else:
            got = {key: arr[:0] for key, arr in cols.items()}
        del cols, r, end, ts_ok, crc_ok, unknown
        stats.add(got["r"], got["end"])
        stats.safe_below = hi  # later windows read no byte before this one's end
        yield got
        if mode == "resync" and p >= n:
            break
        lo = hi
    stats.finish(tail)


def frame_tlog(u8: np.ndarray, crc_extra_of, window: int = 1 << 20) -> Frames:
    """Every record of a tlog buffer at once (:func:`iter_frames` collected into one :class:`Frames`)."""
    n = len(u8)
    stats = FrameStats(n)
    out: dict[str, list] = {}
    for got in iter_frames(u8, crc_extra_of, stats, window):
        for key, arr in got.items():
            out.setdefault(key, []).append(arr)
    cat = {k: v[0] if len(v) == 1 else np.concatenate(v) for k, v in out.items()}  # a small file is one window
    if not cat:
        return Frames(pos=np.zeros(0, np.int64), v2=np.zeros(0, bool), plen=np.zeros(0, np.uint8),
                      sysid=np.zeros(0, np.uint8), compid=np.zeros(0, np.uint8), msgid=np.zeros(0, np.int32),
                      ts_us=np.zeros(0, np.uint64), ts_ok=np.zeros(0, bool), ok=np.zeros(0, bool),
                      unknown=np.zeros(0, bool), bytes_skipped=stats.skipped, skip_places=stats.gaps,
                      tail_bytes=stats.tail)
    return Frames(pos=cat["r"], v2=cat["v2"], plen=cat["plen"], sysid=cat["sysid"], compid=cat["compid"],
                  msgid=cat["msgid"], ts_us=cat["ts"], ts_ok=cat["ts_ok"], ok=cat["crc_ok"], unknown=cat["unknown"],
                  bytes_skipped=stats.skipped, skip_places=stats.gaps, tail_bytes=stats.tail)


def _crc_ok(u8: np.ndarray, r: np.ndarray, hd: dict, crc_extra_of) -> tuple[np.ndarray, np.ndarray]:
    """(valid, unknown) of the candidates at ``r`` with headers ``hd``.

    Valid: complete, id in the dialect, CRC with CRC_EXTRA right and no unknown
    MAVLink 2 incompatibility flag.  Unknown: complete, flags fine, id not in
    the dialect (pymavlink's ``UNKNOWN_<id>``, for which it checks no CRC).
    """
    whole = r + hd["rlen"] <= len(u8)
    if len(r) and whole.all():  # the usual case: no candidate runs past the end, nothing to select
        return _crc_ok_whole(u8, r, hd, crc_extra_of)
    ok = np.zeros(len(r), dtype=bool)
    kn = np.zeros(len(r), dtype=bool)
    keep = np.flatnonzero(whole)
    if len(keep):
        ok[keep], kn[keep] = _crc_ok_whole(u8, r[keep], {k: hd[k][keep] for k in ("msgid", "v2", "plen", "incompat")},
                                           crc_extra_of)
    return ok, kn


def _crc_ok_whole(u8: np.ndarray, r: np.ndarray, hd: dict, crc_extra_of) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_crc_ok` of candidates that all end inside the buffer."""
    extra, known = crc_extra_of(hd["msgid"])
    length = np.where(hd["v2"], 9, 5) + hd["plen"].astype(np.int64)
    start = r + 9
    crc = crc_x25(u8, start, length, extra)
    sent = _crc_bytes(u8, start + length)
    flags_ok = (hd["incompat"] & 0xFE) == 0
    return known & (crc == sent) & flags_ok, ~known & flags_ok
