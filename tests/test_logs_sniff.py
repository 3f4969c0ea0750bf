"""Format detection from content, and small synthetic cases of each reader with known answers."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from logcheck.errors import LogFormatError
from logcheck.logs import read_raw, sniff_format
from logcheck.logs.dataflash_bin import parse_fmt_body
from logcheck.logs.timebase import drop_time_outliers, fill_forward, make_monotonic
from conftest import real_log, real_log_paths

EXPECTED = {
    ".bin": "dataflash-bin",
    ".tlog": "tlog",
}


@pytest.mark.reallogs
def test_every_real_log_is_sniffed_from_content():
    paths = real_log_paths()
    if not paths:
        pytest.skip("../shared/real_logs is absent")
    for p in paths:
        fmt = sniff_format(p.read_bytes())
        want = EXPECTED.get(p.suffix, "dataflash-text")
        assert fmt == want, p.name


@pytest.mark.reallogs
def test_extension_is_ignored(tmp_path):
    src = real_log("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin").read_bytes()
    f = tmp_path / "renamed.tlog"
    f.write_bytes(src)
    assert read_raw(f).format == "dataflash-bin"


def _fmt_msg(mtype: int, length: int, name: str, fmt: str, cols: str) -> bytes:
    return (b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", mtype, length, name.encode(), fmt.encode(), cols.encode()))


def _fmt_fmt() -> bytes:
    return _fmt_msg(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")


def test_synthetic_dataflash_scaling_and_untimestamped_messages():
    """A hand-built log: every format character's scaling, and MODE/EV timed from the message before them."""
    fmt_t = _fmt_msg(1, 3 + 4 + 2 + 2 + 4 + 4 + 4 + 1, "TST", "IcCeELM", "TimeMS,c,C,e,E,L,M")
    fmt_ev = _fmt_msg(2, 4, "EV", "B", "Id")
    body = b""
    vals = [(1000, -12345, 54321, -1234567, 3000000000, -353623738, -3), (1500, 1, 2, 3, 4, 5, 6)]
    for v in vals:
        body += b"\xa3\x95\x01" + struct.pack("<IhHiIib", *v)
        body += b"\xa3\x95\x02" + struct.pack("<B", 10)
    data = _fmt_fmt() + fmt_t + fmt_ev + body
    raw = read_raw("synthetic.bin", data)
    t = raw.tables["TST"]
    assert raw.counts == {"FMT": 3, "TST": 2, "EV": 2}
    assert t["c"][0] == -123.45 and t["C"][0] == 543.21 and t["e"][0] == -12345.67 and t["E"][0] == 30000000.0
    assert t["L"][0] == -35.3623738 and t["M"][0] == -3
    np.testing.assert_array_equal(raw.tables["EV"]["time_s"], [1.0, 1.5])
    np.testing.assert_array_equal(t["time_s"], [1.0, 1.5])
    assert raw.warnings == []


def test_fmt_validation():
    ok, note = parse_fmt_body(_fmt_msg(5, 3 + 8, "ABC", "Qf"[:1], "TimeUS")[3:])
    assert ok is not None and note is None and ok.length == 11
    bad_name, why = parse_fmt_body(_fmt_msg(5, 11, "A\x01C", "Q", "TimeUS")[3:])
    assert bad_name is None and why == "bad name"
    bad_char, why = parse_fmt_body(_fmt_msg(5, 11, "ABC", "Qx", "TimeUS,X")[3:])
    assert bad_char is None and why == "unknown format character"
    fixed, note = parse_fmt_body(_fmt_msg(5, 200, "ABC", "Q", "TimeUS")[3:])
    assert fixed.length == 11 and "declares length 200" in note


