"""Segmentation of real ArduPilot logs (``../shared/real_logs``) and of the simulated sample logs.

Each expectation below says what the log's altitude trace shows, so that the
test checks the segmentation against the data, not against itself.  The
traces were inspected by plotting ``Flight.position.z_m`` with the throttle,
the armed state and the horizontal speed (``logcheck segment LOG --plot``).
"""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

import logcheck
from logcheck.cli import main
from logcheck.phases import SegmentParams, segment

from conftest import SAMPLE_LOGS, kinds, real_log

FIVE = "ac3x_pixhawk_quad_five_flights_2015-07-05.tlog"
DISARMED = "ac34dev_pixhawk_quad_disarmed_no_gps_fix.tlog"
FENCE_CRASH = "ac31_apm2_quad_fence_rtl_crash.log"
EKF_CRASH = "ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin"
BROWNOUT = "ac301_apm2_tradheli_auto_brownout_truncated.log"
LOITER = "ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin"
NOGPS_LAND = "ac33dev_pxf_quad_nogps_althold_land_2014-10-20.bin"
HOP = "ac402_chibios_quad_guided_hop_sample01.bin"

pytestmark = pytest.mark.reallogs


@functools.lru_cache(maxsize=None)
def _read(name):
    return logcheck.read_log(real_log(name))


def flight_and_seg(name):
    f = _read(name)
    return f, segment(f)



def armed_spells(f):
    """``[(start, end), ...]`` of the armed stretches from ``Flight.armed``."""
    rows = list(zip(f.armed["time_s"], f.armed["armed"]))
    out, start = [], None
    for t, a in rows:
        if a and start is None:
            start = float(t)
        elif not a and start is not None:
            out.append((start, float(t)))
            start = None
    if start is not None:
        out.append((start, float(f.position.index[-1])))
    return out


# --------------------------------------------------------------------------- five flights


def test_five_flight_tlog_has_five_flights_each_with_takeoff_and_landing():
    """GLOBAL_POSITION_INT.relative_alt climbs five times from ~0 m to 10.8, 13.3,
    10.9, 5.6 and 5.3 m and comes back to ~0 m before each DISARM; the two short
    arm/disarm cycles in between (about 5 s each) keep the altitude flat."""
    f, seg = flight_and_seg(FIVE)
    assert len(seg.flights) == 5
    spells = armed_spells(f)
    peaks = []
    for fl in seg.flights:
        assert fl.ended == "landed"
        ks = kinds(fl)
        assert ks[0] == "takeoff" and ks.count("takeoff") == 1
        assert ks[-1] == "landing" and ks.count("landing") == 1
        # each flight lies inside one armed stretch
        assert any(a - 1e-6 <= fl.start_s and fl.end_s <= b + 1.0 for a, b in spells)
        peaks.append(max(p.alt_max_m for p in fl.phases))
        # the landing ends near the ground it took off from
        assert fl.phases[-1].alt_min_m < 1.0
    assert peaks == pytest.approx([10.8, 13.3, 10.9, 5.6, 5.3], abs=0.5)
    # the arm/disarm cycles without a climb give no flight
    short = [(a, b) for a, b in spells if b - a < 10.0]
    assert len(short) == 2
    for a, b in short:
        assert not any(a <= fl.start_s <= b for fl in seg.flights)


