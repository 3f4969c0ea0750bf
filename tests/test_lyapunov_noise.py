"""Noise level from the data, noise reduction, and the estimator's noise treatment."""

from __future__ import annotations


import numpy as np
import pytest

from logcheck.lyapunov import catalogue as C
from logcheck.lyapunov import estimate_lle
from logcheck.lyapunov.noise import noise_level, reduce_noise
from logcheck.lyapunov.systems import ar1


@pytest.fixture(scope="module")
def lorenz5k():
    st, dt = C.sample(C.DOZEN["Lorenz"], 5000)
    return st[:, 0], dt


@pytest.mark.parametrize("level", [0.03, 0.05, 0.10])
def test_noise_level_recovers_added_white_noise(lorenz5k, level):
    x, _ = lorenz5k
    y = C.add_noise(x, level, seed=5)
    assert noise_level(y) / y.std() == pytest.approx(level, rel=0.12)


def test_noise_level_of_a_clean_flow_is_small(lorenz5k):
    x, _ = lorenz5k
    assert noise_level(x) / x.std() < 0.02


def test_noise_level_rejects_short_input():
    with pytest.raises(ValueError):
        noise_level(np.zeros(5))


def test_reduce_noise_moves_the_series_towards_the_clean_one(lorenz5k):
    x, _ = lorenz5k
    y = C.add_noise(x, 0.05, seed=2)
    sigma = noise_level(y)
    z, info = reduce_noise(y, sigma)
    assert z.shape == y.shape
    inner = slice(20, -20)
    before = np.sqrt(np.mean((y[inner] - x[inner]) ** 2))
    after = np.sqrt(np.mean((z[inner] - x[inner]) ** 2))
    assert after < 0.7 * before  # measured 0.59
    assert info["sigma"][0] == pytest.approx(sigma)
    assert np.array_equal(y, C.add_noise(x, 0.05, seed=2))  # input untouched


def test_noise_treatment_reduces_the_noise_bias():
    kw = dict(n_surrogates=0, n_boot=0, sensitivity=False, workers=1)
    raw_err, treated_err = [], []
    for name, seed in (("Lorenz", 1), ("Chen", 2), ("Halvorsen", 3), ("Rucklidge", 4), ("SprottS", 5)):
        truth = C.DOZEN_TRUTH[name][0]
        st, dt = C.sample(C.DOZEN[name], 5000)
        y = C.add_noise(st[:, 0], 0.05, seed=seed)
        raw = estimate_lle(y, dt, noise="none", **kw)
        treated = estimate_lle(y, dt, **kw)
        assert treated.ok, treated.reason
        assert treated.parameters["noise_level_rel"] == pytest.approx(0.05, rel=0.15)
        assert treated.parameters["noise_smoothing_sigma_samples"] > 0
        assert treated.parameters["noise_residual_sd"] < 0.05 * y.std()
        assert any("observational noise" in w for w in treated.warnings)
        raw_err.append(abs(raw.lambda_max / truth - 1) if raw.ok else 1.0)
        treated_err.append(abs(treated.lambda_max / truth - 1))
    assert max(treated_err) < 0.35, treated_err
    assert np.mean(treated_err) < 0.6 * np.mean(raw_err), (treated_err, raw_err)


def test_noise_treatment_is_skipped_for_maps_and_clean_flows(lorenz5k):
    from logcheck.lyapunov.systems import henon

    e = estimate_lle(henon(3000), 1.0, n_surrogates=0, n_boot=0, sensitivity=False)
    assert e.parameters["noise_method"].startswith("none") and "noise_smoothing_sigma_samples" not in e.parameters
    x, dt = lorenz5k
    e = estimate_lle(x, dt, n_surrogates=0, n_boot=0, sensitivity=False)
    assert e.parameters["noise_level_rel"] < 0.02 and "noise_smoothing_sigma_samples" not in e.parameters


def test_noise_argument_is_checked(lorenz5k):
    x, dt = lorenz5k
    with pytest.raises(ValueError):
        estimate_lle(x, dt, noise=-1.0, n_surrogates=0, n_boot=0, sensitivity=False)
    e = estimate_lle(x, dt, noise=0.05, n_surrogates=0, n_boot=0, sensitivity=False)
    assert e.parameters["noise_method"] == "given" and e.parameters["noise_smoothing_sigma_samples"] > 0


@pytest.mark.parametrize("kind,seed", [("white", 11), ("ar0.9", 12), ("ar0.95", 13), ("ar0.99", 14)])
def test_noise_alone_still_fails_the_surrogate_test(kind, seed):
    n = 4000
    x = np.random.default_rng(seed).standard_normal(n) if kind == "white" else ar1(n, float(kind[2:]), seed)
    e = estimate_lle(x, 0.1, n_boot=0, sensitivity=False, seed=seed)
    assert (not e.ok) or (e.surrogate_p > 0.05 and not e.surrogate_significant), (e.lambda_max, e.surrogate_lambdas)


def test_noisy_flow_still_passes_the_surrogate_test():
    st, dt = C.sample(C.DOZEN["Lorenz"], 5000)
    y = C.add_noise(st[:, 0], 0.05, seed=9)
    e = estimate_lle(y, dt, n_boot=0, sensitivity=False, seed=0)
    assert e.ok and e.surrogate_significant


def test_the_noise_smoothing_matches_scipys_gaussian_filter_with_edges_held():
    from scipy.ndimage import gaussian_filter1d

    from logcheck.lyapunov.estimate import gaussian_smooth

    rng = np.random.default_rng(7)
    for n in (1, 5, 40, 3001):
        x = rng.standard_normal(n).cumsum()
        for sigma in (0.4, 1.0, 4.7, 12.0, 60.0):  # 60: a kernel far longer than the short series
            got = gaussian_smooth(x, sigma)
            want = gaussian_filter1d(x, sigma, mode="nearest")
            assert got.shape == x.shape
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * max(1.0, np.abs(x).max()))
    assert np.array_equal(gaussian_smooth(np.arange(4.0), 0.0), np.arange(4.0))
