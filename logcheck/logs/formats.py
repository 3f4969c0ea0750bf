"""DataFlash format characters, unit tables for old logs, and name tables.

The format-character table follows ArduPilot's ``LogStructure.h`` (and what
pymavlink's ``DFReader`` does with it): each character gives the packed C type
and an optional *format* multiplier.  Only these multipliers are applied to
values; FMTU multipliers change the unit label only (as in pymavlink).

pymavlink applies a multiplier ``m`` in ``(0, 1)`` by *dividing* by ``1/m``
(``1/0.01 == 100.0``, ``1/1e-7 == 1e7`` exactly in binary64), which rounds
differently from multiplying by ``m``.  :data:`FORMAT_CHARS` stores the divisor so
logcheck's values are bit-identical to pymavlink's.
"""

from __future__ import annotations

# char -> (numpy dtype string, divisor or None, kind)
# kind: "int", "float", "str", "array", "mode"
FORMAT_CHARS: dict[str, tuple[str, float | None, str]] = {
    "a": ("<i2", None, "array"),  # int16[32]
    "b": ("i1", None, "int"),
    "B": ("u1", None, "int"),
    "h": ("<i2", None, "int"),
    "H": ("<u2", None, "int"),
    "i": ("<i4", None, "int"),
    "I": ("<u4", None, "int"),
    "q": ("<i8", None, "int"),
    "Q": ("<u8", None, "int"),
    "f": ("<f4", None, "float"),
    "d": ("<f8", None, "float"),
    "g": ("<f2", None, "float"),
    "n": ("S4", None, "str"),
    "N": ("S16", None, "str"),
    "Z": ("S64", None, "str"),
    "c": ("<i2", 100.0, "float"),
    "C": ("<u2", 100.0, "float"),
    "e": ("<i4", 100.0, "float"),
    "E": ("<u4", 100.0, "float"),
    "L": ("<i4", 1.0e7, "float"),
    "M": ("i1", None, "mode"),
}

#: Size in bytes of each format character's packed value.
FORMAT_SIZES: dict[str, int] = {
    "a": 64, "b": 1, "B": 1, "h": 2, "H": 2, "i": 4, "I": 4, "q": 8, "Q": 8,
    "f": 4, "d": 8, "g": 2, "n": 4, "N": 16, "Z": 64,
    "c": 2, "C": 2, "e": 4, "E": 4, "L": 4, "M": 1,
}


def payload_size(fmt: str) -> int | None:
    """Packed size in bytes of a DataFlash format string, or None if a char is unknown."""
    total = 0
    for ch in fmt:
        size = FORMAT_SIZES.get(ch)
        if size is None:
            return None
        total += size
    return total


# Units of the fields of old (pre-FMTU) ArduCopter logs after format scaling,
# keyed by (message, field).  Checked against ArduCopter 3.0-3.3 Log.pde and the
# notes in ../shared/notes/ardupilot_logs.md.  Newer logs carry FMTU/UNIT tables.
_DEG = "deg"
OLD_UNITS: dict[str, dict[str, str]] = {
    "ATT": {"DesRoll": _DEG, "Roll": _DEG, "DesPitch": _DEG, "Pitch": _DEG, "DesYaw": _DEG, "Yaw": _DEG,
            "RollIn": _DEG, "PitchIn": _DEG, "YawIn": _DEG, "NavYaw": _DEG},
    "AHR2": {"Roll": _DEG, "Pitch": _DEG, "Yaw": _DEG, "Alt": "m", "Lat": "deglatitude", "Lng": "deglongitude"},
    "CTUN": {"DAlt": "m", "Alt": "m", "BarAlt": "m", "DSAlt": "m", "SAlt": "m", "SonAlt": "m", "WPAlt": "m",
             "DCRt": "cm/s", "CRt": "cm/s", "CRate": "cm/s", "DCRate": "cm/s"},
    "NTUN": {"DPosX": "cm", "DPosY": "cm", "PosX": "cm", "PosY": "cm", "DVelX": "cm/s", "DVelY": "cm/s",
             "VelX": "cm/s", "VelY": "cm/s", "DAccX": "cm/s/s", "DAccY": "cm/s/s", "WPDst": "m", "WPBrg": _DEG},
    "GPS": {"Lat": "deglatitude", "Lng": "deglongitude", "RelAlt": "m", "Alt": "m", "Spd": "m/s", "GCrs": _DEG,
            "VZ": "m/s", "T": "ms", "TimeMS": "ms"},
    "BARO": {"Alt": "m", "Press": "Pa", "Temp": "degC", "CRt": "m/s"},
    "BAR2": {"Alt": "m", "Press": "Pa", "Temp": "degC", "CRt": "m/s"},
    "IMU": {"GyrX": "rad/s", "GyrY": "rad/s", "GyrZ": "rad/s", "AccX": "m/s/s", "AccY": "m/s/s", "AccZ": "m/s/s"},
    "EKF1": {"Roll": _DEG, "Pitch": _DEG, "Yaw": _DEG, "VN": "m/s", "VE": "m/s", "VD": "m/s",
             "PN": "m", "PE": "m", "PD": "m", "GX": "deg/s", "GY": "deg/s", "GZ": "deg/s"},
    "RATE": {"RDes": "deg/s", "R": "deg/s", "PDes": "deg/s", "P": "deg/s", "YDes": "deg/s", "Y": "deg/s"},
    "CURR": {"Volt": "cV", "Curr": "cA", "Vcc": "mV", "CurrTot": "mAh"},
    "RCIN": {f"C{i}": "us" for i in range(1, 15)},
    "RCOU": {**{f"Ch{i}": "us" for i in range(1, 15)}, **{f"C{i}": "us" for i in range(1, 15)}},
}
for _name in ("IMU2", "IMU3"):
    OLD_UNITS[_name] = OLD_UNITS["IMU"]
