"""Flight and phase segmentation on synthetic altitude profiles with known boundaries.

Every profile is built from straight segments (duration, climb rate, horizontal
speed), so the true phase boundaries are the segment joints; the tests require
each detected boundary within 1 s of its joint (the issue's criterion), with
sensor noise added to altitude and position.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from logcheck.errors import LogcheckError, ParameterError
from conftest import MISSION, assert_tiles, bumps as _bumps, kinds, make_flight, mission_flight, profile
from logcheck.phases import (
    SegmentParams,
    load_override,
    override_from_dict,
    segment,
)

TOL_S = 1.0


# --------------------------------------------------------------------------- synthetic flights


def assert_boundaries(fl, expected):
    """``expected``: list of (phase, start_s, end_s); each boundary within TOL_S."""
    got = [(p.phase, p.start_s, p.end_s) for p in fl.phases]
    assert [g[0] for g in got] == [e[0] for e in expected], got
    for (k, a, b), (_, ea, eb) in zip(got, expected):
        assert abs(a - ea) <= TOL_S, f"{k} starts at {a:.2f}, truth {ea:.2f}"
        assert abs(b - eb) <= TOL_S, f"{k} ends at {b:.2f}, truth {eb:.2f}"


def test_mission_boundaries_within_one_second():
    f, j = mission_flight()
    seg = segment(f)
    assert seg.source == "auto"
    assert len(seg.flights) == 1
    fl = seg.flights[0]
    assert fl.ended == "landed"
    assert_boundaries(
        fl,
        [
            ("takeoff", j[1], j[2]),
            ("hover", j[2], j[3]),
            ("maneuver", j[3], j[4]),
            ("hover", j[4], j[5]),
            ("landing", j[5], j[7]),  # the rate change at j[6] does not split the landing
        ],
    )
    assert_tiles(seg)
    takeoff, landing = fl.phases[0], fl.phases[-1]
    assert takeoff.mean_climb_m_s == pytest.approx(1.0, abs=0.15)
    assert landing.mean_climb_m_s == pytest.approx(-(3 + 2) / 6, abs=0.15)
    assert fl.phases[1].alt_max_m == pytest.approx(5.0, abs=0.2)
    # ground before and after the flight
    assert [(round(g.start_s), round(g.end_s)) for g in seg.ground] == [(100, round(fl.start_s)), (round(fl.end_s), 176)]


def test_phases_of_and_json_layout():
    f, _ = mission_flight()
    seg = segment(f)
    hovers = seg.phases_of("hover")
    assert len(hovers) == 2 and all(fl.index == 0 for fl, _ in hovers)
    assert [p.phase for _, p in seg.phases_of("ground")] == ["ground", "ground"]
    with pytest.raises(ParameterError, match="hovering"):
        seg.phases_of("hovering")
    d = json.loads(json.dumps(seg.to_dict(), allow_nan=False))
    assert set(d) >= {"flights", "parameters"}
    assert set(d["flights"][0]) == {"index", "start_s", "end_s", "ended", "phases", "modes"}
    assert set(d["flights"][0]["phases"][0]) == {
        "phase", "start_s", "end_s", "duration_s", "alt_min_m", "alt_max_m", "mean_climb_m_s",
        "evidence", "episode", "modes",
    }
    takeoff = d["flights"][0]["phases"][0]
    assert takeoff["evidence"][0].startswith("start: liftoff") and takeoff["evidence"][1].startswith("end: ")
    assert takeoff["episode"] is None
    # the two hovers are separated by a 15 s transit of 45 m: one episode with the default 20 s gap
    assert [p.episode for _, p in hovers] == [0, 0]
    assert d["parameters"]["liftoff_height_m"] == SegmentParams().liftoff_height_m
    assert d["source"] == "auto"


def test_constant_altitude_transit_is_not_a_hover():
    # climb, then fly along at 2 m/s for 30 s at constant height, land
    t, z, x, j = profile([(5, 0, 0), (6, 1.0, 0), (30, 0, 2.0), (6, -1.0, 0), (5, 0, 0)])
    seg = segment(make_flight(t, z, x, armed=[(101.0, True)]))
    fl = seg.flights[0]
    assert kinds(fl) == ["takeoff", "maneuver", "landing"]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("maneuver", j[2], j[3]), ("landing", j[3], j[4])])


def test_later_climb_and_descent_are_maneuvers():
    t, z, x, j = profile([(5, 0, 0), (4, 1.0, 0), (10, 0, 0), (5, 2.0, 0), (10, 0, 0), (5, -1.0, 0), (8, 0, 0),
                          (6, -1.5, 0), (5, 0, 0)])
    seg = segment(make_flight(t, z, x))
    fl = seg.flights[0]
    assert_boundaries(
        fl,
        [
            ("takeoff", j[1], j[2]),
            ("hover", j[2], j[3]),
            ("maneuver", j[3], j[4]),  # second climb
            ("hover", j[4], j[5]),
            ("maneuver", j[5], j[6]),  # intermediate descent, followed by a hold
            ("hover", j[6], j[7]),
            ("landing", j[7], j[8]),
        ],
    )
    assert "no armed/disarmed information" in " ".join(seg.warnings)


def test_hop_without_hold_is_takeoff_then_landing():
    # climb straight into the descent: the takeoff ends at the top
    t, z, x, j = profile([(5, 0, 0), (4, 1.0, 0), (4, -1.0, 0), (5, 0, 0)])
    fl = segment(make_flight(t, z, x)).flights[0]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("landing", j[2], j[3])])


def test_crash_ends_crashed_without_a_landing():
    # climb to 30 m, hover, then fall at 8 m/s with the airframe tumbling
    segs = [(5, 0, 0), (15, 2.0, 0), (10, 0, 0), (3.75, -8.0, 0), (6, 0, 0)]
    t, z, x, j = profile(segs)
    tilt = np.where((t > j[3] + 1.0) & (t < j[4] + 2), 1.8, 0.05)
    f = make_flight(t, z, x, armed=[(101.0, True), (j[4] + 1.0, False)], tilt=tilt)
    seg = segment(f)
    (fl,) = seg.flights
    assert fl.ended == "crashed"
    assert "landing" not in kinds(fl)
    assert abs(fl.end_s - j[4]) <= TOL_S
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("maneuver", j[3], j[4])])
    assert any("crash" in w for w in seg.warnings)


def test_crash_from_descent_rate_alone_no_attitude():
    segs = [(5, 0, 0), (10, 2.0, 0), (10, 0, 0), (4, -5.0, 0), (6, 0, 0)]
    t, z, x, j = profile(segs)
    f = make_flight(t, z, x)
    f.attitude = pd.DataFrame()
    assert segment(f).flights[0].ended == "crashed"


def test_crash_check_error_record_marks_a_crash():
    # a gentle-looking end, but the autopilot logged ERR subsystem 12 (crash check)
    t, z, x, j = profile([(5, 0, 0), (5, 1.0, 0), (10, 0, 0), (5, -1.0, 0), (5, 0, 0)])
    f = make_flight(t, z, x)
    f.messages["ERR"] = pd.DataFrame({"Subsys": [12], "ECode": [1]}, index=pd.Index([j[4] + 0.5], name="time_s"))
    assert segment(f).flights[0].ended == "crashed"
    f.messages["ERR"] = pd.DataFrame({"Subsys": [12], "ECode": [0]}, index=pd.Index([j[4] + 0.5], name="time_s"))
    assert segment(f).flights[0].ended == "landed"  # ECode 0 = resolved, not a crash
    # the tidy Flight.errors table (time_s, subsys, ecode) is used when present
    f.errors = pd.DataFrame({"time_s": [j[4] + 0.5], "subsys": [12], "ecode": [1]})
    assert segment(f).flights[0].ended == "crashed"


def test_log_ending_in_the_air():
    t, z, x, j = profile([(5, 0, 0), (10, 2.0, 0), (20, 0, 0), (5, 0, 4.0)])
    seg = segment(make_flight(t, z, x, armed=[(101.0, True)]))
    (fl,) = seg.flights
    assert fl.ended == "log_end"
    assert "landing" not in kinds(fl)
    assert fl.end_s == pytest.approx(t[-1])
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("maneuver", j[3], j[4])])
    assert seg.ground[-1].end_s <= fl.start_s  # no ground after a flight that never landed


def test_gap_while_disarmed_does_not_merge_flights():
    # flight 1, disarm, 10 minutes without any data, flight 2 whose altitude
    # reference has moved by 3 m (baro re-zeroed at the new arming)
    t1, z1, x1, j1 = profile([(5, 0, 0), (5, 1.0, 0), (10, 0, 0), (5, -1.0, 0), (5, 0, 0)], t0=100.0)
    t2, z2, x2, j2 = profile([(5, 0, 0), (4, 1.0, 0), (10, 0, 0), (4, -1.0, 0), (5, 0, 0)], t0=800.0, z0=3.0)
    t = np.concatenate([t1, t2])
    z = np.concatenate([z1, z2])
    x = np.concatenate([x1, x2])
    armed = [(101.0, True), (128.0, False), (801.0, True), (826.0, False)]
    seg = segment(make_flight(t, z, x, armed=armed))
    assert len(seg.flights) == 2
    a, b = seg.flights
    assert_boundaries(a, [("takeoff", j1[1], j1[2]), ("hover", j1[2], j1[3]), ("landing", j1[3], j1[4])])
    assert_boundaries(b, [("takeoff", j2[1], j2[2]), ("hover", j2[2], j2[3]), ("landing", j2[3], j2[4])])
    assert any("no altitude data" in w for w in seg.warnings)
    # the same without any armed information: the gap alone keeps them apart
    seg2 = segment(make_flight(t, z, x))
    assert len(seg2.flights) == 2
    assert all(f.ended == "landed" for f in seg2.flights)


def test_flapping_land_complete_after_hard_landing_with_drifting_baro():
    # After touchdown the baro reads +1.2 m (above the 0.4 m touchdown height),
    # and LAND_COMPLETE / NOT_LANDED toggle 150 times in 15 s: the debounced
    # land-complete hint must put the touchdown at the real one, once.
    segs = [(5, 0, 0), (5, 1.0, 0), (15, 0, 0), (3.8 / 1.2, -1.2, 0), (25, 0, 0)]
    t, z, x, j = profile(segs)
    events = [(101.0, "ARMED"), (106.0, "NOT_LANDED")]
    for k in range(150):
        events.append((j[4] + 0.1 * k, "LAND_COMPLETE" if k % 2 == 0 else "NOT_LANDED"))
    events.append((j[4] + 15.0, "LAND_COMPLETE"))
    armed = [(101.0, True), (j[4] + 20.0, False)]
    seg = segment(make_flight(t, z, x, armed=armed, events=events))
    (fl,) = seg.flights
    assert fl.ended == "landed"
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("landing", j[3], j[4])])
    # without hints the flight can only end at the disarm (drifting altitude), with a warning
    seg2 = segment(make_flight(t, z, x, armed=armed, events=events), {"use_hints": False})
    assert len(seg2.flights) == 1
    assert abs(seg2.flights[0].end_s - j[4]) <= TOL_S
    assert any("altitude drift" in w for w in seg2.warnings)


def test_low_throttle_hint_ends_flight_with_drifting_altitude():
    segs = [(5, 0, 0), (5, 1.0, 0), (15, 0, 0), (4.2 / 1.2, -1.2, 0), (20, 0, 0)]
    t, z, x, j = profile(segs)
    thr = np.where((t > j[1]) & (t < j[4]), 0.55, 0.0)
    fl = segment(make_flight(t, z, x, armed=[(101.0, True), (j[4] + 15, False)], throttle=thr)).flights[0]
    assert abs(fl.end_s - j[4]) <= TOL_S
    assert fl.ended == "landed"


def test_disarm_at_height_without_hints_ends_flight_with_drift_warning():
    segs = [(5, 0, 0), (5, 1.0, 0), (15, 0, 0), (3.5 / 1.0, -1.0, 0), (10, 0, 0)]
    t, z, x, j = profile(segs)
    seg = segment(make_flight(t, z, x, armed=[(101.0, True), (j[4] + 5, False)]))
    (fl,) = seg.flights
    assert fl.ended == "landed"
    # the flight ends at the disarm, moved back to where the last descent stopped
    assert abs(fl.end_s - j[4]) <= TOL_S
    assert any("altitude drift" in w for w in seg.warnings)


def test_no_events_at_all_and_no_gps():
    # no armed state, no events, no horizontal position: hover from climb rate alone
    t, z, _, j = profile(MISSION)
    f = make_flight(t, z, None)
    seg = segment(f)
    (fl,) = seg.flights
    # without position the level transit cannot be told from a hover: one long hold
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[5]), ("landing", j[5], j[7])])
    text = " ".join(seg.warnings)
    assert "hover is judged from the climb rate alone" in text
    assert "no armed/disarmed information" in text


def test_velocity_table_used_when_no_position():
    t, z, x, j = profile(MISSION)
    vn = np.gradient(x, t)
    f = make_flight(t, z, None, velocity={"vn_m_s": vn, "ve_m_s": np.zeros(t.size), "vu_m_s": np.gradient(z, t)})
    fl = segment(f).flights[0]
    assert kinds(fl) == ["takeoff", "hover", "maneuver", "hover", "landing"]


def test_disarmed_all_along_gives_no_flight():
    # bench test: the vehicle is carried around (altitude moves 2 m) but never armed
    t, z, x, _ = profile([(10, 0, 0), (4, 0.5, 0), (10, 0, 0), (4, -0.5, 0)])
    seg = segment(make_flight(t, z, x, armed=[(100.0, False)]))
    assert seg.flights == []
    assert len(seg.ground) == 1
    assert seg.to_dict()["flights"] == []


def test_arm_disarm_without_leaving_the_ground_gives_no_flight():
    t, z, x, _ = profile([(30, 0, 0)])
    seg = segment(make_flight(t, z, x, armed=[(105.0, True), (110.0, False), (115.0, True), (120.0, False)],
                              z_noise=0.15))
    assert seg.flights == []


def test_no_altitude_source_is_a_clear_error():
    f, _ = mission_flight()
    f.position = pd.DataFrame({"x_m": [], "y_m": [], "z_m": []})
    f.altitude = pd.DataFrame()
    with pytest.raises(LogcheckError, match="synthetic.bin: no altitude source"):
        segment(f)


def test_altitude_table_used_when_position_empty():
    f, j = mission_flight()
    f.position = pd.DataFrame({"x_m": [], "y_m": [], "z_m": []})
    seg = segment(f)
    assert seg.altitude_source == "altitude.baro_alt_m"
    assert kinds(seg.flights[0])[0] == "takeoff"


def test_unsorted_duplicate_timestamps_are_tolerated():
    t, z, x, j = profile(MISSION)
    t = np.concatenate([t, t[:50]])
    z = np.concatenate([z, z[:50]])
    x = np.concatenate([x, x[:50]])
    seg = segment(make_flight(t, z, x, armed=[(102.0, True), (172.0, False)]))
    assert_boundaries(seg.flights[0], [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("maneuver", j[3], j[4]),
                                       ("hover", j[4], j[5]), ("landing", j[5], j[7])])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_noisier_sensors_still_within_one_second(seed):
    # 10 cm baro noise and 30 cm GPS noise, different realisations
    f, j = mission_flight(z_noise=0.10, xy_noise=0.30, seed=seed)
    fl = segment(f).flights[0]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("maneuver", j[3], j[4]),
                           ("hover", j[4], j[5]), ("landing", j[5], j[7])])


def test_slow_sample_rate_log():
    # a 2 Hz altitude stream (an old tlog) gives the same boundaries
    t, z, x, j = profile(MISSION, hz=2.0)
    fl = segment(make_flight(t, z, x, armed=[(102.0, True), (172.0, False)])).flights[0]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("maneuver", j[3], j[4]),
                           ("hover", j[4], j[5]), ("landing", j[5], j[7])])


def test_short_bounce_does_not_split_the_flight():
    # touch the ground for 0.3 s (shorter than min_ground_s) and go again
    segs = [(5, 0, 0), (5, 1.0, 0), (10, 0, 0), (5, -1.0, 0), (0.3, 0, 0), (5, 1.0, 0), (10, 0, 0), (5, -1.0, 0),
            (5, 0, 0)]
    t, z, x, j = profile(segs)
    seg = segment(make_flight(t, z, x))
    assert len(seg.flights) == 1


def test_two_flights_in_one_armed_period():
    segs = [(5, 0, 0), (5, 1.0, 0), (10, 0, 0), (5, -1.0, 0), (10, 0, 0), (5, 1.0, 0), (10, 0, 0), (5, -1.0, 0),
            (5, 0, 0)]
    t, z, x, j = profile(segs)
    seg = segment(make_flight(t, z, x, armed=[(101.0, True)]))
    assert len(seg.flights) == 2
    assert_boundaries(seg.flights[1], [("takeoff", j[5], j[6]), ("hover", j[6], j[7]), ("landing", j[7], j[8])])
    assert [f.index for f in seg.flights] == [0, 1]
    g = [(round(p.start_s), round(p.end_s)) for p in seg.ground]
    assert len(g) == 3 and abs(g[1][0] - j[4]) <= 1 and abs(g[1][1] - j[5]) <= 1


# --------------------------------------------------------------------------- parameters


def test_params_from_toml_and_unknown_key(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[segment]\nliftoff_height_m = 1.5\nmin_hover_s = 5\n[analysis]\nfoo = 1\n")
    p = SegmentParams.from_toml(cfg)
    assert p.liftoff_height_m == 1.5 and p.min_hover_s == 5.0
    cfg.write_text("[segment]\nliftof_height_m = 1.5\n")
    with pytest.raises(ParameterError, match="liftof_height_m"):
        SegmentParams.from_toml(cfg)
    cfg.write_text("liftoff_height_m = 'high'\n")
    with pytest.raises(ParameterError, match="liftoff_height_m: expected a number"):
        SegmentParams.from_toml(cfg)
    cfg.write_text("[segment\n")
    with pytest.raises(ParameterError, match="invalid TOML"):
        SegmentParams.from_toml(cfg)


def test_params_validation():
    with pytest.raises(ParameterError, match="touchdown_height_m"):
        SegmentParams(liftoff_height_m=0.5).replace(touchdown_height_m=0.6)
    with pytest.raises(ParameterError, match="min_hover_s: must be"):
        SegmentParams().replace(min_hover_s=-1)
    with pytest.raises(ParameterError, match="nonsense"):
        segment(mission_flight()[0], {"nonsense": 1})
    assert SegmentParams().replace(use_hints="false").use_hints is False
    names = [d[0] for d in SegmentParams.describe()]
    assert names == SegmentParams.field_names() and all(d[3] for d in SegmentParams.describe())


def test_min_hover_parameter_changes_the_result():
    # a 4 s hold is a hover with the default 3 s minimum, not with 5 s
    t, z, x, j = profile([(5, 0, 0), (5, 1.0, 0), (4, 0, 0), (5, 1.0, 0), (10, 0, 0), (10, -1.0, 0), (5, 0, 0)])
    f = make_flight(t, z, x)
    assert kinds(segment(f).flights[0]).count("hover") == 2
    assert kinds(segment(f, {"min_hover_s": 5.0}).flights[0]).count("hover") == 1


# --------------------------------------------------------------------------- override


OVERRIDE_TOML = """
[[flight]]
ended = "landed"
start_s = 110.0
end_s = 166.0
  [[flight.phase]]
  phase = "takeoff"
  start_s = 110.0
  end_s = 115.0
  [[flight.phase]]
  phase = "hover"
  start_s = 115.0
  end_s = 135.0
  [[flight.phase]]
  phase = "landing"
  start_s = 160.0
  end_s = 166.0
