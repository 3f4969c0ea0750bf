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


# Message layouts ArduPilot has written, name -> ((format, columns), ...).  Collected from the FMT
# records of ArduCopter 3.0.1, 3.1, 3.1.3, 3.2 (logcheck's writer), 3.3-dev and 4.0.2 logs; used only to
# cross-check and repair damaged FMT records (logcheck.logs.dataflash_bin), never to override an intact one.
KNOWN_LAYOUTS: dict[str, tuple[tuple[str, str], ...]] = {
    'ACC1': (('IIfff', 'TimeMS,TimeUS,AccX,AccY,AccZ'), ('QQfff', 'TimeUS,SampleUS,AccX,AccY,AccZ'),),
    'ACC2': (('IIfff', 'TimeMS,TimeUS,AccX,AccY,AccZ'), ('QQfff', 'TimeUS,SampleUS,AccX,AccY,AccZ'),),
    'ACC3': (('IIfff', 'TimeMS,TimeUS,AccX,AccY,AccZ'), ('QQfff', 'TimeUS,SampleUS,AccX,AccY,AccZ'),),
    'ADSB': (('QIiiiHHhH', 'TimeUS,ICAO_address,Lat,Lng,Alt,Heading,Hor_vel,Ver_vel,Squark'),),
    'AHR2': (
        ('IccCfLL', 'TimeMS,Roll,Pitch,Yaw,Alt,Lat,Lng'),
        ('QccCfLLffff', 'TimeUS,Roll,Pitch,Yaw,Alt,Lat,Lng,Q1,Q2,Q3,Q4'),
    ),
    'ARM': (('QBH', 'TimeUS,ArmState,ArmChecks'),),
    'ARSP': (
        ('Iffcff', 'TimeMS,Airspeed,DiffPress,Temp,RawPress,Offset'),
        ('QffcffBBfB', 'TimeUS,Airspeed,DiffPress,Temp,RawPress,Offset,U,Health,Hfp,Pri'),
    ),
    'ASP2': (('QffcffBBfB', 'TimeUS,Airspeed,DiffPress,Temp,RawPress,Offset,U,Health,Hfp,Pri'),),
    'ATDE': (('Iff', 'TimeMS,Angle,Rate'), ('cf', 'Angle,Rate'),),
    'ATT': (
        ('IccccCC', 'TimeMS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw'),
        ('IccccCCCC', 'TimeMS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw'),
        ('QccccCCCC', 'TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw'),
        ('cccccCC', 'RollIn,Roll,PitchIn,Pitch,YawIn,Yaw,NavYaw'),
    ),
    'ATUN': (
        ('BBfffff', 'Axis,TuneStep,RateMin,RateMax,RPGain,RDGain,SPGain'),
        ('IBBffffff', 'TimeMS,Axis,TuneStep,RateTarg,RateMin,RateMax,RP,RD,SP'),
    ),
    'BAR2': (
        ('Iffcf', 'TimeMS,Alt,Press,Temp,CRt'),
        ('QffcfIffB', 'TimeUS,Alt,Press,Temp,CRt,SMS,Offset,GndTemp,Health'),
    ),
    'BAR3': (('QffcfIffB', 'TimeUS,Alt,Press,Temp,CRt,SMS,Offset,GndTemp,Health'),),
    'BARO': (
        ('Iffc', 'TimeMS,Alt,Press,Temp'),
        ('Iffcf', 'TimeMS,Alt,Press,Temp,CRt'),
        ('QffcfIffB', 'TimeUS,Alt,Press,Temp,CRt,SMS,Offset,GndTemp,Health'),
    ),
    'BAT': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BAT2': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BAT3': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BAT4': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BAT5': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BAT6': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BAT7': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BAT8': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BAT9': (('Qfffffcf', 'TimeUS,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res'),),
    'BCL': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCL2': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCL3': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCL4': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCL5': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCL6': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCL7': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCL8': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCL9': (('QfHHHHHHHHHH', 'TimeUS,Volt,V1,V2,V3,V4,V5,V6,V7,V8,V9,V10'),),
    'BCN': (('QBBfffffff', 'TimeUS,Health,Cnt,D0,D1,D2,D3,PosX,PosY,PosZ'),),
    'CAM': (
        ('IHLLeccC', 'GPSTime,GPSWeek,Lat,Lng,Alt,Roll,Pitch,Yaw'),
        ('IHLLeeccC', 'GPSTime,GPSWeek,Lat,Lng,Alt,RelAlt,Roll,Pitch,Yaw'),
        ('ILLeccC', 'GPSTime,Lat,Lng,Alt,Roll,Pitch,Yaw'),
        ('QIHLLeeeccC', 'TimeUS,GPSTime,GPSWeek,Lat,Lng,Alt,RelAlt,GPSAlt,Roll,Pitch,Yaw'),
    ),
    'CESC': (('QBIfffiB', 'TimeUS,Id,ECnt,Voltage,Curr,Temp,RPM,Pow'),),
    'CMD': (
        ('BBBBBeLL', 'CTot,CNum,CId,COpt,Prm1,Alt,Lat,Lng'),
        ('IHHHfffffff', 'TimeMS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt'),
        ('QHHHffffLLfB', 'TimeUS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt,Frame'),
    ),
    'CSRV': (('QBfffB', 'TimeUS,Id,Pos,Force,Speed,Pow'),),
    'CTRL': (('Qfffff', 'TimeUS,RMSRollP,RMSRollD,RMSPitchP,RMSPitchD,RMSYaw'),),
    'CTUN': (
        ('Ihhhffecchh', 'TimeMS,ThrIn,AngBst,ThrOut,DAlt,Alt,BarAlt,DSAlt,SAlt,DCRt,CRt'),
        ('Qffffffefffhhf', 'TimeUS,ThI,ABst,ThO,ThH,DAlt,Alt,BAlt,DSAlt,SAlt,TAlt,DCRt,CRt,N'),
        ('hcefchhhh', 'ThrIn,SonAlt,BarAlt,WPAlt,DesSonAlt,AngBst,CRate,ThrOut,DCRate'),
        ('hcefhhhhh', 'ThrIn,SonAlt,BarAlt,WPAlt,NavThr,AngBst,CRate,ThrOut,DCRate'),
    ),
    'CURR': (
        ('IhIhhhf', 'TimeMS,ThrOut,ThrInt,Volt,Curr,Vcc,CurrTot'),
        ('IhhhHfh', 'TimeMS,Throttle,Volt,Curr,Vcc,CurrTot,Volt2'),
        ('hIhhhf', 'Thr,ThrInt,Volt,Curr,Vcc,CurrTot'),
        ('hIhhhf', 'ThrOut,ThrInt,Volt,Curr,Vcc,CurrTot'),
    ),
    'D16': (('Bh', 'Id,Value'), ('QBh', 'TimeUS,Id,Value'),),
    'D32': (('Bi', 'Id,Value'), ('QBi', 'TimeUS,Id,Value'),),
    'DFLT': (('Bf', 'Id,Value'), ('QBf', 'TimeUS,Id,Value'),),
    'DMP': (('ccccCC', 'DCMRoll,DMPRoll,DCMPtch,DMPPtch,DCMYaw,DMPYaw'),),
    'DMS': (
        ('IIIIIBBBBBBBBB', 'TimeMS,N,Dp,RT,RS,Fa,Fmn,Fmx,Pa,Pmn,Pmx,Sa,Smn,Smx'),
        ('IIIIIBBBBBBBBBB', 'TimeMS,N,Dp,RT,RS,Er,Fa,Fmn,Fmx,Pa,Pmn,Pmx,Sa,Smn,Smx'),
    ),
    'DSF': (('QIHIIII', 'TimeUS,Dp,Blk,Bytes,FMn,FMx,FAv'),),
    'DSTL': (('QBfLLeccfeffff', 'TimeUS,Stg,THdg,Lat,Lng,Alt,XT,Travel,L1I,Loiter,Des,P,I,D'),),
    'DU16': (('BH', 'Id,Value'), ('QBH', 'TimeUS,Id,Value'),),
    'DU32': (('BI', 'Id,Value'), ('QBI', 'TimeUS,Id,Value'),),
    'EKF1': (('IccCffffffccc', 'TimeMS,Roll,Pitch,Yaw,VN,VE,VD,PN,PE,PD,GX,GY,GZ'),),
    'EKF2': (
        ('Ibbbcchhhhhh', 'TimeMS,AX,AY,AZ,VWN,VWE,MN,ME,MD,MX,MY,MZ'),
        ('Ibbbcchhhhhh', 'TimeMS,Ratio,AZ1bias,AZ2bias,VWN,VWE,MN,ME,MD,MX,MY,MZ'),
    ),
    'EKF3': (('Icccccchhhc', 'TimeMS,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IVT'),),
    'EKF4': (
        ('IcccccccbbBB', 'TimeMS,SV,SP,SH,SMX,SMY,SMZ,SVT,OFN,EFE,FS,DS'),
        ('IcccccccbbBBH', 'TimeMS,SV,SP,SH,SMX,SMY,SMZ,SVT,OFN,EFE,FS,TS,SS'),
    ),
    'EKF5': (('IBhhhcccCC', 'TimeMS,normInnov,FIX,FIY,AFI,HAGL,offset,RI,meaRng,errHAGL'),),
    'ERR': (('BB', 'Subsys,ECode'), ('QBB', 'TimeUS,Subsys,ECode'),),
    'ESC1': (('Icccc', 'TimeMS,RPM,Volt,Curr,Temp'), ('QeCCcH', 'TimeUS,RPM,Volt,Curr,Temp,CTot'),),
    'ESC2': (('Icccc', 'TimeMS,RPM,Volt,Curr,Temp'), ('QeCCcH', 'TimeUS,RPM,Volt,Curr,Temp,CTot'),),
    'ESC3': (('Icccc', 'TimeMS,RPM,Volt,Curr,Temp'), ('QeCCcH', 'TimeUS,RPM,Volt,Curr,Temp,CTot'),),
    'ESC4': (('Icccc', 'TimeMS,RPM,Volt,Curr,Temp'), ('QeCCcH', 'TimeUS,RPM,Volt,Curr,Temp,CTot'),),
    'ESC5': (('Icccc', 'TimeMS,RPM,Volt,Curr,Temp'), ('QeCCcH', 'TimeUS,RPM,Volt,Curr,Temp,CTot'),),
    'ESC6': (('Icccc', 'TimeMS,RPM,Volt,Curr,Temp'), ('QeCCcH', 'TimeUS,RPM,Volt,Curr,Temp,CTot'),),
    'ESC7': (('Icccc', 'TimeMS,RPM,Volt,Curr,Temp'), ('QeCCcH', 'TimeUS,RPM,Volt,Curr,Temp,CTot'),),
    'ESC8': (('Icccc', 'TimeMS,RPM,Volt,Curr,Temp'), ('QeCCcH', 'TimeUS,RPM,Volt,Curr,Temp,CTot'),),
    'EV': (('B', 'Id'), ('QB', 'TimeUS,Id'),),
    'FMTU': (('QBNN', 'TimeUS,FmtType,UnitIds,MultIds'),),
    'GMB1': (('Iffffffffff', 'TimeMS,dt,dax,day,daz,dvx,dvy,dvz,jx,jy,jz'),),
    'GMB2': (('IBfffffffff', 'TimeMS,es,ex,ey,ez,rx,ry,rz,tx,ty,tz'),),
    'GMB3': (('Ihhh', 'TimeMS,rl_torque_cmd,el_torque_cmd,az_torque_cmd'),),
    'GPA': (('QCCCCfBIH', 'TimeUS,VDop,HAcc,VAcc,SAcc,YAcc,VV,SMS,Delta'),),
    'GPA2': (('QCCCCfBIH', 'TimeUS,VDop,HAcc,VAcc,SAcc,YAcc,VV,SMS,Delta'),),
    'GPAB': (('QCCCCfBIH', 'TimeUS,VDop,HAcc,VAcc,SAcc,YAcc,VV,SMS,Delta'),),
    'GPS': (
        ('BIBcLLeeEe', 'Status,Time,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs'),
        ('BIHBcLLeeEefI', 'Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T'),
        ('QBIHBcLLeffffB', 'TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U'),
    ),
    'GPS2': (
        ('BIHBcLLeEefIBI', 'Status,TimeMS,Week,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,T,DSc,DAg'),
        ('QBIHBcLLeffffB', 'TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U'),
    ),
    'GPSB': (('QBIHBcLLeffffB', 'TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U'),),
    'GRAW': (('QIHBBddfBbB', 'TimeUS,WkMS,Week,numSV,sv,cpMes,prMes,doMes,mesQI,cno,lli'),),
    'GRXH': (('QdHbBB', 'TimeUS,rcvTime,week,leapS,numMeas,recStat'),),
    'GRXS': (('QddfBBBHBBBBB', 'TimeUS,prMes,cpMes,doMes,gnss,sv,freq,lock,cno,prD,cpD,doD,trk'),),
    'GUID': (('QBffffff', 'TimeUS,Type,pX,pY,pZ,vX,vY,vZ'),),
    'GYR1': (('IIfff', 'TimeMS,TimeUS,GyrX,GyrY,GyrZ'), ('QQfff', 'TimeUS,SampleUS,GyrX,GyrY,GyrZ'),),
    'GYR2': (('IIfff', 'TimeMS,TimeUS,GyrX,GyrY,GyrZ'), ('QQfff', 'TimeUS,SampleUS,GyrX,GyrY,GyrZ'),),
    'GYR3': (('IIfff', 'TimeMS,TimeUS,GyrX,GyrY,GyrZ'), ('QQfff', 'TimeUS,SampleUS,GyrX,GyrY,GyrZ'),),
    'IMT': (('Qfffffffff', 'TimeUS,DelT,DelvT,DelaT,DelAX,DelAY,DelAZ,DelVX,DelVY,DelVZ'),),
    'IMT2': (('Qfffffffff', 'TimeUS,DelT,DelvT,DelaT,DelAX,DelAY,DelAZ,DelVX,DelVY,DelVZ'),),
    'IMT3': (('Qfffffffff', 'TimeUS,DelT,DelvT,DelaT,DelAX,DelAY,DelAZ,DelVX,DelVY,DelVZ'),),
    'IMU': (
        ('Iffffff', 'TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ'),
        ('IffffffIIf', 'TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,ErrG,ErrA,Temp'),
        ('QffffffIIfBBHH', 'TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz'),
        ('ffffff', 'GyrX,GyrY,GyrZ,AccX,AccY,AccZ'),
    ),
    'IMU2': (
        ('Iffffff', 'TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ'),
        ('IffffffIIf', 'TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,ErrG,ErrA,Temp'),
        ('QffffffIIfBBHH', 'TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz'),
    ),
    'IMU3': (
        ('Iffffff', 'TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ'),
        ('IffffffIIf', 'TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,ErrG,ErrA,Temp'),
        ('QffffffIIfBBHH', 'TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz'),
    ),
    'INAV': (('cccfffiiff', 'BAlt,IAlt,IClb,ACorrX,ACorrY,ACorrZ,GLat,GLng,ILat,ILng'),),
    'ISBD': (('QHHaaa', 'TimeUS,N,seqno,x,y,z'),),
    'ISBH': (('QHBBHHQf', 'TimeUS,N,type,instance,mul,smp_cnt,SampleUS,smp_rate'),),
    'MAG': (
        ('Ihhhhhhhhh', 'TimeMS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ'),
        ('IhhhhhhhhhB', 'TimeMS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ,Health'),
        ('QhhhhhhhhhBI', 'TimeUS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ,Health,S'),
        ('hhhhhhhhh', 'MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ'),
    ),
    'MAG2': (
        ('Ihhhhhhhhh', 'TimeMS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ'),
        ('IhhhhhhhhhB', 'TimeMS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ,Health'),
        ('QhhhhhhhhhBI', 'TimeUS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ,Health,S'),
    ),
    'MAG3': (
        ('IhhhhhhhhhB', 'TimeMS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ,Health'),
        ('QhhhhhhhhhBI', 'TimeUS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ,Health,S'),
    ),
    'MAV': (('QBHHH', 'TimeUS,chan,txp,rxp,rxdp'),),
    'MAVC': (('QBBBHBBffffiifBB', 'TimeUS,TS,TC,Fr,Cmd,Cur,AC,P1,P2,P3,P4,X,Y,Z,Res,WL'),),
    'MODE': (('IMB', 'TimeMS,Mode,ModeNum'), ('Mh', 'Mode,ThrCrs'), ('QMBB', 'TimeUS,Mode,ModeNum,Rsn'),),
    'MOT': (('hhhh', 'Mot1,Mot2,Mot3,Mot4'), ('hhhhh', 'Mot1,Mot2,Mot3,Mot4,GGain'),),
    'MOTB': (('Iffff', 'TimeMS,LiftMax,BatVolt,BatRes,ThLimit'), ('Qffff', 'TimeUS,LiftMax,BatVolt,BatRes,ThLimit'),),
    'MSG': (('QZ', 'TimeUS,Message'), ('Z', 'Message'),),
    'MULT': (('Qbd', 'TimeUS,Id,Mult'),),
    'NK11': (('QccCfffffffccce', 'TimeUS,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH'),),
    'NK12': (('QbccccchhhhhhB', 'TimeUS,AZbias,GSX,GSY,GSZ,VWN,VWE,MN,ME,MD,MX,MY,MZ,MI'),),
    'NK13': (('Qcccccchhhcc', 'TimeUS,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IYAW,IVT'),),
    'NK14': (('QcccccfbbHBHHb', 'TimeUS,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI'),),
    'NKF0': (('QBccCCcccccccc', 'TimeUS,ID,rng,innov,SIV,TR,BPN,BPE,BPD,OFH,OFL,OFN,OFE,OFD'),),
    'NKF1': (('QccCfffffffccce', 'TimeUS,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH'),),
    'NKF2': (('QbccccchhhhhhB', 'TimeUS,AZbias,GSX,GSY,GSZ,VWN,VWE,MN,ME,MD,MX,MY,MZ,MI'),),
    'NKF3': (('Qcccccchhhcc', 'TimeUS,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IYAW,IVT'),),
    'NKF4': (('QcccccfbbHBHHb', 'TimeUS,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI'),),
    'NKF5': (('QBhhhcccCCfff', 'TimeUS,NI,FIX,FIY,AFI,HAGL,offset,RI,rng,Herr,eAng,eVel,ePos'),),
    'NKF6': (('QccCfffffffccce', 'TimeUS,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH'),),
    'NKF7': (('QbccccchhhhhhB', 'TimeUS,AZbias,GSX,GSY,GSZ,VWN,VWE,MN,ME,MD,MX,MY,MZ,MI'),),
    'NKF8': (('Qcccccchhhcc', 'TimeUS,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IYAW,IVT'),),
    'NKF9': (('QcccccfbbHBHHb', 'TimeUS,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI'),),
    'NKQ1': (('Qffff', 'TimeUS,Q1,Q2,Q3,Q4'),),
    'NKQ2': (('Qffff', 'TimeUS,Q1,Q2,Q3,Q4'),),
    'NKQ3': (('Qffff', 'TimeUS,Q1,Q2,Q3,Q4'),),
    'NTUN': (
        ('Ecffffffffee', 'WPDst,WPBrg,PErX,PErY,DVelX,DVelY,VelX,VelY,DAcX,DAcY,DRol,DPit'),
        ('Iffffffffff', 'TimeMS,DPosX,DPosY,PosX,PosY,DVelX,DVelY,VelX,VelY,DAccX,DAccY'),
    ),
    'OABR': (('QBHHfLLLL', 'TimeUS,Active,DesYaw,Yaw,Mar,DLat,DLng,OALat,OALng'),),
    'OADJ': (('QBBBBLLLL', 'TimeUS,State,Err,CurrPoint,TotPoints,DLat,DLng,OALat,OALng'),),
    'OF': (
        ('IBffff', 'TimeMS,Qual,flowX,flowY,bodyX,bodyY'),
        ('QBffff', 'TimeUS,Qual,flowX,flowY,bodyX,bodyY'),
        ('hhBccee', 'Dx,Dy,SQual,X,Y,Roll,Pitch'),
        ('hhBccffee', 'Dx,Dy,SQual,X,Y,Lat,Lng,Roll,Pitch'),
    ),
    'ORGN': (('QBLLe', 'TimeUS,Type,Lat,Lng,Alt'),),
    'PARM': (('Nf', 'Name,Value'), ('QNf', 'TimeUS,Name,Value'),),
    'PID': (('Biiiiif', 'Id,Error,P,I,D,Out,Gain'),),
    'PIDA': (('Qfffffff', 'TimeUS,Tar,Act,Err,P,I,D,FF'),),
    'PIDP': (('Qfffffff', 'TimeUS,Tar,Act,Err,P,I,D,FF'),),
    'PIDR': (('Qfffffff', 'TimeUS,Tar,Act,Err,P,I,D,FF'),),
    'PIDS': (('Qfffffff', 'TimeUS,Tar,Act,Err,P,I,D,FF'),),
    'PIDY': (('Qfffffff', 'TimeUS,Tar,Act,Err,P,I,D,FF'),),
    'PL': (('QBBfffffffIIB', 'TimeUS,Heal,TAcq,pX,pY,vX,vY,mX,mY,mZ,LastMeasUS,EKFOutl,Est'),),
    'PM': (
        ('BBBHHIhB', 'RenCnt,RenBlw,FixCnt,NLon,NLoop,MaxT,PMT,I2CErr'),
        ('BBHHIhBHB', 'RenCnt,RenBlw,NLon,NLoop,MaxT,PMT,I2CErr,INSErr,INAVErr'),
        ('HHIhBH', 'NLon,NLoop,MaxT,PMT,I2CErr,INSErr'),
        ('HHIhBHB', 'NLon,NLoop,MaxT,PMT,I2CErr,INSErr,INAVErr'),
        ('QHHIIHIIIIII', 'TimeUS,NLon,NLoop,MaxT,Mem,Load,IntE,IntEC,SPIC,I2CC,I2CI,ExUS'),
    ),
    'POS': (('QLLfff', 'TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt'),),
    'POWR': (('ICCH', 'TimeMS,Vcc,VServo,Flags'), ('QffHB', 'TimeUS,Vcc,VServo,Flags,Safety'),),
    'PRX': (('QBfffffffffff', 'TimeUS,Health,D0,D45,D90,D135,D180,D225,D270,D315,DUp,CAn,CDis'),),
    'PSC': (('Qffffffffffff', 'TimeUS,TPX,TPY,PX,PY,TVX,TVY,VX,VY,TAX,TAY,AX,AY'),),
    'PTUN': (('IBfHHH', 'TimeMS,Param,TunVal,CtrlIn,TunLo,TunHi'), ('QBfff', 'TimeUS,Param,TunVal,TunMin,TunMax'),),
    'RAD': (
        ('IBBBBBHH', 'TimeMS,RSSI,RemRSSI,TxBuf,Noise,RemNoise,RxErrors,Fixed'),
        ('QBBBBBHH', 'TimeUS,RSSI,RemRSSI,TxBuf,Noise,RemNoise,RxErrors,Fixed'),
    ),
    'RALY': (('QBBLLh', 'TimeUS,Tot,Seq,Lat,Lng,Alt'),),
    'RATE': (
        ('Iffffffffffff', 'TimeMS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut'),
        ('Qffffffffffff', 'TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut'),
    ),
    'RCIN': (
        ('Ihhhhhhhh', 'TimeMS,Chan1,Chan2,Chan3,Chan4,Chan5,Chan6,Chan7,Chan8'),
        ('Ihhhhhhhhhhhhhh', 'TimeMS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14'),
        ('QHHHHHHHHHHHHHH', 'TimeUS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14'),
    ),
    'RCOU': (
        ('Ihhhh', 'TimeMS,Ch1,Ch2,Ch3,Ch4'),
        ('Ihhhhhhhh', 'TimeMS,Chan1,Chan2,Chan3,Chan4,Chan5,Chan6,Chan7,Chan8'),
        ('Ihhhhhhhhhhhh', 'TimeMS,Ch1,Ch2,Ch3,Ch4,Ch5,Ch6,Ch7,Ch8,Ch9,Ch10,Ch11,Ch12'),
        ('QHHHHHHHHHHHHHH', 'TimeUS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14'),
    ),
    'RFND': (('QBCBB', 'TimeUS,Instance,Dist,Stat,Orient'),),
    'RPM': (('Qff', 'TimeUS,rpm1,rpm2'),),
    'RSSI': (('Qf', 'TimeUS,RXRSSI'),),
    'SBFE': (('QIHBBdddfffff', 'TimeUS,TOW,WN,Mode,Err,Lat,Lng,Height,Undul,Vn,Ve,Vu,COG'),),
    'SBPH': (('QIII', 'TimeUS,CrcError,LastInject,IARhyp'),),
    'SBRE': (('QHIiBB', 'TimeUS,GWk,GMS,ns_residual,level,quality'),),
    'SBRH': (('QQQQQQQQ', 'TimeUS,msg_flag,1,2,3,4,5,6'),),
    'SBRM': (('QQQQQQQQQQQQQQQ', 'TimeUS,msg_flag,1,2,3,4,5,6,7,8,9,10,11,12,13'),),
    'SIDD': (('Qfffffffff', 'TimeUS,Time,Targ,F,Gx,Gy,Gz,Ax,Ay,Az'),),
    'SIDS': (('QBfffffff', 'TimeUS,Ax,Mag,FSt,FSp,TFin,TC,TR,TFout'),),
    'SIM': (
        ('IccCfLL', 'TimeMS,Roll,Pitch,Yaw,Alt,Lat,Lng'),
        ('QccCfLLffff', 'TimeUS,Roll,Pitch,Yaw,Alt,Lat,Lng,Q1,Q2,Q3,Q4'),
    ),
    'SRTL': (('QBHHBfff', 'TimeUS,Active,NumPts,MaxPts,Action,N,E,D'),),
    'STRT': (('', ''),),
    'TERR': (
        ('IBLLHffHH', 'TimeMS,Status,Lat,Lng,Spacing,TerrH,CHeight,Pending,Loaded'),
        ('QBLLHffHH', 'TimeUS,Status,Lat,Lng,Spacing,TerrH,CHeight,Pending,Loaded'),
    ),
    'TRIG': (('QIHLLeeeccC', 'TimeUS,GPSTime,GPSWeek,Lat,Lng,Alt,RelAlt,GPSAlt,Roll,Pitch,Yaw'),),
    'UACK': (('IBBB', 'TimeMS,Instance,clsID,msgID'),),
    'UBX1': (
        ('IBHBB', 'TimeMS,Instance,noisePerMS,jamInd,aPower'),
        ('IBHBBH', 'TimeMS,Instance,noisePerMS,jamInd,aPower,agcCnt'),
        ('QBHBBHI', 'TimeUS,Instance,noisePerMS,jamInd,aPower,agcCnt,config'),
    ),
    'UBX2': (('IBbBbB', 'TimeMS,Instance,ofsI,magI,ofsQ,magQ'), ('QBbBbB', 'TimeUS,Instance,ofsI,magI,ofsQ,magQ'),),
    'UBX3': (('IBfff', 'TimeMS,Instance,hAcc,vAcc,sAcc'),),
    'UBY1': (('QBHBBHI', 'TimeUS,Instance,noisePerMS,jamInd,aPower,agcCnt,config'),),
    'UBY2': (('QBbBbB', 'TimeUS,Instance,ofsI,magI,ofsQ,magQ'),),
    'UNAK': (('IBBB', 'TimeMS,Instance,clsID,msgID'),),
    'UNIT': (('QbZ', 'TimeUS,Id,Label'),),
    'USTG': (('IBBb', 'TimeMS,Instance,navEng,minElev'),),
    'VIBE': (('QfffIII', 'TimeUS,VibeX,VibeY,VibeZ,Clip0,Clip1,Clip2'),),
    'VISO': (('Qffffffff', 'TimeUS,dt,AngDX,AngDY,AngDZ,PosDX,PosDY,PosDZ,conf'),),
    'WENC': (('Qfbfb', 'TimeUS,Dist0,Qual0,Dist1,Qual1'),),
    'XK11': (('QccCfffffffccce', 'TimeUS,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH'),),
    'XK12': (('QccccchhhhhhB', 'TimeUS,AX,AY,AZ,VWN,VWE,MN,ME,MD,MX,MY,MZ,MI'),),
    'XK13': (('Qcccccchhhcc', 'TimeUS,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IYAW,IVT'),),
    'XK14': (('QcccccfbbHBHHb', 'TimeUS,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI'),),
    'XKF0': (('QBccCCcccccccc', 'TimeUS,ID,rng,innov,SIV,TR,BPN,BPE,BPD,OFH,OFL,OFN,OFE,OFD'),),
    'XKF1': (('QccCfffffffccce', 'TimeUS,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH'),),
    'XKF2': (('QccccchhhhhhB', 'TimeUS,AX,AY,AZ,VWN,VWE,MN,ME,MD,MX,MY,MZ,MI'),),
    'XKF3': (('Qcccccchhhcc', 'TimeUS,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IYAW,IVT'),),
    'XKF4': (('QcccccfbbHBHHb', 'TimeUS,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI'),),
    'XKF5': (('QBhhhcccCCfff', 'TimeUS,NI,FIX,FIY,AFI,HAGL,offset,RI,rng,Herr,eAng,eVel,ePos'),),
    'XKF6': (('QccCfffffffccce', 'TimeUS,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH'),),
    'XKF7': (('QccccchhhhhhB', 'TimeUS,AX,AY,AZ,VWN,VWE,MN,ME,MD,MX,MY,MZ,MI'),),
    'XKF8': (('Qcccccchhhcc', 'TimeUS,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IYAW,IVT'),),
    'XKF9': (('QcccccfbbHBHHb', 'TimeUS,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI'),),
    'XKFD': (('Qffffff', 'TimeUS,IX,IY,IZ,IVX,IVY,IVZ'),),
    'XKQ1': (('Qffff', 'TimeUS,Q1,Q2,Q3,Q4'),),
    'XKQ2': (('Qffff', 'TimeUS,Q1,Q2,Q3,Q4'),),
    'XKQ3': (('Qffff', 'TimeUS,Q1,Q2,Q3,Q4'),),
    'XKV1': (('Qffffffffffff', 'TimeUS,V00,V01,V02,V03,V04,V05,V06,V07,V08,V09,V10,V11'),),
    'XKV2': (('Qffffffffffff', 'TimeUS,V12,V13,V14,V15,V16,V17,V18,V19,V20,V21,V22,V23'),),
}