for _name in ("MAG", "MAG2", "MAG3"):
    OLD_UNITS[_name] = {}


def old_unit(msg: str, field: str) -> str:
    """Unit label for a field of an old log without FMTU ('' when unknown)."""
    if field in ("TimeMS",) and msg != "GPS":
        return "ms"
    if field == "TimeUS":
        return "us"
    return OLD_UNITS.get(msg, {}).get(field, "")


#: ArduCopter flight-mode numbers (MODE.Mode / ModeNum, HEARTBEAT.custom_mode).
COPTER_MODES: dict[int, str] = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE",
    8: "POSITION", 9: "LAND", 10: "OF_LOITER", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE",
    16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL",
    22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL",
    28: "TURTLE",
}

#: ArduPlane flight-mode numbers (used only when the log is a plane's).
PLANE_MODES: dict[int, str] = {
    0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FBWA", 6: "FBWB", 7: "CRUISE",
    8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER", 13: "TAKEOFF", 14: "AVOID_ADSB", 15: "GUIDED",
    17: "QSTABILIZE", 18: "QHOVER", 19: "QLOITER", 20: "QLAND", 21: "QRTL", 22: "QAUTOTUNE", 23: "QACRO",
    24: "THERMAL",
}

#: ArduRover flight-mode numbers.
ROVER_MODES: dict[int, str] = {
    0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW", 7: "SIMPLE", 10: "AUTO",
    11: "RTL", 12: "SMART_RTL", 15: "GUIDED",
}


def mode_name(vehicle: str | None, number: int) -> str:
    """Name of flight mode ``number`` for ``vehicle`` (``copter`` by default), or ``MODE_<n>``."""
    table = {"plane": PLANE_MODES, "rover": ROVER_MODES}.get(vehicle or "copter", COPTER_MODES)
    return table.get(int(number), f"MODE_{int(number)}")


#: ArduCopter DataFlash EV ids (3.x and 4.x share the low numbers).
EVENT_NAMES: dict[int, str] = {
    7: "AP_STATE", 8: "SYSTEM_TIME_SET", 9: "INIT_SIMPLE_BEARING", 10: "ARMED", 11: "DISARMED",
    15: "AUTO_ARMED", 16: "TAKEOFF", 17: "LAND_COMPLETE_MAYBE", 18: "LAND_COMPLETE", 19: "LOST_GPS",
    21: "FLIP_START", 22: "FLIP_END", 25: "SET_HOME", 26: "SIMPLE_ON", 27: "SIMPLE_OFF", 28: "NOT_LANDED",
    29: "SUPERSIMPLE_ON", 30: "AUTOTUNE_INITIALISED", 31: "AUTOTUNE_OFF", 32: "AUTOTUNE_RESTART",
    33: "AUTOTUNE_SUCCESS", 34: "AUTOTUNE_FAILED", 35: "AUTOTUNE_REACHED_LIMIT", 36: "AUTOTUNE_PILOT_TESTING",
    37: "AUTOTUNE_SAVEDGAINS", 38: "SAVE_TRIM", 39: "SAVEWP_ADD_WP", 41: "FENCE_ENABLE", 42: "FENCE_DISABLE",
    43: "ACRO_TRAINER_DISABLED", 44: "ACRO_TRAINER_LEVELING", 45: "ACRO_TRAINER_LIMITED",
    46: "GRIPPER_GRAB", 47: "GRIPPER_RELEASE", 49: "PARACHUTE_DISABLED", 50: "PARACHUTE_ENABLED",
    51: "PARACHUTE_RELEASED", 52: "LANDING_GEAR_DEPLOYED", 53: "LANDING_GEAR_RETRACTED",
    54: "MOTORS_EMERGENCY_STOPPED", 55: "MOTORS_EMERGENCY_STOP_CLEARED", 56: "MOTORS_INTERLOCK_DISABLED",
    57: "MOTORS_INTERLOCK_ENABLED", 58: "ROTOR_RUNUP_COMPLETE", 59: "ROTOR_SPEED_BELOW_CRITICAL",
    60: "EKF_ALT_RESET", 61: "LAND_CANCELLED_BY_PILOT", 62: "EKF_YAW_RESET", 63: "AVOIDANCE_ADSB_ENABLE",
    64: "AVOIDANCE_ADSB_DISABLE", 65: "AVOIDANCE_PROXIMITY_ENABLE", 66: "AVOIDANCE_PROXIMITY_DISABLE",
    67: "GPS_PRIMARY_CHANGED",
}


def event_name(ev_id: int) -> str:
    """Name of DataFlash EV id ``ev_id`` or ``EV_<id>``."""
    return EVENT_NAMES.get(int(ev_id), f"EV_{int(ev_id)}")


#: MAVLink EXTENDED_SYS_STATE.landed_state names.
LANDED_STATES: dict[int, str] = {0: "UNDEFINED", 1: "ON_GROUND", 2: "IN_AIR", 3: "TAKEOFF", 4: "LANDING"}

#: MAV_TYPE -> logcheck vehicle name.
MAV_TYPE_VEHICLE: dict[int, str] = {
    1: "plane", 2: "copter", 3: "copter", 4: "copter", 10: "rover", 11: "boat", 12: "sub", 13: "copter",
    14: "copter", 15: "copter", 19: "plane", 20: "plane", 21: "plane", 22: "plane", 23: "plane",
    24: "plane", 25: "plane", 29: "copter",
}
