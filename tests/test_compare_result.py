"""The typed comparison result: comparison.json round trip, schema check, repr, escaped HTML, typed pieces of a run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from logcheck._jsonutil import dumps
from logcheck.compare import (CellCounts, ChannelStats, ComparisonResult, ComparisonSettings, FailedLog, FlightRecord,
                              GroupSummary, LogStatus, OverallChange, PhaseStats, RunInfo, RunLog, VsBaseline,
                              compare_groups, groups_from_specs, summarize)
from logcheck.compare.stats import CHANNELS, PHASES
from logcheck.compare.synthetic import write_synthetic_log
from logcheck.errors import LogcheckError

COMMITTED = Path(__file__).resolve().parents[1] / "reports" / "compare-0.92-1.38-1.84" / "comparison.json"


@pytest.fixture(scope="module")
def committed() -> dict:
    if not COMMITTED.is_file():
        pytest.skip("the committed comparison report is absent")
    return json.loads(COMMITTED.read_text(encoding="utf-8"))


def test_committed_comparison_round_trips_key_order_included(committed):
    res = ComparisonResult.from_dict(committed)
    assert json.dumps(res.to_dict()) == json.dumps(committed)
    assert isinstance(res.settings, ComparisonSettings) and isinstance(res.run, RunInfo)
    assert all(isinstance(g, GroupSummary) for g in res.groups)
    assert isinstance(res.stats["1.38"]["hover"], PhaseStats)
    assert isinstance(res.stats["1.38"]["hover"].overall, OverallChange)
    assert res.stats["0.92"]["hover"].overall is None  # the baseline has none, and no "overall" key
    assert "overall" not in res.to_dict()["stats"]["0.92"]["hover"]


def test_wrong_schema_is_a_one_line_error(committed):
    for bad in ({**committed, "schema": "logcheck.analysis/3"}, {"flights": []}, ["not", "an", "object"]):
        with pytest.raises(LogcheckError) as ei:
            ComparisonResult.from_dict(bad)
        assert "schema" in str(ei.value) and "\n" not in str(ei.value)
    with pytest.raises(LogcheckError, match="unknown key"):
        ComparisonResult.from_dict({**committed, "settings": {**committed["settings"], "extra": 1}})
    broken = json.loads(json.dumps(committed))
    del broken["groups"][0]["label"]
    with pytest.raises(LogcheckError, match="lacks 'label'"):
        ComparisonResult.from_dict(broken)


def test_repr_is_a_short_summary(committed):
    text = repr(ComparisonResult.from_dict(committed))
    assert text.startswith("<ComparisonResult logcheck.compare/1>") and len(text) < 2000
    assert "baseline        0.92" in text
    assert all(f"{lab} (" in text for lab in ("0.92", "1.38", "1.84"))
    assert "takeoff, hover, landing" in text and "failed logs     0" in text


def _relabel(d: dict, old: str, new: str) -> dict:
    d = json.loads(json.dumps(d))
    for g in d["groups"]:
        if g["label"] == old:
            g["label"] = new
    d["stats"] = {(new if k == old else k): v for k, v in d["stats"].items()}
    if d["baseline"] == old:
        d["baseline"] = new
    return d


def test_html_escapes_hostile_labels(committed):
    hostile = "<script>alert(1)</script>"
    d = _relabel(_relabel(committed, "1.38", hostile), "0.92", "<b>base</b>")
    res = ComparisonResult.from_dict(d)
    page = res._repr_html_()
    assert "<script>" not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "<b>base</b>" not in page and "&lt;b&gt;base&lt;/b&gt;" in page
    assert page.count("<tr>") == 1 + 3 + 7  # header of the groups table, one row per group, the facts
    assert "5.56% (more stable), p = 0.667" in page  # the hover headline of the relabelled 1.38
    long = repr(ComparisonResult.from_dict(_relabel(committed, "1.84", "x\x1b[2J" * 500)))
    assert len(long) < 2000 and "\x1b" not in long


def _flight(rng, scale):
    base = {"x": 0.42, "y": 0.45, "z": 0.37, "roll": 0.025, "pitch": 0.03, "yaw": 0.02}
    out = {p: {c: float(v * scale * (1 + 0.03 * rng.standard_normal())) for c, v in base.items()} for p in PHASES}
    out["displacement"] = {"x_amp_m": 0.2 * scale, "y_amp_m": 0.16 * scale}
    return out


@pytest.fixture()
def synthetic_run(tmp_path, monkeypatch):
    monkeypatch.setenv("LOGCHECK_CACHE_DIR", str(tmp_path / "cache"))
    rng = np.random.default_rng(3)
    for prefix, scale in (("light", 1.0), ("heavy", 1.2)):
        for i in range(3):
            write_synthetic_log(tmp_path / "logs" / f"{prefix}_{i}.json", [_flight(rng, scale), _flight(rng, scale)])
    (tmp_path / "logs" / "heavy_bad.json").write_text(json.dumps({"fail": "corrupt block"}))
    groups = groups_from_specs([f"0.92={tmp_path}/logs/light_*.json", f"1.84={tmp_path}/logs/heavy_*.json"])
    res = compare_groups(groups, "0.92", {"seed": 0}, analyzer="logcheck.compare.synthetic:synthetic_analyzer",
                         jobs=1, model=False, n_boot=300, n_perm=300)
    return groups, res


def test_compare_groups_returns_typed_pieces(synthetic_run):
    groups, res = synthetic_run
    assert isinstance(res, ComparisonResult) and isinstance(res.settings, ComparisonSettings)
    assert res.settings.n_boot == 300 and res.baseline == "0.92" and res.phases == list(PHASES)
    g = res.group("1.84")
    assert isinstance(g, GroupSummary) and isinstance(g.cells, CellCounts) and g.n_logs == 4 and g.n_logs_ok == 3
    assert all(isinstance(e, LogStatus) for e in g.log_status)
    assert [f.name for f in res.failed] == ["heavy_bad.json"] and isinstance(res.failed[0], FailedLog)
    assert isinstance(res.run, RunInfo) and res.run.failed == 1 and all(isinstance(x, RunLog) for x in res.run.logs)
    ph = res.stats["1.84"]["hover"]
    assert isinstance(ph, PhaseStats) and isinstance(ph.overall, OverallChange)
    assert all(isinstance(ph.channels[c], ChannelStats) and isinstance(ph.channels[c].vs_baseline, VsBaseline)
               for c in CHANNELS)
    assert ph.overall.direction == "less stable" and ph.overall.signed_sum_pct > 0
    assert all(isinstance(f, FlightRecord) for f in res.flights) and len(res.flights) == 12
    assert len(res.outcomes) == 7 and "outcomes" not in res.to_dict()


def test_a_run_round_trips_through_its_json(synthetic_run):
    groups, res = synthetic_run
    text = dumps(res)
    again = ComparisonResult.from_dict(json.loads(text))
    assert json.dumps(again.to_dict()) == json.dumps(json.loads(text)) == json.dumps(res.to_dict())
    assert list(res.to_dict()) == ["schema", "versions", "baseline", "phases", "channels", "settings", "groups",
                                   "failed", "stats", "displacement", "model", "flights", "warnings",
                                   "group_pooled", "spectrum", "run"]


def test_summarize_keeps_giving_the_dict(synthetic_run):
    groups, res = synthetic_run
    d = summarize(groups, res.outcomes, "0.92", {"seed": 0}, n_boot=300, n_perm=300, model=False)
    full = res.to_dict()
    assert isinstance(d, dict) and list(d) == list(full)[:-3]
    assert json.dumps(d["stats"]) == json.dumps(full["stats"])
    assert ComparisonResult.from_dict(d).run is None


def test_the_report_writer_takes_the_typed_result(synthetic_run, tmp_path):
    from logcheck.report.compare_report import write_comparison_report

    _, res = synthetic_run
    a = write_comparison_report(tmp_path / "typed", res, ("json",))
    b = write_comparison_report(tmp_path / "dict", res.to_dict(), ("json",))
    assert sorted(p.name for p in a) == sorted(p.name for p in b) and len(a) >= 3
    for p in a:
        assert p.read_bytes() == (tmp_path / "dict" / p.name).read_bytes(), p.name
