"""Rosenstein building blocks against brute force and against curves with a known shape."""

from __future__ import annotations

import numpy as np
import pytest

from logcheck.lyapunov import rosenstein as R
from logcheck.lyapunov.embedding import delay_embed


def _brute_nn(Y, w, p=2.0, candidates=None):
    n = Y.shape[0]
    nc = n if candidates is None else candidates
    diff = Y[:, None, :] - Y[None, :nc, :]
    if np.isinf(p):
        D = np.abs(diff).max(axis=2)
    else:
        D = np.sqrt((diff**2).sum(axis=2))
    idx = np.arange(n)[:, None] - np.arange(nc)[None, :]
    D[np.abs(idx) <= w] = np.inf
    D[D == 0] = np.inf
    j = D.argmin(axis=1)
    d = D[np.arange(n), j]
    j[~np.isfinite(d)] = -1
    return j, d


@pytest.mark.parametrize("max_k", [2, 64])  # 2 forces the time-halving search for most points
@pytest.mark.parametrize("p", [2.0, np.inf])
@pytest.mark.parametrize("w", [0, 3, 40])
def test_nearest_neighbors_exact_theiler(p, w, max_k):
    # a slow random walk: temporal neighbours are the closest points, so the
    # exclusion window really has to be enforced (k must grow for many points)
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.standard_normal(900)) * 0.05 + np.sin(np.arange(900) / 15.0)
    Y = delay_embed(x, 3, 2)
    nn, d = R.nearest_neighbors(Y, w, p=p, k0=2, max_k=max_k)
    jb, db = _brute_nn(Y, w, p=p)
    assert np.all(np.abs(nn - np.arange(len(Y))) > w)
    np.testing.assert_allclose(d, db, rtol=1e-12)
    # ties aside, the same neighbour
    assert np.mean(nn == jb) > 0.99


def test_nearest_neighbors_skips_duplicates_and_respects_candidates():
    rng = np.random.default_rng(2)
    x = np.repeat(rng.standard_normal(300), 2)  # sample-and-hold: every value twice
    Y = delay_embed(x, 2, 1)
    nn, d = R.nearest_neighbors(Y, 0, candidates=400)
    assert np.all(d[nn >= 0] > 0)
    assert np.all(nn < 400)
    jb, db = _brute_nn(Y, 0, candidates=400)
    np.testing.assert_allclose(d, db, rtol=1e-12)


def _brute_curve(x, lag, m, w, K):
    Y = delay_embed(x, m, lag)
    n = len(Y)
    nn, _ = _brute_nn(Y, w)
    sums = np.zeros(K + 1)
    cnt = np.zeros(K + 1)
    for i in range(n):
        j = nn[i]
        if j < 0:
            continue
        for k in range(K + 1):
            if i + k >= n or j + k >= n:
                break
            dist = np.linalg.norm(Y[i + k] - Y[j + k])
            if dist > 0:
                sums[k] += np.log(dist)
                cnt[k] += 1
    return sums / cnt, cnt


def test_divergence_curve_matches_brute_force():
    from logcheck.lyapunov.systems import henon

    x = henon(700)
    mean_b, cnt_b = _brute_curve(x, 1, 2, 3, 12)
    c = R.divergence_curve(x, lag=1, m=2, theiler=3, max_horizon=12, block_len=5)
    np.testing.assert_allclose(c.mean, mean_b, rtol=1e-7, atol=1e-7)  # ln taken in float32
    np.testing.assert_array_equal(c.counts, cnt_b)
    # per-block sums add up to the curve
    np.testing.assert_allclose(c.block_sums.sum(0) / c.block_counts.sum(0), c.mean, rtol=1e-12)
    # float32 arithmetic gives the same curve to ~1e-5
    c32 = R.divergence_curve(x, lag=1, m=2, theiler=3, max_horizon=12, dtype=np.float32)
    np.testing.assert_allclose(c32.mean, mean_b, atol=2e-4)


