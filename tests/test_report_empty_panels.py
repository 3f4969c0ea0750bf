"""Every panel of a report figure shows data or says why it has none."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from logcheck.report import figures as F

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "reports" / "sim_d092_s1" / "results.json"
COMPARISON = ROOT / "reports" / "compare-0.92-1.38-1.84" / "comparison.json"


def _has_content(ax) -> bool:
    lines = [ln for ln in ax.lines if len(ln.get_xdata()) > 2]  # a 2-point line is a reference line
    return bool(lines or ax.collections or ax.images or ax.patches or ax.containers or ax.texts)


def _empty_panels(fig) -> list[str]:
    return [ax.get_title() or f"axes {i}" for i, ax in enumerate(fig.axes) if ax.get_visible() and not _has_content(ax)]


def _texts(fig) -> str:
    return " ".join(t.get_text() for ax in fig.axes for t in ax.texts)


@pytest.fixture
def drawn(monkeypatch):
    """Every figure the report code renders, kept (rendered to a 1-pixel PNG instead)."""
    seen = []
    tiny = F.figure_png(F.new_figure(0.01, 0.01), dpi=100)

    def keep(fig, dpi=110):
        seen.append(fig)
        return tiny

    monkeypatch.setattr(F, "figure_png", keep)
    return seen


def test_a_category_without_any_value_says_so_in_its_slot():
    fig = F.exponent_errorbars(["x", "y", "z"], [{"label": "flight", "values": [0.2, None, 0.1]}])
    assert "no value" in _texts(fig)
    assert _texts(fig).count("no value") == 1


def test_a_figure_without_any_value_gives_its_reason():
    fig = F.exponent_errorbars(["x", "y"], [{"label": "flight", "values": [None, None]}],
                               empty_reason="the phase is 3 s long")
    assert "the phase is 3 s long" in _texts(fig)


def test_a_convergence_panel_without_a_run_says_why():
    runs = [("0.92", [1.0, 2.0, 3.0], [[0.1, 0.0], [0.2, 0.0], [0.15, 0.0]])]  # two exponents only
    fig = F.spectrum_convergence_multi(runs, ["λ1", "λ2", "λ3"])
    assert _empty_panels(fig) == []
    assert "no run has a convergence history" in _texts(fig)


def test_the_comparison_figures_of_empty_data_say_why():
    from logcheck.report.compare_report import displacement_figure, strip_figure

    data = {"groups": [{"label": "a", "density_g_cm3": 0.9}], "channels": ["x", "y", "z", "roll", "pitch", "yaw"],
            "stats": {"a": {"hover": {"channels": {"x": {"values": [0.1, 0.2]},
                                                   "y": {"values": [], "note": "no flight reached 500 samples"}}}}},
            "flights": []}
    fig = strip_figure(data, "hover")
    assert _empty_panels(fig) == []
    assert "no flight reached 500 samples" in " ".join(_texts(fig).split())
    fig = displacement_figure(data)
    assert _empty_panels(fig) == [] and _texts(fig).count("no flight has a takeoff") == 2


def test_no_empty_panel_in_the_committed_sample_report(drawn):
    if not SAMPLE.is_file():
        pytest.skip("the committed sample report is absent")
    from logcheck.report.analysis_report import build_report

    build_report(json.loads(SAMPLE.read_text()), jobs=1)
    assert len(drawn) >= 8
    assert [(fig.texts[0].get_text() if fig.texts else "", _empty_panels(fig)) for fig in drawn
            if _empty_panels(fig)] == []


def test_no_empty_panel_in_the_committed_comparison(drawn):
    if not COMPARISON.is_file():
        pytest.skip("the committed comparison is absent")
    from logcheck.report.compare_report import build_report

    build_report(json.loads(COMPARISON.read_text()))
    assert len(drawn) >= 6
    assert [_empty_panels(fig) for fig in drawn if _empty_panels(fig)] == []


def test_the_finite_time_warning_is_never_cut_from_the_exponent_table():
    """The table shows three warnings of an estimate; the finite-time one (the number may be a local rate, not
    the exponent) comes first whatever the estimator's order."""
    from logcheck.report import Report
    from logcheck.report.analysis_report import CHANNELS, _exponent_table

    ft = ("finite-time rate: the fit window ends at 0.12 time units, under 5% of the series' slowest time scale "
          "(40 time units, 10% of the power is slower); the slope may be a local divergence rate")
    others = ["observational noise estimated at 5.0% of the standard deviation: series smoothed",
              "Cao's E1 did not saturate up to m=6: the series may be noise-dominated",
              "the fit window starts at k = 0", "poor linear fit (R^2 = 0.941)"]
    chans = {ch: {"lambda_max": 0.5, "ci_low": 0.4, "ci_high": 0.7, "warnings": others + [ft], "n": 5000,
                  "dt": 0.02, "surrogate_p": 0.05} for ch in CHANNELS}
    r = Report("t")
    _exponent_table(r, {"index": 0}, {"phase": "hover", "start_s": 0.0, "end_s": 100.0, "channels": chans})
    table = r.blocks[-1]
    notes = [table.cell(i, len(table.columns) - 1).text for i in range(len(table.rows))]
    assert all(n.startswith("finite-time rate") for n in notes)
    assert all(others[0] in n and others[3] not in n for n in notes)  # three shown, the finite-time one first
    assert "finite-time rate" in table.note
