"""What the autopilot said it was doing, decoded once: the evidence the segmentation weighs.

A :class:`~logcheck.flight.Flight` carries the autopilot's own account of the
flight next to the sensor data: flight-mode changes, the mission items an AUTO
mission started, EV events (ARMED, TAKEOFF, LAND_COMPLETE, ...), ERR records,
the MAVLink landed state and the armed state.  :func:`autopilot_evidence`
turns all of it into one :class:`AutopilotEvidence` of plain time-stamped
records with names, so that the segmentation (:mod:`logcheck.phases`) never
decodes a raw message or holds an ArduPilot number itself.

Sources and the numbers they carry (ArduCopter 3.x / 4.x, MAVLink common):

* modes: ``Flight.modes`` (already named per vehicle by the reader);
* mission items: DataFlash ``CMD`` records (``CNum`` item number, ``CId``
  MAV_CMD id; logged when an AUTO mission starts the item, item 0 is home and
  is skipped), else MAVLink ``MISSION_CURRENT.seq`` changes while in AUTO, with
  the command looked up from ``MISSION_ITEM`` / ``MISSION_ITEM_INT`` rows of
  the same ``seq`` when the log has them (``ITEM_<seq>`` when it does not);
* events: ``Flight.events`` (EV ids named by the reader; tlog ARMED/DISARMED
  from HEARTBEAT);
* land detector: LAND_COMPLETE (landed) and NOT_LANDED / TAKEOFF (in the air)
  events, and MAVLink EXTENDED_SYS_STATE ``landed_state`` (ON_GROUND = landed;
  IN_AIR, TAKEOFF, LANDING = in the air);
* crash: ERR subsystem 12 (crash check) with a non-zero code, and any event
  whose name contains CRASH;
* armed state: ``Flight.armed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

__all__ = [
    "MAV_CMD_NAMES",
    "HOLD_MODES",
    "LANDING_MODES",
    "HOVER_ITEMS",
    "MissionItem",
    "ModeSpell",
    "AutopilotEvidence",
    "autopilot_evidence",
]

#: MAV_CMD ids of the navigation items that matter for phases (MAVLink common.xml).
MAV_CMD_NAMES: dict[int, str] = {
    16: "NAV_WAYPOINT", 17: "NAV_LOITER_UNLIM", 18: "NAV_LOITER_TURNS", 19: "NAV_LOITER_TIME",
    20: "NAV_RETURN_TO_LAUNCH", 21: "NAV_LAND", 22: "NAV_TAKEOFF", 30: "NAV_CONTINUE_AND_CHANGE_ALT",
    31: "NAV_LOITER_TO_ALT", 82: "NAV_SPLINE_WAYPOINT", 92: "NAV_GUIDED_ENABLE", 93: "NAV_DELAY",
    94: "NAV_PAYLOAD_PLACE", 112: "CONDITION_DELAY", 113: "CONDITION_CHANGE_ALT", 114: "CONDITION_DISTANCE",
    115: "CONDITION_YAW", 177: "DO_JUMP", 178: "DO_CHANGE_SPEED", 183: "DO_SET_SERVO", 206: "DO_SET_CAM_TRIGG_DIST",
}

#: Modes in which the autopilot holds position when the pilot lets go of the sticks.
HOLD_MODES = frozenset({"LOITER", "POSHOLD", "POSITION", "BRAKE", "OF_LOITER", "FLOWHOLD"})
#: Modes whose whole purpose is to come down and land.
LANDING_MODES = frozenset({"LAND"})
#: Mission items during which the vehicle holds its position (a hover).
HOVER_ITEMS = frozenset({"NAV_LOITER_TIME", "NAV_LOITER_UNLIM", "NAV_DELAY"})

_ERR_CRASH_CHECK = 12
_LANDED_NAMES = {0: "UNDEFINED", 1: "ON_GROUND", 2: "IN_AIR", 3: "TAKEOFF", 4: "LANDING"}


@dataclass(frozen=True)
class MissionItem:
    """One mission item as executed: started at ``start_s``, until ``end_s`` (next item or leaving AUTO)."""

    start_s: float
    end_s: float
    seq: int
    command: int | None
    name: str
    source: str  # "CMD" or "MISSION_CURRENT"


@dataclass(frozen=True)
class ModeSpell:
    """A flight mode from ``start_s`` until the next mode change (``end_s``, or the log's end)."""

    mode: str
    start_s: float
    end_s: float


@dataclass
class AutopilotEvidence:
    """The autopilot's account of a log, as time-ordered plain records (times: s since boot).

    Attributes
    ----------
    modes : list of ModeSpell
        Every mode spell, the last one running to the end of the log.
    mission : list of MissionItem
        Mission items started by AUTO missions.
    events : list of (time_s, name)
        Every named event (ARMED, DISARMED, TAKEOFF, LAND_COMPLETE, ...).
    land_detector : list of (time_s, landed)
        The autopilot's land detector and landed state: True = on the ground.
    armed : list of (time_s, armed)
        Armed-state changes (first row the initial state when known).
    crash : list of (time_s, reason)
        Crash-check errors and crash events.
    takeoff_starts : list of (time_s, source)
        TAKEOFF events, NAV_TAKEOFF items and MAVLink TAKEOFF states.
    landing_starts : list of (time_s, source)
        LAND-mode entries, NAV_LAND items and MAVLink LANDING states.
    """

    modes: list[ModeSpell] = field(default_factory=list)
    mission: list[MissionItem] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)
    land_detector: list[tuple[float, bool]] = field(default_factory=list)
    armed: list[tuple[float, bool]] = field(default_factory=list)
    crash: list[tuple[float, str]] = field(default_factory=list)
    takeoff_starts: list[tuple[float, str]] = field(default_factory=list)
    landing_starts: list[tuple[float, str]] = field(default_factory=list)

    def modes_between(self, t0: float, t1: float) -> list[ModeSpell]:
        """The mode spells overlapping ``[t0, t1]``, clipped to it."""
        out = []
        for m in self.modes:
            a, b = max(m.start_s, t0), min(m.end_s, t1)
            if b > a or (b == a and m.start_s <= t0 <= m.end_s and t0 == t1):
                out.append(ModeSpell(m.mode, a, b))
        return out

    def mode_at(self, t: float) -> str | None:
        """The mode flown at time ``t`` (None before the first mode record)."""
        cur = None
        for m in self.modes:
            if m.start_s <= t:
                cur = m.mode
            else:
                break
        return cur

    def items_between(self, t0: float, t1: float, names=None) -> list[MissionItem]:
        """Mission items overlapping ``[t0, t1]`` (optionally only those named in ``names``)."""
        return [it for it in self.mission if it.end_s > t0 and it.start_s < t1
                and (names is None or it.name in names)]

    def marks(self) -> list[tuple[float, str]]:
        """Arm/disarm, takeoff, land-complete and crash marks for timelines, time order, no repeats."""
        keep = {"ARMED", "DISARMED", "TAKEOFF", "LAND_COMPLETE"}
        out = [(t, n) for t, n in self.events if n in keep]
        out += [(t, "CRASH") for t, _ in self.crash]
        out += [(t, s) for t, s in self.takeoff_starts + self.landing_starts if s.startswith(("NAV_", "LAND mode"))]
        out = sorted(set(out))
        # the land detector repeats LAND_COMPLETE while on the ground: keep the first of a burst
        dedup: list[tuple[float, str]] = []
        for t, n in out:
            if dedup and dedup[-1][1] == n and n == "LAND_COMPLETE" and t - dedup[-1][0] < 5.0:
                continue
            dedup.append((t, n))
        return dedup

    def to_dict(self) -> dict[str, Any]:
        return {
            "modes": [{"mode": m.mode, "start_s": _r(m.start_s), "end_s": _r(m.end_s)} for m in self.modes],
            "mission": [{"start_s": _r(i.start_s), "end_s": _r(i.end_s), "seq": i.seq, "command": i.command,
                         "name": i.name, "source": i.source} for i in self.mission],
            "events": [{"time_s": _r(t), "event": n} for t, n in self.marks()],
        }


