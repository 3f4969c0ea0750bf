"""Vectorised DataFlash binary (``.bin``) reader.

A DataFlash log is a stream of messages ``A3 95 <type> <payload>``; the
payload layout of each type is declared by an FMT message (type 128, 89
bytes: Type, Length, Name[4], Format[16], Columns[64]).

How this reader works (every step is numpy over the whole file, except a
short loop over *breaks* in the message chain, of which a clean log has a
handful):

1. **Headers.**  All offsets holding ``A3 95`` are found at once by comparing
   the file viewed as little-endian ``uint16`` at even and odd offsets.
2. **FMT table.**  Every ``A3 95 80`` candidate is checked: printable name,
   known format characters, printable columns.  A declared length that does
   not match the packed size of the format (an "absurd length") is replaced
   by the packed size, with a warning.  The first valid definition of a type
   wins; a conflicting redefinition is ignored with a warning.
3. **Chain.**  For every header of a known type, ``end = offset + length``
   must be the offset of another header, or the end of the file.  Headers
   whose successor is the next header form *runs*.  The accepted messages are
   found by walking from the first header, jumping run to run: a false
   ``A3 95`` inside a payload is stepped over because its container's end
   points past it.  When the chain breaks (corruption: the end of a message
   is not a header), the message with no valid successor is rejected and the
   walk resynchronises byte-wise at the next header of a known type; a
   message is only accepted when its successor is valid, which rejects
   almost all false headers in garbage.  A log cut at any byte keeps every
   whole message before the cut: the last whole message is followed either
   by the file end, by fewer than 3 bytes, or by a (truncated) header.
4. **Decode.**  Accepted messages are grouped by type; each group's payloads
   are gathered with one fancy-index over a sliding-window view of the file
   and reinterpreted as a numpy structured array (``np.ndarray.view``).
   Format-character scaling is applied column-wise exactly as pymavlink does
   (division by 100 or 1e7, see :mod:`logcheck.logs.formats`), strings are
   decoded once per distinct value (UTF-8, else Latin-1, cut at the first NUL).
5. **Time.**  ``TimeUS`` (us) or ``TimeMS`` (ms) since boot; for GPS messages
   of the TimeMS era, ``T`` (ms since boot), because their ``TimeMS`` is GPS
   time of week.  Messages without a time field (MODE, EV, ERR, PM in 3.1-3.3)
   get the time of the nearest earlier timestamped message *in file order*.
   A backwards jump of more than 1 s (reboot, concatenated logs) starts a
   segment that is shifted to keep time monotonic (warned).

Values were checked field by field against pymavlink 2.4.50's ``DFReader_binary``
on every real ``.bin`` in ``../shared/real_logs`` (tests/test_logs_pymavlink.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import RawLog
from .formats import FORMAT_CHARS, payload_size, old_unit
from .timebase import drop_time_outliers, fill_forward, make_monotonic, time_field

HEAD = 0x95A3  # bytes A3 95 read as little-endian uint16
FMT_TYPE = 0x80
FMT_LEN = 89

_NAME_CHARS = set(b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_")
_COL_CHARS = set(range(0x20, 0x7F))



class _Fmt:
    __slots__ = ("type", "name", "length", "format", "columns", "declared_length")

    def __init__(self, type_, name, length, fmt, columns, declared_length):
        self.type = type_
        self.name = name
        self.length = length
        self.format = fmt
        self.columns = columns
        self.declared_length = declared_length

    def key(self):
        return (self.name, self.format, tuple(self.columns))


_FMT_OF_FMT = _Fmt(FMT_TYPE, "FMT", FMT_LEN, "BBnNZ", ["Type", "Length", "Name", "Format", "Columns"], FMT_LEN)


def _cstr(b: bytes) -> bytes:
    i = b.find(b"\0")
    return b if i < 0 else b[:i]


def parse_fmt_body(body: bytes) -> tuple[_Fmt | None, str | None]:
    """Validate and parse the 86-byte body of an FMT message.

    Returns ``(fmt, None)``, ``(fmt, note)`` when the declared length was
    repaired, or ``(None, reason)`` when the candidate is not a valid FMT.
    """
    if len(body) < FMT_LEN - 3:
        return None, "truncated"
    mtype, declared = body[0], body[1]
    name_b = _cstr(body[2:6])
    fmt_b = _cstr(body[6:22])
    cols_b = _cstr(body[22:86])
    if not name_b or any(c not in _NAME_CHARS for c in name_b):
        return None, "bad name"
    if any(c not in _COL_CHARS for c in cols_b):
        return None, "bad columns"
    fmt_s = fmt_b.decode("ascii", "replace")
    size = payload_size(fmt_s)
    if size is None:
        return None, "unknown format character"
    length = size + 3
    if length > 255:
        return None, "format too long"
    name = name_b.decode("ascii")
    cols = [c for c in cols_b.decode("ascii").split(",")] if cols_b else []
    if cols == [""]:
        cols = []
    note = None
    if mtype == FMT_TYPE and name != "FMT":
        return None, "type 128 is reserved for FMT"
    if declared != length:
        note = (f"FMT for {name} (type {mtype}) declares length {declared} but its format "
                f"'{fmt_s}' packs into {length} bytes; using {length}")
    return _Fmt(mtype, name, length, fmt_s, cols, declared), note


def _find_headers(buf: np.ndarray) -> np.ndarray:
    """Offsets of every ``A3 95`` pair in ``buf`` (sorted, int64)."""
    n = len(buf)
    if n < 2:
        return np.zeros(0, np.int64)
    even = buf[: (n // 2) * 2].view("<u2")
    pos_even = np.flatnonzero(even == HEAD) * 2
    m = (n - 1) // 2
    odd = buf[1 : 1 + m * 2].view("<u2")
    pos_odd = np.flatnonzero(odd == HEAD) * 2 + 1
    out = np.concatenate([pos_even, pos_odd]).astype(np.int64)
    out.sort(kind="stable")
    return out


def looks_like_dataflash_bin(data: bytes) -> bool:
    """True when the start of ``data`` holds a valid FMT message (see :func:`parse_fmt_body`)."""
    head = data[: 1 << 16]
    start = 0
    while True:
        i = head.find(b"\xa3\x95\x80", start)
        if i < 0 or i + FMT_LEN > len(data):
            return False
        fmt, _ = parse_fmt_body(data[i + 3 : i + FMT_LEN])
        if fmt is not None:
            return True
        start = i + 1


def _struct_dtype(fmt: _Fmt, columns: list[str]) -> np.dtype:
    names, formats, offsets = [], [], []
    off = 0
    for ch, col in zip(fmt.format, columns):
        dt = FORMAT_CHARS[ch][0]
        if ch == "a":
            formats.append(("<i2", (32,)))
        elif FORMAT_CHARS[ch][2] == "mode":
            formats.append("i1")  # pymavlink decodes 'M' with struct 'b'
        else:
            formats.append(dt)
        names.append(col)
        offsets.append(off)
        off += np.dtype(formats[-1]).itemsize if ch != "a" else 64
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": fmt.length - 3})


def _column_names(fmt: _Fmt) -> list[str]:
    """One unique column name per format character (pymavlink's names where it has them)."""
    out: list[str] = []
    seen: set[str] = set()
    for i, _ch in enumerate(fmt.format):
        name = fmt.columns[i].strip() if i < len(fmt.columns) else ""
        if fmt.name == "FMT" and i == 4 and not name:
            name = "Columns"
        if not name or name in seen or name == "time_s":
            name = f"field{i}"
        seen.add(name)
        out.append(name)
    return out


def _decode_strings(col: np.ndarray) -> np.ndarray:
    """Decode an ``S<n>`` column like pymavlink: UTF-8 (else Latin-1), cut at the first NUL."""
    if len(col) == 0:
        return np.zeros(0, dtype=object)
    uniq, inv = np.unique(col, return_inverse=True)
    dec = []
    for b in uniq.tolist():
        try:
            s = b.decode("utf-8")
        except UnicodeDecodeError:
            s = b.decode("ISO-8859-1")
        i = s.find("\0")
        dec.append(s if i < 0 else s[:i])
    table = np.empty(len(dec), dtype=object)
    table[:] = dec
    return table[inv.reshape(-1)]


def decode_rows(rows: np.ndarray, fmt: _Fmt, columns: list[str]) -> dict[str, np.ndarray]:
    """Decode payload rows (``(n, length-3)`` uint8, C-contiguous) of one type into scaled columns."""
    dt = _struct_dtype(fmt, columns)
    rec = rows.view(dt).reshape(-1) if rows.size else np.zeros(0, dtype=dt)
    out: dict[str, np.ndarray] = {}
    for ch, col in zip(fmt.format, columns):
        _np, div, kind = FORMAT_CHARS[ch]
        v = rec[col]
        if kind == "str":
            out[col] = _decode_strings(v)
        elif div is not None:
            out[col] = v.astype(np.float64) / div
        elif kind == "float" and ch == "g":
            out[col] = v.astype(np.float64)
        else:
            out[col] = np.ascontiguousarray(v)
    return out


def read_dataflash_bin(path: Path, data: bytes) -> RawLog:
    """Decode a DataFlash binary log held in ``data`` (see the module docstring)."""
    raw = RawLog(path=Path(path), format="dataflash-bin")
    warnings = raw.warnings
    buf = np.frombuffer(data, dtype=np.uint8)
    n = len(buf)

    hdr = _find_headers(buf)
    hdr = hdr[hdr + 2 < n]
    htype = buf[hdr + 2]

    # -- FMT table -------------------------------------------------------
    fmts: dict[int, _Fmt] = {FMT_TYPE: _FMT_OF_FMT}
    fmt_notes: list[str] = []
    n_bad_fmt = 0
    conflicts = 0
    for p in hdr[htype == FMT_TYPE].tolist():
        if p + FMT_LEN > n:
            continue
        f, note = parse_fmt_body(data[p + 3 : p + FMT_LEN])
        if f is None:
            n_bad_fmt += 1
            continue
        old = fmts.get(f.type)
        if f.type == FMT_TYPE:
            continue
        if old is None:
            fmts[f.type] = f
            if note:
                fmt_notes.append(note)
        elif old.key() != f.key():
            conflicts += 1
    warnings.extend(fmt_notes)
    if conflicts:
        warnings.append(f"{conflicts} FMT redefinition(s) with a different layout ignored (first definition kept)")

    lens = np.zeros(256, dtype=np.int64)
    for t, f in fmts.items():
        lens[t] = f.length

    # -- chain of accepted messages ---------------------------------------
    known = lens[htype] > 0
    npos = hdr[known]
    ntyp = htype[known]
    N = len(npos)
    accepted = np.zeros(N, dtype=bool)
    if N:
        nend = npos + lens[ntyp]
        # successor index: in a clean stretch it is simply the next header, so binary-search only the rest
        j = np.arange(1, N + 1, dtype=np.int64)
        rest = np.flatnonzero(npos[1:] != nend[:-1])
        rest = np.append(rest, N - 1)
        j[rest] = np.searchsorted(npos, nend[rest])
        jc = np.minimum(j, N - 1)
        is_node = (j < N) & (npos[jc] == nend)
        # status: 0 successor is a known header, 1 end of file, 2 unknown-type header, 3 dead, 4 truncated
        status = np.full(N, 3, dtype=np.int8)
        status[is_node] = 0
        odd = np.flatnonzero(~is_node)
        hj = np.minimum(np.searchsorted(hdr, nend[odd]), len(hdr) - 1)
        is_hdr = np.zeros(N, dtype=bool)
        is_hdr[odd] = hdr[hj] == nend[odd]
        status[is_hdr] = 2
        eof = (nend <= n) & (nend > n - 3) & (status == 3)
        status[eof] = 1
        status[nend > n] = 4
        brk = ~((status == 0) & (j == np.arange(1, N + 1)))
        brk_idx = np.flatnonzero(brk)  # never empty: the last node always breaks

        ranges: list[tuple[int, int]] = []
        k = 0

        while k < N:
            m = int(brk_idx[np.searchsorted(brk_idx, k)])
            s = int(status[m])
            if s == 0:
                ranges.append((k, m))
                k = int(j[m])
            elif s == 1:
                ranges.append((k, m))
                break
            elif s == 2:
                ranges.append((k, m))
                k = int(np.searchsorted(npos, nend[m]))
            else:
                if m > k:
                    ranges.append((k, m - 1))
                k = int(np.searchsorted(npos, npos[m] + 1))
        if ranges:
            d = np.zeros(N + 1, dtype=np.int32)
            a = np.array(ranges, dtype=np.int64)
            np.add.at(d, a[:, 0], 1)
            np.add.at(d, a[:, 1] + 1, -1)
            accepted = np.cumsum(d[:-1]) > 0
        del j, jc, is_node, status, hj, is_hdr, eof, brk, brk_idx, nend, known, rest, odd  # bound peak memory
    apos = npos[accepted]
    atyp = ntyp[accepted]
    aend = apos + lens[atyp]
    del npos, ntyp, accepted

    # -- skipped bytes -----------------------------------------------------
    if len(apos):
        gap_starts = np.concatenate([[0], aend[:-1]])
        gap_len = apos - gap_starts
        gi = np.flatnonzero(gap_len > 0)
        tail = data[int(aend[-1]):]
    else:
        gap_starts = np.zeros(0, np.int64)
        gap_len = np.zeros(0, np.int64)
        gi = np.zeros(0, np.int64)
        tail = data
    skipped = int(gap_len[gi].sum()) if len(gi) else 0
    places = len(gi)
    lost = 0
    for g in gi.tolist():
        a, b = int(gap_starts[g]), int(apos[g])
        lo, hi = np.searchsorted(hdr, [a, b])
        lost += max(1, int(hi - lo))
    tail_len = len(tail)
    tail_is_pad = tail_len == 0 or tail.count(b"\xff") == tail_len or tail.count(b"\x00") == tail_len
    head2 = tail[:2]
    tail_partial = (0 < tail_len and b"\xa3\x95".startswith(head2)
                    and (tail_len < 3 or (lens[tail[2]] > tail_len)))
    if tail_partial:
        warnings.append(f"log ends inside a message: the last {tail_len} bytes are an incomplete message")
    elif tail_len and not tail_is_pad:
        lo = int(np.searchsorted(hdr, n - tail_len))
        skipped += tail_len
        places += 1
        lost += max(1, int(len(hdr) - lo))
    if skipped:
        warnings.append(f"skipped {skipped} bytes in {places} places; about {lost} messages lost")
    raw.meta.update(bytes_total=n, bytes_skipped=skipped, skip_places=places, messages_lost_estimate=lost,
                    trailing_bytes=tail_len, bad_fmt_candidates=n_bad_fmt)

    # -- decode per type ------------------------------------------------------
    present = np.flatnonzero(np.bincount(atyp, minlength=256))
    order = np.argsort(atyp, kind="stable")
    counts_by_type = np.bincount(atyp, minlength=256)
    starts = np.concatenate([[0], np.cumsum(counts_by_type)])
    glob_t = np.full(len(apos), np.nan)
    per_type: dict[int, tuple[np.ndarray, dict[str, np.ndarray], list[str]]] = {}
    for t in present.tolist():
        f = fmts[t]
        idx = order[starts[t] : starts[t + 1]]  # indices into apos, in file order
        cols = _column_names(f)
        plen = f.length - 3
        if plen > 0:
            win = np.lib.stride_tricks.sliding_window_view(buf[3:], plen) if n - 3 >= plen else None
            rows = win[apos[idx]] if win is not None else np.zeros((0, plen), np.uint8)
        else:
            rows = np.zeros((len(idx), 0), np.uint8)
        table = decode_rows(rows, f, cols) if plen > 0 else {}
        tf = time_field(f.name, cols)
        if tf is not None:
            glob_t[idx] = table[tf[0]].astype(np.float64) * tf[1]
        per_type[t] = (idx, table, cols)

    # -- time base --------------------------------------------------------------
    clock = "boot"
    if len(apos) and np.isnan(glob_t).all():
        clock = _fallback_clock(per_type, fmts, glob_t, warnings)
    glob_t, n_out = drop_time_outliers(glob_t)
    if n_out:
        warnings.append(f"{n_out} corrupt timestamp(s) ignored (isolated jumps); those messages take "
                        "the nearest earlier time")
    filled, n_lead = fill_forward(glob_t)
    if n_lead and clock == "boot" and n_lead < len(filled):
        raw.meta["messages_before_first_timestamp"] = n_lead
    filled, jumps = make_monotonic(filled)
    if jumps:
        warnings.append(f"time went back {len(jumps)} time(s) (autopilot reboot or joined logs); "
                        "later segments shifted forward to keep time monotonic")
        raw.meta["time_jumps"] = [{"message_index": i, "shift_s": s} for i, s in jumps]

    # -- tables keyed by name ----------------------------------------------------
    units_fmtu = _fmtu_units(per_type, fmts)
    offsets: dict[str, np.ndarray] = {}
    for t, (idx, table, cols) in per_type.items():
        f = fmts[t]
        name = f.name
        table["time_s"] = np.maximum.accumulate(filled[idx]) if len(idx) else filled[idx]
        if name in raw.tables:
            prev = raw.tables[name]
            if set(prev) == set(table):
                raw.tables[name] = _merge_tables(prev, table, raw.meta.setdefault("_order", {}), name, idx)
                raw.counts[name] += len(idx)
                offsets[name] = apos[raw.meta["_order"][name]]
                continue
            name = f"{name}#{t}"
        raw.tables[name] = table
        raw.meta.setdefault("_order", {})[name] = idx
        raw.counts[name] = len(idx)
        offsets[name] = apos[idx]
        raw.units[name] = units_fmtu.get(t) or {c: old_unit(f.name, c) for c in cols}
        raw.units[name]["time_s"] = "s"
    raw.meta.pop("_order", None)
    raw.meta["offsets"] = offsets  # file offset of every accepted message, per type
    raw.meta["formats"] = {f.name: {"type": t, "length": f.length, "format": f.format, "columns": f.columns}
                           for t, f in sorted(fmts.items())}
    raw.meta["clock"] = clock
    if np.isfinite(filled).any():
        raw.meta["start_s"] = float(np.nanmin(filled))
        raw.meta["end_s"] = float(np.nanmax(filled))
    else:
        raw.meta["start_s"] = raw.meta["end_s"] = None
    return raw


def _merge_tables(prev, table, orders, name, idx):
    order = np.concatenate([orders[name], idx])
    srt = np.argsort(order, kind="stable")
    orders[name] = order[srt]
    return {c: np.concatenate([prev[c], table[c]])[srt] for c in prev}


def _fallback_clock(per_type, fmts, glob_t, warnings) -> str:
    """Clock for logs with no boot timestamps: GPS time of week, else a nominal record rate."""
    for t, (idx, table, cols) in per_type.items():
        if fmts[t].name == "GPS":
            for c in ("TimeMS", "Time"):
                if c in table and len(idx):
                    ms = table[c].astype(np.float64)
                    glob_t[idx] = (ms - ms[0]) / 1000.0
                    warnings.append("no boot timestamps in the log: time is GPS time of week, "
                                    "seconds since the first GPS record")
                    return "gps"
    for t, (idx, table, cols) in per_type.items():
        if fmts[t].name in ("ATT", "CTUN") and len(idx):
            glob_t[idx] = np.arange(len(idx)) / 10.0
            warnings.append(f"no timestamps and no GPS in the log: time assumes {fmts[t].name} at a nominal 10 Hz")
            return "nominal"
    return "none"


_MULT_PREFIX = {1e-1: "d", 1e-2: "c", 1e-3: "m", 1e-6: "µ", 1e-9: "n", 1.0: "", 0.0: ""}


def _fmtu_units(per_type, fmts) -> dict[int, dict[str, str]]:
    """Unit labels from FMTU/UNIT/MULT messages (labels only; values are never rescaled)."""
    by_name = {fmts[t].name: (t, tab) for t, (idx, tab, cols) in per_type.items()}
    if "FMTU" not in by_name or "UNIT" not in by_name:
        return {}
    unit = by_name["UNIT"][1]
    units = {}
    for i, lab in zip(unit.get("Id", []), unit.get("Label", [])):
        units[chr(int(i) & 0xFF)] = lab
    mults = {}
    if "MULT" in by_name:
        mt = by_name["MULT"][1]
        for i, m in zip(mt.get("Id", []), mt.get("Mult", [])):
            mults[chr(int(i) & 0xFF)] = float("%.7g" % float(m))
    fu = by_name["FMTU"][1]
    out: dict[int, dict[str, str]] = {}
    for ft, uids, mids in zip(fu.get("FmtType", []), fu.get("UnitIds", []), fu.get("MultIds", [])):
        ft = int(ft)
        if ft not in fmts:
            continue
        f = fmts[ft]
        cols = _column_names(f)
        labels = {}
        for k, c in enumerate(cols):
            u = units.get(uids[k], "") if k < len(uids) else ""
            if u and k < len(mids) and FORMAT_CHARS[f.format[k]][1] is None:
                m = mults.get(mids[k])
                if m is not None and m not in _MULT_PREFIX:
                    u = f"{m:.4g} {u}"
                elif m is not None:
                    u = _MULT_PREFIX[m] + u
            labels[c] = u
        out[ft] = labels
    return out
