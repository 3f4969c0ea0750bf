"""Shared test fixtures.

Real logs live beside the project in ``../shared/real_logs`` and are read in
place; tests that need them skip, saying why, when that folder is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

try:  # hypothesis is a test extra; property tests import it themselves
    from hypothesis import HealthCheck, settings
except ImportError:  # pragma: no cover
    settings = None

if settings is not None:
    # CI runs every property test on the same fixed examples (derandomized, a modest number of
    # them) so a red build is reproducible; local runs stay random and explore new examples.
    settings.register_profile(
        "ci", derandomize=True, max_examples=40, deadline=None, print_blob=True,
        suppress_health_check=[HealthCheck.too_slow],
    )
    settings.register_profile("dev", deadline=None)
    settings.load_profile("ci" if os.environ.get("CI", "").lower() == "true" else "dev")

ROOT = Path(__file__).resolve().parents[1]
REAL_LOGS = ROOT.parent / "shared" / "real_logs"
SAMPLE_LOGS = ROOT / "sample_logs"


def real_log_paths() -> list[Path]:
    if not REAL_LOGS.is_dir():
        return []
    return sorted(p for p in REAL_LOGS.iterdir() if p.is_file() and p.suffix in {".bin", ".log", ".tlog"})


def real_log(name: str) -> Path:
    """Path of one real log, or skip the test when ../shared is absent."""
    p = REAL_LOGS / name
    if not p.is_file():
        pytest.skip(f"real log {name} not available ({REAL_LOGS} is absent on this machine)")
    return p


def chromium_executable() -> str | None:
    """A headless-capable Chromium on this machine (``.ci/run`` installs Debian's), or None."""
    import shutil

    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


@pytest.fixture
def real_logs_dir() -> Path:
    if not REAL_LOGS.is_dir():
        pytest.skip(f"{REAL_LOGS} is absent: real-log tests need ../shared beside the checkout")
    return REAL_LOGS


#: Lines a test wants shown after the run (e.g. the cells each real log fills), printed by
#: ``pytest_terminal_summary`` below even under ``-q``.
REPORT_LINES: list[str] = []


def pytest_terminal_summary(terminalreporter, exitstatus, config):  # noqa: ARG001
    if REPORT_LINES:
        terminalreporter.section("logcheck: what the analysis says about the real logs")
        for line in REPORT_LINES:
            terminalreporter.write_line(line)