def test_five_flight_tlog_hovers_where_the_pilot_held_position():
    """The issue asks for at least one hover in each of the five flights; the
    data supports it in flights 0, 2 and 4 only.  Flight 0 has a LOITER hold at
    ~5.5 m (HEARTBEAT custom_mode 5, 533-537 s); flights 2 and 4 have holds with
    ground speed under 0.5 m/s.  In flights 1 and 3 the pilot (STABILIZE) never
    holds position: whenever the climb rate is small the horizontal speed is
    above the hover limit, so those level stretches are transits.  The second
    half of this test checks that claim on the raw velocities, independently of
    the segmentation."""
    f, seg = flight_and_seg(FIVE)
    p = SegmentParams()
    for i in (0, 2, 4):
        hovers = seg.flights[i].phases_of("hover")
        assert hovers, f"flight {i}"
        assert all(h.duration_s >= p.min_hover_s for h in hovers)
    assert any(h.start_s <= 535.0 <= h.end_s for h in seg.flights[0].phases_of("hover"))
    # flights 1 and 3: no window of min_hover_s with |vz| and ground speed both small
    v = f.velocity
    t = np.asarray(v.index, dtype=float)
    speed = np.hypot(v["vn_m_s"].to_numpy(float), v["ve_m_s"].to_numpy(float))
    climb = np.abs(v["vu_m_s"].to_numpy(float))
    for i in (1, 3):
        fl = seg.flights[i]
        assert fl.phases_of("hover") == []
        sel = (t > fl.phases[0].end_s) & (t < fl.phases[-1].start_s)
        still = (speed[sel] <= p.hover_speed_max_m_s) & (climb[sel] <= p.hold_climb_max_m_s)
        ts = t[sel]
        longest = 0.0
        start = None
        for k in range(ts.size):
            if still[k] and start is None:
                start = ts[k]
            elif not still[k] and start is not None:
                longest = max(longest, ts[k - 1] - start)
                start = None
        assert longest < p.min_hover_s, f"flight {i} holds still for {longest:.1f} s"


# --------------------------------------------------------------------------- takeoff to the end of the climb

AUTO_MISSIONS = "ac357_pixhawk_quad_auto_missions_2018-09-17.tlog"


def _raw_altitude(f):
    z = f.position["z_m"]
    return np.asarray(z.index, dtype=float), z.to_numpy(dtype=float)


def _initial_climb_top(t, z, t_lift, drop_m=1.5, hold_s=10.0, band_m=1.0):
    """Highest raw altitude of the climb from ``t_lift`` until it has certainly ended:
    the first drop of ``drop_m`` below the running maximum, or the first ``hold_s``
    window whose altitude stays within ``band_m`` (a hold), whichever comes first.
    Computed on the raw trace, independently of the segmentation."""
    sel = t >= t_lift
    ts, zs = t[sel], z[sel]
    run_max = np.maximum.accumulate(zs)
    end = ts.size
    dropped = np.flatnonzero(run_max - zs >= drop_m)
    if dropped.size:
        end = int(dropped[0])
    j = 0
    for i in range(ts.size):
        while ts[i] - ts[j] > hold_s:
            j += 1
        if ts[i] - ts[j] >= hold_s - 0.5 and np.ptp(zs[j : i + 1]) <= band_m and zs[j] - zs[0] > 1.0:
            end = min(end, j + 1)
            break
    return float(np.max(zs[: max(end, 1)]))


def assert_takeoff_ends_at_the_end_of_the_climb(f, fl, frac=0.7, after_s=10.0, more_m=1.5):
    """At the takeoff's end the vehicle has reached ``frac`` of the initial climb's height
    above the ground, and in the next ``after_s`` it climbs at most ``more_m`` higher."""
    t, z = _raw_altitude(f)
    to = fl.phases[0]
    assert to.phase == "takeoff"
    z_ground = float(np.median(z[(t >= fl.start_s - 3.0) & (t <= fl.start_s)]))
    z_end = float(np.median(z[np.abs(t - to.end_s) <= 0.5]))
    top = _initial_climb_top(t, z, fl.start_s)
    assert z_end - z_ground >= frac * (top - z_ground), (fl.index, to.end_s, z_end, top)
    later = z[(t > to.end_s) & (t <= to.end_s + after_s)]
    assert later.size == 0 or later.max() <= z_end + more_m, (fl.index, to.end_s, z_end, later.max())


def test_five_flight_tlog_takeoffs_end_at_the_end_of_the_climb():
    """Flight 0 lifts to 0.5 m, wobbles there for ~4 s and climbs in steps to 10.6 m by
    523 s before coming down to a LOITER hold at 5 m: one takeoff to 10.6 m (it used to
    end at 0.5 m).  The others climb straight to 7.2, 8.2, 5.0 and ~4 m."""
    f, seg = flight_and_seg(FIVE)
    for fl in seg.flights:
        assert_takeoff_ends_at_the_end_of_the_climb(f, fl)
    assert seg.flights[0].phases[0].alt_max_m > 10.0


