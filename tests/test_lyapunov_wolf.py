"""Wolf's fixed-evolution-time estimator (``logcheck.lyapunov.wolf``): known maps and flows, the
consensus and its interval on the catalogue dozen, the bookkeeping, refusals and the CLI's ``--wolf``.

Tolerances are those measured (2026-12-18): Henon 0.414 against 0.419, logistic 0.677 against
ln 2 (N = 5,000); on the dozen at N = 5,000 the median |error| was 8.7 % clean and 9.9 % with
5 % white noise (seed 7), none refused. The bounds leave room for another platform's rounding.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from logcheck.cli import main
from logcheck.lyapunov import catalogue as C
from logcheck.lyapunov import estimate_lle
from logcheck.lyapunov.systems import henon, logistic
from logcheck.lyapunov.wolf import INTERVAL_FACTOR, wolf_consensus, wolf_estimate, wolf_lle


@pytest.mark.parametrize("name, series, truth", [("henon", henon(5000), 0.41922), ("logistic", logistic(5000), math.log(2))])
def test_maps_within_five_percent(name, series, truth):
    w = wolf_estimate(series, 1.0)
    assert w.ok and w.lag == 1 and w.embedding_dimension == 2
    assert abs(w.lambda_max / truth - 1) < 0.05, (name, w.lambda_max)
    assert w.ci_low < truth < w.ci_high
    # three replacement distances for each distinct evolution time (a short mean period rounds some together)
    assert len(w.run_exponents) == 3 * len(w.parameters["evolve_samples"]) >= 6
    assert min(w.run_exponents) <= w.lambda_max <= max(w.run_exponents)


def test_one_run_is_the_sum_of_its_log_ratios_and_is_deterministic():
    x = henon(4000)
    r = wolf_lle(x, 0.5, lag=1, m=2, theiler=4, evolve=2, eps_max_frac=0.15)
    assert r.replacements > 10 and r.log_ratios.size > 1000
    assert r.time_followed == pytest.approx(r.log_ratios.size * 2 * 0.5)
    assert r.lambda_max == pytest.approx(r.log_ratios.sum() / r.time_followed)
    again = wolf_lle(x, 0.5, lag=1, m=2, theiler=4, evolve=2, eps_max_frac=0.15)
    assert again.lambda_max == r.lambda_max and np.array_equal(again.log_ratios, r.log_ratios)
    # per unit time: half the sampling interval doubles the exponent
    assert wolf_lle(x, 0.25, lag=1, m=2, theiler=4, evolve=2).lambda_max == pytest.approx(2 * wolf_lle(x, 0.5, lag=1, m=2, theiler=4, evolve=2).lambda_max)


def test_consensus_is_the_median_of_its_grid():
    x = henon(3000)
    res = wolf_consensus(x, 1.0, lag=1, m=2, theiler=4)
    lams = sorted(r.lambda_max for r in res.runs)
    assert len(lams) == 9 and res.lambda_max == pytest.approx(lams[4])
    assert res.spread == (lams[0], lams[-1])


def test_bad_arguments_and_refusals():
    with pytest.raises(ValueError):
        wolf_lle(henon(600), 1.0, lag=1, m=2, theiler=4, evolve=0)
    with pytest.raises(ValueError):
        wolf_consensus(np.r_[np.ones(50), np.nan, np.ones(49)], 1.0, lag=1, m=2, theiler=1)
    w = wolf_estimate(np.ones(2000), 1.0)
    assert not w.ok and w.reason
    w = wolf_estimate(np.ones((2000, 3)), 1.0)
    assert not w.ok and "scalar" in w.reason
    assert json.loads(json.dumps(w.to_dict()))["lambda_max"] is None


@pytest.mark.slow
def test_dozen_errors_and_interval():
    rows = {}
    for level in (0.0, 0.05):
        errs, covers = [], []
        for name, f in C.DOZEN.items():
            st, dt = C.sample(f, 5000)
            x = C.add_noise(st[:, 0], level, seed=7) if level else st[:, 0]
            est = estimate_lle(x, dt, n_surrogates=0, n_boot=0, sensitivity=False, workers=1)
            w = wolf_estimate(x, dt, est=est)
            truth = C.DOZEN_TRUTH[name][0]
            assert w.ok, (name, w.reason)
            assert (w.lag, w.embedding_dimension, w.theiler_window) == (est.lag, est.embedding_dimension,
                                                                         est.theiler_window)
            errs.append(abs(w.lambda_max / truth - 1))
            covers.append(w.ci_low <= truth <= w.ci_high)
        rows[level] = (float(np.median(errs)), float(np.mean(covers)), max(errs))
    assert rows[0.0][0] < 0.15 and rows[0.05][0] < 0.15, rows
    assert rows[0.0][1] >= 0.75 and rows[0.05][1] >= 0.75, rows  # the interval: the runs' range widened
    assert INTERVAL_FACTOR > 1


@pytest.mark.slow
def test_lower_tail_surrogate_test_tells_a_flow_from_noise():
    # chaos shows as an exponent below its IAAFT surrogates' (docs/lyapunov.md): Lorenz below all 19,
    # white noise among them
    st, dt = C.sample(C.DOZEN["Lorenz"], 5000)
    w = wolf_estimate(st[:, 0], dt, n_surrogates=19, seed=3)
    assert w.surrogate_p == pytest.approx(0.05) and w.surrogate_significant
    assert len(w.surrogate_lambdas) == 19 and min(w.surrogate_lambdas) > w.lambda_max
    assert w.parameters["surrogate_tail"] == "lower"
    noise = np.random.default_rng(11).standard_normal(3000)
    wn = wolf_estimate(noise, 1.0, n_surrogates=19, seed=3)
    assert wn.ok and wn.surrogate_p > 0.05 and wn.surrogate_significant is False
    # the same seed gives the same surrogates and p
    assert wolf_estimate(noise, 1.0, n_surrogates=19, seed=3).surrogate_lambdas == wn.surrogate_lambdas
    assert wolf_estimate(noise, 1.0).surrogate_significant is None  # none run


def test_cli_wolf_adds_its_estimate(tmp_path, capsys):
    x = henon(3000)
    p = tmp_path / "h.csv"
    np.savetxt(p, np.c_[np.arange(x.size), x], delimiter=",", header="t,x", comments="")
    code = main(["lyapunov", str(p), "--column", "x", "--dt", "1", "--json", "--surrogates", "0", "--boot", "20",
                 "--wolf"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    w = d["wolf"]
    assert w["method"] == "wolf consensus" and abs(w["lambda_max"] / 0.41922 - 1) < 0.05
    assert (w["lag"], w["embedding_dimension"], w["theiler_window"]) == (d["lag"], d["embedding_dimension"],
                                                                         d["theiler_window"])
    assert w["rosenstein_lambda_max"] == pytest.approx(d["lambda_max"])
    assert w["surrogate_p"] is None and w["surrogate_lambdas"] == []  # --surrogates 0
    code = main(["lyapunov", str(p), "--column", "x", "--dt", "1", "--surrogates", "0", "--boot", "20", "--wolf"])
    out, _ = capsys.readouterr()
    assert code == 0 and any(line.startswith("wolf ") for line in out.splitlines())
    code = main(["lyapunov", str(p), "--column", "x", "--dt", "1", "--json", "--surrogates", "0", "--boot", "20"])
    out, _ = capsys.readouterr()
    assert code == 0 and "wolf" not in json.loads(out)  # only when asked for
