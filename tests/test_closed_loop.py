"""The closed loop (tethered airframe + ArduCopter-like cascade) as one ODE, and its Benettin spectrum."""

from __future__ import annotations

import math

import numpy as np
import pytest

from logcheck.errors import ParameterError
from logcheck.model import load_params
from logcheck.model.closed_loop import CLOSED_LOOP_STATES, ClosedLoopSystem, closed_loop_spectrum, ordered_eigenbasis
from logcheck.model.controller import CascadeController, mix_and_saturate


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


def test_matches_the_simulators_discrete_loop():
    """The ODE is the simulator's loop: the discrete 100 Hz cascade (CascadeController + mixer + RK4 step, the
    code simulate() runs, noise off), linearised by finite differences at its converged hover, has the same slow
    poles (measured: slowest ten within 0.003 1/s; the faster ones within 8 %, the 5 ms sample-and-hold)."""
    d, c, res = _discrete_loop_rates(load_params().with_density(0.92))
    assert res < 1e-10  # the discrete loop sits at the same trim
    np.testing.assert_allclose(d[:10], c[:10], atol=0.005)
    np.testing.assert_allclose(d[10:18], c[10:18], rtol=0.08)


def _discrete_loop_rates(params, dt=0.01):
    """ln|eigenvalues| / dt of the simulator's own 100 Hz loop (controller + mixer + RK4), linearised at its trim."""
    s = ClosedLoopSystem(params, "hover")
    z = s.equilibrium()
    ctrl = CascadeController(s.af, s.k, dt=dt)
    uav = s.uav
    ref = {"x": s.ref[0], "y": s.ref[1], "z": s.ref[2], "vx": 0.0, "vy": 0.0, "vz": 0.0, "psi": 0.0}
    def vg(X):
        phi, th, psi = X[3:6]
        cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
        R = np.array([[ct*cp, sf*st*cp-cf*sp, cf*st*cp+sf*sp],[ct*sp, sf*st*sp+cf*cp, cf*st*sp-sf*cp],[-st, sf*ct, cf*ct]])
        return R @ X[6:9]
    def step(zd):
        X = zd[:12].copy()
        (ctrl.i_vx, ctrl.i_vy, ctrl.i_az, ctrl.i_p, ctrl.i_q, ctrl.i_r, ctrl.az_f, ctrl.d_p, ctrl.d_q,
         pvx, pvy, pp, pq, pr, vzp) = zd[12:].tolist()
        ctrl.prev_vx, ctrl.prev_vy, ctrl.prev_rate = pvx, pvy, (pp, pq, pr)
        v = vg(X)
        est = dict(x=X[0], y=X[1], z=X[2], vx=v[0], vy=v[1], vz=v[2], phi=X[3], theta=X[4], psi=X[5],
                   p=X[9], q=X[10], r=X[11], az=(v[2]-vzp)/dt)
        U = np.asarray(mix_and_saturate(ctrl.update(est, ref), s.af)[0])
        k1 = uav.rhs(0, X, U); k2 = uav.rhs(0, X+0.5*dt*k1, U); k3 = uav.rhs(0, X+0.5*dt*k2, U); k4 = uav.rhs(0, X+dt*k3, U)
        Xn = X + dt/6*(k1+2*k2+2*k3+k4)
        return np.r_[Xn, ctrl.i_vx, ctrl.i_vy, ctrl.i_az, ctrl.i_p, ctrl.i_q, ctrl.i_r, ctrl.az_f, ctrl.d_p, ctrl.d_q,
                     v[0], v[1], X[9], X[10], X[11], v[2]]
    zd = np.r_[z[:12], z[12:18], 0, 0, 0, 0, 0, z[9], z[10], z[11], 0]
    for _ in range(3000):
        zd = step(zd)
    n = zd.size; J = np.zeros((n, n))
    for j in range(n):
        h = 1e-7*max(1, abs(zd[j])); a = zd.copy(); b = zd.copy(); a[j] += h; b[j] -= h
        J[:, j] = (step(a) - step(b))/(2*h)
    mu = np.linalg.eigvals(J)
    mu = mu[np.abs(mu) > 1e-8]
    return np.sort(np.log(np.abs(mu))/dt)[::-1], np.sort(np.linalg.eigvals(s.jac(0, z)).real)[::-1], np.abs(step(zd)-zd).max()


@pytest.mark.parametrize("phase", ["hover", "landing"])
def test_jacobian_reuse_changes_nothing_measurable(phase):
    """Reusing the Jacobian within 1e-7 of where it was taken (the default) against a fresh one at every call."""
    p = load_params()
    a = closed_loop_spectrum(p, phase, 0.92, t_end=1.0, jacobian_reuse=0.0)
    b = closed_loop_spectrum(p, phase, 0.92, t_end=1.0)
    assert np.abs(a.spectrum - b.spectrum).max() < 1e-4
    with pytest.raises(ParameterError, match="jacobian_reuse"):
        closed_loop_spectrum(p, phase, 0.92, t_end=1.0, jacobian_reuse=0.5)