def test_loiter_log_takeoff_runs_from_the_ground_to_the_loiter_altitude():
    """TAKEOFF event at 321.6 s, a climb to ~6.6 m by 329.6 s that creeps on to 7.0 m in
    LOITER: the takeoff ends at the end of the climb, and its evidence names the event."""
    f, seg = flight_and_seg(LOITER)
    fl = seg.flights[0]
    assert_takeoff_ends_at_the_end_of_the_climb(f, fl)
    to = fl.phases[0]
    assert 6.0 < to.alt_max_m < 7.5
    assert "TAKEOFF event" in to.evidence[0]
    assert [m for m, _, _ in fl.modes] == ["STABILIZE", "LOITER", "CIRCLE", "RTL"]
    assert all("LOITER" in h.modes for h in fl.phases_of("hover"))
    assert {"ARMED", "TAKEOFF", "LAND_COMPLETE", "DISARMED"} <= {n for _, n in seg.events}
    # the low LOITER hovers before the long transits are one episode, the later ones others
    eps = [h.episode for h in fl.phases_of("hover")]
    assert eps == sorted(eps) and eps[0] == eps[1] and len(set(eps)) >= 2


def test_auto_missions_takeoffs_climb_to_the_mission_altitude():
    """Five AUTO missions, each climbing to ~19 m before flying on: one takeoff to ~19 m each,
    the mission items decoded from MISSION_CURRENT while in AUTO."""
    f, seg = flight_and_seg(AUTO_MISSIONS)
    assert len(seg.flights) == 5
    for fl in seg.flights:
        assert_takeoff_ends_at_the_end_of_the_climb(f, fl)
        assert fl.phases[0].alt_max_m > 17.0
        assert "AUTO" in fl.phases[0].modes
    from logcheck.logs.events import autopilot_evidence

    ev = autopilot_evidence(f)
    assert ev.mission and all(i.source == "MISSION_CURRENT" for i in ev.mission)
    assert all(ev.mode_at(i.start_s) == "AUTO" for i in ev.mission)


def test_brownout_log_auto_takeoff_is_bounded_by_the_altitude_not_the_item():
    """AUTO NAV_TAKEOFF at 22.0 s (CMD CId 22), the next item at 27.4 s while the vehicle is
    still climbing to 9.5 m at 31 s; LAND mode at 31.9 s is followed by a re-takeoff in
    STABILIZE.  The altitude decides both, and the evidence says so."""
    f, seg = flight_and_seg(BROWNOUT)
    fl = seg.flights[0]
    to = fl.phases[0]
    assert "NAV_TAKEOFF item at 22.0 s" in to.evidence[0]
    assert "not used (the altitude disagrees)" in to.evidence[1]
    assert to.alt_max_m > 9.0
    assert "LAND mode at 31.9 s not used" in fl.phases[-1].evidence[0]


@pytest.mark.parametrize("name", [FIVE, LOITER, AUTO_MISSIONS, EKF_CRASH, BROWNOUT, HOP])
def test_no_transit_at_constant_altitude_is_a_hover(name):
    """Every hover of the real logs holds its spot: the median ground speed from the log's own
    velocities is within the hover limit, and so is its net displacement per second."""
    f, seg = flight_and_seg(name)
    v = f.velocity
    if v is None or len(v) == 0 or "vn_m_s" not in v.columns:
        pytest.skip(f"{name}: no velocity table")
    t = np.asarray(v.index, dtype=float)
    speed = np.hypot(v["vn_m_s"].to_numpy(float), v["ve_m_s"].to_numpy(float))
    pos = f.position
    tp = np.asarray(pos.index, dtype=float)
    limit = SegmentParams().hover_speed_max_m_s
    n = 0
    for fl in seg.flights:
        for h in fl.phases_of("hover"):
            sel = (t >= h.start_s) & (t <= h.end_s)
            if sel.sum() >= 3:
                assert np.median(speed[sel]) <= limit, (h.start_s, h.end_s, float(np.median(speed[sel])))
            a = np.abs(tp - h.start_s).argmin()
            b = np.abs(tp - h.end_s).argmin()
            d = math.hypot(pos["x_m"].iloc[b] - pos["x_m"].iloc[a], pos["y_m"].iloc[b] - pos["y_m"].iloc[a])
            assert not d / h.duration_s > limit, (h.start_s, h.end_s, d)
            n += 1
    # the AUTO missions fly their level legs at ~5 m/s and the brownout log never holds:
    # no hover there is right; the others have position holds
    assert n or name in (BROWNOUT, AUTO_MISSIONS), f"{name}: no hover at all"


