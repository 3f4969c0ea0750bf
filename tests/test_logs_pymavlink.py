"""logcheck's readers against pymavlink's, message by message and field by field, on every real log.

pymavlink (pinned by the environment: 2.4.50) is the reference for message
counts and decoded values.  Where it cannot read a file (the ArduCopter 3.0.1
brownout text log: its GPS clock raises TypeError because 3.0.x GPS records
carry 'Time' but no 'Week') the test says so and compares against pymavlink
with that one clock method patched out.
"""

from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pytest

from logcheck.logs import read_raw
from conftest import real_log, real_log_paths

pymavlink = pytest.importorskip("pymavlink")
from pymavlink import DFReader, mavutil  # noqa: E402

BIN_LOGS = [
    "ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin",
    "ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin",
    "ac33dev_pxf_quad_nogps_althold_land_2014-10-20.bin",
    "ac402_chibios_quad_guided_hop_sample01.bin",
]
TEXT_LOGS = [
    "ac301_apm2_quad_underpowered_nogps.log",
    "ac31_apm2_quad_fence_rtl_crash.log",
]
BROWNOUT = "ac301_apm2_tradheli_auto_brownout_truncated.log"
TLOGS = [
    "ac34dev_pixhawk_quad_disarmed_no_gps_fix.tlog",
    "ac357_pixhawk_quad_auto_missions_2018-09-17.tlog",
    "ac3x_pixhawk_quad_five_flights_2015-07-05.tlog",
]



def _same(v, w) -> bool:
    if hasattr(w, "tolist"):
        w = w.tolist()
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, float) and isinstance(w, float) and math.isnan(v) and math.isnan(w):
        return True
    return v == w and type(v) is type(w) if isinstance(v, str) else v == w


def _compare_iter(reader, raw, limit_diffs=5):
    """Iterate pymavlink's reader; compare every field of every message with logcheck's tables."""
    cursor: dict[str, int] = {}
    diffs = []
    n = 0
    while True:
        m = reader.recv_msg()
        if m is None:
            break
        n += 1
        name = m.get_type()
        i = cursor.get(name, 0)
        cursor[name] = i + 1
        table = raw.tables[name]
        for c in m._fieldnames:
            v = getattr(m, c)
            w = table[c][i]
            if not _same(v, w):
                diffs.append((name, i, c, v, w))
                if len(diffs) >= limit_diffs:
                    return n, cursor, diffs
    return n, cursor, diffs


def test_every_real_log_is_covered():
    names = {p.name for p in real_log_paths()}
    if not names:
        pytest.skip("../shared/real_logs is absent")
    assert names == set(BIN_LOGS + TEXT_LOGS + [BROWNOUT] + TLOGS)


@pytest.mark.reallogs
@pytest.mark.parametrize("name", BIN_LOGS)
def test_dataflash_bin_equals_pymavlink(name):
    path = real_log(name)
    raw = read_raw(path)
    assert raw.format == "dataflash-bin"
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        ref = DFReader.DFReader_binary(str(path))
    n, cursor, diffs = _compare_iter(ref, raw)
    assert diffs == []
    # every message pymavlink returns, no more, no fewer
    assert cursor == raw.counts
    assert n == raw.n_messages
    # pymavlink's index counts a message whose header is there even when the file ends inside it;
    # logcheck counts whole messages only (the 4.0.2 sample ends 38 bytes into a CTUN).
    idx_counts = {ref.formats[t].name: c for t, c in enumerate(ref.counts) if c}
    for k, c in idx_counts.items():
        assert raw.counts[k] in (c, c - 1)
    assert sum(idx_counts.values()) - raw.n_messages == (1 if name.startswith("ac402") else 0)


@pytest.mark.reallogs
@pytest.mark.parametrize("name", TEXT_LOGS)
def test_dataflash_text_equals_pymavlink(name):
    path = real_log(name)
    raw = read_raw(path)
    assert raw.format == "dataflash-text"
    with contextlib.redirect_stdout(io.StringIO()):
        ref = DFReader.DFReader_text(str(path))
    n, cursor, diffs = _compare_iter(ref, raw)
    assert diffs == []
    assert cursor == raw.counts
    assert n == raw.n_messages


@pytest.mark.reallogs
def test_brownout_text_log_pymavlink_crashes_but_logcheck_reads_it(monkeypatch):
    path = real_log(BROWNOUT)
    # Stock pymavlink 2.4.50 cannot open this file: DFReaderClock_gps_interpolated calls
    # _gpsTimeToTime(None, None) for 3.0.x GPS records (Time, no Week) -> TypeError.
    with pytest.raises(TypeError):
        with contextlib.redirect_stdout(io.StringIO()):
            DFReader.DFReader_text(str(path))
    raw = read_raw(path)
    assert raw.counts["GPS"] == 620 and raw.counts["CTUN"] == 1234 and raw.n_messages == 4192
    assert raw.meta["clock"] == "gps"
    assert 170 < raw.meta["end_s"] - raw.meta["start_s"] < 176  # ~173 s of GPS time
    # Values against pymavlink with only its GPS clock hook disabled.
    monkeypatch.setattr(DFReader.DFReaderClock_gps_interpolated, "gps_message_arrived", lambda self, m: None)
    with contextlib.redirect_stdout(io.StringIO()):
        ref = DFReader.DFReader_text(str(path))
    n, cursor, diffs = _compare_iter(ref, raw)
    assert diffs == []
    assert cursor == raw.counts


def _tlog_reference(path):
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    counts: dict[str, int] = {}
    by_src: dict[str, list] = {}
    while True:
        m = conn.recv_msg()
        if m is None:
            break
        t = m.get_type()
        counts[t] = counts.get(t, 0) + 1
        if t != "BAD_DATA" and (m.get_srcSystem(), m.get_srcComponent()) == (1, 1):
            by_src.setdefault(t, []).append(m)
    return counts, by_src


@pytest.mark.reallogs
@pytest.mark.parametrize("name", TLOGS)
def test_tlog_equals_pymavlink(name):
    path = real_log(name)
    raw = read_raw(path)
    assert raw.format == "tlog"
    counts, by_src = _tlog_reference(path)
    bad = counts.pop("BAD_DATA", 0)
    assert raw.counts == counts
    assert raw.meta["bad_frames"] == bad
    assert raw.meta["vehicle_sysid"] == 1 and raw.meta["vehicle_compid"] == 1
    if name.startswith("ac3x"):
        # SOURCES.md: 76791 records parsed by pymavlink, 1314 of them BAD_DATA from the GCS (sysid 255, msgid 142)
        assert raw.n_messages + bad == 76791 and bad == 1314
        assert any("1314 MAVLink frames" in w and "sys 255" in w for w in raw.warnings)
    for t, msgs in by_src.items():
        table = raw.tables[t]
        assert len(table["time_s"]) == len(msgs)
        for f in msgs[0].get_fieldnames():
            ref = [getattr(m, f) for m in msgs]
            got = table[f]
            if isinstance(ref[0], float):
                np.testing.assert_array_equal(np.asarray(got, dtype=float), np.asarray(ref, dtype=float))
            else:
                assert [x.tolist() if hasattr(x, "tolist") else x for x in got] == ref
