"""The anchored catenary (logcheck.model.cable) against closed forms and numerical quadrature."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from logcheck.model.cable import cable_force_and_gradient, catenary, solve_span_parameter


@pytest.mark.parametrize("ratio", [1e-9, 1e-4, 0.01, 0.3, 1.0, 2.5, 10.0, 300.0, 1e5, 1e9])
def test_span_parameter_solves_the_catenary_equation(ratio):
    d = 2.0
    h = ratio * d
    s = solve_span_parameter(d, h)
    a = d / s
    # h = a (cosh(d/a) - 1), written as 2 a sinh^2(s/2) to avoid cancellation at small s
    assert 2.0 * a * math.sinh(0.5 * s) ** 2 == pytest.approx(h, rel=1e-12)
    # a warm start from a nearby value converges to the same root
    assert solve_span_parameter(d, h, s_guess=1.3 * s) == pytest.approx(s, rel=1e-13)


def test_round_trip_from_a_known_catenary():
    # choose the catenary first, derive h, solve back for a
    eps = 0.25
    for a, d in [(0.5, 3.0), (4.0, 3.0), (40.0, 3.0), (1.0, 0.05)]:
        h = a * (math.cosh(d / a) - 1.0)
        st = catenary(d, 0.0, h, eps)
        assert st.status == "taut"
        assert st.a_m == pytest.approx(a, rel=1e-10)
        assert st.horizontal_n == pytest.approx(eps * a, rel=1e-10)
        assert st.arc_length_m == pytest.approx(a * math.sinh(d / a), rel=1e-10)
        assert math.tan(st.beta_rad) == pytest.approx(math.sinh(d / a), rel=1e-9)


@pytest.mark.parametrize("dx,dy,h", [(3.0, 0.0, 10.0), (2.0, -1.5, 0.7), (0.1, 0.2, 25.0), (30.0, 4.0, 2.0)])
def test_tension_balance_and_numeric_arc_length(dx, dy, h):
    eps = 0.064
    st = catenary(dx, dy, h, eps)
    a, d = st.a_m, st.d_m
    # the paper's Eq. (19): T = H + eps z at the aircraft; and T^2 = H^2 + V^2
    assert st.tension_n == pytest.approx(st.horizontal_n + eps * h, rel=1e-12)
    assert st.tension_n ** 2 == pytest.approx(st.horizontal_n ** 2 + st.vertical_n ** 2, rel=1e-10)
    # vertical force = weight of the hanging arc, arc length by quadrature of sqrt(1 + z'^2)
    S_num, _ = quad(lambda x: math.sqrt(1.0 + math.sinh(x / a) ** 2), 0.0, d, epsabs=0, epsrel=1e-12, limit=200)
    assert st.arc_length_m == pytest.approx(S_num, rel=1e-9)
    assert st.vertical_n == pytest.approx(eps * S_num, rel=1e-9)
    # the curve passes through the aircraft
    assert a * (math.cosh(d / a) - 1.0) == pytest.approx(h, rel=1e-10)
    # azimuth: the paper's T cos(beta) (sin beta1, cos beta1) points from the anchor to the aircraft
    F, _, _ = cable_force_and_gradient((dx, dy, h), eps)
    Tcb = st.tension_n * math.cos(st.beta_rad)
    assert F[0] == pytest.approx(-Tcb * math.sin(st.beta1_rad), rel=1e-9, abs=1e-15)
    assert F[1] == pytest.approx(-Tcb * math.cos(st.beta1_rad), rel=1e-9, abs=1e-15)
    assert F[2] == pytest.approx(-st.tension_n * math.sin(st.beta_rad), rel=1e-9)


def test_vertical_and_slack_limits():
    eps = 0.5
    st = catenary(0.0, 0.0, 12.0, eps)
    assert st.status == "vertical"
    assert st.vertical_n == pytest.approx(6.0) and st.horizontal_n == 0.0 and st.tension_n == pytest.approx(6.0)
    # approaching the vertical, the taut solution tends to the vertical limit
    near = catenary(1e-7, 0.0, 12.0, eps)
    assert near.status == "taut"
    assert near.vertical_n == pytest.approx(6.0, rel=1e-6)
    assert near.horizontal_n < 1e-7
    F, G, status = cable_force_and_gradient((0.0, 0.0, 12.0), eps)
    assert status == "vertical"
    np.testing.assert_allclose(F, [0, 0, -6.0])
    np.testing.assert_allclose(G, np.diag([0, 0, -eps]))
    for h in (0.0, -1.0):
        F, G, status = cable_force_and_gradient((3.0, 1.0, h), eps)
        assert status == "slack" and not F.any() and not G.any()
    F, _, status = cable_force_and_gradient((3.0, 1.0, 5.0), 0.0)
    assert status == "weightless" and not F.any()


def test_force_points_to_the_anchor_and_down():
    F, _, _ = cable_force_and_gradient((4.0, -3.0, 8.0), 0.1)
    assert F[2] < 0
    horiz = F[:2] / np.linalg.norm(F[:2])
    np.testing.assert_allclose(horiz, [-0.8, 0.6], atol=1e-12)


@pytest.mark.parametrize("rel", [(3.0, 1.0, 10.0), (0.02, -0.01, 10.0), (25.0, -5.0, 1.0), (1.0, 1.0, 1.0)])
def test_gradient_matches_finite_differences(rel):
    eps = 0.3
    _, G, _ = cable_force_and_gradient(rel, eps)
    Gn = np.zeros((3, 3))
    for j in range(3):
        h = 1e-6 * max(1.0, abs(rel[j])) if j == 2 else 1e-4 * math.hypot(rel[0], rel[1])
        e = np.zeros(3)
        e[j] = h
        Gn[:, j] = (cable_force_and_gradient(np.add(rel, e), eps, False)[0]
                    - cable_force_and_gradient(np.subtract(rel, e), eps, False)[0]) / (2 * h)
    np.testing.assert_allclose(G, Gn, rtol=1e-5, atol=1e-7 * eps)


@settings(max_examples=200, deadline=None)
@given(d=st.floats(1e-3, 1e3), h=st.floats(1e-3, 1e3), eps=st.floats(1e-4, 20.0))
def test_catenary_invariants_hold_everywhere(d, h, eps):
    s = solve_span_parameter(d, h)
    a = d / s
    assert 2.0 * a * math.sinh(0.5 * s) ** 2 == pytest.approx(h, rel=1e-10)
    state = catenary(d, 0.0, h, eps)
    assert state.horizontal_n >= 0 and state.vertical_n > 0
    assert state.tension_n == pytest.approx(state.horizontal_n + eps * h, rel=1e-10)
    assert state.arc_length_m >= math.hypot(d, h) * (1 - 1e-12)  # a hanging cable is never shorter than the chord
    assert state.arc_length_m <= d + h + 1e-9 * (d + h)       # nor longer than the L-shaped path
