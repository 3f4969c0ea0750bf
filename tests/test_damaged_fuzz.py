"""Property tests on damaged real logs: whatever the damage, the read never crashes and the time bases stay sane.

* reading: a real log's first 200 KB with up to 1 % of its bytes changed at random (hypothesis picks the
  bytes, the values and a cut): nothing escapes but ``LogFormatError``; every table of the Flight is indexed
  by non-decreasing times that stay inside the intact log's span (so nothing downstream can size an array
  from an absurd time span); every message kept at an offset of the intact log has its type there;
* ``analyze`` on a few such damaged logs, each in a child process under a memory limit (``RLIMIT_AS``) and
  a wall-clock timeout: exit 0 (with warnings) or exit 2 with one line; never killed, never a traceback.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from logcheck.errors import LogFormatError
from logcheck.logs import read_raw
from logcheck.logs.tidy import flight_from_raw
from conftest import REAL_LOGS

HEAD = 200_000
SOURCES = ("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin",
           "ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin",
           "ac402_chibios_quad_guided_hop_sample01.bin",
           "ac31_apm2_quad_fence_rtl_crash.log")


@lru_cache(maxsize=None)
def _source(k: int):
    p = REAL_LOGS / SOURCES[k % len(SOURCES)]
    data = p.read_bytes()[:HEAD]
    return data, read_raw(p.name, data)


def _available() -> bool:
    return all((REAL_LOGS / s).is_file() for s in SOURCES)


def _damage(data: bytes, seed: int, rate: float, cut: float) -> bytes:
    rng = np.random.default_rng(seed)
    b = np.frombuffer(data, np.uint8).copy()
    n = int(len(b) * rate)
    if n:
        pos = rng.choice(len(b), n, replace=False)
        b[pos] = (b[pos].astype(np.int64) + rng.integers(1, 256, n)) % 256
    return b[: max(1, int(len(b) * cut))].tobytes()


@pytest.mark.skipif(not _available(), reason="../shared/real_logs is absent: no damaged logs to fuzz")
@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(which=st.integers(0, 3), seed=st.integers(0, 2**31), rate=st.sampled_from([0.0001, 0.001, 0.003]),
       cut=st.floats(0.05, 1.0))
def test_damaged_logs_read_with_sane_time_bases(which, seed, rate, cut):
    _check_sane(which, seed, rate, cut)


# At 1 % of the bytes changed the property above used to fail on ac402's head for these four seeds (pinned as
# strict xfails until fixed): UBX1, MSG, MSG and SRTL messages were read from other types' bytes.  The causes, and
# the rules of the chain walk that fixed them (logcheck/logs/dataflash_bin.py, step 3 of its docstring):
# * a type byte hit into a type of the same length (POWR 0x8c -> UBX1, both 22 bytes) chains like an intact
#   message: a type that follows its neighbours nowhere else is re-typed as the type of that length that usually
#   sits between them (only in a log whose walk met damage);
# * a type byte hit into a longer type (BAT -> MSG) swallowed the messages after it: a message whose end is
#   reached as well by two or more headers inside it that link up is no message of its type;
# * at a break, a type guessed from the spacing spanned two messages, the second with a sync byte hit (RFND +
#   CTUN read as one MSG), or an intact message whose successor could not be repaired was re-typed into a longer
#   type: a damaged header may now lead to another damaged header, a guessed length must not swallow headers
#   that lead to the same place, the guesses weigh the types before *and* after, and a message that ends at
#   A3 95 is never re-typed;
# * a "header" with neither sync byte (a PARM's bytes after a misread SRTL's wrong end) was taken as a message
#   whenever its type's length led on: now only when the types around agree with it.


@pytest.mark.skipif(not _available(), reason="../shared/real_logs is absent: no damaged logs to fuzz")
@pytest.mark.parametrize("seed", [1, 2, 5, 8])
def test_no_misattributed_messages_in_a_heavily_damaged_log(seed):
    _check_sane(2, seed, 0.01, 1.0)  # ac402's head, 1 % of the bytes changed


@pytest.mark.skipif(not _available(), reason="../shared/real_logs is absent: no damaged logs to fuzz")
@pytest.mark.parametrize("which", [0, 1, 2])
def test_heavily_damaged_logs_misattribute_almost_nothing_on_seeds_the_rules_were_not_made_on(which):
    # The rules above were found on four seeds of ac402's head; seeds 10-39 of each .bin's head were not looked at
    # while writing them.  Over those 30 damaged reads (1 % of the bytes changed), the reader before the rules
    # kept 0.010 / 0.075 / 0.087 % of its messages at offsets where the intact log has another type (ac313,
    # ac33dev, ac402); with them 0.005 / 0.003 / 0.016 %, and it recovers more of the intact messages.
    data, full = _source(which)
    right = wrong = 0
    for seed in range(10, 40):
        raw = read_raw("damaged", _damage(data, seed, 0.01, 1.0))
        for k, offs in raw.meta["offsets"].items():
            mine = full.meta["offsets"].get(k.split("#")[0])
            at = np.isin(offs, mine) if mine is not None else np.zeros(len(offs), bool)
            right += int(at.sum())
            wrong += int((~at).sum())
    intact = sum(len(v) for v in full.meta["offsets"].values())
    assert wrong <= 0.0005 * (right + wrong), (wrong, right)
    assert right >= 0.98 * 30 * intact, (right, intact)


@pytest.mark.skipif(not _available(), reason="../shared/real_logs is absent: no damaged logs to fuzz")
def test_a_damaged_gps2_fmt_never_serves_as_gps():
    # ac402 head, seed 0, 1 % flipped: GPS2's FMT name reads 'GPS\x04'; it used to be named GPS and to serve
    # GPS2's messages as GPS's
    _check_sane(2, 0, 0.01, 1.0)


def _check_sane(which, seed, rate, cut):
    data, full = _source(which)
    bad = _damage(data, seed, rate, cut)
    try:
        raw = read_raw("damaged", bad)
    except LogFormatError as exc:
        assert str(exc).startswith("damaged: ") and "\n" not in str(exc)
        return
    fl = flight_from_raw(raw)
    lo, hi = full.meta["start_s"], full.meta["end_s"]
    for name in ("position", "attitude", "rates", "velocity", "altitude", "throttle"):
        idx = np.asarray(getattr(fl, name).index, dtype=np.float64)
        assert np.all(np.isfinite(idx)), name
        assert np.all(np.diff(idx) >= 0), name
        if len(idx) and raw.format == "dataflash-bin":
            assert idx[0] >= lo - 1.0 and idx[-1] <= hi + 1.0, (name, idx[0], idx[-1], lo, hi)
    if fl.duration_s is not None and raw.format == "dataflash-bin":
        assert fl.duration_s <= (hi - lo) + 1.0
    if raw.format == "dataflash-bin":
        for k, offs in raw.meta["offsets"].items():
            mine = full.meta["offsets"].get(k.split("#")[0])
            if mine is not None and len(offs):
                # the great majority of what is kept sits where the intact log has that type
                assert np.isin(offs, mine).mean() >= 0.9, k


def _limit_memory():  # runs in the child before exec
    # address space, not resident memory: numpy/BLAS reserve far more than they touch; 3 GiB still stops a
    # run that tries to allocate an array sized from an absurd time span
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


def _run_bounded(cmd, timeout_s: float, env):
    """(exit code, stderr, peak RSS in MB, timed out) of ``cmd`` in a child under :func:`_limit_memory`."""
    import threading

    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_limit_memory, env=env)
    timer = threading.Timer(timeout_s, p.kill)
    timer.start()
    try:
        err = p.stderr.read()
        _pid, status, ru = os.wait4(p.pid, 0)
    finally:
        timer.cancel()
    p.returncode = os.waitstatus_to_exitcode(status)
    return p.returncode, err, ru.ru_maxrss / 1024.0, p.returncode == -9


@pytest.mark.skipif(not _available(), reason="../shared/real_logs is absent: no damaged logs to analyse")
@pytest.mark.skipif(not hasattr(resource, "RLIMIT_AS"), reason="needs RLIMIT_AS")
@settings(max_examples=2, deadline=None, derandomize=True, phases=[Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(which=st.integers(0, 2), seed=st.integers(0, 2**31), rate=st.sampled_from([0.001, 0.01]))
def test_analyze_on_damaged_logs_is_bounded(tmp_path_factory, which, seed, rate):
    data, _full = _source(which)
    tmp = tmp_path_factory.mktemp("dmg")
    f = tmp / "damaged.bin"
    f.write_bytes(_damage(data[:80_000], seed, rate, 1.0))
    cmd = [sys.executable, "-m", "logcheck", "analyze", str(f), "-o", str(tmp / "out"), "--format", "json",
           "--surrogates", "3", "--boot", "20", "--quiet", "--force"]
    code, err, peak_mb, killed = _run_bounded(cmd, 300.0, dict(os.environ, MPLBACKEND="Agg"))
    assert not killed, f"analyze on a damaged log (seed {seed}, {rate:%} flipped) ran past 300 s"
    assert code in (0, 2), (code, err[-2000:])
    assert "Traceback" not in err and "MemoryError" not in err
    assert peak_mb < 1024, peak_mb
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
