"""The interval's calibration: the score algebra against the estimator's own intervals, the conformal quantile.

:func:`logcheck.lyapunov.calibration.needed_scale` must agree with what
:func:`estimate_lle` reports: an interval covers a truth exactly when the
truth's needed scale is at most ``INTERVAL_SCALE``, and a truth placed on an
interval's end needs exactly that scale.  Checked on clean and noisy flows of
the catalogue dozen (both sides of the interval, the noise terms).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from logcheck.lyapunov import catalogue as C
from logcheck.lyapunov import estimate_lle
from logcheck.lyapunov.calibration import calibrate_interval, conformal_quantile, needed_scale
from logcheck.lyapunov.estimate import INTERVAL_SCALE


def _row(name, e, truth, n, noise):
    return {"system": name, "n": n, "noise": noise, "lambda": e.lambda_max, "truth": truth,
            "interval": e.parameters["interval"]}


@pytest.fixture(scope="module")
def estimates():
    out = []
    for name in ("Lorenz", "Rossler", "Halvorsen", "Arneodo"):
        st, dt = C.sample(C.DOZEN[name], 3000)
        for noise in (0.0, 0.05):
            x = C.add_noise(st[:, 0], noise, seed=3) if noise else st[:, 0]
            e = estimate_lle(x, dt, n_surrogates=0, n_boot=50, workers=1)
            assert e.ok, (name, noise, e.reason)
            out.append((name, noise, e))
    return out


def test_needed_scale_reproduces_the_reported_interval(estimates):
    noisy_seen = False
    for name, noise, e in estimates:
        iv = e.parameters["interval"]
        assert iv["scale"] == INTERVAL_SCALE
        noisy_seen |= iv["noise_level_rel"] > 0.02
        # a truth on either end of the reported interval needs exactly the calibrated scale
        for end in (e.ci_low, e.ci_high):
            assert needed_scale(_row(name, e, end, 3000, noise)) == pytest.approx(INTERVAL_SCALE, abs=1e-9), name
        # just outside needs more, just inside (between the ends and the variants' range) no more
        width = e.ci_high - e.ci_low
        assert needed_scale(_row(name, e, e.ci_high + 0.01 * width, 3000, noise)) > INTERVAL_SCALE
        assert needed_scale(_row(name, e, e.ci_low - 0.01 * width, 3000, noise)) > INTERVAL_SCALE
        assert needed_scale(_row(name, e, e.lambda_max, 3000, noise)) == 0.0
        truth = C.DOZEN_TRUTH[name][0]
        covers = e.ci_low <= truth <= e.ci_high
        assert (needed_scale(_row(name, e, truth, 3000, noise)) <= INTERVAL_SCALE + 1e-12) == covers
    assert noisy_seen  # the noise terms of the allowance were exercised


def test_conformal_quantile_is_the_rank_that_guarantees_the_level():
    s = np.arange(1.0, 10.0)  # nine scores
    assert conformal_quantile(s, 0.8) == 8.0  # ceil(10 * 0.8) = 8th smallest
    assert conformal_quantile(s[::-1], 0.5) == 5.0
    assert math.isinf(conformal_quantile(s, 0.95))  # the 10th of nine: no finite scale guarantees 95 %
    with pytest.raises(ValueError):
        conformal_quantile(s, 1.0)
    # exchangeable draws: a new score falls at or below the quantile of the others at least 80 % of the time
    rng = np.random.default_rng(11)
    hits = []
    for _ in range(4000):
        v = rng.lognormal(size=20)
        hits.append(v[-1] <= conformal_quantile(v[:-1], 0.8))
    assert 0.78 <= np.mean(hits) <= 0.86


def _synthetic_rows(rng, systems, cases_per_system, spread):
    rows = []
    for s in range(systems):
        bias = rng.normal(0, spread)
        for c in range(cases_per_system):
            lam = 1.0
            rows.append({"system": f"s{s}", "n": 5000 if c % 2 else 20000, "noise": 0.0 if c < 2 else 0.05,
                         "lambda": lam, "truth": lam * (1 + bias + rng.normal(0, 0.02)),
                         "interval": {"boot": [0.98, 1.02], "variant_range": [0.97, 1.03], "noise_level_rel": 0.05 if c >= 2 else 0.0,
                                      "lower_ratio": 0.4, "noise_coefficients": [1.0, 2.0]}})
    return rows


def test_calibration_covers_its_clean_cases_and_leaving_one_out_is_no_better():
    rng = np.random.default_rng(5)
    rows = _synthetic_rows(rng, 30, 4, 0.2)
    cal = calibrate_interval(rows, 0.8)
    assert cal.n_calibration == 60
    clean = [r for r in rows if r["noise"] == 0.0]
    covered = np.mean([needed_scale(r) <= cal.scale for r in clean])
    assert covered >= 0.8
    # the quantile is the smallest such scale: a little less uncovers a clean case
    assert np.mean([needed_scale(r) <= cal.scale * 0.999 for r in clean]) < covered
    # a wider spread of biases needs a wider allowance
    assert calibrate_interval(_synthetic_rows(np.random.default_rng(5), 30, 4, 0.4), 0.8).scale > cal.scale
    with pytest.raises(ValueError):
        calibrate_interval([r for r in rows if r["noise"] > 0])


def test_leaving_one_system_out_judges_it_by_the_others_only():
    # five systems, two clean cases each, needing scales 0.1 k and 0.1 k + 0.05 (system k = 0..4)
    rows = []
    for k in range(5):
        for extra, n in ((0.0, 5000), (0.05, 20000)):
            rows.append({"system": f"s{k}", "n": n, "noise": 0.0, "lambda": 1.0, "truth": 1.0 + 0.1 * k + extra,
                         "interval": {"boot": [1.0, 1.0], "variant_range": [1.0, 1.0], "noise_level_rel": 0.0,
                                      "lower_ratio": 0.4, "noise_coefficients": [1.0, 2.0]}})
    assert [round(needed_scale(r), 6) for r in rows[:4]] == [0.0, 0.05, 0.1, 0.15]
    cal = calibrate_interval(rows, 0.8)
    assert cal.scale == pytest.approx(0.4)  # the 9th smallest of ten: s4's first case
    assert cal.coverage == {(5000, 0.0): 1.0, (20000, 0.0): 0.8}
    # without s4 the quantile is the 8th of eight others (0.35): s4 is covered in neither case
    assert cal.coverage_loso == {(5000, 0.0): 0.8, (20000, 0.0): 0.8}


def test_cellwise_calibration_takes_the_largest_of_the_per_length_quantiles():
    # ten systems with one clean case at each of two lengths; the 20,000-sample cell needs twice the
    # allowance of the 5,000-sample one (a denser sampling that the pooled quantile under-covers)
    rows = []
    for k in range(10):
        for n, need in ((5000, 0.02 * (k + 1)), (20000, 0.04 * (k + 1))):
            rows.append({"system": f"s{k}", "n": n, "noise": 0.0, "lambda": 1.0, "truth": 1.0 + need,
                         "interval": {"boot": [1.0, 1.0], "variant_range": [1.0, 1.0], "noise_level_rel": 0.0,
                                      "lower_ratio": 0.4, "noise_coefficients": [1.0, 2.0]}})
    pooled = calibrate_interval(rows, 0.8)
    cellwise = calibrate_interval(rows, 0.8, cellwise=True)
    # pooled: the 17th smallest of 20 (0.28 in the 20,000 cell); per cell: the 9th of 10, 0.18 and 0.36
    assert pooled.scale == pytest.approx(0.28)
    assert cellwise.scale == pytest.approx(0.36)
    assert pooled.coverage[(20000, 0.0)] == pytest.approx(0.7)  # below the level in the denser cell
    assert min(cellwise.coverage.values()) >= 0.8
    # leaving a system out, its cell's quantile is the 8th smallest of the 9 others: 0.36 for s0-s7, which it
    # covers, and 0.32 for s8 and s9 (needing 0.36 and 0.40), which it does not
    assert cellwise.coverage_loso[(20000, 0.0)] == pytest.approx(0.8)
