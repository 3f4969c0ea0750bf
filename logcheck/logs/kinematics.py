"""The vehicle's motion in SI units: position about home, altitudes, attitude, body rates, velocity, throttle.

For each quantity the functions here pick the best source the log has
(preferences and units are listed in :mod:`logcheck.logs.tidy`), convert it
to metres, radians and seconds, and return plain time-sorted numpy arrays with
a label naming the source.  Positions are placed in a flat north/east frame
about the home point, and the height is referred to the ground level measured
just before lift-off.  The helpers for wrapping angles and for interpolating
across data gaps live here too.
"""

from __future__ import annotations

import math

import numpy as np

from . import RawLog
from .frames import _empty, _frame
from .states import _ground_reference_time

EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius
_GAP_S = 1.5


def _wrap_pi(a: np.ndarray) -> np.ndarray:
    """Angles wrapped into (-pi, pi]; an angle beyond +-1000 rad is a damaged value and becomes NaN."""
    a = np.where(np.abs(a) > 1e3, np.nan, a)
    w = np.mod(a + np.pi, 2 * np.pi) - np.pi
    w[w == -np.pi] = np.pi
    return w


def _sorted(t: np.ndarray, *cols: np.ndarray):
    order = np.argsort(t, kind="stable")
    return (t[order],) + tuple(np.asarray(c)[order] for c in cols)


def _interp_gappy(t_new: np.ndarray, t: np.ndarray, v: np.ndarray, gap: float = _GAP_S) -> np.ndarray:
    """Linear interpolation of (t, v) at t_new; NaN outside the data and across gaps > ``gap`` s."""
    ok = np.isfinite(t) & np.isfinite(v)
    t, v = t[ok], v[ok]
    if len(t) == 0:
        return np.full(len(t_new), np.nan)
    if len(t) == 1:
        out = np.full(len(t_new), np.nan)
        out[np.abs(t_new - t[0]) <= gap / 2] = v[0]
        return out
    out = np.interp(t_new, t, v)
    j = np.searchsorted(t, t_new)
    lo = np.clip(j - 1, 0, len(t) - 1)
    hi = np.clip(j, 0, len(t) - 1)
    bad = (t_new < t[0]) | (t_new > t[-1]) | ((t[hi] - t[lo]) > gap)
    exact = t[hi] == t_new
    out[bad & ~exact] = np.nan
    return out


def _value_at(t: np.ndarray, v: np.ndarray, t0: float, window: float = 1.0) -> float:
    """Median of v over [t0, t0 + window] (the first finite sample after t0 if none)."""
    ok = np.isfinite(v)
    t, v = t[ok], v[ok]
    if len(t) == 0:
        return float("nan")
    sel = (t >= t0) & (t <= t0 + window)
    if sel.any():
        return float(np.median(v[sel]))
    after = np.flatnonzero(t >= t0)
    return float(v[after[0]] if len(after) else v[-1])


def _gps_fix(raw: RawLog):
    """(t, lat_deg, lon_deg, alt_amsl_m) of samples with a 3D fix, or None."""
    if raw.format == "tlog":
        g = raw.tables.get("GLOBAL_POSITION_INT")
        fix = raw.tables.get("GPS_RAW_INT")
        if g is None or not len(g["time_s"]):
            return None
        lat = np.asarray(g["lat"], np.float64) / 1e7
        lon = np.asarray(g["lon"], np.float64) / 1e7
        ok = (lat != 0) | (lon != 0)
        if fix is not None and len(fix["time_s"]):
            has3d = np.asarray(fix["fix_type"]) >= 3
            if not has3d.any():
                return None
            # GLOBAL_POSITION_INT is the EKF's; trust it only once the GPS has had a 3D fix
            first3d = float(np.asarray(fix["time_s"])[has3d][0])
            ok &= np.asarray(g["time_s"]) >= first3d
        if not ok.any():
            return None
        return (np.asarray(g["time_s"])[ok], lat[ok], lon[ok], np.asarray(g["alt"], np.float64)[ok] / 1000.0)
    g = raw.tables.get("GPS")
    if g is None or not len(g["time_s"]) or "Lat" not in g:
        return None
    st = np.asarray(g["Status"]) if "Status" in g else np.full(len(g["Lat"]), 3)
    lat, lon = np.asarray(g["Lat"], np.float64), np.asarray(g["Lng"], np.float64)
    ok = (st >= 3) & ((lat != 0) | (lon != 0)) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180)
    if not ok.any():
        return None
    alt = np.asarray(g["Alt"], np.float64) if "Alt" in g else np.full(len(lat), np.nan)
    return (np.asarray(g["time_s"])[ok], lat[ok], lon[ok], alt[ok])


