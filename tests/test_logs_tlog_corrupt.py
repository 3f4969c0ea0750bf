"""Damaged and hostile tlogs: every intact packet recovered, damaged timestamps dropped, memory bounded.

The reference is the intact file's own decode (checked against pymavlink in
test_logs_tlog_decode.py): after a cut or flipped bytes, every record none of
whose bytes changed must come back with the same values, and a packet whose
only damage is in its 8-byte tlog timestamp must come back too, with that
timestamp ignored and counted.
"""

from __future__ import annotations

import struct
import tracemalloc

import numpy as np
import pytest

from conftest import real_log

pytest.importorskip("pymavlink")
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from logcheck.errors import LogFormatError  # noqa: E402
from logcheck.logs import read_raw  # noqa: E402
from logcheck.logs.mavlink_decode import crc_extra_of  # noqa: E402
from logcheck.logs.mavlink_frame import frame_tlog  # noqa: E402
from logcheck.logs.tlog import decode_messages  # noqa: E402

AUTO = "ac357_pixhawk_quad_auto_missions_2018-09-17.tlog"
FIVE = "ac3x_pixhawk_quad_five_flights_2015-07-05.tlog"


def _ends(data: bytes, fr) -> np.ndarray:
    u8 = np.frombuffer(data, np.uint8)
    plen = fr.plen.astype(np.int64)
    return fr.pos + 8 + np.where(fr.v2, plen + 12 + 13 * (u8[np.minimum(fr.pos + 10, len(u8) - 1)] & 1), plen + 8)


def _values(msgs, fr):
    """{record offset: (msgid, tuple of field values)} of the valid packets."""
    out = {}
    for mid, (idx, cols) in msgs.items():
        lists = [c.tolist() for c in cols.values()]
        for k, rec in enumerate(idx.tolist()):
            out[int(fr.pos[rec])] = (mid, tuple(str(col[k]) for col in lists))
    return out


@pytest.mark.reallogs
@pytest.mark.parametrize("name", [AUTO, FIVE])
def test_framing_does_not_depend_on_the_window(name):
    data = real_log(name).read_bytes()
    u8 = np.frombuffer(data, np.uint8)
    a = frame_tlog(u8, crc_extra_of)
    for w in (4096, 50_000):
        b = frame_tlog(u8, crc_extra_of, window=w)
        assert np.array_equal(a.pos, b.pos) and np.array_equal(a.ok, b.ok) and np.array_equal(a.ts_ok, b.ts_ok)
        assert (a.bytes_skipped, a.skip_places, a.tail_bytes) == (b.bytes_skipped, b.skip_places, b.tail_bytes)


@pytest.mark.reallogs
def test_a_cut_at_any_offset_keeps_every_whole_record_before_it():
    data = real_log(AUTO).read_bytes()
    fr0, msgs0 = decode_messages(data)
    ends0 = _ends(data, fr0)
    vals0 = _values(msgs0, fr0)
    rng = np.random.default_rng(20261217)
    for cut in sorted(rng.integers(200, len(data), 25).tolist()):
        fr, msgs = decode_messages(data[:cut])
        want = fr0.pos[ends0 <= cut]
        assert np.array_equal(fr.pos, want), cut
        assert np.array_equal(fr.ok, fr0.ok[ends0 <= cut])
        inside = bool(((fr0.pos < cut) & (ends0 > cut)).any())
        assert fr.tail_bytes == (cut - int(fr0.pos[(fr0.pos < cut) & (ends0 > cut)][0]) if inside else 0)
        assert fr.bytes_skipped == 0
        vals = _values(msgs, fr)
        assert all(vals0[p] == v for p, v in vals.items())


@pytest.mark.reallogs
@pytest.mark.parametrize("seed", range(6))
def test_flipped_bytes_lose_only_the_damaged_packets(seed):
    data = real_log(AUTO).read_bytes()
    fr0, msgs0 = decode_messages(data)
    ends0 = _ends(data, fr0)
    vals0 = _values(msgs0, fr0)
    rng = np.random.default_rng(seed)
    flips = np.unique(rng.integers(0, len(data), 40))
    bad = bytearray(data)
    for f in flips.tolist():
        bad[f] ^= int(rng.integers(1, 256))
    fr, msgs = decode_messages(bytes(bad))
    # which original records were touched, and where
    first = np.searchsorted(flips, fr0.pos)
    hit_any = (first < len(flips)) & (flips[np.minimum(first, len(flips) - 1)] < ends0)
    first_pkt = np.searchsorted(flips, fr0.pos + 8)
    hit_pkt = (first_pkt < len(flips)) & (flips[np.minimum(first_pkt, len(flips) - 1)] < ends0)
    got = set(fr.pos[fr.ok].tolist())
    intact = fr0.pos[fr0.ok & ~hit_any]
    assert set(intact.tolist()) <= got
    # a packet whose only damage is its tlog timestamp is kept too
    ts_only = fr0.pos[fr0.ok & hit_any & ~hit_pkt]
    assert set(ts_only.tolist()) <= got
    vals = _values(msgs, fr)
    assert all(vals[p] == vals0[p] for p in fr0.pos[fr0.ok & ~hit_pkt].tolist())
    # nothing that was not in the file is invented: every valid packet is an original one
    assert got <= set(fr0.pos[fr0.ok].tolist()) | set(fr0.pos[hit_pkt].tolist())
    raw = read_raw("damaged.tlog", bytes(bad))
    assert raw.n_messages >= int((fr0.ok & ~hit_pkt).sum())


