"""The tidy Flight on every real log: SI units, plausible positions against GPS, modes, events, armed state.

Reference values come from ../shared/real_logs/SOURCES.md (summaries made with pymavlink) and from
the logs' own GPS records.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

import logcheck
from logcheck.flight import Flight
from logcheck.logs.kinematics import EARTH_RADIUS_M, _interp_gappy, _wrap_pi
from conftest import real_log, real_log_paths

ALL = [p.name for p in real_log_paths()] or ["(absent)"]


@lru_cache(maxsize=None)
def flight(name: str) -> Flight:
    return logcheck.read_log(real_log(name))


def test_wrap_pi_and_gappy_interpolation_on_known_values():
    a = np.array([0.0, math.pi, -math.pi, 3 * math.pi / 2, -3 * math.pi / 2, 2 * math.pi])
    np.testing.assert_allclose(_wrap_pi(a), [0.0, math.pi, math.pi, -math.pi / 2, math.pi / 2, 0.0], atol=1e-12)
    t = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
    v = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
    out = _interp_gappy(np.array([0.5, 1.5, 5.0, 10.5, 12.0, -1.0, 10.0]), t, v)
    np.testing.assert_allclose(out[:2], [0.5, 1.5])
    assert np.isnan(out[2]) and np.isnan(out[4]) and np.isnan(out[5])  # gap > 1.5 s, outside the data
    np.testing.assert_allclose(out[3], 10.5)
    assert out[6] == 10.0


@pytest.mark.reallogs
@pytest.mark.parametrize("name", ALL)
def test_tables_follow_the_conventions(name):
    if name == "(absent)":
        pytest.skip("../shared/real_logs is absent")
    f = flight(name)
    assert f.format in ("dataflash-bin", "dataflash-text", "tlog")
    for tab, cols in ((f.position, ["x_m", "y_m", "z_m"]), (f.attitude, ["roll_rad", "pitch_rad", "yaw_rad"]),
                      (f.rates, ["p_rad_s", "q_rad_s", "r_rad_s"]), (f.velocity, ["vn_m_s", "ve_m_s", "vu_m_s"]),
                      (f.throttle, ["throttle"])):
        assert list(tab.columns) == cols
        assert tab.index.name == "time_s"
        assert tab.index.is_monotonic_increasing
    for tab in f.messages.values():
        assert tab.index.name == "time_s"
    assert f.message_counts == {k: len(v) for k, v in f.messages.items()} or f.format == "tlog"
    assert f.start_s is not None and f.end_s is not None and f.end_s > f.start_s
    if len(f.attitude):
        a = f.attitude.to_numpy()
        assert np.all((a > -math.pi) & (a <= math.pi))
        assert np.percentile(np.abs(a[:, 1]), 99) < math.pi / 2  # pitch beyond 90 deg only in crashes
    if len(f.throttle):
        th = f.throttle["throttle"].to_numpy()
        assert th.min() >= 0.0 and th.max() <= 1.0
    assert list(f.modes.columns) == ["time_s", "mode", "mode_num"]
    assert list(f.events.columns) == ["time_s", "event", "id"]
    assert all(isinstance(m, str) and m and not m.startswith("MODE_") for m in f.modes["mode"])
    assert f.vehicle == "copter"


def _gps_ne(f: Flight):
    """GPS 3D-fix north/east about the flight's home, straight from the raw messages."""
    home = f.meta["home"]
    if f.format == "tlog":
        fix = f.messages["GPS_RAW_INT"]
        first3d = fix.index[fix["fix_type"] >= 3][0]
        g = f.messages["GLOBAL_POSITION_INT"]
        g = g[(g.index >= first3d) & (g["lat"] != 0)]
        lat, lon, t = g["lat"].to_numpy() / 1e7, g["lon"].to_numpy() / 1e7, g.index.to_numpy()
    else:
        g = f.messages["GPS"]
        g = g[g["Status"] >= 3]
        lat, lon, t = g["Lat"].to_numpy(), g["Lng"].to_numpy(), g.index.to_numpy()
    n = np.radians(lat - home["lat_deg"]) * EARTH_RADIUS_M
    e = np.radians(lon - home["lon_deg"]) * EARTH_RADIUS_M * math.cos(math.radians(home["lat_deg"]))
    return t, n, e


