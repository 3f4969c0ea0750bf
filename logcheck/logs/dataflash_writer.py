"""Write ArduCopter 3.2-style DataFlash binary logs (``.bin``).

A DataFlash binary log is a stream of messages, each ``0xA3 0x95 <type>``
followed by a fixed-length little-endian body.  The first messages are FMT
records (type 128) that declare, for every other type, its length, name, a
format string (one character per field) and the comma-separated column
names.  Field encodings (and the scaling a reader undoes):

====  =========  ==========================================
char  C type     scaling applied on write (value -> raw)
====  =========  ==========================================
b B   int8/u8    none
h H   int16/u16  none
i I   int32/u32  none
q Q   int64/u64  none
f d   float/dbl  none
c C   int16/u16  x100 (centi-units)
e E   int32/u32  x100
L     int32      x1e7 (degrees -> degE7)
M     uint8      none (flight-mode number)
n N Z char[4/16/64]  text, NUL-padded
====  =========  ==========================================

The message types, type ids and format strings in :data:`AC32_FORMATS` are
those of ArduCopter 3.2.x on APM 2.x (checked against the FMT records of
real 3.1.3 / 3.3-dev logs in ``../shared/real_logs`` and the notes in
``docs/simulator.md``): ATT ``IccccCCCC``, CTUN ``Ihhhffecchh``, NTUN
``Iffffffffff``, GPS ``BIHBcLLeeEefI``, IMU ``Iffffff``, BARO ``Iffcf``, MODE
``Mh``, EV ``B``, CMD ``IHHHfffffff``.  MODE and EV carry no timestamp, as in
3.2; they are placed in the stream right after the last timestamped message
at or before their time.

The encoder is vectorised: each type's rows become one numpy structured
array, and all rows are merged into time order with one stable sort, so a
two-minute log of ~30 000 messages is built in a few milliseconds.  The
output depends only on the rows given (no clock, no randomness): the same
rows give the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HEAD1 = 0xA3
HEAD2 = 0x95
FMT_TYPE = 128

#: numpy dtype and write multiplier per format character.
_CHARS: dict[str, tuple[str, float | None]] = {
    "b": ("<i1", None), "B": ("<u1", None), "M": ("<u1", None),
    "h": ("<i2", None), "H": ("<u2", None),
    "i": ("<i4", None), "I": ("<u4", None),
    "q": ("<i8", None), "Q": ("<u8", None),
    "f": ("<f4", None), "d": ("<f8", None),
    "c": ("<i2", 100.0), "C": ("<u2", 100.0),
    "e": ("<i4", 100.0), "E": ("<u4", 100.0),
    "L": ("<i4", 1e7),
    "n": ("S4", None), "N": ("S16", None), "Z": ("S64", None),
}


@dataclass(frozen=True)
class MessageFormat:
    """One DataFlash message type: id, name, format string and column names."""

    type_id: int
    name: str
    format: str
    columns: tuple[str, ...]

    @property
    def dtype(self) -> np.dtype:
        fields = [("_h1", "u1"), ("_h2", "u1"), ("_type", "u1")]
        for ch, col in zip(self.format, self.columns):
            fields.append((col, _CHARS[ch][0]))
        return np.dtype(fields)

    @property
    def length(self) -> int:
        """Total message length in bytes, header included."""
        return self.dtype.itemsize

    @property
    def timestamped(self) -> bool:
        return bool(self.columns) and self.columns[0] in ("TimeMS", "TimeUS")


def _fmt(type_id, name, fmt, columns):
    cols = tuple(columns.split(","))
    if len(cols) != len(fmt):
        raise ValueError(f"{name}: {len(fmt)} format chars but {len(cols)} columns")
    return MessageFormat(type_id, name, fmt, cols)


#: ArduCopter 3.2.x (APM 2.x) message formats written by the simulator.
AC32_FORMATS: dict[str, MessageFormat] = {
    f.name: f
    for f in (
        _fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"),
        _fmt(129, "PARM", "Nf", "Name,Value"),
        _fmt(130, "GPS", "BIHBcLLeeEefI", "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T"),
        _fmt(131, "IMU", "Iffffff", "TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"),
        _fmt(132, "MSG", "Z", "Message"),
        _fmt(136, "BARO", "Iffcf", "TimeMS,Alt,Press,Temp,CRt"),
        _fmt(145, "CMD", "IHHHfffffff", "TimeMS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt"),
        _fmt(1, "ATT", "IccccCCCC", "TimeMS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw"),
        _fmt(3, "MODE", "Mh", "Mode,ThrCrs"),
        _fmt(4, "CTUN", "Ihhhffecchh", "TimeMS,ThrIn,AngBst,ThrOut,DAlt,Alt,BarAlt,DSAlt,SAlt,DCRt,CRt"),
        _fmt(5, "NTUN", "Iffffffffff", "TimeMS,DPosX,DPosY,PosX,PosY,DVelX,DVelY,VelX,VelY,DAccX,DAccY"),
        _fmt(13, "EV", "B", "Id"),
    )
}


def _encode_column(ch: str, values, n: int, name: str) -> np.ndarray:
    dt, mult = _CHARS[ch]
    if dt.startswith("S"):
        size = int(dt[1:])
        if isinstance(values, (str, bytes)):
            values = [values] * n
        out = []
        for v in values:
            b = v.encode("ascii", "replace") if isinstance(v, str) else bytes(v)
            if len(b) > size:
                raise ValueError(f"{name}: text {b[:20]!r}... longer than {size} bytes")
            out.append(b)
        return np.array(out, dtype=dt)
    arr = np.broadcast_to(np.asarray(values, dtype=np.float64), (n,))
    if mult is not None:
        arr = arr * mult
    npdt = np.dtype(dt)
    if npdt.kind in "iu":
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: non-finite value for integer field")
        info = np.iinfo(npdt)
        arr = np.clip(np.rint(arr), info.min, info.max)
    return arr.astype(npdt)


class DataFlashLog:
    """Collects rows per message type and renders them as one ``.bin`` byte string.

    Parameters
    ----------
    formats : dict of str to MessageFormat, optional
        The message types that may be written (default :data:`AC32_FORMATS`).
        Every type that has rows gets its FMT record; FMT records come first,
        in type-id order, followed by all rows sorted by their sort time
        (stable: rows with equal times keep insertion order).

    Notes
    -----
    Values are given in the units a reader reports *after* format-character
    scaling (degrees for ``c``/``C`` angles, metres for ``e`` altitudes,
    decimal degrees for ``L``); the writer applies the multipliers.
    """

    def __init__(self, formats: dict[str, MessageFormat] | None = None):
        self.formats = dict(AC32_FORMATS if formats is None else formats)
        self._blocks: list[tuple[str, np.ndarray, np.ndarray]] = []  # name, sort times, records

    def add(self, name: str, sort_time_s, **columns) -> None:
        """Add ``len(sort_time_s)`` rows of type ``name``.

        ``sort_time_s`` (seconds) orders the rows in the file; for timestamped
        types give ``TimeMS`` explicitly (usually ``round(1000 * t)``).  Scalars
        broadcast.  Unknown or missing columns raise ``ValueError``.
        """
        fmt = self.formats[name]
        t = np.atleast_1d(np.asarray(sort_time_s, dtype=np.float64))
        n = t.size
        missing = set(fmt.columns) - set(columns)
        extra = set(columns) - set(fmt.columns)
        if missing or extra:
            raise ValueError(f"{name}: missing columns {sorted(missing)}, unknown {sorted(extra)}")
        rec = np.zeros(n, dtype=fmt.dtype)
        rec["_h1"] = HEAD1
        rec["_h2"] = HEAD2
        rec["_type"] = fmt.type_id
        for ch, col in zip(fmt.format, fmt.columns):
            rec[col] = _encode_column(ch, columns[col], n, f"{name}.{col}")
        self._blocks.append((name, t, rec))

    def add_one(self, name: str, sort_time_s: float, **values) -> None:
        """Add a single row (convenience wrapper around :meth:`add`)."""
        self.add(name, [sort_time_s], **{k: [v] if not isinstance(v, (str, bytes)) else v for k, v in values.items()})

    def _fmt_records(self) -> bytes:
        used = ["FMT"] + sorted({name for name, _, _ in self._blocks} - {"FMT"}, key=lambda k: self.formats[k].type_id)
        fmt = self.formats["FMT"]
        rec = np.zeros(len(used), dtype=fmt.dtype)
        rec["_h1"], rec["_h2"], rec["_type"] = HEAD1, HEAD2, fmt.type_id
        for i, name in enumerate(used):
            f = self.formats[name]
            rec[i]["Type"] = f.type_id
            rec[i]["Length"] = f.length
            rec[i]["Name"] = f.name.encode()
            rec[i]["Format"] = f.format.encode()
            rec[i]["Columns"] = ",".join(f.columns).encode()
        return rec.tobytes()

    def to_bytes(self) -> bytes:
        """Render the log: FMT records, then every row in time order."""
        head = self._fmt_records()
        if not self._blocks:
            return head
        blobs, times, lens, starts = [], [], [], []
        pos = 0
        for _, t, rec in self._blocks:
            raw = np.frombuffer(rec.tobytes(), dtype=np.uint8)
            L = rec.dtype.itemsize
            blobs.append(raw)
            times.append(t)
            lens.append(np.full(t.size, L, dtype=np.int64))
            starts.append(pos + L * np.arange(t.size, dtype=np.int64))
            pos += raw.size
        big = np.concatenate(blobs)
        t_all = np.concatenate(times)
        len_all = np.concatenate(lens)
        start_all = np.concatenate(starts)
        order = np.argsort(t_all, kind="stable")
        ls = len_all[order]
        ss = start_all[order]
        out_start = np.concatenate(([0], np.cumsum(ls)[:-1]))
        idx = np.repeat(ss - out_start, ls) + np.arange(int(ls.sum()), dtype=np.int64)
        return head + big[idx].tobytes()
