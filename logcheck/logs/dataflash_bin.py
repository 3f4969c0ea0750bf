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
   points past it - unless two or more headers inside it link up by their
   lengths to that same end: then they are the real messages and the
   container's type byte was hit (BAT read as the longer MSG), and it is
   re-typed or dropped.  When the chain breaks (corruption: the end of a
   message is not a header), damaged headers are repaired from the spacing:
   a sync byte hit (up to four damaged messages in a row), a type byte hit
   (the one length that leads on without swallowing headers that lead to the
   same place, the type of that length most likely between the types before
   and after), or the message before the break itself re-typed - never one
   that ends at ``A3 95``, whose length the spacing confirms.  A position
   with neither sync byte is only taken when the types around agree with its
   type byte.  Otherwise the message with no valid successor is rejected and
   the walk resynchronises byte-wise at the next header of a known type; a
   message is only accepted when its successor is valid, which rejects
   almost all false headers in garbage.  In a log where the walk met damage,
   a message whose type follows its neighbours nowhere else, where one type
   of the same length usually sits, is taken as that type (a type byte hit
   into a type of the same length chains like an intact message).  A log cut
   at any byte keeps every whole message before the cut: the last whole
   message is followed either by the file end, by fewer than 3 bytes, or by
   a (truncated) header.
4. **Decode.**  Accepted messages are grouped by type; a column of a type
   is decoded when it is first used: its bytes are gathered for every message
   of the type with one fancy-index over a sliding-window view of the file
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

Size: about 1,700 lines, one reader: the walk over message headers, the recovery of damaged FMT
definitions and the time base share the header index and the resynchronisation rules, so they stay
in one module (each step a function of its own, none over 55 lines); the FMT-table logic is the
natural first piece to move out if it grows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import RawLog
from .formats import FORMAT_CHARS, payload_size, old_unit
from .lazy import LazyMapping
from .mapped import PageRelease, spans
from .timebase import drop_time_outliers, drop_type_spikes, fill_forward, make_monotonic, time_field

HEAD = 0x95A3  # bytes A3 95 read as little-endian uint16
FMT_TYPE = 0x80
FMT_LEN = 89

