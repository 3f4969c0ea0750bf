"""MAVLink telemetry log (``.tlog``) reader; MAVLink decoding by pymavlink.

A tlog record is an 8-byte big-endian timestamp (microseconds since the Unix
epoch, the ground station's receive time) followed by one MAVLink v1 (``FE``)
or v2 (``FD``) frame.  Frames are decoded by pymavlink's generated
``ardupilotmega`` dialect (CRC checked); a frame whose CRC or id does not
match the dialect is counted as bad data and skipped, and a record that does
not start with a plausible timestamp and frame marker makes the reader
resynchronise byte-wise.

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
"""

from __future__ import annotations

from array import array
from pathlib import Path

import numpy as np

from . import RawLog
from .formats import MAV_TYPE_VEHICLE
from .timebase import fill_forward, make_monotonic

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


def _to_column(values: list) -> np.ndarray:
    if not values:
        return np.zeros(0)
    v0 = values[0]
    if isinstance(v0, (bool, int, float)) and not isinstance(v0, str):
        try:
            arr = np.asarray(values)
            if arr.dtype.kind in "biuf":
                return arr
        except (ValueError, OverflowError):
            pass
    if isinstance(v0, (list, tuple)):
        try:
            arr = np.asarray(values)
            if arr.dtype.kind in "biuf" and arr.ndim == 2:
                return arr
        except (ValueError, OverflowError):
            pass
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


class _Acc:
    """Column accumulator for one (system, component, message type); flushes lists into numpy chunks."""

    __slots__ = ("fields", "lists", "chunks", "seq", "wall", "n")
    FLUSH = 4096

    def __init__(self, fields):
        self.fields = list(fields)
        self.lists = {f: [] for f in self.fields}
        self.chunks = {f: [] for f in self.fields}
        self.seq = array("q")
        self.wall = array("q")
        self.n = 0

    def add(self, m, seq, wall):
        for f, lst in self.lists.items():
            lst.append(getattr(m, f))
        self.seq.append(seq)
        self.wall.append(wall)
        self.n += 1
        if self.n % self.FLUSH == 0:
            self.flush()

    def flush(self):
        for f, lst in self.lists.items():
            if lst:
                self.chunks[f].append(_to_column(lst))
                self.lists[f] = []

    def columns(self):
        self.flush()
        out = {}
        for f, ch in self.chunks.items():
            if not ch:
                out[f] = np.zeros(0)
            elif len(ch) == 1:
                out[f] = ch[0]
            else:
                try:
                    out[f] = np.concatenate(ch)
                except ValueError:  # chunks of different shapes/kinds
                    obj = np.empty(sum(len(c) for c in ch), dtype=object)
                    obj[:] = [x for c in ch for x in list(c)]
                    out[f] = obj
        return out


