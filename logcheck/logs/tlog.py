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

from pathlib import Path

import numpy as np

from . import RawLog
from .formats import MAV_TYPE_VEHICLE
from .timebase import drop_time_outliers, fill_forward, make_monotonic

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
    """Decode a tlog held in ``data`` (bytes-like; see the module docstring)."""
    from .mavlink_decode import crc_extra_of, decode, message_name, msgdef
    from .mavlink_frame import frame_tlog

    raw = RawLog(path=Path(path), format="tlog")
    warnings = raw.warnings
    u8 = np.frombuffer(data, dtype=np.uint8)
    n = len(u8)
    fr = frame_tlog(u8, crc_extra_of)
    good, unknown = fr.ok, fr.unknown
    bad = ~good & ~unknown
    n_bad = int(bad.sum())
    if fr.tail_bytes:
        raw.meta["truncated_tail_bytes"] = fr.tail_bytes
        warnings.append(f"log ends inside a record: the last {fr.tail_bytes} bytes are incomplete")
    if fr.bytes_skipped:
        warnings.append(f"skipped {fr.bytes_skipped} bytes in {fr.skip_places} places (no valid tlog record there)")
    if n_bad:
        bs = np.unique(fr.sysid[bad].astype(np.int64) * 256 + fr.compid[bad], return_counts=True)
        srcs = ", ".join(f"sys {k // 256} comp {k % 256}: {c}" for k, c in zip(bs[0].tolist()[:4], bs[1].tolist()[:4]))
        warnings.append(f"{n_bad} MAVLink frames failed their CRC (with the ardupilotmega dialect's CRC_EXTRA) "
                        f"and were skipped ({srcs})")
    raw.meta.update(bytes_total=n, bytes_skipped=fr.bytes_skipped, skip_places=fr.skip_places, bad_frames=n_bad)

    # -- counts of every decodable message, all systems ------------------------------
    counts: dict[str, int] = {}
    ids, cnt = np.unique(fr.msgid[good | unknown], return_counts=True)
    for i, c in zip(ids.tolist(), cnt.tolist()):
        counts[message_name(i)] = counts.get(message_name(i), 0) + c
    n_unknown = int(unknown.sum())
    if n_unknown:
        uid = np.unique(fr.msgid[unknown]).tolist()
        warnings.append(f"{n_unknown} MAVLink packets of {len(uid)} message id(s) the ardupilotmega dialect does not "
                        f"define (ids {', '.join(map(str, uid[:6]))}{'...' if len(uid) > 6 else ''}): counted, not decoded")
    raw.counts = counts

    # -- wall clock of every record: damaged timestamps dropped -----------------------
    wall = fr.ts_us.astype(np.float64) / 1e6
    wall[~fr.ts_ok] = np.nan
    n_ts_bad = int((~fr.ts_ok).sum())
    wall, n_out = drop_time_outliers(wall)
    if n_ts_bad + n_out:
        warnings.append(f"{n_ts_bad + n_out} tlog timestamp(s) damaged ({n_ts_bad} implausible, {n_out} isolated "
                        "jumps) and ignored; those records take the previous record's receive time")
        raw.meta["bad_timestamps"] = n_ts_bad + n_out
    wall, _lead = fill_forward(wall)

    # -- which system is the vehicle --------------------------------------------------
    sid = fr.sysid.astype(np.int64) * 256 + fr.compid
    hb = np.flatnonzero(good & (fr.msgid == 0))
    vehicle_key = None
    hb_info: dict[int, tuple[int, int]] = {}
    if len(hb):
        md = msgdef(0)
        cols = decode(u8, fr.payload_start[hb], fr.plen[hb], md, ["type", "autopilot"])
        hs = sid[hb]
        best = -1
        keys, first_rev, hcnt = np.unique(hs[::-1], return_index=True, return_counts=True)
        for key, fi, c in zip(keys.tolist(), first_rev.tolist(), hcnt.tolist()):
            last = len(hs) - 1 - fi
            mtype, ap = int(cols["type"][last]), int(cols["autopilot"][last])
            hb_info[key] = (mtype, ap)
            if mtype == 6 or ap == 8:  # GCS, or no autopilot
                continue
            score = c + (10**9 if ap == 3 else 0) + (10**8 if key % 256 == 1 else 0)
            if score > best:
                best, vehicle_key = score, key
    decodable = good | unknown
    if vehicle_key is None and decodable.any():
        keys, c = np.unique(sid[decodable], return_counts=True)
        vehicle_key = int(keys[np.argmax(c)])
        warnings.append(f"no vehicle HEARTBEAT: using system {vehicle_key // 256} component {vehicle_key % 256}")
    if vehicle_key is not None:
        if vehicle_key in hb_info:
            mtype, ap = hb_info[vehicle_key]
            raw.meta["mav_type"], raw.meta["mav_autopilot"] = mtype, ap
            raw.meta["vehicle"] = MAV_TYPE_VEHICLE.get(mtype)
        raw.meta["vehicle_sysid"], raw.meta["vehicle_compid"] = vehicle_key // 256, vehicle_key % 256
    mine_all = decodable & (sid == vehicle_key) if vehicle_key is not None else np.zeros(len(sid), bool)
    raw.meta["messages_from_other_systems"] = int(decodable.sum() - mine_all.sum())
    mine = mine_all & good
    del sid

    # -- vehicle tables, one decode per message id -------------------------------------
    vidx = np.flatnonzero(mine_all)  # vehicle messages in file order: the time base runs over them
    glob = np.full(len(vidx), np.nan)
    tables: dict[str, dict[str, np.ndarray]] = {}
    rows_of: dict[str, np.ndarray] = {}
    for mid, idx, tab in _decode_groups(u8, fr, np.flatnonzero(mine)):
        md = msgdef(mid)
        tables[md.name] = tab
        rows_of[md.name] = idx
        raw.units[md.name] = {"time_s": "s", "wall_unix_s": "s", **md.units}
        if "time_boot_ms" in tab and len(idx):
            glob[np.searchsorted(vidx, idx)] = tab["time_boot_ms"].astype(np.float64) / 1000.0
    has_clock = bool(np.isfinite(glob).any())
    filled, _lead = fill_forward(glob)
    filled, jumps = make_monotonic(filled)
    if jumps:
        warnings.append(f"the autopilot rebooted {len(jumps)} time(s) in this log (time_boot_ms went back); "
                        "later boot segments shifted forward to keep time monotonic")
        raw.meta["time_jumps"] = [{"message_index": i, "shift_s": s} for i, s in jumps]
    for name, tab in tables.items():
        idx = rows_of[name]
        tt = filled[np.searchsorted(vidx, idx)]
        tab["time_s"] = np.maximum.accumulate(tt) if len(tt) and np.isfinite(tt).all() else tt
        tab["wall_unix_s"] = wall[idx]
        raw.tables[name] = tab
    raw.meta["clock"] = "time_boot_ms" if has_clock else "none"
    if not has_clock and len(glob):
        warnings.append("no vehicle message carries time_boot_ms: time_s is undefined (NaN); see wall_unix_s")
    dec = np.flatnonzero(decodable)
    if len(dec):
        raw.meta["wall_start_unix"] = float(wall[dec[0]])
        raw.meta["wall_end_unix"] = float(wall[dec[-1]])
    fin = filled[np.isfinite(filled)]
    raw.meta["start_s"] = float(fin.min()) if len(fin) else None
    raw.meta["end_s"] = float(fin.max()) if len(fin) else None
    return raw


