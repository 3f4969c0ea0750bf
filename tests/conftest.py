"""Shared test fixtures and factories.

Real logs live beside the project in ``../shared/real_logs`` and are read in
place; tests that need them skip, saying why, when that folder is absent.

Synthetic flights have one builder, :func:`flight_from_arrays` (a ``Flight``, the
readers' contract, from arrays); :func:`profile` + :func:`make_flight` give the
piecewise-linear altitude profiles of the segmentation tests and
:func:`synthetic_flight` the takeoff-hover-landing flight with Lorenz signals of
the analysis tests.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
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


# --------------------------------------------------------------------------- synthetic flights

#: A hostile string carried by the synthetic flight's log texts (must come out escaped).
EVIL = "<script>alert(1)</script>"


def flight_from_arrays(t, *, z, x=None, y=None, roll=None, pitch=None, yaw=None, altitude_column="baro_alt_m",
                       altitude=None, throttle=None, velocity=None, events=(), armed=(), modes=(),
                       position_source="synthetic GPS + baro", path="synthetic.bin", **extra):
    """A :class:`~logcheck.flight.Flight` built directly from arrays on one time base ``t`` (s).

    ``x``, ``y`` default to NaN (no horizontal position), the attitude to zero;
    ``altitude`` (default ``z``) goes in ``altitude[altitude_column]``; ``events``
    are ``(time, name[, id])``, ``armed`` ``(time, bool)``, ``modes``
    ``(time, mode, number)``; ``extra`` are further ``Flight`` fields (messages,
    params, firmware, warnings, ...).
    """
    from logcheck.flight import Flight

    t = np.asarray(t, dtype=float)
    n = t.size
    nan, zero = np.full(n, np.nan), np.zeros(n)
    idx = pd.Index(t, name="time_s")
    position = pd.DataFrame({"x_m": nan if x is None else x, "y_m": nan if y is None else y, "z_m": z}, index=idx)
    attitude = pd.DataFrame({"roll_rad": zero if roll is None else np.asarray(roll, dtype=float),
                             "pitch_rad": zero if pitch is None else pitch,
                             "yaw_rad": zero if yaw is None else yaw}, index=idx)
    ev = pd.DataFrame({"time_s": [float(e[0]) for e in events], "event": [e[1] for e in events],
                       "id": [e[2] if len(e) > 2 else 0 for e in events]})
    ar = pd.DataFrame({"time_s": [float(a[0]) for a in armed], "armed": [bool(a[1]) for a in armed]})
    md = pd.DataFrame({"time_s": [m[0] for m in modes], "mode": [m[1] for m in modes], "mode_num": [m[2] for m in modes]})
    thr = pd.DataFrame() if throttle is None else pd.DataFrame({"throttle": np.asarray(throttle, dtype=float)}, index=idx)
    vel = pd.DataFrame() if velocity is None else pd.DataFrame(velocity, index=idx)
    return Flight(
        path=Path(path), format="dataflash-bin", position=position, position_source=position_source,
        attitude=attitude, rates=pd.DataFrame(), velocity=vel,
        altitude=pd.DataFrame({altitude_column: z if altitude is None else altitude}, index=idx),
        throttle=thr, modes=md, events=ev, armed=ar, landed_state=pd.DataFrame({"time_s": [], "landed_state": []}),
        meta={"start_s": float(t[0]), "end_s": float(t[-1])}, **extra)


def profile(segments, hz=10.0, t0=100.0, z0=0.0):
    """Piecewise-linear altitude/north-position profile.

    ``segments``: list of ``(duration_s, climb_m_s, north_speed_m_s)``.
    Returns ``t, z, x, joints`` with ``joints[i]`` the time segment ``i`` starts
    (and ``joints[-1]`` the end).
    """
    t_parts, z_parts, x_parts = [np.array([t0])], [np.array([z0])], [np.array([0.0])]
    t, z, x = t0, z0, 0.0
    joints = [t0]
    for d, c, v in segments:
        k = int(round(d * hz))
        tt = t + np.arange(1, k + 1) / hz
        t_parts.append(tt)
        z_parts.append(z + c * (tt - t))
        x_parts.append(x + v * (tt - t))
        z, x, t = z + c * d, x + v * d, t + d
        joints.append(t)
    return np.concatenate(t_parts), np.concatenate(z_parts), np.concatenate(x_parts), joints


def make_flight(t, z, x=None, *, armed=None, events=None, throttle=None, tilt=None, z_noise=0.03, xy_noise=0.05,
                seed=0, velocity=None):
    """A profile's flight with sensor noise: ``z`` and (when given) ``x`` plus Gaussian noise, ``y`` noise only."""
    rng = np.random.default_rng(seed)
    zn = z + rng.normal(0.0, z_noise, z.size)
    if x is None:
        xs = ys = None
    else:
        xs = x + rng.normal(0.0, xy_noise, z.size)
        ys = rng.normal(0.0, xy_noise, z.size)
    return flight_from_arrays(t, z=zn, x=xs, y=ys, roll=tilt, throttle=throttle, velocity=velocity,
                              events=events or [], armed=armed or [])


