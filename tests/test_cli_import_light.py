"""The CLI's start-up path stays light: no heavy module is imported by ``import logcheck.cli`` or by ``--help``.

Checked in a fresh interpreter through ``sys.modules`` (not a timing test):
numpy, pandas, scipy, matplotlib and pymavlink load only inside the commands
that need them.  benchmarks/bench_import.py measures the import time itself.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "pandas", "scipy", "matplotlib", "pymavlink")

_PROBE = r"""
import contextlib, io, json, sys
{setup}
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)))
"""


def _loaded(setup: str) -> list[str]:
    code = _PROBE.format(setup=setup, heavy=HEAVY)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=str(ROOT), timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_logcheck_cli_loads_no_heavy_module():
    assert _loaded("import logcheck, logcheck.cli") == []


@pytest.mark.parametrize("argv", [["--help"], ["info", "--help"], ["analyze", "--help"], ["compare", "--help"]])
def test_help_loads_no_heavy_module(argv):
    setup = ("from logcheck.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n"
             f"    code = main({argv!r})\n"
             "assert code == 0, code")
    assert _loaded(setup) == []


def test_every_command_module_imports_light():
    # registering every command (what main() does before parsing) imports each cmd_*.py
    assert _loaded("import logcheck.cli as c\nc._register()") == []


def _smallest(suffix: str) -> Path:
    logs = sorted((ROOT / "sample_logs").glob(f"*{suffix}"), key=lambda p: p.stat().st_size)
    if not logs:
        pytest.skip(f"no sample {suffix} log")
    return logs[0]


@pytest.mark.parametrize("suffix", [".bin", ".tlog"])
def test_info_json_runs_without_pandas_scipy_or_matplotlib(suffix):
    # info reads the log with numpy (and pymavlink for a tlog) and builds no pandas table
    log = _smallest(suffix)
    setup = ("from logcheck.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
             f"    code = main(['info', {str(log)!r}, '--json'])\n"
             "assert code == 0, code\n"
             "assert json.loads(out.getvalue())['n_messages'] > 0")
    loaded = _loaded(setup)
    assert "numpy" in loaded  # the probe did read the log
    assert not {"pandas", "scipy", "matplotlib"} & set(loaded), loaded
