"""Delay embedding and the automatic lag / dimension / Theiler window on systems with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from logcheck.lyapunov import embedding as E
from logcheck.lyapunov import systems as S


@pytest.fixture(scope="module")
def lorenz_x():
    # the same cached trajectory as tests/test_lyapunov_estimate.py (generated once per session)
    return S.cached("lorenz", 60000, rtol=1e-7, atol=1e-7)[:20000, 0]


def test_delay_embed_layout():
    x = np.arange(10.0)
    Y = E.delay_embed(x, 3, 2)
    assert Y.shape == (6, 3)
    np.testing.assert_array_equal(Y[0], [0, 2, 4])
    np.testing.assert_array_equal(Y[-1], [5, 7, 9])
    with pytest.raises(ValueError):
        E.delay_embed(x, 6, 2)
    with pytest.raises(ValueError):
        E.delay_embed(x, 0, 1)


def test_acf_is_demeaned():
    x = np.sin(np.arange(2000) * 0.1)
    a = E.acf(x, 50)
    b = E.acf(x + 1000.0, 50)
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert a[0] == 1.0
    # a constant series has no autocorrelation structure
    assert np.isnan(E.acf(np.ones(100), 5)[1])


@pytest.mark.parametrize("offset", [0.0, 500.0])
def test_auto_lag_is_one_for_maps(offset):
    # nolds' non-centred ACF gives lag ~800 for the logistic map; de-meaning must prevent it
    for x in (S.logistic(20000), S.henon(20000)):
        lag, how = E.auto_lag(x + offset)
        assert lag == 1 and how == "acf-map"


def test_auto_lag_lorenz_first_ami_minimum(lorenz_x):
    lag, how = E.auto_lag(lorenz_x)
    assert how == "ami-first-minimum"
    # Fraser & Swinney-type first minimum for Lorenz x sampled at 0.01: 15-20 samples
    assert 14 <= lag <= 21
    # invariant under offset and scale (rank-binned AMI on the de-meaned series)
    assert E.auto_lag(3.0 * lorenz_x + 100.0)[0] == lag


def test_auto_lag_noisy_sine_quarter_period():
    # the AMI of a (slightly noisy) sine has its first minimum near a quarter period (20 samples)
    rng = np.random.default_rng(0)
    x = np.sin(2 * np.pi * np.arange(5000) / 80.0) + 0.05 * rng.standard_normal(5000)
    lag, how = E.auto_lag(x)
    assert 16 <= lag <= 26, (lag, how)


def test_mean_period_of_a_sine_and_theiler_floor():
    x = np.sin(2 * np.pi * np.arange(8000) / 50.0)
    assert E.mean_period(x) == pytest.approx(50.0, rel=0.02)
    assert E.theiler_window(x) == 50
    rng = np.random.default_rng(0)
    assert E.theiler_window(rng.standard_normal(1000)) >= 2  # never 0 or 1
    assert math.isinf(E.mean_period(np.ones(100)))


def test_auto_dimension_maps_and_lorenz(lorenz_x):
    m, info = E.auto_dimension(S.henon(5000), 1, theiler=4)
    assert m == 2 and info["saturated"]
    m, info = E.auto_dimension(S.logistic(5000), 1, theiler=4)
    assert m == 2  # E1(1) already saturates; floored at 2
    lag, _ = E.auto_lag(lorenz_x)
    m, info = E.auto_dimension(lorenz_x, lag, theiler=E.theiler_window(lorenz_x))
    assert m in (3, 4) and info["saturated"]


def test_auto_dimension_white_noise_does_not_saturate():
    rng = np.random.default_rng(5)
    m, info = E.auto_dimension(rng.standard_normal(3000), 1, theiler=2, max_dim=6)
    assert m == 6 and not info["saturated"]


def test_alternating_map_gets_lag_1():
    # the piecewise-linear Lozi map alternates (r(1) = -0.50): a map, not a smooth flow
    from logcheck.lyapunov.catalogue import lozi

    x = lozi(5000)
    assert E.acf(x, 1)[1] < -0.3
    assert E.auto_lag(x) == (1, "acf-map")
    assert E.auto_dimension(x, 1, max_dim=6)[0] == 2


def test_estimate_lle_chooses_the_dimension_from_its_recorded_cao_reference_count():
    # the per-series estimator uses more Cao references than the pooled one (E1 is thresholded;
    # see CAO_REFERENCE_POINTS in estimate.py); the count is recorded and reproduces the choice
    from logcheck.lyapunov import estimate_lle
    from logcheck.lyapunov.catalogue import DOZEN, add_noise, sample
    from logcheck.lyapunov.embedding import auto_dimension

    st, dt = sample(DOZEN["Lorenz"], 5000)
    x = add_noise(st[:, 0], 0.05, seed=1)
    e = estimate_lle(x, dt, n_surrogates=0, n_boot=0, sensitivity=False, workers=1)
    n_ref = e.parameters["cao_reference_points"]
    assert n_ref == 2000
    from logcheck.lyapunov.estimate import _smooth

    probe = _smooth(x - x.mean(), e.parameters["noise_smoothing_sigma_samples"])
    m, info = auto_dimension(probe, e.lag, max_dim=6, theiler=e.theiler_window, workers=1, n_ref=n_ref)
    assert m == e.embedding_dimension and info["E1"] == e.parameters["cao_E1"]
    m1000, info1000 = auto_dimension(probe, e.lag, max_dim=6, theiler=e.theiler_window, workers=1, n_ref=1000)
    assert info1000["E1"] != e.parameters["cao_E1"]  # the count matters
