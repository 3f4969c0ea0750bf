"""Property tests of the segmentation over random flight profiles.

Two generators:

* *any* profile (straight segments of any duration, climb rate and speed, with
  flapping land-detector events and noise): the segmentation must be
  consistent: flights and phases tile time without overlap, every flight has
  exactly one takeoff (first) and at most one landing (last, and only when it
  ended ``landed``), ground spells lie outside flights;
* *mission-like* profiles with a known answer (ground, a climb of one to three
  rates, hovers, level transits and altitude steps of at least the sizes
  below, a final descent, ground): every phase boundary must be within
  ``TOL_S`` of the generating profile's joints.  The takeoff is the whole
  initial climb however its rate changes.

Under ``CI=true`` the examples are derandomized (``tests/conftest.py``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from logcheck.phases import segment

from conftest import assert_tiles, kinds, make_flight, profile

TOL_S = 1.0


def assert_consistent(seg, t):
    """The properties every segmentation has, whatever the input."""
    assert_tiles(seg)
    items = sorted([(g.start_s, g.end_s) for g in seg.ground] + [(f.start_s, f.end_s) for f in seg.flights])
    for (a0, a1), (b0, b1) in zip(items, items[1:]):
        assert b0 >= a1 - 1e-9, f"overlap: {a0:.2f}-{a1:.2f} and {b0:.2f}-{b1:.2f}"
    for fl in seg.flights:
        k = kinds(fl)
        assert fl.ended in ("landed", "crashed", "log_end")
        assert set(k) <= {"takeoff", "hover", "landing", "maneuver"}
        assert k[0] == "takeoff" and k.count("takeoff") == 1
        assert k.count("landing") <= 1
        if "landing" in k:
            assert k[-1] == "landing" and fl.ended == "landed"
        assert t[0] - 1e-6 <= fl.start_s < fl.end_s <= t[-1] + 1e-6
        for p in fl.phases:
            assert p.evidence and p.evidence[0].startswith("start: ") and p.evidence[1].startswith("end: ")
            assert (p.episode is not None) == (p.phase == "hover")
    json.dumps(seg.to_dict(), allow_nan=False)


def _flapping(t, flap, seed):
    rng = np.random.default_rng(seed)
    return sorted((float(rng.uniform(t[0], t[-1])), "LAND_COMPLETE" if k % 2 else "NOT_LANDED") for k in range(flap))


def test_flights_do_not_overlap_when_a_touchdown_runs_into_the_next_liftoff():
    """The example hypothesis found (issue 12): with 0.25 m of noise and flapping land-detector
    events, the first flight's touchdown moved forward past the point the second flight's
    liftoff moved back to (105.6 s against 105.8 s).  The liftoff now never moves back
    before the previous flight's end."""
    segs = [(1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (9.0, 0.0, 0.0)]
    t, z, x, _ = profile(segs)
    seg = segment(make_flight(t, z, x, armed=None, events=_flapping(t, 24, 0), z_noise=0.25, seed=0))
    assert len(seg.flights) >= 2  # the noise makes two flights of it: the case that overlapped
    assert_consistent(seg, t)


_segment_st = st.tuples(st.floats(0.5, 20.0), st.floats(-3.0, 3.0), st.floats(-4.0, 4.0))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    segs=st.lists(_segment_st, min_size=1, max_size=8),
    noise=st.floats(0.0, 0.3),
    armed=st.sampled_from(["none", "all", "late"]),
    flap=st.integers(0, 40),
    seed=st.integers(0, 1000),
)
def test_any_profile_gives_a_consistent_segmentation(segs, noise, armed, flap, seed):
    t, z, x, _ = profile(segs)
    arm = {"none": None, "all": [(t[0], True)], "late": [(t[0] + 1.0, True), (t[-1] - 1.0, False)]}[armed]
    seg = segment(make_flight(t, z, x, armed=arm, events=_flapping(t, flap, seed), z_noise=noise, seed=seed))
    assert_consistent(seg, t)


# --------------------------------------------------------------------------- known answers


