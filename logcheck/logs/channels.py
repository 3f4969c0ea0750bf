"""Per-channel time series of a log for stability analysis, each from the best source the log has.

For every analysed quantity (position ``x, y, z``, attitude ``roll, pitch,
yaw``, velocity ``vx, vy, vz``, body rates ``p, q, r``) :func:`log_channels`
returns one :class:`ChannelData`: its samples over the whole log, the
``MESSAGE.field`` each sample came from and the native rate.

Rules
-----
* Attitude: the attitude message with the most samples among those the log
  has (DataFlash ``ATT``, ``AHR2``, ``NKF1``/``XKF1``/``EKF1`` core 0; tlog
  ``ATTITUDE``, ``AHRS2``), so a log with ATTITUDE_FAST or a faster estimator
  message is used at its highest rate.  One source per log, so that pooled
  segments never mix estimators.
* Body rates: the tidy table (IMU gyro at its own rate where logged).
* Velocity: the tidy table (navigation filter, else GPS).
* Horizontal position: the tidy table (navigation position), and where it is
  absent for more than :data:`FALLBACK_GAP_S` (ArduCopter 3.1 writes NTUN only
  in LOITER, so the takeoff has no navigation position) the GPS fix relative to
  home fills the span.  Every sample keeps its source.
* Altitude: the tidy table's ``z_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..vocabulary import CHANNEL_UNITS

__all__ = ["ChannelData", "log_channels", "CHANNEL_UNITS", "FALLBACK_GAP_S"]

#: A navigation-position gap longer than this (s) is filled from GPS when the log has a fix there.
FALLBACK_GAP_S = 1.0
EARTH_RADIUS_M = 6_371_000.0


_TIDY = {
    "x": ("position", "x_m"), "y": ("position", "y_m"), "z": ("position", "z_m"),
    "roll": ("attitude", "roll_rad"), "pitch": ("attitude", "pitch_rad"), "yaw": ("attitude", "yaw_rad"),
    "vx": ("velocity", "vn_m_s"), "vy": ("velocity", "ve_m_s"), "vz": ("velocity", "vu_m_s"),
    "p": ("rates", "p_rad_s"), "q": ("rates", "q_rad_s"), "r": ("rates", "r_rad_s"),
}

#: Attitude candidates: message, (roll, pitch, yaw) fields, degrees?, core selector field.
_ATT_DATAFLASH = (("ATT", ("Roll", "Pitch", "Yaw"), True, None), ("AHR2", ("Roll", "Pitch", "Yaw"), True, None),
                  ("XKF1", ("Roll", "Pitch", "Yaw"), True, "C"), ("NKF1", ("Roll", "Pitch", "Yaw"), True, "C"),
                  ("EKF1", ("Roll", "Pitch", "Yaw"), True, None))
_ATT_TLOG = (("ATTITUDE", ("roll", "pitch", "yaw"), False, None), ("AHRS2", ("roll", "pitch", "yaw"), False, None))


@dataclass
class ChannelData:
    """One channel over the whole log: time-sorted samples and where each came from.

    ``label[k]`` indexes ``sources`` for sample ``k``; ``rate_hz`` is the native rate
    (1 / median sampling interval) of the main source.
    """

    name: str
    t: Any
    x: Any
    sources: list[str] = field(default_factory=list)
    label: Any = None
    rate_hz: float | None = None
    unit: str = ""

    def sources_between(self, start_s: float, end_s: float) -> list[str]:
        """The sources of the samples in ``[start_s, end_s]``, main source first."""
        import numpy as np

        if self.label is None or not len(self.t):
            return []
        sel = (self.t >= start_s) & (self.t <= end_s)
        used = np.unique(self.label[sel])
        return [self.sources[int(k)] for k in used]

    def __repr__(self) -> str:
        n = 0 if self.t is None else len(self.t)
        rate = f"{self.rate_hz:.3g} Hz" if self.rate_hz else "no rate"
        return f"ChannelData({self.name!r}, {n} samples, {rate}, sources={self.sources})"


def _rate(t) -> float | None:
    import numpy as np

    d = np.diff(np.asarray(t, dtype=float))
    d = d[d > 0]
    return float(1.0 / np.median(d)) if d.size else None


def tidy_column(flight, attr: str, col: str):
    """``(t, x)`` float arrays of one column of a Flight table (empty when the table or column is absent)."""
    import numpy as np

    df = getattr(flight, attr, None)
    if df is None or not hasattr(df, "columns") or col not in df.columns or len(df) == 0:
        return np.zeros(0), np.zeros(0)
    return (np.asarray(df.index, dtype=float),
            np.asarray(df[col].to_numpy(dtype=float, na_value=np.nan), dtype=float))


def clean_samples(t, x):
    """Finite, time-sorted samples; duplicate timestamps keep their last value."""
    import numpy as np

    ok = np.isfinite(t) & np.isfinite(x)
    t, x = t[ok], x[ok]
    if t.size > 1:
        order = np.argsort(t, kind="stable")
        t, x = t[order], x[order]
        keep = np.r_[t[1:] != t[:-1], True]
        t, x = t[keep], x[keep]
    return t, x


def _wrap(a):
    import numpy as np

    return (a + np.pi) % (2 * np.pi) - np.pi


def _best_attitude(flight):
    """``{roll: (t, x), pitch: ..., yaw: ...}, label`` from the attitude message with most samples, or None."""
    import numpy as np

    cands = _ATT_TLOG if getattr(flight, "format", "") == "tlog" else _ATT_DATAFLASH
    best = None
    for name, fields, degrees, core in cands:
        df = (getattr(flight, "messages", None) or {}).get(name)
        if df is None or len(df) == 0 or not all(f in df.columns for f in fields):
            continue
        sel = np.ones(len(df), bool)
        if core and core in df.columns:
            sel = np.asarray(df[core].to_numpy(dtype=float, na_value=np.nan)) == 0
        n = int(sel.sum())
        if best is None or n > best[0]:
            best = (n, name, fields, degrees, sel, df)
    if best is None:
        return None
    n, name, fields, degrees, sel, df = best
    t = np.asarray(df.index, dtype=float)[sel]
    out = {}
    for ch, f in zip(("roll", "pitch", "yaw"), fields):
        v = np.asarray(df[f].to_numpy(dtype=float, na_value=np.nan), dtype=float)[sel]
        out[ch] = (t, _wrap(np.radians(v)) if degrees else _wrap(v))
    unit = " (deg)" if degrees else ""
    return out, f"{name}.{'/'.join(fields)}{unit}"


def _gps_xy(flight):
    """``(t, north_m, east_m)`` of 3D GPS fixes relative to home, or None (DataFlash GPS only)."""
    import numpy as np

    if getattr(flight, "format", "") == "tlog":
        return None
    g = (getattr(flight, "messages", None) or {}).get("GPS")
    home = (getattr(flight, "meta", None) or {}).get("home") or {}
    lat0, lon0 = home.get("lat_deg"), home.get("lon_deg")
    if g is None or len(g) == 0 or "Lat" not in g.columns or "Lng" not in g.columns or lat0 is None or lon0 is None:
        return None
    lat = np.asarray(g["Lat"].to_numpy(dtype=float, na_value=np.nan), dtype=float)
    lon = np.asarray(g["Lng"].to_numpy(dtype=float, na_value=np.nan), dtype=float)
    st = (np.asarray(g["Status"].to_numpy(dtype=float, na_value=np.nan)) if "Status" in g.columns
          else np.full(lat.size, 3.0))
    ok = (st >= 3) & np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180) \
        & ((lat != 0) | (lon != 0))
    if ok.sum() < 2:
        return None
    t = np.asarray(g.index, dtype=float)[ok]
    north = np.radians(lat[ok] - lat0) * EARTH_RADIUS_M
    east = np.radians(lon[ok] - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return t, north, east


def _with_fallback(t, x, label_main: str, ft, fx, label_fb: str):
    """Primary samples, with the fallback's samples inside primary gaps longer than FALLBACK_GAP_S."""
    import numpy as np

    t, x = clean_samples(t, x)
    ft, fx = clean_samples(ft, fx)
    if ft.size == 0:
        return t, x, [label_main], np.zeros(t.size, np.int8)
    if t.size == 0:
        return ft, fx, [label_fb], np.zeros(ft.size, np.int8)
    # a fallback sample is used when no primary sample lies within FALLBACK_GAP_S / 2 of it
    idx = np.searchsorted(t, ft)
    prev = np.abs(ft - t[np.clip(idx - 1, 0, t.size - 1)])
    nxt = np.abs(t[np.clip(idx, 0, t.size - 1)] - ft)
    use = np.minimum(prev, nxt) > FALLBACK_GAP_S / 2
    if not use.any():
        return t, x, [label_main], np.zeros(t.size, np.int8)
    tt = np.r_[t, ft[use]]
    xx = np.r_[x, fx[use]]
    lab = np.r_[np.zeros(t.size, np.int8), np.ones(int(use.sum()), np.int8)]
    order = np.argsort(tt, kind="stable")
    return tt[order], xx[order], [label_main, label_fb], lab[order]


