"""Writing a simulated flight as the files a real one leaves: DataFlash ``.bin``, MAVLink ``.tlog``, truth sidecar.

:func:`to_dataflash` renders a :class:`~logcheck.sim.result.SimResult` as an
ArduCopter 3.2 DataFlash log (APM 2.8 logging rates), :func:`to_tlog` as the
telemetry a ground station would record, and :func:`truth_document` as the
``.truth.json`` sidecar (mission, cable, parameters, seed, true phase
boundaries).  :func:`write_simulation` writes a log (format from its suffix)
and its sidecar, each atomically.

The simulator's ground frame is x north, y west, z up with body axes
forward-left-up; the logs use ArduPilot's NED / FRD: north = x, east = -y,
down = -z; roll = phi, pitch = -theta, yaw = -psi; body rates (p, -q, -r);
accelerometer (fx, -fy, -fz).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from logcheck.errors import ParameterError

from .result import SimResult

__all__ = ["to_dataflash", "to_tlog", "truth_document", "render", "log_format_for", "truth_path_for",
           "write_simulation", "EV_ID", "MODE_NUM", "FIRMWARE"]

FIRMWARE = "ArduCopter V3.2.1 (logcheck-sim)"
#: Boot time of every simulated log: 2026-06-01T10:00:00Z (+ one hour per seed, mod 1000).
UNIX_BOOT_BASE = 1780308000.0
HOME_LAT_DEG = 47.397742
HOME_LON_DEG = 8.545594
HOME_AMSL_M = 488.0
GPS_LEAP_S = 18
GPS_EPOCH_UNIX = 315964800

MODE_NUM = {"STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "LOITER": 5, "LAND": 9}
EV_ID = {"ARMED": 10, "DISARMED": 11, "AUTO_ARMED": 15, "LAND_COMPLETE_MAYBE": 17, "LAND_COMPLETE": 18,
         "NOT_LANDED": 28}


def _rotation(phi, theta, psi):
    """Body-to-ground rotation matrices R = Rz(psi) Ry(theta) Rx(phi); arrays broadcast, result (..., 3, 3)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    R = np.empty(np.shape(phi) + (3, 3))
    R[..., 0, 0] = ct * cp
    R[..., 0, 1] = sf * st * cp - cf * sp
    R[..., 0, 2] = cf * st * cp + sf * sp
    R[..., 1, 0] = ct * sp
    R[..., 1, 1] = sf * st * sp + cf * cp
    R[..., 1, 2] = cf * st * sp - sf * cp
    R[..., 2, 0] = -st
    R[..., 2, 1] = sf * ct
    R[..., 2, 2] = cf * ct
    return R


def _decimate(res: SimResult, hz: float):
    step = max(1, int(round(1.0 / (hz * res.dt))))
    return np.arange(0, res.t.size, step)


def _ned(res: SimResult, idx):
    """Helper arrays in ArduPilot frames at sample indices ``idx``."""
    X = res.X[idx]
    R = _rotation(X[:, 3], X[:, 4], X[:, 5])
    vg = np.einsum("nij,nj->ni", R, X[:, 6:9])
    return X, R, vg


def _wrap360(deg):
    return np.mod(deg, 360.0)


def _boot_unix(res: SimResult) -> float:
    return UNIX_BOOT_BASE + 3600.0 * (res.info["seed"] % 1000)


def _gps_week_ms(unix_t):
    gps = np.asarray(unix_t) - GPS_EPOCH_UNIX + GPS_LEAP_S
    week = np.floor(gps / 604800.0)
    ms = np.rint((gps - week * 604800.0) * 1000.0)
    return week, ms


def _latlon(north, east):
    r_e = 6378137.0
    lat = HOME_LAT_DEG + np.degrees(north / r_e)
    lon = HOME_LON_DEG + np.degrees(east / (r_e * math.cos(math.radians(HOME_LAT_DEG))))
    return lat, lon


