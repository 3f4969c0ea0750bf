"""estimate_lle on systems with known exponents, on noise, and on bad input.

Tolerances come from measurements over independent segments of long
trajectories (automatic parameters; relative error of lambda_max, natural log;
see docs/lyapunov.md):

============  =======  ========  =====================  ==================
system        N        segments  mean +- SD              range
============  =======  ========  =====================  ==================
logistic r=4  5,000    10        -0.1 +- 0.2 %           -0.6 .. +0.2 %
Henon         5,000    10        -1.1 +- 0.8 %           -1.9 .. +0.2 %
Lorenz        5,000    10        +1.3 +- 20.1 %          -30.8 .. +39.4 %
Lorenz        10,000   10        -4.0 +- 7.3 %           -15.0 .. +11.6 %
Lorenz        20,000   10        -5.2 +- 3.5 %           -10.8 .. -0.5 %
Lorenz state  10,000   10        -4.2 +- 8.5 %           -17.1 .. +9.6 %
============  =======  ========  =====================  ==================

The scatter between Lorenz segments is that of the finite-time exponent of
the trajectory itself (a fixed fit window shows the same ~10 % SD at
N = 5,000), so single short segments are tested with wide bounds and the
10 % requirement is tested on the mean over segments.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from logcheck.lyapunov import estimate_lle, resample_uniform
from logcheck.lyapunov.estimate import index_interval
from logcheck.lyapunov import systems as S

LORENZ = S.REFERENCE["lorenz"]


@pytest.fixture(scope="module")
def lorenz_x():
    # 3 x 20,000 samples at dt = 0.01 (600 time units) after a 100-unit transient
    return S.cached("lorenz", 60000, rtol=1e-7, atol=1e-7)[:, 0]


def _quick(x, dt, **kw):
    kw.setdefault("n_surrogates", 0)
    kw.setdefault("n_boot", 0)
    kw.setdefault("sensitivity", False)
    return estimate_lle(x, dt, **kw)


@pytest.mark.parametrize("name,x0", [("logistic", 0.3141592653), ("logistic", 0.2718281828), ("henon", 0.1), ("henon", -0.2)])
def test_maps_within_3_percent(name, x0):
    ref = S.REFERENCE[name]
    gen = S.logistic if name == "logistic" else S.henon
    x = gen(5000, x0=x0)
    e = _quick(x, 1.0)
    assert e.ok, e.reason
    assert e.lag == 1 and e.embedding_dimension == 2
    assert e.lambda_max == pytest.approx(ref, rel=0.03)
    assert e.lambda_per_sample == e.lambda_max


def test_lorenz_20000_segments(lorenz_x):
    lams = []
    for s in range(3):
        e = _quick(lorenz_x[s * 20000 : (s + 1) * 20000], 0.01)
        assert e.ok, e.reason
        assert 12 <= e.lag <= 22 and e.embedding_dimension in (3, 4)
        # per segment: measured -10.8 .. -0.5 % over 10 segments
        assert e.lambda_max == pytest.approx(LORENZ, rel=0.15)
        lams.append(e.lambda_max)
    assert np.mean(lams) == pytest.approx(LORENZ, rel=0.10)


def test_a_densely_sampled_series_takes_every_sth_reference_and_gives_the_same_exponent():
    # Lorenz x every 0.004 time units: a mean period of ~380 samples, so 30,000 samples take every third vector
    # as a reference (at most ceil(N / 10,000), at most w // 50); measured 0.83371 against 0.83372 with all
    # 29,914, in a third of the time
    x = S.cached("lorenz", 30000, dt=0.004, rtol=1e-7, atol=1e-7)[:, 0]
    dense = _quick(x, 0.004)
    full = _quick(x, 0.004, max_ref=None)
    assert dense.ok and full.ok
    assert dense.theiler_window >= 150 and dense.parameters["ref_stride"] == 3
    assert full.parameters["ref_stride"] == 1 and full.parameters["n_ref"] > 2.9 * dense.parameters["n_ref"]
    assert (dense.fit_start, dense.fit_end) == (full.fit_start, full.fit_end)
    assert dense.lambda_max == pytest.approx(full.lambda_max, rel=0.005)
    # a series of up to 10,000 vectors keeps them all
    assert _quick(x[:9000], 0.004).parameters["ref_stride"] == 1


def test_lorenz_5000_mean_over_segments(lorenz_x):
    lams = [_quick(lorenz_x[s * 5000 : (s + 1) * 5000], 0.01).lambda_max for s in range(12)]
    assert all(math.isfinite(v) for v in lams)
    # per segment: measured -31 .. +39 %; the mean of 12 has an SD of ~6 %
    assert all(abs(v / LORENZ - 1) < 0.5 for v in lams), lams
    assert np.mean(lams) == pytest.approx(LORENZ, rel=0.10)


def test_lorenz_full_pipeline_with_noise_passes_surrogate_test(lorenz_x):
    x = lorenz_x[:8000]
    rng = np.random.default_rng(11)
    noisy = x + 0.05 * x.std() * rng.standard_normal(x.size)
    e = estimate_lle(noisy, 0.01, n_boot=100, seed=1)
    assert e.ok, e.reason
    assert e.surrogate_significant and e.surrogate_p <= 0.05 + 1e-12
    assert len(e.surrogate_lambdas) == 19 and max(e.surrogate_lambdas) < e.parameters["surrogate_lambda_data"]
    # 5 % noise: estimated from the data, smoothed and its share of the distances subtracted
    # (this segment: 1.11, +23 %; without the noise treatment 0.57-0.92 over 8 segments)
    assert e.parameters["noise_level_rel"] == pytest.approx(0.05, rel=0.15)
    assert 0.7 * LORENZ < e.lambda_max < 1.3 * LORENZ
    assert e.ci_low < LORENZ < e.ci_high
    assert e.stderr > 0
    # sensitivity entries exist and are finite
    for key in ("fit_shift_minus_25pct", "fit_shift_plus_25pct", "fit_narrow_25pct", "fit_wide_25pct", "m_minus_1", "m_plus_1"):
        assert math.isfinite(e.sensitivity[key]), key
    assert e.fit_range == pytest.approx((e.fit_start * 0.01, e.fit_end * 0.01))
    assert e.times[e.fit_end] == pytest.approx(e.fit_range[1])
    assert e.pairs[0] > 0.9 * (x.size - 2 * e.theiler_window)


@pytest.mark.parametrize("kind,seed", [("white", 1), ("white", 2), ("ar0.9", 3), ("ar0.99", 4)])
def test_noise_does_not_pass_surrogate_test(kind, seed):
    n = 3000
    x = np.random.default_rng(seed).standard_normal(n) if kind == "white" else S.ar1(n, float(kind[2:]), seed)
    e = estimate_lle(x, 1.0, n_boot=0, sensitivity=False, seed=seed)
    assert (not e.ok) or (e.surrogate_p > 0.05 and not e.surrogate_significant), (e.lambda_max, e.surrogate_lambdas)


def test_reproducible_and_seeded(lorenz_x):
    x = lorenz_x[:4000]
    a = estimate_lle(x, 0.01, n_surrogates=3, n_boot=50, sensitivity=False, seed=5)
    b = estimate_lle(x, 0.01, n_surrogates=3, n_boot=50, sensitivity=False, seed=5)
    c = estimate_lle(x, 0.01, n_surrogates=3, n_boot=50, sensitivity=False, seed=6)
    assert a.to_dict(versions=False) == b.to_dict(versions=False)
    assert a.surrogate_lambdas != c.surrogate_lambdas
    assert a.lambda_max == c.lambda_max  # the estimate itself is deterministic
    assert a.parameters["seed"] == 5


def test_units_scale_with_dt():
    x = S.henon(3000)
    a = _quick(x, 1.0)
    b = _quick(x, 0.02)
    assert b.lambda_max == pytest.approx(a.lambda_max / 0.02)
    assert b.lambda_per_sample == pytest.approx(a.lambda_per_sample)
    assert b.fit_range == pytest.approx((a.fit_range[0] * 0.02, a.fit_range[1] * 0.02))


def test_overrides_are_used_and_recorded():
    x = S.henon(3000)
    e = _quick(x, 1.0, lag=1, m=3, theiler=10, fit_range=(2, 9))
    assert (e.lag, e.embedding_dimension, e.theiler_window) == (1, 3, 10)
    assert (e.fit_start, e.fit_end) == (2, 9)
    assert e.parameters["fit_method"] == "given" and e.parameters["m_method"] == "given"
    assert e.lambda_max == pytest.approx(S.REFERENCE["henon"], rel=0.05)


def test_states_input(lorenz_x):
    X = S.cached("lorenz", 60000, rtol=1e-7, atol=1e-7)[:10000]
    e = _quick(X, 0.01)
    assert e.ok and e.embedding_dimension == 3 and e.lag == 1
    assert 0.7 * LORENZ < e.lambda_max < 1.1 * LORENZ


@pytest.mark.parametrize(
    "x,needle",
    [
        (np.ones(2000), "constant"),
        (np.arange(100.0), "too short"),
        (np.r_[np.zeros(10), np.nan, np.random.default_rng(0).standard_normal(1000)], "non-finite"),
        (np.sin(2 * np.pi * np.arange(3000) / 1500.0), "Theiler window too long"),
    ],
)
def test_refusals(x, needle):
    e = _quick(x, 1.0)
    assert not e.ok
    assert math.isnan(e.lambda_max)
    assert needle in e.reason
    json.dumps(e.to_dict(), allow_nan=False)


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        estimate_lle(np.zeros((10, 2, 2)), 1.0)
    with pytest.raises(ValueError):
        estimate_lle(S.henon(1000), 0.0)


def test_to_dict_is_strict_json(lorenz_x):
    e = estimate_lle(lorenz_x[:3000], 0.01, n_surrogates=2, n_boot=20, seed=0)
    d = e.to_dict()
    text = json.dumps(d, allow_nan=False)
    for key in ("lambda_max", "ci_low", "ci_high", "stderr", "lag", "embedding_dimension", "theiler_window",
                "fit_range", "r_squared", "surrogate_p", "n", "dt", "parameters", "versions", "sensitivity", "warnings"):
        assert key in d, key
    assert "divergence" not in d
    full = e.to_dict(curves=True)
    assert len(full["divergence"]) == len(e.divergence) == len(full["times"]) == len(full["pairs"])
    assert json.loads(text)["parameters"]["seed"] == 0


def test_resample_uniform_interpolates_linearly_never_holds():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.05, 0.15, 400))
    x = 2.0 * t + 1.0  # linear: interpolation is exact, sample-and-hold would not be
    tu, xu, info = resample_uniform(t, x)
    assert info["dt"] == pytest.approx(np.median(np.diff(t)))
    np.testing.assert_allclose(xu, 2.0 * tu + 1.0, rtol=1e-12)
    assert np.allclose(np.diff(tu), info["dt"])
    assert info["method"] == "linear" and info["n_duplicates"] == 0


def test_resample_uniform_reports_duplicates_gaps_and_order():
    t = np.r_[np.arange(0, 10, 0.1), np.arange(20, 30, 0.1)]
    x = np.sin(t)
    t2 = np.r_[t, t[:5]]  # 5 duplicate stamps
    x2 = np.r_[x, x[:5]]
    perm = np.random.default_rng(1).permutation(t2.size)
    tu, xu, info = resample_uniform(t2[perm], x2[perm], dt=0.1)
    assert info["n_duplicates"] == 5
    assert info["n_unsorted"] > 0
    assert info["n_gaps"] == 1 and info["max_gap_s"] == pytest.approx(10.1, rel=1e-6)
    assert any("gap" in w for w in info["warnings"])
    np.testing.assert_allclose(xu[:100], np.sin(tu[:100]), atol=1e-12)
    X = np.column_stack([x, 2 * x])
    tu2, Xu, _ = resample_uniform(t, X, dt=0.1)
    np.testing.assert_allclose(Xu[:, 1], 2 * Xu[:, 0])


def test_resample_uniform_bounds_the_grid():
    t = np.r_[np.arange(0.0, 10.0, 0.1), 1e9]  # one glitched timestamp
    with pytest.raises(ValueError, match="timestamp glitch"):
        resample_uniform(t, np.zeros(t.size))


def test_package_import_is_light():
    import subprocess
    import sys

    code = "import sys, logcheck.lyapunov as L; assert 'numpy' not in sys.modules, 'numpy'; L.estimate_lle; assert 'scipy.spatial' not in sys.modules"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_deferred_surrogates_split_in_pieces_equal_one_call(lorenz_x):
    # the surrogate test split over "processes" (subsets of indices, in any order) gives the same estimate
    from logcheck.lyapunov.estimate import finish_surrogate_test, surrogate_exponents

    x = lorenz_x[:3000] + 0.05 * np.random.default_rng(4).standard_normal(3000)
    kw = dict(n_surrogates=7, n_boot=40, seed=11, surrogate_stop_after=None)
    whole = estimate_lle(x, 0.01, **kw)
    part = estimate_lle(x, 0.01, defer_surrogates=True, **kw)
    plan = part.surrogate_plan
    assert plan is not None and math.isnan(part.surrogate_p) and plan.n == 7
    late = surrogate_exponents(plan, [4, 5, 6])
    early = surrogate_exponents(plan, [0, 1, 2, 3])
    finish_surrogate_test(part, early + late, plan)
    assert part.surrogate_plan is None
    assert part.to_dict(versions=False) == whole.to_dict(versions=False)
    assert whole.surrogate_lambdas[4:] == late
    assert "only 7 surrogates: p cannot reach 0.05" in whole.warnings


def test_sequential_surrogate_test_stops_at_the_same_draw_however_it_is_split():
    # Besag & Clifford: the test stops at the stop_after-th surrogate reaching the data, p = stop_after / draws;
    # a deferred run that computed every surrogate is cut at the same draw, so both give the same estimate.
    from logcheck.lyapunov.estimate import finish_surrogate_test, surrogate_exponents

    from scipy.signal import lfilter

    # a noise-driven damped oscillator (linear, stochastic): its surrogates reach it often
    r, w = 0.98, 2 * np.pi / 40
    x = lfilter([1.0], [1.0, -2 * r * np.cos(w), r * r], np.random.default_rng(0).standard_normal(4000))
    kw = dict(n_surrogates=19, n_boot=0, seed=5, surrogate_stop_after=2)
    seq = estimate_lle(x, 1.0, **kw)
    full = estimate_lle(x, 1.0, **dict(kw, surrogate_stop_after=None))
    assert full.ok and len(full.surrogate_lambdas) == 19
    lam = full.parameters["surrogate_lambda_data"]
    reach = [i for i, v in enumerate(full.surrogate_lambdas) if not v < lam]
    assert len(reach) >= 2, "a linear stochastic series should be reached by its surrogates"
    stop = reach[1] + 1
    assert seq.surrogate_lambdas == full.surrogate_lambdas[:stop]
    assert seq.surrogate_p == pytest.approx(2 / stop)
    assert seq.parameters["surrogate_n_drawn"] == stop and not seq.surrogate_significant
    part = estimate_lle(x, 1.0, defer_surrogates=True, **kw)
    plan = part.surrogate_plan
    finish_surrogate_test(part, surrogate_exponents(plan, range(10)) + surrogate_exponents(plan, range(10, 19)), plan)
    assert part.to_dict(versions=False) == seq.to_dict(versions=False)


def test_surrogate_statistic_reuses_the_data_neighbours(lorenz_x):
    x = lorenz_x[:5000]
    e = estimate_lle(x, 0.01, n_surrogates=2, n_boot=0, sensitivity=False, seed=1)
    seg = e.parameters["surrogate_segment"]
    assert seg != [0, 5000]  # end matching trimmed the series, so the statistic was recomputed
    n_ref = len(range(0, seg[1] - seg[0] - (e.embedding_dimension - 1) * e.lag, e.parameters["surrogate_ref_stride"]))
    # most data neighbours lie inside the trimmed segment and are reused, not searched again
    assert 0.5 * n_ref < e.parameters["surrogate_data_neighbors_reused"] <= n_ref


def test_resample_uniform_keeps_samples_already_on_a_grid():
    x = S.henon(1000)
    for t0, step in ((0.0, 1.0), (100.0, 1.0), (3.5, 0.02)):
        t = t0 + step * np.arange(x.size)
        tu, xu, info = resample_uniform(t, x)
        assert info["method"].startswith("uniform") and info["n_out"] == x.size
        np.testing.assert_array_equal(xu, x)
        np.testing.assert_allclose(tu, t)
    # a jittered clock is interpolated
    t = np.arange(x.size) + np.random.default_rng(1).uniform(-0.2, 0.2, x.size)
    assert resample_uniform(t, x)[2]["method"] == "linear"


def test_interval_contains_bootstrap_and_method_variants(lorenz_x):
    e = estimate_lle(lorenz_x[:5000], 0.01, n_surrogates=0, n_boot=100, seed=2)
    assert e.ok
    assert e.ci_low <= e.ci_boot_low < e.lambda_max < e.ci_boot_high <= e.ci_high
    iv = e.parameters["interval"]
    variants = [e.sensitivity[k] for k in iv["variants"] if e.sensitivity.get(k) is not None]
    assert len(variants) >= 5
    assert e.ci_low <= min(variants) and max(variants) <= e.ci_high
    lo, hi = iv["bias_allowance"]
    assert 0.1 <= lo < hi
    assert e.ci_high - e.lambda_max >= hi * e.lambda_max
    d = e.to_dict()
    assert d["ci_boot_low"] == e.ci_boot_low and d["ci_boot_high"] == e.ci_boot_high
    # without the bootstrap the interval is still there (variants and allowance)
    e2 = estimate_lle(lorenz_x[:5000], 0.01, n_surrogates=0, n_boot=0, seed=2)
    assert math.isnan(e2.ci_boot_low) and e2.ci_low < e2.lambda_max < e2.ci_high


def test_dt_is_checked_against_the_series_own_time_base():
    import pandas as pd

    rng = np.random.default_rng(2)
    t = np.arange(3000) * 0.1  # a 10 Hz series, as ArduCopter 3.x logs attitude
    x = pd.Series(np.sin(2 * np.pi * 0.3 * t) + 0.05 * rng.standard_normal(t.size), index=pd.Index(t, name="time_s"))
    kw = dict(n_surrogates=0, n_boot=0, sensitivity=False)
    est = estimate_lle(x, **kw)  # no dt: the index's spacing
    assert est.dt == pytest.approx(0.1)
    with pytest.warns(UserWarning, match=r"dt = 0.02 does not match the series' own sampling interval 0.1"):
        wrong = estimate_lle(x, 0.02, **kw)
    assert any("does not match" in w for w in wrong.warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        estimate_lle(x, 0.1, **kw)  # the right dt: silent
    jittered = pd.Series(x.to_numpy(), index=t + rng.uniform(-0.03, 0.03, t.size))
    assert "irregular" in (index_interval(jittered)[1] or "")
    with pytest.raises(ValueError, match="dt is needed"):
        estimate_lle(x.to_numpy(), **kw)
