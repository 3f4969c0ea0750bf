"""DataFlash text log (``.log``, ``FMT, ...`` lines) reader.

Each line is ``NAME, v1, v2, ...``; the values are already in display units
(the firmware or Mission Planner applied the format scaling), so - as in
pymavlink's ``DFReader_text`` - no multiplier is applied.  Integer format
characters become int64 columns, float ones float64, strings ``str``; the
mode character ``M`` holds the mode *name* in text logs and stays a string.

Time bases:

* ``TimeUS``/``TimeMS`` since boot where messages carry them (3.1+), GPS
  ``T`` (ms since boot) for GPS records of the TimeMS era; untimestamped
  messages take the nearest earlier timestamp in file order.
* ArduCopter 3.0.x logs carry no time field at all.  Their clock is the GPS
  record's ``Time`` (GPS milliseconds of the week), as seconds since the
  first GPS record; messages between two GPS records are spaced evenly
  between them by line order (a nearest-earlier staircase would give every
  ATT/CTUN record between two 5 Hz GPS fixes the same time).  pymavlink
  2.4.50 crashes on these files (GPS 'Time' without 'Week'); logcheck does not.
* No GPS either: ``ATT`` (else ``CTUN``) records are assumed to be logged at
  the nominal rate implied by ``LOG_BITMASK`` (ATTITUDE_FAST: 50 Hz,
  otherwise 10 Hz) and the others interpolated by line order; a warning says so.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import RawLog
from .formats import FORMAT_CHARS, old_unit
from .timebase import drop_time_outliers, drop_type_spikes, fill_forward, make_monotonic, time_field

_FMT_RE = re.compile(rb"^FMT,\s*\d+\s*,\s*\d+\s*,\s*[A-Za-z0-9_]+\s*,\s*[A-Za-z]*\s*,", re.M)


def looks_like_dataflash_text(data: bytes) -> bool:
    """True when a line starting ``FMT, <type>, <len>, <name>, <format>,`` is in the first 8000 bytes."""
    return _FMT_RE.search(data[:8000]) is not None


def _parse_fmt_line(line: str):
    parts = [p.strip() for p in line.split(",", 5)]
    if len(parts) < 5:
        return None
    try:
        mtype, length = int(parts[1]), int(parts[2])
    except ValueError:
        return None
    name, fmt = parts[3], parts[4]
    cols = parts[5] if len(parts) > 5 else ""
    if not name or not name.replace("_", "").isalnum() or not all(c in FORMAT_CHARS for c in fmt):
        return None
    columns = [c.strip() for c in cols.split(",")] if cols.strip() else []
    return mtype, length, name, fmt, columns


def _column_names(fmt: str, columns: list[str]) -> list[str]:
    out, seen = [], set()
    for i, _ in enumerate(fmt):
        c = columns[i] if i < len(columns) else ""
        if not c or c in seen or c == "time_s":
            c = f"field{i}"
        seen.add(c)
        out.append(c)
    return out


def _convert(values: list[str], ch: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Convert one column of strings; returns (array, bad_row_mask or None)."""
    kind = FORMAT_CHARS[ch][2]
    if kind in ("str", "mode"):
        arr = np.empty(len(values), dtype=object)
        arr[:] = values
        return arr, None
    if kind == "array":
        arr = np.empty(len(values), dtype=object)
        arr[:] = values
        return arr, None
    target = np.float64 if (kind == "float" or FORMAT_CHARS[ch][1] is not None) else np.int64
    try:
        return np.array(values, dtype=str).astype(target), None
    except (ValueError, OverflowError):
        pass
    out = np.zeros(len(values), dtype=target)
    bad = np.zeros(len(values), dtype=bool)
    for i, v in enumerate(values):
        try:
            out[i] = target(v) if target is np.float64 else int(v)
        except (ValueError, OverflowError):
            bad[i] = True
    return out, bad