def _specific_force_frd(res: SimResult):
    """True accelerometer reading (m/s^2, FRD) at every step: R^T (a + g e_z), from differentiated velocity."""
    X = res.X
    R = _rotation(X[:, 3], X[:, 4], X[:, 5])
    vg = np.einsum("nij,nj->ni", R, X[:, 6:9])
    a = np.gradient(vg, res.dt, axis=0)
    a[:, 2] += res.params.environment.g_m_s2
    f = np.einsum("nji,nj->ni", R, a)
    return f * np.array([1.0, -1.0, -1.0])


def _mode_at(res: SimResult, times):
    tm = np.array([m[0] for m in res.modes])
    nums = np.array([MODE_NUM[m[1]] for m in res.modes])
    j = np.searchsorted(tm, times, side="right") - 1
    return nums[np.clip(j, 0, None)]


def _params_table(res: SimResult) -> list[tuple[str, float]]:
    p, msn = res.params, res.mission
    return [
        ("SYSID_SW_TYPE", 10.0), ("SYSID_THISMAV", 1.0), ("FRAME", 1.0),
        ("ANGLE_MAX", round(math.degrees(msn.controller.angle_max) * 100.0)),
        ("THR_MID", round(1000.0 * res.info["hover_throttle"])),
        ("LAND_SPEED", round(100.0 * msn.descent_rate_m_s)),
        ("WPNAV_SPEED_UP", round(100.0 * msn.climb_rate_m_s)),
        ("WPNAV_SPEED_DN", round(100.0 * msn.descent_rate_m_s)),
        ("WPNAV_ACCEL_Z", round(100.0 * msn.vertical_accel_m_s2)),
        ("LOG_BITMASK", 26622.0),
        ("TETHER_DENS", p.density_g_cm3), ("TETHER_AREA", p.cable.cross_section_m2 * 1e6),
        ("TETHER_LEN", p.cable.length_m), ("SIM_SEED", float(res.info["seed"] % 16777216)),
    ]


