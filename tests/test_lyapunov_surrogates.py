"""Surrogate generators: what they must preserve, what they must destroy, and seeding."""

from __future__ import annotations

import numpy as np
import pytest

from logcheck.lyapunov import surrogates as SG
from logcheck.lyapunov.systems import ar1, henon


def test_phase_randomized_keeps_periodogram_and_mean():
    x = ar1(4096, 0.9, 1) + 3.0
    s = SG.phase_randomized(x, seed=4)
    assert s.shape == x.shape
    assert s.mean() == pytest.approx(x.mean(), abs=1e-12)
    np.testing.assert_allclose(np.abs(np.fft.rfft(s - s.mean())), np.abs(np.fft.rfft(x - x.mean())), rtol=1e-8, atol=1e-8)
    assert not np.allclose(s, x)


def test_phase_randomized_multivariate_keeps_cross_spectrum():
    rng = np.random.default_rng(0)
    a = ar1(2048, 0.8, 2)
    X = np.column_stack([a, np.roll(a, 3) + 0.1 * rng.standard_normal(2048)])
    S = SG.phase_randomized(X, seed=1)
    Fx = np.fft.rfft(X - X.mean(0), axis=0)
    Fs = np.fft.rfft(S - S.mean(0), axis=0)
    np.testing.assert_allclose(Fs[:, 0] * np.conj(Fs[:, 1]), Fx[:, 0] * np.conj(Fx[:, 1]), rtol=1e-6, atol=1e-6)


def test_iaaft_keeps_values_exactly_and_spectrum_closely():
    x = henon(4096) ** 3  # non-Gaussian amplitudes
    s = SG.iaaft(x, seed=3)
    np.testing.assert_array_equal(np.sort(s), np.sort(x))
    px = np.abs(np.fft.rfft(x - x.mean()))
    ps = np.abs(np.fft.rfft(s - s.mean()))
    # the amplitude spectrum matches to a few percent overall
    assert np.linalg.norm(ps - px) / np.linalg.norm(px) < 0.05
    # and the deterministic structure is gone: the Henon return map x[n+1] vs x[n] no longer holds
    r = np.corrcoef(x[:-1] ** 2, x[1:])[0, 1]
    rs = np.corrcoef(s[:-1] ** 2, s[1:])[0, 1]
    assert abs(rs) < 0.5 * abs(r)


def test_surrogates_are_seeded_and_independent():
    x = ar1(1000, 0.5, 0)
    a = list(SG.make_surrogates(x, 3, "iaaft", seed=7))
    b = list(SG.make_surrogates(x, 3, "iaaft", seed=7))
    c = list(SG.make_surrogates(x, 3, "iaaft", seed=8))
    for u, v in zip(a, b):
        np.testing.assert_array_equal(u, v)
    assert not np.array_equal(a[0], a[1])
    assert not np.array_equal(a[0], c[0])
    # surrogate i does not depend on how many were requested
    np.testing.assert_array_equal(next(SG.make_surrogates(x, 5, "phase", seed=7)), next(SG.make_surrogates(x, 1, "phase", seed=7)))
    with pytest.raises(ValueError):
        next(SG.make_surrogates(x, 1, "bogus"))


def test_end_match_trims_to_matching_ends():
    x = ar1(3000, 0.98, 3)
    x[:5] += 6.0  # make the raw ends clearly mismatched
    a, b = SG.end_match(x)
    assert 0 <= a < 300 and 2700 < b <= 3000
    z = (x - x.mean()) / x.std()
    raw = (z[0] - z[-1]) ** 2 + ((z[1] - z[0]) - (z[-1] - z[-2])) ** 2
    cut = (z[a] - z[b - 1]) ** 2 + ((z[a + 1] - z[a]) - (z[b - 1] - z[b - 2])) ** 2
    assert cut < raw and cut < 0.05
    assert SG.end_match(np.arange(5.0)) == (0, 5)