@pytest.mark.reallogs
def test_damaged_timestamps_are_dropped_and_counted():
    data = real_log(AUTO).read_bytes()
    full = read_raw("intact.tlog", data)
    fr0, _ = decode_messages(data)
    bad = bytearray(data)
    a, b = int(fr0.pos[5000]), int(fr0.pos[9000])
    bad[a] ^= 0xFF  # top byte: year far outside 1990-2100
    bad[b + 3] ^= 0x40  # a plausible date, but hours away from its neighbours
    raw = read_raw("damaged.tlog", bytes(bad))
    assert raw.n_messages == full.n_messages
    assert raw.meta["bad_timestamps"] == 2
    assert any("2 tlog timestamp(s) damaged (1 implausible, 1 isolated jumps)" in w for w in raw.warnings)
    for name, tab in raw.tables.items():
        w = tab["wall_unix_s"]
        assert np.all(np.abs(w - full.tables[name]["wall_unix_s"]) < 5.0), name
        np.testing.assert_array_equal(tab["time_s"], full.tables[name]["time_s"])


# --------------------------------------------------------------------------- hostile input


def _head() -> bytes:
    """Three valid records (so that the file is recognised as a tlog)."""
    veh = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    out = b""
    for k in range(3):
        out += struct.pack(">Q", 1_700_000_000_000_000 + k) + veh.heartbeat_encode(2, 3, 81, 5, 4).pack(veh)
    return out