@pytest.mark.reallogs
@pytest.mark.parametrize("name,source", [
    ("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin", "NTUN.PosX/PosY (x,y) + CTUN.Alt (z)"),
    ("ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin", "EKF1.PN/PE (x,y) + CTUN.Alt (z)"),
    ("ac402_chibios_quad_guided_hop_sample01.bin", "GPS (x,y) + CTUN.Alt (z)"),
    ("ac31_apm2_quad_fence_rtl_crash.log", "GPS (x,y) + CTUN.BarAlt (z)"),
    ("ac301_apm2_tradheli_auto_brownout_truncated.log", "GPS (x,y) + CTUN.BarAlt (z)"),
    ("ac357_pixhawk_quad_auto_missions_2018-09-17.tlog", "GLOBAL_POSITION_INT (x,y) + GLOBAL_POSITION_INT.relative_alt (z)"),
    ("ac3x_pixhawk_quad_five_flights_2015-07-05.tlog", "GLOBAL_POSITION_INT (x,y) + GLOBAL_POSITION_INT.relative_alt (z)"),
])
def test_position_agrees_with_gps(name, source):
    f = flight(name)
    assert f.position_source == source
    t, n, e = _gps_ne(f)
    pos = f.position
    # the position track spans the same area as the GPS fixes (within GPS + estimator error)
    for col, ref in (("x_m", n), ("y_m", e)):
        v = pos[col].dropna()
        assert len(v) > 0.5 * len(pos)
        assert abs(v.max() - ref.max()) < max(6.0, 0.1 * np.ptp(ref)), col
        assert abs(v.min() - ref.min()) < max(6.0, 0.1 * np.ptp(ref)), col
    # and follows it in time: median distance to the GPS at the same instant
    x = np.interp(t, pos.index.to_numpy(), pos["x_m"].to_numpy())
    y = np.interp(t, pos.index.to_numpy(), pos["y_m"].to_numpy())
    d = np.hypot(x - n, y - e)
    d = d[np.isfinite(d)]
    assert np.median(d) < 5.0


@pytest.mark.reallogs
@pytest.mark.parametrize("name,zmax_lo,zmax_hi,ground_tol", [
    ("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin", 17.0, 23.0, None),  # GPS.RelAlt peak 19.8 m
    ("ac33dev_pxf_quad_nogps_althold_land_2014-10-20.bin", 4.0, 8.0, 0.5),          # ALT_HOLD at ~4.5 m
    ("ac31_apm2_quad_fence_rtl_crash.log", 100.0, 112.0, 0.5),                      # climbs to ~105 m
    ("ac301_apm2_tradheli_auto_brownout_truncated.log", 45.0, 56.0, 2.0),           # ~50 m, ends at ~53 m
    ("ac357_pixhawk_quad_auto_missions_2018-09-17.tlog", 19.0, 23.0, 0.5),          # AUTO missions to ~20 m
    ("ac3x_pixhawk_quad_five_flights_2015-07-05.tlog", 12.0, 15.0, 0.5),            # peak 13.3 m
    ("ac402_chibios_quad_guided_hop_sample01.bin", 0.7, 2.0, 0.5),                  # hop to ~1.1 m
])
def test_height_above_home_matches_the_documented_flight(name, zmax_lo, zmax_hi, ground_tol):
    f = flight(name)
    z = f.position["z_m"].dropna()
    assert zmax_lo <= z.max() <= zmax_hi
    home_t = f.meta["home_time_s"]
    if ground_tol is not None:
        # at arming the vehicle is on the ground
        assert abs(float(z[z.index >= home_t].iloc[:3].median())) < ground_tol
    else:
        # 3.1.3: inertial-nav CTUN.Alt converges for ~6 s after arming (-5.3 m -> +1.2 m on the ground), so the
        # reference is taken before lift-off; after the RTL the vehicle is back on the ground at home
        assert f.meta["z_reference"]["time_s"] == pytest.approx(f.start_s + 6.9, abs=0.1)
        assert abs(float(z.iloc[-5:].median())) < 1.0