def to_dataflash(res: SimResult, att_hz: float = 50.0):
    """Render ``res`` as a :class:`~logcheck.logs.dataflash_writer.DataFlashLog` (ArduCopter 3.2, APM 2.8 rates).

    Rates: ATT 50 Hz and IMU at the mission's ``imu_log_hz`` (default 50 Hz;
    LOG_BITMASK with ATTITUDE_FAST and IMU), CTUN,
    NTUN and BARO 10 Hz, GPS 5 Hz; PARM and MSG at start, MODE/EV/CMD when
    they happen.
    """
    from logcheck.logs.dataflash_writer import DataFlashLog

    log = DataFlashLog()
    log.add_one("MSG", 0.0, Message=FIRMWARE)
    log.add_one("MSG", 0.0, Message="APM 2.8 simulated by logcheck; tethered quad")
    for name, val in _params_table(res):
        log.add_one("PARM", 0.0, Name=name, Value=val)
    est, tg = res.est, res.targets
    thr_max = res.info["airframe"]["f_max_n"] * 4.0
    # ATT
    ia = _decimate(res, att_hz)
    ta = res.t[ia]
    log.add("ATT", ta, TimeMS=np.rint(ta * 1000),
            DesRoll=np.degrees(tg["roll"][ia]), Roll=np.degrees(est["phi"][ia]),
            DesPitch=-np.degrees(tg["pitch"][ia]), Pitch=-np.degrees(est["theta"][ia]),
            DesYaw=_wrap360(-np.degrees(tg["yaw"][ia])), Yaw=_wrap360(-np.degrees(est["psi"][ia])),
            ErrRP=0.02, ErrYaw=0.03)
    # IMU
    sf = _specific_force_frd(res)
    X = res.X
    gy = (X[:, 9:12] + res.sensors["gyro"]) * np.array([1.0, -1.0, -1.0])
    ac = sf + res.sensors["acc"] * np.array([1.0, -1.0, -1.0])
    ii = ia if res.mission.imu_log_hz >= att_hz else _decimate(res, res.mission.imu_log_hz)
    ti = res.t[ii]
    log.add("IMU", ti, TimeMS=np.rint(ti * 1000), GyrX=gy[ii, 0], GyrY=gy[ii, 1], GyrZ=gy[ii, 2],
            AccX=ac[ii, 0], AccY=ac[ii, 1], AccZ=ac[ii, 2])
    # CTUN, NTUN, BARO at 10 Hz
    ic = _decimate(res, 10.0)
    tc = res.t[ic]
    baro = X[:, 2] + res.sensors["baro_white"] + res.sensors["baro_drift"]
    modes = _mode_at(res, tc)
    flying = res.thrust_frac[ic] > 0.05
    thr_in = np.where(modes == MODE_NUM["AUTO"], 0, np.where(flying, 500, 0))
    tilt = np.maximum(np.cos(X[ic, 3]) * np.cos(X[ic, 4]), 0.5)
    thr_out = 1000.0 * res.U[ic, 0] / thr_max
    log.add("CTUN", tc, TimeMS=np.rint(tc * 1000), ThrIn=thr_in, AngBst=thr_out * (1 - tilt),
            ThrOut=thr_out, DAlt=tg["z"][ic], Alt=est["z"][ic], BarAlt=baro[ic], DSAlt=0.0, SAlt=0.0,
            DCRt=100.0 * tg["vz"][ic], CRt=100.0 * est["vz"][ic])
    log.add("NTUN", tc, TimeMS=np.rint(tc * 1000),
            DPosX=100.0 * tg["x"][ic], DPosY=-100.0 * tg["y"][ic],
            PosX=100.0 * est["x"][ic], PosY=-100.0 * est["y"][ic],
            DVelX=100.0 * tg["vx"][ic], DVelY=-100.0 * tg["vy"][ic],
            VelX=100.0 * est["vx"][ic], VelY=-100.0 * est["vy"][ic],
            DAccX=100.0 * tg["ax"][ic], DAccY=-100.0 * tg["ay"][ic])
    alt_amsl = HOME_AMSL_M + baro[ic]
    press = 101325.0 * (1.0 - 2.25577e-5 * alt_amsl) ** 5.25588
    baro_rate = np.gradient(baro[ic], tc) if tc.size > 1 else np.zeros_like(tc)
    log.add("BARO", tc, TimeMS=np.rint(tc * 1000), Alt=baro[ic], Press=press, Temp=26.5, CRt=baro_rate)
    # GPS at 5 Hz
    ig = _decimate(res, 5.0)
    tgp = res.t[ig]
    Xg, _, vg = _ned(res, ig)
    hx, hy = res.info["home_xy"]
    north = Xg[:, 0] - hx + res.sensors["gps_pos"][ig, 0]
    east = -(Xg[:, 1] - hy) + res.sensors["gps_pos"][ig, 1]
    alt = Xg[:, 2] + res.sensors["gps_alt"][ig]
    vn = vg[:, 0] + res.sensors["gps_vel"][ig, 0]
    ve = -vg[:, 1] + res.sensors["gps_vel"][ig, 1]
    vd = -vg[:, 2] + res.sensors["gps_vel"][ig, 2]
    lat, lon = _latlon(north, east)
    week, ms = _gps_week_ms(_boot_unix(res) + tgp)
    log.add("GPS", tgp, Status=3, TimeMS=ms, Week=week, NSats=10, HDop=1.3, Lat=lat, Lng=lon,
            RelAlt=alt, Alt=HOME_AMSL_M + alt, Spd=np.hypot(vn, ve),
            GCrs=_wrap360(np.degrees(np.arctan2(ve, vn))), VZ=vd, T=np.rint(tgp * 1000))
    # MODE, EV, CMD
    thr_crs = round(1000.0 * res.info["hover_throttle"])
    for t, name in res.modes:
        log.add_one("MODE", t, Mode=MODE_NUM[name], ThrCrs=thr_crs)
    for t, name in res.events:
        log.add_one("EV", t, Id=EV_ID[name])
    ncmd = len(res.mission.hover) + 3  # home (item 0), TAKEOFF, one WAYPOINT per leg, LAND
    lat0, lon0 = _latlon(np.array([res.mission.position_m[0]]), np.array([res.mission.position_m[1]]))
    for j, (t, cid, p1, alt_c) in enumerate(res.cmds):
        log.add_one("CMD", t, TimeMS=round(t * 1000), CTot=ncmd, CNum=j + 1, CId=cid, Prm1=p1, Prm2=0.0,
                    Prm3=0.0, Prm4=0.0, Lat=float(lat0[0]) if cid != 22 else 0.0,
                    Lng=float(lon0[0]) if cid != 22 else 0.0, Alt=alt_c)
    return log


