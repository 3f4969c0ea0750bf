"""The tlog reader's tables, decoded column by column from the log when first used.

* every column equals the decoder's (which equals pymavlink's, see
  test_logs_tlog_decode.py), read from a memory-mapped file and from bytes;
* ``time_s`` equals a one-pass time base built here from the decoded
  ``time_boot_ms`` (reboot shifts included), ``wall_unix_s`` the records'
  timestamps, with a damaged timestamp replaced by the previous record's;
* a gather keeps at most one span of the file resident and its temporaries
  to one step of rows, whatever the records' size on the wire.
"""

from __future__ import annotations

import struct
import sys
import tracemalloc

import numpy as np
import pytest

pytest.importorskip("pymavlink")
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from logcheck.logs import read_raw  # noqa: E402
from logcheck.logs import tlog_tables  # noqa: E402
from logcheck.logs.mavlink_decode import msgdef  # noqa: E402
from logcheck.logs.tlog import decode_messages  # noqa: E402
from logcheck.logs.timebase import fill_forward, make_monotonic  # noqa: E402
from test_logs_tlog_decode import _v2_tlog  # noqa: E402


def _reference(data: bytes):
    """Per vehicle message type: the decoder's columns, and ``time_s`` / ``wall_unix_s`` built in one pass."""
    fr, msgs = decode_messages(data)
    veh = fr.ok & (fr.sysid == 1) & (fr.compid == 1)
    rank = np.cumsum(veh) - 1
    t = np.full(int(veh.sum()), np.nan)
    for mid, (idx, cols) in msgs.items():
        if "time_boot_ms" in cols:
            sel = veh[idx]
            t[rank[idx[sel]]] = cols["time_boot_ms"][sel] / 1000.0
    t, _lead = fill_forward(t)
    t, jumps = make_monotonic(t)
    wall = fr.ts_us.astype(np.float64) / 1e6
    for i in np.flatnonzero(~fr.ts_ok).tolist():  # a damaged timestamp: the previous record's receive time
        wall[i] = wall[i - 1]
    out = {}
    for mid, (idx, cols) in msgs.items():
        sel = veh[idx]
        tab = {f: v[sel] for f, v in cols.items()}
        tt = t[rank[idx[sel]]]
        tab["time_s"] = np.maximum.accumulate(tt)
        tab["wall_unix_s"] = wall[idx[sel]]
        out[msgdef(mid).name] = tab
    return out, jumps


def _assert_same_tables(raw, ref):
    assert list(raw.tables) == sorted(ref, key=lambda name: next(i for i, c in mav2.mavlink_map.items()
                                                               if c.msgname == name))
    for name, cols in ref.items():
        tab = raw.tables[name]
        assert list(tab) == list(cols)
        for f, v in cols.items():
            got = tab[f]
            assert got.dtype == v.dtype and got.shape == v.shape, (name, f)
            if v.dtype == object:
                assert got.tolist() == v.tolist(), (name, f)
            else:
                assert got.tobytes() == v.tobytes(), (name, f)  # the same bits


def _long_v2_tlog(copies: int = 6) -> bytes:
    """The MAVLink 2 tlog of test_logs_tlog_decode.py again and again: time_boot_ms restarts (reboots), and
    the file is larger than what read_raw sniffs, so it is memory-mapped."""
    one = _v2_tlog()
    out = bytearray()
    for k in range(copies):
        block = bytearray(one)
        fr, _ = decode_messages(bytes(one))
        for p in fr.pos.tolist():  # shift the receive times so that they keep increasing
            ts = struct.unpack(">Q", block[p : p + 8])[0] + k * 60_000_000
            block[p : p + 8] = struct.pack(">Q", ts)
        out += block
    return bytes(out)


def test_every_lazy_column_equals_the_decoder_from_a_map_and_from_bytes(tmp_path):
    data = _long_v2_tlog()
    path = tmp_path / "v2.tlog"
    path.write_bytes(data)
    ref, jumps = _reference(data)
    assert len(jumps) >= 5  # each copy restarts time_boot_ms (and SYSTEM_TIME's runs ahead): shifts are exercised
    raw = read_raw(path)
    assert isinstance(raw.tables, tlog_tables.TlogTables)
    assert raw.tables._release._mm is not None  # really read from the memory map
    _assert_same_tables(raw, ref)
    _assert_same_tables(read_raw(path, data), ref)


