"""The vectorised tlog decoder against pymavlink, packet by packet and field by field.

* every message of every real tlog: same packets in the same order, same
  type, source and every field pymavlink reports (``mavutil`` with the
  ``ardupilotmega`` dialect, as a user reads a tlog), and every field of the
  MAVLink 2 dialect (extensions included) against pymavlink's v20 decoder;
* MAVLink 2 written by pymavlink itself: trailing-zero truncation, extension
  fields, 24-bit message ids, signed packets, strings with NULs and non-ASCII
  bytes;
* the CRC routine bit for bit against pymavlink's ``x25crc``.
"""

from __future__ import annotations

import contextlib
import io
import math
import struct

import numpy as np
import pytest

from conftest import real_log

pytest.importorskip("pymavlink")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from logcheck.logs import read_raw  # noqa: E402
from logcheck.logs.mavlink_decode import MsgDef, msgdef  # noqa: E402
from logcheck.logs.mavlink_frame import crc_x25  # noqa: E402
from logcheck.logs.tlog import decode_messages  # noqa: E402

TLOGS = [
    "ac34dev_pixhawk_quad_disarmed_no_gps_fix.tlog",
    "ac357_pixhawk_quad_auto_missions_2018-09-17.tlog",
    "ac3x_pixhawk_quad_five_flights_2015-07-05.tlog",
]


def _py(v):
    return v.tolist() if hasattr(v, "tolist") else v


def _same(a, b) -> bool:
    a, b = _py(a), _py(b)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b if isinstance(a, str) or isinstance(b, str) else a == b


def _row_of(fr, msgs):
    row = np.full(len(fr.pos), -1, dtype=np.int64)
    for _mid, (idx, _cols) in msgs.items():
        row[idx] = np.arange(len(idx))
    return row


def _compare_with_connection(path, fr, msgs):
    """Walk pymavlink's messages in file order next to ours; returns (n compared, BAD_DATA count, diffs)."""
    order = np.flatnonzero(fr.ok | fr.unknown)
    row = _row_of(fr, msgs)
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    k = bad = 0
    diffs = []
    while True:
        m = conn.recv_msg()
        if m is None:
            break
        t = m.get_type()
        if t == "BAD_DATA":
            bad += 1
            continue
        rec = int(order[k])
        k += 1
        mid = int(fr.msgid[rec])
        hdr = m.get_header()
        if (hdr.msgId if not t.startswith("UNKNOWN") else mid, hdr.srcSystem, hdr.srcComponent) != (
                mid, int(fr.sysid[rec]), int(fr.compid[rec])):
            diffs.append((k, t, "header"))
            break
        if fr.unknown[rec]:
            assert t == f"UNKNOWN_{mid}"
            continue
        cols = msgs[mid][1]
        for f in m.get_fieldnames():
            if not _same(getattr(m, f), cols[f][row[rec]]):
                diffs.append((k, t, f, getattr(m, f), cols[f][row[rec]]))
        if len(diffs) > 5:
            break
    conn.close()
    return k, bad, diffs


def _compare_with_v20(data, fr, msgs):
    """Every field of the MAVLink 2 dialect (extensions too), pymavlink's decoder on each accepted packet."""
    dec = mav2.MAVLink(None)
    row = _row_of(fr, msgs)
    ends = fr.pos + 8 + np.where(fr.v2, fr.plen.astype(np.int64) + 12 + 13 * (np.frombuffer(data, np.uint8)[
        np.minimum(fr.pos + 10, len(data) - 1)] & 1), fr.plen.astype(np.int64) + 8)
    diffs = []
    n = 0
    for rec in np.flatnonzero(fr.ok).tolist():
        m = dec.decode(bytearray(data[int(fr.pos[rec]) + 8 : int(ends[rec])]))
        cols = msgs[int(fr.msgid[rec])][1]
        assert list(cols) == m.get_fieldnames()
        for f in m.get_fieldnames():
            if not _same(getattr(m, f), cols[f][row[rec]]):
                diffs.append((rec, m.get_type(), f))
        n += 1
        if len(diffs) > 5:
            break
    return n, diffs


@pytest.mark.reallogs
@pytest.mark.parametrize("name", TLOGS)
def test_every_message_of_a_real_tlog_equals_pymavlink(name):
    path = real_log(name)
    data = path.read_bytes()
    fr, msgs = decode_messages(data)
    n, bad, diffs = _compare_with_connection(path, fr, msgs)
    assert diffs == []
    assert n == int((fr.ok | fr.unknown).sum()) and n > 1000  # every packet pymavlink returns, no more
    assert bad == int((~fr.ok & ~fr.unknown).sum())
    n2, diffs2 = _compare_with_v20(data, fr, msgs)
    assert diffs2 == [] and n2 == int(fr.ok.sum())