def _ne_from_latlon(lat, lon, lat0, lon0):
    """Flat-earth (equirectangular) north/east offsets in metres about (lat0, lon0); < 1 cm error per km."""
    north = np.radians(lat - lat0) * EARTH_RADIUS_M
    east = np.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return north, east


def _xy_source(raw: RawLog, home_t: float, gps):
    """(t, x, y, label) of the preferred horizontal source, relative to home; None when none."""
    if gps is None:
        return None
    gt, glat, glon, _ = gps
    after = np.flatnonzero(gt >= home_t)
    h = after[0] if len(after) else 0
    lat0, lon0 = float(glat[h]), float(glon[h])

    def rel(t, x, y, label):
        t, x, y = _sorted(np.asarray(t, np.float64), np.asarray(x, np.float64), np.asarray(y, np.float64))
        x0, y0 = _value_at(t, x, home_t, 0.0), _value_at(t, y, home_t, 0.0)
        return t, x - x0, y - y0, label

    if raw.format == "tlog":
        # GLOBAL_POSITION_INT is the EKF's position, streamed with relative_alt (the z source);
        # LOCAL_POSITION_NED (same estimator, EKF origin) is often streamed more sparsely.
        if len(gt) > 1:
            n_, e_ = _ne_from_latlon(glat, glon, lat0, lon0)
            return gt, n_, e_, "GLOBAL_POSITION_INT"
        lp = raw.tables.get("LOCAL_POSITION_NED")
        if lp is not None and len(lp["time_s"]) > 1:
            return rel(lp["time_s"], lp["x"], lp["y"], "LOCAL_POSITION_NED")
        return None
    p = raw.tables.get("POS")
    if p is not None and len(p["time_s"]) > 1:
        n_, e_ = _ne_from_latlon(np.asarray(p["Lat"], np.float64), np.asarray(p["Lng"], np.float64), lat0, lon0)
        t, n_, e_ = _sorted(np.asarray(p["time_s"]), n_, e_)
        return t, n_, e_, "POS"
    for name in ("XKF1", "NKF1", "EKF1"):
        k = raw.tables.get(name)
        if k is not None and len(k["time_s"]) > 1 and "PN" in k:
            sel = np.ones(len(k["time_s"]), bool)
            if "C" in k:
                sel = np.asarray(k["C"]) == 0
            if sel.sum() > 1:
                return rel(np.asarray(k["time_s"])[sel], np.asarray(k["PN"])[sel], np.asarray(k["PE"])[sel],
                           f"{name}.PN/PE")
    nt = raw.tables.get("NTUN")
    if nt is not None and len(nt["time_s"]) > 1 and "PosX" in nt:
        return rel(nt["time_s"], np.asarray(nt["PosX"], np.float64) / 100.0,
                   np.asarray(nt["PosY"], np.float64) / 100.0, "NTUN.PosX/PosY")
    n_, e_ = _ne_from_latlon(glat, glon, lat0, lon0)
    return gt, n_, e_, "GPS"