def read_dataflash_text(path: Path, data: bytes) -> RawLog:
    """Read a DataFlash text log held in ``data`` (see the module docstring)."""
    raw = RawLog(path=Path(path), format="dataflash-text")
    text = data.decode("utf-8", errors="replace")
    m = _FMT_RE.search(data[:8000])
    start = m.start() if m else 0
    preamble = [ln.strip() for ln in text[:start].splitlines() if ln.strip()]
    raw.meta["preamble"] = preamble[:20]
    lines = _parse_lines(text[start:], raw.warnings)
    fmts_all = dict(lines.fmts)
    fmts_all["FMT"] = (128, 89, "BBnNZ", ["Type", "Length", "Name", "Format", "Columns"])
    tables, glob_t = _convert_tables(lines, fmts_all, raw.warnings)
    order = lines.order
    alive = np.zeros(lines.n_total, dtype=bool)  # the lines that survived, in order
    for idx in order.values():
        alive[idx] = True
    clock, filled = _time_base(tables, order, glob_t, alive, raw)
    for name, table in tables.items():
        tt = filled[order[name]]
        table["time_s"] = np.maximum.accumulate(tt) if len(tt) else tt
        raw.tables[name] = table
        raw.counts[name] = len(order[name])
        mtype, length, ffmt, fcols = fmts_all[name]
        raw.units[name] = {c: old_unit(name, c) for c in _column_names(ffmt, fcols)}
        raw.units[name]["time_s"] = "s"
    raw.meta["formats"] = {n: {"type": v[0], "length": v[1], "format": v[2], "columns": v[3]}
                           for n, v in fmts_all.items()}
    raw.meta["clock"] = clock
    valid = filled[alive] if alive.any() else filled
    finite = valid[np.isfinite(valid)]
    raw.meta["start_s"] = float(finite.min()) if len(finite) else None
    raw.meta["end_s"] = float(finite.max()) if len(finite) else None
    return raw


@dataclass
class _Lines:
    """The split lines of a text log.

    ``fmts`` maps each declared type to ``(type id, length, format,
    columns)``; ``rows`` holds each type's field strings and ``order`` the
    index of each of its lines among all kept lines (``n_total`` of them).
    """

    fmts: dict
    rows: dict
    order: dict
    n_total: int


def _parse_lines(text: str, warnings: list) -> _Lines:
    """Split every line into its type's fields, learning the types from the FMT lines as they come.

    Lines of an undeclared type and lines with too few fields are skipped
    (one warning each kind); a trailing string field keeps its commas.
    """
    fmts: dict[str, tuple[int, int, str, list[str]]] = {}
    rows: dict[str, list[list[str]]] = {}
    order: dict[str, list[int]] = {}
    n_unknown = 0
    n_short = 0
    lineno = 0
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        head, sep, rest = line.partition(",")
        name = head.strip()
        if name == "FMT":
            f = _parse_fmt_line(line)
            if f is None:
                n_short += 1
                continue
            mtype, length, fname, ffmt, fcols = f
            if fname not in fmts and fname != "FMT":
                fmts[fname] = (mtype, length, ffmt, fcols)
            vals = [str(mtype), str(length), fname, ffmt, ",".join(fcols)]  # Columns as logged
            rows.setdefault("FMT", []).append(vals)
            order.setdefault("FMT", []).append(lineno)
            lineno += 1
            continue
        f = fmts.get(name)
        if f is None:
            n_unknown += 1
            continue
        ffmt = f[2]
        nf = len(ffmt)
        if nf == 0:
            vals = []
        elif nf == 1 and FORMAT_CHARS[ffmt[0]][2] == "str":
            vals = [rest.strip()]
        else:
            vals = [v.strip() for v in rest.split(",")]
            if len(vals) > nf and FORMAT_CHARS[ffmt[-1]][2] == "str":
                vals = vals[: nf - 1] + [",".join(vals[nf - 1 :]).strip()]
            if len(vals) < nf:
                n_short += 1
                continue
            vals = vals[:nf]
        rows.setdefault(name, []).append(vals)
        order.setdefault(name, []).append(lineno)
        lineno += 1
    if n_unknown:
        warnings.append(f"skipped {n_unknown} lines of no declared message type")
    if n_short:
        warnings.append(f"skipped {n_short} lines with too few fields")
    return _Lines(fmts, rows, order, lineno)


def _convert_tables(lines: _Lines, fmts_all: dict, warnings: list):
    """Convert each type's fields to typed columns, dropping lines whose values do not parse.

    ``lines.order`` becomes one index array per type (the surviving lines).
    Returns the tables and the time of every line that has a time field
    (NaN elsewhere).
    """
    order = lines.order
    glob_t = np.full(lines.n_total, np.nan)
    tables: dict[str, dict[str, np.ndarray]] = {}
    n_bad = 0
    for name, rws in lines.rows.items():
        mtype, length, ffmt, fcols = fmts_all[name]
        cols = _column_names(ffmt, fcols)
        idx = np.asarray(order[name], dtype=np.int64)
        table: dict[str, np.ndarray] = {}
        bad_any = np.zeros(len(rws), dtype=bool)
        for k, (ch, col) in enumerate(zip(ffmt, cols)):
            arr, bad = _convert([r[k] for r in rws], ch)
            table[col] = arr
            if bad is not None:
                bad_any |= bad
        if bad_any.any():
            keep = ~bad_any
            n_bad += int(bad_any.sum())
            table = {c: v[keep] for c, v in table.items()}
            idx = idx[keep]
        tables[name] = table
        order[name] = idx
        tf = time_field(name, cols)
        if tf is not None:
            glob_t[idx] = table[tf[0]].astype(np.float64) * tf[1]
    if n_bad:
        warnings.append(f"skipped {n_bad} lines whose values do not parse")
    return tables, glob_t


