"""MAVLink telemetry log (``.tlog``) reader: numpy framing and decoding, definitions from pymavlink.

A tlog record is an 8-byte big-endian timestamp (microseconds since the Unix
epoch, the ground station's receive time) followed by one MAVLink v1 (``FE``)
or v2 (``FD``) packet.  :mod:`logcheck.logs.mavlink_frame` finds the records
and checks every packet's CRC (with its message's CRC_EXTRA) with numpy,
resynchronising after damage the way the DataFlash reader does;
:mod:`logcheck.logs.mavlink_decode` decodes all packets of one message id at
once into columns, from the definitions of pymavlink's generated
``ardupilotmega`` dialect (field order, types, arrays, extensions, MAVLink 2
truncation) - the values are pymavlink's, field for field
(tests/test_logs_tlog_decode.py); columns keep their wire types (``float``
fields are float32 arrays, integers their C width).  pymavlink's per-message decoder is not
used: every message of the dialect maps onto a numpy record type, so no
fallback is needed.  A packet whose CRC fails is counted as bad and skipped;
a packet of an id the dialect does not define is counted as ``UNKNOWN_<id>``
(pymavlink's name) and not decoded.

The file is read window by window (:func:`read_tlog_file` memory-maps it and
hands each window's pages back once framed), and the read decodes only what
it needs: ``time_boot_ms`` and the HEARTBEATs' ``type`` and ``autopilot``.  Of
every vehicle message it keeps where its record starts;
``raw.tables`` is a :class:`~logcheck.logs.tlog_tables.TlogTables`, whose
columns are decoded from the file when first read (the same values, see that
module), so a read holds the time base and what is used, not the file nor
every column.  No array of one entry per record is held twice: window pieces
are copied into one array and released one by one (the heap trimmed as they
go), the wall clock and the time base are cleaned, filled and made monotonic
in place.  On the 102.5 MB tlog of benchmarks/bench_tlog.py, reading into a
``Flight`` peaks at 194-200 MB resident, 1.89-1.95 times the file, of which 111 MB is
the interpreter with numpy, pandas and pymavlink imported (2.63 times when
every column was decoded by the read; the vehicle's columns with their
float64 ``time_s`` and ``wall_unix_s`` are 0.97 times the file).  The worst
case is a crafted stream of valid MAVLink 2 packets whose payloads are all
zeros (one byte on the wire, 255 decoded): the read needs 3 times the file,
decoding every column 19 times.

Timestamps: a record whose packet is valid but whose 8-byte timestamp is
implausible (outside 1990-2100), or far from the running median of its
neighbours' (:func:`logcheck.logs.timebase.drop_time_outliers`), keeps its
packet; its receive time is dropped, counted in a warning and
``meta['bad_timestamps']``, and replaced by the previous record's.

Which messages are the vehicle's: the system id of the HEARTBEATs whose
``autopilot`` is ArduPilot (3) - or, failing that, any HEARTBEAT that is not a
ground station (``type`` 6) - and component 1 (the autopilot).  Messages of
other systems (the GCS's own HEARTBEATs, a SiK radio's RADIO_STATUS...) are
counted in ``counts`` but left out of the tables.

Time: ``time_boot_ms`` where the message has it; any other message gets the
time of the nearest earlier vehicle message in file order (and the first
vehicle time when none precedes it).  The autopilot can reboot inside a tlog
(``time_boot_ms`` drops): each new boot segment is shifted forward to start
at the largest time seen before it, so time stays monotonic; a warning gives
the number of reboots and ``meta['time_jumps']`` the shifts.  Every table also
has ``wall_unix_s``, the tlog receive time.

Size: about 610 lines (170 of docstrings): one reader, whose window-by-window scan, vehicle
choice and time base share the per-record arrays and the memory rules above; the framing, the
decoding and the tables decoded on use are modules of their own (:mod:`~logcheck.logs.mavlink_frame`,
:mod:`~logcheck.logs.mavlink_decode`, :mod:`~logcheck.logs.tlog_tables`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import RawLog
from .formats import MAV_TYPE_VEHICLE
from .timebase import drop_time_outliers, make_monotonic
from .tlog_tables import JOIN_TRIM_BYTES, TRIM_BYTES, join, trim_heap

_MIN_TS = 631152000 * 10**6  # 1990-01-01 in us
_MAX_TS = 4102444800 * 10**6  # 2100-01-01 in us


def _frame_len(data: bytes, p: int) -> int | None:
    """Length of the MAVLink frame at ``p`` (marker byte), or None when none starts there."""
    if p + 2 > len(data):
        return None
    marker = data[p]
    plen = data[p + 1]
    if marker == 0xFE:
        return plen + 8
    if marker == 0xFD:
        if p + 3 > len(data):
            return None
        return plen + 12 + (13 if data[p + 2] & 1 else 0)
    return None


def _record_ok(data: bytes, p: int) -> int | None:
    """If a tlog record starts at ``p`` return its total length, else None."""
    if p + 9 > len(data):
        return None
    ts = int.from_bytes(data[p : p + 8], "big")
    if not (_MIN_TS <= ts <= _MAX_TS):
        return None
    fl = _frame_len(data, p + 8)
    if fl is None:
        return None
    return 8 + fl


def looks_like_tlog(data: bytes) -> bool:
    """True when at least three chained tlog records start within the first 4 KiB."""
    head = data[: 1 << 16]
    for start in range(min(4096, max(len(head) - 9, 0))):
        p = start
        ok = 0
        while ok < 3:
            ln = _record_ok(head, p)
            if ln is None or p + ln > len(head):
                break
            ok += 1
            p += ln
        if ok >= 3 or (ok >= 1 and p == len(data)):
            return True
    return False


def read_tlog(path: Path, data) -> RawLog:
    """Read a tlog held in ``data`` (bytes-like, kept: the tables decode their columns from it; see the
    module docstring)."""
    return _read(Path(path), np.frombuffer(data, dtype=np.uint8), None)


def read_tlog_file(path: Path) -> RawLog:
    """Read the tlog at ``path`` without holding the whole file in memory.

    The file is memory-mapped and read window by window; the pages of each
    window are handed back to the system once its packets are framed.  The
    map stays open: the tables decode their columns from it when first read
    (and hand those pages back too), so the resident memory of a read is the
    time base, what has been used and one window, not the file nor every
    column.
    """
    import mmap

    from ..errors import LogFormatError, input_error

    path = Path(path)
    try:
        with open(path, "rb") as fh:
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    except (OSError, ValueError) as exc:
        raise input_error(path, f"cannot read ({getattr(exc, 'strerror', None) or exc})", LogFormatError) from None
    try:
        return _read(path, np.frombuffer(mm, dtype=np.uint8), mm)
    except BaseException:
        try:
            mm.close()
        except BufferError:  # pragma: no cover - a view still alive: closed when collected
            pass
        raise


def _fill_forward(t: np.ndarray, block: int = 1 << 18) -> np.ndarray:
    """:func:`logcheck.logs.timebase.fill_forward` done in place, ``block`` entries at a time.

    Every NaN takes the nearest earlier non-NaN value, leading NaNs the first
    non-NaN value; an array without any non-NaN value is left as it is.  The
    values are those of the one-pass version; the temporaries are one block's.
    Returns ``t``.
    """
    n = len(t)
    last = None  # the last value of the block before, once a non-NaN value has been seen
    for a in range(0, n, block):
        blk = t[a : a + block]
        ok = ~np.isnan(blk)
        if ok.all():
            if last is None and a:
                t[:a] = blk[0]  # leading NaNs: the first value
            last = blk[-1]
            continue
        if not ok.any():
            if last is not None:
                blk[:] = last
            continue
        first = int(np.argmax(ok))
        if last is None:
            t[: a + first] = blk[first]
        else:
            blk[:first] = last
        ix = np.where(ok[first:], np.arange(first, len(blk)), 0)
        np.maximum.accumulate(ix, out=ix)
        blk[first:] = blk[ix]  # ix points at non-NaN entries, which this does not change
        last = blk[-1]
    return t


def _finite_range(t: np.ndarray, block: int = 1 << 18) -> tuple[float | None, float | None]:
    """Smallest and largest finite value of ``t`` (None, None when there is none), block by block."""
    lo = hi = None
    for a in range(0, len(t), block):
        blk = t[a : a + block]
        f = blk[np.isfinite(blk)]
        if len(f):
            lo = float(f.min()) if lo is None else min(lo, float(f.min()))
            hi = float(f.max()) if hi is None else max(hi, float(f.max()))
    return lo, hi


def _drop_wall_outliers(wall: np.ndarray, block: int = 1 << 15, margin: int = 64) -> int:
    """:func:`drop_time_outliers` on the finite entries of ``wall``, in place (outliers become NaN).

    The running median is local: an entry's verdict depends on the ``half``
    finite entries on either side of it.  So the records are taken
    ``block`` at a time, each block's finite entries judged together with
    ``margin`` finite entries (more than the median's half-width) before and
    after it, read before anything is blanked.  The verdicts are those of one
    pass over all finite entries, and no array as long as ``wall`` is made.
    Returns the number of entries blanked.
    """
    n = len(wall)
    left = np.zeros(0)  # the last `margin` finite values before the block, as they were read
    total = 0
    for a in range(0, n, block):
        b = min(n, a + block)
        blk = wall[a:b]
        fin = np.isfinite(blk)
        mid = blk[fin]
        if not len(mid):
            continue
        right, j = [], b
        need = margin
        while need > 0 and j < n:  # the first `margin` finite values after the block
            seg = wall[j : j + 4 * margin]
            seg = seg[np.isfinite(seg)][:need]
            right.append(seg)
            need -= len(seg)
            j += 4 * margin
        seq = np.concatenate([left, mid, *right])
        cleaned, _n = drop_time_outliers(seq)
        far = np.isnan(cleaned[len(left) : len(left) + len(mid)])
        left = np.concatenate([left, mid])[-margin:]
        if far.any():
            blk[np.flatnonzero(fin)[far]] = np.nan
            total += int(far.sum())
    return total


def _read(path: Path, u8: np.ndarray, mm) -> RawLog:
    """The reader proper: stream the windows of :func:`iter_frames`, then the vehicle's types and the time base."""
    from .mavlink_frame import FrameStats
    from .tlog_tables import TlogTables

    raw = RawLog(path=path, format="tlog")
    n = len(u8)
    stats = FrameStats(n)
    scan = _scan(u8, mm, stats)
    _frame_warnings(raw, stats, scan, n)
    _count_messages(raw, scan)
    wall, refilled = _clean_wall_clock(raw, scan.wall)
    scan.wall = None
    mine_all = _vehicle_records(raw, scan, wall)
    scan.sid = scan.state = None
    types = _vehicle_types(raw, scan.chunks, mine_all, wall, refilled, n)
    del wall, refilled
    trim_heap(n)
    n_mine = int(mine_all.sum())
    rank = np.cumsum(mine_all, dtype=np.int32 if len(mine_all) < 2**31 else np.int64)
    rank -= 1
    del mine_all
    for ty in types.values():  # record index -> place among the vehicle's messages, one type at a time
        ty.rows = rank[ty.rows]
    del rank
    raw.tables = TlogTables(u8, mm)
    _time_base(raw, types, n_mine)
    trim_heap(n)
    return raw


class _Scan:
    """What the pass over the frames collects, one entry per record (valid, unknown-id or bad).

    Attributes
    ----------
    sid : numpy.ndarray of uint16
        ``sysid * 256 + compid`` of every record.
    state : numpy.ndarray of uint8
        1 valid, 2 unknown message id, 0 failed its CRC.
    wall : numpy.ndarray of float64
        The tlog's receive time (Unix s), NaN where implausible.
    id_counts : dict[int, int]
        Valid or unknown-id packets per message id, all systems.
    unknown_ids : set[int]
        Message ids the dialect does not define.
    chunks : dict[int, list]
        Per message id, ``(record indices, record offsets, columns)`` of each window's valid packets; the
        only columns decoded are ``time_boot_ms`` and, of HEARTBEAT, ``type`` and ``autopilot``.
    bad_src : dict[int, int]
        Frames that failed their CRC, per ``sid``.
    """

    def __init__(self, n_bytes: int):
        self.parts: dict[str, list] = {"sid": [], "state": [], "wall": []}
        self.id_counts: dict[int, int] = {}
        self.unknown_ids: set[int] = set()
        self.chunks: dict[int, list] = {}
        self.bad_src: dict[int, int] = {}
        self.n_records = 0
        self.off_dtype = np.uint32 if n_bytes < 2**32 else np.int64
        self.sid = self.state = self.wall = None

    def add_window(self, u8: np.ndarray, got: dict) -> None:
        """Count, classify and decode one window of frames."""
        ok, unk = got["crc_ok"], got["unknown"]
        sid = got["sysid"].astype(np.uint16) * 256 + got["compid"]
        state = ok.astype(np.uint8) + 2 * unk.astype(np.uint8)  # 1 valid, 2 unknown id, 0 bad
        wall = got["ts"].astype(np.float64) / 1e6
        wall[~got["ts_ok"]] = np.nan
        ids_, cnt_ = np.unique(got["msgid"][state > 0], return_counts=True)
        for i_, c_ in zip(ids_.tolist(), cnt_.tolist()):
            self.id_counts[i_] = self.id_counts.get(i_, 0) + c_
        if unk.any():
            self.unknown_ids.update(np.unique(got["msgid"][unk]).tolist())
        self.parts["sid"].append(sid)
        self.parts["state"].append(state)
        self.parts["wall"].append(wall)
        if (state == 0).any():
            ks, cs = np.unique(sid[state == 0], return_counts=True)
            for k_, c_ in zip(ks.tolist(), cs.tolist()):
                self.bad_src[k_] = self.bad_src.get(k_, 0) + c_
        for mid, idx, cols in _time_columns(u8, got, np.flatnonzero(ok)):
            self.chunks.setdefault(mid, []).append(((idx + self.n_records).astype(np.int32),
                                                    got["r"][idx].astype(self.off_dtype), cols))
        self.n_records += len(got["r"])

    def concatenated(self, key: str, dtype, n_bytes: int) -> np.ndarray:
        """One per-record array from its window pieces (released as they are copied; of a file of
        ``n_bytes``, the heap trimmed every few MB)."""
        return join(self.parts[key], dtype, JOIN_TRIM_BYTES if n_bytes >= TRIM_BYTES else None)


def _scan(u8: np.ndarray, mm, stats) -> _Scan:
    """Stream the windows of :func:`iter_frames` over ``u8``, handing each window's pages back once read."""
    import mmap as _mmap

    from .mapped import PageRelease
    from .mavlink_decode import crc_extra_of
    from .mavlink_frame import iter_frames

    scan = _Scan(len(u8))
    release = PageRelease(mm)  # hands each window's pages back to the system once it is read
    released = 0
    page = _mmap.PAGESIZE
    for got in iter_frames(u8, crc_extra_of, stats):
        scan.add_window(u8, got)
        del got
        upto = (max(0, stats.safe_below - 2 * page) // page) * page
        if upto > released:
            release(released, upto)
            released = upto
    scan.sid = scan.concatenated("sid", np.uint16, len(u8))
    scan.state = scan.concatenated("state", np.uint8, len(u8))
    scan.wall = scan.concatenated("wall", np.float64, len(u8))
    trim_heap(len(u8))
    return scan


def _frame_warnings(raw: RawLog, stats, scan: _Scan, n: int) -> None:
    """Warn about a truncated tail, skipped bytes and frames that failed their CRC; record the byte counts."""
    n_bad = int((scan.state == 0).sum())
    if stats.tail:
        raw.meta["truncated_tail_bytes"] = stats.tail
        raw.warnings.append(f"log ends inside a record: the last {stats.tail} bytes are incomplete")
    if stats.skipped:
        raw.warnings.append(f"skipped {stats.skipped} bytes in {stats.gaps} places (no valid tlog record there)")
    if n_bad:
        srcs = ", ".join(f"sys {k // 256} comp {k % 256}: {c}" for k, c in sorted(scan.bad_src.items())[:4])
        raw.warnings.append(f"{n_bad} MAVLink frames failed their CRC (with the ardupilotmega dialect's CRC_EXTRA) "
                            f"and were skipped ({srcs})")
    raw.meta.update(bytes_total=n, bytes_skipped=stats.skipped, skip_places=stats.gaps, bad_frames=n_bad)


def _count_messages(raw: RawLog, scan: _Scan) -> None:
    """``raw.counts``: every decodable message of all systems by name; warn about undefined message ids."""
    from .mavlink_decode import message_name

    counts: dict[str, int] = {}
    for i, c in sorted(scan.id_counts.items()):
        counts[message_name(i)] = counts.get(message_name(i), 0) + c
    n_unknown = int((scan.state == 2).sum())
    if n_unknown:
        uid = sorted(scan.unknown_ids)
        raw.warnings.append(
            f"{n_unknown} MAVLink packets of {len(uid)} message id(s) the ardupilotmega dialect does not "
            f"define (ids {', '.join(map(str, uid[:6]))}{'...' if len(uid) > 6 else ''}): counted, not decoded")
    raw.counts = counts


def _clean_wall_clock(raw: RawLog, wall: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The receive time of every record with damaged timestamps dropped and filled from the previous record.

    Returns the cleaned times and which records' times were filled in (None when none was).
    """
    n_ts_bad = int(np.isnan(wall).sum())
    n_out = _drop_wall_outliers(wall)
    refilled = None
    if n_ts_bad + n_out:
        raw.warnings.append(f"{n_ts_bad + n_out} tlog timestamp(s) damaged ({n_ts_bad} implausible, {n_out} isolated "
                            "jumps) and ignored; those records take the previous record's receive time")
        raw.meta["bad_timestamps"] = n_ts_bad + n_out
        refilled = np.isnan(wall)
        wall = _fill_forward(wall)
    return wall, refilled


def _vehicle_key(raw: RawLog, chunks: dict, sid: np.ndarray, decodable: np.ndarray):
    """``sysid * 256 + compid`` of the vehicle (``None`` if nothing decodes), and the last HEARTBEAT per system.

    The vehicle is the system whose HEARTBEATs say ArduPilot (then
    component 1, then the most HEARTBEATs), never a GCS; without a vehicle
    HEARTBEAT, the system that sent the most messages.
    """
    hb_info: dict[int, tuple[int, int]] = {}
    vehicle_key = None
    if 0 in chunks:
        hidx = np.concatenate([c[0] for c in chunks[0]])
        htype = np.concatenate([c[2]["type"] for c in chunks[0]])
        hap = np.concatenate([c[2]["autopilot"] for c in chunks[0]])
        hs = sid[hidx]
        best = -1
        keys, first_rev, hcnt = np.unique(hs[::-1], return_index=True, return_counts=True)
        for key, fi, c in zip(keys.tolist(), first_rev.tolist(), hcnt.tolist()):
            last = len(hs) - 1 - fi
            mtype, ap = int(htype[last]), int(hap[last])
            hb_info[key] = (mtype, ap)
            if mtype == 6 or ap == 8:  # GCS, or no autopilot
                continue
            score = c + (10**9 if ap == 3 else 0) + (10**8 if key % 256 == 1 else 0)
            if score > best:
                best, vehicle_key = score, key
    if vehicle_key is None and decodable.any():
        keys, c = np.unique(sid[decodable], return_counts=True)
        vehicle_key = int(keys[np.argmax(c)])
        raw.warnings.append(f"no vehicle HEARTBEAT: using system {vehicle_key // 256} component {vehicle_key % 256}")
    return vehicle_key, hb_info


def _vehicle_records(raw: RawLog, scan: _Scan, wall: np.ndarray) -> np.ndarray:
    """Which records are the vehicle's decodable messages; its identity and the log's wall-clock span in ``meta``."""
    sid = scan.sid
    decodable = scan.state > 0
    vehicle_key, hb_info = _vehicle_key(raw, scan.chunks, sid, decodable)
    if vehicle_key is not None:
        if vehicle_key in hb_info:
            mtype, ap = hb_info[vehicle_key]
            raw.meta["mav_type"], raw.meta["mav_autopilot"] = mtype, ap
            raw.meta["vehicle"] = MAV_TYPE_VEHICLE.get(mtype)
        raw.meta["vehicle_sysid"], raw.meta["vehicle_compid"] = vehicle_key // 256, vehicle_key % 256
        mine_all = decodable & (sid == vehicle_key)
    else:
        mine_all = np.zeros(len(sid), dtype=bool)
    raw.meta["messages_from_other_systems"] = int(decodable.sum() - mine_all.sum())
    if decodable.any():
        raw.meta["wall_start_unix"] = float(wall[int(np.argmax(decodable))])
        raw.meta["wall_end_unix"] = float(wall[len(decodable) - 1 - int(np.argmax(decodable[::-1]))])
    return mine_all


class _VehicleType:
    """One message type's vehicle messages while the time base is built (see :func:`_vehicle_types`)."""

    __slots__ = ("md", "rows", "offsets", "ms", "wall_rows", "wall_values")

    def __init__(self, md, rows, offsets, ms, wall_rows, wall_values):
        self.md, self.rows, self.offsets, self.ms = md, rows, offsets, ms
        self.wall_rows, self.wall_values = wall_rows, wall_values


def _vehicle_types(raw: RawLog, chunks: dict, mine_all: np.ndarray, wall: np.ndarray,
                   refilled: np.ndarray | None, n_bytes: int) -> dict:
    """The vehicle's messages of each type, by name in message id order (``chunks`` is emptied).

    Per type: the record indices (``rows``), the records' offsets, ``time_boot_ms``
    when the type has it, and the records whose receive time was filled in
    with the time given them.  The units go to ``raw.units``.
    """
    from .mavlink_decode import msgdef

    types: dict[str, _VehicleType] = {}
    for mid in sorted(chunks):
        pieces = chunks.pop(mid)
        has_ms = "time_boot_ms" in pieces[0][2]
        parts = [p_[0] for p_ in pieces], [p_[1] for p_ in pieces], [p_[2].get("time_boot_ms") for p_ in pieces]
        del pieces
        idx, off = join(parts[0]), join(parts[1])
        ms = join(parts[2]) if has_ms else None
        del parts
        trim_heap(n_bytes)  # the pieces were many small arrays: their pages go back before the next type grows
        sel = mine_all[idx]
        if not sel.any():
            continue
        if not sel.all():
            idx, off = idx[sel], off[sel]
            ms = None if ms is None else ms[sel]
        wall_rows = wall_values = None
        if refilled is not None:
            wall_rows = np.flatnonzero(refilled[idx])
            wall_values = wall[idx[wall_rows]] if len(wall_rows) else None
            if not len(wall_rows):
                wall_rows = None
        md = msgdef(mid)
        types[md.name] = _VehicleType(md, idx, off, ms, wall_rows, wall_values)
        raw.units[md.name] = {"time_s": "s", "wall_unix_s": "s", **md.units}
    return types


def _time_base(raw: RawLog, types: dict, n_mine: int) -> None:
    """``time_s`` of every type from ``time_boot_ms``, over the vehicle's ``n_mine`` messages in file order.

    Each type's ``rows`` are its places among the vehicle's messages.
    Messages without a time take the previous one's; reboots are shifted
    forward to keep the time monotonic.  The types go to ``raw.tables``
    (emptying ``types``) without their ``time_s``, which each recomputes when
    asked: a type with ``time_boot_ms`` from that column, a type without it
    from the ``time_boot_ms`` of the messages whose times its messages took
    (kept as uint32, half the float64 times; ``x / 1000`` of an integer below
    2**32, times 1000 and rounded, is that integer again), each with the
    shifts of the reboot segments its rows fall in.
    """
    filled = np.full(n_mine, np.nan)
    for ty in types.values():
        if ty.ms is not None and len(ty.rows):
            ms = ty.ms.astype(np.float64)
            filled[ty.rows] = np.divide(ms, 1000.0, out=ms)
            del ms
        ty.ms = None  # decoded again, with its table, when asked for
    has_clock = bool(np.isfinite(filled).any())
    filled = _fill_forward(filled)  # every entry finite once one is
    for ty in types.values():
        if has_clock and "time_boot_ms" not in ty.md.dtype.names:
            ty.ms = np.rint(filled[ty.rows] * 1000.0).astype(np.uint32)
    filled, jumps = make_monotonic(filled, copy=False)
    if jumps:
        raw.warnings.append(f"the autopilot rebooted {len(jumps)} time(s) in this log (time_boot_ms went back); "
                            "later boot segments shifted forward to keep time monotonic")
        raw.meta["time_jumps"] = [{"message_index": i, "shift_s": s_} for i, s_ in jumps]
    for name in list(types):
        ty = types.pop(name)  # each type's places are released once used
        tt, shifts = None, ()
        if has_clock:
            if jumps:
                at = np.searchsorted(ty.rows, [i for i, _s in jumps]).tolist()
                shifts = [(r_, s_) for r_, (_i, s_) in zip(at, jumps)]
        else:  # no clock: NaN times, kept as they are
            tt = filled[ty.rows]
        raw.tables.add(name, ty.md, ty.offsets, tt, ty.ms, shifts, ty.wall_rows, ty.wall_values)
        del ty
    raw.meta["clock"] = "time_boot_ms" if has_clock else "none"
    if not has_clock and len(filled):
        raw.warnings.append("no vehicle message carries time_boot_ms: time_s is undefined (NaN); see wall_unix_s")
    raw.meta["start_s"], raw.meta["end_s"] = _finite_range(filled)


def _time_columns(u8: np.ndarray, got: dict, sel: np.ndarray):
    """Yield ``(msgid, record indices in the window, columns)`` of the valid records ``sel``, one id at a time.

    The columns are the few the reader needs before any table is asked for:
    ``time_boot_ms`` where the message has it (gathered for all ids at once),
    HEARTBEAT's ``type`` and ``autopilot``.
    """
    from .mavlink_decode import field_bytes, field_column, msgdef

    if not len(sel):
        return
    mid = got["msgid"][sel]
    order = np.argsort(mid, kind="stable")
    sel = sel[order]  # grouped by id, file order within an id
    ids, first, inv = np.unique(mid[order], return_index=True, return_inverse=True)
    mds = [msgdef(i) for i in ids.tolist()]
    start = got["r"][sel] + np.where(got["v2"][sel], 18, 14)
    plen = got["plen"][sel]
    at = np.array([md.dtype.fields["time_boot_ms"][1] if "time_boot_ms" in md.dtype.names else -1 for md in mds])
    off = at[inv.reshape(-1)]
    has = np.flatnonzero(off >= 0)
    ms = np.zeros(len(sel), dtype=np.uint32)
    if len(has):  # time_boot_ms is uint32 wherever the dialect has it
        ms[has] = field_bytes(u8, start[has], plen[has], off[has], 4).view("<u4").reshape(-1)
    bounds = first.tolist() + [len(sel)]
    for k, md in enumerate(mds):
        a, b = bounds[k], bounds[k + 1]
        cols = {}
        if at[k] >= 0:
            cols["time_boot_ms"] = ms[a:b]
        elif md.msgid == 0:
            for f in ("type", "autopilot"):
                dt, o = md.dtype.fields[f][:2]
                cols[f] = field_column(field_bytes(u8, start[a:b], plen[a:b], o, dt.itemsize), md, f)
        yield md.msgid, sel[a:b], cols


def _decode_groups(u8: np.ndarray, fr, sel: np.ndarray):
    """Yield ``(msgid, record indices, columns)`` for the records ``sel`` (valid packets), one decode per id."""
    from .mavlink_decode import decode_many

    yield from decode_many(u8, fr.payload_start[sel], fr.plen[sel], fr.msgid[sel], index=sel)


def decode_messages(data) -> tuple:
    """Frame a tlog and decode every valid packet of every system (no time base, no vehicle filter).

    Returns
    -------
    frames : :class:`logcheck.logs.mavlink_frame.Frames`
        Every accepted record in file order (``frames.ok`` marks the valid packets).
    messages : dict
        ``{msgid: (record indices into frames, columns)}``; the columns are a
        :class:`logcheck.logs.mavlink_decode.RecordColumns` mapping of field
        name to column, fields in pymavlink's order, over the id's structured
        array of records.  This is what the benchmark sets against pymavlink's
        ``recv_match`` and what the tests compare with it field by field.

    Notes
    -----
    On a small tlog the fixed numpy costs per call, per message id and per
    CRC step dominated.  On the 48 KB ac34dev tlog (1,280 messages of 31
    ids; min of 30 calls) this took 1.96 ms (framing 0.92, decoding 0.92),
    and 1.21 ms (framing 0.62, decoding 0.46) after the CRC of few packets
    went to :func:`logcheck.logs.mavlink_frame._crc_linear` and the decoding
    lost most of its per-id overhead (:func:`logcheck.logs.mavlink_decode.decode_many`);
    pymavlink takes some 29 ms.  The 2.7 MB ac3x tlog: 38 ms before, 26.5 ms after.
    Then (sixth session) 0.88 ms (framing 0.55, decoding 0.27; min of 1,000
    calls): rows gathered as opaque ``V<width>`` records (a third of the
    time of indexing a strided byte view), the columns left as views of
    each id's records (:class:`logcheck.logs.mavlink_decode.RecordColumns`:
    229 field copies fewer), the ids grouped by one sort of their size ranks,
    the framing walk's clean-window and few-run paths, the 24-bit MAVLink 2
    id read as one integer, and the ``char[n]`` inner-NUL test on flat bytes.
    With the caches cold (the garbage collector run just before, in a process
    holding pandas and pymavlink's dialects) the same call takes 1.7-1.8 ms.
    """
    from .mavlink_decode import crc_extra_of
    from .mavlink_frame import frame_tlog

    u8 = np.frombuffer(data, dtype=np.uint8)
    fr = frame_tlog(u8, crc_extra_of)
    return fr, {mid: (idx, cols) for mid, idx, cols in _decode_groups(u8, fr, np.flatnonzero(fr.ok))}