def _decode_groups(u8: np.ndarray, fr, sel: np.ndarray):
    """Yield ``(msgid, record indices, columns)`` for the records ``sel`` (valid packets), one decode per id."""
    from .mavlink_decode import decode, msgdef

    ids = fr.msgid[sel]
    key = ids.astype(np.uint16) if len(ids) and int(ids.max()) < 65536 else ids  # small keys: radix sort
    order = np.argsort(key, kind="stable")
    sorted_ids = ids[order]
    bounds = np.flatnonzero(sorted_ids[1:] != sorted_ids[:-1]) + 1
    starts = [0] + bounds.tolist()
    ends = bounds.tolist() + [len(sorted_ids)]
    pstart = fr.payload_start
    for a, b in zip(starts, ends):
        if a == b:
            continue
        mid = int(sorted_ids[a])
        idx = sel[order[a:b]]
        yield mid, idx, decode(u8, pstart[idx], fr.plen[idx], msgdef(mid))


def decode_messages(data) -> tuple:
    """Frame a tlog and decode every valid packet of every system (no time base, no vehicle filter).

    Returns
    -------
    frames : :class:`logcheck.logs.mavlink_frame.Frames`
        Every accepted record in file order (``frames.ok`` marks the valid packets).
    messages : dict
        ``{msgid: (record indices into frames, {field: column})}``, fields in
        pymavlink's order.  This is what the benchmark sets against pymavlink's
        ``recv_match`` and what the tests compare with it field by field.
    """
    from .mavlink_decode import crc_extra_of
    from .mavlink_frame import frame_tlog

    u8 = np.frombuffer(data, dtype=np.uint8)
    fr = frame_tlog(u8, crc_extra_of)
    return fr, {mid: (idx, cols) for mid, idx, cols in _decode_groups(u8, fr, np.flatnonzero(fr.ok))}