def test_time_helpers_on_known_sequences():
    t = np.array([np.nan, 1.0, np.nan, np.nan, 2.0, np.nan])
    filled, lead = fill_forward(t)
    np.testing.assert_array_equal(filled, [1.0, 1.0, 1.0, 1.0, 2.0, 2.0])
    assert lead == 1
    fixed, jumps = make_monotonic(np.array([10.0, 11.0, 12.0, 0.5, 1.5, 2.0, 11.9]))
    np.testing.assert_allclose(fixed, [10.0, 11.0, 12.0, 12.0, 13.0, 13.5, 11.9 + 11.5])
    assert jumps == [(3, 11.5)]
    # jitter below the 1 s threshold is not a reboot
    same, none = make_monotonic(np.array([1.0, 1.2, 1.1, 1.3]))
    assert none == [] and same.tolist() == [1.0, 1.2, 1.1, 1.3]
    clean, n = drop_time_outliers(np.array([1.0, 1.1, 5000.0, 1.3, 1.4, 0.2, 0.3, 0.4]))
    assert n == 1 and np.isnan(clean[2]) and clean[5] == 0.2  # the drop at index 5 persists: a reboot, kept


def test_text_log_without_space_delimiter():
    text = ("FMT,128,89,FMT,BBnNZ,Type,Length,Name,Format,Columns\n"
            "FMT,1,23,ATT,IccC,TimeMS,Roll,Pitch,Yaw\n"
            "FMT,2,6,MODE,Mh,Mode,ThrCrs\n"
            "ATT,1000,1.5,-2.25,359.99\n"
            "MODE,LOITER,500\n"
            "ATT,1100,1.6,-2.0,0.5\n")
    raw = read_raw("t.log", text.encode())
    assert raw.format == "dataflash-text"
    assert raw.counts == {"FMT": 3, "ATT": 2, "MODE": 1}
    np.testing.assert_array_equal(raw.tables["ATT"]["Roll"], [1.5, 1.6])
    assert raw.tables["MODE"]["Mode"][0] == "LOITER" and raw.tables["MODE"]["time_s"][0] == 1.0


