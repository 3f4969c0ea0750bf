"""Decode MAVLink payloads of one message id at once into numpy columns.

The message definitions come from pymavlink's generated ``ardupilotmega``
dialect (MAVLink 2 build, a superset of the MAVLink 1 one): every
``MAVLink_*_message`` class carries its id, name, CRC_EXTRA, the wire order of
its fields (``ordered_fieldnames``), their declaration order (``fieldnames``,
the order pymavlink reports them in), their C types and array lengths, and a
``struct`` format (``unpacker``) whose tokens map one-to-one onto the wire
fields.  :func:`msgdef` turns that format into a packed numpy structured
dtype, so a stack of payloads is viewed as records without a Python loop per
message.  Nothing about a message is written here by hand.

Decoding follows pymavlink's ``MAVLink.decode`` exactly:

* a payload shorter than the message's full size (MAVLink 2 trailing-zero
  truncation, or a MAVLink 1 packet without the extension fields) is padded
  with zero bytes, a longer one is cut to the full size;
* array fields are ``(n, length)`` arrays (pymavlink: lists); an array of
  length 1 is a scalar, as pymavlink returns it;
* ``char[n]`` fields are cut at the first NUL and decoded as ASCII with
  U+FFFD for other bytes (pymavlink's generated constructors do this), giving
  object arrays of ``str``;
* numbers keep their wire type (``float`` fields are float32 arrays: the same
  values pymavlink gives as Python floats, at half the memory).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

_NP = {"f": "<f4", "d": "<f8", "B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4",
       "Q": "<u8", "q": "<i8", "c": "S1"}
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")


@lru_cache(maxsize=1)
def dialect():
    """pymavlink's MAVLink 2 ``ardupilotmega`` dialect module (imported on first use)."""
    from pymavlink.dialects.v20 import ardupilotmega

    return ardupilotmega


@dataclass(frozen=True)
class MsgDef:
    """How to decode one message id (built from the dialect's class by :func:`msgdef`)."""

    msgid: int
    name: str
    crc_extra: int
    size: int
    dtype: np.dtype
    fields: tuple  # (name, kind, array length) in declaration order; kind "num", "str"
    units: dict


@lru_cache(maxsize=1)
def _id_table():
    mav = dialect()
    ids = np.array(sorted(mav.mavlink_map), dtype=np.int64)
    extra = np.array([mav.mavlink_map[i].crc_extra for i in ids.tolist()], dtype=np.uint8)
    return ids, extra


@lru_cache(maxsize=1)
def _id_lookup() -> tuple[np.ndarray, np.ndarray]:
    """CRC_EXTRA and known-ness indexed by message id, up to one past the dialect's largest id (unknown)."""
    ids, extra = _id_table()
    top = int(ids[-1]) + 1
    ex = np.zeros(top + 1, dtype=np.uint8)
    kn = np.zeros(top + 1, dtype=bool)
    ex[ids] = extra
    kn[ids] = True
    return ex, kn


@lru_cache(maxsize=1)
def _size_rank() -> tuple[np.ndarray, np.ndarray]:
    """Every dialect id's rank by decreasing payload size, then id (indexed by id), and the ids by rank."""
    mav = dialect()
    ids, _extra = _id_table()
    by_rank = np.array(sorted(ids.tolist(), key=lambda i: (-mav.mavlink_map[i].unpacker.size, i)), dtype=np.int64)
    rank = np.zeros(int(ids[-1]) + 1, dtype=np.uint16)
    rank[by_rank] = np.arange(len(by_rank), dtype=np.uint16)
    return rank, by_rank