_NAME_CHARS = set(b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_")
_COL_CHARS = set(range(0x20, 0x7F))



class _Fmt:
    __slots__ = ("type", "name", "length", "format", "columns", "declared_length", "note", "dist")

    def __init__(self, type_, name, length, fmt, columns, declared_length):
        self.type = type_
        self.name = name
        self.length = length
        self.format = fmt
        self.columns = columns
        self.declared_length = declared_length
        self.note = None  # what was repaired, when the definition comes from a damaged record
        self.dist = None  # for a repair from the known layouts: characters changed (+ name penalty)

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


_CHUNK = 1 << 23  # bytes scanned per step: bounds the temporaries of the header search


def _hamming(a: str, b: str) -> int:
    """Characters that differ between ``a`` and ``b`` (a length difference counts per missing char)."""
    return sum(x != y for x, y in zip(a, b)) + abs(len(a) - len(b))


def _closest(value: str, options, limit: int):
    """The unique option within ``limit`` differences of ``value`` that is closest, else None."""
    best, best_d, tie = None, limit + 1, False
    for o in options:
        d = _hamming(value, o)
        if d < best_d:
            best, best_d, tie = o, d, False
        elif d == best_d and o != best:
            tie = True
    return None if (best is None or tie) else best


def _printable_or_none(b: bytes) -> str | None:
    return b.decode("ascii") if all(c in _COL_CHARS for c in b) else None


def repair_fmt_body(body: bytes) -> tuple[list[_Fmt], list[str]]:
    """Candidate definitions for a possibly damaged 86-byte FMT body, most likely first.

    An intact body of a known layout gives exactly what :func:`parse_fmt_body`
    gives.  Otherwise the body is cross-checked against
    :data:`~logcheck.logs.formats.KNOWN_LAYOUTS` (every layout ArduPilot wrote in
    the logs this project was checked on) and several readings are offered,
    each with a ``note`` saying what was repaired:

    * a name cut at its first invalid character, or one character from a known
      name, whose format and columns are (nearly) that name's known layout,
      takes the known name (``BAT\\x1f`` -> ``BAT``, ``EKF4`` with EKF3's layout
      -> ``EKF3``);
    * a format or columns up to 3 characters from a known layout of the name
      take the known ones (so ``Lng`` stays ``Lng``), whatever length the
      format then packs into;
    * the reading as found, and the known layouts of the name that pack into
      the declared length.

    The caller keeps the reading whose length the spacing of the messages
    confirms best.  Returns ``(candidates, reasons)``; no candidate when the
    body cannot be made into a valid definition.
    """
    from .formats import KNOWN_LAYOUTS

    if len(body) < FMT_LEN - 3:
        return [], ["truncated"]
    mtype, declared = body[0], body[1]
    if mtype == FMT_TYPE:
        return [], ["type 128 is reserved for FMT"]
    name_b, fmt_b, cols_b = _cstr(body[2:6]), _cstr(body[6:22]), _cstr(body[22:86])
    name = name_b.decode("ascii", "replace") if name_b else ""
    name_ok = bool(name_b) and all(c in _NAME_CHARS for c in name_b)
    fmt_s = fmt_b.decode("ascii", "replace")
    size = payload_size(fmt_s)
    fmt_ok = size is not None and size + 3 <= 255
    cols = _printable_or_none(cols_b)
    cols_text = cols if cols is not None else cols_b.decode("ascii", "replace")
    known = KNOWN_LAYOUTS.get(name) if name_ok else None
    if name_ok and fmt_ok and cols is not None and known is not None and (fmt_s, cols) in known:
        f = _make_fmt(mtype, name, fmt_s, cols, declared)
        return [f] + _alt_lengths(f, declared), []
    # a record that is valid as found may be a layout this table does not know: repair it only when it is
    # within 3 characters of a known one; a record that is not valid as found may be further off
    limit = 3 if (name_ok and fmt_ok and cols is not None) else 8
    options = _layout_options(name_b, name, name_ok, fmt_s, cols_text, limit)
    out = _known_layout_repairs(options, mtype, name, fmt_s, cols_text, declared)
    if name_ok and fmt_ok:
        out.extend(_as_found(mtype, name, fmt_s, cols, cols_b, declared))
    if not out:
        return [], ["not a valid FMT and no known layout matches"]
    return out, []


def _name_readings(name_b: bytes, name: str, name_ok: bool) -> tuple[str, set[str]]:
    """Shorter names a damaged FMT name may stand for.

    Returns ``(cut, prefixes)``: ``cut`` is the name up to its first character
    that cannot be in a name; ``prefixes`` are the proper prefixes of a valid
    name, since a flipped NUL terminator reads as one more character
    (``"IMU\\0"`` -> ``"IMUL"``).
    """
    cut = ""
    for ch in name_b:
        if ch not in _NAME_CHARS:
            break
        cut += chr(ch)
    prefixes = {name[:k] for k in range(1, len(name))} if name_ok else set()
    return cut, prefixes


def _name_penalty(cand: str, name: str, name_b: bytes, name_ok: bool, cut: str, prefixes: set[str]) -> int | None:
    """How far the known name ``cand`` is from the damaged name: 0 (same), 1, 2, or None (not a reading of it)."""
    if cand == name and name_ok:
        return 0
    if (cand == cut and cut != name) or cand in prefixes:
        return 1
    if len(cand) == len(name) and _hamming(cand, name) == 1:
        # one flipped character.  When it is the last of a full 4-character name and unprintable, it is as
        # likely a flipped terminator as a flipped character ("GPS\x04": GPS or GPS2), so both readings get
        # the same penalty and _fmt_table's settling step names the record only when a more certain record
        # already holds one of the two names
        return 1 if (len(name_b) == 4 and name_b[3] not in _NAME_CHARS and cand[:3] == cut) else 2
    return None


def _layout_options(name_b: bytes, name: str, name_ok: bool, fmt_s: str, cols_text: str, limit: int) -> list[tuple]:
    """Known layouts this record may be a damaged copy of, closest first.

    Each option is ``(distance + name penalty, name penalty, name, format,
    columns)``; the distance counts the format characters that differ plus
    the column characters that differ (at most 9), and only options within
    ``limit`` are kept.
    """
    from .formats import KNOWN_LAYOUTS

    cut, prefixes = _name_readings(name_b, name, name_ok)
    options = []
    for cand, layouts in KNOWN_LAYOUTS.items():
        pen = _name_penalty(cand, name, name_b, name_ok, cut, prefixes)
        if pen is None:
            continue
        for f, c in layouts:
            d = _hamming(f, fmt_s) + min(_hamming(c, cols_text), 9)
            if d <= limit:
                options.append((d + pen, pen, cand, f, c))
    options.sort(key=lambda x: (x[0], x[1]))
    return options


def _known_layout_repairs(options: list[tuple], mtype: int, name: str, fmt_s: str, cols_text: str,
                          declared: int) -> list[_Fmt]:
    """Definitions for the first eight distinct ``options`` (see :func:`_layout_options`), each noting its repair."""
    out: list[_Fmt] = []
    seen_opts = set()
    for d_tot, _pen, nm, f, c in options:
        if (nm, f, c) in seen_opts or len(seen_opts) >= 8:
            continue
        seen_opts.add((nm, f, c))
        what = []
        if nm != name:
            what.append(f"name {name!r} -> {nm!r}")
        if f != fmt_s:
            what.append(f"format {fmt_s!r} -> {f!r}")
        if c != cols_text:
            what.append("columns")
        fx = _make_fmt(mtype, nm, f, c, declared)
        fx.note = (f"damaged FMT for {nm} (type {mtype}) repaired from the known ArduPilot layout "
                   f"({', '.join(what)})")
        fx.dist = d_tot
        out.append(fx)
    return out


def _as_found(mtype: int, name: str, fmt_s: str, cols: str | None, cols_b: bytes, declared: int) -> list[_Fmt]:
    """The record read as it is (unprintable column characters as ``_``), then its layouts of the declared length."""
    cols_s = cols if cols is not None else "".join(chr(c) if c in _COL_CHARS else "_" for c in cols_b)
    f = _make_fmt(mtype, name, fmt_s, cols_s, declared)
    if cols is None:
        f.note = f"FMT for {name} (type {mtype}): unprintable column names replaced by '_'"
    return [f] + _alt_lengths(f, declared)


def _make_fmt(mtype: int, name: str, fmt_s: str, cols: str, declared: int) -> _Fmt:
    columns = cols.split(",") if cols else []
    return _Fmt(mtype, name, payload_size(fmt_s) + 3, fmt_s, columns, declared)


def _alt_lengths(f: _Fmt, declared: int) -> list[_Fmt]:
    """When ``declared`` disagrees with the packed length, the known layouts of the name that pack to it."""
    from .formats import KNOWN_LAYOUTS

    if declared == f.length:
        return []
    out = []
    for fmt_s, cols in KNOWN_LAYOUTS.get(f.name, ()):
        if payload_size(fmt_s) + 3 == declared:
            g = _make_fmt(f.type, f.name, fmt_s, cols, declared)
            g.note = f"damaged format of FMT {f.name} (type {f.type}) replaced by the known one of its declared length"
            out.append(g)
    return out


def _find_headers(buf: np.ndarray, release=None) -> np.ndarray:
    """Offsets of every ``A3 95`` pair in ``buf`` (sorted; int32 when the file allows, else int64).

    The scan goes chunk by chunk so that its temporaries stay a few MB whatever the file size.
    """
    n = len(buf)
    dt = np.int32 if n < (1 << 31) - 1 else np.int64
    if n < 2:
        return np.zeros(0, dt)
    parts = []
    for a in range(0, n - 1, _CHUNK):
        b = min(n, a + _CHUNK + 1)
        seg = buf[a:b]
        hit = (seg[:-1] == 0xA3) & (seg[1:] == 0x95)
        parts.append((np.flatnonzero(hit) + a).astype(dt))
        if release is not None:
            release(a, b - 1)
    return np.concatenate(parts) if parts else np.zeros(0, dt)


def _take(buf: np.ndarray, idx: np.ndarray, release=None) -> np.ndarray:
    """``buf[idx]`` for sorted offsets ``idx``, dropping the file pages passed over (see :func:`~logcheck.logs.mapped.spans`)."""
    if release is None:
        return buf[idx]
    out = np.empty(len(idx), buf.dtype)
    for a, b in spans(idx):
        out[a:b] = buf[idx[a:b]]
        release(int(idx[a]), int(idx[b - 1]) + 1)
    return out


def _find_byte_positions(buf: np.ndarray, value: int, offset: int, release=None) -> np.ndarray:
    """Offsets ``p`` with ``buf[p + offset] == value`` (chunked like :func:`_find_headers`)."""
    n = len(buf)
    parts = []
    for a in range(0, n, _CHUNK):
        seg = buf[a : a + _CHUNK]
        parts.append(np.flatnonzero(seg == value).astype(np.int64) + a - offset)
        if release is not None:
            release(a, a + _CHUNK)
    out = np.concatenate(parts) if parts else np.zeros(0, np.int64)
    return out[out >= 0]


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
        elif kind == "float":
            out[col] = _quiet_nans(v.astype(np.float64) if ch == "g" else np.ascontiguousarray(v))
        else:
            out[col] = np.ascontiguousarray(v)
    return out


def _quiet_nans(a: np.ndarray) -> np.ndarray:
    """``a`` with every NaN a quiet NaN.

    A damaged float field can hold a signalling NaN bit pattern. Left as it is, any later
    cast (float32 to float64) or comparison would raise NumPy's "invalid value" RuntimeWarning
    far from the reader. The values are not changed: NaN stays NaN.
    """
    with np.errstate(invalid="ignore"):
        bad = a != a
        if bad.any():
            a = a.copy() if not a.flags.writeable else a
            a[bad] = np.nan
    return a


_MAX_FMT_BODIES = 8192  # distinct FMT bodies examined (a real log has a few hundred)
_FMT_FIRST = np.zeros(256, dtype=bool)
_FMT_FIRST[list(b"ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789")] = True
_FMT_CHAR_OK = np.zeros(256, dtype=bool)
_FMT_CHAR_OK[[ord(c) for c in "abBhHiIqQfdgnNZcCeELM"]] = True


def _type_groups(hdr: np.ndarray, htype: np.ndarray):
    """(order, starts): ``hdr[order[starts[t]:starts[t+1]]]`` are the headers of type ``t``, sorted."""
    order = np.argsort(htype, kind="stable")
    starts = np.concatenate([[0], np.cumsum(np.bincount(htype, minlength=256))])
    return order, starts


def _chain_count(hdr, order, starts, t: int, length: int) -> int:
    """How many headers of type ``t`` have the *next* header exactly ``length`` bytes on.

    Requiring the very next header (not just any header) keeps a length that
    spans two messages (37 + 22 = 59 when BAT is always followed by POWR) from
    scoring like the true one.
    """
    ii = order[starts[t] : starts[t + 1]]
    ii = ii[ii + 1 < len(hdr)]
    if len(ii) == 0:
        return 0
    return int((hdr[ii + 1].astype(np.int64) - hdr[ii] == length).sum())


def _fmt_table(buf: np.ndarray, data: bytes, hdr: np.ndarray, htype: np.ndarray, warnings: list[str],
               fmt_notes: list[str], release=None, extra: np.ndarray | None = None):
    """The FMT table of a log: type -> :class:`_Fmt`, cross-checked against the spacing of the messages.

    Candidates are every ``A3 95 80`` header, every position whose type byte is
    ``0x80`` with one of the two sync bytes damaged, and every header 89 bytes
    before or after another candidate (an FMT whose own type byte was hit).
    Each body is read with :func:`repair_fmt_body`; per message type the
    definition whose length is confirmed by the most messages (a header of
    the type followed, that many bytes on, by another header) wins, ties going
    to the first intact one.  A definition no message of its type confirms is
    moved to a type that has messages but no definition when its length chains
    them there (an FMT whose Type byte was hit).  Returns ``(fmts, n_bad)``.
    """
    order, starts = _type_groups(hdr, htype)
    cand = _fmt_candidates(buf, hdr, htype, release, extra)
    records, n_bad, capped, declared_types, types_at = _read_fmt_records(data, cand, release)
    seen_order = _settle_records(records)
    if capped:
        warnings.append(f"more than {_MAX_FMT_BODIES} distinct FMT records; the rest were not examined")
    score = _SpacingScore(hdr, order, starts)
    counts = np.diff(starts)
    fmts, loose, per_type, conflicts, notes_out = _pick_definitions(seen_order, score, counts)
    _adopt_orphans(fmts, loose, per_type, score, counts, buf, types_at, declared_types, notes_out)
    _report_fmt_repairs(notes_out, conflicts, warnings, fmt_notes)
    return fmts, n_bad, cand


def _plausible_fmt(buf: np.ndarray, pos: np.ndarray, release=None) -> np.ndarray:
    """Mask of the positions ``pos`` whose body starts like an FMT's: a plausible first name or format character."""
    return _FMT_FIRST[_take(buf, pos + 5, release)] | _FMT_CHAR_OK[_take(buf, pos + 9, release)]


def _fmt_candidates(buf: np.ndarray, hdr: np.ndarray, htype: np.ndarray, release=None,
                    extra: np.ndarray | None = None) -> np.ndarray:
    """Sorted file offsets of every place an FMT record may start (see :func:`_fmt_table`)."""
    n = len(buf)
    cand = hdr[htype == FMT_TYPE].astype(np.int64)
    # type byte 0x80 intact, exactly one sync byte damaged
    p80 = _find_byte_positions(buf, FMT_TYPE, 2, release)
    p80 = p80[(p80 + FMT_LEN <= n)]
    one = np.zeros(len(p80), bool)
    for a, b in spans(p80):  # slice by slice, dropping the pages passed over
        q = p80[a:b]
        one[a:b] = (buf[q] == 0xA3) ^ (buf[q + 1] == 0x95)
        if release is not None:
            release(int(q[0]), int(q[-1]) + 2)
    cand = np.union1d(cand, p80[one])
    if extra is not None and len(extra):  # FMT records the chain walk found with a damaged header
        cand = np.union1d(cand, extra.astype(np.int64))
    # cheap vectorised look at the body: first name char and first format char must be plausible
    cand = cand[cand + FMT_LEN <= n]
    if len(cand):
        cand = cand[_plausible_fmt(buf, cand, release)]
    if len(cand) and len(cand) < 4 * _MAX_FMT_BODIES:
        cand = np.union1d(cand, _fmt_neighbours(buf, cand, release))
    return cand


def _fmt_neighbours(buf: np.ndarray, cand: np.ndarray, release=None) -> np.ndarray:
    """Offsets one FMT record before or after a candidate holding an FMT whose type byte alone was hit."""
    n = len(buf)
    nb = np.union1d(cand - FMT_LEN, cand + FMT_LEN)
    nb = nb[(nb >= 0) & (nb + FMT_LEN <= n)]
    nb = nb[((_take(buf, nb, release) == 0xA3).astype(np.int8) + (_take(buf, nb + 1, release) == 0x95)
             + (_take(buf, nb + 2, release) == FMT_TYPE)) == 2]
    if len(nb):
        nb = nb[_plausible_fmt(buf, nb, release)]
    return nb


def _read_fmt_records(data: bytes, cand: np.ndarray, release=None):
    """Read the body at every candidate offset with :func:`repair_fmt_body` (each distinct body once).

    Returns ``(records, n_bad, capped, declared_types, types_at)``: ``records``
    lists ``(position, definitions, header intact)`` of the bodies that gave a
    definition, ``n_bad`` counts those that gave none, ``capped`` says that
    more than ``_MAX_FMT_BODIES`` distinct bodies were met, ``declared_types``
    holds the Type byte of every body that looks like a real FMT record (valid
    or not) and ``types_at`` the Type byte at each position examined.
    """
    by_body: dict[bytes, tuple[list[_Fmt], list[str]]] = {}
    n_bad = 0
    capped = False
    declared_types: set[int] = set()
    types_at: dict[int, int] = {}
    records = []
    done = 0  # the bodies before this offset have been read and their pages dropped
    for p in cand.tolist():
        if release is not None and p - done > _CHUNK:
            release(done, p)
            done = p
        body = data[p + 3 : p + FMT_LEN]
        got = by_body.get(body)
        if got is None:
            if len(by_body) >= _MAX_FMT_BODIES:
                capped = True
                continue
            got = repair_fmt_body(body)
            by_body[body] = got
        if all(c in _NAME_CHARS for c in body[2:4]):  # looks like a real FMT record, not garbage
            declared_types.add(body[0])
        types_at[p] = body[0]
        defs, _why = got
        if not defs:
            n_bad += 1
            continue
        records.append((p, defs, data[p : p + 3] == b"\xa3\x95\x80"))
    return records, n_bad, capped, declared_types, types_at


def _certainty(rec) -> int:
    """0 for an intact record read as found, else 1 + how far its most likely repair is (smaller: more certain)."""
    d0 = rec[1][0]
    return 0 if (d0.note is None and rec[2]) else 1 + (d0.dist if d0.dist is not None else 0)


def _settle_records(records: list) -> list[tuple[int, _Fmt, tuple[int, int], list[str]]]:
    """Keep, per record, the readings that agree with the more certain records: one name, one type.

    Records are settled from the most certain (intact) to the least (most
    repaired): a repair never gives a name that a more certain record already
    gave to another type, and among the repairs of a record only the closest
    survive - when they disagree on the name, none does.  Returns, in file
    order, ``(position, definition, (-rank, header intact), notes)`` for every
    reading kept, rank 0 being the most likely reading of its record.
    """
    taken: dict[str, int] = {}
    settled: dict[int, list[_Fmt]] = {}
    for k in sorted(range(len(records)), key=lambda i: _certainty(records[i])):
        p, defs, hdr_ok = records[k]
        rep = [d for d in defs if d.dist is not None and taken.get(d.name, d.type) == d.type]
        if rep:
            best_d = min(d.dist for d in rep)
            rep = [d for d in rep if d.dist == best_d]
            if len({d.name for d in rep}) > 1 or len({d.key() for d in rep}) > 1:
                rep = []
        defs = rep[:1] + [d for d in defs if d.dist is None]
        settled[k] = defs
        if defs:
            taken.setdefault(defs[0].name, defs[0].type)
    seen_order = []
    for k, (p, _defs, hdr_ok) in enumerate(records):
        for rank, d in enumerate(settled[k]):
            seen_order.append((p, d, (-rank, int(hdr_ok)), [d.note] if d.note else []))
    return seen_order


class _SpacingScore:
    """``score(t, length)``: :func:`_chain_count` of type ``t`` at ``length``, each pair counted once."""

    def __init__(self, hdr: np.ndarray, order: np.ndarray, starts: np.ndarray):
        self._hdr, self._order, self._starts = hdr, order, starts
        self._cache: dict[tuple[int, int], int] = {}

    def __call__(self, t: int, length: int) -> int:
        key = (t, length)
        if key not in self._cache:
            self._cache[key] = _chain_count(self._hdr, self._order, self._starts, t, length)
        return self._cache[key]


def _pick_definitions(seen_order: list, score: _SpacingScore, counts: np.ndarray):
    """Per type, the reading the spacing of the messages confirms best.

    Returns ``(fmts, loose, per_type, conflicts, notes)``: the table (with the
    FMT of FMT), the definitions no message confirms as ``(definition, notes,
    position)`` (candidates for a type whose Type byte was hit; ``"unused"``
    marks one of a type with fewer than 10 messages), every type's scored
    options (best first), how many types had conflicting definitions, and the
    repair notes of the definitions kept.
    """
    per_type: dict[int, list] = {}
    for k, (p, d, intact, notes) in enumerate(seen_order):
        per_type.setdefault(d.type, []).append((score(d.type, d.length), intact, -k, d, notes))
    fmts: dict[int, _Fmt] = {FMT_TYPE: _FMT_OF_FMT}
    loose: list[tuple[_Fmt, list[str], int]] = []
    conflicts = 0
    notes_out: list[str] = []
    for t, opts in per_type.items():
        opts.sort(key=lambda x: (x[0], x[1], x[2]), reverse=True)
        best = opts[0]
        fmts[t] = best[3]
        notes_out.extend(best[4])
        if best[3].declared_length != best[3].length:
            notes_out.append(f"FMT for {best[3].name} (type {t}) declares length {best[3].declared_length} but "
                             f"its format '{best[3].format}' packs into {best[3].length} bytes; using {best[3].length}")
        keys = {o[3].key() for o in opts}
        if len(keys) > 1:
            conflicts += 1
            for o in opts[1:]:
                if o[0] == 0 and o[3].key() != best[3].key():
                    loose.append((o[3], o[4], seen_order[-o[2]][0]))
        if best[0] == 0:
            # no message of its type confirms it: its Type byte may be damaged (a definition of a type
            # with no messages at all is also normal; such a one only moves to a type whose own FMT
            # record is nowhere in the file, see _adopt_orphans)
            loose.append((best[3], best[4] + ([] if counts[t] >= 10 else ["unused"]), seen_order[-best[2]][0]))
    return fmts, loose, per_type, conflicts, notes_out


def _type_evidence(buf: np.ndarray, types_at: dict[int, int], p: int, o: int, own: int) -> tuple[int, int, int]:
    """How well the FMT record at ``p`` fits type ``o`` rather than its declared type ``own``.

    Returns ``(follows, -distance, better)``: whether the message right after
    the record is of type ``o`` (4.x writes an FMT just before the first
    message of its type), minus how far ``o`` is from the types of the
    records beside it in an FMT block, and whether either says ``o`` fits
    better than ``own``.
    """
    n = len(buf)
    nxt = p + FMT_LEN
    follows = nxt + 3 <= n and buf[nxt] == 0xA3 and buf[nxt + 1] == 0x95 and buf[nxt + 2] == o
    near = [types_at[q] for q in (p - FMT_LEN, p + FMT_LEN) if q in types_at]

    def fit(t):
        return min(abs(t - x) for x in near) if near else 999

    return (int(follows), -fit(o), int(follows or fit(o) < fit(own)))


def _orphan_match(o: int, loose: list, score: _SpacingScore, counts: np.ndarray, buf: np.ndarray,
                  types_at: dict[int, int], declared_types: set[int]):
    """The loose definition whose length chains the messages of type ``o``: ``(score, definition, notes)``, or None.

    None too when two definitions of different names fit equally well.
    """
    ranked = []
    for f, nts, pos in loose:
        ev = _type_evidence(buf, types_at, pos, o, f.type) if pos >= 0 else (0, -999, 0)
        if "unused" in nts and (o in declared_types or ev[2] == 0):
            # a definition of a type without messages is normal; it moves only when the orphan's own
            # record is nowhere and the record's place in the file says it belongs to the orphan
            continue
        sc = score(o, f.length)
        # a real type has many messages that chain; stray headers made by flipped type bytes do not
        if counts[o] >= 10 and sc >= 0.7 * counts[o]:
            ranked.append((sc, ev, f, nts))
    ranked.sort(key=lambda x: (x[0], x[1]), reverse=True)
    if ranked and (len(ranked) == 1 or ranked[0][:2] != ranked[1][:2] or ranked[0][2].name == ranked[1][2].name):
        return (ranked[0][0], ranked[0][2], ranked[0][3])
    return None


def _adopt_orphans(fmts: dict[int, _Fmt], loose: list, per_type: dict[int, list], score: _SpacingScore,
                   counts: np.ndarray, buf: np.ndarray, types_at: dict[int, int], declared_types: set[int],
                   notes_out: list[str]) -> None:
    """Give orphan types (messages that chain, no definition or a poorly confirmed one) a loose definition.

    ``fmts`` and ``notes_out`` are updated in place: an adopted definition
    leaves its declared type for the orphan's, with a note saying so.
    """
    used_names = {f.name for t, f in fmts.items() if not any(f is lf for lf, _, _ in loose)}
    best_score = {t: opts[0][0] for t, opts in per_type.items()}
    orphans = [t for t in np.flatnonzero(counts >= 10).tolist()
               if t not in fmts or (t != FMT_TYPE and best_score.get(t, 0) < 0.3 * counts[t])]
    for o in orphans:
        best = _orphan_match(o, loose, score, counts, buf, types_at, declared_types)
        if best is None or best[1].name in used_names:
            continue
        f = best[1]
        old_t = f.type
        if fmts.get(old_t) is f:
            del fmts[old_t]
        prev = fmts.get(o)
        if prev is not None and not any(prev is lf for lf, _, _ in loose):
            loose.append((prev, [], -1))
        fmts[o] = _Fmt(o, f.name, f.length, f.format, f.columns, f.declared_length)
        used_names.add(f.name)
        loose[:] = [(lf, x, q) for lf, x, q in loose if lf is not f]
        notes_out.extend(x for x in best[2] if x != "unused")
        notes_out.append(f"FMT for {f.name} declares type {old_t} but its messages are type {o} "
                         "(damaged Type byte; the spacing of the messages shows it)")


def _report_fmt_repairs(notes_out: list[str], conflicts: int, warnings: list[str], fmt_notes: list[str]) -> None:
    """Warn of the FMT repairs (one summary line when there are more than three) and of conflicting definitions."""
    notes_out = list(dict.fromkeys(notes_out))
    if len(notes_out) > 3:
        repaired = sorted({w.split("FMT for ")[-1].split(" ")[0] for w in notes_out if "FMT for " in w})
        shown = ", ".join(repaired[:12]) + (", ..." if len(repaired) > 12 else "")
        warnings.append(f"{len(notes_out)} damaged FMT record(s) repaired (known ArduPilot layouts and the "
                        f"spacing of the messages): {shown}")
    else:
        warnings.extend(notes_out)
    fmt_notes[:] = notes_out
    if conflicts:
        warnings.append(f"{conflicts} message type(s) with conflicting FMT definitions; kept the one the spacing "
                        "of the messages confirms")


def _walk(buf: np.ndarray, hdr: np.ndarray, htype: np.ndarray, lens: np.ndarray, n: int, release=None):
    """Follow the chain of messages; returns (positions, types, n_repaired) of the accepted messages.

    A message is accepted when the byte after it starts another message.  At a
    break (the next bytes are not the header of a known type) three repairs are
    tried before resynchronising: (1) a damaged sync byte (``A3``/``95``) with a
    type whose length leads to another header (or to another header with a
    sync byte hit, repaired in turn); (2) a damaged type byte with a sync byte
    intact, the type taken from the lengths that lead to another header (see
    :meth:`_Chain.guess_type`); (3) the message itself re-typed the same way,
    unless it ends at ``A3 95``.  Otherwise the walk resumes at the next header
    whose own successor is valid, which is the next intact message.  In a log
    that showed damage, :func:`_retype_by_neighbours` then re-types the messages
    whose type is a one-off between their neighbours.  ``release`` (see
    :class:`~logcheck.logs.mapped.PageRelease`) drops the file pages the
    successor checks touched.
    """
    # positions and indices are int32 when the file allows (memory: a few bytes per message)
    it = np.int32 if n < (1 << 31) - 300 else np.int64
    known = lens[htype] > 0
    npos = hdr[known].astype(it)
    ntyp = htype[known]
    del known
    if len(npos) == 0:
        return np.zeros(0, it), np.zeros(0, np.uint8), 0
    chain = _Chain(buf, npos, ntyp, htype, lens, n, release)
    del npos, ntyp  # the chain owns them now, and lets them go once the accepted ones are gathered
    ranges, extra_p, extra_t = chain.follow()
    apos, atyp, n_repaired = chain.accepted(ranges, extra_p, extra_t)
    if chain.damaged:  # only a log that shows damage is suspected of type bytes hit into a type of the same length
        n_repaired += _retype_by_neighbours(apos, atyp, lens, chain.follow_counts)
    return apos, atyp, n_repaired


_NEIGHBOUR_SUPPORT = 10  # times a type must sit after one type and before another to be "what sits there"


def _retype_by_neighbours(apos: np.ndarray, atyp: np.ndarray, lens: np.ndarray, follow: np.ndarray) -> int:
    """Re-type, in place, the accepted messages whose type is a one-off between their neighbours; returns how many.

    A type byte hit into another type of the same length (POWR 0x8c -> UBX1
    0x96, both 22 bytes) chains like an intact message: the spacing cannot
    tell.  The order of the messages can.  A message of type ``t`` linked by
    the lengths to the message ``a`` before it and ``b`` after it, where ``t``
    follows ``a`` and ``b`` follows ``t`` nowhere else in the chain, is taken as
    the one type ``u`` of the same length that follows ``a`` and is followed by
    ``b`` at least :data:`_NEIGHBOUR_SUPPORT` times each.  The caller does this
    only in a log whose walk met damage: in an intact log a rare message
    between unusual neighbours is what was logged.
    """
    same = (lens[:, None] == lens[None, :]) & (lens[:, None] > 0)
    np.fill_diagonal(same, False)
    has_alt = same.any(axis=1)
    lone = []
    for c in range(1, len(atyp) - 1, _STEP):  # chunked: a few temporaries of _STEP entries each
        a, t, b = atyp[c - 1 : c - 1 + _STEP], atyp[c : c + _STEP], atyp[c + 1 : c + 1 + _STEP]
        w = min(len(a), len(t), len(b))
        a, t, b = a[:w], t[:w], b[:w]
        hit = np.flatnonzero(has_alt[t] & (follow[a, t] <= 1) & (follow[t, b] <= 1))
        pa, pt, pb = (apos[c + hit + d].astype(np.int64) for d in (-1, 0, 1))
        linked = (pa + lens[a[hit]] == pt) & (pt + lens[t[hit]] == pb)
        lone.extend((hit[linked] + c).tolist())
    n = 0
    for i in lone:
        alts = np.flatnonzero(same[atyp[i]])
        sup = np.minimum(follow[atyp[i - 1], alts], follow[alts, atyp[i + 1]])
        best = int(sup.max())
        if best >= _NEIGHBOUR_SUPPORT and int((sup == best).sum()) == 1:
            atyp[i] = alts[int(np.argmax(sup))]
            n += 1
    return n


_STEP = 1 << 20  # entries per chunk of the chain's whole-array passes (no int64 temporary of every header)


def _find(a: np.ndarray, v) -> int:
    """``np.searchsorted(a, v)`` for one integer ``v``.

    NumPy 2 promotes ``a`` to int64 (a copy of the whole array) when an int32 array is searched for a Python
    int: 0.4 ms a call on 1M entries, most of the time of reading header-like garbage.  ``v`` is given in
    ``a``'s own dtype when it fits (then no copy; the result is the same), else searched as it is.
    """
    bounds = _INT_BOUNDS.get(a.dtype)  # (np.iinfo per call costs more than the search itself)
    if bounds is not None and bounds[0] <= v <= bounds[1]:
        return int(a.searchsorted(a.dtype.type(v)))
    return int(np.searchsorted(a, v))


_INT_BOUNDS = {np.dtype(t): (int(np.iinfo(t).min), int(np.iinfo(t).max)) for t in (np.int32, np.int64)}


def _chain_links(npos: np.ndarray, ntyp: np.ndarray, lens: np.ndarray, n: int):
    """Where each header of a known type leads.

    Returns ``(nend, j, succ_ok, at_end, adjacent)``: the end of each message,
    the index of the first header at or after that end, whether that header
    starts exactly at the end, whether the message ends the file (fewer than 3
    bytes after it), and whether its successor is the very next header.
    """
    it = npos.dtype
    N = len(npos)
    step = _STEP
    nend = npos + lens.astype(it)[ntyp]
    j = np.empty(N, it)
    for a in range(0, N, step):
        j[a : a + step] = np.searchsorted(npos, nend[a : a + step])
    succ_ok = np.zeros(N, bool)
    for a in range(0, N, step):
        jc = np.minimum(j[a : a + step], N - 1)
        succ_ok[a : a + step] = (j[a : a + step] < N) & (npos[jc] == nend[a : a + step])
    del jc
    at_end = (nend <= n) & (nend > n - 3)
    adjacent = succ_ok.copy()
    for a in range(0, N, step):
        adjacent[a : a + step] &= j[a : a + step] == np.arange(a + 1, a + 1 + len(j[a : a + step]), dtype=it)
    return nend, j, succ_ok, at_end, adjacent


def _resume_points(buf: np.ndarray, nend: np.ndarray, j: np.ndarray, succ_ok: np.ndarray, at_end: np.ndarray,
                   common_undefined: np.ndarray, n: int, release=None) -> np.ndarray:
    """Indices of the headers a resynchronisation may resume at: those whose successor, and its successor, are valid.

    One valid successor happens by chance every few headers in header-like
    garbage; two in a row rarely do.  A header of a type the log uses often
    but defines nowhere (``common_undefined``) counts as a valid successor.
    """
    N = len(nend)
    step = _STEP
    valid = succ_ok | at_end
    odd = np.flatnonzero(~succ_ok & ~at_end & (nend + 3 <= n))
    if len(odd):
        undef_next = np.zeros(N, bool)
        ec = nend[odd].astype(np.int64)  # ends of messages, in file order (nearly sorted)
        undef_next[odd] = ((_take(buf, ec, release) == 0xA3) & (_take(buf, ec + 1, release) == 0x95)
                           & common_undefined[_take(buf, ec + 2, release)])
        valid |= undef_next
        del ec
    else:
        undef_next = None
    strong = valid.copy()
    for a in range(0, N, step):
        jj = np.minimum(j[a : a + step], N - 1)
        strong[a : a + step] = (succ_ok[a : a + step] & valid[jj]) | at_end[a : a + step]
    if undef_next is not None:
        strong |= undef_next
    return np.flatnonzero(strong).astype(nend.dtype)


def _follow_counts(ntyp: np.ndarray, adjacent: np.ndarray) -> np.ndarray:
    """``(256, 256)`` counts of type ``b`` right after type ``a`` in the intact chain (to guess a damaged type)."""
    N = len(ntyp)
    step = _STEP
    follow = np.zeros(65536, np.int64)
    for a in range(0, N - 1, step):  # chunked: bincount works on an intp copy of what it counts
        b = min(N - 1, a + step)
        follow += np.bincount((ntyp[a:b].astype(np.uint16) * 256 + ntyp[a + 1 : b + 1])[adjacent[a:b]],
                              minlength=65536)
    return follow.reshape(256, 256)


class _Chain:
    """The headers of known types of one log and the links between them, walked by :meth:`follow`.

    ``npos``/``ntyp`` are the offsets and types of those headers (file order).
    The per-header arrays are dropped by :meth:`accepted`, so that they are
    gone before the accepted messages are gathered.
    """

    def __init__(self, buf: np.ndarray, npos: np.ndarray, ntyp: np.ndarray, htype: np.ndarray, lens: np.ndarray,
                 n: int, release=None):
        self.buf, self.npos, self.ntyp, self.lens, self.n = buf, npos, ntyp, lens, n
        self.nend, self.j, self.succ_ok, self.at_end, self.adjacent = _chain_links(npos, ntyp, lens, n)
        self.brk_idx = np.flatnonzero(~self.adjacent).astype(npos.dtype)
        # a type byte without definition that is common in the file is an undefined type (its FMT lost), not
        # damage: its messages are never re-typed as some other type
        self.common_undefined = (np.bincount(htype, minlength=256) >= 10) & (lens == 0)
        self.starts_ok = _resume_points(buf, self.nend, self.j, self.succ_ok, self.at_end, self.common_undefined,
                                        n, release)
        self.follow_counts = _follow_counts(ntyp, self.adjacent)  # which type usually follows which
        self.follow_rows = self.follow_counts.sum(axis=1)
        self.type_len = np.flatnonzero(lens > 0)
        self.dist_lens = np.unique(lens[self.type_len])

    def node_at(self, p: int) -> int:
        """Index of the header at offset ``p``, or -1."""
        i = _find(self.npos, p)
        return i if i < len(self.npos) and self.npos[i] == p else -1

    def resume(self, i: int) -> int:
        """The first resumption point (see :func:`_resume_points`) at or after header ``i``; N when none."""
        starts_ok = self.starts_ok
        r = _find(starts_ok, i)
        return int(starts_ok[r]) if r < len(starts_ok) else len(self.npos)

    def nodes_at(self, q: np.ndarray) -> np.ndarray:
        """Mask of the offsets ``q`` (int64) that hold a header of a known type."""
        npos = self.npos
        jj = np.minimum(np.searchsorted(npos, q.astype(npos.dtype)), len(npos) - 1)
        return npos[jj] == q

    def damaged_ends(self, q: np.ndarray) -> np.ndarray:
        """Per offset of ``q`` (int64): where a message with one sync byte hit, starting there, ends; else -1.

        The type byte must be a known type whose length leads to a header of a known type or to the end
        of the file.  Exactly one sync byte: with neither, nothing says a header was ever there.
        """
        buf, n, lens = self.buf, self.n, self.lens
        out = np.full(len(q), -1, np.int64)
        ok = np.flatnonzero(q + 3 <= n)
        if len(ok):
            s = q[ok]
            ln = lens[buf[s + 2]]
            end = s + ln
            good = ((buf[s] == 0xA3) ^ (buf[s + 1] == 0x95)) & (ln > 0) & (end <= n)
            good &= (n - end < 3) | self.nodes_at(end)
            out[ok[good]] = end[good]
        return out

    def guess_type(self, p: int, prev_t: int):
        """(type, next position) for a message at ``p`` whose type byte is doubtful, or None.

        A length is a reading when it leads to a header, unless the message it
        would make swallows headers that link up to that same place: those are
        the real messages, and the length spans several (31 + 31 = 62 over two
        PARMs).  At most one such length may be left.  A length that leads to a
        header with one sync byte hit whose own length leads on is a reading too
        (two damaged messages in a row; the caller repairs the second): it
        competes with the one leading straight to a header (16 + 59 = 75: an
        RFND and a CTUN whose sync byte was hit, or an MSG), and the reading
        whose types usually follow one another wins (:meth:`type_of_length`).
        """
        npos, dl = self.npos, self.dist_lens
        nxt = p + dl
        direct = self.nodes_at(nxt)
        if direct.any():
            at = np.flatnonzero(direct)
            inner = np.maximum(np.searchsorted(npos, nxt[at].astype(npos.dtype)) - 1, 0)  # last header before
            direct[at[(npos[inner] > p) & (self.nend[inner] == nxt[at])]] = False
        if direct.sum() > 1:
            return None
        via = dl[self.damaged_ends(nxt) >= 0]
        if len(via) == 0:
            got = self.type_of_length(int(dl[direct][0]), p, prev_t) if direct.any() else None
            return None if got is None else got[:2]
        readings = [r for r in (self.type_of_length(int(x), p, prev_t) for x in dl[direct].tolist() + via.tolist())
                    if r is not None]
        readings.sort(key=lambda r: r[2], reverse=True)
        if not readings or (len(readings) > 1 and readings[1][2] >= readings[0][2]):
            return None
        return readings[0][:2]

    def type_of_length(self, length: int, p: int, prev_t: int):
        """``(type, p + length, score)``: the type of that length most likely between ``prev_t`` and the type
        after it (the type byte at ``p + length``), or None when two are equally likely or none ever follows
        ``prev_t``.

        The score of a type ``c`` is ``follow[prev_t, c] * P(next | c)``, the
        second factor estimated from the chain as ``(follow[c, next] + 1) /
        (messages of c followed by any type + 256)``: a type often seen after
        ``prev_t`` but never before the type that comes next scores low.
        """
        lens, type_len, follow = self.lens, self.type_len, self.follow_counts
        cands = type_len[lens[type_len] == length]
        q = p + length
        f = follow[prev_t, cands].astype(np.float64)
        if q + 3 <= self.n:
            f *= (follow[cands, int(self.buf[q + 2])] + 1.0) / (self.follow_rows[cands] + 256.0)
        if len(cands) > 1 and (f.max() == 0 or (f == f.max()).sum() > 1):
            return None
        i = int(np.argmax(f))
        return int(cands[i]), q, float(f[i])

    def agrees(self, prev_t: int, t: int, q: int) -> bool:
        """Whether type ``t`` has been seen after ``prev_t`` and before the type byte at ``q`` (if any)."""
        follow = self.follow_counts
        return bool(follow[prev_t, t] > 0 and (q + 3 > self.n or follow[t, int(self.buf[q + 2])] > 0))

    def repair_after(self, e: int, prev_t: int):
        """Recover up to four damaged messages from ``e`` on, one after another.

        Returns ``(chain, fixed)``: ``chain`` lists ``(offset, type)`` of the
        messages recovered, ``fixed`` is where the intact chain (or the file's
        end) is reached again, None when it is not.  A message with one sync
        byte hit keeps its type byte when that type's length leads to a header,
        intact or itself with one sync byte hit and leading on (then repaired
        next); else its type is guessed (:meth:`guess_type`).
        """
        buf, lens, n = self.buf, self.lens, self.n
        chain = []
        pos, pt = e, prev_t
        for _ in range(4):
            if pos + 3 > n:
                break
            t = int(buf[pos + 2])
            sync = int(buf[pos] == 0xA3) + int(buf[pos + 1] == 0x95)
            got = None
            if lens[t] > 0 and sync < 2:
                nx = pos + int(lens[t])
                leads = nx <= n and (n - nx < 3 or self.node_at(nx) >= 0
                                     or (sync == 1 and self.damaged_ends(np.array([nx], np.int64))[0] >= 0))
                # with neither sync byte, nothing but the type byte says a message starts here (it may be the
                # byte after a misread message's wrong end): the types around must agree with it
                if leads and (sync == 1 or self.agrees(pt, t, nx)):
                    got = (t, nx)
            if got is None and sync >= 1 and not self.common_undefined[t]:
                got = self.guess_type(pos, pt)
            if got is None:
                break
            chain.append((pos, got[0]))
            pos, pt = got[1], got[0]
            if n - pos < 3 or self.node_at(pos) >= 0:
                return chain, pos
        return chain, None

    def repair(self, k: int, m: int, e: int, may_retype: bool, ranges: list, extra_p: list, extra_t: list):
        """Try to repair the break after message ``m`` (run from ``k``; the message ends at ``e``).

        First the messages from ``e`` on (:meth:`repair_after`), else, when
        ``may_retype``, message ``m`` itself with another type (and the damaged
        message its new length leads to, if any).  The accepted run goes to
        ``ranges`` and the repaired messages to ``extra_p``/``extra_t``.
        Returns where the chain goes on (None: no repair).
        """
        npos, ntyp = self.npos, self.ntyp
        prev_t = int(ntyp[m])
        chain, fixed = self.repair_after(e, prev_t)
        if fixed is None and may_retype:  # the message itself may carry a damaged type byte
            # the type before is that of the header before m (m > 0): the previous message, or close to it
            got = self.guess_type(int(npos[m]), int(ntyp[m - 1]))
            if got is not None and got[0] != prev_t:
                chain, fixed = [], got[1]
                if self.n - fixed >= 3 and self.node_at(fixed) < 0:  # it leads to a message with a sync byte hit
                    chain, fixed = self.repair_after(fixed, got[0])
                if fixed is not None:
                    m -= 1
                    chain = [(int(npos[m + 1]), got[0])] + chain
        if fixed is None:
            return None
        if m >= k:
            ranges.append((k, m))
        for cp, ct in chain:
            extra_p.append(cp)
            extra_t.append(ct)
        return fixed

    def may_repair(self) -> bool:
        """Repairs are tried while they mostly succeed (a damaged log); in garbage they mostly fail, and after a
        first 500 attempts they stop, which bounds the time spent on header-like garbage."""
        return self.repairs < self.max_repairs and (self.attempts < 500 or self.repairs >= 0.5 * self.attempts)

    def follow(self):
        """Walk the chain from the first resumption point; returns ``(ranges, extra_p, extra_t)``.

        ``ranges`` are the runs ``(first, last)`` of accepted headers (indices,
        inclusive); ``extra_p``/``extra_t`` the offsets and types of the
        messages recovered by repairs.  ``damaged`` counts the places where the
        chain showed damage.
        """
        N = len(self.npos)
        self.max_repairs = 1000 + N // 20
        self.repairs = self.attempts = self.damaged = 0
        ranges: list[tuple[int, int]] = []
        extra_p: list[int] = []
        extra_t: list[int] = []
        brk_idx, succ_ok = self.brk_idx, self.succ_ok
        k = int(self.starts_ok[0]) if len(self.starts_ok) else N
        while k < N:
            m = int(brk_idx[_find(brk_idx, k)])
            if succ_ok[m]:
                k = self.jump(k, m, ranges, extra_p, extra_t)
            else:
                k = self.at_break(k, m, ranges, extra_p, extra_t)
        return ranges, extra_p, extra_t

    def jump(self, k: int, m: int, ranges: list, extra_p: list, extra_t: list) -> int:
        """Go on after message ``m``, whose end is a header but not the next one; returns the next header's index.

        The headers in between are inside ``m``: false headers in its payload,
        which are stepped over - unless two or more of them link up by their
        lengths, one after another, the last ending where ``m`` ends.  Those are
        real messages (a false header in a payload leading exactly to another
        is a chance of one in 65536), and ``m``'s type byte was hit into a type
        as long as they together with ``m``: ``m`` is no message of that type.
        It is re-typed when a length that leads to the first of them is one
        reading (:meth:`guess_type`), else dropped; the walk goes on inside.
        """
        jm = int(self.j[m])
        if jm - m >= 3:
            b = _find(self.brk_idx, m + 1)
            if b >= len(self.brk_idx) or int(self.brk_idx[b]) >= jm:
                self.damaged += 1
                if m > k:
                    ranges.append((k, m - 1))
                if self.may_repair():
                    self.attempts += 1
                    got = self.guess_type(int(self.npos[m]), int(self.ntyp[m - 1]) if m > 0 else 0)
                    if got is not None and got[1] == int(self.npos[m + 1]):
                        extra_p.append(int(self.npos[m]))
                        extra_t.append(got[0])
                        self.repairs += 1
                return m + 1
        ranges.append((k, m))
        return jm

    def at_break(self, k: int, m: int, ranges: list, extra_p: list, extra_t: list) -> int:
        """Handle the break after message ``m`` (run from ``k``): its end is no header of a known type.

        Repairs are tried (:meth:`repair`); otherwise the walk resynchronises.
        Returns the index of the header the walk goes on at (N: done).
        """
        buf, n, N = self.buf, self.n, len(self.npos)
        e = int(self.nend[m])
        if e > n:  # the last message is cut
            if m > k:
                ranges.append((k, m - 1))
            return N
        if self.at_end[m]:
            ranges.append((k, m))
            return N
        hdr_at_e = e + 3 <= n and buf[e] == 0xA3 and buf[e + 1] == 0x95
        if hdr_at_e and self.common_undefined[buf[e + 2]]:
            # followed by a message of a type the log does not define: keep this one, skip the undefined ones
            ranges.append((k, m))
            return self.resume(m + 1)
        self.damaged += 1
        if e + 3 <= n and self.may_repair():
            self.attempts += 1
            # a message that ends where A3 95 starts has its length confirmed by the spacing: the damage is in
            # the next message's type byte, and this one is not re-typed
            may_retype = m > 0 and not hdr_at_e and self.may_repair()
            fixed = self.repair(k, m, e, may_retype, ranges, extra_p, extra_t)
            if fixed is not None:
                self.repairs += 1  # repairs that worked, however many messages each recovered
                if n - fixed < 3:
                    return N
                k = self.node_at(fixed)
                return k if k >= 0 else self.resume(_find(self.npos, fixed))  # an undefined type follows
        if hdr_at_e:
            ranges.append((k, m))  # the next header is intact but of no defined type: this message is whole
        elif m > k:
            ranges.append((k, m - 1))
        return self.resume(m + 1)

    def accepted(self, ranges: list, extra_p: list, extra_t: list):
        """``(positions, types, n_repaired)`` of the accepted messages; drops the chain's arrays first."""
        N = len(self.npos)
        accepted = np.zeros(N + 1, dtype=np.int32)
        if ranges:
            r = np.array(ranges, dtype=np.int64)
            np.add.at(accepted, r[:, 0], 1)
            np.add.at(accepted, r[:, 1] + 1, -1)
        np.cumsum(accepted, out=accepted)  # in place: no int64 array of every header
        acc = accepted[:-1] > 0
        del accepted
        self.nend = self.j = self.succ_ok = self.at_end = self.adjacent = self.brk_idx = self.starts_ok = None
        npos, ntyp = self.npos, self.ntyp
        self.npos = self.ntyp = None
        apos = npos[acc]
        atyp = ntyp[acc]
        del npos, ntyp, acc
        if extra_p:
            apos = np.concatenate([apos, np.asarray(extra_p, apos.dtype)])
            atyp = np.concatenate([atyp, np.asarray(extra_t, np.uint8)])
            o = np.argsort(apos, kind="stable")
            apos, atyp = apos[o], atyp[o]
            keep = np.concatenate([[True], apos[1:] != apos[:-1]])
            apos, atyp = apos[keep], atyp[keep]
        return apos, atyp, len(extra_p)


def _gather_rows(buf: np.ndarray, pos: np.ndarray, offset: int, width: int, release=None) -> np.ndarray:
    """``(len(pos), width)`` uint8 rows ``buf[p + offset : p + offset + width]`` (a copy).

    ``pos`` is sorted; with ``release`` the file pages passed over are dropped chunk by chunk, so a type
    spread over the whole file never makes the whole file resident.
    """
    if width <= 0 or len(pos) == 0 or len(buf) < width + offset:
        return np.zeros((len(pos), max(width, 0)), np.uint8)
    win = np.lib.stride_tricks.sliding_window_view(buf[offset:], width)
    if release is None:
        return win[pos]
    out = np.empty((len(pos), width), np.uint8)
    for a, b in spans(pos):
        out[a:b] = win[pos[a:b]]
        release(int(pos[a]) + offset, int(pos[b - 1]) + offset + width)
    return out


def _decode_column(buf: np.ndarray, pos: np.ndarray, f: _Fmt, cols: list[str], col: str,
                   release=None) -> np.ndarray:
    """One column of the messages of one type at file offsets ``pos`` (scaled like :func:`decode_rows`)."""
    from .formats import FORMAT_SIZES

    off = 0
    for ch, c in zip(f.format, cols):
        if c == col:
            one = _Fmt(f.type, f.name, FORMAT_SIZES[ch] + 3, ch, [col], FORMAT_SIZES[ch] + 3)
            return decode_rows(_gather_rows(buf, pos, 3 + off, FORMAT_SIZES[ch], release), one, [col])[col]
        off += FORMAT_SIZES[ch]
    raise KeyError(col)


class _LazyTable(LazyMapping):
    """One message type's table: each column is gathered and decoded from the log when first asked for.

    ``tidy`` uses three to six of a type's ten to twenty columns (the gyros of
    IMU, the angles of ATT); decoding only those keeps the columns nobody reads
    out of memory.  Decoded columns are kept, so a column is decoded once.
    Keys are the type's columns in format order, then ``time_s``.
    """

    def __init__(self, owner: _LazyTables, name: str):
        self._owner, self._name = owner, name
        cols = owner.columns(name) + ["time_s"]
        super().__init__(cols, set(cols))

    def _load(self, col: str) -> np.ndarray:
        return self._owner.column(self._name, col, self._got)


class _LazyTables(LazyMapping):
    """``RawLog.tables`` of a DataFlash log: tables (and their columns) are decoded when first used.

    The time base of every message is built at read time, but only a type
    whose times are not exactly its own timestamps ``TimeUS * 1e-6`` (or
    ``TimeMS * 1e-3``) keeps them as an array: one with messages whose
    timestamps were dropped, filled or shifted (reboots).  The others recompute
    ``time_s`` from their time column when it is asked for, with the same
    expression, so the values are the same bits.  ``info`` and ``analyze``
    touch a dozen types of a log's fifty to two hundred, which keeps the
    memory of a read close to what is used rather than to the size of the file.
    """

    def __init__(self, buf: np.ndarray, release: PageRelease):
        self._buf = buf
        self._release = release
        self._parts: dict[str, list[tuple[_Fmt, list[str], np.ndarray]]] = {}
        super().__init__(self._parts)
        self._time: dict[str, np.ndarray | tuple[str, float]] = {}
        self._order: dict[str, np.ndarray] = {}

    def add(self, name: str, f: _Fmt, cols: list[str], pos: np.ndarray) -> None:
        self._parts.setdefault(name, []).append((f, cols, pos))

    def set_time(self, name: str, t) -> None:
        """``t``: the times as an array, or ``(column, scale, segments)`` to compute them from the column.

        ``segments`` lists ``(row, shift)``: from ``row`` on (up to the next
        segment's row) the times are ``column * scale + shift``, as
        :func:`~logcheck.logs.timebase.make_monotonic` shifted them.
        """
        self._time[name] = t

    def columns(self, name: str) -> list[str]:
        return list(self._parts[name][0][1])

    def positions(self, name: str) -> np.ndarray:
        parts = self._parts[name]
        if len(parts) == 1:
            return parts[0][2]
        return np.sort(np.concatenate([p for _f, _c, p in parts]), kind="stable")

    def column(self, name: str, col: str, decoded: dict[str, np.ndarray]) -> np.ndarray:
        """One column of table ``name``, decoded now (``decoded``: the columns already decoded)."""
        if col == "time_s":
            t = self._time[name]
            if not isinstance(t, tuple):
                return t
            src, scale, segs = t
            raw_t = decoded.get(src)
            if raw_t is None:
                raw_t = self.column(name, src, decoded)
            out = raw_t.astype(np.float64) * scale
            ends = [r for r, _s in segs[1:]] + [len(out)]
            for (row, shift), end in zip(segs, ends):
                out[row:end] += shift
            return out
        parts = self._parts[name]
        vals = []
        for f, cols, pos in parts:
            vals.append(_decode_column(self._buf, pos, f, cols, col, self._release))
            self._release()
        if len(vals) == 1:
            return vals[0]
        order = self._order.get(name)
        if order is None:
            order = self._order[name] = np.argsort(np.concatenate([p for _f, _c, p in parts]), kind="stable")
        return np.concatenate(vals)[order]

    def _load(self, name: str) -> _LazyTable:
        return _LazyTable(self, name)


def read_dataflash_bin(path: Path, data: bytes) -> RawLog:
    """Decode a DataFlash binary log held in ``data`` (see the module docstring)."""
    raw = RawLog(path=Path(path), format="dataflash-bin")
    release = PageRelease(data)
    buf = np.frombuffer(data, dtype=np.uint8)
    hdr, htype = _headers(buf, release)
    fmts, lens, apos, atyp, n_bad_fmt = _messages(raw, buf, data, hdr, htype, release)
    del htype
    _account_bytes(raw, data, hdr, apos, atyp, lens, n_bad_fmt)
    # every column but the time columns is decoded when its table is first used
    per_type, glob_t = _time_columns(buf, apos, atyp, fmts, release)
    glob_t, clock, own_time = _clean_times(raw, per_type, fmts, glob_t)
    filled, n_lead = fill_forward(glob_t)
    del glob_t
    filled, jumps = _monotonic_times(raw, filled, n_lead, clock)
    tables = _LazyTables(buf, release)
    times, types_of = _add_types(raw, tables, per_type, fmts)
    offsets = _set_table_times(tables, times, types_of, per_type, fmts, filled, jumps, own_time)
    fin = filled[np.isfinite(filled)]
    start_end = (float(fin.min()), float(fin.max())) if len(fin) else (None, None)
    del per_type, filled, times, fin
    raw.tables = tables
    raw.meta["offsets"] = offsets  # file offset of every accepted message, per type
    raw.meta["formats"] = {f.name: {"type": t, "length": f.length, "format": f.format, "columns": f.columns}
                           for t, f in sorted(fmts.items())}
    raw.meta["clock"] = clock
    raw.meta["start_s"], raw.meta["end_s"] = start_end
    release()
    return raw


def _headers(buf: np.ndarray, release) -> tuple[np.ndarray, np.ndarray]:
    """Offsets of the headers with a type byte inside the file, and that type byte of each."""
    n = len(buf)
    hdr = _find_headers(buf, release)
    hdr = hdr[hdr + 2 < n]
    htype = np.empty(len(hdr), np.uint8)
    step = 1 << 18  # headers per chunk: ~8 MB of a log (no int64 temporary of every header)
    for a in range(0, len(hdr), step):
        htype[a : a + step] = buf[hdr[a : a + step].astype(np.int64) + 2]
        release(int(hdr[a]), int(hdr[min(a + step, len(hdr)) - 1]))
    return hdr, htype


def _lengths(fmts: dict[int, _Fmt]) -> np.ndarray:
    """Message length per type byte (0: no definition)."""
    lens = np.zeros(256, dtype=np.int64)
    for t, f in fmts.items():
        lens[t] = f.length
    return lens


def _messages(raw: RawLog, buf: np.ndarray, data: bytes, hdr: np.ndarray, htype: np.ndarray, release):
    """The FMT table and the accepted messages: ``(fmts, lens, positions, types, n_bad_fmt)``.

    The FMT table is cross-checked against the spacing of the messages, then
    the chain is walked.  An FMT record outside the FMT block (4.x writes one
    before the first message of its type) whose header was damaged is found
    only by the walk: the table is then read again with it, and the chain
    walked again.  The warnings and ``meta["fmt_repairs"]``,
    ``meta["headers_repaired"]`` go to ``raw``; ``n_bad_fmt`` counts the FMT
    candidates that gave no definition.
    """
    warnings = raw.warnings
    n = len(buf)
    fmt_notes: list[str] = []
    n_warn = len(warnings)
    fmts, n_bad_fmt, examined = _fmt_table(buf, data, hdr, htype, warnings, fmt_notes, release)
    release()
    lens = _lengths(fmts)
    apos, atyp, n_repaired = _walk(buf, hdr, htype, lens, n, release)
    release()
    found = np.setdiff1d(apos[atyp == FMT_TYPE].astype(np.int64), examined)
    if len(found) and len(found) <= 4096:
        del warnings[n_warn:]
        fmts, n_bad_fmt, examined = _fmt_table(buf, data, hdr, htype, warnings, fmt_notes, release, extra=found)
        lens = _lengths(fmts)
        apos, atyp, n_repaired = _walk(buf, hdr, htype, lens, n, release)
        release()
    del examined
    if fmt_notes:
        raw.meta["fmt_repairs"] = fmt_notes
    if n_repaired:
        warnings.append(f"{n_repaired} message(s) with a damaged header recovered (sync or type byte repaired "
                        "from the spacing and the order of the messages)")
    raw.meta["headers_repaired"] = n_repaired
    return fmts, lens, apos, atyp, n_bad_fmt


def _account_bytes(raw: RawLog, data: bytes, hdr: np.ndarray, apos: np.ndarray, atyp: np.ndarray,
                   lens: np.ndarray, n_bad_fmt: int) -> None:
    """Warn of the bytes no accepted message covers and of a cut last message; the counts go to ``raw.meta``."""
    n = len(data)
    warnings = raw.warnings
    gap_starts, gap_len, tail = _gaps(data, apos, atyp, lens)
    skipped = int(gap_len.sum()) if len(gap_len) else 0
    places = len(gap_len)
    lost = 0
    if len(gap_len):
        lo = np.searchsorted(hdr, gap_starts)
        hi = np.searchsorted(hdr, gap_starts + gap_len)
        lost = int(np.maximum(1, hi - lo).sum())
    tail_len = len(tail)
    tail_is_pad = tail_len == 0 or tail.count(b"\xff") == tail_len or tail.count(b"\x00") == tail_len
    head2 = tail[:2]
    tail_partial = (0 < tail_len and b"\xa3\x95".startswith(head2)
                    and (tail_len < 3 or (lens[tail[2]] > tail_len)))
    if tail_partial:
        warnings.append(f"log ends inside a message: the last {tail_len} bytes are an incomplete message")
    elif tail_len and not tail_is_pad:
        lo = _find(hdr, n - tail_len)
        skipped += tail_len
        places += 1
        lost += max(1, int(len(hdr) - lo))
    if skipped:
        warnings.append(f"skipped {skipped} bytes in {places} places; about {lost} messages lost")
    raw.meta.update(bytes_total=n, bytes_skipped=skipped, skip_places=places, messages_lost_estimate=lost,
                    trailing_bytes=tail_len, bad_fmt_candidates=n_bad_fmt)


def _gaps(data: bytes, apos: np.ndarray, atyp: np.ndarray, lens: np.ndarray):
    """``(starts, lengths, tail)``: the stretches before and between accepted messages, and the bytes after the last."""
    if not len(apos):
        return np.zeros(0, np.int64), np.zeros(0, np.int64), data
    aend = apos + lens.astype(apos.dtype)[atyp]
    gap_starts = np.concatenate([[0], aend[:-1]]).astype(apos.dtype)
    tail = data[int(aend[-1]):]
    del aend
    gap_len = apos - gap_starts
    gi = np.flatnonzero(gap_len > 0)
    return gap_starts[gi], gap_len[gi], tail


def _time_columns(buf: np.ndarray, apos: np.ndarray, atyp: np.ndarray, fmts: dict[int, _Fmt], release):
    """Per type present, ``(indices into apos, its columns, column names)``, and every message's own time.

    The time is NaN for the messages of a type without a time field.
    """
    present = np.flatnonzero(np.bincount(atyp, minlength=256))
    order = np.argsort(atyp, kind="stable").astype(apos.dtype)
    counts_by_type = np.bincount(atyp, minlength=256)
    starts = np.concatenate([[0], np.cumsum(counts_by_type)])
    glob_t = np.full(len(apos), np.nan)
    per_type: dict[int, tuple[np.ndarray, _TypeColumns, list[str]]] = {}
    for t in present.tolist():
        f = fmts[t]
        idx = order[starts[t] : starts[t + 1]]  # indices into apos, in file order
        cols = _column_names(f)
        tab = _TypeColumns(buf, apos[idx], f, cols, release)
        tf = time_field(f.name, cols)
        if tf is not None:
            glob_t[idx] = tab[tf[0]].astype(np.float64) * tf[1]
            tab.forget(tf[0])
        per_type[t] = (idx, tab, cols)
    del order
    return per_type, glob_t


def _clean_times(raw: RawLog, per_type: dict, fmts: dict[int, _Fmt], glob_t: np.ndarray):
    """Choose the clock and blank corrupt timestamps; returns ``(glob_t, clock, own_time)``.

    ``own_time`` holds the types that may keep their own timestamps: every
    message of the type has one and none was dropped (whether they also never
    step back is checked when the tables are made).
    """
    warnings = raw.warnings
    clock = "boot"
    if len(glob_t) and np.isnan(glob_t).all():
        clock = _fallback_clock(per_type, fmts, glob_t, warnings)
    n_out = 0
    if clock in ("boot", "gps"):
        if clock == "boot":  # GPS time of week is carried by GPS rows only: the per-type check below suffices
            glob_t, n_out = drop_time_outliers(glob_t, copy=False)
        for t, (idx, _table, _cols) in per_type.items():
            if len(idx) >= 3:
                glob_t[idx], k = drop_type_spikes(glob_t[idx])
                n_out += k
    if n_out:
        warnings.append(f"{n_out} corrupt timestamp(s) dropped (off the time base of their neighbours and of their "
                        "message type); those messages take the nearest earlier time")
        raw.meta["timestamps_dropped"] = n_out
    own_time = set()
    if clock == "boot":
        for t, (idx, _table, _cols) in per_type.items():
            if time_field(fmts[t].name, _cols) is not None and not np.isnan(glob_t[idx]).any():
                own_time.add(t)
    return glob_t, clock, own_time


def _monotonic_times(raw: RawLog, filled: np.ndarray, n_lead: int, clock: str):
    """Shift the segments after each backward jump of the filled times forward; returns ``(times, jumps)``."""
    if n_lead and clock == "boot" and n_lead < len(filled):
        raw.meta["messages_before_first_timestamp"] = n_lead
    filled, jumps = make_monotonic(filled, copy=False)
    if jumps:
        raw.warnings.append(f"time went back {len(jumps)} time(s) (autopilot reboot or joined logs); "
                            "later segments shifted forward to keep time monotonic")
        raw.meta["time_jumps"] = [{"message_index": i, "shift_s": s} for i, s in jumps]
    return filled, jumps


def _add_types(raw: RawLog, tables: _LazyTables, per_type: dict, fmts: dict[int, _Fmt]):
    """Add every type to ``tables`` under its name (``NAME#type`` when two types of one name differ in columns).

    Counts and units go to ``raw``.  Returns ``(times, types_of)``: per table
    name, the index arrays (into the accepted messages) and the types added.
    """
    units_fmtu = _fmtu_units(per_type, fmts)
    times: dict[str, list[np.ndarray]] = {}
    types_of: dict[str, list[int]] = {}
    for t, (idx, tab, cols) in per_type.items():
        f = fmts[t]
        name = f.name
        if name in tables and tables.columns(name) != cols:
            name = f"{name}#{t}"
        tables.add(name, f, cols, tab._pos)
        times.setdefault(name, []).append(idx)
        types_of.setdefault(name, []).append(t)
        raw.counts[name] = raw.counts.get(name, 0) + len(idx)
        if name not in raw.units:
            raw.units[name] = units_fmtu.get(t) or {c: old_unit(f.name, c) for c in cols}
            raw.units[name]["time_s"] = "s"
    return times, types_of


def _set_table_times(tables: _LazyTables, times: dict, types_of: dict, per_type: dict, fmts: dict[int, _Fmt],
                     filled: np.ndarray, jumps: list, own_time: set) -> dict[str, np.ndarray]:
    """Give every table its ``time_s``; returns the file offsets of each table's messages.

    A table of one type that keeps its own timestamps (see :func:`_clean_times`)
    and never steps back gets them recomputed on request, each reboot segment
    shifted as :func:`~logcheck.logs.timebase.make_monotonic` shifted it; any
    other gets the filled times, made non-decreasing.
    """
    offsets: dict[str, np.ndarray] = {}
    for name, parts in times.items():
        idx = parts[0] if len(parts) == 1 else np.sort(np.concatenate(parts))  # file order
        tt = filled[idx]
        t0 = types_of[name][0]
        if (len(jumps) <= 1000 and len(parts) == 1 and t0 in own_time
                and (len(tt) < 2 or bool((tt[1:] >= tt[:-1]).all()))):
            rows = np.searchsorted(idx, [i for i, _s in jumps]).tolist()
            segs = [(r, sh) for r, (_i, sh) in zip(rows, jumps)]
            tables.set_time(name, time_field(fmts[t0].name, per_type[t0][2]) + (segs,))
        else:
            tables.set_time(name, np.maximum.accumulate(tt, out=tt) if len(tt) else tt)
        del tt
        offsets[name] = tables.positions(name)
    return offsets


class _TypeColumns:
    """The columns of one message type, decoded one by one on request (for the time base and unit tables)."""

    def __init__(self, buf, pos, f, cols, release):
        self._buf, self._pos, self._f, self._cols, self._release = buf, pos, f, cols, release
        self._got: dict[str, np.ndarray] = {}

    def __contains__(self, col) -> bool:
        return col in self._cols

    def __getitem__(self, col: str) -> np.ndarray:
        if col not in self._got:
            self._got[col] = _decode_column(self._buf, self._pos, self._f, self._cols, col, self._release)
            self._release()
        return self._got[col]

    def get(self, col, default=None):
        return self[col] if col in self._cols else default

    def forget(self, col: str) -> None:
        self._got.pop(col, None)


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
