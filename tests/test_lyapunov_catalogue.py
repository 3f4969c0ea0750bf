"""The estimator on the representative dozen of the catalogue: errors, interval coverage, refusals.

The dozen's equations are written out in :mod:`logcheck.lyapunov.catalogue` (no dysts needed) and
their truths come from logcheck's Benettin/QR runs, cached by ``benchmarks/bench_catalogue.py``.
Tolerances are those measured at N = 5,000 (see ``docs/lyapunov.md``): clean, median |error|
12 %, every interval covering its truth, Thomas refused (no linear region); 5 % white noise
(seeds 7, 8), median 12 % and 20 %, at least 11 of 12 intervals covering.
The bounds below leave room for another noise draw.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from logcheck.lyapunov import catalogue as C
from logcheck.lyapunov import estimate_lle
from logcheck.lyapunov.spectrum import lyapunov_spectrum_map
from logcheck.lyapunov.systems import REFERENCE

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def dozen():
    return {n: C.sample(f, 5000) for n, f in C.DOZEN.items()}


def _run(dozen, level, seed):
    rows = []
    for name, (st, dt) in dozen.items():
        x = C.add_noise(st[:, 0], level, seed=seed) if level else st[:, 0]
        e = estimate_lle(x, dt, n_surrogates=0, n_boot=100, workers=1)
        truth = C.DOZEN_TRUTH[name][0]
        rows.append((name, e, truth))
    return rows


def _summary(rows):
    ok = [(n, e, t) for n, e, t in rows if e.ok]
    err = np.array([abs(e.lambda_max / t - 1) for _, e, t in ok])
    cover = np.mean([e.ci_low <= t <= e.ci_high for _, e, t in ok])
    return float(np.median(err)), float(cover), len(rows) - len(ok), err


def test_dozen_truths_agree_with_published_values_and_the_cache():
    # Lorenz 0.9056 (Sprott 2003) and Rossler 0.0714 (0.2/0.2/5.7) within two standard errors
    lam, se = C.DOZEN_TRUTH["Lorenz"]
    assert abs(lam - REFERENCE["lorenz"]) < 2 * se + 1e-3
    lam, se = C.DOZEN_TRUTH["Rossler"]
    assert abs(lam - 0.0714) < 2 * se
    cache = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "catalogue_truths.json"
    if cache.is_file():
        systems = json.loads(cache.read_text())["systems"]
        for name, (lam, _) in C.DOZEN_TRUTH.items():
            assert systems[name]["lambda"] == pytest.approx(lam, rel=1e-4), name


def test_dozen_clean(dozen):
    rows = _run(dozen, 0.0, 0)
    med, cover, refused, err = _summary(rows)
    assert refused <= 1
    assert med <= 0.15, err
    assert cover >= 0.8, [(n, e.ci_low, e.ci_high, t) for n, e, t in rows]
    assert np.sum(err <= 0.25) >= 9


@pytest.mark.parametrize("seed", [7, 8])
def test_dozen_with_5_percent_noise(dozen, seed):
    rows = _run(dozen, 0.05, seed)
    med, cover, refused, err = _summary(rows)
    assert refused <= 2
    assert med <= 0.25, err
    assert cover >= 0.8, [(n, e.ci_low, e.ci_high, t) for n, e, t in rows]
    for _, e, _ in rows:
        if e.ok:
            # the interval carries the method's uncertainty, not only the bootstrap's
            assert e.ci_low <= e.ci_boot_low and e.ci_high >= e.ci_boot_high
            assert math.isfinite(e.parameters["noise_level_rel"])


def test_small_exponent_beside_fast_expansion_gets_the_finite_time_warning():
    # Dequan Li: the divergence curve saturates within about one fast period, while the asymptotic
    # exponent is small: 0.05 +- 0.11 per time unit by a 1,000-period Benettin/QR run (the
    # benchmark's cache), so at most 0.27 at two standard errors, against a local rate near 3.8
    def dequan_li(t, s, a=40.0, c=1.833, d=0.16, eps=0.65, k=55.0, f=20.0):
        x, y, z = s
        return [a * (y - x) + d * x * z, k * x + f * y - x * z, c * z + x * y - eps * x * x]

    flow = C.Flow("DequanLi", dequan_li, (-11.3957, -104.1261, 202.4617), 0.083806)  # dysts 0.96
    st, dt = C.sample(flow, 5000)
    e = estimate_lle(st[:, 0], dt, n_surrogates=0, n_boot=0, sensitivity=False)
    assert e.ok and e.lambda_max > 5 * 0.27
    assert any(w.startswith("finite-time rate") for w in e.warnings), e.warnings
    # and a flow whose fit window spans its slow scales does not get it
    st, dt = C.sample(C.DOZEN["Rossler"], 5000)
    e = estimate_lle(st[:, 0], dt, n_surrogates=0, n_boot=0, sensitivity=False)
    assert not any(w.startswith("finite-time rate") for w in e.warnings), e.warnings


def test_piecewise_linear_map_recognised_at_automatic_settings():
    x = C.lozi(5000)
    res = lyapunov_spectrum_map(
        lambda v, p: np.array([1.0 - 1.7 * abs(v[0]) + v[1], 0.5 * v[0]]),
        lambda v, p: np.array([[-1.7 * np.sign(v[0]), 1.0], [0.5, 0.0]]),
        [0.1, 0.1], 20000,
    )
    truth = float(res.exponents[0])
    assert truth == pytest.approx(0.4703, abs=0.005)  # Sprott (2003)
    e = estimate_lle(x, 1.0, n_surrogates=0, n_boot=100)
    assert e.ok, e.reason
    assert e.lag == 1 and e.embedding_dimension == 2
    assert e.lambda_max == pytest.approx(truth, rel=0.05)
    assert e.ci_low <= truth <= e.ci_high
