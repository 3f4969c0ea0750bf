"""A notebook user's view of an analysis: a short repr and an escaped HTML summary, from a real sample analysis."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from logcheck.analysis import AnalysisResult

COMMITTED = Path(__file__).resolve().parents[1] / "reports" / "sim_d092_s1" / "results.json"


@pytest.fixture(scope="module")
def result():
    if not COMMITTED.is_file():
        pytest.skip("the committed sample report is absent")
    return AnalysisResult.from_dict(json.loads(COMMITTED.read_text()))


def test_repr_is_a_short_summary(result):
    text = repr(result)
    assert len(text) < 1500 and text.startswith("<AnalysisResult>")
    assert "sim_d092_s1.bin" in text and "pooled cells" in text and "with lambda_S" in text


def test_html_summary_escapes_log_text(result):
    d = result.to_dict()
    d["input"]["name"] = "<script>alert(1)</script>.bin"
    d["pooled"] = {"<b>hover</b>": d["pooled"]["hover"]}
    page = AnalysisResult.from_dict(d)._repr_html_()
    assert "<script>" not in page and "&lt;script&gt;" in page and "&lt;b&gt;hover&lt;/b&gt;" in page
    assert page.count("<td style='text-align:right'>") == len(d["pooled"]["&lt;b&gt;hover&lt;/b&gt;".replace("&lt;", "<").replace("&gt;", ">")])