# --------------------------------------------------------------------------- decoding


def _times(df):
    import numpy as np

    if df is None or not hasattr(df, "columns"):
        return np.zeros(0)
    if "time_s" in df.columns:
        return np.asarray(df["time_s"], dtype=float)
    return np.asarray(df.index, dtype=float)


def _rows(df, col) -> list[tuple[float, Any]]:
    """``(time, value)`` rows of one column with a finite time, in time order (file order on ties)."""
    if df is None or not hasattr(df, "columns") or col not in df.columns or len(df) == 0:
        return []
    t = _times(df)
    vals = list(df[col])
    rows = [(float(t[i]), vals[i]) for i in range(len(vals)) if math.isfinite(float(t[i]))]
    return sorted(rows, key=lambda r: r[0])  # sorted() is stable


def _numbers(df, col):
    import numpy as np

    if df is None or not hasattr(df, "columns") or col not in df.columns:
        return None
    try:
        return np.asarray(df[col].to_numpy(dtype=float, na_value=np.nan), dtype=float)
    except (TypeError, ValueError):
        return None


def _mode_spells(flight, t_end: float) -> list[ModeSpell]:
    rows = [(t, str(m).strip().upper()) for t, m in _rows(getattr(flight, "modes", None), "mode")]
    out: list[ModeSpell] = []
    for i, (t, m) in enumerate(rows):
        nxt = rows[i + 1][0] if i + 1 < len(rows) else max(t, t_end)
        if out and out[-1].mode == m:  # a repeated record of the same mode extends the spell
            out[-1] = ModeSpell(m, out[-1].start_s, nxt)
        else:
            out.append(ModeSpell(m, t, nxt))
    return out


