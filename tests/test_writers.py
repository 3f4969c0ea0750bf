"""Round trips of the DataFlash and tlog writers through pymavlink and logcheck's own readers."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from logcheck.logs.dataflash_writer import AC32_FORMATS, DataFlashLog, _CHARS
from logcheck.logs.tlog_writer import TlogWriter

pymavlink = pytest.importorskip("pymavlink")
from pymavlink import mavutil  # noqa: E402

# The FMT format strings of ArduCopter 3.2.x (docs: shared notes, real 3.3-dev FMT dump).
EXPECTED_FORMATS = {
    "FMT": "BBnNZ", "PARM": "Nf", "GPS": "BIHBcLLeeEefI", "IMU": "Iffffff", "MSG": "Z", "BARO": "Iffcf",
    "CMD": "IHHHfffffff", "ATT": "IccccCCCC", "MODE": "Mh", "CTUN": "Ihhhffecchh", "NTUN": "Iffffffffff", "EV": "B",
}


def _random_rows(fmt, n, rng):
    """Values in reader units that each format character can carry exactly (after its quantisation)."""
    cols = {}
    for ch, col in zip(fmt.format, fmt.columns):
        if col in ("TimeMS", "T"):
            cols[col] = np.arange(n) * 20 + 1000
        elif ch in "nNZ":
            size = int(_CHARS[ch][0][1:])
            cols[col] = [f"{col[:3]}{i}"[:size] for i in range(n)]
        elif ch in "bB":
            cols[col] = rng.integers(0, 100, n)
        elif ch == "M":
            cols[col] = rng.integers(0, 17, n)
        elif ch in "hH":
            cols[col] = rng.integers(0, 1000, n)
        elif ch in "iI":
            cols[col] = rng.integers(0, 100000, n)
        elif ch == "c":
            cols[col] = rng.integers(-17999, 17999, n) / 100.0
        elif ch == "C":
            cols[col] = rng.integers(0, 35999, n) / 100.0
        elif ch in "eE":
            cols[col] = rng.integers(0, 5_000_000, n) / 100.0
        elif ch == "L":
            cols[col] = 47.0 + rng.integers(0, 10_000_000, n) / 1e7
        elif ch in "fd":
            cols[col] = rng.normal(size=n).astype(np.float32).astype(float)
    return cols


def _expected(ch, v):
    if ch in "cCeE":
        return round(v * 100) / 100.0
    if ch == "L":
        return round(v * 1e7) / 1e7
    return v


@pytest.fixture(scope="module")
def dataflash_file(tmp_path_factory):
    rng = np.random.default_rng(7)
    log = DataFlashLog()
    written = {}
    for name, fmt in AC32_FORMATS.items():
        if name == "FMT":
            continue
        n = 5
        cols = _random_rows(fmt, n, rng)
        log.add(name, 1.0 + 0.02 * np.arange(n), **cols)
        written[name] = cols
    path = tmp_path_factory.mktemp("df") / "all_types.bin"
    path.write_bytes(log.to_bytes())
    return path, written, log


def test_format_strings_are_arducopter_32():
    for name, fmt in EXPECTED_FORMATS.items():
        assert AC32_FORMATS[name].format == fmt, name
    assert AC32_FORMATS["FMT"].length == 89
    assert AC32_FORMATS["ATT"].length == 3 + 4 + 8 * 2
    assert AC32_FORMATS["GPS"].length == 45  # as in real 3.2-era logs


def test_fmt_records_come_first(dataflash_file):
    path, _, _ = dataflash_file
    data = path.read_bytes()
    n_types = len(AC32_FORMATS)
    for k in range(n_types):
        rec = data[89 * k: 89 * (k + 1)]
        assert rec[:3] == bytes([0xA3, 0x95, 128])
    # the first FMT describes FMT itself
    assert data[3] == 128 and data[5:9] == b"FMT\x00"
    assert data[89 * n_types: 89 * n_types + 2] == bytes([0xA3, 0x95])


def test_pymavlink_reads_every_field(dataflash_file):
    path, written, _ = dataflash_file
    m = mavutil.mavlink_connection(str(path))
    got = {}
    while True:
        msg = m.recv_msg()
        if msg is None:
            break
        got.setdefault(msg.get_type(), []).append(msg)
    fmts = {f.Name: f for f in got["FMT"]}
    for name, cols in written.items():
        fmt = AC32_FORMATS[name]
        assert fmts[name].Format == fmt.format
        assert fmts[name].Columns == ",".join(fmt.columns)
        msgs = got[name]
        assert len(msgs) == 5
        for ch, col in zip(fmt.format, fmt.columns):
            for i, msg in enumerate(msgs):
                v = getattr(msg, col)
                want = cols[col][i]
                if ch in "nNZ":
                    assert v == want, (name, col)
                elif ch == "f":
                    assert v == pytest.approx(float(want), rel=1e-6, abs=1e-7), (name, col)
                else:
                    assert v == pytest.approx(_expected(ch, float(want)), abs=1e-9), (name, col)


def test_logcheck_reader_reads_every_field(dataflash_file):
    from logcheck.logs import read_raw

    path, written, _ = dataflash_file
    raw = read_raw(path)
    assert raw.format == "dataflash-bin"
    assert not raw.warnings
    for name, cols in written.items():
        fmt = AC32_FORMATS[name]
        tab = raw.tables[name]
        assert raw.counts[name] == 5
        for ch, col in zip(fmt.format, fmt.columns):
            got = tab[col]
            if ch in "nNZ":
                assert [str(x) for x in got] == list(cols[col]), (name, col)
            elif ch == "f":
                np.testing.assert_allclose(got.astype(float), np.asarray(cols[col], float), rtol=1e-6, atol=1e-7)
            else:
                want = np.array([_expected(ch, float(v)) for v in cols[col]])
                np.testing.assert_allclose(got.astype(float), want, rtol=0, atol=1e-9, err_msg=f"{name}.{col}")


def test_same_rows_same_bytes_and_time_order():
    def build(order):
        log = DataFlashLog()
        t = np.arange(0, 1, 0.02)
        parts = {
            "ATT": lambda: log.add("ATT", t, TimeMS=np.rint(t * 1000), DesRoll=0, Roll=1.5, DesPitch=0, Pitch=-1,
                                   DesYaw=0, Yaw=10, ErrRP=0, ErrYaw=0),
            "EV": lambda: log.add_one("EV", 0.5, Id=10),
        }
        for k in order:
            parts[k]()
        return log.to_bytes()

    a, b = build(["ATT", "EV"]), build(["ATT", "EV"])
    assert a == b
    # the EV (no timestamp) follows the ATT rows with times <= 0.5 s
    body = a[89 * 3:]
    types = []
    ofs = 0
    while ofs < len(body):
        tid = body[ofs + 2]
        types.append(tid)
        ofs += 23 if tid == 1 else 4
    k = types.index(13)
    assert types[:k].count(1) == 26  # ATT at 0.00 ... 0.50 s come first
    assert len(types) == 51


def test_bad_rows_are_refused():
    log = DataFlashLog()
    with pytest.raises(ValueError, match="unknown"):
        log.add("EV", [0.0], Id=[1], Foo=[2])
    with pytest.raises(ValueError, match="longer than"):
        log.add_one("MSG", 0.0, Message="x" * 65)
    with pytest.raises(ValueError, match="non-finite"):
        log.add_one("EV", 0.0, Id=float("nan"))


def test_integer_fields_round_and_clip(tmp_path):
    log = DataFlashLog()
    log.add("CTUN", [0.0, 0.1], TimeMS=[0, 100], ThrIn=[40000, -5], AngBst=0, ThrOut=[499.6, 0], DAlt=1.0,
            Alt=2.0, BarAlt=[1.234, -0.005], DSAlt=0, SAlt=0, DCRt=0, CRt=[12.4, -12.6])
    p = tmp_path / "c.bin"
    p.write_bytes(log.to_bytes())
    m = mavutil.mavlink_connection(str(p))
    rows = []
    while True:
        x = m.recv_match(type="CTUN")
        if x is None:
            break
        rows.append(x)
    assert [r.ThrIn for r in rows] == [32767, -5]
    assert rows[0].ThrOut == 500
    assert rows[0].BarAlt == pytest.approx(1.23)
    assert [r.CRt for r in rows] == [12, -13]


# ------------------------------------------------------------------ tlog
@pytest.fixture(scope="module")
def tlog_file(tmp_path_factory):
    w = TlogWriter(unix_start_s=1_780_308_000.0)
    mav = w.mavlink
    sent = []
    for k in range(20):
        t = 0.1 * k
        msgs = [
            mav.MAVLink_attitude_message(int(t * 1000), 0.01 * k, -0.02 * k, 0.1, 0.001, 0.002, -0.003),
            mav.MAVLink_global_position_int_message(int(t * 1000), 473977420 + k, 85455940 - k, 488000 + 10 * k,
                                                    10 * k, k, -k, 2, 9000),
        ]
        if k % 10 == 0:
            msgs.append(mav.MAVLink_heartbeat_message(2, 3, 1 | 128 * (k > 0), 5, 4, 3))
            msgs.append(mav.MAVLink_extended_sys_state_message(0, 2))
        for msg in msgs:
            w.add(t, msg)
            sent.append((t, msg))
    path = tmp_path_factory.mktemp("tl") / "x.tlog"
    path.write_bytes(w.to_bytes())
    return path, sent, w


def test_tlog_framing(tlog_file):
    path, sent, _ = tlog_file
    data = path.read_bytes()
    (t_us,) = struct.unpack(">Q", data[:8])
    assert t_us == 1_780_308_000_000_000
    assert data[8] == 0xFE  # MAVLink 1 start byte right after the timestamp


def test_tlog_pymavlink_round_trip(tlog_file):
    path, sent, _ = tlog_file
    m = mavutil.mavlink_connection(str(path))
    got = []
    while True:
        msg = m.recv_msg()
        if msg is None:
            break
        got.append(msg)
    assert len(got) == len(sent)
    for (t, want), msg in zip(sent, got):
        assert msg.get_type() == want.get_type()
        assert msg._timestamp == pytest.approx(1_780_308_000.0 + t, abs=1e-6)
        assert msg.get_srcSystem() == 1 and msg.get_srcComponent() == 1
        for f in want.get_fieldnames():
            a, b = getattr(msg, f), getattr(want, f)
            if isinstance(b, float):
                assert a == pytest.approx(b, rel=1e-6, abs=1e-9), f
            else:
                assert a == b, f
    seqs = [msg.get_seq() for msg in got]
    assert seqs == [k % 256 for k in range(len(got))]


def test_tlog_logcheck_reader(tlog_file):
    from logcheck.logs import read_raw

    path, sent, _ = tlog_file
    raw = read_raw(path)
    assert raw.format == "tlog"
    att = raw.tables["ATTITUDE"]
    want = [m for _, m in sent if m.get_type() == "ATTITUDE"]
    assert raw.counts["ATTITUDE"] == len(want)
    np.testing.assert_allclose(att["roll"], [m.roll for m in want], rtol=1e-6)
    np.testing.assert_allclose(att["pitch"], [m.pitch for m in want], rtol=1e-6)
    np.testing.assert_array_equal(att["time_boot_ms"], [m.time_boot_ms for m in want])
    gpi = raw.tables["GLOBAL_POSITION_INT"]
    gw = [m for _, m in sent if m.get_type() == "GLOBAL_POSITION_INT"]
    np.testing.assert_array_equal(gpi["lat"], [m.lat for m in gw])
    np.testing.assert_array_equal(gpi["relative_alt"], [m.relative_alt for m in gw])


def test_tlog_is_deterministic(tlog_file):
    _, _, w = tlog_file
    assert w.to_bytes() == w.to_bytes()