@pytest.mark.reallogs
def test_reader_tables_are_the_vehicle_rows_of_the_decoder():
    path = real_log(TLOGS[2])
    raw = read_raw(path)
    fr, msgs = decode_messages(path.read_bytes())
    veh = (fr.sysid == raw.meta["vehicle_sysid"]) & (fr.compid == raw.meta["vehicle_compid"])
    for mid, (idx, cols) in msgs.items():
        md = msgdef(mid)
        sel = veh[idx]
        if not sel.any():
            assert md.name not in raw.tables
            continue
        tab = raw.tables[md.name]
        assert len(tab["time_s"]) == int(sel.sum())
        for f, v in cols.items():
            np.testing.assert_array_equal(tab[f], v[sel])
        assert np.all(np.diff(tab["time_s"]) >= 0)


# --------------------------------------------------------------------------- MAVLink 2


class _Sink:
    def __init__(self):
        self.data = b""

    def write(self, b):
        self.data += b


def _pymavlink_truncates() -> bool:
    """Whether this pymavlink drops a MAVLink 2 payload's trailing zero bytes when it packs one."""
    mav = mav2.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    mav.WIRE_PROTOCOL_VERSION = "2.0"
    pkt = mav.sys_status_encode(0, 0, 0, 500, 12000, -1, 90, 0, 0, 0, 0, 0, 0).pack(mav)
    return pkt[0] == 0xFD and pkt[1] < msgdef(1).size


def _v2_tlog() -> bytes:
    """A tlog of MAVLink 2 packets made by pymavlink: truncation, extensions, big ids, signing, odd strings."""
    out = b""
    t_us = 1_700_000_000_000_000
    veh = mav2.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    veh.WIRE_PROTOCOL_VERSION = "2.0"
    signed = mav2.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    signed.signing.secret_key = bytes(range(32))
    signed.signing.sign_outgoing = True
    signed.signing.link_id = 3
    signed.signing.timestamp = 1234567
    rng = np.random.default_rng(7)
    for k in range(40):
        pkts = [
            veh.heartbeat_encode(2, 3, 81 | (128 if k > 10 else 0), 5, 4).pack(veh),
            veh.attitude_encode(100 * k, *rng.normal(size=6).astype(np.float32).tolist()).pack(veh),
            # zeros at the end of the payload: MAVLink 2 drops them on the wire
            veh.sys_status_encode(0, 0, 0, 500, 12000 + k, -1, 90, 0, 0, 0, 0, 0, 0).pack(veh),
            # extension fields (yaw, ...) set
            veh.gps_raw_int_encode(10**6 * k, 3, 473977420 + k, 85455940, 500000, 120, 150, 50, 9000, 12,
                                   k * 10, 1500, 2500, 3000, 100, 4500).pack(veh),
            veh.statustext_encode(4, b"ab\x00cd" if k % 2 else bytes([0x41, 0xFF, 0x42]) + b"xyz", k, 0).pack(veh),
            veh.param_value_encode(b"ATC_RAT_RLL_P", 0.135 + k, 9, 700, k).pack(veh),
            # a 24-bit message id with arrays
            veh.esc_telemetry_1_to_4_encode([20, 21, 22, 23], [1200, 1100, 1000, 900], [10, 11, 12, 13],
                                            [100, 200, 300, 400], [1, 2, 3, 4], [5, 6, 7, 8]).pack(veh),
            signed.vfr_hud_encode(1.5, 2.5, 90, 55, 10.0 + k, 0.25).pack(signed),
            # uint64 and int64-sized fields
            veh.system_time_encode(1_700_000_000_000_000 + k, 1000 * k).pack(veh),
        ]
        for p in pkts:
            out += struct.pack(">Q", t_us) + p
            t_us += 20_000
    return out


def test_mavlink2_truncation_extensions_signing_equal_pymavlink(tmp_path):
    data = _v2_tlog()
    path = tmp_path / "v2.tlog"
    path.write_bytes(data)
    fr, msgs = decode_messages(data)
    assert fr.v2.all() and fr.ok.all() and fr.bytes_skipped == 0
    if _pymavlink_truncates():  # SYS_STATUS really was truncated (older pymavlink, e.g. 2.4.42, sends it whole)
        assert (fr.plen[fr.msgid == 1] < msgdef(1).size).all()
    ids = set(np.unique(fr.msgid).tolist())
    assert 11030 in ids
    with contextlib.redirect_stdout(io.StringIO()):
        n, bad, diffs = _compare_with_connection(path, fr, msgs)
    assert diffs == [] and bad == 0 and n == len(fr.pos) == 40 * 9
    n2, diffs2 = _compare_with_v20(data, fr, msgs)
    assert diffs2 == [] and n2 == 40 * 9
    st = msgs[253][1]["text"]
    assert st[1] == "ab" and st[0] == "A\ufffdBxyz"
    raw = read_raw(path)
    assert raw.tables["VFR_HUD"]["alt"].tolist() == [np.float32(10.0 + k) for k in range(40)]
    assert raw.counts["ESC_TELEMETRY_1_TO_4"] == 40 and raw.meta["bad_frames"] == 0