def crc_extra_of(msgid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CRC_EXTRA of every message id in ``msgid`` (0 where unknown) and whether the dialect knows the id.

    Two lookups in tables indexed by id (some 52 KB for ardupilotmega); ids
    past the largest known one read its unknown last entry.
    """
    ex, kn = _id_lookup()
    i = np.asarray(msgid, dtype=np.int64)
    if len(i) and (int(i.max()) >= len(ex) - 1 or int(i.min()) < 0):
        i = np.where((i >= 0) & (i < len(ex)), i, len(ex) - 1)
    return ex[i], kn[i]


def message_name(msgid: int) -> str:
    """The dialect's name of ``msgid``; ``UNKNOWN_<id>`` (pymavlink's spelling) when it has none."""
    cls = dialect().mavlink_map.get(int(msgid))
    return cls.msgname if cls is not None else f"UNKNOWN_{int(msgid)}"


@lru_cache(maxsize=None)
def msgdef(msgid: int) -> MsgDef | None:
    """The decoding of ``msgid`` from the dialect, or None when the dialect does not define it.

    Raises
    ------
    ValueError
        When the class's ``struct`` format does not map onto its fields (a
        dialect this module was not written for); the reader turns that into
        a warning for that message id.
    """
    cls = dialect().mavlink_map.get(int(msgid))
    if cls is None:
        return None
    fmt = cls.unpacker.format
    fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
    if not fmt.startswith("<"):
        raise ValueError(f"{cls.msgname}: unsupported struct format {fmt!r}")
    toks = _TOKEN.findall(fmt[1:])
    wire = list(cls.ordered_fieldnames)
    if len(toks) != len(wire) or len(cls.array_lengths) != len(wire):
        raise ValueError(f"{cls.msgname}: struct format {fmt!r} does not match its {len(wire)} fields")
    names, formats, offsets = [], [], []
    kinds: dict[str, tuple[str, int]] = {}
    off = 0
    for (count, ch), fname, alen in zip(toks, wire, cls.array_lengths):
        c = int(count) if count else 1
        if ch == "s":
            dt: object = f"S{c}"
            kind, ln = "str", c
        elif ch in _NP and ch != "c":
            if c != max(alen, 1):
                raise ValueError(f"{cls.msgname}.{fname}: count {c} does not match array length {alen}")
            dt = _NP[ch] if c == 1 else (_NP[ch], (c,))
            kind, ln = "num", c
        else:
            raise ValueError(f"{cls.msgname}.{fname}: unsupported struct code {ch!r}")
        names.append(fname)
        formats.append(dt)
        offsets.append(off)
        off += np.dtype(dt).itemsize
        kinds[fname] = (kind, ln)
    if off != cls.unpacker.size:
        raise ValueError(f"{cls.msgname}: field sizes add up to {off}, struct size is {cls.unpacker.size}")
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": off})
    fields = tuple((f, *kinds[f]) for f in cls.fieldnames)
    units = getattr(cls, "fieldunits_by_name", {}) or {}
    return MsgDef(int(msgid), cls.msgname, int(cls.crc_extra), off, dtype, fields,
                  {f: units.get(f, "") or "" for f in cls.fieldnames})


def payload_rows(u8: np.ndarray, start: np.ndarray, plen: np.ndarray, size: int) -> np.ndarray:
    """``(m, size)`` uint8: each payload from ``start``, zero-padded after its ``plen`` bytes (pymavlink's rule)."""
    from .mavlink_frame import rows_at

    rows = rows_at(u8, start, size)
    plen = np.asarray(plen, dtype=np.int64)
    short = plen < size
    if short.any():
        for ln in np.unique(plen[short]).tolist():
            rows[plen == ln, ln:] = 0
    return rows


def _decode_strings(col: np.ndarray) -> np.ndarray:
    """``S<n>`` column -> object array of str: cut at the first NUL, ASCII with U+FFFD (pymavlink's rule).

    The bytes are widened to UCS-4 code points and viewed as numpy's ``U<n>``,
    whose conversion to ``str`` drops the trailing NULs: bytes of 0x80 and
    above become U+FFFD (what ``decode("ascii", errors="replace")`` gives for
    each) when there are any, then the bytes from a row's first NUL on are
    zeroed when some row has a NUL inside its text.  Some six numpy
    passes and one ``tolist``: on the 581 parameter names of the ac34dev tlog
    0.055 ms, against 0.15 ms for the earlier version (plain rows through
    ``astype("U")``, the others decoded one distinct value at a time).
    """
    m = len(col)
    out = np.empty(m, dtype=object)
    if m == 0:
        return out
    if m <= 16:  # a few rows (the handful of STATUSTEXTs of a short log): the rule row by row is quicker
        out[:] = [b.split(b"\x00", 1)[0].decode("ascii", errors="replace") for b in col.tolist()]
        return out
    width = col.dtype.itemsize
    raw = np.ascontiguousarray(col).view(np.uint8).reshape(m, width)
    code = raw.astype(np.uint32)
    if int(raw.max()) >= 0x80:
        code[raw >= 0x80] = 0xFFFD
    if width > 1:
        # a NUL followed by text within a row: found on the flat bytes (contiguous passes, a third of the time
        # of comparing two column slices of the rows), the rows' last bytes excluded
        z = raw.reshape(-1) == 0
        inner = z[:-1] > z[1:]
        inner[width - 1 :: width] = False
        if inner.any():  # cut the rows at their first NUL
            code[np.logical_or.accumulate(z.reshape(m, width), axis=1)] = 0
    out[:] = code.view(f"U{width}").reshape(m).tolist()  # native byte order, as the uint32 code points
    return out


@lru_cache(maxsize=None)
def _wide_dtype(msgid: int, width: int) -> np.dtype:
    """The dtype of ``msgid`` with an itemsize of ``width`` bytes (the fields at their offsets, then padding)."""
    d = msgdef(msgid).dtype
    return np.dtype({"names": list(d.names), "formats": [d.fields[f][0] for f in d.names],
                     "offsets": [d.fields[f][1] for f in d.names], "itemsize": width})


@lru_cache(maxsize=None)
def _view_spec(msgid: int, width: int) -> tuple[np.dtype, tuple[str, ...], tuple[str, ...]]:
    """For :func:`decode_many`: the records' dtype in rows of ``width`` bytes, the field names and the text fields."""
    md = msgdef(msgid)
    dt = md.dtype if width == md.size else _wide_dtype(msgid, width)
    return dt, _field_names(msgid)[0], tuple(f for f, kind, _n in md.fields if kind == "str")


def _records(rows: np.ndarray, md: MsgDef) -> np.ndarray:
    """``(m, width)`` payload rows (``width >= md.size``) seen as ``m`` records of ``md``, without a copy."""
    # (np.frombuffer: a third of the cost of ndarray.view, which checks a structured dtype in Python)
    dt = _view_spec(md.msgid, rows.shape[1])[0]
    return np.frombuffer(rows, dtype=dt) if rows.flags.c_contiguous else rows.view(dt).reshape(-1)


class RecordColumns(Mapping):
    """The columns of one message id, in the dialect's field order, over its decoded records.

    ``records`` is a structured array of the id's payloads (the fields at
    their wire offsets and in their wire types, so its values are the decoded
    values); a numeric column is a view of it, made when asked for (about
    0.2 us, nothing copied).  ``char[n]`` fields were decoded into str objects
    with the records.  For a reader that keeps every column of many ids, as
    :func:`decode_many` is for, this spares a copy of every field; a column
    keeps the whole block of records it views alive.
    """

    __slots__ = ("records", "_names", "_text")

    def __init__(self, records: np.ndarray, names: tuple[str, ...], text: dict[str, np.ndarray]):
        self.records = records
        self._names = names
        self._text = text

    def __getitem__(self, name: str) -> np.ndarray:
        text = self._text.get(name)
        if text is not None:
            return text
        if name not in self._names:
            raise KeyError(name)
        return self.records[name]

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def decode_rows(rows: np.ndarray, md: MsgDef, fields: list[str] | None = None) -> dict[str, np.ndarray]:
    """Columns (declaration order) of ``(m, width)`` payload rows; ``fields`` limits which.

    ``rows`` is C-contiguous with ``width >= md.size``; the bytes past
    ``md.size`` are ignored (a slice of a block of wider payloads is viewed
    as records without copying it).
    """
    rec = _records(rows, md) if len(rows) else np.zeros(0, dtype=md.dtype)
    # a copy even where the field is already contiguous (a one-field message): a view would keep the
    # whole block of payload rows alive for as long as the column
    names, has_str = _field_names(md.msgid)
    if fields is None and not has_str:  # the usual case, without a test per field (some 0.1 us a field)
        return {name: rec[name].copy() for name in names}
    out: dict[str, np.ndarray] = {}
    for name, kind, _ln in md.fields:
        if fields is not None and name not in fields:
            continue
        v = rec[name]
        out[name] = _decode_strings(v) if kind == "str" else v.copy()
    return out


@lru_cache(maxsize=None)
def _field_names(msgid: int) -> tuple[tuple[str, ...], bool]:
    """The fields of ``msgid`` in declaration order, and whether one of them is ``char[n]``."""
    md = msgdef(msgid)
    return tuple(f for f, _k, _n in md.fields), any(k == "str" for _f, k, _n in md.fields)


def field_bytes(u8: np.ndarray, start: np.ndarray, plen: np.ndarray, off, width: int) -> np.ndarray:
    """``(m, width)`` uint8: the bytes ``off .. off + width`` of each payload, zero past its ``plen`` bytes.

    The bytes of one field of every payload, with pymavlink's zero padding of
    a short payload; :func:`field_column` turns them into the column.  ``off``
    is the field's offset in the payload: one for all, or one per payload.
    """
    from .mavlink_frame import rows_at

    rows = rows_at(u8, np.asarray(start, dtype=np.int64) + off, width)
    if width and len(rows):
        keep = np.asarray(plen, dtype=np.int64) - off  # bytes of the field that were sent
        cut = np.flatnonzero(keep < width)
        if len(cut):  # one pass per distinct length (at most 256), no temporary of the rows' size
            kc = np.maximum(keep[cut], 0)
            for k in np.unique(kc).tolist():
                rows[cut[kc == k], k:] = 0
    return rows


def empty_field(md: MsgDef, name: str, m: int) -> tuple[np.ndarray, np.ndarray]:
    """An unfilled column of ``m`` values of field ``name`` in its wire type, and its ``(m, width)`` bytes.

    Fill the bytes (e.g. with :func:`field_bytes`), then :func:`field_values`
    gives the column.  An array field is an ``(m, n)`` array, ``char[n]`` ``S<n>``.
    """
    dt = md.dtype.fields[name][0]
    col = np.empty((m,) + dt.shape, dtype=dt.base)
    raw = col.reshape(m, -1).view(np.uint8) if m and dt.itemsize else np.zeros((m, dt.itemsize), np.uint8)
    return col, raw


def field_values(col: np.ndarray, md: MsgDef, name: str) -> np.ndarray:
    """The filled column of :func:`empty_field` as :func:`decode_rows` gives it (``char[n]``: str objects)."""
    kind = next(k for f, k, _n in md.fields if f == name)
    if kind != "str":
        return col
    # text: decoded once per distinct value, and the rows of one text share its str object (a tlog repeats
    # the same few parameter names and messages many times)
    uniq, inv = np.unique(col, return_inverse=True)
    return _decode_strings(uniq)[inv.reshape(-1)]


def field_column(raw: np.ndarray, md: MsgDef, name: str) -> np.ndarray:
    """The column of field ``name`` from its ``(m, width)`` bytes (:func:`field_bytes`), as :func:`decode_rows`
    gives it: the wire type (an ``(m, n)`` array for an array field), or str objects for ``char[n]``."""
    col, view = empty_field(md, name, len(raw))
    view[:] = raw
    return field_values(col, md, name)


def decode(u8: np.ndarray, start: np.ndarray, plen: np.ndarray, md: MsgDef,
           fields: list[str] | None = None, chunk: int = 1 << 13) -> dict[str, np.ndarray]:
    """Decode the payloads at ``start`` (lengths ``plen``) of message ``md`` into columns.

    Payloads are gathered ``chunk`` at a time into preallocated columns, so
    the temporaries stay at ``chunk`` payloads whatever the number of messages.
    """
    m = len(start)
    if m <= chunk:
        return decode_rows(payload_rows(u8, start, plen, md.size), md, fields)
    want = [(f, k) for f, k, _n in md.fields if fields is None or f in fields]
    cols = {f: np.empty((m,) + md.dtype[f].shape, dtype=md.dtype[f].base) for f, _k in want}
    for a in range(0, m, chunk):
        b = min(m, a + chunk)
        rec = payload_rows(u8, start[a:b], plen[a:b], md.size).view(md.dtype).reshape(-1)
        for f, _k in want:
            cols[f][a:b] = rec[f]
    return {f: (_decode_strings(cols[f]) if k == "str" else cols[f]) for f, k in want}


def decode_many(u8: np.ndarray, start: np.ndarray, plen: np.ndarray, msgid: np.ndarray, chunk: int = 1 << 15,
                small: int = 1 << 17, index: np.ndarray | None = None):
    """Decode packets of many message ids: yield ``(msgid, positions in the inputs, columns)`` per id.

    With ``index`` (one value per input) the positions yielded are
    ``index[positions]`` instead, gathered once for all ids.  The numeric
    columns of one id are views of the block of payload rows its group was
    gathered into (see below), so a caller keeping only some columns keeps
    that block: this is for decoding everything at once.

    Ids come by decreasing payload size (then by id), the positions of one id
    in input order.  Payloads of ids of similar size (within a factor 2) are
    gathered in one pass and each id's rows are then a slice of that block,
    so the number of numpy passes grows with the size classes present, not
    with the ids.  Smaller ids join a group as long as its block stays within
    ``small`` bytes, so few messages are gathered in one pass whatever their
    sizes.  Every id must be in the dialect.

    Notes
    -----
    The fixed costs matter on a small tlog (1,280 messages of 31 ids for the
    48 KB ac34dev one): the ids are found from one stable sort (no
    ``np.unique`` with its inverse and a second sort), and pymavlink's zero
    padding touches only the payloads shorter than their own message (the
    bytes of a block past a message's size are never read), not a mask of
    the whole block; each id's slice of the block is viewed as records, not
    copied (:func:`decode_rows`).  All ids of ac34dev, with their columns:
    0.92 ms before these changes, 0.46 ms after (min of 3,500 calls; with
    :func:`_decode_strings` and :func:`decode_rows`); 0.27 ms once the ids
    came from one sort of their size ranks (no reordering of the groups),
    the columns stayed views (:class:`RecordColumns`) and the record
    indices were mapped through ``index`` once for all ids.
    """
    m = len(msgid)
    if m == 0:
        return
    # one stable sort of the ids' ranks by decreasing size (a radix sort of 16-bit keys): the records come
    # grouped by size, then id, in file order within an id
    rank_of, by_rank = _size_rank()
    key = rank_of[np.asarray(msgid, dtype=np.int64)]
    order = np.argsort(key, kind="stable")
    sk = key[order]
    first = [0] + (np.flatnonzero(sk[1:] != sk[:-1]) + 1).tolist()
    mds = [msgdef(i) for i in by_rank[sk[first]].tolist()]
    bounds = first + [m]
    counts = [b - a for a, b in zip(first, bounds[1:])]
    start = np.asarray(start, dtype=np.int64)
    plen = np.asarray(plen, dtype=np.int64)
    size_list = [md.size for md in mds]  # sizes in decreasing order
    where = order if index is None else np.asarray(index)[order]
    from .mavlink_frame import rows_at

    t = 0
    nt = len(mds)
    while t < nt:
        width = size_list[t]
        if t == 0 and m * width <= small and m <= chunk:  # few messages (a short log): one group of all
            u = nt
        else:
            u = t + 1  # group ids down to half the first one's size, and at most `chunk` rows
            while (u < nt and (2 * size_list[u] >= width or (bounds[u + 1] - bounds[t]) * width <= small)
                   and bounds[u + 1] - bounds[t] <= chunk):
                u += 1
        a, b = bounds[t], bounds[u]
        pos = order[a:b]
        rows = rows_at(u8, start[pos], width)
        pl = plen[pos]
        own = np.repeat(size_list[t:u], counts[t:u]) if u > t + 1 else width  # each row's message size
        short = np.flatnonzero(pl < own)
        if len(short):  # pymavlink's zero padding of short payloads, from the end of each up to its message's size
            p0 = pl[short]
            n0 = (own[short] if u > t + 1 else width) - p0
            ends0 = np.cumsum(n0)
            flat = np.repeat(short * width + p0 - (ends0 - n0), n0)
            flat += np.arange(int(ends0[-1]))
            rows.put(flat, 0)
        for k in range(t, u):
            md = mds[k]
            ra, rb = bounds[k], bounds[k + 1]
            if md.size == 0:
                yield md.msgid, where[ra:rb], {}
                continue
            dt, names, text_fields = _view_spec(md.msgid, width)
            rec = np.frombuffer(rows[ra - a : rb - a], dtype=dt)  # (a row slice of the block: contiguous)
            text = {f: _decode_strings(rec[f]) for f in text_fields} if text_fields else {}
            yield md.msgid, where[ra:rb], RecordColumns(rec, names, text)
        t = u
