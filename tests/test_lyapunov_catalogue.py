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


def _spiral(t, s):
    # x' = A x with A = [[0.1, -1], [1, 0.1]]: every tangent grows at exactly 0.1 per time unit
    x, y = s
    return [0.1 * x - y, x + 0.1 * y]


def test_ensemble_truth_of_a_linear_spiral_is_its_real_part():
    flow = C.Flow("spiral", _spiral, (1.0, 0.0), 2 * math.pi)
    tr = C.benettin_truth_ensemble(flow, n_traj=8, periods=20, transient_periods=2, steps_per_period=100)
    assert tr is not None and tr["lambda"] == pytest.approx(0.1, rel=1e-6)
    assert tr["stderr"] < 1e-6


def test_ensemble_truth_refuses_a_field_that_takes_no_batch():
    def scalar_only(t, s):
        return [float(s[1]), -float(s[0])]  # float() of an array of states fails

    assert C.benettin_truth_ensemble(C.Flow("osc", scalar_only, (1.0, 0.0), 6.3), n_traj=4, periods=5) is None


def test_ensemble_truth_of_lorenz_matches_the_published_value():
    # Sprott (2003): 0.9056; 256 trajectories of 200 periods give a standard error near 0.25 %
    tr = C.benettin_truth_ensemble(C.DOZEN["Lorenz"])
    assert tr["rel_stderr"] < 0.01
    assert abs(tr["lambda"] - REFERENCE["lorenz"]) < 3 * tr["stderr"] + 0.002  # beta is 2.667 here, not 8/3


def test_ensemble_truth_follows_the_forcing_of_a_forced_flow():
    # x' = -x + cos(t) y, y' = -y: the tangent decays at exactly -1 whatever the forcing; a field
    # evaluated at a frozen time would still give -1, so check the states against the exact
    # solution y = y0 exp(-t) and x driven through cos(t)
    def forced(t, s):
        x, y = s
        return [np.cos(t) - x, -2.0 * y]

    flow = C.Flow("forced", forced, (0.0, 1.0), 2 * math.pi)
    tr = C.benettin_truth_ensemble(flow, n_traj=4, periods=10, transient_periods=1, steps_per_period=200)
    assert tr["lambda"] == pytest.approx(-1.0, rel=1e-5)
    F = C._batch_field(flow, 2)
    X = np.array([[0.5, 1.0]])
    assert F(math.pi, X)[0] == pytest.approx([math.cos(math.pi) - 0.5, -2.0])


def _bistable(t, s):
    # r' = r (r - 1)(2 - r), theta' = 1: a stable focus at r = 0 (both exponents -2), an unstable
    # cycle at r = 1 and a stable limit cycle at r = 2 (largest exponent 0, along the flow)
    x, y = s
    r = np.sqrt(x * x + y * y)
    g = (r - 1.0) * (2.0 - r)
    return [g * x - y, g * y + x]


def test_ensemble_truth_started_on_the_trajectory_is_that_of_the_attractor_the_series_lies_on():
    # The initial condition lies just outside the unstable cycle: its own trajectory (and so a sampled
    # series) goes to the limit cycle, while a cloud of perturbed starts splits between the two attractors.
    flow = C.Flow("bistable", _bistable, (1.0002, 0.0), 2 * math.pi)
    kw = dict(n_traj=16, periods=20, transient_periods=3, steps_per_period=100)
    on = C.benettin_truth_ensemble(flow, start="trajectory", **kw)
    assert abs(on["lambda"]) < 0.02 and on["start"] == "trajectory"
    mixed = C.benettin_truth_ensemble(flow, **kw)  # the default: a cloud around the initial condition
    assert mixed["start"] == "perturbed"
    assert mixed["lambda"] < -0.3  # part of the cloud went to the focus (exponent -2)
    st, _ = C.sample(flow, 300)
    assert np.allclose(np.hypot(st[:, 0], st[:, 1]), 2.0, atol=1e-3)  # the series is on the limit cycle
    with pytest.raises(ValueError):
        C.benettin_truth_ensemble(flow, start="nowhere", **kw)


def test_dysts_loader_can_be_called_again_after_registering_its_gluonts_stand_in(monkeypatch):
    # The stand-in module the loader registers for a missing gluonts has no __spec__, and
    # importlib.util.find_spec raises ValueError for such a module: a second call (a benchmark
    # worker loading its flows one at a time) failed with that error instead of loading or
    # saying that dysts is missing.
    import sys
    import types

    monkeypatch.setitem(sys.modules, "gluonts", types.ModuleType("gluonts"))
    monkeypatch.setitem(sys.modules, "gluonts.dataset", types.ModuleType("gluonts.dataset"))
    monkeypatch.setitem(sys.modules, "gluonts.dataset.arrow", types.ModuleType("gluonts.dataset.arrow"))
    try:
        flows = C.dysts_flows(["Lorenz"])
    except ImportError:
        return  # dysts itself is not installed (it is only in the bench extra): nothing more to load
    assert set(flows) == {"Lorenz"}
    assert flows["Lorenz"].rhs(0.0, [1.0, 1.0, 1.0])[0] == pytest.approx(0.0)
