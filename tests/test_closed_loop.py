"""The closed loop (tethered airframe + ArduCopter-like cascade) as one ODE, and its Benettin spectrum."""

from __future__ import annotations

import numpy as np
import pytest

from logcheck.errors import ParameterError
from logcheck.model import load_params
from logcheck.model.closed_loop import CLOSED_LOOP_STATES, ClosedLoopSystem, closed_loop_spectrum, ordered_eigenbasis


@pytest.fixture(scope="module")
def hover():
    s = ClosedLoopSystem(load_params().with_density(1.38), "hover")
    return s, s.equilibrium()


def _fd(s, z):
    n = z.size
    J = np.zeros((n, n))
    for j in range(n):
        h = 1e-6 * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        J[:, j] = (s.rhs(0.0, zp) - s.rhs(0.0, zm)) / (2 * h)
    return J


def test_jacobian_matches_finite_differences(hover):
    s, z = hover
    rng = np.random.default_rng(3)
    for zz in (z, z + 0.02 * rng.standard_normal(z.size)):
        J = s.jac(0.0, zz)
        Jf = _fd(s, zz)
        assert np.abs(J - Jf).max() <= 1e-5 * np.abs(Jf).max()


def test_hover_trim_carries_weight_and_cable(hover):
    s, z = hover
    assert np.abs(s.rhs(0.0, z)).max() < 1e-8
    np.testing.assert_allclose(z[:3], s.ref, atol=1e-6)
    thrust = s.inputs(z)[0]
    # thrust = weight minus the cable's (downward) vertical force, learned by the vertical integrator
    Fz = s.uav.cable_force(z[:12]).applied_ground_n[2]
    assert thrust * np.cos(z[3]) * np.cos(z[4]) == pytest.approx(s.af.mass_kg * s.af.g - Fz, rel=1e-6)
    assert Fz < 0


def test_hover_spectrum_equals_eigen_real_parts():
    """At a fixed point the exponents are the real parts of the Jacobian's eigenvalues (Benettin must find them)."""
    r = closed_loop_spectrum(load_params(), "hover", 0.92, t_end=4.0)
    assert r.status == "ok" and r.states == CLOSED_LOOP_STATES and r.spectrum.shape == (23,)
    assert np.all(np.diff(r.spectrum) <= 0)
    # the five slowest (real, well separated) to 2e-3 1/s already after 4 s (aligned start)
    np.testing.assert_allclose(r.spectrum[:5], r.eigen_real_parts[:5], atol=2e-3)
    # every exponent to 0.3 1/s or 2 % (measured at 4 s: 0.21): complex pairs split by an oscillation decaying as 1/T
    assert np.all(np.abs(r.spectrum - r.eigen_real_parts) <= np.maximum(0.3, 0.02 * np.abs(r.eigen_real_parts)))
    # Liouville: the sum is the time-averaged trace
    assert r.sum == pytest.approx(r.trace_mean, rel=1e-4)
    assert r.sum == pytest.approx(float(np.sum(r.eigen_real_parts)), rel=1e-3)
    assert r.spectrum[0] < 0 and len(r.history_t) == r.history.shape[0] > 10


def test_identity_start_converges_to_the_same_limit():
    """Starting the tangent vectors from the identity changes only the transient (bias ~ 1/T)."""
    p = load_params()
    a = closed_loop_spectrum(p, "hover", 0.92, t_end=6.0, start_aligned=False)
    err = np.abs(a.spectrum - a.eigen_real_parts)
    # at 6 s the identity start is still off by O(1/T) for the slow exponents, but bounded, with the right sum
    assert err[:3].max() < 1.0
    assert a.sum == pytest.approx(float(np.sum(a.eigen_real_parts)), rel=1e-3)


def test_takeoff_has_a_neutral_direction_and_is_otherwise_stable():
    r = closed_loop_spectrum(load_params(), "takeoff", 0.92, t_end=3.0)
    assert r.status == "ok" and r.eigen_real_parts is None
    # climbing under climb-rate control, a shift along the path neither grows nor decays
    assert abs(r.spectrum[0]) < 0.05
    assert r.spectrum[1] < -0.05


def test_ordered_eigenbasis_spans_the_slow_subspace():
    A = np.diag([-1.0, -0.1, -3.0])
    Q = ordered_eigenbasis(A)
    np.testing.assert_allclose(Q.T @ Q, np.eye(3), atol=1e-12)
    assert abs(Q[1, 0]) == pytest.approx(1.0)


def test_bad_phase_and_infeasible_cable():
    with pytest.raises(ParameterError, match="phase"):
        ClosedLoopSystem(load_params(), "cruise")
    with pytest.raises(ParameterError, match="cable"):
        closed_loop_spectrum(load_params(), "hover", 25.0, t_end=1.0)