def test_columns_viewed_from_the_records_equal_the_copying_decoder():
    # decode_messages leaves each id's columns as views of its records (RecordColumns); they must equal what
    # the column-copying decoder gives for the same packets, and behave as a mapping in the dialect's order
    from logcheck.logs.mavlink_decode import RecordColumns, decode

    data = _v2_tlog()
    u8 = np.frombuffer(data, dtype=np.uint8)
    fr, msgs = decode_messages(data)
    assert len(msgs) == 9
    for mid, (idx, cols) in msgs.items():
        md = msgdef(mid)
        assert isinstance(cols, RecordColumns)
        assert list(cols) == [f for f, _k, _n in md.fields] and len(cols) == len(md.fields)
        assert "no_such_field" not in cols
        with pytest.raises(KeyError):
            cols["no_such_field"]
        ref = decode(u8, fr.payload_start[idx], fr.plen[idx], md)
        assert list(ref) == list(cols)
        for f, v in cols.items():
            assert v.dtype == ref[f].dtype and v.shape == ref[f].shape
            assert _same(v, ref[f]), (md.name, f)


def test_a_changed_byte_fails_the_crc_and_only_that_packet_is_lost(tmp_path):
    data = bytearray(_v2_tlog())
    fr0, _ = decode_messages(bytes(data))
    i = 17
    data[int(fr0.pos[i]) + 8 + 10 + 2] ^= 0x10  # inside the payload of record 17
    fr, msgs = decode_messages(bytes(data))
    assert len(fr.pos) == len(fr0.pos) and not fr.ok[i] and fr.ok.sum() == len(fr.pos) - 1


def test_crc_equals_pymavlink_x25crc():
    rng = np.random.default_rng(3)
    u8 = rng.integers(0, 256, 20000, dtype=np.uint8)
    start = rng.integers(0, 19000, 500)
    length = rng.integers(0, 300, 500)
    extra = rng.integers(0, 256, 500).astype(np.uint8)
    got = crc_x25(u8, start, length, extra, chunk=64)
    ref = [mav2.x25crc(bytearray(u8[s : s + n].tobytes()) + bytes([e])).crc for s, n, e in zip(start, length, extra)]
    assert got.tolist() == ref


def test_crc_of_few_packets_equals_pymavlink_x25crc():
    # few packets of MAVLink's lengths take the table-per-distance path (_crc_linear); more take the passes
    from logcheck.logs.mavlink_frame import _crc_linear

    rng = np.random.default_rng(4)
    u8 = rng.integers(0, 256, 20000, dtype=np.uint8)
    start = rng.integers(0, 19000, 200)
    length = np.append(rng.integers(0, 265, 199), 264)
    extra = rng.integers(0, 256, 200).astype(np.uint8)
    ref = [mav2.x25crc(bytearray(u8[s : s + n].tobytes()) + bytes([e])).crc for s, n, e in zip(start, length, extra)]
    assert crc_x25(u8, start, length, extra).tolist() == ref
    assert _crc_linear(u8, start, length, extra).tolist() == ref
    many = np.tile(np.arange(200), 3)  # more covered bytes than the linear path takes
    assert crc_x25(u8, start[many], length[many], extra[many]).tolist() == [ref[i] for i in many.tolist()]


def test_char_fields_follow_pymavlink_rule_on_odd_bytes():
    # cut at the first NUL, ASCII with U+FFFD for other bytes, whatever mix of NULs and high bytes a row has
    from logcheck.logs.mavlink_decode import _decode_strings

    rng = np.random.default_rng(5)
    for width in (1, 2, 5, 16, 50):
        for pool in ([0, 0, 0x41, 0x42, 0x80, 0xFF, 0x7F, 1], list(range(1, 128))):
            col = rng.choice(pool, size=(300, width)).astype(np.uint8).view(f"S{width}").reshape(-1)
            got = _decode_strings(col).tolist()
            assert got == [b.split(b"\x00", 1)[0].decode("ascii", errors="replace") for b in col.tolist()]
            assert all(type(v) is str for v in got)


def test_every_dialect_message_maps_onto_a_numpy_dtype():
    # the decoder needs no hand-written definition and no per-message fallback: every class of the dialect maps
    for mid, cls in mav2.mavlink_map.items():
        md = msgdef(mid)
        assert isinstance(md, MsgDef) and md.size == cls.unpacker.size and md.crc_extra == cls.crc_extra
        assert [f for f, _k, _n in md.fields] == list(cls.fieldnames)
        # a payload of counting bytes decodes like pymavlink
        payload = ((np.arange(md.size) * 7 + 1) % 256).astype(np.uint8).tobytes()
        ref = cls.unpacker.unpack(payload)
        rec = np.frombuffer(payload, np.uint8).view(md.dtype)[0]
        flat = []
        for f in cls.ordered_fieldnames:
            v = rec[f]
            flat.extend(v.tolist() if getattr(v, "ndim", 0) else [v.item() if hasattr(v, "item") else v])
        for a, b in zip(flat, ref):
            assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))