@pytest.mark.parametrize("lag,m", [(1, 1), (3, 3)])
def test_divergence_curve_long_horizon_matches_brute_force(lag, m):
    # horizon 150 on 400 vectors: many pairs run out of data inside the curve
    rng = np.random.default_rng(4)
    x = np.sin(np.arange(420) * 0.3) + 0.3 * rng.standard_normal(420)
    mean_b, cnt_b = _brute_curve(x, lag, m, 5, 150)
    c = R.divergence_curve(x, lag=lag, m=m, theiler=5, max_horizon=150, block_len=7)
    np.testing.assert_array_equal(c.counts, cnt_b)
    np.testing.assert_allclose(c.mean, mean_b, rtol=1e-7, atol=1e-7)


def test_divergence_curve_states_equals_embedding():
    rng = np.random.default_rng(3)
    x = np.sin(np.arange(2000) * 0.07) + 0.1 * rng.standard_normal(2000)
    Y = delay_embed(x, 3, 4)
    a = R.divergence_curve(x, lag=4, m=3, theiler=20, max_horizon=30)
    b = R.divergence_curve(Y, theiler=20, max_horizon=30)
    np.testing.assert_allclose(a.mean, b.mean, rtol=1e-7)


def test_divergence_curve_auto_horizon_reaches_saturation():
    from logcheck.lyapunov.systems import logistic

    c = R.divergence_curve(logistic(4000), lag=1, m=2, theiler=4, max_horizon="auto")
    assert R.saturated(c.mean)
    assert c.k[-1] >= 16


def _synthetic(K=400, k_jump=0, slope=0.01, jump=0.0, start_steep=0):
    """Steep start (2x slope for start_steep steps), linear, then exponential saturation."""
    k = np.arange(K + 1, dtype=float)
    y = np.where(k < start_steep, 2 * slope * k, 2 * slope * start_steep + slope * (k - start_steep))
    top = 2 * slope * start_steep + slope * 250
    y = top - np.log1p(np.exp(-(y - top) * 3)) / 3  # smooth saturation at ``top``
    y[1:] += jump
    return y


def test_fit_linear_region_skips_transient_and_saturation():
    y = _synthetic(start_steep=60)
    f = R.fit_linear_region(y)
    assert f.ok
    assert f.start >= 55  # the transient is left out
    assert f.end < 330  # stops before saturation sets in
    assert f.slope == pytest.approx(0.01, rel=0.02)
    assert f.r_squared > 0.999


def test_fit_linear_region_skips_noise_jump():
    y = _synthetic(jump=3.0)  # a noise jump between k = 0 and 1, three times the slope region's rise/4
    f = R.fit_linear_region(y)
    assert f.ok and f.start >= 1
    assert f.slope == pytest.approx(0.01, rel=0.03)


def test_fit_linear_region_refuses_flat_and_falling_curves():
    assert not R.fit_linear_region(np.zeros(50)).ok
    assert not R.fit_linear_region(-np.arange(50.0)).ok
    f = R.fit_linear_region(np.r_[0.0, np.full(40, 5.0)])  # jump then flat: white noise
    assert not f.ok or f.slope < 1e-6


def test_fit_fixed_is_ols():
    k = np.arange(20.0)
    y = 0.5 * k + 2.0
    f = R.fit_fixed(y, 3, 15)
    assert f.slope == pytest.approx(0.5) and f.intercept == pytest.approx(2.0)
    assert f.r_squared == pytest.approx(1.0)


def test_curve_equals_nolds_lyap_r_with_matched_settings():
    """nolds 0.6.2 (a bench dependency) builds the full distance matrix; with the same
    fixed pair set, lag, m, Theiler window and trajectory length the curves must agree."""
    nolds = pytest.importorskip("nolds")
    from logcheck.lyapunov.systems import henon

    x = henon(1500)
    ks, div, poly = nolds.lyap_r(x, emb_dim=2, lag=1, min_tsep=5, trajectory_len=15, fit="poly", debug_data=True)[1]
    c = R.divergence_curve(x, lag=1, m=2, theiler=5, max_horizon=14, followable=True)
    np.testing.assert_allclose(c.mean, div, rtol=1e-7, atol=1e-7)
    assert R.fit_fixed(c.mean, 0, 14).slope == pytest.approx(poly[0], rel=1e-6)


