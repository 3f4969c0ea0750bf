"""matplotlib is loaded while the analysis' workers compute, never before they are forked.

``logcheck analyze`` wraps its progress callback with
:func:`logcheck.report.deferred.preloading_progress`: the report's figure workers, forked
later, inherit the module.  Checked in a fresh interpreter (this test process has
matplotlib loaded already), on the README's sample log.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "sample_logs" / "sim_d092_s1.bin"

CHILD = r"""
import json, os, sys
from logcheck.analysis import AnalysisOptions, analyze_log
from logcheck.report.deferred import preloading_progress

ticks = []

def seen(stage, done, total, *rest):
    ticks.append([stage, done, "matplotlib.figure" in sys.modules])

jobs = int(sys.argv[2])
res = analyze_log(sys.argv[1], AnalysisOptions(jobs=jobs, n_surrogates=0, n_boot=20),
                  progress=preloading_progress(seen, jobs))
lam = [c.get("lambda_max") for f in res.to_dict()["flights"] for p in f["phases"] for c in p["channels"].values()]
print(json.dumps({"ticks": ticks, "lambdas": lam, "loaded": "matplotlib.figure" in sys.modules}))
"""


def _run(jobs: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", CHILD, str(LOG), str(jobs)], env=env, capture_output=True,
                         text=True, check=True, cwd=str(ROOT), timeout=600)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_matplotlib_loads_after_the_first_estimate_with_two_jobs_and_results_do_not_change():
    if not LOG.is_file():
        pytest.skip("the sample log is absent")
    two = _run(2)
    ticks = two["ticks"]
    first = next((i for i, t in enumerate(ticks) if t[0] == "estimate" and t[1] >= 1), None)
    assert first is not None, "no estimate task was reported done"
    # not loaded before an estimate task has finished (the workers may not be forked yet) ...
    assert first > 0 and not any(t[2] for t in ticks[:first])
    # ... and loaded from the first finished one on
    assert all(t[2] for t in ticks[first:])
    assert two["loaded"]
    one = _run(1)
    assert not one["loaded"], "with one job nothing is preloaded"
    assert one["lambdas"] == two["lambdas"]
    assert any(v is not None for v in two["lambdas"])