def _altitudes(raw: RawLog) -> list[tuple[str, np.ndarray, np.ndarray, str]]:
    """Every altitude source: (column name, t, value_m, label), best first."""
    out = []

    def add(col, name, field, scale=1.0, sel=None, label=None):
        t = raw.tables.get(name)
        if t is None or field not in t or not len(t["time_s"]):
            return
        tt, v = np.asarray(t["time_s"], np.float64), np.asarray(t[field], np.float64) * scale
        if sel is not None:
            m = sel(t)
            tt, v = tt[m], v[m]
        if len(tt):
            tt, v = _sorted(tt, v)
            out.append((col, tt, v, label or f"{name}.{field}"))

    if raw.format == "tlog":
        add("gpi_relative_alt_m", "GLOBAL_POSITION_INT", "relative_alt", 1e-3)
        add("lpn_up_m", "LOCAL_POSITION_NED", "z", -1.0, label="-LOCAL_POSITION_NED.z")
        add("vfr_hud_alt_m", "VFR_HUD", "alt")
        add("ahrs2_alt_m", "AHRS2", "altitude")
        return out
    add("ctun_alt_m", "CTUN", "Alt")
    add("ctun_baralt_m", "CTUN", "BarAlt")
    add("ctun_balt_m", "CTUN", "BAlt")
    add("pos_rel_home_alt_m", "POS", "RelHomeAlt")
    add("baro_alt_m", "BARO", "Alt", sel=(lambda t: np.asarray(t["I"]) == 0) if "I" in raw.tables.get("BARO", {}) else None)
    add("gps_rel_alt_m", "GPS", "RelAlt", sel=lambda t: np.asarray(t.get("Status", np.full(len(t["time_s"]), 3))) >= 3)
    for name in ("XKF1", "NKF1", "EKF1"):
        if name in raw.tables and "PD" in raw.tables[name]:
            add(f"{name.lower()}_up_m", name, "PD", -1.0,
                sel=(lambda t: np.asarray(t["C"]) == 0) if "C" in raw.tables[name] else None,
                label=f"-{name}.PD")
            break
    add("ctun_sonar_alt_m", "CTUN", "SAlt")
    add("rfnd_dist_m", "RFND", "Dist")
    return out


def _z_choice(alts, raw: RawLog):
    order = ["ctun_alt_m", "ctun_baralt_m", "ctun_balt_m", "pos_rel_home_alt_m", "baro_alt_m", "gps_rel_alt_m",
             "gpi_relative_alt_m", "lpn_up_m", "vfr_hud_alt_m"]
    by = {a[0]: a for a in alts}
    for c in order:
        if c in by and np.isfinite(by[c][2]).sum() >= 2:
            return by[c]
    return None


def _attitude(raw: RawLog):
    if raw.format == "tlog":
        a = raw.tables.get("ATTITUDE")
        if a is None or not len(a["time_s"]):
            return None
        t, r, p, y = _sorted(np.asarray(a["time_s"], np.float64), np.asarray(a["roll"], np.float64),
                             np.asarray(a["pitch"], np.float64), np.asarray(a["yaw"], np.float64))
        return t, _wrap_pi(r), _wrap_pi(p), _wrap_pi(y), "ATTITUDE"
    for name in ("ATT", "AHR2", "XKF1", "NKF1", "EKF1"):
        a = raw.tables.get(name)
        if a is not None and len(a["time_s"]) and "Roll" in a and "Pitch" in a and "Yaw" in a:
            sel = (np.asarray(a["C"]) == 0) if "C" in a else np.ones(len(a["time_s"]), bool)
            t, r, p, y = _sorted(np.asarray(a["time_s"], np.float64)[sel], np.asarray(a["Roll"], np.float64)[sel],
                                 np.asarray(a["Pitch"], np.float64)[sel], np.asarray(a["Yaw"], np.float64)[sel])
            return (t, _wrap_pi(np.radians(r)), _wrap_pi(np.radians(p)), _wrap_pi(np.radians(y)),
                    f"{name}.Roll/Pitch/Yaw (deg)")
    return None


def _rates(raw: RawLog):
    if raw.format == "tlog":
        a = raw.tables.get("ATTITUDE")
        if a is None or not len(a["time_s"]):
            return None
        t, p, q, r = _sorted(np.asarray(a["time_s"], np.float64), *(np.asarray(a[c], np.float64)
                                                                    for c in ("rollspeed", "pitchspeed", "yawspeed")))
        return t, p, q, r, "ATTITUDE.rollspeed/pitchspeed/yawspeed"
    imu = raw.tables.get("IMU")
    if imu is not None and len(imu["time_s"]) and "GyrX" in imu:
        sel = (np.asarray(imu["I"]) == 0) if "I" in imu else np.ones(len(imu["time_s"]), bool)
        t, p, q, r = _sorted(np.asarray(imu["time_s"], np.float64)[sel],
                             *(np.asarray(imu[c], np.float64)[sel] for c in ("GyrX", "GyrY", "GyrZ")))
        return t, p, q, r, "IMU.GyrX/GyrY/GyrZ"
    rt = raw.tables.get("RATE")
    if rt is not None and len(rt["time_s"]) and "R" in rt:
        t, p, q, r = _sorted(np.asarray(rt["time_s"], np.float64),
                             *(np.radians(np.asarray(rt[c], np.float64)) for c in ("R", "P", "Y")))
        return t, p, q, r, "RATE.R/P/Y (deg/s)"
    return None