def test_turning_point_stops_the_window_on_an_oscillating_curve():
    # rises with a constant slope for 20 steps, then falls (an oscillation), then rises again
    k = np.arange(120, dtype=float)
    y = np.where(k <= 20, 0.1 * k, 2.0 - 0.05 * (k - 20))
    y = np.where(k > 40, 1.0 + 0.08 * (k - 40), y)
    y = np.minimum(y, 5.0)
    f = R.fit_linear_region(y)
    assert f.ok and f.end <= 20
    assert f.slope == pytest.approx(0.1, rel=1e-6)
    assert R.initial_rise(y) == (0, 20)
    # a dip inside the first (m-1)*lag steps is the noise re-entry artefact, not a turning point
    assert R._first_turning_point(y, 0.1, skip=25) is None


def test_initial_rise_of_flat_curve_is_none():
    assert R.initial_rise(np.zeros(30)) is None
    assert R.initial_rise(np.r_[0.0, 1.0]) is None


@pytest.mark.parametrize("lag, m, w", [(12, 4, 60), (1, 2, 3)])
def test_adaptive_k_schedule_is_exact_on_a_densely_sampled_signal(lag, m, w):
    # densely sampled smooth signal: tens of temporal neighbours are closer than the
    # true one, so the probe picks a large k (or a small one for the map-like case)
    rng = np.random.default_rng(3)
    t = np.arange(2400)
    x = np.sin(t / 9.0) + 0.6 * np.sin(t / 23.7 + 1.0) + 0.02 * np.cumsum(rng.standard_normal(t.size)) * 0.1
    Y = delay_embed(x, m, lag)
    nn, d = R.nearest_neighbors(Y, w)  # default: adaptive schedule with a probe
    jb, db = _brute_nn(Y, w)
    np.testing.assert_allclose(d, db, rtol=1e-12)
    assert np.all(np.abs(nn - np.arange(len(Y))) > w)
    assert np.mean(nn == jb) > 0.99
    ref = np.arange(0, len(Y), 3)
    nr, dr = R.nearest_neighbors(Y, w, ref=ref, candidates=1500)
    jc, dc = _brute_nn(Y, w, candidates=1500)
    np.testing.assert_allclose(dr, dc[ref], rtol=1e-12)


def test_plan_k_follows_the_rank_distribution():
    # all first valid neighbours at rank <= 3: one cheap stage; ranks around 20-40: a large first k
    assert R._plan_k(np.full(100, 2.0), 128) == [2]
    big = R._plan_k(np.r_[np.full(80, 20.0), np.full(20, 40.0)], 128)
    assert big[0] >= 16 and all(b > a for a, b in zip(big, big[1:]))


def test_subsegment_neighbors_equal_a_fresh_search():
    from logcheck.lyapunov.systems import lorenz

    x = lorenz(3000, dt=0.02)[:, 0]
    lag, m, w = 8, 3, 30
    full = R.divergence_curve(x, lag=lag, m=m, theiler=w, max_horizon=20)
    start, stop = 170, 2870
    sub = x[start:stop] - x[start:stop].mean()  # the offset changes no distance
    n_cand = sub.size - (m - 1) * lag
    ref = np.arange(0, n_cand, 2)
    known, kd = R.subsegment_neighbors(full, start, n_cand, ref)
    assert 0.8 * ref.size < np.sum(known >= 0) < ref.size  # a few neighbours fall outside: searched again
    fresh = R.divergence_curve(sub, lag=lag, m=m, theiler=w, max_horizon=20, ref_stride=2)
    reused = R.divergence_curve(sub, lag=lag, m=m, theiler=w, max_horizon=20, ref_stride=2, neighbors=(known, kd))
    np.testing.assert_allclose(reused.nn_dist, fresh.nn_dist, rtol=1e-12)
    np.testing.assert_allclose(reused.mean, fresh.mean, rtol=1e-9, atol=1e-12)
    assert np.mean(reused.nn == fresh.nn) > 0.99