@st.composite
def missions(draw):
    """``(segments, expected)``: a mission-like profile and its phases as segment-index ranges."""
    segs = [(draw(st.floats(4.0, 8.0)), 0.0, 0.0)]  # ground
    z = 0.0
    n_climb = draw(st.integers(1, 3))
    for _ in range(n_climb):  # the initial climb, its rate changing
        d, c = draw(st.floats(2.0, 6.0)), draw(st.floats(0.6, 2.5))
        segs.append((d, c, 0.0))
        z += d * c
    expected = [("takeoff", 1, 1 + n_climb)]
    prev = None
    for i in range(draw(st.integers(1, 4))):
        choices = ["hover", "transit"] if i == 0 else ["hover", "transit", "step"]
        kind = draw(st.sampled_from([c for c in choices if c != prev or c == "step"]))
        if kind == "hover":
            segs.append((draw(st.floats(8.0, 20.0)), 0.0, 0.0))
        elif kind == "transit":  # level and fast; at least takeoff_level_s after the climb
            segs.append((draw(st.floats(12.0, 20.0)), 0.0, draw(st.sampled_from([-1.0, 1.0])) * draw(st.floats(2.0, 4.0))))
        else:  # a step up or down of 1.6 m or more, staying 3 m or more above the ground
            d, c = draw(st.floats(2.0, 5.0)), draw(st.floats(0.8, 2.0))
            c = -c if z - d * c >= 3.0 and draw(st.booleans()) else c
            segs.append((d, c, 0.0))
            z += d * c
        phase = "hover" if kind == "hover" else "maneuver"
        k = len(segs) - 1
        if expected[-1][0] == phase == "maneuver":
            expected[-1] = ("maneuver", expected[-1][1], k + 1)
        else:
            expected.append((phase, k, k + 1))
        prev = kind
    if expected[-1][0] == "maneuver" and segs[-1][1] < 0:  # a descent step runs into the landing
        segs.append((draw(st.floats(8.0, 12.0)), 0.0, 0.0))
        expected.append(("hover", len(segs) - 1, len(segs)))
    rate = draw(st.floats(0.5, 2.0))
    segs.append((z / rate, -rate, 0.0))
    expected.append(("landing", len(segs) - 1, len(segs)))
    segs.append((draw(st.floats(5.0, 10.0)), 0.0, 0.0))
    return segs, expected


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mission=missions(), noise=st.floats(0.0, 0.05), armed=st.booleans(), seed=st.integers(0, 1000))
def test_mission_profile_boundaries_within_tolerance_of_the_joints(mission, noise, armed, seed):
    segs, expected = mission
    t, z, x, j = profile(segs)
    arm = [(t[0] + 1.0, True), (t[-1] - 1.0, False)] if armed else None
    seg = segment(make_flight(t, z, x, armed=arm, z_noise=noise, seed=seed))
    assert_consistent(seg, t)
    assert len(seg.flights) == 1
    fl = seg.flights[0]
    got = [(p.phase, p.start_s, p.end_s) for p in fl.phases]
    want = [(k, j[a], j[b]) for k, a, b in expected]
    assert [g[0] for g in got] == [w[0] for w in want], (got, want)
    for (k, a, b), (_, wa, wb) in zip(got, want):
        assert abs(a - wa) <= TOL_S and abs(b - wb) <= TOL_S, (k, a, b, wa, wb)
    assert fl.ended == "landed"
    assert not math.isnan(fl.phases[0].alt_max_m)


@pytest.mark.parametrize("rates", [(1.0, 0.25, 1.0), (2.0, 0.6), (0.5, 1.5, 0.8)])
def test_takeoff_is_not_split_by_changes_of_climb_rate(rates):
    """A climb that slows down (or speeds up) on the way is one takeoff, to the first hold."""
    segs = [(5.0, 0.0, 0.0)] + [(4.0, c, 0.0) for c in rates] + [(15.0, 0.0, 0.0), (10.0, -sum(4.0 * c for c in rates) / 10.0, 0.0), (5.0, 0.0, 0.0)]
    t, z, x, j = profile(segs)
    fl = segment(make_flight(t, z, x, armed=[(101.0, True)])).flights[0]
    k = len(rates)
    assert kinds(fl) == ["takeoff", "hover", "landing"]
    assert abs(fl.phases[0].end_s - j[1 + k]) <= TOL_S


def test_takeoff_is_not_ended_by_a_slow_drifting_stretch_low_down():
    """The issue's 3.1.3 LOITER case in miniature: a climb to ~3 m, a few seconds at a crawl
    while drifting sideways (level enough to pass for a hold, too fast for a hover), then on
    up to 9 m and a hold.  The takeoff runs from the ground to the hold at 9 m."""
    segs = [(5.0, 0.0, 0.0), (3.0, 1.0, 0.0), (2.5, 0.02, 1.2), (6.0, 1.0, 0.0), (20.0, 0.0, 0.0),
            (9.0, -1.0, 0.0), (5.0, 0.0, 0.0)]
    t, z, x, j = profile(segs)
    fl = segment(make_flight(t, z, x, armed=[(101.0, True)])).flights[0]
    assert kinds(fl) == ["takeoff", "hover", "landing"]
    assert abs(fl.phases[0].end_s - j[4]) <= TOL_S
    assert fl.phases[0].alt_max_m == pytest.approx(9.0, abs=0.3)
