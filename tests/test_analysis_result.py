"""The typed analysis result: results.json read back into typed objects gives the same document, on the
committed sample report and on real ArduPilot logs; the pieces are the types the docs name."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import real_log
from logcheck.analysis import AnalysisOptions, AnalysisResult, analyze_log
from logcheck.analysis.result import ChannelComparison, ChannelResult, FlightResult, ModelPrediction, PhaseResult, Summary
from logcheck.errors import LogcheckError
from logcheck.lyapunov import LyapunovEstimate, estimate_lle
from logcheck.lyapunov.systems import logistic

COMMITTED = Path(__file__).resolve().parents[1] / "reports" / "sim_d092_s1" / "results.json"
FAST = dict(n_surrogates=4, n_boot=20, local_surrogates=4, jobs=1)


def _same_document(a: dict, b: dict) -> bool:
    """Equal including the order of every object's keys (what a byte comparison of the files sees)."""
    return json.dumps(a, allow_nan=False) == json.dumps(b, allow_nan=False)


def test_committed_results_round_trip_through_the_types():
    if not COMMITTED.is_file():
        pytest.skip("the committed sample report is absent")
    d = json.loads(COMMITTED.read_text())
    res = AnalysisResult.from_dict(d)
    assert _same_document(res.to_dict(), d)
    assert isinstance(res.summary, Summary) and res.summary.n_flights == len(res.flights) == 1
    f = res.flights[0]
    assert isinstance(f, FlightResult) and all(isinstance(p, PhaseResult) for p in f.phases)
    hover = res.phase(0, "hover")
    assert hover.analysed and set(hover.channels) >= {"x", "y", "z", "roll", "pitch", "yaw"}
    roll = hover.channels["roll"]
    assert isinstance(roll, ChannelResult) and isinstance(roll.estimate, LyapunovEstimate)
    assert roll.estimate.lambda_max == roll.lambda_max and roll.estimate.lag >= 1
    assert len(roll.estimate.times) == len(roll.estimate.divergence) > 10
    assert roll.local["lambda_s"] == d["flights"][0]["phases"][hover.index]["channels"]["roll"]["lambda_s"]
    assert isinstance(hover.model, ModelPrediction) and isinstance(hover.comparison["roll"], ChannelComparison)
    # a channel the per-phase estimate does not cover has only its local-stability cell
    vx = hover.channels["vx"]
    assert vx.preprocessing is None and vx.estimate is None and vx.local["lambda_s"] is not None
    assert "six channels" in vx.reason


@pytest.mark.parametrize("name", ["ac31_apm2_quad_fence_rtl_crash.log",
                                  "ac357_pixhawk_quad_auto_missions_2018-09-17.tlog",
                                  "ac301_apm2_quad_underpowered_nogps.log"])
def test_real_log_results_round_trip(name, tmp_path):
    res = analyze_log(real_log(name), AnalysisOptions(**FAST))
    d = res.to_dict()
    back = AnalysisResult.from_dict(json.loads(json.dumps(d)))
    assert _same_document(back.to_dict(), d)
    cells = [c for f in res.flights for p in f.phases if p.analysed for c in p.channels.values()]
    assert cells, "a real flight has analysed phases"
    for c in cells:  # every cell has a value or says why not
        assert c.lambda_max is not None or c.reason
        if c.estimate is not None and c.lambda_max is not None:
            assert c.estimate.lambda_max == pytest.approx(c.lambda_max)
    pooled = [c for p in res.pooled.values() for c in p.values()]
    assert any(c["lambda_s"] is not None for c in pooled), "the pooled cells give real flights their numbers"
    if name.startswith("ac301_apm2_quad"):  # its long hover is the one that gets per-phase estimates
        assert any(c.estimate is not None for c in cells)


def test_wrong_schema_is_refused_in_one_line():
    with pytest.raises(LogcheckError, match=r"schema 'logcheck.analysis/1' is not logcheck.analysis/2"):
        AnalysisResult.from_dict({"schema": "logcheck.analysis/1"})
    with pytest.raises(LogcheckError, match="schema"):
        AnalysisResult.from_dict(["not", "a", "document"])
    with pytest.raises(LogcheckError, match="no flights"):
        d = json.loads(COMMITTED.read_text()) if COMMITTED.is_file() else pytest.skip("no committed report")
        del d["flights"]
        AnalysisResult.from_dict(d)


def test_a_damaged_document_is_refused_in_one_line():
    if not COMMITTED.is_file():
        pytest.skip("the committed sample report is absent")
    d = json.loads(COMMITTED.read_text())
    del d["flights"][0]["phases"][0]["start_s"]
    with pytest.raises(LogcheckError, match=r"^results: not a logcheck.analysis/2 document \(KeyError: 'start_s'\)$"):
        AnalysisResult.from_dict(d)
    d = json.loads(COMMITTED.read_text())
    d["flights"][0]["phases"][1]["channels"] = ["not", "a", "mapping"]
    with pytest.raises(LogcheckError, match="not a logcheck.analysis/2 document"):
        AnalysisResult.from_dict(d)


def test_estimate_round_trips_through_its_dict():
    x = logistic(3000)
    est = estimate_lle(x, 1.0, n_surrogates=4, n_boot=30, seed=1)
    assert est.ok
    d = est.to_dict(curves=False, versions=False)
    back = LyapunovEstimate.from_dict(d, times=est.times, divergence=est.divergence, pairs=est.pairs)
    assert back.to_dict(curves=True, versions=False) == est.to_dict(curves=True, versions=False)
    assert isinstance(back.fit_range, tuple) and back.lambda_max == est.lambda_max
    refused = LyapunovEstimate.from_dict({"lambda_max": None, "reason": "series too short", "n": 12})
    assert math.isnan(refused.lambda_max) and not refused.ok and refused.n == 12
    assert np.asarray(LyapunovEstimate.from_dict({}, times=[0.0, None]).times).tolist()[0] == 0.0


def test_channel_reprs_are_short_and_say_what_is_missing():
    c = ChannelResult(unit="m", reason="series too short: 39 samples < min_n=300", preprocessing="detrend")
    assert "no value" in repr(c) and "too short" in repr(c) and len(repr(c)) < 200
    assert c.to_dict()["reason"].startswith("series too short")
