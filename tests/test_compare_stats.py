"""Statistics of logcheck compare on cases with known answers."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from logcheck.compare import stats as S

# Tang et al. (2024), Table 2 (takeoff): final exponents at 0.92 / 1.38 / 1.84 g/cm^3 and the printed % changes.
TABLE2 = {
    "x": (0.42195, 0.46652, 0.50592, 10.56, 19.9),
    "y": (0.44627, 0.49017, 0.52917, 9.84, 18.58),
    "z": (0.36989, 0.41851, 0.46032, 13.14, 24.45),
}
TABLE4_LANDING = {"x": (0.41221, 0.43593, 0.45740, 5.75, 10.96), "y": (0.38481, 0.41085, 0.43391, 6.77, 12.76)}


@pytest.mark.parametrize("table", [TABLE2, TABLE4_LANDING])
def test_pct_change_reproduces_paper_tables(table):
    for c, (b, m, h, p_m, p_h) in table.items():
        assert round(S.pct_change(m, b), 2) == pytest.approx(p_m, abs=0.011), c
        assert round(S.pct_change(h, b), 2) == pytest.approx(p_h, abs=0.011), c
        assert S.arrow(S.pct_change(m, b)) == "↑"


def test_pct_change_and_arrow_edge_cases():
    assert S.pct_change(0.02505, 0.02505) == 0.0
    assert S.arrow(0.0) == "─" and S.arrow(0.004) == "─" and S.arrow(-0.006) == "↓"
    assert S.pct_change(1.0, 0.0) is None and S.arrow(None) is None
    # negative baseline: the sign follows the exponent (larger exponent -> up arrow)
    assert S.pct_change(-0.5, -1.0) == pytest.approx(50.0)
    assert S.arrow(S.pct_change(-0.5, -1.0)) == "↑"


def _brute_force_mw_p(g, b):
    """Exact two-sided Mann-Whitney p by enumerating every relabelling (no ties)."""
    pooled = np.concatenate([g, b])
    ranks = pooled.argsort().argsort() + 1
    n1 = len(g)
    u_obs = ranks[:n1].sum() - n1 * (n1 + 1) / 2
    mean_u = n1 * len(b) / 2
    us = []
    for comb in itertools.combinations(range(len(pooled)), n1):
        us.append(ranks[list(comb)].sum() - n1 * (n1 + 1) / 2)
    us = np.array(us)
    return min(1.0, np.mean(np.abs(us - mean_u) >= abs(u_obs - mean_u) - 1e-12))


def test_mann_whitney_matches_brute_force_enumeration():
    rng = np.random.default_rng(4)
    for n1, n2 in [(3, 4), (5, 5), (4, 7)]:
        g = rng.normal(0.5, 0.1, n1)
        b = rng.normal(0.42, 0.1, n2)
        res = S.mann_whitney(g, b)
        assert res["method"] == "exact"
        assert res["p_value"] == pytest.approx(_brute_force_mw_p(g, b), abs=1e-12)


def test_mann_whitney_small_samples_and_identical_values():
    # complete separation with 3 vs 3: the smallest attainable p, 2 / C(6, 3) = 0.1
    res = S.mann_whitney([1.0, 1.1, 1.2], [0.1, 0.2, 0.3])
    assert res["p_value"] == pytest.approx(0.1) == res["min_attainable_p"]
    assert S.min_attainable_p(5, 5) == pytest.approx(2 / 252)
    one = S.mann_whitney([0.5], [0.4, 0.41, 0.39])
    assert one["p_value"] is None and "1 flight" in one["note"]
    same = S.mann_whitney([0.3] * 4, [0.3] * 5)
    assert same["p_value"] == 1.0


def test_holm_known_values():
    assert S.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert S.holm([None, 0.5, 0.01]) == [None, pytest.approx(0.5), pytest.approx(0.02)]


def test_bootstrap_mean_ci_coverage_on_normal_samples():
    rng = np.random.default_rng(11)
    hits = 0
    trials = 200
    for _ in range(trials):
        x = rng.normal(2.0, 0.5, 30)
        lo, hi = S.bootstrap_mean_ci(x, rng, n_boot=1000)
        hits += lo <= 2.0 <= hi
    # nominal 95 %; the percentile bootstrap is a little liberal at n = 30
    assert 0.88 <= hits / trials <= 0.99
    assert S.bootstrap_mean_ci([1.0], rng) == (None, None)


def test_bootstrap_pct_change_ci_brackets_true_change():
    rng = np.random.default_rng(2)
    b = rng.normal(0.42, 0.01, 40)
    g = rng.normal(0.42 * 1.2, 0.01, 40)
    lo, hi = S.bootstrap_pct_change_ci(g, b, np.random.default_rng(0))
    assert lo < 20.0 < hi and hi - lo < 3.0
    # seeded: the same seed gives the same interval
    assert S.bootstrap_pct_change_ci(g, b, np.random.default_rng(0)) == (lo, hi)


def test_overall_permutation_identical_and_shifted():
    rng = np.random.default_rng(5)
    B = rng.normal(0.4, 0.02, (10, 6))
    same = S.overall_permutation_test(B.copy(), B.copy(), np.random.default_rng(0))
    assert same["overall_change_pct"] == 0.0 and same["p_value"] == 1.0
    G = B * np.array([1.2, 1.2, 1.2, 1.0, 1.0, 1.0]) + rng.normal(0, 0.005, B.shape)
    shifted = S.overall_permutation_test(G, B, np.random.default_rng(0), n_perm=999)
    assert shifted["exact"] is False and shifted["p_value"] <= 0.002
    assert shifted["overall_change_pct"] > 55


def test_overall_permutation_exact_three_vs_three():
    B = np.array([[0.40, 0.41], [0.41, 0.42], [0.42, 0.40]])
    G = B + 1.0  # complete separation in both channels
    res = S.overall_permutation_test(G, B, np.random.default_rng(0), n_perm=2000)
    assert res["exact"] is True and res["n_perm"] == math.comb(6, 3)
    # only the observed labelling reaches the observed statistic (its mirror image gives a smaller
    # percentage because changes are relative to the baseline mean): p = 1 / C(6, 3)
    assert res["p_value"] == pytest.approx(1 / 20)
    assert S.overall_permutation_test(G[:1], B, np.random.default_rng(0))["p_value"] is None


def test_overall_permutation_handles_missing_channels():
    B = np.array([[0.4, np.nan], [0.41, np.nan], [0.42, np.nan], [0.43, np.nan]])
    G = B.copy()
    res = S.overall_permutation_test(G, B, np.random.default_rng(0))
    assert res["overall_change_pct"] == 0.0 and res["p_value"] == 1.0


def test_flight_values_weights_segments_by_duration_and_keeps_reasons():
    ch = lambda v: {"lambda_max": v, "reason": None if v is not None else "too short"}  # noqa: E731
    res = {"flights": [{"index": 0, "start_s": 0.0, "phases": [
        {"phase": "takeoff", "duration_s": 5.0, "channels": {c: ch(0.5) for c in S.CHANNELS}},
        {"phase": "hover", "duration_s": 10.0, "channels": {c: ch(0.2) for c in S.CHANNELS}},
        {"phase": "maneuver", "duration_s": 10.0},
        {"phase": "hover", "duration_s": 30.0, "channels": {**{c: ch(0.6) for c in S.CHANNELS}, "yaw": ch(None)}},
    ]}]}
    (rec,) = S.flight_values(res, quantity="lambda_max")
    assert rec["values"]["takeoff"]["x"] == 0.5
    assert rec["values"]["hover"]["x"] == pytest.approx((0.2 * 10 + 0.6 * 30) / 40)
    assert rec["values"]["hover"]["yaw"] == 0.2  # the segment with an estimate only
    assert rec["values"]["landing"]["x"] is None
    assert rec["reasons"].get("hover", {}) == {}
    assert rec["phases_present"] == ["takeoff", "hover"]


def test_pct_change_floor_treats_tiny_baselines_as_zero():
    assert S.pct_change(3e-8, 8e-11, S.PCT_FLOOR) is None
    assert S.pct_change(0.5, 0.4, S.PCT_FLOOR) == pytest.approx(25.0)
    B = np.array([[0.4, 1e-9], [0.41, 2e-9], [0.42, 1e-9]])
    G = np.array([[0.4, 5e-8], [0.41, 6e-8], [0.42, 5e-8]])
    # the near-zero channel does not contribute to the overall sum
    assert S.overall_permutation_test(G, B, np.random.default_rng(0))["overall_change_pct"] == pytest.approx(0.0)


def test_overall_permutation_uses_only_channels_defined_in_both_groups():
    rng = np.random.default_rng(8)
    B = rng.normal(0.4, 0.01, (6, 3))
    G = B * np.array([1.3, 1.0, 1.0])
    G[:, 2] = np.nan  # the group has no estimate in channel 3
    res = S.overall_permutation_test(G, B, np.random.default_rng(0))
    expected = abs(S.pct_change(G[:, 0].mean(), B[:, 0].mean())) + abs(S.pct_change(G[:, 1].mean(), B[:, 1].mean()))
    assert res["overall_change_pct"] == pytest.approx(expected)
    assert res["exact"] is True and res["p_value"] <= 2 / math.comb(12, 6) + 1e-12


def test_flight_values_of_the_short_horizon_exponent_come_from_the_flights_pooled_cells():
    cell = lambda v: {"lambda_s": v, "reason_s": None if v is not None else "too little data: 3 reference points"}  # noqa: E731
    res = {"flights": [{"index": 0, "start_s": 0.0, "phases": [
        {"phase": "takeoff", "duration_s": 5.0, "channels": {c: {"lambda_max": None, "reason": "short"}
                                                             for c in S.CHANNELS}},
        {"phase": "hover", "duration_s": 10.0, "channels": {c: {"lambda_max": 9.0} for c in S.CHANNELS}},
    ], "pooled": {"takeoff": {c: cell(0.3) for c in S.CHANNELS},
                  "hover": {**{c: cell(0.7) for c in S.CHANNELS}, "yaw": cell(None)}}}]}
    (rec,) = S.flight_values(res)  # lambda_s is the default quantity
    assert rec["values"]["takeoff"]["x"] == 0.3 and rec["values"]["hover"]["x"] == 0.7
    assert rec["values"]["hover"]["yaw"] is None and "reference points" in rec["reasons"]["hover"]["yaw"]
    assert rec["values"]["landing"]["x"] is None and "landing" not in rec["reasons"]
    with pytest.raises(ValueError, match="quantity"):
        S.flight_values(res, quantity="lambda_q")


def test_our_mann_whitney_equals_scipys():
    """logcheck._ranktest.mann_whitney_u against scipy.stats.mannwhitneyu (two-sided, continuity corrected) on
    800 random pairs of samples: sizes 2-60, with and without ties, exact and asymptotic: equal to 1e-12."""
    from scipy.stats import mannwhitneyu, rankdata

    from logcheck._ranktest import mann_whitney_u, rank_average

    rng = np.random.default_rng(11)
    worst = 0.0
    for i in range(800):
        n1, n2 = rng.integers(2, 61, size=2)
        if i % 3 == 0:
            x, y = rng.integers(0, 6, n1).astype(float), rng.integers(0, 6, n2).astype(float)   # ties
        else:
            x, y = rng.standard_normal(n1), rng.standard_normal(n2) + rng.uniform(-1, 1)
        np.testing.assert_array_equal(rank_average(np.r_[x, y]), rankdata(np.r_[x, y]))
        ties = np.unique(np.r_[x, y]).size < n1 + n2
        methods = ["asymptotic"] if ties or n1 * n2 > 2500 else ["asymptotic", "exact"]
        for method in methods:
            ref = mannwhitneyu(x, y, alternative="two-sided", method=method)
            u, p, used = mann_whitney_u(x, y, method=method)
            assert used == method and u == ref.statistic
            worst = max(worst, abs(p - ref.pvalue))
    assert worst < 1e-12
    # the exact null distribution's extremes: 3 vs 3 fully separated is 2 / C(6, 3) = 0.1
    assert mann_whitney_u([4.0, 5.0, 6.0], [1.0, 2.0, 3.0], method="exact")[1] == pytest.approx(0.1, abs=1e-15)
