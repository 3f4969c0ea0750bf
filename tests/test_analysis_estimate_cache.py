"""The per-phase estimates an analysis keeps in the result cache (logcheck.analysis.estimate_cache)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import synthetic_flight

from logcheck.analysis import AnalysisOptions, analyze_flight
from logcheck.analysis.estimate_cache import KIND, estimate_key
from logcheck.cache import ResultCache, check_entry

KW = dict(cable_density_g_cm3=0.92, model=False, n_surrogates=4, n_boot=10, linear_region_min_samples=300,
          local_surrogates=4)


def _numbers(res) -> dict:
    """The results document without what depends on the run (times, versions, the cache's own counter)."""
    def strip(o):
        if isinstance(o, dict):
            return {k: strip(v) for k, v in o.items() if k not in ("timings", "elapsed_s", "seconds", "versions")}
        if isinstance(o, list):
            return [strip(v) for v in o]
        return o

    return strip(res.to_dict())


def _estimate_tasks(res) -> list[str]:
    return [k for k in res.timings["tasks_cpu_s"] if k.startswith("f")]  # f<flight>/p<phase>/<name>/<channel>


@pytest.fixture(scope="module")
def flight():
    return synthetic_flight(hover_s=60.0)


def test_estimates_are_taken_from_the_cache_and_change_nothing(flight, tmp_path):
    plain = analyze_flight(flight, AnalysisOptions(**KW))
    cache = ResultCache(tmp_path / "c")
    first = analyze_flight(flight, AnalysisOptions(jobs=2, **KW), cache=cache)  # deferred surrogates, then stored
    n = len(_estimate_tasks(first))
    assert n >= 6 and first.timings["estimates_cached"] == 0
    assert len(list((tmp_path / "c").glob("results/*/*.json"))) == n
    second = analyze_flight(flight, AnalysisOptions(**KW), cache=cache)
    assert second.timings["estimates_cached"] == n
    assert _numbers(first) == _numbers(plain) == _numbers(second)
    assert any(c.estimate is not None and c.estimate.ok and c.estimate.times.size > 10
               for c in second.phase(0, "hover").channels.values())  # the curves come back for the report
    # other local-stability settings (what compare's shared choice changes) keep the per-phase estimates ...
    third = analyze_flight(flight, AnalysisOptions(**dict(KW, local_surrogates=9)), cache=cache)
    assert third.timings["estimates_cached"] == n
    assert _numbers(third) == _numbers(analyze_flight(flight, AnalysisOptions(**dict(KW, local_surrogates=9))))
    # ... an estimator setting of their own does not
    fourth = analyze_flight(flight, AnalysisOptions(**dict(KW, n_boot=12)), cache=cache)
    assert fourth.timings["estimates_cached"] == 0


def test_a_damaged_estimate_entry_is_recomputed(flight, tmp_path):
    cache = ResultCache(tmp_path / "c")
    first = analyze_flight(flight, AnalysisOptions(**KW), cache=cache)
    n = len(_estimate_tasks(first))
    entry = sorted((tmp_path / "c").glob("results/*/*.json"))[0]
    entry.write_text(entry.read_text().replace('"lambda_max"', '"lambda_mux"', 1).replace('"reason"', '"raison"', 1))
    again = ResultCache(tmp_path / "c")
    second = analyze_flight(flight, AnalysisOptions(**KW), cache=again)
    assert second.timings["estimates_cached"] == n - 1 and again.corrupt == 1
    assert _numbers(second) == _numbers(first)


def test_the_key_is_the_series_the_step_and_the_arguments():
    rng = np.random.default_rng(0)
    x = rng.normal(size=500)
    kw = dict(lag=None, m=None, n_surrogates=19, n_boot=200, seed=7, workers=-1)
    k = estimate_key(x, 0.02, kw, versions={"v": "1"})
    assert k == estimate_key(x.copy(), 0.02, dict(kw, workers=1), versions={"v": "1"})  # threads change nothing
    y = x.copy()
    y[123] = np.nextafter(y[123], np.inf)
    others = [estimate_key(y, 0.02, kw, versions={"v": "1"}), estimate_key(x, 0.02 * (1 + 1e-15), kw, versions={"v": "1"}),
              estimate_key(x, 0.02, dict(kw, seed=8), versions={"v": "1"}), estimate_key(x, 0.02, kw, versions={"v": "2"}),
              estimate_key(x[:-1], 0.02, kw, versions={"v": "1"})]
    assert len({k, *others}) == 6


def test_estimate_entries_are_checked_when_read():
    ok = {"estimate": {"lambda_max": 0.5, "times": [0.0, 0.1], "divergence": [0.0, None], "pairs": [3, 3],
                       "surrogate_lambdas": []}, "seconds": 0.2}
    assert check_entry(KIND, ok) is None
    assert check_entry(KIND, {"reason": "no linear region", "seconds": 0.1}) is None
    assert check_entry(KIND, {"reason": 3, "seconds": 0.1})
    assert check_entry(KIND, dict(ok, reason="both"))
    assert check_entry(KIND, {"estimate": dict(ok["estimate"], times="0 0.1"), "seconds": 0.2})
    assert check_entry(KIND, {"estimate": ok["estimate"]})


def test_refusals_are_kept_as_refusals(tmp_path):
    from logcheck.analysis.estimate_cache import EstimateCache

    tasks = [("f0/p1/hover/roll", np.arange(600.0), 0.1, {"seed": 1}), ("f0/p1/hover/yaw", np.ones(600), 0.1, {"seed": 2})]
    writer = EstimateCache(ResultCache(tmp_path))
    writer.split(tasks)  # both missing: left to run
    writer.store({"f0/p1/hover/roll": "no estimate: not finite"}, {"f0/p1/hover/roll": 0.5})
    reader = EstimateCache(ResultCache(tmp_path))
    todo, found = reader.split(tasks)
    assert found == {"f0/p1/hover/roll": ("no estimate: not finite", 0.5)} and reader.hits == 1
    assert [t[0] for t in todo] == ["f0/p1/hover/yaw"]  # no result was given for it: nothing stored
