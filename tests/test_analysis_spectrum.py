"""``analyze --spectrum``: the measured state-space spectrum beside the closed-loop model's, per phase."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from logcheck.analysis import AnalysisOptions, analyze_log
from logcheck.report.analysis_report import build_report, write_report

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_logs" / "sim_d138_s1.bin"


@pytest.fixture(scope="module")
def with_spectrum():
    return analyze_log(SAMPLE, AnalysisOptions(spectrum=True, n_surrogates=0, n_boot=20, local_surrogates=0, jobs=2))


@pytest.mark.slow
def test_results_set_measured_against_closed_loop_model_per_phase(with_spectrum):
    sp = with_spectrum.to_dict()["spectrum"]
    assert sp["requested"] is True
    assert sp["density_g_cm3"] == pytest.approx(1.38)  # from the sample's truth sidecar
    assert set(sp["phases"]) == {"takeoff", "hover", "landing"}
    hover = sp["phases"]["hover"]
    ex, lo, hi = hover["exponents"], hover["ci_low"], hover["ci_high"]
    assert len(ex) == len(hover["states"]) == 12
    assert ex == sorted(ex, reverse=True)
    assert all(a <= e <= b for a, e, b in zip(lo, ex, hi))
    model = hover["model_closed_loop"]
    assert model == sorted(model, reverse=True) and len(model) > len(ex)  # 23 closed-loop states
    # A simulated hover is a stable closed loop: both leading exponents are below zero.
    assert ex[0] < 0 and model[0] < 0
    # the hover also carries the model's prediction of the measured spectrum, and this sample agrees with it
    ml = hover["model_logged"]
    assert ml["agrees"] and ml["n_draws"] == 40 and len(ml["draws_mean"]) == 12
    assert all(sp["phases"][ph]["model_logged"] is None for ph in ("takeoff", "landing"))


def test_report_shows_the_spectrum_section_and_the_terminal_summary(with_spectrum, tmp_path):
    from logcheck.cli.cmd_analyze import cell_summary_text

    d = with_spectrum.to_dict()
    r = build_report(d, jobs=1)
    headings = [getattr(b, "text", "") for b in r.blocks]
    assert "Lyapunov spectrum: flight against the closed-loop model" in headings
    text = cell_summary_text(d)
    assert "spectrum, hover: measured lambda_1 =" in text and "closed-loop model lambda_1 =" in text
    write_report(with_spectrum, tmp_path / "r", ("json",))
    again = json.loads((tmp_path / "r" / "results.json").read_text())
    assert again["spectrum"]["phases"]["hover"]["exponents"] == d["spectrum"]["phases"]["hover"]["exponents"]


def test_without_the_option_the_entry_says_it_was_not_requested():
    from logcheck.analysis import analyze_flight

    from conftest import synthetic_flight

    res = analyze_flight(synthetic_flight(hover_s=40.0),
                         AnalysisOptions(cable_density_g_cm3=0.92, model=False, n_surrogates=0, n_boot=0,
                                         local_surrogates=0))
    sp = res.to_dict()["spectrum"]
    assert sp == {"requested": False, "reason": "not requested (analyze --spectrum)", "phases": {}}
    headings = [getattr(b, "text", "") for b in build_report(res, jobs=1).blocks]
    assert "Lyapunov spectrum: flight against the closed-loop model" not in headings


def test_compare_sets_each_cable_group_measured_spectrum_beside_its_model(with_spectrum, tmp_path):
    from logcheck.compare.model import group_spectra
    from logcheck.compare.inputs import Group, LogEntry
    from logcheck.compare.runner import Task, TaskOutcome
    from logcheck.report import figures
    from logcheck.report.compare_report import Report
    from logcheck.report.spectrum_section import compare_spectrum_section

    d = with_spectrum.to_dict()
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    shifted = json.loads(json.dumps(d))
    for e in shifted["spectrum"]["phases"].values():
        e["exponents"] = [v - 0.1 for v in e["exponents"]]
    groups = [Group("light", 1.38, entries=[LogEntry(a, "test")]),
              Group("heavy", 1.38, entries=[LogEntry(a, "test"), LogEntry(b, "test")])]
    outs = [TaskOutcome(Task(a, "light", None), "analysed", d), TaskOutcome(Task(a, "heavy", None), "analysed", d),
            TaskOutcome(Task(b, "heavy", None), "analysed", shifted)]
    sp = group_spectra(groups, outs)
    hv = sp["groups"]["heavy"]["phases"]["hover"]
    own = d["spectrum"]["phases"]["hover"]["exponents"]
    assert hv["n_logs"] == 2 and len(hv["logs"]) == 2
    assert hv["mean"] == pytest.approx([v - 0.05 for v in own])
    assert hv["min"] == pytest.approx([v - 0.1 for v in own]) and hv["max"] == pytest.approx(own)
    assert hv["model_closed_loop"] == d["spectrum"]["phases"]["hover"]["model_closed_loop"]
    assert sp["groups"]["light"]["phases"]["hover"]["mean"] == pytest.approx(own)
    # the prediction per cable: the mean over the logs' predictions; the shifted log still carries its own
    pred = d["spectrum"]["phases"]["hover"]["model_logged"]
    assert hv["model_logged_mean"] == pytest.approx(pred["draws_mean"]) and hv["n_predicted"] == 2
    assert hv["n_agree"] == 2 and hv["model_logged_limit"] == pred["exponents"]
    assert "model_logged_mean" not in sp["groups"]["heavy"]["phases"]["takeoff"]
    r = Report(title="t")
    compare_spectrum_section(r, {"spectrum": sp}, figures)
    heads = [getattr(x, "text", "") for x in r.blocks]
    assert "Lyapunov spectrum per cable: measured and closed-loop model" in heads
    tables = [x for x in r.blocks if hasattr(x, "rows")]
    assert len(tables) == 2 and len(tables[1].rows) == 2 * 3  # two cables x three phases
    assert len(tables[0].rows) == 2 and tables[0].rows[0][-1] == "1 of 1"  # the prediction: hover, per cable
