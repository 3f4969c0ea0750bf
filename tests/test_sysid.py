"""Closed-loop poles by AR / VAR identification."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from logcheck.errors import LogcheckError
from logcheck.sysid import fit_ar, fit_var


def pd_mass(seed, T=60.0, hz=10.0, kp=2.0, kd=1.0, sub=20, meas_noise=0.01):
    """Unit mass under PD position control driven by white force noise; position sampled at ``hz``."""
    rng = np.random.default_rng(seed)
    h = 1.0 / hz / sub
    Phi = expm(np.array([[0.0, 1.0], [-kp, -kd]]) * h)
    x = np.zeros(2)
    out = np.empty(int(T * hz))
    for i in range(out.size):
        for _ in range(sub):
            x = Phi @ x + np.array([0.0, np.sqrt(h) * rng.standard_normal()])
        out[i] = x[0] + meas_noise * rng.standard_normal()
    return out


@pytest.mark.parametrize("seed", range(5))
def test_pd_position_hold_slowest_decay_rate(seed):
    """Poles of x'' + x' + 2x = 0: -0.5 +- 1.32i; 60 s at 10 Hz, CI below zero in every seed."""
    m = fit_ar(pd_mass(seed), 0.1, n_boot=200, seed=seed)
    assert m.slowest_decay_rate_1_s == pytest.approx(-0.5, abs=0.15)
    lo, hi = m.ci["slowest_decay_rate_1_s"]
    assert lo < m.slowest_decay_rate_1_s < hi < 0
    assert 1 <= m.order <= 6
    # the slowest pole is the oscillatory pair: damping ~ 0.5 / sqrt(2) = 0.35, natural frequency ~ sqrt(2)
    assert m.slowest_damping == pytest.approx(0.354, abs=0.15)
    assert m.slowest_natural_frequency_rad_s == pytest.approx(np.sqrt(2.0), abs=0.3)


def test_var_poles_agree_with_statespace_spectrum():
    """For a linear stable system the Lyapunov exponents are the poles' real parts: the two methods agree."""
    from logcheck.lyapunov.statespace import statespace_spectrum

    from conftest import noisy_linear

    X, A = noisy_linear()
    v = fit_var(X, 0.1, n_boot=20)
    re = np.array([q["decay_rate_1_s"] for q in v.poles])[:4]
    truth = np.sort(np.linalg.eigvals(A).real)[::-1]
    np.testing.assert_allclose(re, truth, atol=0.1)  # sampling error of 6000 samples (measured 0.08 on the fastest)
    s = statespace_spectrum(X, 0.1, n_boot=0)
    np.testing.assert_allclose(s.exponents, re, atol=0.15)
    assert v.order == 1  # the data are a VAR(1): BIC finds it


def test_segments_and_errors():
    x = pd_mass(0)
    m = fit_ar([x[:300], x[300:]], 0.1, n_boot=0)
    assert m.n_segments == 2 and m.n == 600
    with pytest.raises(LogcheckError, match="constant"):
        fit_ar(np.ones(100), 0.1)
    with pytest.raises(LogcheckError, match="non-finite"):
        fit_ar(np.r_[x[:10], np.nan, x[10:]], 0.1)
    with pytest.raises(LogcheckError, match="max_order"):
        fit_ar(x, 0.1, max_order=500)
    with pytest.raises(LogcheckError, match="one channel"):
        fit_ar(np.column_stack([x, x]), 0.1)


def test_compare_poles_detects_a_weaker_damping():
    """Five flights per 'cable': kd = 1 (poles -0.5 +- 1.32i) against kd = 0.5 (-0.25 +- 1.39i)."""
    from logcheck.sysid import compare_poles

    base = [fit_ar(pd_mass(s, kd=1.0), 0.1, n_boot=0) for s in range(5)]
    weak = [fit_ar(pd_mass(10 + s, kd=0.5), 0.1, n_boot=0) for s in range(5)]
    c = compare_poles(weak, base)
    d = c["slowest_decay_rate_1_s"]
    assert d["difference"] == pytest.approx(0.25, abs=0.12)
    assert d["significant"] and d["p"] < 0.05
    assert c["slowest_damping"]["difference"] < 0
    same = compare_poles(base[:3], base[2:])
    assert same["slowest_decay_rate_1_s"]["significant"] is False
    assert compare_poles(base[:1], weak)["slowest_damping"]["p"] is None
