"""Local stability in the analysis: pooled cells per log and flight, shared parameters, the contract of results.json.

The real-log test is the issue's acceptance test: on every real ArduPilot log with a flight, every
(phase type, channel) cell with data gets lambda_S with a CI in the pooled per-log entry.  What each
log gives is listed at the end of the run.
"""

from __future__ import annotations

import json
import math

import pytest

from conftest import REPORT_LINES, SAMPLE_LOGS, real_log_paths
from logcheck.analysis import AnalysisOptions, analyze_log
from logcheck.vocabulary import ALL_CHANNELS, ANALYSED_PHASES, CHANNELS

CONTRACT = ("lambda_max", "lambda_s", "lambda_s_ci", "lambda_l", "lambda_l_ci", "horizon_s_s", "horizon_l_s",
            "n_segments", "n_reference_points", "source", "rate_hz", "surrogate_p", "parameters_shared")
#: Lighter than the defaults (same estimator): the per-flight and per-phase cells are checked, not p-values.
OPTS = dict(cable_density_g_cm3=0.92, model=False, n_boot=100, n_surrogates=5, local_surrogates=19)


def _check_cell(c: dict, where: str) -> None:
    for k in CONTRACT:
        assert k in c, (where, k)
    if c["lambda_s"] is not None:
        assert math.isfinite(c["lambda_s"])
        lo, hi = c["lambda_s_ci"]
        assert lo <= hi, where
        assert c["horizon_s_s"][0] == 0 and c["horizon_s_s"][1] > 0
        assert c["horizon_l_s"][0] > c["horizon_s_s"][1] - 1e-9
        assert c["n_reference_points"] >= c["min_reference_points"]
        assert 0 < c["surrogate_p"] <= 1 and c["rate_hz"] > 0 and c["source"]
    else:
        assert c.get("reason_s"), where


def _analysed_real_logs():
    out = []
    for p in real_log_paths():
        res = analyze_log(p, AnalysisOptions(**OPTS)).to_dict()
        out.append((p, res))
    return out


@pytest.fixture(scope="module")
def real_results():
    if not real_log_paths():
        pytest.skip("../shared/real_logs is absent: the real-log tests need ../shared beside the checkout")
    return _analysed_real_logs()


@pytest.mark.slow
def test_every_real_log_with_data_gets_a_short_horizon_exponent_in_every_cell(real_results):
    checked = 0
    for path, d in real_results:
        json.dumps(d, allow_nan=False)
        if not d["flights"]:
            REPORT_LINES.append(f"{path.name}: no flight")
            continue
        present = {p["phase"] for f in d["flights"] for p in f["phases"] if p["phase"] in ANALYSED_PHASES}
        assert set(d["pooled"]) == present, path.name
        missing = []
        for ph, chans in d["pooled"].items():
            assert set(chans) == set(ALL_CHANNELS)
            for ch, c in chans.items():
                _check_cell(c, f"{path.name} {ph} {ch}")
                if c["n_segments"] and (c["lambda_s"] is None or c["lambda_s_ci"] is None):
                    missing.append(f"{ph}/{ch}: {c['reason_s']}")
        cells = d["summary"]["cells"]
        REPORT_LINES.append(
            f"{path.name}: {cells['with_lambda_s']}/{cells['total']} pooled cells with lambda_S "
            f"({cells['with_ci']} with CI, {cells['significant']} significant after FDR, "
            f"{cells['no_data']} without data); lambda_L in {cells['with_lambda_l']}, lambda_max in "
            f"{cells['with_lambda_max']}")
        assert not missing, (path.name, missing)
        checked += 1
    assert checked >= 5


def test_real_log_cells_are_consistent_across_scopes(real_results):
    for path, d in real_results:
        for f in d["flights"]:
            for ph, chans in (f.get("pooled") or {}).items():
                for ch, c in chans.items():
                    _check_cell(c, f"{path.name} flight {f['index']} {ph} {ch}")
            if len(d["flights"]) == 1:
                # one flight: its pooled cells are the log's
                for ph, chans in (f.get("pooled") or {}).items():
                    for ch, c in chans.items():
                        assert c["lambda_s"] == d["pooled"][ph][ch]["lambda_s"]
        # every estimate in one log shares its (phase, channel) parameters
        for ph, chans in d["pooled"].items():
            for ch, c in chans.items():
                if c["lambda_s"] is not None:
                    assert c["estimator"] == d["estimator_config"][ph][ch]


def test_position_falls_back_to_gps_where_the_navigation_position_is_absent(real_results):
    # ArduCopter 3.1.3 writes NTUN only in LOITER: the takeoff's x, y come from GPS
    d = next((d for p, d in real_results if p.name.startswith("ac313_")), None)
    if d is None:
        pytest.skip("the 3.1.3 log is not among the real logs")
    assert d["pooled"]["takeoff"]["x"]["source"] == "GPS.Lat/Lng"
    assert d["pooled"]["hover"]["x"]["source"].startswith("NTUN")
    assert d["pooled"]["hover"]["p"]["source"].startswith("IMU") and d["pooled"]["hover"]["p"]["rate_hz"] > 40


SAMPLES = sorted(p.name for p in SAMPLE_LOGS.iterdir() if p.suffix in (".bin", ".tlog"))


@pytest.mark.parametrize("name", SAMPLES)
def test_sample_logs_fill_all_eighteen_cells(name):
    # lambda_S and its interval do not depend on the surrogate tests: none here, to keep 12 logs quick
    d = analyze_log(SAMPLE_LOGS / name, AnalysisOptions(**dict(OPTS, local_surrogates=0, n_surrogates=0,
                                                                n_boot=50))).to_dict()
    for ph in ANALYSED_PHASES:
        for ch in CHANNELS:
            c = d["pooled"][ph][ch]
            assert c["lambda_s"] is not None and c["lambda_s_ci"] is not None, (ph, ch, c.get("reason_s"))
            assert c["lambda_s_ci"][0] <= c["lambda_s_ci"][1] and c["source"] and c["n_segments"] >= 1


@pytest.mark.slow
def test_estimator_config_from_results_json_reproduces_the_run(tmp_path):
    log = SAMPLE_LOGS / "sim_d138_s1.bin"
    first = analyze_log(log, AnalysisOptions(**OPTS)).to_dict()
    saved = tmp_path / "results.json"
    saved.write_text(json.dumps(first))
    again = analyze_log(log, AnalysisOptions(**OPTS, estimator_config=str(saved))).to_dict()
    assert again["estimator_config"] == first["estimator_config"]
    for ph, chans in first["pooled"].items():
        for ch, c in chans.items():
            g = again["pooled"][ph][ch]
            assert g["lambda_s"] == c["lambda_s"] and g["lambda_s_ci"] == c["lambda_s_ci"]
            assert g["parameters_shared"] is True and c["parameters_shared"] is False


def test_estimator_config_toml_errors_name_the_file_and_cell(tmp_path):
    from logcheck.errors import LogcheckError
    from logcheck.stability import read_estimator_config

    bad = tmp_path / "est.toml"
    bad.write_text("[hover.roll]\ndt = 0.1\nlag = 0\nm = 3\ntheiler = 2\nperiod_s = 1.0\n"
                   "horizon_s = [0, 1.0]\nhorizon_l = [2.0, 5.0]\n")
    with pytest.raises(LogcheckError, match=r"est.toml.*hover.roll.*lag"):
        read_estimator_config(str(bad))
    bad.write_text("[cruise.roll]\n")
    with pytest.raises(LogcheckError, match="cruise"):
        read_estimator_config(str(bad))