# --------------------------------------------------------------------------- no flight


def test_disarmed_no_fix_tlog_has_no_flight(capsys):
    """HEARTBEAT is disarmed throughout and relative_alt stays within 0.05-0.13 m."""
    f, seg = flight_and_seg(DISARMED)
    assert not f.armed["armed"].any()
    assert seg.flights == []
    assert len(seg.ground) >= 1
    assert main(["segment", str(real_log(DISARMED))]) == 0
    assert "no flight found" in capsys.readouterr().out


# --------------------------------------------------------------------------- crashes


def test_fence_rtl_crash_log_ends_crashed():
    """CTUN.BarAlt climbs to ~107 m, then falls ~100 m in ~15 s after the fence
    breach / radio failsafe; ATT shows the airframe inverted, ERR 12 (crash check)
    is logged and the autopilot disarms: a crash, not a landing."""
    f, seg = flight_and_seg(FENCE_CRASH)
    assert len(seg.flights) == 1
    fl = seg.flights[0]
    assert fl.ended in ("crashed", "log_end")
    assert fl.ended != "landed"
    assert "landing" not in kinds(fl)
    assert max(p.alt_max_m for p in fl.phases) > 90.0
    assert kinds(fl)[0] == "takeoff"


def test_ekf_crash_log_does_not_end_landed():
    """LOITER at 5-7 m, then ACRO, an EKF variance error and CTUN.Alt diving to
    -15 m; the log stops with ThrOut ~400 and no DISARM (dronekit-la calls it a
    crash and a truncated log)."""
    f, seg = flight_and_seg(EKF_CRASH)
    assert len(seg.flights) == 1
    fl = seg.flights[0]
    assert fl.ended in ("crashed", "log_end")
    assert "landing" not in kinds(fl)
    assert fl.phases_of("hover"), "the LOITER hold at 5-7 m is a hover"


# --------------------------------------------------------------------------- brown-out


def test_brownout_log_second_flight_ends_in_the_air():
    """Flight 1 climbs in AUTO to ~11 m, comes down in LAND, flies again and lands
    before the DISARM; after the re-arm the heli climbs to ~53 m in AUTO and the
    log stops there (brown-out), throttle still ~0.7."""
    f, seg = flight_and_seg(BROWNOUT)
    assert len(seg.flights) == 2
    first, second = seg.flights
    assert first.ended == "landed"
    assert second.ended == "log_end"
    assert "landing" not in kinds(second)
    assert second.end_s == pytest.approx(float(f.position.index[-1]), abs=0.2)
    assert max(p.alt_max_m for p in second.phases) > 45.0


# --------------------------------------------------------------------------- other real logs


def test_loiter_log_one_clean_flight_hovers_and_transits():
    """TAKEOFF event, LOITER at ~7-8 m for ~170 s, then ~19 m, RTL, LAND_COMPLETE and
    DISARM: the cleanest complete flight.  CTUN.Alt starts at -5.3 m and converges
    to the ground level within ~6 s of arming (throttle at zero): not a climb.
    The altitude alone suggests one 170 s hover, but NTUN shows the pilot flying
    the LOITER around at 2-4 m/s most of that time: those level stretches are
    transits (maneuver), and only the stretches held in place are hovers."""
    f, seg = flight_and_seg(LOITER)
    assert len(seg.flights) == 1
    fl = seg.flights[0]
    assert fl.ended == "landed"
    assert kinds(fl)[0] == "takeoff" and kinds(fl)[-1] == "landing"
    takeoff_ev = float(f.events.loc[f.events["event"] == "TAKEOFF", "time_s"].iloc[0])
    assert abs(fl.start_s - takeoff_ev) < 2.0
    low_hovers = [h for h in fl.phases_of("hover") if 6.0 < h.alt_min_m and h.alt_max_m < 8.0]
    assert len(low_hovers) >= 3
    # level maneuvers in the low LOITER are fast transits, checked on the raw velocities
    v = f.velocity
    t = np.asarray(v.index, dtype=float)
    speed = np.hypot(v["vn_m_s"].to_numpy(float), v["ve_m_s"].to_numpy(float))
    level = [p for p in fl.phases_of("maneuver") if p.end_s < 490 and abs(p.mean_climb_m_s) < 0.1 and p.duration_s > 10]
    assert level
    for p in level:
        sel = (t >= p.start_s) & (t <= p.end_s)
        assert np.median(speed[sel]) > SegmentParams().hover_speed_max_m_s


