"""The vehicle's discrete state over time: flight modes, arming, events, errors, landed state.

Each table is built from the messages in which the autopilot reports its own
state: MODE, EV and ERR in DataFlash logs; HEARTBEAT (custom mode, armed bit)
and EXTENDED_SYS_STATE in tlogs.  The module also holds the two times derived
from those states that the rest of the tidy layer needs: the home time (first
arming) and the time the vehicle last sat on the ground before lift-off.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import RawLog
from .formats import COPTER_MODES, LANDED_STATES, event_name, mode_name
from .frames import _pd
from .guards import _guarded

def _modes(raw: RawLog, vehicle: str | None) -> dict[str, Any]:
    """Mode changes as plain columns ``time_s`` (float64 array), ``mode`` and ``mode_num`` (lists)."""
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
    return {"time_s": np.asarray(rows_t, dtype=np.float64), "mode": rows_m, "mode_num": rows_n}


def _armed_and_events(raw: RawLog) -> tuple[dict[str, Any], dict[str, Any]]:
    """Events (``time_s, event, id``) and armed-state changes (``time_s, armed``) as plain columns."""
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
    events = {"time_s": np.asarray(ev_t, dtype=np.float64), "event": ev_n, "id": ev_i}
    armed = {"time_s": np.asarray(arm_t, dtype=np.float64), "armed": np.asarray(arm_v, dtype=bool)}
    return events, armed


def _errors(raw: RawLog) -> dict[str, Any]:
    """ERR records as plain columns ``time_s, subsys, ecode`` (int64 arrays)."""
    t = raw.tables.get("ERR")
    if t is None or not len(t["time_s"]) or "Subsys" not in t:
        return {"time_s": np.zeros(0), "subsys": np.zeros(0, np.int64), "ecode": np.zeros(0, np.int64)}
    return {"time_s": np.asarray(t["time_s"], np.float64), "subsys": np.asarray(t["Subsys"]).astype(np.int64),
            "ecode": np.asarray(t["ECode"]).astype(np.int64)}


def _landed(raw: RawLog) -> dict[str, Any]:
    """EXTENDED_SYS_STATE landed-state changes as plain columns ``time_s, landed_state``."""
    t = raw.tables.get("EXTENDED_SYS_STATE")
    rows_t, rows_s = [], []
    if t is not None and len(t["time_s"]):
        ls = np.asarray(t["landed_state"]).astype(np.int64)
        for i in np.concatenate([[0], np.flatnonzero(ls[1:] != ls[:-1]) + 1]):
            rows_t.append(float(t["time_s"][i]))
            rows_s.append(LANDED_STATES.get(int(ls[i]), f"STATE_{int(ls[i])}"))
    return {"time_s": np.asarray(rows_t, dtype=np.float64), "landed_state": rows_s}


def _state_frames(modes, events, armed, errors, landed):
    """The pandas tables of :func:`_states`' columns (the only step of this module that needs pandas).

    Returns
    -------
    modes, events, armed, errors, landed : pandas.DataFrame
    """
    pd = _pd()
    return (
        pd.DataFrame({"time_s": modes["time_s"], "mode": pd.array(modes["mode"], dtype=object),
                      "mode_num": pd.array(modes["mode_num"], dtype="Int64")}),
        pd.DataFrame({"time_s": events["time_s"], "event": pd.array(events["event"], dtype=object),
                      "id": pd.array(events["id"], dtype="Int64")}),
        pd.DataFrame({"time_s": armed["time_s"], "armed": armed["armed"]}),
        pd.DataFrame({"time_s": errors["time_s"], "subsys": pd.array(errors["subsys"], dtype="Int64"),
                      "ecode": pd.array(errors["ecode"], dtype="Int64")}),
        pd.DataFrame({"time_s": landed["time_s"], "landed_state": pd.array(landed["landed_state"], dtype=object)}),
    )


def _ground_reference_time(events, th, home_t: float):
    """When the vehicle is last known to sit on the ground after arming: (time, rule).

    The first NOT_LANDED or TAKEOFF event after ``home_t``, else the first time
    after it that the throttle exceeds 0.2 (motors leaving idle), else None.
    The height reference is the median of the altitude over the 2 s before it,
    which skips the few seconds after arming in which ArduCopter's inertial-nav
    altitude converges (CTUN.Alt goes from -5.3 m to +1.2 m on the ground in
    the 3.1.3 log).
    """
    for t, name in zip(events["time_s"], events["event"]):
        if t >= home_t and name in ("NOT_LANDED", "TAKEOFF"):
            return float(t), "median over the 2 s before the first NOT_LANDED/TAKEOFF after arming"
    if th is not None:
        t, v = th[0], th[1]
        k = np.flatnonzero((t >= home_t) & (v > 0.2))
        if len(k):
            return float(t[k[0]]), "median over the 2 s before the throttle first exceeds 0.2 after arming"
    return None, None


def _home_time(events, start_s: float | None) -> tuple[float, str]:
    """The home time, the first ARMED event (else the log start, else 0), and the rule that gave it.

    Parameters
    ----------
    events : dict
        The events' columns (``time_s``, ``event``) from :func:`_states`.
    start_s : float or None
        First timestamp of the log.

    Returns
    -------
    home_t : float
    rule : str
    """
    for t, name in zip(events["time_s"], events["event"]):
        if name == "ARMED":
            return float(t), "first ARMED"
    return float(start_s if start_s is not None else 0.0), "log start (never armed)"


def _states(raw: RawLog, vehicle: str | None, warnings: list[str]):
    """Every state table of the log, each falling back to its empty form when the log's layout is damaged.

    Parameters
    ----------
    raw : RawLog
        The log as read.
    vehicle : str or None
        Vehicle type, to name the modes.
    warnings : list of str
        Appended to when a table could not be built.

    Returns
    -------
    modes, events, armed, errors, landed : dict
        Plain columns (numpy arrays and lists); :func:`_state_frames` makes the pandas tables.
    """
    bare = RawLog(path=raw.path, format=raw.format)  # no tables: what each step gives for a log without them
    modes = _guarded(lambda: _modes(raw, vehicle), lambda: _modes(bare, vehicle), "flight modes", warnings)
    events, armed = _guarded(lambda: _armed_and_events(raw), lambda: _armed_and_events(bare), "events", warnings)
    errors = _guarded(lambda: _errors(raw), lambda: _errors(bare), "ERR records", warnings)
    landed = _guarded(lambda: _landed(raw), lambda: _landed(bare), "landed state", warnings)
    return modes, events, armed, errors, landed