def _velocity(raw: RawLog, has_fix: bool):
    if raw.format == "tlog":
        lp = raw.tables.get("LOCAL_POSITION_NED")
        if lp is not None and len(lp["time_s"]) > 1:
            t, vn, ve, vd = _sorted(np.asarray(lp["time_s"], np.float64),
                                    *(np.asarray(lp[c], np.float64) for c in ("vx", "vy", "vz")))
            return t, vn, ve, -vd, "LOCAL_POSITION_NED.vx/vy/-vz"
        g = raw.tables.get("GLOBAL_POSITION_INT")
        if g is not None and len(g["time_s"]) > 1:
            t, vn, ve, vd = _sorted(np.asarray(g["time_s"], np.float64),
                                    *(np.asarray(g[c], np.float64) / 100.0 for c in ("vx", "vy", "vz")))
            return t, vn, ve, -vd, "GLOBAL_POSITION_INT.vx/vy/-vz (cm/s)"
        return None
    for name in ("XKF1", "NKF1", "EKF1"):
        k = raw.tables.get(name)
        if k is not None and len(k["time_s"]) > 1 and "VN" in k and has_fix:
            sel = (np.asarray(k["C"]) == 0) if "C" in k else np.ones(len(k["time_s"]), bool)
            t, vn, ve, vd = _sorted(np.asarray(k["time_s"], np.float64)[sel],
                                    *(np.asarray(k[c], np.float64)[sel] for c in ("VN", "VE", "VD")))
            return t, vn, ve, -vd, f"{name}.VN/VE/-VD"
    g = raw.tables.get("GPS")
    if g is not None and len(g["time_s"]) > 1 and "Spd" in g and has_fix:
        st = np.asarray(g.get("Status", np.full(len(g["time_s"]), 3)))
        ok = st >= 3
        spd = np.asarray(g["Spd"], np.float64)[ok]
        crs = np.radians(np.asarray(g["GCrs"], np.float64)[ok])
        vz = np.asarray(g["VZ"], np.float64)[ok] if "VZ" in g else np.full(len(spd), np.nan)
        t, vn, ve, vu = _sorted(np.asarray(g["time_s"], np.float64)[ok], spd * np.cos(crs), spd * np.sin(crs), -vz)
        return t, vn, ve, vu, "GPS.Spd/GCrs/-VZ"
    return None


def _throttle(raw: RawLog):
    if raw.format == "tlog":
        v = raw.tables.get("VFR_HUD")
        if v is None or not len(v["time_s"]):
            return None
        t, th = _sorted(np.asarray(v["time_s"], np.float64), np.asarray(v["throttle"], np.float64) / 100.0)
        return t, th, "VFR_HUD.throttle (%)"
    c = raw.tables.get("CTUN")
    if c is None or not len(c["time_s"]):
        return None
    for f in ("ThO", "ThrOut"):
        if f in c:
            v = np.asarray(c[f], np.float64)
            scale = 1000.0 if f == "ThrOut" and np.nanmax(np.abs(v), initial=0) > 1.5 else 1.0
            t, th = _sorted(np.asarray(c["time_s"], np.float64), v / scale)
            return t, th, f"CTUN.{f}" + (" (/1000)" if scale != 1.0 else "")
    return None