"""


def test_override_is_returned_validated(tmp_path):
    path = tmp_path / "ov.toml"
    path.write_text(OVERRIDE_TOML)
    f, _ = mission_flight()
    seg = segment(f, override=load_override(path))
    assert seg.source == "override"
    (fl,) = seg.flights
    # the unlisted 135-160 s becomes a maneuver so the phases still tile the flight
    assert [(p.phase, p.start_s, p.end_s) for p in fl.phases] == [
        ("takeoff", 110.0, 115.0), ("hover", 115.0, 135.0), ("maneuver", 135.0, 160.0), ("landing", 160.0, 166.0)
    ]
    assert fl.phases[1].alt_min_m == pytest.approx(5.0, abs=0.15)
    assert fl.phases[0].mean_climb_m_s == pytest.approx(1.0, abs=0.1)
    assert seg.to_dict()["source"] == "override"
    assert_tiles(seg)
    # a path works too
    assert segment(f, override=path).flights[0].phases[0].phase == "takeoff"


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"flight": [{"phase": [{"phase": "hovering", "start_s": 1, "end_s": 2}]}]}, "phase: must be one of"),
        ({"flight": [{"phase": [{"phase": "hover", "start_s": 1, "end_s": 5},
                                {"phase": "landing", "start_s": 4, "end_s": 6}]}]}, "not overlap"),
        ({"flight": [{"phase": [{"phase": "hover", "start_s": 3, "end_s": 2}]}]}, "must be after"),
        ({"flight": [{"start_s": 0, "end_s": 10}, {"start_s": 5, "end_s": 20}]}, "previous flight"),
        ({"flight": [{"start_s": 0, "end_s": 10, "ended": "bumped"}]}, "ended: must be one of"),
        ({"flight": [{"start_s": 0, "end_s": 10, "color": 1}]}, "color: unknown key"),
        ({"flight": [{"start_s": 5, "end_s": 10, "phase": [{"phase": "hover", "start_s": 1, "end_s": 6}]}]},
         "within the flight"),
        ({"flights2": []}, "unknown key"),
    ],
)
def test_override_validation(bad, match):
    with pytest.raises(ParameterError, match=match):
        override_from_dict(bad)


# --------------------------------------------------------------------------- hints and real-log pathologies


def with_modes(f, rows):
    f.modes = pd.DataFrame({"time_s": [float(r[0]) for r in rows], "mode": [r[1] for r in rows],
                            "mode_num": [0] * len(rows)})
    return f


def test_land_mode_slow_stepped_descent_is_one_landing():
    # LAND mode at 0.2 m/s with two 3 s pauses: slower than the hold threshold and
    # interrupted, but the LAND mode entry starts one landing that runs to touchdown
    segs = [(5, 0, 0), (5, 1.0, 0), (20, 0, 0), (5, -0.2, 0), (3, 0, 0), (5, -0.2, 0), (3, 0, 0), (15, -0.2, 0),
            (5, 0, 0)]
    t, z, x, j = profile(segs)
    f = with_modes(make_flight(t, z, x, armed=[(101.0, True)], z_noise=0.05), [(100.0, "ALT_HOLD"), (j[3], "LAND")])
    fl = segment(f).flights[0]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("landing", j[3], j[8])])
    # without the mode hint the pauses are holds and only the last stretch is the landing
    fl2 = segment(f, {"use_hints": False}).flights[0]
    assert abs(fl2.phases[-1].start_s - j[7]) <= TOL_S


def test_mavlink_landing_state_starts_the_landing():
    segs = [(5, 0, 0), (5, 1.0, 0), (20, 0, 0), (25, -0.2, 0), (5, 0, 0)]
    t, z, x, j = profile(segs)
    f = make_flight(t, z, x, armed=[(101.0, True)])
    f.landed_state = pd.DataFrame({"time_s": [100.0, j[1], j[2], j[3], j[4]],
                                   "landed_state": ["ON_GROUND", "TAKEOFF", "IN_AIR", "LANDING", "ON_GROUND"]})
    fl = segment(f).flights[0]
    assert abs(fl.phases[-1].start_s - j[3]) <= TOL_S and fl.phases[-1].phase == "landing"


def test_low_flight_over_drifting_altitude_is_not_a_landing():
    # the altitude source drifts low while the vehicle skims just above the ground:
    # the altitude says "ground" for 12 s but the throttle stays at hover
    segs = [(5, 0, 0), (5, 1.0, 0), (10, 0, 0), (5, -1.0, 0), (12, 0, 0), (5, 1.0, 0), (10, 0, 0), (5, -1.0, 0),
            (5, 0, 0)]
    t, z, x, j = profile(segs)
    thr = np.where((t > j[1]) & (t < j[8]), 0.45, 0.0)
    seg = segment(make_flight(t, z, x, armed=[(101.0, True)], throttle=thr))
    assert len(seg.flights) == 1
    assert abs(seg.flights[0].end_s - j[8]) <= TOL_S
    # without the throttle the same trace is two flights
    assert len(segment(make_flight(t, z, x, armed=[(101.0, True)]), {"use_hints": False}).flights) == 2


def test_converging_estimator_after_arming_is_not_a_takeoff():
    # an inertial altitude that starts at -5 m and converges to 0 over 5 s with
    # the throttle at zero (ac313), then a real takeoff at 112 s
    t, z, x, j = profile([(12, 0, 0), (6, 1.0, 0), (15, 0, 0), (6, -1.0, 0), (5, 0, 0)])
    z = z - 5.0 * np.exp(-(t - t[0]) / 1.5)
    thr = np.where((t > j[1] - 1.0) & (t < j[4]), 0.5, 0.0)
    fl = segment(make_flight(t, z, x, armed=[(100.0, True)], throttle=thr)).flights
    assert len(fl) == 1
    assert_boundaries(fl[0], [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("landing", j[3], j[4])])


def test_telemetry_dropout_in_flight_is_bridged():
    # 8 s without any data in the middle of a hover, armed throughout
    t, z, x, j = profile(MISSION)
    keep = ~((t > 120.0) & (t < 128.0))
    seg = segment(make_flight(t[keep], z[keep], x[keep], armed=[(102.0, True), (172.0, False)]))
    assert len(seg.flights) == 1
    assert any("while armed: interpolated" in w for w in seg.warnings)
    assert seg.flights[0].ended == "landed"


def test_data_stop_before_disarm_is_landing_assumed():
    # the data stop 8 s before touchdown while descending; the DISARM comes later
    t, z, x, j = profile([(5, 0, 0), (5, 2.0, 0), (10, 0, 0), (10, -1.0, 0), (5, 0, 0)])
    t2, z2, x2, _ = profile([(20, 0, 0)], t0=200.0)
    keep = t < j[3] + 2.0
    tt, zz, xx = np.concatenate([t[keep], t2]), np.concatenate([z[keep], z2]), np.concatenate([x[keep], x2])
    seg = segment(make_flight(tt, zz, xx, armed=[(101.0, True), (j[4] + 2.0, False)]))
    (fl,) = seg.flights
    assert fl.ended == "landed"
    assert any("touchdown not seen" in w for w in seg.warnings)


def test_altitude_glitches_do_not_split_a_hover():
    t, z, x, j = profile(MISSION)
    z = z.copy()
    z[np.searchsorted(t, 125.0)] -= 6.0  # one-sample baro glitch
    z[np.searchsorted(t, 140.0) : np.searchsorted(t, 140.0) + 2] += 4.0  # two-sample glitch
    fl = segment(make_flight(t, z, x, armed=[(102.0, True), (172.0, False)])).flights[0]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("maneuver", j[3], j[4]),
                           ("hover", j[4], j[5]), ("landing", j[5], j[7])])


def test_slow_hop_with_quiet_sensors():
    # a GUIDED hop like ac402: 0.75 m at 0.2 m/s, 25 s hold, down at 0.2 m/s; the
    # per-flight hold threshold follows the quiet sensor, so the slow climb is a climb
    t, z, x, j = profile([(5, 0, 0), (3.75, 0.2, 0), (25, 0, 0), (3.75, -0.2, 0), (5, 0, 0)])
    thr = np.where((t > j[1] - 0.5) & (t < j[4] + 0.5), 0.25, 0.0)
    f = make_flight(t, z, x, armed=[(101.0, True)], throttle=thr, z_noise=0.01, xy_noise=0.02)
    fl = segment(f).flights[0]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("landing", j[3], j[4])])


# --------------------------------------------------------------------------- gusty hovers


def test_gusty_long_hover_is_one_hover():
    # a 200 s hover at 10 m in gusty wind: every 15 s a gust pushes the aircraft 0.6 m
    # downwind and the loop brings it back within 1 s (peak speed 1.9 m/s, far over
    # hover_speed_max_m_s), and in between a sag of 0.15 m over 1.5 s (peak climb rate
    # 0.31 m/s, over any hold threshold).  Neither leaves the hold region (1 m, 0.5 m),
    # so the hover is one phase, its ends within 1 s of the joints.
    t, z, x, j = profile([(5, 0, 0), (10, 1.0, 0), (200, 0, 0), (20, -0.5, 0), (5, 0, 0)])
    gusts = np.arange(j[2] + 8.0, j[3] - 5.0, 15.0)
    x = x + _bumps(t, gusts, 0.6, 1.0)
    z = z - _bumps(t, gusts + 7.5, 0.15, 1.5)
    f = make_flight(t, z, x, armed=[(101.0, True)])
    # the instantaneous criteria alone would cut this hover: check the profile really is gusty
    vx = np.gradient(x, t)
    vz = np.gradient(z, t)
    hov = (t > j[2] + 1) & (t < j[3] - 1)
    assert vx[hov].max() > 1.5 and np.abs(vz[hov]).max() > 0.25  # sampled at 10 Hz
    fl = segment(f).flights[0]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("landing", j[3], j[4])])
    # with fragment merging and speed averaging off, the same profile falls apart
    frag = segment(f, {"hover_merge_gap_s": 0.0, "hover_speed_window_s": 0.0}).flights[0]
    assert kinds(frag).count("hover") > 5


def test_brief_transit_or_step_between_hovers_is_still_a_maneuver():
    # two short excursions, each shorter than hover_merge_gap_s, that leave the hold region:
    # a 2.5 s transit at 1.5 m/s (3.75 m to a new hold point) and a 1 m climb in 2 s.
    t, z, x, j = profile([(5, 0, 0), (8, 1.0, 0), (30, 0, 0), (2.5, 0, 1.5), (30, 0, 0), (2.0, 0.5, 0),
                          (30, 0, 0), (18, -0.5, 0), (5, 0, 0)])
    fl = segment(make_flight(t, z, x, armed=[(101.0, True)])).flights[0]
    assert_boundaries(fl, [("takeoff", j[1], j[2]), ("hover", j[2], j[3]), ("maneuver", j[3], j[4]),
                           ("hover", j[4], j[5]), ("maneuver", j[5], j[6]), ("hover", j[6], j[7]),
                           ("landing", j[7], j[8])])


def test_simulated_gusty_long_hover_is_one_hover(tmp_path):
    """The closed-loop simulator flies a 240 s hover in 2 m/s wind with 0.8 m/s gusts (the
    benchmark's long-hover mission, shortened, at a 50 Hz controller rate to keep the test
    short).  The baro and the estimator wobble with the gusts (|climb| up to ~0.17 m/s against a
    hold threshold of ~0.12 m/s on this quiet flight), which used to cut the hover into six.
    Both logs give one hover, every boundary within 1 s of the simulator's truth."""
    from logcheck import read_log
    from logcheck.model.params import load_params
    from logcheck.sim.mission import mission_from_dict
    from logcheck.sim.render import write_simulation
    from logcheck.sim.run import simulate

    doc = {"name": "gusty-hover", "ground_before_s": 5.0, "arm_to_takeoff_s": 2.0, "takeoff_altitude_m": 12.0,
           "hover_s": 240.0, "climb_rate_m_s": 1.0, "descent_rate_m_s": 0.5, "ground_after_s": 3.0,
           "imu_log_hz": 10.0,
           "wind": {"mean_m_s": 2.0, "from_deg": 270.0, "gust_sigma_m_s": 0.8, "gust_tau_s": 2.0}}
    res = simulate(load_params(), mission_from_dict(doc), density_g_cm3=0.92, seed=3, rate_hz=50.0)
    want = [(ph["phase"], ph["start_s"], ph["end_s"]) for ph in res.truth["flights"][0]["phases"]
            if ph["phase"] != "ground"]
    assert [w[0] for w in want] == ["takeoff", "hover", "landing"]
    for fmt in ("bin", "tlog"):
        path, _ = write_simulation(res, tmp_path / f"gusty.{fmt}")
        fl = segment(read_log(path)).flights
        assert len(fl) == 1
        assert_boundaries(fl[0], want)
        assert fl[0].ended == "landed"