def log_channels(flight) -> dict[str, ChannelData]:
    """Every analysable channel of ``flight`` (see the module docstring for the source rules)."""
    import numpy as np

    meta = getattr(flight, "meta", None) or {}
    pos_src = getattr(flight, "position_source", None) or "position"
    tidy_label = {
        "x": pos_src.split(" + ")[0], "y": pos_src.split(" + ")[0],
        "z": (pos_src.split(" + ")[-1] if " + " in pos_src else pos_src),
        "vx": meta.get("velocity_source") or "velocity", "vy": meta.get("velocity_source") or "velocity",
        "vz": meta.get("velocity_source") or "velocity",
        "p": meta.get("rates_source") or "rates", "q": meta.get("rates_source") or "rates",
        "r": meta.get("rates_source") or "rates",
        "roll": meta.get("attitude_source") or "attitude", "pitch": meta.get("attitude_source") or "attitude",
        "yaw": meta.get("attitude_source") or "attitude",
    }
    out: dict[str, ChannelData] = {}
    att = _best_attitude(flight)
    gps = _gps_xy(flight)
    for ch, (attr, col) in _TIDY.items():
        t, x = tidy_column(flight, attr, col)
        label = tidy_label[ch]
        if ch in ("roll", "pitch", "yaw") and att is not None:
            (t, x), label = att[0][ch], att[1]
        if ch in ("x", "y") and gps is not None:
            gx = gps[1] if ch == "x" else gps[2]
            tt, xx, srcs, lab = _with_fallback(t, x, label, gps[0], gx, "GPS.Lat/Lng")
        else:
            tt, xx = clean_samples(t, x)
            srcs, lab = [label], np.zeros(tt.size, np.int8)
        main = tt[lab == 0] if tt.size else tt
        out[ch] = ChannelData(name=ch, t=tt, x=xx, sources=srcs, label=lab,
                              rate_hz=_rate(main if main.size > 1 else tt), unit=CHANNEL_UNITS[ch])
    return out