@pytest.mark.reallogs
def test_z_tracks_gps_relative_altitude_in_flight():
    f = flight("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin")
    g = f.messages["GPS"]
    armed_t = f.meta["home_time_s"]
    g = g[g.index > armed_t + 10]
    z = np.interp(g.index.to_numpy(), f.position.index.to_numpy(), f.position["z_m"].to_numpy())
    ref = g["RelAlt"].to_numpy() - float(g["RelAlt"].iloc[0]) + float(z[0])
    assert np.corrcoef(z, ref)[0, 1] > 0.95
    assert np.median(np.abs(z - ref)) < 2.0


@pytest.mark.reallogs
def test_no_gps_logs_have_height_but_no_horizontal_position():
    for name in ("ac33dev_pxf_quad_nogps_althold_land_2014-10-20.bin", "ac301_apm2_quad_underpowered_nogps.log",
                 "ac34dev_pixhawk_quad_disarmed_no_gps_fix.tlog"):
        f = flight(name)
        assert f.position["x_m"].isna().all() and f.position["y_m"].isna().all()
        assert f.position["z_m"].notna().all()
        assert "no GPS fix" in f.position_source
        assert f.meta["home"] is None


@pytest.mark.reallogs
def test_attitude_is_in_radians_not_degrees():
    f = flight("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin")
    att = f.messages["ATT"]
    np.testing.assert_allclose(f.attitude["roll_rad"].to_numpy(), np.radians(att["Roll"].to_numpy()))
    yaw = np.radians(att["Yaw"].to_numpy())
    np.testing.assert_allclose(np.cos(f.attitude["yaw_rad"]), np.cos(yaw), atol=1e-12)
    assert f.rates.abs().max().max() < 10.0  # rad/s, from IMU gyros


@pytest.mark.reallogs
def test_modes_and_events_of_the_313_log_match_sources_md():
    f = flight("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin")
    t0 = f.start_s
    assert list(f.modes["mode"]) == ["STABILIZE", "LOITER", "STABILIZE", "LOITER", "CIRCLE", "RTL"]
    np.testing.assert_allclose(f.modes["time_s"].to_numpy() - t0, [0.0, 4.1, 5.0, 14.7, 296.0, 296.3], atol=0.06)
    assert list(f.events["event"]) == ["ARMED", "NOT_LANDED", "AUTO_ARMED", "TAKEOFF", "LAND_COMPLETE",
                                       "NOT_LANDED", "LAND_COMPLETE", "DISARMED"]
    np.testing.assert_allclose(f.events["time_s"].to_numpy() - t0, [0.0, 6.9, 6.9, 8.6, 331.4, 331.4, 332.5, 332.5],
                               atol=0.06)
    assert list(f.armed["armed"]) == [False, True, False]
    assert f.firmware == "ArduCopter V3.1.3 (92cdd2a3)"
    assert f.params["FRAME"] == 10.0
    assert f.meta["board"] == "PX4v2"


@pytest.mark.reallogs
def test_untimestamped_events_get_the_nearest_earlier_time_in_file_order():
    # EV/MODE in 3.1-3.3 binary logs have no time field: each takes the time of the message before it
    from logcheck.logs import read_raw

    raw = read_raw(real_log("ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin"))
    offs = raw.meta["offsets"]
    for ev_off, ev_t in zip(offs["EV"], raw.tables["EV"]["time_s"]):
        best_off, best_t = -1, None
        for name, o in offs.items():
            if name in ("EV", "ERR", "PM", "FMT", "PARM", "MSG", "D32", "DU32") or name.startswith("GPS"):
                continue
            k = np.searchsorted(o, ev_off) - 1
            if k >= 0 and o[k] > best_off and "TimeMS" in raw.tables[name]:
                best_off, best_t = o[k], raw.tables[name]["TimeMS"][k] / 1000.0
        assert ev_t == pytest.approx(best_t)