# --------------------------------------------------------------------------- numerics


def test_savgol_matches_scipy_and_is_exact_on_polynomials():
    from scipy.signal import savgol_filter

    from logcheck.phases import _savgol

    rng = np.random.default_rng(3)
    y = np.cumsum(rng.normal(size=400))
    for w, order in [(15, 2), (7, 3), (5, 1), (21, 4)]:
        ys, dy = _savgol(y, w, order, 0.1)
        assert np.allclose(ys, savgol_filter(y, w, order, mode="interp"), atol=1e-9)
        assert np.allclose(dy, savgol_filter(y, w, order, deriv=1, delta=0.1, mode="interp"), atol=1e-9)
    # a quadratic is reproduced exactly, edges included: z = 3 + 2 t - 0.5 t^2
    t = np.arange(0, 10, 0.1)
    ys, dy = _savgol(3 + 2 * t - 0.5 * t**2, 15, 2, 0.1)
    assert np.allclose(ys, 3 + 2 * t - 0.5 * t**2, atol=1e-9)
    assert np.allclose(dy, 2 - t, atol=1e-9)


def test_despike_is_a_running_median():
    from scipy.ndimage import median_filter

    from logcheck.phases import _despike

    rng = np.random.default_rng(4)
    z = rng.normal(size=300)
    for size in (3, 5, 7):
        assert np.allclose(_despike(z, size), median_filter(z, size=size, mode="nearest"))
    ramp = np.linspace(0, 5, 50)
    assert np.array_equal(_despike(ramp, 5), ramp)