def _command_name(cid) -> str:
    return MAV_CMD_NAMES.get(int(cid), f"MAV_CMD_{int(cid)}")


def _cmd_items(msgs) -> list[tuple[float, int, int | None, str, str]]:
    """DataFlash CMD records: ``(time, seq, command, name, source)``, home (item 0) skipped."""
    import numpy as np

    cmd = msgs.get("CMD")
    cid, cnum = _numbers(cmd, "CId"), _numbers(cmd, "CNum")
    if cid is None or len(cmd) == 0:
        return []
    t = _times(cmd)
    cnum = cnum if cnum is not None else np.arange(cid.size, dtype=float) + 1
    out = []
    for tm, c, n in zip(t, cid, cnum):
        if math.isfinite(tm) and math.isfinite(c) and math.isfinite(n) and int(n) != 0:
            out.append((float(tm), int(n), int(c), _command_name(c), "CMD"))
    return out


def _mavlink_items(msgs, modes: list[ModeSpell]) -> list[tuple[float, int, int | None, str, str]]:
    """MISSION_CURRENT seq changes while in AUTO, commands from MISSION_ITEM(_INT) rows."""
    import numpy as np

    cur = msgs.get("MISSION_CURRENT")
    seq = _numbers(cur, "seq")
    if seq is None or len(cur) == 0:
        return []
    known: dict[int, int] = {}
    for name in ("MISSION_ITEM", "MISSION_ITEM_INT"):
        s, c = _numbers(msgs.get(name), "seq"), _numbers(msgs.get(name), "command")
        if s is not None and c is not None:
            for a, b in zip(s, c):
                if math.isfinite(a) and math.isfinite(b):
                    known[int(a)] = int(b)
    t = _times(cur)
    ok = np.isfinite(t) & np.isfinite(seq)
    order = np.argsort(t[ok], kind="stable")
    t, seq = t[ok][order], seq[ok][order].astype(np.int64)
    in_auto = np.zeros(t.size, dtype=bool)
    for m in modes:
        if m.mode == "AUTO":
            in_auto |= (t >= m.start_s) & (t < m.end_s)
    # an item starts where seq changes inside AUTO, or at the first row of an AUTO stretch
    prev_seq = np.concatenate(([-1], seq[:-1]))
    prev_auto = np.concatenate(([False], in_auto[:-1]))
    start = in_auto & ((seq != prev_seq) | ~prev_auto) & (seq != 0)
    out = []
    for tm, s in zip(t[start], seq[start]):
        c = known.get(int(s))
        out.append((float(tm), int(s), c, _command_name(c) if c is not None else f"ITEM_{int(s)}",
                    "MISSION_CURRENT"))
    return out