def read_tlog(path: Path, data: bytes) -> RawLog:
    """Decode a tlog held in ``data`` (see the module docstring)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    raw = RawLog(path=Path(path), format="tlog")
    warnings = raw.warnings
    mav = mavlink.MAVLink(None)
    n = len(data)
    p = 0
    accs: dict[tuple[int, int, str], _Acc] = {}
    hb: dict[tuple[int, int], list] = {}  # (sys, comp) -> [count, last type, last autopilot]
    counts: dict[str, int] = {}
    seq = 0
    first_wall = last_wall = None
    n_bad = 0
    skipped = 0
    places = 0
    bad_by_src: dict[tuple[int, int], int] = {}
    while p + 9 <= n:
        ln = _record_ok(data, p)
        if ln is None or p + ln > n:
            if ln is not None and p + ln > n:
                raw.meta["truncated_tail_bytes"] = n - p
                break
            q = p + 1
            while q + 9 <= n:
                lq = _record_ok(data, q)
                if lq is not None and (q + lq == n or (q + lq <= n and _record_ok(data, q + lq) is not None)):
                    break
                q += 1
            skipped += min(q, n) - p
            places += 1
            p = q
            continue
        wall = int.from_bytes(data[p : p + 8], "big")
        frame = bytearray(data[p + 8 : p + ln])
        try:
            m = mav.decode(frame)
        except Exception:
            m = None
        if m is None or m.get_type() == "BAD_DATA":
            n_bad += 1
            if len(frame) > 6:
                key = (frame[3], frame[4]) if frame[0] == 0xFE else (frame[5], frame[6])
                bad_by_src[key] = bad_by_src.get(key, 0) + 1
        else:
            name = m.get_type()
            counts[name] = counts.get(name, 0) + 1
            src = (m.get_srcSystem(), m.get_srcComponent())
            key = (src[0], src[1], name)
            acc = accs.get(key)
            if acc is None:
                acc = accs[key] = _Acc(m.get_fieldnames())
            acc.add(m, seq, wall)
            seq += 1
            if name == "HEARTBEAT":
                h = hb.setdefault(src, [0, None, None])
                h[0] += 1
                h[1], h[2] = int(m.type), int(m.autopilot)
            if first_wall is None:
                first_wall = wall
            last_wall = wall
        p += ln
    tail = n - p
    if tail > 0 and "truncated_tail_bytes" not in raw.meta:
        raw.meta["truncated_tail_bytes"] = tail
    if raw.meta.get("truncated_tail_bytes"):
        warnings.append(f"log ends inside a record: the last {raw.meta['truncated_tail_bytes']} bytes are incomplete")
    if skipped:
        warnings.append(f"skipped {skipped} bytes in {places} places (no valid tlog record there)")
    if n_bad:
        srcs = ", ".join(f"sys {s} comp {c}: {k}" for (s, c), k in sorted(bad_by_src.items())[:4])
        warnings.append(f"{n_bad} MAVLink frames failed their CRC or have an id unknown to the ardupilotmega "
                        f"dialect and were skipped ({srcs})")
    raw.meta.update(bytes_total=n, bytes_skipped=skipped, skip_places=places, bad_frames=n_bad)
    raw.counts = counts

    # -- which system is the vehicle --------------------------------------------
    vehicle_key = None
    best = -1
    for key, (cnt, mtype, ap) in hb.items():
        if mtype == 6 or ap == 8:  # GCS, or no autopilot
            continue
        score = cnt + (10**9 if ap == 3 else 0) + (10**8 if key[1] == 1 else 0)
        if score > best:
            best, vehicle_key = score, key
    if vehicle_key is None:
        srcs: dict[tuple[int, int], int] = {}
        for (s_, c_, _nm), acc in accs.items():
            srcs[(s_, c_)] = srcs.get((s_, c_), 0) + acc.n
        if srcs:
            vehicle_key = max(srcs, key=srcs.get)
            warnings.append(f"no vehicle HEARTBEAT: using system {vehicle_key[0]} component {vehicle_key[1]}")
    if vehicle_key is not None:
        if vehicle_key in hb:
            _cnt, mtype, ap = hb[vehicle_key]
            raw.meta["mav_type"], raw.meta["mav_autopilot"] = mtype, ap
            raw.meta["vehicle"] = MAV_TYPE_VEHICLE.get(mtype)
        raw.meta["vehicle_sysid"], raw.meta["vehicle_compid"] = vehicle_key
    raw.meta["messages_from_other_systems"] = int(sum(
        a.n for (s_, c_, _nm), a in accs.items() if (s_, c_) != vehicle_key))

    # -- vehicle tables and time base -------------------------------------------
    mine = {nm: a for (s_, c_, nm), a in accs.items() if (s_, c_) == vehicle_key}
    tables = {nm: a.columns() for nm, a in mine.items()}
    seqs = {nm: np.asarray(a.seq, dtype=np.int64) for nm, a in mine.items()}
    allseq = np.sort(np.concatenate(list(seqs.values()))) if seqs else np.zeros(0, np.int64)
    glob = np.full(len(allseq), np.nan)
    pos = {nm: np.searchsorted(allseq, sq) for nm, sq in seqs.items()}
    for nm, tab in tables.items():
        if "time_boot_ms" in tab and len(tab["time_boot_ms"]):
            glob[pos[nm]] = np.asarray(tab["time_boot_ms"], dtype=np.float64) / 1000.0
    has_clock = bool(np.isfinite(glob).any())
    filled, _lead = fill_forward(glob)
    filled, jumps = make_monotonic(filled)
    if jumps:
        warnings.append(f"the autopilot rebooted {len(jumps)} time(s) in this log (time_boot_ms went back); "
                        "later boot segments shifted forward to keep time monotonic")
        raw.meta["time_jumps"] = [{"message_index": i, "shift_s": s} for i, s in jumps]
    for nm, tab in tables.items():
        tt = filled[pos[nm]]
        tab["time_s"] = np.maximum.accumulate(tt) if len(tt) and np.isfinite(tt).all() else tt
        tab["wall_unix_s"] = np.asarray(mine[nm].wall, dtype=np.float64) / 1e6
        raw.tables[nm] = tab
        raw.units[nm] = {"time_s": "s", "wall_unix_s": "s", **_field_units(mavlink, nm)}
    raw.meta["clock"] = "time_boot_ms" if has_clock else "none"
    if not has_clock and len(glob):
        warnings.append("no vehicle message carries time_boot_ms: time_s is undefined (NaN); see wall_unix_s")
    if first_wall is not None:
        raw.meta["wall_start_unix"] = first_wall / 1e6
        raw.meta["wall_end_unix"] = last_wall / 1e6
    fin = filled[np.isfinite(filled)]
    raw.meta["start_s"] = float(fin.min()) if len(fin) else None
    raw.meta["end_s"] = float(fin.max()) if len(fin) else None
    return raw


def _field_units(mavlink, name: str) -> dict[str, str]:
    """Units of a MAVLink message's fields from the dialect's definitions ('' where none)."""
    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message", None)
    if cls is None:
        return {}
    names = getattr(cls, "fieldnames", [])
    units = getattr(cls, "fieldunits_by_name", {}) or {}
    return {f: units.get(f, "") or "" for f in names}
