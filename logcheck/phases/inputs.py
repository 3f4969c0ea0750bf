"""Inputs of the segmentation: altitude, horizontal position/speed, tilt, throttle, and the autopilot's evidence.

The sensor series are read from the tidy :class:`~logcheck.flight.Flight`
tables; what the autopilot said (modes, mission items, events, land detector,
arm state, crash checks) comes decoded from :mod:`logcheck.logs.events`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..errors import input_error
from .params import SegmentParams
from .signals import _despike


def _table_times(df):
    """Times of a table: its ``time_s`` column if present, else its index."""
    import numpy as np

    if df is None:
        return np.zeros(0)
    if "time_s" in getattr(df, "columns", ()):
        return np.asarray(df["time_s"], dtype=float)
    return np.asarray(df.index, dtype=float)


def _column(df, name):
    """``(t, v)`` finite float samples of one column, sorted by time, duplicate times averaged."""
    import numpy as np

    if df is None or not hasattr(df, "columns") or name not in df.columns or len(df) == 0:
        return np.zeros(0), np.zeros(0)
    t = _table_times(df)
    try:
        v = np.asarray(df[name].to_numpy(dtype=float, na_value=np.nan), dtype=float)
    except (TypeError, ValueError):
        return np.zeros(0), np.zeros(0)
    ok = np.isfinite(t) & np.isfinite(v)
    t, v = t[ok], v[ok]
    if t.size == 0:
        return t, v
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    if np.any(np.diff(t) == 0):
        tu, inv = np.unique(t, return_inverse=True)
        v = np.bincount(inv, weights=v) / np.bincount(inv)
        t = tu
    return t, v


@dataclass
class _Inputs:
    t_raw: Any
    z_raw: Any
    z_source: str
    xy: tuple | None  # (t, x, y) position samples
    vxy: tuple | None  # (t, vn, ve) velocity samples
    tilt: tuple | None  # (t, tilt_rad)
    throttle: tuple | None
    armed: tuple | None  # (times, bools)
    land_hint: tuple | None  # (times, bools): True = landed
    land_mode: Any  # times at which a landing was commanded (LAND mode, NAV_LAND, MAVLink LANDING)
    crash_times: Any
    warnings: list
    evidence: Any = None  # logcheck.logs.events.AutopilotEvidence
    land_sources: list | None = None  # source name of each land_mode entry
    path: Any = "log"


def _altitude(flight, path):
    """``(t, z, source)`` of the best altitude: position.z_m, else the first usable altitude column."""
    pos = getattr(flight, "position", None)
    t, z = _column(pos, "z_m")
    if t.size >= 2:
        source = getattr(flight, "position_source", None) or "position.z_m"
        return t, z, (f"position.z_m ({source})" if source != "position.z_m" else source)
    alt = getattr(flight, "altitude", None)
    for col in list(getattr(alt, "columns", ())):
        t, z = _column(alt, col)
        if t.size >= 2:
            return t, z, f"altitude.{col}"
    raise input_error(path, "no altitude source (position.z_m and every altitude column are empty): cannot segment")


def _pair(df, a, b):
    """``(t, va, vb)`` when both columns exist on the same times, else None."""
    import numpy as np

    ta, va = _column(df, a)
    tb, vb = _column(df, b)
    if ta.size >= 1 and tb.size == ta.size and np.array_equal(ta, tb):
        return ta, va, vb
    return None


def _gather(flight, params: SegmentParams) -> _Inputs:
    import numpy as np

    from ..logs.events import autopilot_evidence

    path = getattr(flight, "path", "log")
    warnings: list[str] = []
    t_raw, z_raw, source = _altitude(flight, path)
    z_raw = _despike(z_raw, params.despike_samples)
    xy = _pair(getattr(flight, "position", None), "x_m", "y_m")
    xy = xy if xy is not None and xy[0].size >= 2 else None
    vxy = _pair(getattr(flight, "velocity", None), "vn_m_s", "ve_m_s")
    vxy = vxy if vxy is not None and vxy[0].size >= 2 else None
    if xy is None and vxy is None:
        warnings.append("no horizontal position or velocity: hover is judged from the climb rate alone")
    tilt = None
    att = _pair(getattr(flight, "attitude", None), "roll_rad", "pitch_rad")
    if att is not None:
        tr, roll, pitch = att
        tilt = (tr, np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))
    thr = None
    tt, th = _column(getattr(flight, "throttle", None), "throttle")
    if tt.size >= 1:
        thr = (tt, th)
    ev = autopilot_evidence(flight)
    armed = (np.asarray([t for t, _ in ev.armed], dtype=float), [a for _, a in ev.armed]) if ev.armed else None
    land_hint = None
    if ev.land_detector:
        land_hint = (np.asarray([t for t, _ in ev.land_detector], dtype=float), [v for _, v in ev.land_detector])
    land_mode = np.asarray([t for t, _ in ev.landing_starts], dtype=float)
    land_sources = [s for _, s in ev.landing_starts]
    crash_times = np.asarray([t for t, _ in ev.crash], dtype=float)
    return _Inputs(t_raw, z_raw, source, xy, vxy, tilt, thr, armed, land_hint, land_mode,
                   crash_times, warnings, ev, land_sources, path)