def _mission(flight, modes: list[ModeSpell], t_end: float) -> list[MissionItem]:
    msgs = getattr(flight, "messages", None) or {}
    if not isinstance(msgs, Mapping):
        return []
    raw = _cmd_items(msgs) or _mavlink_items(msgs, modes)
    raw.sort(key=lambda r: r[0])
    out = []
    for i, (t, seq, c, name, src) in enumerate(raw):
        end = raw[i + 1][0] if i + 1 < len(raw) else t_end
        # the item also ends when the vehicle leaves AUTO
        for m in modes:
            if m.start_s > t and m.mode != "AUTO":
                end = min(end, m.start_s)
                break
        out.append(MissionItem(t, max(end, t), seq, c, name, src))
    return out


def _landed_name(v) -> str:
    s = str(v).strip().upper()
    if s.lstrip("-").isdigit():
        return _LANDED_NAMES.get(int(s), s)
    return s.replace("MAV_LANDED_STATE_", "")


def _crashes(flight) -> list[tuple[float, str]]:
    out: list[tuple[float, str]] = []
    err = getattr(flight, "errors", None)
    cols = ("subsys", "ecode")
    if err is None or not hasattr(err, "columns") or "subsys" not in err.columns:
        msgs = getattr(flight, "messages", None) or {}
        err = msgs.get("ERR") if isinstance(msgs, Mapping) else None
        cols = ("Subsys", "ECode")
    sub = _numbers(err, cols[0])
    if sub is not None and len(err):
        code = _numbers(err, cols[1])
        t = _times(err)
        for i in range(sub.size):
            c = code[i] if code is not None else 1.0
            if sub[i] == _ERR_CRASH_CHECK and c != 0 and math.isfinite(t[i]):
                out.append((float(t[i]), "crash check error"))
    return out


def autopilot_evidence(flight) -> AutopilotEvidence:
    """Decode the autopilot's modes, mission items, events, land detector, arm state and crashes.

    Works on any object with the :class:`~logcheck.flight.Flight` attributes;
    missing or malformed tables give empty lists (the segmentation then relies
    on the kinematics alone).
    """
    ends = [getattr(flight, "end_s", None)]
    for name in ("position", "altitude"):
        t = _times(getattr(flight, name, None))
        if t.size:
            ends.append(float(t[-1]))
    t_end = max([e for e in ends if e is not None and math.isfinite(e)], default=0.0)
    ev = AutopilotEvidence()
    ev.modes = _mode_spells(flight, t_end)
    ev.mission = _mission(flight, ev.modes, t_end)
    ev.events = [(t, str(n).strip().upper()) for t, n in _rows(getattr(flight, "events", None), "event")]
    ev.armed = [(t, bool(a)) for t, a in _rows(getattr(flight, "armed", None), "armed")]
    ev.crash = _crashes(flight) + [(t, n) for t, n in ev.events if "CRASH" in n]
    for t, n in ev.events:
        if n == "LAND_COMPLETE":
            ev.land_detector.append((t, True))
        elif n in ("NOT_LANDED", "TAKEOFF"):
            ev.land_detector.append((t, False))
        if n == "TAKEOFF":
            ev.takeoff_starts.append((t, "TAKEOFF event"))
    for t, v in _rows(getattr(flight, "landed_state", None), "landed_state"):
        name = _landed_name(v)
        if name == "ON_GROUND":
            ev.land_detector.append((t, True))
        elif name in ("IN_AIR", "TAKEOFF", "LANDING"):
            ev.land_detector.append((t, False))
        if name == "LANDING":
            ev.landing_starts.append((t, "MAVLink LANDING state"))
        elif name == "TAKEOFF":
            ev.takeoff_starts.append((t, "MAVLink TAKEOFF state"))
    ev.landing_starts += [(m.start_s, "LAND mode") for m in ev.modes if m.mode in LANDING_MODES]
    for it in ev.mission:
        if it.name == "NAV_LAND":
            ev.landing_starts.append((it.start_s, "NAV_LAND item"))
        elif it.name == "NAV_TAKEOFF":
            ev.takeoff_starts.append((it.start_s, "NAV_TAKEOFF item"))
    ev.land_detector.sort(key=lambda r: r[0])
    ev.landing_starts.sort()
    ev.takeoff_starts.sort()
    ev.crash.sort()
    return ev


def _r(x, nd: int = 3):
    if x is None or not math.isfinite(float(x)):
        return None
    return round(float(x), nd)
