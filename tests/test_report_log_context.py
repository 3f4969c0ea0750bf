"""What every log viewer shows, in the analysis report: the log's parameters and a plan view of each flight."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import logcheck
from logcheck.analysis.run import _log_parameters
from logcheck.report import Details, FigureBlock
from logcheck.report.analysis_report import build_report
from logcheck.report.html import render_html

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "reports" / "sim_d092_s1" / "results.json"


def test_log_parameters_are_kept_sorted_and_bounded():
    fl = logcheck.read_log(ROOT / "sample_logs" / "sim_d092_s1.bin")
    got = _log_parameters(fl)
    assert got["FRAME"] == 1.0 and list(got) == sorted(got)
    assert len(got) == len(fl.params)


def test_report_lists_parameters_escaped_and_draws_a_track_per_flight():
    if not COMMITTED.is_file():
        pytest.skip("the committed sample report is absent")
    d = json.loads(COMMITTED.read_text())
    d["log_parameters"] = {"FRAME": 1.0, "<img src=x onerror=alert(1)>": 2.5, "NAN_P": None}
    r = build_report(d, jobs=1)
    det = [b for b in r.blocks if isinstance(b, Details) and b.summary.startswith("Log parameters (3;")]
    assert len(det) == 1
    rows = det[0].blocks[0].rows
    assert [row[0] for row in rows] == list(d["log_parameters"])
    tracks = [b for b in r.blocks if isinstance(b, FigureBlock) and "track" in b.caption]
    assert len(tracks) == len(d["flights"]) and all(len(t.png) > 5000 for t in tracks)
    page = render_html(r)
    assert "<img src=x" not in page and "&lt;img src=x onerror=alert(1)&gt;" in page
