"""State-space Lyapunov spectrum (local linear maps + QR) on systems with known spectra.

Tolerances are about three times the errors measured with these seeds and lengths
(Henon 0.004 / 0.011, Lorenz 0.04 / 0.04 / 0.06, noisy linear system 0.02 / 0.02 / 0.05 / 0.11).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import henon_xy, noisy_linear

from logcheck.errors import LogcheckError
from logcheck.lyapunov.statespace import statespace_spectrum
from logcheck.lyapunov.systems import cached


@pytest.fixture(scope="module")
def henon_result():
    return statespace_spectrum(henon_xy(5000), 1.0, names=["x", "y"], n_boot=200)


def test_henon(henon_result):
    r = henon_result
    assert r.exponents[0] == pytest.approx(0.4192, abs=0.02)
    assert r.exponents[1] == pytest.approx(-1.6232, abs=0.04)
    # sum = mean ln|det J| = ln b
    assert r.sum == pytest.approx(math.log(0.3), abs=0.03)
    assert r.ci_low[0] < 0.4192 < r.ci_high[0] + 0.01
    assert r.step == 1 and r.neighbours <= 9  # a chaotic map wants small neighbourhoods
    assert r.ci_method == "blocks" and r.n == 5000 and r.n_reference_points == 4999


def test_lorenz_from_xyz():
    r = statespace_spectrum(np.asarray(cached("lorenz", 20000, dt=0.01)), 0.01, n_boot=100)
    assert r.exponents[0] == pytest.approx(0.9056, abs=0.15)
    assert r.exponents[1] == pytest.approx(0.0, abs=0.12)
    assert r.exponents[2] == pytest.approx(-14.572, abs=1.5)
    assert r.sum == pytest.approx(-41.0 / 3.0, abs=1.5)  # trace of the Jacobian, constant for Lorenz


def test_noisy_linear_system_recovers_real_parts_and_trace():
    X, A = noisy_linear()
    truth = np.sort(np.linalg.eigvals(A).real)[::-1]
    r = statespace_spectrum(X, 0.1, n_boot=100)
    assert np.all(np.abs(r.exponents[:3] - truth[:3]) <= 0.06)
    assert abs(r.exponents[3] - truth[3]) <= 0.3
    assert r.sum == pytest.approx(np.trace(A), abs=0.25)
    assert np.all(r.ci_high < 0)  # stable, and the method says so with its CI
    assert r.neighbours >= 100  # linear data: the selection widens the neighbourhoods


def test_segments_pool_and_resample_by_segment():
    H = henon_xy(6000)
    segs = np.array_split(H, 12)
    r = statespace_spectrum(segs, 1.0, n_boot=200)
    assert r.n_segments == 12 and r.ci_method == "segments"
    assert r.exponents[0] == pytest.approx(0.4192, abs=0.03)
    assert r.ci_low[0] <= r.exponents[0] <= r.ci_high[0]
    # a NaN row splits a segment instead of being interpolated
    H2 = H.copy()
    H2[3000] = np.nan
    assert statespace_spectrum(H2, 1.0, n_boot=0).n_segments == 2


def test_deterministic_given_seed(henon_result):
    r2 = statespace_spectrum(henon_xy(5000), 1.0, names=["x", "y"], n_boot=200)
    np.testing.assert_array_equal(henon_result.exponents, r2.exponents)
    np.testing.assert_array_equal(henon_result.ci_low, r2.ci_low)


def test_bad_inputs():
    H = henon_xy(500)
    with pytest.raises(LogcheckError, match="constant"):
        statespace_spectrum(np.column_stack([H[:, 0], np.ones(500)]), 1.0)
    with pytest.raises(LogcheckError, match="at least"):
        statespace_spectrum(H[:30], 1.0)
    with pytest.raises(LogcheckError, match="dt"):
        statespace_spectrum(H, 0.0)
    with pytest.raises(LogcheckError, match="columns"):
        statespace_spectrum([H, H[:, :1]], 1.0)
    with pytest.raises(LogcheckError, match="at most"):
        statespace_spectrum(np.zeros((10, 30)), 1.0)
    with pytest.raises(LogcheckError, match="n_boot"):
        statespace_spectrum(H, 1.0, n_boot=10 ** 6)
    # a neighbour count the data cannot give is refused, not silently replaced by the smallest one
    with pytest.raises(LogcheckError, match="neighbours 400 too many"):
        statespace_spectrum(H, 1.0, neighbours=400, theiler=0)
    assert statespace_spectrum(H, 1.0, neighbours=150, theiler=0, n_boot=0).neighbours == 150


def test_noisy_lorenz_gets_a_longer_step():
    """1 % measurement noise at dt = 0.01: the step is lengthened until the noise no longer dominates the maps.

    Measured: step 16 (0.16 time units), exponents 0.76, 0.11, -14.9; at step 1 the contracting exponent
    would be -218 (the noise floor ln(noise / radius) / (m dt)).
    """
    L = np.asarray(cached("lorenz", 10000, dt=0.01))
    rng = np.random.default_rng(0)
    Xn = L + 0.01 * L.std(axis=0) * rng.standard_normal(L.shape)
    r = statespace_spectrum(Xn, 0.01, n_boot=0)
    assert r.step >= 8
    assert r.exponents[0] == pytest.approx(0.9056, abs=0.25)
    assert r.exponents[1] == pytest.approx(0.0, abs=0.2)
    assert r.exponents[2] == pytest.approx(-14.572, abs=4.0)