def synthetic_flight(*, takeoff_s=25.0, hover_s=90.0, landing_s=40.0, hz=10.0, gps=True, msg=EVIL,
                     path="synthetic.bin"):
    """One takeoff-hover-landing flight whose horizontal position and attitude carry Lorenz signals.

    They are sampled at dt = 0.02 Lorenz time units per 0.1 s of flight time, so the
    true largest exponent is 0.906 * 0.02 / 0.1 = 0.181 per second; yaw wraps through
    +-pi; the log texts carry :data:`EVIL`.
    """
    from logcheck.lyapunov.systems import lorenz

    ground = 10.0
    n = int(round((2 * ground + takeoff_s + hover_s + landing_s) * hz))
    t = 100.0 + np.arange(n) / hz
    tr = t - t[0]
    climb = 20.0 / takeoff_s
    z = np.select(
        [tr < ground, tr < ground + takeoff_s, tr < ground + takeoff_s + hover_s,
         tr < ground + takeoff_s + hover_s + landing_s],
        [0.0, (tr - ground) * climb, 20.0, 20.0 - (tr - ground - takeoff_s - hover_s) * (20.0 / landing_s)],
        0.0,
    )
    rng = np.random.default_rng(1)
    z = z + rng.normal(0, 0.02, n)
    L = lorenz(n, dt=0.02 * (10.0 / hz))
    Lz = (L - L.mean(0)) / L.std(0)
    x = 0.15 * Lz[:, 0] + 0.002 * tr  # slow drift, removed by detrending (speed < the hover limit)
    y = 0.15 * Lz[:, 1]
    yaw = np.angle(np.exp(1j * (3.0 + 0.004 * tr + 0.05 * Lz[:, 1])))  # crosses +pi repeatedly
    thr = np.where((tr > ground) & (tr < n / hz - ground), 0.5, 0.0)
    msgs = pd.DataFrame({"Message": ["ArduCopter V3.2.1 (test)", msg]}, index=pd.Index([t[0], t[0] + 1.0], name="time_s"))
    return flight_from_arrays(
        t, z=z, x=x if gps else None, y=y if gps else None, roll=0.05 * Lz[:, 0], pitch=0.04 * Lz[:, 2], yaw=yaw,
        altitude_column="ctun_alt_m", throttle=thr, position_source="synthetic", path=path,
        events=[(t[0] + 2.0, "ARMED", 10), (t[-1] - 2.0, "DISARMED", 11)],
        armed=[(t[0] + 2.0, True), (t[-1] - 2.0, False)], modes=[(t[0], f"AUTO {EVIL}", 3)],
        messages={"MSG": msgs}, message_counts={"MSG": 2, "ATT": n, f"X{EVIL}": 1},
        params={"FRAME": 1.0}, firmware="ArduCopter V3.2.1 (test)", vehicle="copter", frame=EVIL,
        warnings=[f"log warning with {EVIL}"])


# --------------------------------------------------------------------------- segmentation helpers

def kinds(fl):
    """The phase names of a segmented flight, in order."""
    return [p.phase for p in fl.phases]


def assert_tiles(seg):
    """Phases are contiguous inside each flight and flights do not overlap."""
    prev_end = -math.inf
    for f in seg.flights:
        assert f.start_s >= prev_end
        prev_end = f.end_s
        assert f.phases[0].start_s == pytest.approx(f.start_s)
        assert f.phases[-1].end_s == pytest.approx(f.end_s)
        for a, b in zip(f.phases, f.phases[1:]):
            assert a.end_s == pytest.approx(b.start_s)
            assert a.phase != b.phase
        for p in f.phases:
            assert p.duration_s == pytest.approx(p.end_s - p.start_s)
            assert p.alt_min_m <= p.alt_max_m


# A mission of the tethered-UAV experiments: arm, climb, hover, fly along,
# hover again, LAND mode (1.5 m/s, then 0.5 m/s near the ground), disarm.
MISSION = [
    (10, 0, 0),  # on the ground, armed from t=102
    (5, 1.0, 0),  # takeoff 110-115
    (20, 0, 0),  # hover 115-135
    (15, 0, 3.0),  # level transit 135-150 (maneuver, not hover)
    (10, 0, 0),  # hover 150-160
    (2, -1.5, 0),  # LAND, fast part 160-162
    (4, -0.5, 0),  # LAND, slow part 162-166 (same landing)
    (10, 0, 0),  # on the ground
]


def mission_flight(**kw):
    t, z, x, j = profile(MISSION)
    return make_flight(t, z, x, armed=[(102.0, True), (172.0, False)], **kw), j


def bumps(t, centres, amp, width):
    """Out-and-back bumps ``amp * sin^2(pi (t - c) / width)`` for ``|t - c| < width / 2``.

    Peak rate ``amp * pi / width``; the displacement returns to zero after each bump.
    """
    out = np.zeros_like(t)
    for c in centres:
        sel = np.abs(t - c) < width / 2
        out[sel] += amp * np.sin(np.pi * (t[sel] - c + width / 2) / width) ** 2
    return out


# --------------------------------------------------------------------------- multivariate series

def henon_xy(n, a=1.4, b=0.3):
    """Both coordinates of the Henon map (exponents 0.4192 and -1.6232 per iteration), transient dropped."""
    x, y = 0.1, 0.1
    out = np.empty((n, 2))
    for i in range(n + 1000):
        x, y = 1.0 - a * x * x + y, b * x
        if i >= 1000:
            out[i - 1000] = (x, y)
    return out


def noisy_linear(n=6000, dt=0.1, seed=1):
    """A 4-state stable linear system (two damped modes, known A) driven by white noise: ``(X, A)``."""
    from scipy.linalg import expm

    rng = np.random.default_rng(seed)
    A = np.array([[-0.2, 1.0, 0, 0], [-1.0, -0.2, 0, 0], [0, 0, -0.5, 0.3], [0, 0, 0, -1.0]])
    T = rng.standard_normal((4, 4))
    A = T @ A @ np.linalg.inv(T)
    Phi = expm(A * dt)
    x = np.zeros(4)
    X = np.empty((n, 4))
    for i in range(n):
        x = Phi @ x + 0.1 * rng.standard_normal(4)
        X[i] = x
    return X, A
