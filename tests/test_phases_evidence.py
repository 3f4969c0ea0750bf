"""The autopilot's evidence in the segmentation: decoding (logcheck.logs.events) and use.

Synthetic flights carry the records a real log has (MODE changes, DataFlash CMD
items, MAVLink MISSION_CURRENT / MISSION_ITEM, EV events, landed state), so
each test knows where the boundaries are and what the autopilot said.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from logcheck.logs.events import autopilot_evidence
from logcheck.phases import segment

from conftest import bumps as _bumps, kinds, make_flight, profile

TOL_S = 1.0


def _with_modes(f, modes):
    f.modes = pd.DataFrame({"time_s": [float(t) for t, _ in modes], "mode": [m for _, m in modes],
                            "mode_num": [0] * len(modes)})
    return f


def _with_cmd(f, items):
    """DataFlash CMD records ``(time, item number, MAV_CMD id)``."""
    idx = pd.Index([float(t) for t, _, _ in items], name="time_s")
    f.messages = dict(f.messages)
    f.messages["CMD"] = pd.DataFrame({"CTot": [len(items)] * len(items), "CNum": [n for _, n, _ in items],
                                      "CId": [c for _, _, c in items]}, index=idx)
    return f


# --------------------------------------------------------------------------- decoding


def test_cmd_records_become_mission_items_that_end_at_the_next_item_or_leaving_auto():
    t, z, x, _ = profile([(10, 0, 0), (60, 0, 0)])
    f = make_flight(t, z, x)
    _with_modes(f, [(100.0, "STABILIZE"), (105.0, "AUTO"), (150.0, "LOITER")])
    _with_cmd(f, [(100.0, 0, 16), (105.0, 1, 22), (112.0, 2, 19), (130.0, 3, 21)])
    ev = autopilot_evidence(f)
    assert [(i.seq, i.name) for i in ev.mission] == [(1, "NAV_TAKEOFF"), (2, "NAV_LOITER_TIME"), (3, "NAV_LAND")]
    assert [(i.start_s, i.end_s) for i in ev.mission] == [(105.0, 112.0), (112.0, 130.0), (130.0, 150.0)]
    assert (105.0, "NAV_TAKEOFF item") in ev.takeoff_starts
    assert (130.0, "NAV_LAND item") in ev.landing_starts
    assert [(m.mode, m.start_s, m.end_s) for m in ev.modes] == [
        ("STABILIZE", 100.0, 105.0), ("AUTO", 105.0, 150.0), ("LOITER", 150.0, 170.0)]
    assert ev.mode_at(120.0) == "AUTO" and ev.mode_at(99.0) is None


def test_mavlink_mission_current_changes_in_auto_with_commands_from_mission_items():
    t, z, x, _ = profile([(10, 0, 0), (60, 0, 0)])
    f = make_flight(t, z, x)
    _with_modes(f, [(100.0, "STABILIZE"), (110.0, "AUTO"), (150.0, "STABILIZE")])
    ts = np.arange(100.0, 170.0, 1.0)
    seq = np.where(ts < 120, 1, np.where(ts < 140, 2, 3))
    f.messages = {"MISSION_CURRENT": pd.DataFrame({"seq": seq}, index=pd.Index(ts, name="time_s")),
                  "MISSION_ITEM": pd.DataFrame({"seq": [1, 2], "command": [22, 17]},
                                               index=pd.Index([90.0, 90.0], name="time_s"))}
    ev = autopilot_evidence(f)
    # seq 1 is current while entering AUTO, then 2, then 3; nothing after leaving AUTO
    assert [(i.start_s, i.seq, i.name) for i in ev.mission] == [
        (110.0, 1, "NAV_TAKEOFF"), (120.0, 2, "NAV_LOITER_UNLIM"), (140.0, 3, "ITEM_3")]
    assert ev.mission[-1].end_s == 150.0


def test_land_detector_landed_state_crash_and_marks():
    t, z, x, _ = profile([(10, 0, 0), (60, 0, 0)])
    f = make_flight(t, z, x, events=[(101.0, "ARMED"), (103.0, "TAKEOFF"), (150.0, "LAND_COMPLETE"),
                                     (151.0, "LAND_COMPLETE"), (155.0, "DISARMED")],
                    armed=[(101.0, True), (155.0, False)])
    f.landed_state = pd.DataFrame({"time_s": [102.0, 140.0, 149.0], "landed_state": ["IN_AIR", "LANDING", "1"]})
    f.errors = pd.DataFrame({"time_s": [120.0, 121.0], "subsys": [12, 9], "ecode": [1, 1]})
    ev = autopilot_evidence(f)
    assert ev.land_detector == [(102.0, False), (103.0, False), (140.0, False), (149.0, True), (150.0, True),
                                (151.0, True)]
    assert (140.0, "MAVLink LANDING state") in ev.landing_starts
    assert ev.crash == [(120.0, "crash check error")]  # ERR 9 (fence) is not a crash
    assert ev.armed == [(101.0, True), (155.0, False)]
    marks = ev.marks()
    assert [n for _, n in marks] == ["ARMED", "TAKEOFF", "CRASH", "LAND_COMPLETE", "DISARMED"]


def test_no_autopilot_records_gives_empty_evidence():
    t, z, x, _ = profile([(10, 0, 0), (10, 1.0, 0)])
    ev = autopilot_evidence(make_flight(t, z, x))
    assert ev.modes == [] and ev.mission == [] and ev.land_detector == [] and ev.marks() == []


# --------------------------------------------------------------------------- use in the segmentation


AUTO_MISSION = [(10, 0, 0), (8, 1.0, 0), (40, 0, 0), (8, -1.0, 0), (10, 0, 0)]


def _auto_flight(long_gust=False):
    t, z, x, j = profile(AUTO_MISSION)
    if long_gust:
        # a 6 s push 3 m downwind and back in the middle of the loiter (peak 1.6 m/s): longer
        # than hover_merge_gap_s and out of the hold region, so without the LOITER_TIME item
        # the hover falls in two
        x = x + _bumps(t, [j[2] + 20.0], 3.0, 6.0)
    f = make_flight(t, z, x, armed=[(102.0, True), (j[5] - 2.0, False)])
    _with_modes(f, [(100.0, "STABILIZE"), (j[1] - 1.0, "AUTO")])
    _with_cmd(f, [(j[1] - 1.0, 1, 22), (j[2] + 0.5, 2, 19), (j[3], 3, 21)])
    return f, j


def test_auto_mission_items_are_recorded_as_the_evidence_of_each_boundary():
    f, j = _auto_flight()
    seg = segment(f)
    fl = seg.flights[0]
    assert kinds(fl) == ["takeoff", "hover", "landing"]
    to, hov, land = fl.phases
    assert abs(to.end_s - j[2]) <= TOL_S and abs(land.start_s - j[3]) <= TOL_S
    assert "NAV_TAKEOFF item at" in to.evidence[0]
    assert "NAV_TAKEOFF item completed" in to.evidence[1] and "(agrees)" in to.evidence[1]
    assert land.evidence[0].startswith("start: NAV_LAND item at")
    assert any(e.startswith("item: NAV_LOITER_TIME") for e in hov.evidence)
    assert hov.modes == ["AUTO"] and hov.episode == 0
    assert [m for m, _, _ in fl.modes] == ["AUTO"]
    d = seg.to_dict()
    assert d["flights"][0]["modes"][0]["mode"] == "AUTO"
    assert {"time_s": pytest.approx(j[1] - 1.0), "event": "NAV_TAKEOFF item"} in d["events"]


def test_loiter_time_item_keeps_a_gust_pushed_hover_whole():
    f, j = _auto_flight(long_gust=True)
    fl = segment(f).flights[0]
    assert kinds(fl) == ["takeoff", "hover", "landing"]
    # the same flight without the mission: the long gust splits the hover
    f.messages = {}
    assert kinds(segment(f).flights[0]).count("hover") == 2


def test_nav_land_item_the_altitude_contradicts_is_not_used():
    # the NAV_LAND record comes 15 s before the descent (a climb follows it): the kinematics decide
    f, j = _auto_flight()
    _with_cmd(f, [(j[1] - 1.0, 1, 22), (j[2] + 0.5, 2, 19), (j[2] + 2.0, 3, 21), (j[2] + 4.0, 4, 16)])
    t, z, x, j2 = profile([(10, 0, 0), (8, 1.0, 0), (10, 0, 0), (3, 1.0, 0), (27, 0, 0), (11, -1.0, 0), (10, 0, 0)])
    g = make_flight(t, z, x, armed=[(102.0, True), (j2[6] - 2.0, False)])
    g.messages = f.messages
    fl = segment(g).flights[0]
    land = fl.phases[-1]
    assert land.phase == "landing" and abs(land.start_s - j2[5]) <= TOL_S
    assert "not used (the altitude disagrees)" in land.evidence[0]


def test_hovers_separated_by_short_repositioning_share_an_episode():
    # hover, 4 s repositioning at 1.5 m/s (6 m), hover, a 3 m climb, hover, land
    segs = [(10, 0, 0), (5, 1.0, 0), (20, 0, 0), (4, 0, 1.5), (20, 0, 0), (3, 1.0, 0), (20, 0, 0),
            (8, -1.0, 0), (10, 0, 0)]
    t, z, x, j = profile(segs)
    f = make_flight(t, z, x, armed=[(102.0, True)])
    fl = segment(f).flights[0]
    assert kinds(fl) == ["takeoff", "hover", "maneuver", "hover", "maneuver", "hover", "landing"]
    assert [p.episode for p in fl.phases_of("hover")] == [0, 0, 1]
    assert all(p.episode is None for p in fl.phases if p.phase != "hover")
    # a change of flight mode during the repositioning starts a new episode
    _with_modes(f, [(100.0, "LOITER"), (j[3] + 1.0, "POSHOLD")])
    fl = segment(f).flights[0]
    assert [p.episode for p in fl.phases_of("hover")] == [0, 1, 2]
    assert fl.phases_of("hover")[1].modes == ["POSHOLD"]
    # a longer repositioning is two episodes even in one mode
    assert [p.episode for p in segment(f, {"episode_gap_s": 2.0}).flights[0].phases_of("hover")] == [0, 1, 2]
