"""What a log says about itself: firmware, vehicle, frame, board, parameters, start time.

These are read from the log's text messages (MSG, STATUSTEXT, VER and the
text-log preamble), its parameter records (PARM, PARAM_VALUE) and its GPS or
system clock, never from the flight data.  :func:`_metadata` gathers all of
them, with the warnings they raise, into the identity fields and the first
entries of ``Flight.meta``.
"""

from __future__ import annotations

import math
import re
from datetime import datetime, timezone
from typing import Any

import numpy as np

from . import RawLog
from .frames import _col
from .guards import _guarded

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


def _metadata(raw: RawLog, warnings: list[str]):
    """The identity of the log and the start of ``Flight.meta``.

    Parameters
    ----------
    raw : RawLog
        The log as read.
    warnings : list of str
        Appended to: steps that failed on a damaged layout, non-finite parameters.

    Returns
    -------
    params : dict of str to float
    firmware, vehicle, frame : str or None
    meta : dict
        The reader's metadata (without the FMT table and offsets), ``board``,
        ``gps_start_utc``, ``units`` and, when there were any, ``non_finite_params``.
    """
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
    return params, firmware, vehicle, frame, meta
