"""Turn a :class:`~logcheck.logs.RawLog` into the tidy :class:`~logcheck.flight.Flight`.

Choices made here (all recorded in ``Flight.meta`` / ``position_source``):

* **Home** is where the vehicle was at the first ARMED event (the first
  arming: DataFlash EV 10, or a tlog HEARTBEAT with the armed bit set), or at
  the start of the log when it never arms.  Horizontally, it is the first GPS
  3D-fix position at or after that time (else the first 3D fix of the log);
  for EKF/NTUN/LOCAL_POSITION_NED sources the source's own value at the home
  time.  Vertically, ``z_m = alt - alt(ground)`` where ``alt(ground)`` is the
  median of the altitude source over the 2 s before lift-off (the first
  NOT_LANDED/TAKEOFF event after arming, else the first throttle > 0.2), or
  over the first second after the home time when neither exists; so ``z_m``
  is height above the take-off point even when the logged altitude has a
  boot-time reference or is still converging after arming (CTUN.Alt reads
  -5.3 m at arming and settles at +1.2 m on the ground in the 3.1.3 log).
* **Horizontal position** (x north, y east) from, in order of preference:
  POS (4.x), the EKF (XKF1/NKF1 core 0, EKF1), NTUN PosX/PosY (3.2 inertial
  nav, cm), GPS (3D fix only, flat-earth projection about home) for DataFlash;
  GLOBAL_POSITION_INT (after the first GPS 3D fix; streamed with the z
  source), else LOCAL_POSITION_NED for tlogs.  A log with no GPS
  3D fix at all has no horizontal position (x, y NaN): without GPS the EKF and
  inertial-nav positions are dead reckoning, not measurements.
* **Height** (z) from the best altitude: CTUN.Alt (inertial nav / EKF), else
  CTUN.BarAlt, POS.RelHomeAlt, BARO.Alt, GPS.RelAlt (DataFlash);
  GLOBAL_POSITION_INT.relative_alt, else -LOCAL_POSITION_NED.z, else
  VFR_HUD.alt (tlog).  ``position`` is indexed by the height source's times;
  x and y are interpolated linearly onto them, NaN where the horizontal source
  has a gap of more than 1.5 s or does not cover the time.
* **Attitude** from ATT (DataFlash, degrees -> radians), else AHR2/EKF1/NKF1/XKF1,
  ATTITUDE (tlog).  All three angles are wrapped into (-pi, pi] (ATT.Roll
  reads -181 deg in a crash).
* **Body rates** from the first IMU's gyro (rad/s) for DataFlash, else RATE
  (deg/s -> rad/s); ATTITUDE roll/pitch/yawspeed for tlogs.
* **Modes** named with ArduCopter's table (per vehicle type when the log says
  it is a plane or rover); text logs already carry names.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ..flight import Flight
from . import RawLog, read_raw
from .formats import COPTER_MODES, LANDED_STATES, event_name, mode_name

EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius
_GAP_S = 1.5

_FW_RE = re.compile(r"((?:ArduCopter|APM:Copter|ArduPlane|APM:Plane|ArduRover|APM:Rover|ArduSub|APM:Sub|"
                    r"ArduHeli|ArduTracker|AntennaTracker|Blimp)\s+V\d[^\r\n]*)")
_FRAME_RE = re.compile(r"Frame:\s*([A-Za-z0-9_ /+-]+)")
_BOARD_RE = re.compile(r"^(PX4v\d|Pixhawk\S*|Pixracer|CubeOrange|CubeBlack|fmuv\d|APM ?2(?:\.\d)?|"
                       r"MatekH\S*|KakuteF\S*|ChibiOS)\b")

FRAME_NAMES_3X = {0: "PLUS", 1: "X", 2: "V", 3: "H", 4: "V_TAIL", 5: "A_TAIL", 10: "Y6B"}
FRAME_CLASSES = {0: "UNDEFINED", 1: "QUAD", 2: "HEXA", 3: "OCTA", 4: "OCTAQUAD", 5: "Y6", 6: "HELI",
                 7: "TRI", 8: "SINGLE", 9: "COAX", 10: "BICOPTER", 11: "HELI_DUAL", 12: "DODECAHEXA",
                 13: "HELI_QUAD", 14: "DECA"}
FRAME_TYPES = {0: "PLUS", 1: "X", 2: "V", 3: "H", 4: "V_TAIL", 5: "A_TAIL", 10: "Y6B", 11: "Y6F",
               12: "BF_X", 13: "DJI_X", 14: "CW_X", 15: "I", 16: "NYT_PLUS", 17: "NYT_X", 18: "BF_X_REV"}

# GPS-UTC leap seconds (start of validity, unix time) for labelling GPS start times.
_LEAPS = ((1341100800, 16), (1435708800, 17), (1483228800, 18))


def _pd():
    import pandas as pd

    return pd


def _frame(columns: dict[str, np.ndarray], index: np.ndarray):
    pd = _pd()
    idx = pd.Index(np.asarray(index, dtype=np.float64), name="time_s")
    return pd.DataFrame({k: np.asarray(v) for k, v in columns.items()}, index=idx)


def _empty(columns: list[str]):
    return _frame({c: np.zeros(0) for c in columns}, np.zeros(0))


def _col(raw: RawLog, name: str, col: str) -> np.ndarray | None:
    t = raw.tables.get(name)
    if t is None or col not in t or len(t[col]) == 0:
        return None
    return t[col]


def _message_frame(table: dict[str, np.ndarray]):
    pd = _pd()
    cols = {}
    for c, v in table.items():
        if c == "time_s":
            continue
        v = np.asarray(v)
        if v.ndim > 1:
            obj = np.empty(len(v), dtype=object)
            obj[:] = list(v)
            v = obj
        cols[c] = v
    return pd.DataFrame(cols, index=pd.Index(np.asarray(table["time_s"], np.float64), name="time_s"))


class _MessageFrames(Mapping):
    """``Flight.messages``: the raw table of each message type as a DataFrame, built on first access."""

    def __init__(self, tables):
        self._tables = tables
        self._cache: dict[str, Any] = {}

    def __getitem__(self, name: str):
        if name not in self._cache:
            self._cache[name] = _message_frame(self._tables[name])
        return self._cache[name]

    def __iter__(self):
        return iter(self._tables)

    def __len__(self) -> int:
        return len(self._tables)

    def __contains__(self, name) -> bool:
        return name in self._tables


def _messages_frames(raw: RawLog) -> Mapping:
    return _MessageFrames(raw.tables)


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


# --------------------------------------------------------------------------- metadata


def _firmware_and_strings(raw: RawLog) -> tuple[str | None, list[str]]:
    texts: list[str] = list(raw.meta.get("preamble", []))
    for name, col in (("MSG", "Message"), ("STATUSTEXT", "text"), ("VER", "FWS")):
        v = _col(raw, name, col)
        if v is not None:
            texts.extend(str(x) for x in v[:2000])
    fw = None
    for s in texts:
        m = _FW_RE.search(s)
        if m:
            fw = m.group(1).strip()
            break
    return fw, texts


def _vehicle(raw: RawLog, firmware: str | None, params: dict) -> str | None:
    if firmware:
        f = firmware.lower()
        for key, veh in (("copter", "copter"), ("heli", "copter"), ("plane", "plane"), ("rover", "rover"),
                         ("sub", "sub"), ("tracker", "tracker"), ("blimp", "blimp")):
            if key in f:
                return veh
    if raw.meta.get("vehicle"):
        return raw.meta["vehicle"]
    sw = params.get("SYSID_SW_TYPE")
    if sw is not None:
        return {0: "plane", 10: "copter", 20: "rover", 7: "sub"}.get(int(sw))
    return None


def _frame_text(texts: list[str], params: dict) -> str | None:
    for s in texts:
        m = _FRAME_RE.search(s)
        if m:
            return m.group(1).strip()
    if "FRAME_CLASS" in params:
        cls = FRAME_CLASSES.get(int(params["FRAME_CLASS"]), f"CLASS_{int(params['FRAME_CLASS'])}")
        typ = params.get("FRAME_TYPE")
        return cls if typ is None else f"{cls} {FRAME_TYPES.get(int(typ), f'TYPE_{int(typ)}')}"
    if "H_SWASH_TYPE" in params or "H_COL_MAX" in params:  # traditional-helicopter build
        return "HELI"
    if "FRAME" in params:
        v = int(params["FRAME"])
        return f"{FRAME_NAMES_3X.get(v, f'FRAME_{v}')} (FRAME={v})"
    return None


def _board(texts: list[str]) -> str | None:
    for s in texts:
        m = _BOARD_RE.match(s.strip())
        if m:
            return m.group(1)
    return None


def _params(raw: RawLog, bad_params: list[str] | None = None) -> dict[str, float]:
    """Autopilot parameters by name (last value wins); names whose value is NaN/inf go to ``bad_params``."""
    if bad_params is None:
        bad_params = []
    out: dict[str, float] = {}
    if raw.format == "tlog":
        ids, vals = _col(raw, "PARAM_VALUE", "param_id"), _col(raw, "PARAM_VALUE", "param_value")
    else:
        ids, vals = _col(raw, "PARM", "Name"), _col(raw, "PARM", "Value")
    if ids is None or vals is None:
        return out
    for k, v in zip(ids, vals):
        k = str(k).strip("\x00").strip()
        if k and len(k) <= 32:
            try:
                fv = float(v)
            except (TypeError, ValueError):
                fv = float("nan")
            if math.isfinite(fv):
                out[k] = fv
            else:  # erased flash (FF FF FF FF) or a damaged record: flagged, never used as a number
                bad_params.append(k)
    return out


def _gps_start_utc(raw: RawLog) -> str | None:
    t = raw.tables.get("GPS")
    unix = None
    if t is not None:
        st = t.get("Status")
        for wk, ms in (("GWk", "GMS"), ("Week", "TimeMS")):
            if wk in t and ms in t and len(t[wk]):
                wks = np.asarray(t[wk], dtype=np.float64)
                mss = np.asarray(t[ms], dtype=np.float64)
                # plausible weeks only (1995-2079; 65535 is "no week") and a time of week inside the week
                good = np.flatnonzero((wks >= 800) & (wks <= 5200) & (mss >= 0) & (mss < 604800000)
                                      & ((st >= 3) if st is not None else True))
                if len(good):
                    i = good[0]
                    unix = 315964800 + int(wks[i]) * 604800 + float(mss[i]) / 1000.0
                    break
        if unix is not None:
            leap = 0
            for start, ls in _LEAPS:
                if unix >= start:
                    leap = ls
            unix -= leap or 15
    if unix is None and raw.format == "tlog":
        st = raw.tables.get("SYSTEM_TIME")
        if st is not None and len(st.get("time_unix_usec", [])):
            v = np.asarray(st["time_unix_usec"], dtype=np.float64)
            v = v[v > 1e15]
            if len(v):
                unix = v[0] / 1e6
        if unix is None and raw.meta.get("wall_start_unix"):
            unix = raw.meta["wall_start_unix"]
    if unix is None or not math.isfinite(unix):
        return None
    try:
        return datetime.fromtimestamp(unix, tz=timezone.utc).isoformat(timespec="seconds")
    except (OverflowError, OSError, ValueError):  # a damaged clock: no start time rather than a crash
        return None


# --------------------------------------------------------------------------- modes, events


def _modes(raw: RawLog, vehicle: str | None):
    pd = _pd()
    rows_t: list[float] = []
    rows_m: list[str] = []
    rows_n: list[Any] = []
    if raw.format == "tlog":
        t = raw.tables.get("HEARTBEAT")
        if t is not None and len(t["time_s"]):
            cm = np.asarray(t["custom_mode"]).astype(np.int64)
            bm = np.asarray(t["base_mode"]).astype(np.int64)
            ok = (bm & 1) != 0  # custom mode enabled
            cm, tt = cm[ok], np.asarray(t["time_s"])[ok]
            if len(cm):
                ch = np.concatenate([[0], np.flatnonzero(cm[1:] != cm[:-1]) + 1])
                for i in ch:
                    rows_t.append(float(tt[i]))
                    rows_n.append(int(cm[i]))
                    rows_m.append(mode_name(vehicle, int(cm[i])))
    else:
        t = raw.tables.get("MODE")
        if t is not None and len(t["time_s"]):
            nums = t.get("ModeNum")
            modes = t.get("Mode")
            names = {v: k for k, v in COPTER_MODES.items()}
            for i in range(len(t["time_s"])):
                mv = modes[i] if modes is not None else None
                if isinstance(mv, str):
                    name = mv.strip()
                    num = names.get(name.upper())
                    if nums is not None:
                        num = int(nums[i])
                else:
                    num = int(nums[i]) if nums is not None else int(mv)
                    name = mode_name(vehicle, num)
                rows_t.append(float(t["time_s"][i]))
                rows_m.append(name)
                rows_n.append(num)
    return pd.DataFrame({"time_s": np.asarray(rows_t, dtype=np.float64),
                         "mode": pd.array(rows_m, dtype=object),
                         "mode_num": pd.array(rows_n, dtype="Int64")})


def _armed_and_events(raw: RawLog):
    pd = _pd()
    ev_t: list[float] = []
    ev_n: list[str] = []
    ev_i: list[Any] = []
    arm_t: list[float] = []
    arm_v: list[bool] = []
    if raw.format == "tlog":
        t = raw.tables.get("HEARTBEAT")
        if t is not None and len(t["time_s"]):
            armed = (np.asarray(t["base_mode"]).astype(np.int64) & 128) != 0
            tt = np.asarray(t["time_s"])
            arm_t.append(float(tt[0]))
            arm_v.append(bool(armed[0]))
            for i in np.flatnonzero(armed[1:] != armed[:-1]) + 1:
                arm_t.append(float(tt[i]))
                arm_v.append(bool(armed[i]))
                ev_t.append(float(tt[i]))
                ev_n.append("ARMED" if armed[i] else "DISARMED")
                ev_i.append(10 if armed[i] else 11)
    else:
        t = raw.tables.get("EV")
        if t is not None and len(t["time_s"]):
            ids = np.asarray(t["Id"]).astype(np.int64)
            for i in range(len(ids)):
                ev_t.append(float(t["time_s"][i]))
                ev_n.append(event_name(int(ids[i])))
                ev_i.append(int(ids[i]))
            armev = [(tt, n == "ARMED") for tt, n in zip(ev_t, ev_n) if n in ("ARMED", "DISARMED")]
            if armev:
                start = raw.meta.get("start_s")
                arm_t.append(float(start if start is not None else armev[0][0]))
                arm_v.append(not armev[0][1])
                for tt, a in armev:
                    if a != arm_v[-1]:
                        arm_t.append(tt)
                        arm_v.append(a)
    events = pd.DataFrame({"time_s": np.asarray(ev_t, dtype=np.float64), "event": pd.array(ev_n, dtype=object),
                           "id": pd.array(ev_i, dtype="Int64")})
    armed = pd.DataFrame({"time_s": np.asarray(arm_t, dtype=np.float64), "armed": np.asarray(arm_v, dtype=bool)})
    return events, armed


def _errors(raw: RawLog):
    pd = _pd()
    t = raw.tables.get("ERR")
    if t is None or not len(t["time_s"]) or "Subsys" not in t:
        return pd.DataFrame({"time_s": np.zeros(0), "subsys": pd.array([], dtype="Int64"),
                             "ecode": pd.array([], dtype="Int64")})
    return pd.DataFrame({"time_s": np.asarray(t["time_s"], np.float64),
                         "subsys": pd.array(np.asarray(t["Subsys"]).astype(np.int64), dtype="Int64"),
                         "ecode": pd.array(np.asarray(t["ECode"]).astype(np.int64), dtype="Int64")})


def _landed(raw: RawLog):
    pd = _pd()
    t = raw.tables.get("EXTENDED_SYS_STATE")
    rows_t, rows_s = [], []
    if t is not None and len(t["time_s"]):
        ls = np.asarray(t["landed_state"]).astype(np.int64)
        for i in np.concatenate([[0], np.flatnonzero(ls[1:] != ls[:-1]) + 1]):
            rows_t.append(float(t["time_s"][i]))
            rows_s.append(LANDED_STATES.get(int(ls[i]), f"STATE_{int(ls[i])}"))
    return pd.DataFrame({"time_s": np.asarray(rows_t, dtype=np.float64),
                         "landed_state": pd.array(rows_s, dtype=object)})


# --------------------------------------------------------------------------- kinematics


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


# --------------------------------------------------------------------------- build


def _ground_reference_time(events, th, home_t: float):
    """When the vehicle is last known to sit on the ground after arming: (time, rule).

    The first NOT_LANDED or TAKEOFF event after ``home_t``, else the first time
    after it that the throttle exceeds 0.2 (motors leaving idle), else None.
    The height reference is the median of the altitude over the 2 s before it,
    which skips the few seconds after arming in which ArduCopter's inertial-nav
    altitude converges (CTUN.Alt goes from -5.3 m to +1.2 m on the ground in
    the 3.1.3 log).
    """
    ev = events[(events["time_s"] >= home_t) & events["event"].isin(["NOT_LANDED", "TAKEOFF"])]
    if len(ev):
        return float(ev["time_s"].iloc[0]), "median over the 2 s before the first NOT_LANDED/TAKEOFF after arming"
    if th is not None:
        t, v = th[0], th[1]
        k = np.flatnonzero((t >= home_t) & (v > 0.2))
        if len(k):
            return float(t[k[0]]), "median over the 2 s before the throttle first exceeds 0.2 after arming"
    return None, None



# Physical bounds of the tidy channels: a sample beyond them (a damaged or garbage value, e.g. a CTUN
# field of 1e38 in a text log) is blanked to NaN and counted in the warnings; nothing else changes.
_LIMITS = {"position": 1e6, "altitude": 1e5, "attitude": 1e3, "rates": 100.0, "velocity": 1e3, "throttle": 10.0}


def _blank_absurd(v: np.ndarray, limit: float, what: str, counts: dict[str, int]) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    bad = np.abs(v) > limit  # NaN compares False: already missing, not counted
    if bad.any():
        v = v.copy()
        v[bad] = np.nan
        counts[what] = counts.get(what, 0) + int(bad.sum())
    return v


def _guarded(fn, default, what: str, warnings: list[str]):
    """``fn()``, or ``default()`` with a warning when the log's tables lack what ``fn`` needs.

    A damaged FMT record that could not be repaired renames or drops the
    columns of its type; that costs the tidy layer at most what it built from
    that type (e.g. no GPS position), never the read.
    """
    try:
        return fn()
    except (KeyError, IndexError, ValueError, TypeError, OverflowError) as exc:
        detail = f"missing field {exc}" if isinstance(exc, KeyError) else f"{type(exc).__name__}: {exc}"
        warnings.append(f"{what} not available: {' '.join(detail.split())[:120]} (damaged message layout?)")
        return default()


def flight_from_raw(raw: RawLog) -> Flight:
    """Build the tidy :class:`Flight` from an already-read :class:`RawLog`."""
    pd = _pd()
    warnings = list(raw.warnings)
    bare = RawLog(path=raw.path, format=raw.format)  # no tables: what each step gives for a log without them
    bad_params: list[str] = []
    params = _guarded(lambda: _params(raw, bad_params), dict, "parameters", warnings)
    if bad_params:
        shown = ", ".join(sorted(set(bad_params))[:8]) + (", ..." if len(set(bad_params)) > 8 else "")
        warnings.append(f"{len(bad_params)} parameter value(s) not finite (NaN/inf, e.g. erased flash) ignored: {shown}")
    firmware, texts = _guarded(lambda: _firmware_and_strings(raw), lambda: (None, []), "firmware strings", warnings)
    vehicle = _guarded(lambda: _vehicle(raw, firmware, params), lambda: None, "vehicle type", warnings)
    frame = _guarded(lambda: _frame_text(texts, params), lambda: None, "frame", warnings)
    meta: dict[str, Any] = {k: v for k, v in raw.meta.items() if k not in ("formats", "offsets")}
    meta["board"] = _board(texts)
    meta["gps_start_utc"] = _guarded(lambda: _gps_start_utc(raw), lambda: None, "GPS start time", warnings)
    meta["units"] = raw.units
    if bad_params:
        meta["non_finite_params"] = sorted(set(bad_params))

    modes = _guarded(lambda: _modes(raw, vehicle), lambda: _modes(bare, vehicle), "flight modes", warnings)
    events, armed = _guarded(lambda: _armed_and_events(raw), lambda: _armed_and_events(bare), "events", warnings)
    errors = _guarded(lambda: _errors(raw), lambda: _errors(bare), "ERR records", warnings)
    landed = _guarded(lambda: _landed(raw), lambda: _landed(bare), "landed state", warnings)
    blanked: dict[str, int] = {}

    first_arm = events.loc[events["event"] == "ARMED", "time_s"]
    start_s = raw.meta.get("start_s")
    home_t = float(first_arm.iloc[0]) if len(first_arm) else float(start_s if start_s is not None else 0.0)
    meta["home_time_s"] = home_t
    meta["home_rule"] = "first ARMED" if len(first_arm) else "log start (never armed)"

    gps = _guarded(lambda: _gps_fix(raw), lambda: None, "GPS position", warnings)
    has_fix = gps is not None
    if gps is not None:
        gt, glat, glon, galt = gps
        after = np.flatnonzero(gt >= home_t)
        h = after[0] if len(after) else 0
        meta["home"] = {"lat_deg": float(glat[h]), "lon_deg": float(glon[h]), "alt_amsl_m": float(galt[h]),
                        "time_s": float(gt[h])}
    else:
        meta["home"] = None

    alts = _guarded(lambda: _altitudes(raw), list, "altitude", warnings)
    alts = [(c, t, _blank_absurd(v, _LIMITS["altitude"], label, blanked), label) for c, t, v, label in alts]
    zsrc = _z_choice(alts, raw)
    xy = _guarded(lambda: _xy_source(raw, home_t, gps), lambda: None, "horizontal position", warnings)
    if xy is not None:
        xy = (xy[0], _blank_absurd(xy[1], _LIMITS["position"], xy[3], blanked),
              _blank_absurd(xy[2], _LIMITS["position"], xy[3], blanked), xy[3])
    th = _guarded(lambda: _throttle(raw), lambda: None, "throttle", warnings)
    if th is not None:
        th = (th[0], _blank_absurd(th[1], _LIMITS["throttle"], th[2], blanked), th[2])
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
        meta["z_home_offset_m"] = z0
        meta["z_reference"] = {"time_s": t_ref, "rule": rule}
        if xy is not None:
            x = _interp_gappy(zt, xy[0], xy[1])
            y = _interp_gappy(zt, xy[0], xy[2])
            src = f"{xy[3]} (x,y) + {zsrc[3]} (z)"
        else:
            x = y = np.full(len(zt), np.nan)
            src = f"{zsrc[3]} (z only; no GPS fix)"
        position = _frame({"x_m": x, "y_m": y, "z_m": z}, zt)
    elif xy is not None:
        position = _frame({"x_m": xy[1], "y_m": xy[2], "z_m": np.full(len(xy[0]), np.nan)}, xy[0])
        src = f"{xy[3]} (x,y); no altitude"
    else:
        position = _empty(["x_m", "y_m", "z_m"])
        src = None
        warnings.append("no position or altitude messages in the log")

    att = _guarded(lambda: _attitude(raw), lambda: None, "attitude", warnings)
    if att is not None:
        n_bad = int(sum(np.isnan(a).sum() for a in att[1:4]))
        if n_bad:
            blanked[att[4]] = n_bad
    attitude = (_frame({"roll_rad": att[1], "pitch_rad": att[2], "yaw_rad": att[3]}, att[0]) if att
                else _empty(["roll_rad", "pitch_rad", "yaw_rad"]))
    meta["attitude_source"] = att[4] if att else None
    rt = _guarded(lambda: _rates(raw), lambda: None, "body rates", warnings)
    if rt is not None:
        rt = (rt[0],) + tuple(_blank_absurd(a, _LIMITS["rates"], rt[4], blanked) for a in rt[1:4]) + (rt[4],)
    rates = (_frame({"p_rad_s": rt[1], "q_rad_s": rt[2], "r_rad_s": rt[3]}, rt[0]) if rt
             else _empty(["p_rad_s", "q_rad_s", "r_rad_s"]))
    meta["rates_source"] = rt[4] if rt else None
    vel = _guarded(lambda: _velocity(raw, has_fix), lambda: None, "velocity", warnings)
    if vel is not None:
        vel = (vel[0],) + tuple(_blank_absurd(a, _LIMITS["velocity"], vel[4], blanked) for a in vel[1:4]) + (vel[4],)
    if blanked:
        warnings.append("samples out of physical range (or not finite) blanked: "
                        + ", ".join(f"{k} {v}" for k, v in sorted(blanked.items())))
        meta["samples_blanked"] = dict(blanked)
    velocity = (_frame({"vn_m_s": vel[1], "ve_m_s": vel[2], "vu_m_s": vel[3]}, vel[0]) if vel
                else _empty(["vn_m_s", "ve_m_s", "vu_m_s"]))
    meta["velocity_source"] = vel[4] if vel else None
    throttle = _frame({"throttle": th[1]}, th[0]) if th else _empty(["throttle"])
    meta["throttle_source"] = th[2] if th else None

    if alts:
        frames = []
        for col, t, v, _label in alts:
            s = pd.Series(v, index=pd.Index(t, name="time_s"), name=col)
            s = s[~s.index.duplicated(keep="first")]
            frames.append(s)
        altitude = pd.concat(frames, axis=1).sort_index()
        altitude.index.name = "time_s"
        meta["altitude_sources"] = {col: label for col, _t, _v, label in alts}
    else:
        altitude = _empty([])

    flight = Flight(
        path=raw.path, format=raw.format, position=position, position_source=src, attitude=attitude,
        rates=rates, velocity=velocity, altitude=altitude, throttle=throttle, modes=modes, events=events,
        armed=armed, landed_state=landed, messages=_messages_frames(raw), message_counts=dict(raw.counts),
        params=params, firmware=firmware, vehicle=vehicle, frame=frame, warnings=warnings, meta=meta,
    )
    flight.errors = errors
    return flight


def build_flight(path: Path, raw: RawLog | None = None) -> Flight:
    """Read ``path`` (format from content) and build its :class:`Flight`."""
    if raw is None:
        raw = read_raw(path)
    return flight_from_raw(raw)