def _landed_state_at(res: SimResult, times):
    """MAV_LANDED_STATE as the autopilot would report it (from its own commands and land detector).

    1 ON_GROUND until NOT_LANDED, 3 TAKEOFF until the takeoff command completes,
    2 IN_AIR, 4 LANDING from the LAND command to LAND_COMPLETE, then 1 again.
    """
    out = np.ones(len(times), dtype=int)
    for f in res.truth["flights"]:
        spans = ((f["takeoff_cmd_s"], f["takeoff_cmd_end_s"], 3), (f["takeoff_cmd_end_s"], f["land_cmd_s"], 2),
                 (f["land_cmd_s"], f["land_complete_s"], 4))
        for a, b, code in spans:
            out[(times >= a) & (times < b)] = code
    return out


def to_tlog(res: SimResult, att_hz: float = 10.0, pos_hz: float = 10.0):
    """Render ``res`` as a :class:`~logcheck.logs.tlog_writer.TlogWriter`.

    Streams: HEARTBEAT 1 Hz (and at every arming or mode change), ATTITUDE and
    GLOBAL_POSITION_INT / LOCAL_POSITION_NED at 10 Hz (SR0_EXTRA1 /
    SR0_POSITION), VFR_HUD 4 Hz, EXTENDED_SYS_STATE 1 Hz and on change.
    """
    from logcheck.logs.tlog_writer import TlogWriter

    w = TlogWriter(_boot_unix(res))
    mav = w.mavlink
    est = res.est
    ia = _decimate(res, att_hz)
    X = res.X
    gyro = X[:, 9:12] + res.sensors["gyro"]
    for j in ia:
        w.add(res.t[j], mav.MAVLink_attitude_message(
            int(round(res.t[j] * 1000)), float(est["phi"][j]), float(-est["theta"][j]),
            float(math.remainder(-est["psi"][j], 2 * math.pi)),
            float(gyro[j, 0]), float(-gyro[j, 1]), float(-gyro[j, 2])))
    ip = _decimate(res, pos_hz)
    north, east, up = est["x"][ip], -est["y"][ip], est["z"][ip]
    vn, ve, vu = est["vx"][ip], -est["vy"][ip], est["vz"][ip]
    lat, lon = _latlon(north, east)
    hdg = _wrap360(-np.degrees(est["psi"][ip]))
    for k, j in enumerate(ip):
        tb = int(round(res.t[j] * 1000))
        w.add(res.t[j], mav.MAVLink_global_position_int_message(
            tb, int(round(lat[k] * 1e7)), int(round(lon[k] * 1e7)), int(round((HOME_AMSL_M + up[k]) * 1000)),
            int(round(up[k] * 1000)), int(round(vn[k] * 100)), int(round(ve[k] * 100)), int(round(-vu[k] * 100)),
            int(round(hdg[k] * 100)) % 36000))
        w.add(res.t[j], mav.MAVLink_local_position_ned_message(
            tb, float(north[k]), float(east[k]), float(-up[k]), float(vn[k]), float(ve[k]), float(-vu[k])))
    iv = _decimate(res, 4.0)
    thr = np.clip(np.rint(100.0 * res.thrust_frac[iv]), 0, 100)
    for k, j in enumerate(iv):
        gs = math.hypot(est["vx"][j], est["vy"][j])
        w.add(res.t[j], mav.MAVLink_vfr_hud_message(
            float(gs), float(gs), int(round(_wrap360(-math.degrees(est["psi"][j])))) % 360, int(thr[k]),
            float(HOME_AMSL_M + est["z"][j]), float(est["vz"][j])))
    # heartbeats and state messages last: at equal receive times they follow the
    # timestamped messages, so readers that carry time_boot_ms forward date them right
    # HEARTBEAT times: 1 Hz + transitions
    ih = _decimate(res, 1.0)
    th = list(res.t[ih])
    th += [t for t, _ in res.events if _ in ("ARMED", "DISARMED")] + [t for t, _ in res.modes]
    th = np.array(sorted(set(round(x, 6) for x in th)))
    jh = np.clip(np.rint(th / res.dt).astype(int), 0, res.t.size - 1)
    modes = _mode_at(res, th)
    for t, j, mode in zip(th, jh, modes):
        armed = bool(res.armed[j])
        base = 1 | 16 | (128 if armed else 0) | (8 if mode in (3, 5, 9) else 0)
        w.add(float(t), mav.MAVLink_heartbeat_message(2, 3, base, int(mode), 4 if armed else 3, 3))
    w.add(0.5, mav.MAVLink_statustext_message(6, FIRMWARE.encode()))
    ie = _decimate(res, 1.0)
    te = res.t[ie]
    change_t = []
    for f in res.truth["flights"]:
        change_t += [f["takeoff_cmd_s"], f["takeoff_cmd_end_s"], f["land_cmd_s"], f["land_complete_s"]]
    te_all = np.array(sorted(set([round(x, 6) for x in te] + [round(x, 6) for x in change_t if x < res.t[-1]])))
    ls = _landed_state_at(res, te_all)
    for t, s in zip(te_all, ls):
        w.add(float(t), mav.MAVLink_extended_sys_state_message(0, int(s)))
    return w