def _max_len_bad_stream(size: int) -> bytes:
    """Chained MAVLink 2 records of the maximal length (255-byte payload, signed), every CRC wrong."""
    rec = bytearray(struct.pack(">Q", 1_700_000_000_000_000) + bytes([0xFD, 255, 1, 0, 0, 1, 1, 0, 0, 0]))
    rec += bytes(range(255)) + b"\x00\x00" + bytes(13)
    return bytes(rec) * (size // len(rec))


def _max_len_valid_stream(size: int) -> bytes:
    """Valid maximal MAVLink 2 packets (ENCAPSULATED_DATA, 255-byte payload) from the vehicle."""
    veh = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    veh.WIRE_PROTOCOL_VERSION = "2.0"
    pkt = veh.encapsulated_data_encode(7, list(range(1, 254))).pack(veh)
    rec = struct.pack(">Q", 1_700_000_000_000_000) + pkt
    return rec * (size // len(rec))


def _truncated_stream(size: int) -> bytes:
    """Valid MAVLink 2 packets whose 255-byte payload is all zeros: 1 byte on the wire (worst amplification)."""
    veh = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    veh.WIRE_PROTOCOL_VERSION = "2.0"
    pkt = veh.encapsulated_data_encode(0, [0] * 253).pack(veh)
    rec = struct.pack(">Q", 1_700_000_000_000_000) + pkt
    return rec * (size // len(rec))


def _short_stream(size: int) -> bytes:
    """Valid HEARTBEATs of the vehicle and of a GCS, alternating: the most records per byte a valid stream has,
    so the per-record arrays weigh most against the file."""
    veh = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    unit = b"".join(struct.pack(">Q", 1_700_000_000_000_000 + 1000 * k)
                    + (veh.heartbeat_encode(2, 3, 81, 5, 4).pack(veh) if k % 2 == 0
                       else gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs)) for k in range(4))
    return unit * (size // len(unit))


def _dense(size: int) -> bytes:
    """Every other byte starts something that looks like a record (plausible timestamp, packet marker)."""
    return (b"\x10" * 8 + b"\xfe" * 8) * (size // 16)


SIZE = 4_000_000


@pytest.mark.parametrize("body,bound", [
    (lambda: bytes(SIZE), 2.5),
    (lambda: np.random.default_rng(11).integers(0, 256, SIZE, dtype=np.uint8).tobytes(), 2.5),
    (lambda: _dense(SIZE), 2.5),
    (lambda: _max_len_bad_stream(SIZE), 2.5),
    (lambda: _max_len_valid_stream(SIZE), 3.5),
    # valid packets MAVLink 2 cut to 1 byte on the wire: their decoded rows would be 13x the file, but the
    # read decodes no column (2.9x: the per-record arrays of the many short records)
    (lambda: _truncated_stream(SIZE), 4.0),
], ids=["zeros", "garbage", "dense-candidates", "max-length-bad-crc", "max-length-valid", "zero-truncated"])
def test_memory_of_a_hostile_tlog_is_bounded(body, bound):
    data = _head() + body()
    tracemalloc.start()
    try:
        try:
            raw = read_raw("hostile.tlog", data)
        except LogFormatError:
            raw = None
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < bound * len(data) + 8e6, (peak / len(data))
    if raw is not None:
        assert raw.counts.get("HEARTBEAT", 0) == 3


@pytest.mark.parametrize("body,bound", [
    (lambda: _max_len_valid_stream(SIZE), 3.0),
    # the 253-byte data column alone is 12x the file; the gather adds one step of rows, not a second copy
    (lambda: _truncated_stream(SIZE), 22.0),
    (lambda: _short_stream(SIZE), 3.5),
], ids=["max-length-valid", "zero-truncated", "short-packets"])
def test_memory_of_every_column_of_a_hostile_tlog_is_bounded(body, bound):
    """The tables are decoded when used: reading every column of every table stays a small multiple of the
    decoded values (19x the file for the zero-truncated packets, 2x for the others)."""
    data = _head() + body()
    tracemalloc.start()
    try:
        raw = read_raw("hostile.tlog", data)
        n = sum(len(tab[c]) for tab in raw.tables.values() for c in tab)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert n > 0 and peak < bound * len(data) + 8e6, (peak / len(data))


@pytest.mark.parametrize("body,bound", [
    (lambda: np.random.default_rng(12).integers(0, 256, SIZE, dtype=np.uint8).tobytes(), 1.5),
    (lambda: _max_len_bad_stream(SIZE), 1.5),
    (lambda: _max_len_valid_stream(SIZE), 2.5),
    # per-record arrays dominate: each must be held once (2.3x; 5.4x when they were concatenated and then cast)
    (lambda: _short_stream(SIZE), 3.5),
], ids=["garbage", "max-length-bad-crc", "max-length-valid", "short-packets"])
def test_memory_of_a_hostile_tlog_read_from_its_file_is_bounded(tmp_path, body, bound):
    """Read from the file (memory-mapped, streamed), the traced allocations are the decoded tables and one
    window's temporaries: no copy of the file, and no per-record array held twice."""
    path = tmp_path / "hostile.tlog"
    path.write_bytes(_head() + body())
    size = path.stat().st_size
    tracemalloc.start()
    try:
        try:
            raw = read_raw(path)
        except LogFormatError:
            raw = None
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < bound * size + 4e6, (peak / size)
    if raw is not None:
        assert raw.counts.get("HEARTBEAT", 0) >= 3


# --------------------------------------------------------------------------- the reader's block-wise time helpers


def _walls(rng, n: int) -> np.ndarray:
    """A wall clock with NaN runs (leading, inside, trailing), spikes and backwards steps."""
    t = 1.7e9 + np.cumsum(rng.exponential(0.02, n))
    t[rng.integers(0, n, n // 50)] += rng.choice([-30.0, 5.0, 400.0], n // 50)
    for a in rng.integers(0, n, 3):  # steps back that last (a reboot, joined logs)
        t[a:] -= 100.0
    for _ in range(6):
        a = int(rng.integers(0, n))
        t[a : a + int(rng.integers(1, 300))] = np.nan
    t[: int(rng.integers(0, 40))] = np.nan
    return t


@pytest.mark.parametrize("seed", range(6))
def test_block_wise_time_helpers_match_the_one_pass_ones(seed):
    from logcheck.logs import tlog
    from logcheck.logs.timebase import drop_time_outliers, fill_forward, make_monotonic

    rng = np.random.default_rng(seed)
    for n, block in [(0, 8), (1, 8), (5, 2), (3000, 64), (3000, 257), (20000, 1000)]:
        t = _walls(rng, n) if n else np.zeros(0)
        fin = np.flatnonzero(np.isfinite(t))
        ref = t.copy()
        ref[fin[np.isnan(drop_time_outliers(t[fin])[0])]] = np.nan
        got = t.copy()
        n_out = tlog._drop_wall_outliers(got, block=block)
        assert np.array_equal(got, ref, equal_nan=True) and n_out == int(np.isnan(ref).sum() - np.isnan(t).sum())
        filled = tlog._fill_forward(got.copy(), block=block)
        ref_f = fill_forward(got)[0] if np.isfinite(got).any() else got
        assert np.array_equal(filled, ref_f, equal_nan=True)
        mono, jumps = make_monotonic(filled.copy(), copy=False, block=block)
        ref_m, ref_j = make_monotonic(filled)
        assert np.array_equal(mono, ref_m, equal_nan=True) and jumps == ref_j
        assert tlog._finite_range(filled, block=block) == (
            (float(np.nanmin(filled)), float(np.nanmax(filled))) if np.isfinite(filled).any() else (None, None))
    all_nan = np.full(100, np.nan)
    assert np.isnan(tlog._fill_forward(all_nan.copy(), block=7)).all()