def _home(gps, home_t: float) -> dict | None:
    """Where the vehicle was at the home time: the first 3D-fix sample at or after it (else the first of the log).

    Parameters
    ----------
    gps : tuple or None
        ``(t, lat_deg, lon_deg, alt_amsl_m)`` from :func:`_gps_fix`.
    home_t : float
        The home time, seconds since boot.

    Returns
    -------
    dict or None
        ``lat_deg, lon_deg, alt_amsl_m, time_s``; None without a GPS fix.
    """
    if gps is None:
        return None
    gt, glat, glon, galt = gps
    after = np.flatnonzero(gt >= home_t)
    h = after[0] if len(after) else 0
    return {"lat_deg": float(glat[h]), "lon_deg": float(glon[h]), "alt_amsl_m": float(galt[h]), "time_s": float(gt[h])}


def _position_columns(zsrc, xy, events, th, home_t: float):
    """The position: height above the take-off ground on the height source's times, x/y interpolated on them.

    Parameters
    ----------
    zsrc : tuple or None
        The chosen altitude ``(column, t, value_m, label)`` (see :func:`_z_choice`).
    xy : tuple or None
        The horizontal source ``(t, x, y, label)`` (see :func:`_xy_source`).
    events : dict
        The events' columns (see :func:`~logcheck.logs.states._states`), for the lift-off time.
    th : tuple or None
        Throttle ``(t, value, label)``, for the lift-off time when no event gives it.
    home_t : float
        The home time.

    Returns
    -------
    columns : tuple of ndarray or None
        ``(t, x_m, y_m, z_m)``; None when the log has neither position nor altitude.
    source : str or None
        What the columns came from; None when the log has neither position nor altitude.
    z_meta : dict
        ``z_home_offset_m`` and ``z_reference`` for ``Flight.meta`` (empty without a height source).
    """
    if zsrc is not None:
        zt, zv = zsrc[1], zsrc[2]
        t_ref, rule = _ground_reference_time(events, th, home_t)
        z0 = float("nan")
        if t_ref is not None:
            sel = (zt >= max(home_t, t_ref - 2.0)) & (zt < t_ref) & np.isfinite(zv)
            if sel.any():
                z0 = float(np.median(zv[sel]))
        if not np.isfinite(z0):
            z0 = _value_at(zt, zv, home_t)
            rule = "median over the first second after the home time"
        z = zv - (z0 if np.isfinite(z0) else 0.0)
        z_meta = {"z_home_offset_m": z0, "z_reference": {"time_s": t_ref, "rule": rule}}
        if xy is not None:
            x = _interp_gappy(zt, xy[0], xy[1])
            y = _interp_gappy(zt, xy[0], xy[2])
            src = f"{xy[3]} (x,y) + {zsrc[3]} (z)"
        else:
            x = y = np.full(len(zt), np.nan)
            src = f"{zsrc[3]} (z only; no GPS fix)"
        return (zt, x, y, z), src, z_meta
    if xy is not None:
        return (xy[0], xy[1], xy[2], np.full(len(xy[0]), np.nan)), f"{xy[3]} (x,y); no altitude", {}
    return None, None, {}


def _altitude_table(alts):
    """The ``altitude`` table, one column per source on the union of their times.

    Parameters
    ----------
    alts : list of tuple
        ``(column, t, value_m, label)`` per source (see :func:`_altitudes`).

    Returns
    -------
    altitude : pandas.DataFrame
    sources : dict of str to str
        Source label per column (empty when the log has no altitude).
    """
    if not alts:
        return _empty([]), {}
    # each source keeps the first sample of a repeated time; the table's index is the sorted union of
    # the sources' times, a source being NaN where it has no sample (the outer join of the columns,
    # done here on the arrays: pandas' concat and sort held several copies of the table at once)
    firsts = []
    for _col, t, v, _label in alts:
        t = np.asarray(t, dtype=np.float64)
        _u, first = np.unique(t, return_index=True)
        keep = np.zeros(len(t), bool)
        keep[first] = True
        firsts.append((t[keep], np.asarray(v, dtype=np.float64)[keep]))
    union = np.unique(np.concatenate([t for t, _v in firsts]))
    columns = {}
    for (col, _t, _v, _label), (t, v) in zip(alts, firsts):
        out = np.full(len(union), np.nan)
        out[np.searchsorted(union, t)] = v
        columns[col] = out
    return _frame(columns, union), {col: label for col, _t, _v, label in alts}
