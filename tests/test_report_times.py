"""Times in the analysis report keep their digits: a phase starting at 1159.8 s does not read as "1160"."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from logcheck.report.analysis_report import build_report

COMMITTED = Path(__file__).resolve().parents[1] / "reports" / "sim_d092_s1" / "results.json"


def test_phase_times_have_two_decimals():
    if not COMMITTED.is_file():
        pytest.skip("the committed sample report is absent")
    d = json.loads(COMMITTED.read_text())
    ph = d["flights"][0]["phases"][1]
    ph["start_s"], ph["end_s"], ph["duration_s"] = 1159.8, 1700.25, 540.45
    r = build_report(d, jobs=1)
    table = next(b for b in r.blocks if getattr(b, "caption", "") == "Segmented phases")
    row = [[getattr(c, "text", c) for c in rw] for rw in table.rows][1]
    assert row[2:5] == ["1159.80", "1700.25", "540.45"]