@pytest.mark.reallogs
def test_tlog_arm_cycles_from_heartbeat_base_mode():
    f = flight("ac357_pixhawk_quad_auto_missions_2018-09-17.tlog")
    ev = f.events
    assert list(ev["event"]) == ["ARMED", "DISARMED"] * 6
    w0 = f.messages["HEARTBEAT"]["wall_unix_s"].iloc[0]
    # SOURCES.md arm times are seconds of tlog (wall) time from the log start
    hb = f.messages["HEARTBEAT"]
    wall = np.interp(ev["time_s"].to_numpy(), hb.index.to_numpy(), hb["wall_unix_s"].to_numpy())
    start_wall = f.meta["wall_start_unix"]
    np.testing.assert_allclose(wall[::2] - start_wall, [241.5, 289.2, 425.5, 535.5, 641.1, 765.0], atol=1.5)
    assert w0 >= start_wall
    assert f.armed["armed"].tolist() == [False] + [True, False] * 6
    assert any("rebooted 1 time" in w for w in f.warnings)
    assert f.position.index.is_monotonic_increasing


@pytest.mark.reallogs
def test_ac3x_five_flights_modes_and_arming():
    f = flight("ac3x_pixhawk_quad_five_flights_2015-07-05.tlog")
    assert f.firmware is None  # no version STATUSTEXT in this tlog
    assert (f.events["event"] == "ARMED").sum() == 7
    assert list(f.modes["mode"])[:5] == ["STABILIZE", "LOITER", "AUTO", "LOITER", "STABILIZE"]
    assert "RTL" in set(f.modes["mode"])


@pytest.mark.reallogs
def test_copter_30_text_logs_get_a_documented_clock():
    f = flight("ac301_apm2_tradheli_auto_brownout_truncated.log")
    assert f.meta["clock"] == "gps"
    assert 170 < f.duration_s < 176  # SOURCES.md: ~173 s by GPS 'Time'
    assert any("GPS time" in w for w in f.warnings)
    assert list(f.modes["mode"]) == ["LOITER", "STABILIZE", "AUTO", "LAND", "STABILIZE", "AUTO", "RTL"]
    np.testing.assert_allclose(f.modes["time_s"].to_numpy(), [8.8, 9.8, 21.8, 31.8, 40.2, 146.0, 161.6], atol=0.6)
    # the attitude clock is evenly spaced between GPS fixes, not a 5 Hz staircase
    dt = np.diff(f.attitude.index.to_numpy())
    assert (dt == 0).mean() < 0.05
    g = flight("ac301_apm2_quad_underpowered_nogps.log")
    assert g.meta["clock"] == "nominal"
    assert any("nominal 10 Hz" in w and "LOG_BITMASK=830" in w for w in g.warnings)
    assert g.duration_s == pytest.approx(430.0, abs=0.2)


@pytest.mark.reallogs
def test_text_log_modes_are_names_already():
    f = flight("ac31_apm2_quad_fence_rtl_crash.log")
    assert f.modes["mode"].iloc[0] == "STABILIZE" and f.modes["mode_num"].iloc[0] == 0
    assert (f.modes["mode"] == "RTL").sum() > 70
    assert f.frame == "X (FRAME=1)"
    assert f.errors["subsys"].tolist()[:1] and 9 in f.errors["subsys"].tolist()  # fence breach


def test_read_log_refuses_a_picture(tmp_path):
    from logcheck.errors import LogFormatError

    p = tmp_path / "flight.bin"
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    with pytest.raises(LogFormatError, match="PNG"):
        logcheck.read_log(p)


@pytest.mark.reallogs
def test_frames_of_the_real_logs():
    assert flight("ac301_apm2_tradheli_auto_brownout_truncated.log").frame == "HELI"  # H_* swashplate params
    assert flight("ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin").frame == "QUAD"  # 'Frame: QUAD' MSG
    assert flight("ac402_chibios_quad_guided_hop_sample01.bin").frame == "QUAD"
    assert flight("ac301_apm2_quad_underpowered_nogps.log").frame == "V (FRAME=2)"


@pytest.mark.reallogs
@pytest.mark.parametrize("name", ALL)
def test_every_raw_table_has_non_decreasing_time(name):
    if name == "(absent)":
        pytest.skip("../shared/real_logs is absent")
    for tname, tab in flight(name).messages.items():
        assert tab.index.is_monotonic_increasing, tname
