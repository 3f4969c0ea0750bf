"""Pooled Rosenstein and local dynamic stability (``logcheck.lyapunov.pooled``) on systems with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from logcheck.errors import LogcheckError
from logcheck.lyapunov.pooled import (
    EstimatorChoice,
    ar_residual_surrogate,
    choose_parameters,
    estimate_local_stability,
    fit_ar,
    pooled_divergence,
)
from logcheck.stability import benjamini_hochberg


@pytest.fixture(scope="module")
def lorenz_x():
    from logcheck.lyapunov.systems import lorenz

    return np.asarray(lorenz(6000, dt=0.01))[:, 0]


def _pd_hold(n: int, seed: int, dt: float = 0.1) -> np.ndarray:
    """Position of a noise-driven PD-controlled unit mass (a hover's position hold), sampled every dt."""
    rng = np.random.default_rng(seed)
    kp, kd, sub = 2.0, 1.5, 20
    h = dt / sub
    x = v = 0.0
    out = np.empty(n)
    for i in range(n):
        f = rng.normal(0, 1.0, sub)
        for k in range(sub):
            a = -kp * x - kd * v + f[k] / math.sqrt(h)
            v += a * h
            x += v * h
        out[i] = x + rng.normal(0, 0.01)
    return out


def test_lorenz_in_short_segments_agrees_with_the_long_series(lorenz_x):
    # 20 segments of 300 samples (3 Lorenz time units each): the pooled short-horizon exponent
    # covers the one of the whole series under the same parameters.
    segs = [lorenz_x[i * 300:(i + 1) * 300] for i in range(20)]
    choice = choose_parameters(segs, 0.01)
    pooled = estimate_local_stability(segs, choice, n_surrogates=0, n_boot=200, seed=1)
    whole = estimate_local_stability([lorenz_x], choice, n_surrogates=0, n_boot=200, seed=1)
    assert pooled.n_segments == pooled.n_segments_used == 20
    lo, hi = pooled.lambda_s_ci
    assert lo <= whole.lambda_s <= hi, (pooled.lambda_s, pooled.lambda_s_ci, whole.lambda_s)
    # and both are of the order of the true largest exponent (0.906): the short horizon includes
    # the steeper initial transient of a flow, so it is larger, but not wildly
    assert 0.7 < whole.lambda_s < 2.0
    # the linear region of the long series is near the truth
    assert whole.lambda_max == pytest.approx(0.906, rel=0.15)


def test_curve_does_not_depend_on_segment_order(lorenz_x):
    segs = [lorenz_x[i * 250:(i + 1) * 250] for i in range(8)]
    choice = choose_parameters(segs, 0.01)
    a = pooled_divergence(segs, choice)
    b = pooled_divergence(segs[::-1], choice)
    assert a.n_reference_points == b.n_reference_points > 0
    ok = np.isfinite(a.mean)
    assert np.allclose(a.mean[ok], b.mean[ok], rtol=1e-12)
    assert np.array_equal(a.count, b.count)


def test_neighbours_come_from_other_segments_and_never_from_the_own_theiler_window():
    # Two copies of one random walk (which never comes back close to itself) with tiny independent
    # noise: every point's nearest valid neighbour is its twin in the other segment, so the initial
    # log distance is near ln(noise); alone, a segment's neighbours are far apart.
    rng = np.random.default_rng(0)
    t = np.arange(400) * 0.05
    base = np.cumsum(rng.normal(size=t.size))
    segs = [base + rng.normal(0, 1e-4, t.size), base + rng.normal(0, 1e-4, t.size)]
    choice = EstimatorChoice(dt=0.05, lag=4, m=3, theiler=30, period_s=1.0, horizon_s=(0, 1.0),
                             horizon_l=(2.0, 5.0))
    c = pooled_divergence(segs, choice)
    assert c.n_segments_used == 2
    # twins are ~1.7e-4 apart in 3 dimensions; a same-segment neighbour outside the window would be ~0.05+
    assert c.mean[0] < math.log(1e-3)
    one = pooled_divergence(segs[:1], choice)
    assert one.mean[0] > math.log(1e-2)


@pytest.mark.parametrize("kind", ["white", "ar1", "pd_hold"])
def test_noise_is_not_called_significant(kind):
    # 10 independent realisations, each 5 segments (a log's hover pieces); at alpha = 0.05 against the
    # stricter of two nulls, about 0.5 false positives are expected: at most 2 are tolerated.
    hits = []
    for seed in range(10):
        rng = np.random.default_rng(100 + seed)
        if kind == "white":
            segs = [rng.standard_normal(120) for _ in range(5)]
        elif kind == "ar1":
            from logcheck.lyapunov.systems import ar1

            segs = [ar1(120, 0.8, seed=1000 * seed + k) for k in range(5)]
        else:
            segs = [_pd_hold(120, 1000 * seed + k) for k in range(5)]
        choice = choose_parameters(segs, 0.1)
        est = estimate_local_stability(segs, choice, n_surrogates=19, n_boot=50, seed=seed)
        assert est.lambda_s is not None and est.lambda_s_ci is not None
        assert est.lambda_s_surrogate is not None and est.lambda_s_excess is not None
        hits.append(est.surrogate_p <= 0.05)
    assert sum(hits) <= 2, hits


def test_white_noise_short_horizon_exponent_is_positive_and_matched_by_its_surrogates():
    # lambda_S of noise is not zero (neighbours are unusually close at k = 0): the surrogate mean
    # carries the same bias, so the excess is what stands out.
    rng = np.random.default_rng(3)
    segs = [rng.standard_normal(400) for _ in range(4)]
    choice = choose_parameters(segs, 1.0)
    est = estimate_local_stability(segs, choice, n_surrogates=19, n_boot=50, seed=0)
    assert est.lambda_s > 0.1
    assert abs(est.lambda_s_excess) < 0.5 * est.lambda_s


def test_too_little_data_says_how_much_there_is_and_how_much_is_needed():
    choice = EstimatorChoice(dt=0.1, lag=1, m=3, theiler=2, period_s=0.5, horizon_s=(0, 0.5),
                             horizon_l=(1.0, 2.5), min_reference_points=50)
    est = estimate_local_stability([np.sin(np.arange(30) * 0.7)], choice, n_surrogates=0)
    assert est.lambda_s is None
    assert "reference points" in est.reason_s and "at least 50" in est.reason_s and "30 samples" in est.reason_s


def test_ar_residual_surrogate_keeps_the_linear_correlations():
    from logcheck.lyapunov.systems import ar1

    x = ar1(3000, 0.9, seed=4) + 5.0
    mu, coef, res = fit_ar(x)
    assert coef.size >= 1 and coef[0] == pytest.approx(0.9, abs=0.05)
    s = ar_residual_surrogate(x, np.random.default_rng(0), fit=(mu, coef, res))
    r1 = lambda a: np.corrcoef(a[:-1], a[1:])[0, 1]  # noqa: E731
    assert r1(s) == pytest.approx(r1(x), abs=0.05)
    assert s.mean() == pytest.approx(x.mean(), abs=0.5) and s.std() == pytest.approx(x.std(), rel=0.2)
    assert not np.allclose(s, x)


def test_estimator_choice_is_validated_and_round_trips():
    c = EstimatorChoice(dt=0.1, lag=2, m=4, theiler=5, period_s=1.0, horizon_s=(0, 1.0), horizon_l=(2.0, 5.0))
    assert EstimatorChoice.from_dict(c.to_dict()) == c
    with pytest.raises(LogcheckError, match="lag"):
        EstimatorChoice(dt=0.1, lag=0, m=4, theiler=5, period_s=1.0, horizon_s=(0, 1), horizon_l=(2, 5))
    with pytest.raises(LogcheckError, match="horizon_s"):
        EstimatorChoice(dt=0.1, lag=1, m=4, theiler=5, period_s=1.0, horizon_s=(0, 1e9), horizon_l=(2, 5))
    with pytest.raises(LogcheckError, match="unknown key"):
        EstimatorChoice.from_dict(dict(c.to_dict(), bogus=1))


def test_benjamini_hochberg_known_values():
    # worked example: p = 0.01, 0.04, 0.03, 0.005 -> q = 0.02, 0.04, 0.04, 0.02
    q = benjamini_hochberg({"a": 0.01, "b": 0.04, "c": 0.03, "d": 0.005, "e": None})
    assert q["e"] is None
    assert [round(q[k], 10) for k in "abcd"] == [0.02, 0.04, 0.04, 0.02]


@pytest.mark.parametrize("order", [1, 3, 10])
def test_ar_recursion_agrees_with_lfilter(order):
    """The banded solve that drives AR-residual surrogates is the all-pole filter it replaces."""
    from scipy.signal import lfilter, lfiltic

    from logcheck.lyapunov.pooled import ar_recursion

    rng = np.random.default_rng(order)
    coef = 0.6 * rng.uniform(-1, 1, order) / order
    start = rng.normal(size=order)
    e = rng.normal(size=5000)
    zi = lfiltic([1.0], np.r_[1.0, -coef], start[::-1])
    want, _ = lfilter([1.0], np.r_[1.0, -coef], e, zi=zi)
    np.testing.assert_allclose(ar_recursion(coef, start, e), want, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ar_recursion(coef, start, e[:2]), want[:2], rtol=0, atol=1e-12)


def test_nulls_drawn_where_they_can_settle_the_cell_stop_together_once_one_rules_significance_out():
    from logcheck.lyapunov.pooled import _sequential_tests

    seq = {"a": iter([0.1, 0.9, 0.8, 0.95, 0.2]), "b": iter([0.3, 0.2, 0.1, 0.4, 0.3])}
    order = []

    def draw(k):
        order.append(k)
        return next(seq[k])

    out = _sequential_tests({k: (lambda k=k: draw(k)) for k in seq}, observed=0.5, n_max=5, stop_after=3)
    (va, pa), (vb, pb) = out["a"], out["b"]
    assert va.tolist() == [0.1, 0.9, 0.8, 0.95] and pa == 3 / 4  # the third draw at or above 0.5 stops it
    assert vb.tolist() == [0.3] and pb == 1 / 2  # rank p (1 + 0) / (1 + 1) over its one draw
    # in turns while neither has a hit, then the null with hits takes the draws
    assert order == ["a", "b", "a", "a", "a"]


def test_a_null_that_gives_only_non_finite_draws_is_attempted_at_most_n_times():
    from logcheck.lyapunov.pooled import _sequential_tests

    calls = {"a": 0, "b": 0}

    def draw(k):
        calls[k] += 1
        return math.nan if k == "a" else 0.0

    out = _sequential_tests({k: (lambda k=k: draw(k)) for k in calls}, observed=0.5, n_max=7, stop_after=3)
    assert calls == {"a": 7, "b": 7}
    assert out["a"][0].size == 0 and out["b"][1] == 1 / 8


def test_the_joint_sequential_stop_never_changes_a_decision_at_005():
    from logcheck.lyapunov.pooled import _sequential_tests
    from logcheck.lyapunov.surrogate_test import sequential_stop

    rng = np.random.default_rng(2024)
    for n in (19, 39, 99):
        h = sequential_stop(n)
        for _ in range(300):
            shift = rng.choice([0.0, 1.5, 3.0, 4.0])  # from plain noise to a clearly separated observation
            full = {k: rng.normal(size=n) for k in ("iaaft", "ar")}
            obs = shift + rng.normal() * 0.2
            it = {k: iter(v) for k, v in full.items()}
            out = _sequential_tests({k: (lambda k=k: float(next(it[k]))) for k in full}, obs, n, h)
            p_seq = max(p for _, p in out.values())
            p_full = max((1 + int(np.sum(v >= obs))) / (n + 1) for v in full.values())
            assert (p_seq <= 0.05) == (p_full <= 0.05), (n, obs)
            if p_full <= 0.05:
                assert p_seq == p_full  # a significant cell drew everything: the full test's p


_BOOT_CHILD = r"""
from types import SimpleNamespace

import numpy as np
from logcheck.lyapunov.pooled import _bootstrap, choose_parameters
from logcheck.lyapunov.systems import lorenz

x = np.asarray(lorenz(3000, dt=0.01))[:, 0]
choice = choose_parameters([x], 0.01)
rng = np.random.default_rng(5)
# 300 resampling units x 800 steps (both horizons): a matrix product BLAS threads differently
k = np.arange(800)
unit_sum = (np.log1p(0.05 * k)[None, :] + rng.normal(0, 0.02, (300, 800))) * 40.0
curve = SimpleNamespace(unit_sum=unit_sum, unit_count=np.full((300, 800), 40.0))
print(repr(_bootstrap(curve, choice, 200, np.random.default_rng(1), 5)))
"""


def test_bootstrap_intervals_do_not_depend_on_the_number_of_blas_threads():
    # a Dask worker runs one BLAS thread, this process several: a threaded matrix product rounded the
    # group cells' intervals differently in their last digits
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    outs = []
    for threads in ("1", "2"):
        env = dict(os.environ, PYTHONPATH=str(root), OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads,
                   MKL_NUM_THREADS=threads)
        outs.append(subprocess.run([sys.executable, "-c", _BOOT_CHILD], env=env, capture_output=True, text=True,
                                   check=True).stdout)
    assert outs[0] == outs[1] and "None" not in outs[0][:8]