def test_a_damaged_timestamp_takes_the_previous_records_time(tmp_path):
    data = bytearray(_long_v2_tlog(2))
    fr, _ = decode_messages(bytes(data))
    hit = [11, 200, 401]
    for i in hit:
        data[int(fr.pos[i])] ^= 0x80  # the top byte: a year far outside 1990-2100
    fr2, _ = decode_messages(bytes(data))
    assert (~fr2.ts_ok).sum() == len(hit) and fr2.ok.all()  # the packets are kept, their timestamps not
    ref, _jumps = _reference(bytes(data))
    raw = read_raw("damaged.tlog", bytes(data))
    assert raw.meta["bad_timestamps"] == len(hit)
    _assert_same_tables(raw, ref)


def test_spans_cover_the_offsets_in_bounded_slices():
    rng = np.random.default_rng(5)
    off = np.sort(rng.integers(0, 10**7, 50_000))
    for span, rows in [(1 << 20, 1 << 15), (1 << 16, 100), (10**8, 7), (1, 1 << 15)]:
        got = list(tlog_tables.spans(off, span, rows))
        assert got[0][0] == 0 and got[-1][1] == len(off)
        assert all(a < b for a, b in got) and all(b == c for (_a, b), (c, _d) in zip(got, got[1:]))
        assert all(b - a <= rows for a, b in got)
        assert all(int(off[b - 1]) - int(off[a]) < span or b - a == 1 for a, b in got)
    assert list(tlog_tables.spans(off[:0])) == []


def _mapped_rss(path) -> int:
    """Resident bytes of this process's mappings of ``path`` (Linux ``/proc/self/smaps``)."""
    total, inside = 0, False
    with open("/proc/self/smaps") as fh:
        for line in fh:
            head = line.split()
            if head and "-" in head[0] and len(head) >= 5 and not head[0].endswith(":"):
                inside = len(head) >= 6 and head[5] == str(path)
            elif inside and line.startswith("Rss:"):
                total += int(head[1]) * 1024
    return total


def _attitude_stream(size: int) -> bytes:
    veh = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    unit = b""
    for k in range(20):
        unit += struct.pack(">Q", 1_700_000_000_000_000 + 1000 * k) + veh.heartbeat_encode(2, 3, 81, 5, 4).pack(veh)
        unit += struct.pack(">Q", 1_700_000_000_000_500 + 1000 * k) + veh.attitude_encode(
            10 * k, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0).pack(veh)
    return unit * (size // len(unit))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/smaps")
def test_a_column_gather_keeps_one_span_of_the_file_resident(tmp_path, monkeypatch):
    path = tmp_path / "long.tlog"
    path.write_bytes(_attitude_stream(24_000_000))
    span = 1 << 22
    monkeypatch.setattr(tlog_tables, "SPAN", span)
    raw = read_raw(path)
    assert _mapped_rss(path) < span  # the read has handed its pages back
    seen = []
    release = raw.tables._release

    class Watch:
        def __call__(self, start, end):
            seen.append(_mapped_rss(path))  # just before the pages of this step are handed back
            release(start, end)

    raw.tables._release = Watch()
    roll = raw.tables["ATTITUDE"]["roll"]
    assert len(roll) > 100_000 and (roll == np.float32(0.1)).all()
    # many steps, each holding at most one span and the pages mapped around its ends (without handing them
    # back, the last steps would see the 24 MB file resident)
    assert len(seen) >= 6
    assert max(seen) <= span + (2 << 20), max(seen)
    assert _mapped_rss(path) < span


def test_a_column_of_zero_truncated_packets_is_gathered_in_bounded_steps():
    """Valid MAVLink 2 packets whose 255-byte payload is all zeros are 1 byte on the wire: a gather of whole
    payloads would need 13 times the file, a gather of one field only that field and one step of rows."""
    veh = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    veh.WIRE_PROTOCOL_VERSION = "2.0"
    head = struct.pack(">Q", 1_700_000_000_000_000) + veh.heartbeat_encode(2, 3, 81, 5, 4).pack(veh)
    rec = struct.pack(">Q", 1_700_000_000_000_000) + veh.encapsulated_data_encode(0, [0] * 253).pack(veh)
    data = head * 3 + rec * (4_000_000 // len(rec))
    raw = read_raw("zeros.tlog", data)
    tab = raw.tables["ENCAPSULATED_DATA"]
    m = len(tab["time_s"])
    tracemalloc.start()
    try:
        seq = tab["seqnr"]
        peak_small = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        before = tracemalloc.get_traced_memory()[0]
        big = tab["data"]
        peak_big = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    assert (seq == 0).all() and big.shape == (m, 253) and not big.any()
    # one uint16 per message plus one step's offsets and headers (about 100 bytes a row); not a (m, 253) block
    assert peak_small < 4 * m + 4e6, peak_small
    # the column itself plus one step of rows (twice 253 bytes a row, and the rest), not two copies of the column
    assert peak_big < big.nbytes + 2 * 253 * 32768 + 4e6, (peak_big, big.nbytes)