def test_docs_list_every_parameter_with_its_default():
    doc = (Path(__file__).resolve().parents[1] / "docs" / "phases.md").read_text()
    ranges = SegmentParams.ranges()
    for name, default, unit, text in SegmentParams.describe():
        shown = str(default).lower() if isinstance(default, bool) else str(default)
        rng = f"{ranges[name][0]} .. {ranges[name][1]}" if name in ranges else "true / false"
        row = f"| `{name}` | {shown} | {unit} | {rng} | " + text.replace("|", "\\|") + " |"
        assert row in doc, row


# --------------------------------------------------------------------------- robustness
# (property tests over random profiles: tests/test_phases_property.py)


def test_docs_override_example_is_valid(tmp_path):
    doc = (Path(__file__).resolve().parents[1] / "docs" / "phases.md").read_text()
    section = doc.split("## Manual override", 1)[1]
    example = section.split("```toml", 1)[1].split("```", 1)[0]
    path = tmp_path / "phases.toml"
    path.write_text(example)
    ov = load_override(path)
    assert [f.ended for f in ov.flights] == ["landed", "log_end"]
    assert [k for k, _, _ in ov.flights[0].phases] == ["takeoff", "hover", "landing"]
    f, _ = mission_flight()
    seg = segment(f, override=ov)
    assert [p.phase for p in seg.flights[0].phases] == ["takeoff", "hover", "maneuver", "landing"]
    assert seg.flights[1].ended == "log_end"