def test_minimal_tlog_is_recognised_and_filtered_to_the_vehicle():
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    class _Buf:
        def __init__(self):
            self.data = b""

        def write(self, b):
            self.data += b

    out = b""
    t_us = 1_600_000_000_000_000
    veh = mavlink.MAVLink(_Buf(), srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(_Buf(), srcSystem=255, srcComponent=190)
    for k in range(6):
        armed = 128 if k >= 3 else 0
        pkts = [veh.heartbeat_encode(2, 3, 1 | armed, 5, 4).pack(veh),
                gcs.heartbeat_encode(6, 8, 0, 0, 0).pack(gcs),
                veh.attitude_encode(1000 * k, 0.1, -0.2, 3.0, 0.0, 0.0, 0.0).pack(veh),
                veh.extended_sys_state_encode(0, 1 if k < 4 else 3).pack(veh)]
        for p in pkts:
            out += struct.pack(">Q", t_us) + p
            t_us += 100_000
    raw = read_raw("mini.tlog", out)
    assert raw.format == "tlog"
    assert raw.counts == {"HEARTBEAT": 12, "ATTITUDE": 6, "EXTENDED_SYS_STATE": 6}
    assert len(raw.tables["HEARTBEAT"]["time_s"]) == 6  # the GCS heartbeats are not the vehicle's
    np.testing.assert_allclose(raw.tables["ATTITUDE"]["time_s"], np.arange(6.0))
    import logcheck.logs.tidy as tidy

    f = tidy.flight_from_raw(raw)
    assert list(f.events["event"]) == ["ARMED"]
    assert f.events["time_s"].iloc[0] == pytest.approx(2.0)  # heartbeat after the attitude at t=2 s
    assert f.modes["mode"].tolist() == ["LOITER"]
    assert f.attitude["roll_rad"].iloc[0] == pytest.approx(0.1)
    assert f.landed_state["landed_state"].tolist() == ["ON_GROUND", "TAKEOFF"]
    np.testing.assert_allclose(f.landed_state["time_s"], [0.0, 4.0])
    assert f.armed["armed"].tolist() == [False, True]


def test_refusals_name_the_file():
    for data, problem in ((b"\x00" * 100, "no log format recognised"), (b"GIF89a" + bytes(50), "GIF image")):
        with pytest.raises(LogFormatError, match=problem) as exc:
            read_raw("/x/y.bin", data)
        assert str(exc.value).startswith("/x/y.bin: ")


def test_every_format_character_decodes_like_pymavlink(tmp_path):
    """A synthetic log using all 21 DataFlash format characters (two types: FMT holds at most 16), random
    values, compared field by field with pymavlink's DFReader."""
    import contextlib
    import io

    from pymavlink import DFReader

    layouts = {7: ("AL1", "bBhHiIfdgnNZcCeE", "<bBhHiIfde4s16s64shHiI"), 9: ("AL2", "LMqQa", "<ibqQ64s")}
    rng = np.random.default_rng(11)
    msgs = b""
    for k in range(40):
        words = [b"PARAM_%d" % k, "h\u00e9llo w\u00f6rld %d" % k, b"Z\x00junk\xff"]
        v1 = [int(rng.integers(-128, 128)), int(rng.integers(0, 256)), int(rng.integers(-2**15, 2**15)),
              int(rng.integers(0, 2**16)), int(rng.integers(-2**31, 2**31)), int(rng.integers(0, 2**32)),
              float(rng.normal()), float(rng.normal()) * 1e6, float(rng.normal()),
              words[0][:4], words[1].encode("utf-8")[:16], words[2] if k % 2 else words[1].encode("latin-1"),
              int(rng.integers(-2**15, 2**15)), int(rng.integers(0, 2**16)), int(rng.integers(-2**31, 2**31)),
              int(rng.integers(0, 2**32))]
        v2 = [int(rng.integers(-900000000, 900000000)), int(rng.integers(-128, 128)),
              int(rng.integers(-2**62, 2**62)), int(rng.integers(0, 2**63)),
              np.asarray(rng.integers(-2**15, 2**15, 32), dtype="<i2").tobytes()]
        msgs += b"\xa3\x95\x08" + struct.pack("<Q", 1000 * k)
        msgs += b"\xa3\x95\x07" + struct.pack(layouts[7][2], *v1)
        msgs += b"\xa3\x95\x09" + struct.pack(layouts[9][2], *v2)
    head = _fmt_fmt() + _fmt_msg(8, 11, "TIM", "Q", "TimeUS")
    for t, (name, fmt, st) in layouts.items():
        head += _fmt_msg(t, 3 + struct.calcsize(st), name, fmt, ",".join(f"F{i}" for i in range(len(fmt))))
    f = tmp_path / "all.bin"
    f.write_bytes(head + msgs)
    raw = read_raw(f)
    assert raw.counts == {"FMT": 4, "AL1": 40, "AL2": 40, "TIM": 40}
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        ref = DFReader.DFReader_binary(str(f))
    seen = {"AL1": 0, "AL2": 0}
    while True:
        m = ref.recv_msg()
        if m is None:
            break
        name = m.get_type()
        if name not in seen:
            continue
        i = seen[name]
        for c in m._fieldnames:
            v, w = getattr(m, c), raw.tables[name][c][i]
            w = w.tolist() if hasattr(w, "tolist") else w
            v = v.tolist() if hasattr(v, "tolist") else v
            assert v == w or (v != v and w != w), (name, i, c, v, w)
        seen[name] += 1
    assert seen == {"AL1": 40, "AL2": 40}
    assert raw.tables["AL2"]["F4"].shape == (40, 32)
    assert raw.tables["AL1"]["F11"][1] == "Z"  # cut at the first NUL
    # the untimestamped messages take the time of the TIM before them
    np.testing.assert_allclose(raw.tables["AL1"]["time_s"], raw.tables["TIM"]["time_s"])
    np.testing.assert_allclose(raw.tables["AL2"]["time_s"], np.arange(40) * 1e-3)