def _time_base(tables: dict, order: dict, glob_t: np.ndarray, alive: np.ndarray, raw: RawLog):
    """The clock used and a monotonic time for every line.

    With time fields (``"boot"``): corrupt timestamps dropped, gaps filled
    forward.  Without (see :func:`_fallback_clock`): GPS, nominal-rate or
    line-index times, interpolated between the lines that carry them.
    """
    warnings = raw.warnings
    clock = "boot"
    if not np.isfinite(glob_t).any():
        clock = _fallback_clock(tables, order, glob_t, warnings)
    if clock == "boot":
        glob_t, n_out = drop_time_outliers(glob_t)
        for idx in order.values():
            if len(idx) >= 3:
                glob_t[idx], k = drop_type_spikes(glob_t[idx])
                n_out += k
        if n_out:
            warnings.append(f"{n_out} corrupt timestamp(s) dropped (off the time base of their neighbours and of "
                            "their message type); those messages take the nearest earlier time")
            raw.meta["timestamps_dropped"] = n_out
        filled, n_lead = fill_forward(glob_t)
    else:
        if clock == "gps":
            glob_t, n_out = drop_type_spikes(glob_t)  # only GPS rows carry times here
            if n_out:
                warnings.append(f"{n_out} corrupt GPS time(s) dropped (off the GPS clock of their neighbours)")
        filled = _interpolate(glob_t, alive)
    filled, jumps = make_monotonic(filled)
    if jumps:
        warnings.append(f"time went back {len(jumps)} time(s) (autopilot reboot or joined logs); "
                        "later segments shifted forward to keep time monotonic")
    return clock, filled


def _interpolate(glob_t: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """Linear interpolation by line index between known times; before/after: nearest known."""
    ok = np.isfinite(glob_t)
    if not ok.any():
        return np.zeros_like(glob_t)
    x = np.arange(len(glob_t), dtype=np.float64)
    known_t = np.maximum.accumulate(glob_t[ok])  # GPS clocks can stutter; keep them monotonic
    return np.interp(x, x[ok], known_t)


def _fallback_clock(tables, order, glob_t, warnings) -> str:
    gps = tables.get("GPS")
    if gps is not None and len(order["GPS"]):
        for c in ("Time", "TimeMS"):
            if c in gps:
                ms = gps[c].astype(np.float64)
                status = gps.get("Status")
                good = np.ones(len(ms), bool) if status is None else (np.asarray(status) >= 2)
                good &= ms > 0
                if good.sum() >= 2:
                    idx = order["GPS"][good]
                    glob_t[idx] = (ms[good] - ms[good][0]) / 1000.0
                    warnings.append("no time fields in the log (ArduCopter 3.0.x): time is GPS time, seconds since "
                                    "the first GPS record; other messages spaced evenly between GPS records")
                    return "gps"
    bitmask = None
    parm = tables.get("PARM")
    if parm is not None and "Name" in parm and "Value" in parm:
        for nm, v in zip(parm["Name"], parm["Value"]):
            if nm == "LOG_BITMASK" and isinstance(v, (int, float, np.number)) and np.isfinite(v):
                bitmask = int(v)
    for name in ("ATT", "CTUN"):
        if name in tables and len(order[name]) >= 2:
            rate = 50.0 if (bitmask is not None and bitmask & 1) else 10.0
            glob_t[order[name]] = np.arange(len(order[name])) / rate
            why = f"LOG_BITMASK={bitmask}" if bitmask is not None else "no LOG_BITMASK found"
            warnings.append(f"no time fields and no GPS clock in the log: time assumes {name} records at a nominal "
                            f"{rate:g} Hz ({why}); durations are estimates")
            return "nominal"
    warnings.append("no time information in the log: time is the line index")
    glob_t[:] = np.arange(len(glob_t), dtype=np.float64)
    return "index"
