"""Golden files: the README's main job regenerates the committed sample report byte for byte.

``reports/sim_d092_s1/`` was written by ``logcheck analyze sample_logs/sim_d092_s1.bin``
(README quick start); run again with the same library versions, every number, every key
and its order in ``results.json``, the HTML page and the CSV tables come out identical.
With other versions of numpy, scipy, pandas or matplotlib the numbers may move in their
last digits, so the test then skips, saying which versions differ.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from logcheck._versions import versions
from logcheck.cli import main

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "reports" / "sim_d092_s1"
SAME_BYTES = ("results.json", "index.html", "exponents.csv", "flight_vs_model.csv", "local_stability.csv",
              "phases.csv")


@pytest.mark.slow
def test_main_job_regenerates_the_committed_report(tmp_path, monkeypatch):
    if not (COMMITTED / "results.json").is_file():
        pytest.skip("the committed sample report is absent")
    recorded = json.loads((COMMITTED / "results.json").read_text(encoding="utf-8"))["versions"]
    now = versions()
    differ = {k: (recorded.get(k), now.get(k)) for k in set(recorded) | set(now)
              if k not in ("logcheck",) and recorded.get(k) != now.get(k)}
    if differ:
        pytest.skip(f"library versions differ from the committed report's: {differ}")
    monkeypatch.chdir(ROOT)  # the report records the log's path as given on the command line
    out = tmp_path / "report"
    assert main(["analyze", "sample_logs/sim_d092_s1.bin", "-o", str(out), "--jobs", "2", "--quiet"]) == 0
    for name in SAME_BYTES:
        assert (out / name).read_bytes() == (COMMITTED / name).read_bytes(), f"{name} differs from the committed one"