def test_no_gps_land_mode_log():
    """ALT_HOLD flight to ~4.5 m without GPS, LAND mode at 163.7 s descending at
    ~0.25 m/s with pauses, LAND_COMPLETE at ~183 s: the landing starts at the LAND
    mode entry although the descent is slower than the hold threshold."""
    f, seg = flight_and_seg(NOGPS_LAND)
    assert any("climb rate alone" in w for w in seg.warnings)
    assert len(seg.flights) == 1
    fl = seg.flights[0]
    assert fl.ended == "landed"
    land = fl.phases[-1]
    assert land.phase == "landing"
    land_mode = float(f.modes.loc[f.modes["mode"] == "LAND", "time_s"].iloc[0])
    assert abs(land.start_s - land_mode) <= 1.0
    assert land.mean_climb_m_s < -0.1


def test_guided_hop_is_a_flight():
    """A GUIDED hop: CTUN.Alt rises 0.75 m at ~0.2 m/s, holds ~28 s, and comes
    back down at ~0.2 m/s; throttle ~0.25 while up, zero before and after."""
    f, seg = flight_and_seg(HOP)
    assert len(seg.flights) == 1
    fl = seg.flights[0]
    assert kinds(fl) == ["takeoff", "hover", "landing"]
    assert fl.phases[1].duration_s > 20.0
    assert fl.ended == "landed"


def test_cli_json_on_real_log(capsys):
    assert main(["segment", str(real_log(FIVE)), "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["flights"]) == 5
    assert d["parameters"]["min_hover_s"] == SegmentParams().min_hover_s
    # issue 12 additions: evidence and episode per phase, modes per flight and for the log
    for fl in d["flights"]:
        assert fl["modes"] and all(set(m) == {"mode", "start_s", "end_s"} for m in fl["modes"])
        for ph in fl["phases"]:
            assert ph["evidence"][0].startswith("start: ") and ph["evidence"][1].startswith("end: ")
            assert (ph["episode"] is None) == (ph["phase"] != "hover")
    assert [m["mode"] for m in d["flights"][1]["modes"]] == ["STABILIZE", "RTL", "STABILIZE"]
    assert [e["event"] for e in d["events"]].count("ARMED") == 7


def test_cli_plot_on_real_log(tmp_path, capsys):
    out = tmp_path / "seg.png"
    assert main(["segment", str(real_log(LOITER)), "--plot", str(out), "--quiet"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20000


# --------------------------------------------------------------------------- simulated logs with truth


def _samples():
    if not SAMPLE_LOGS.is_dir():
        return []
    return sorted(p for p in SAMPLE_LOGS.iterdir() if p.suffix in (".bin", ".tlog")
                  and (p.parent / (p.stem + ".truth.json")).is_file())


@pytest.mark.parametrize("path", _samples(), ids=lambda p: p.name)
def test_simulated_boundaries_within_one_second_of_truth(path):
    """The simulator's sidecar gives the true liftoff, end of climb, LAND command and
    touchdown; every detected boundary must be within 1 s of it."""
    truth = json.loads((path.parent / (path.stem + ".truth.json")).read_text())
    seg = segment(logcheck.read_log(path))
    true_flights = truth["flights"]
    assert len(seg.flights) == len(true_flights)
    for fl, tf in zip(seg.flights, true_flights):
        expected = [p for p in tf["phases"] if p["phase"] != "ground"]
        assert kinds(fl) == [p["phase"] for p in expected]
        for got, exp in zip(fl.phases, expected):
            assert abs(got.start_s - exp["start_s"]) <= 1.0, (got, exp)
            assert abs(got.end_s - exp["end_s"]) <= 1.0, (got, exp)
        assert fl.ended == "landed"
