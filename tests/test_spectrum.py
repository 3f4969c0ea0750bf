"""The generic Benettin/QR spectrum against systems with known exponents."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.linalg import expm

from logcheck.lyapunov.spectrum import (
    complex_step_jacobian,
    finite_difference_jacobian,
    lyapunov_spectrum,
    lyapunov_spectrum_map,
)

LORENZ = (10.0, 28.0, 8.0 / 3.0)
# Sprott, Chaos and Time-Series Analysis (OUP 2003): 0.9056, 0, -14.5723; the sum is -(sigma + 1 + beta)
LORENZ_REF = (0.9056, 0.0, -14.5723)


def lorenz(t, x, p):
    s, r, b = p
    return np.array([s * (x[1] - x[0]), x[0] * (r - x[2]) - x[1], x[0] * x[1] - b * x[2]])


def lorenz_jac(t, x, p):
    s, r, b = p
    return np.array([[-s, s, 0.0], [r - x[2], -1.0, -x[0]], [x[1], x[0], -b]])


def lorenz_fj(t, x, p):
    return lorenz(t, x, p), lorenz_jac(t, x, p)


def test_lorenz_spectrum_matches_reference():
    # T = 800 after a transient of 20 (rtol 1e-4): over 6 random initial conditions lambda1 fell in
    # [0.890, 0.909] (-1.7 % .. +0.3 % of 0.9056), |lambda2| < 0.003 and lambda3 within 0.1 %
    # (measured; see the module docstring of logcheck.lyapunov.spectrum). 
    res = lyapunov_spectrum(lorenz, [1.0, 1.0, 1.0], 800.0, jac=lorenz_jac, fun_and_jac=lorenz_fj, params=LORENZ,
                            dt_reorth=1.0, t_transient=20.0, rtol=1e-4, atol=1e-6)
    l1, l2, l3 = res.exponents
    assert res.stopped is None
    assert l1 == pytest.approx(LORENZ_REF[0], rel=0.02)
    assert abs(l2) < 0.01
    assert l3 == pytest.approx(LORENZ_REF[2], rel=0.02)
    assert res.sum == pytest.approx(-41.0 / 3.0, rel=0.005)
    # Liouville: the sum equals the time average of the trace (-41/3 exactly for Lorenz) over the same run
    assert res.trace_mean == pytest.approx(-41.0 / 3.0, rel=1e-9)
    assert res.sum == pytest.approx(res.trace_mean, rel=1e-3)
    # history: running estimates, ending at the final values
    assert res.history.shape == (800, 3)
    np.testing.assert_allclose(res.history[-1], res.exponents_unsorted)
    np.testing.assert_allclose(res.history_t[[0, -1]], [1.0, 800.0])
    json.dumps(res.to_dict())


def test_linear_system_equals_qr_of_the_propagator():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4)) - 0.5 * np.eye(4)
    T = 6.0
    f = lambda t, x, p: p @ x  # noqa: E731
    jac = lambda t, x, p: p  # noqa: E731
    _, R = np.linalg.qr(expm(A * T))
    expected = np.log(np.abs(np.diag(R))) / T
    for dt in (0.25, 1.0, 3.0):  # the result does not depend on the re-orthonormalisation interval
        res = lyapunov_spectrum(f, np.ones(4), T, jac=jac, params=A, dt_reorth=dt, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(res.exponents_unsorted, expected, atol=1e-8)
        assert res.trace_mean == pytest.approx(np.trace(A), rel=1e-10)
    # asymptotically, the exponents are the real parts of the eigenvalues
    res = lyapunov_spectrum(f, np.ones(4), 400.0, jac=jac, params=A, dt_reorth=1.0, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.exponents, np.sort(np.linalg.eigvals(A).real)[::-1], atol=0.02)


def test_automatic_jacobians_agree_with_the_analytic_one():
    x = np.array([1.5, -2.0, 20.0])
    Ja = lorenz_jac(0, x, LORENZ)
    np.testing.assert_allclose(finite_difference_jacobian(lorenz, 0, x, LORENZ), Ja, atol=1e-7)
    np.testing.assert_allclose(complex_step_jacobian(lorenz, 0, x, LORENZ), Ja, atol=1e-13)
    kw = dict(params=LORENZ, dt_reorth=0.5, t_transient=1.0, rtol=1e-9, atol=1e-11)
    ra = lyapunov_spectrum(lorenz, [1, 1, 1], 10.0, jac=lorenz_jac, **kw)
    rf = lyapunov_spectrum(lorenz, [1, 1, 1], 10.0, jac=None, **kw)
    rc = lyapunov_spectrum(lorenz, [1, 1, 1], 10.0, jac="complex", **kw)
    np.testing.assert_allclose(rf.exponents, ra.exponents, atol=1e-5)
    np.testing.assert_allclose(rc.exponents, ra.exponents, atol=1e-7)
    assert rf.settings["jacobian"] == "finite-difference" and ra.settings["jacobian"] == "analytic"


def test_partial_spectrum_and_custom_initial_vectors():
    # short horizon: chaos amplifies the integrators' different step sequences by ~e^(0.9 T)
    kw = dict(jac=lorenz_jac, params=LORENZ, dt_reorth=0.5, t_transient=2.0, rtol=1e-10, atol=1e-12)
    full = lyapunov_spectrum(lorenz, [1, 1, 1], 6.0, **kw)
    one = lyapunov_spectrum(lorenz, [1, 1, 1], 6.0, n_exponents=1, **kw)
    assert one.exponents.shape == (1,)
    # the first Gram-Schmidt column does not depend on the others
    assert one.exponents[0] == pytest.approx(full.exponents_unsorted[0], rel=1e-6)
    two = lyapunov_spectrum(lorenz, [1, 1, 1], 6.0, n_exponents=2, Y0=np.eye(3)[:, [1, 0]], **kw)
    assert two.exponents.shape == (2,)
    # the span of the first two columns is the same, so their sum is too
    assert two.sum == pytest.approx(full.exponents_unsorted[:2].sum(), rel=1e-6)


def test_check_callback_stops_the_run():
    # x' = x grows; stop once it exceeds 10
    f = lambda t, x, p: x  # noqa: E731
    res = lyapunov_spectrum(f, [1.0], 100.0, jac=lambda t, x, p: np.eye(1), dt_reorth=0.5,
                            check=lambda t, x: "too big" if x[0] > 10 else None)
    assert res.stopped == "too big"
    assert res.t_final == pytest.approx(2.5)  # e^2.5 = 12.2 > 10 first at the end of the 5th interval
    assert res.exponents[0] == pytest.approx(1.0, rel=1e-6)


def test_bad_arguments():
    with pytest.raises(ValueError):
        lyapunov_spectrum(lorenz, [1, 1, 1], 0.0, params=LORENZ)
    with pytest.raises(ValueError):
        lyapunov_spectrum(lorenz, [1, 1, 1], 1.0, params=LORENZ, n_exponents=4)
    with pytest.raises(ValueError):
        lyapunov_spectrum(lorenz, [1, 1, 1], 1.0, params=LORENZ, jac="symbolic")


def henon(x, p):
    a, b = p
    return np.array([1.0 - a * x[0] ** 2 + x[1], b * x[0]])


def henon_jac(x, p):
    a, b = p
    return np.array([[-2.0 * a * x[0], 1.0], [b, 0.0]])


def test_henon_map_spectrum():
    # Sprott 2003: 0.41922, -1.62319 per iteration; the sum is ln b = ln 0.3
    res = lyapunov_spectrum_map(henon, henon_jac, [0.1, 0.1], 10000, params=(1.4, 0.3), n_transient=1000)
    assert res.exponents[0] == pytest.approx(0.41922, rel=0.01)
    assert res.exponents[1] == pytest.approx(-1.62319, rel=0.01)
    assert res.sum == pytest.approx(math.log(0.3), rel=1e-9)
    assert res.trace_mean == pytest.approx(math.log(0.3), rel=1e-12)