def truth_document(res: SimResult, log_path: str | None = None) -> dict:
    """The ``.truth.json`` sidecar: mission, cable, parameters, seed and true phase boundaries."""
    from logcheck._versions import versions

    p = res.params
    return {
        "kind": "logcheck-simulation-truth",
        # the stem, not the file name: FILE.bin and FILE.tlog of one simulation share FILE.truth.json
        "log": None if log_path is None else Path(log_path).stem,
        "seed": res.info["seed"],
        "density_g_cm3": p.density_g_cm3,
        "variant": res.info["variant"],
        "rate_hz": res.info["rate_hz"],
        "cable": {
            "density_kg_m3": p.cable.density_kg_m3, "cross_section_m2": p.cable.cross_section_m2,
            "length_m": p.cable.length_m, "anchor_m": list(p.cable.anchor_m),
            "weight_per_m_n": p.cable_weight_per_m,
        },
        "mission": res.mission.to_dict(),
        "parameters": p.to_dict(),
        "frames": "time_s since boot; x north, y east, z up (Flight convention)",
        "boot_unix_s": _boot_unix(res),
        "firmware": FIRMWARE,
        "flights": res.truth["flights"],
        "log_end_s": res.truth["log_end_s"],
        "definitions": res.truth["definitions"],
        "events": [{"time_s": round(t, 6), "event": e, "id": EV_ID[e]} for t, e in res.events],
        "modes": [{"time_s": round(t, 6), "mode": mname, "mode_num": MODE_NUM[mname]} for t, mname in res.modes],
        "warnings": res.info["warnings"],
        "versions": versions(),
    }


def render(res: SimResult, fmt: str) -> bytes:
    """Log bytes for ``fmt`` in {"bin", "tlog"}."""
    if fmt == "bin":
        return to_dataflash(res).to_bytes()
    if fmt == "tlog":
        return to_tlog(res).to_bytes()
    raise ParameterError(f"format: unknown log format {fmt!r} (use .bin or .tlog)")


def log_format_for(path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in (".bin", ".tlog"):
        raise ParameterError(f"{path}: output must end in .bin or .tlog")
    return suffix[1:]


def truth_path_for(path) -> Path:
    p = Path(path)
    return p.with_name(p.stem + ".truth.json")


def write_simulation(res: SimResult, path) -> tuple[Path, Path]:
    """Write the log (format from the suffix) and its ``.truth.json`` sidecar, each atomically."""
    from logcheck._atomic import atomic_write_bytes, atomic_write_text
    from logcheck._jsonutil import dumps

    fmt = log_format_for(path)
    data = render(res, fmt)
    tp = truth_path_for(path)
    doc = truth_document(res, path)
    atomic_write_bytes(path, data)
    atomic_write_text(tp, dumps(doc) + "\n")
    return Path(path), tp
