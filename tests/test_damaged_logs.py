"""Damaged real logs, one reproducer per case of issue 18: never a crash, never a wrong time base.

Each test damages a real log in memory (a temporary copy for the CLI; the original is never touched),
and checks what logcheck makes of it against the intact file.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache

import numpy as np
import pytest

from logcheck.cli import main
from logcheck.logs import read_raw
from logcheck.logs.tidy import flight_from_raw
from conftest import real_log

AC313 = "ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin"
AC33 = "ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin"
AC31_TEXT = "ac31_apm2_quad_fence_rtl_crash.log"

pytestmark = pytest.mark.reallogs


@lru_cache(maxsize=None)
def _intact(name):
    p = real_log(name)
    data = p.read_bytes()
    return p, data, read_raw(p, data)


def _run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def _fmt_offset(data: bytes, name: bytes) -> int:
    i = 0
    while True:
        i = data.find(b"\xa3\x95\x80", i)
        assert i >= 0
        if data[i + 5 : i + 9].rstrip(b"\0") == name:
            return i
        i += 1


def _field_offset(raw, name: str, column: str) -> int:
    """Offset of ``column`` inside the payload of a ``name`` message."""
    from logcheck.logs.formats import FORMAT_SIZES

    f = raw.meta["formats"][name]
    off = 0
    for ch, col in zip(f["format"], f["columns"]):
        if col == column:
            return off
        off += FORMAT_SIZES[ch]
    raise KeyError(column)


def test_gps_fmt_with_damaged_columns_costs_nothing(capsys, tmp_path):
    """The 'KeyError: Lng' case: the GPS FMT's column string hit; info --json still reads everything."""
    p, data, full = _intact(AC313)
    i = _fmt_offset(data, b"GPS")
    b = bytearray(data)
    cols = i + 25
    k = bytes(b[cols : cols + 64]).find(b"Lng")
    b[cols + k + 2] = ord("f")  # Lng -> Lnf
    b[cols + 3] = 0x07  # and an unprintable byte in 'Status'
    f = tmp_path / "gpsfmt.bin"
    f.write_bytes(bytes(b))
    code, out, err = _run(capsys, "info", str(f), "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["messages"] == full.counts
    assert d["position_source"] == flight_from_raw(full).position_source
    assert any("GPS" in w and "repaired" in w for w in d["warnings"])
    raw = read_raw(f)
    np.testing.assert_array_equal(raw.tables["GPS"]["Lng"], full.tables["GPS"]["Lng"])


def test_fmt_beyond_repair_costs_only_its_type(capsys, tmp_path):
    """A GPS FMT whose name, format and columns are all destroyed: GPS is lost, nothing else, no crash."""
    p, data, full = _intact(AC313)
    i = _fmt_offset(data, b"GPS")
    b = bytearray(data)
    b[i + 5 : i + 89] = bytes(range(1, 85))  # control bytes everywhere: no valid name, format or columns
    f = tmp_path / "gpsgone.bin"
    f.write_bytes(bytes(b))
    code, out, err = _run(capsys, "info", str(f), "--json")
    assert code == 0, err
    d = json.loads(out)
    assert "GPS" not in d["messages"]
    assert {k: v for k, v in d["messages"].items()} == {k: v for k, v in full.counts.items() if k != "GPS"}


def test_fmt_type_byte_damaged_is_moved_back_by_spacing():
    """An FMT whose Type byte is hit: the spacing of the orphaned messages shows whose they are."""
    p, data, full = _intact(AC313)
    i = _fmt_offset(data, b"CTUN")
    b = bytearray(data)
    assert b[i + 3] == full.meta["formats"]["CTUN"]["type"]
    b[i + 3] = 201  # a type no message uses
    raw = read_raw(p, bytes(b))
    assert raw.counts == full.counts
    np.testing.assert_array_equal(raw.tables["CTUN"]["Alt"], full.tables["CTUN"]["Alt"])
    assert any("CTUN" in w and "damaged Type byte" in w for w in raw.meta["fmt_repairs"])


def test_single_flipped_byte_in_timems_is_dropped():
    p, data, full = _intact(AC313)
    offs = full.meta["offsets"]["ATT"]
    t_off = _field_offset(full, "ATT", "TimeMS")
    b = bytearray(data)
    k = 1500
    b[int(offs[k]) + 3 + t_off + 3] ^= 0x40  # top byte of TimeMS: the sample jumps by ~12 days
    raw = read_raw(p, bytes(b))
    assert raw.counts == full.counts
    assert raw.meta["end_s"] == pytest.approx(full.meta["end_s"])
    assert raw.meta.get("timestamps_dropped") == 1
    assert any("1 corrupt timestamp(s) dropped" in w for w in raw.warnings)
    t = raw.tables["ATT"]["time_s"]
    assert np.all(np.diff(t) >= 0) and t[-1] == full.tables["ATT"]["time_s"][-1]
    assert full.tables["ATT"]["time_s"][k - 1] <= t[k] <= full.tables["ATT"]["time_s"][k]


def test_two_flipped_timestamps_are_not_a_reboot():
    """Two neighbouring messages stamped far in the future used to look like a reboot and shift the log."""
    p, data, full = _intact(AC33)
    b = bytearray(data)
    shifted = 0
    for name in ("IMU", "IMU2"):
        offs = full.meta["offsets"][name]
        t_off = _field_offset(full, name, "TimeMS")
        # the same moment in two types: adjacent in the file
        o = int(offs[4000])
        b[o + 3 + t_off + 3] = 0xF0
        shifted += 1
    raw = read_raw(p, bytes(b))
    assert "time_jumps" not in raw.meta
    assert raw.meta["end_s"] - raw.meta["start_s"] == pytest.approx(full.meta["end_s"] - full.meta["start_s"])
    assert raw.meta["timestamps_dropped"] == shifted
    fl = flight_from_raw(raw)
    assert fl.duration_s == pytest.approx(full.meta["end_s"] - full.meta["start_s"])


def test_one_percent_flipped_keeps_time_spans():
    """With 1 % of the bytes flipped, every table's time base stays within the intact log's span."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_corruption import flip

    p, data, full = _intact(AC33)
    span = full.meta["end_s"] - full.meta["start_s"]
    for seed in (3, 4):
        raw = read_raw(p, flip(data, 1.0, seed))
        assert abs((raw.meta["end_s"] - raw.meta["start_s"]) - span) < 1.0
        for name, table in raw.tables.items():
            t = table["time_s"]
            if len(t):
                assert np.all(np.diff(t) >= 0), name
                assert t[0] >= full.meta["start_s"] - 1.0 and t[-1] <= full.meta["end_s"] + 1.0, name


def _parm_value_offset(full, data, pname: bytes) -> int:
    offs = full.meta["offsets"]["PARM"]
    for o in offs.tolist():
        if data[o + 3 : o + 19].rstrip(b"\0") == pname:
            return o + 3 + 16
    raise KeyError(pname)


def test_erased_flash_parameter_is_flagged_not_a_crash(capsys, tmp_path):
    p, data, full = _intact(AC313)
    b = bytearray(data)
    v = _parm_value_offset(full, data, b"FRAME")
    b[v : v + 4] = b"\xff\xff\xff\xff"  # NaN as float32
    f = tmp_path / "nanframe.bin"
    f.write_bytes(bytes(b))
    code, out, err = _run(capsys, "info", str(f), "--json")
    assert code == 0, err
    d = json.loads(out)
    assert any("not finite" in w and "FRAME" in w for w in d["warnings"])
    assert d["frame"] is None or "FRAME=" not in d["frame"]
    fl = flight_from_raw(read_raw(f))
    assert "FRAME" not in fl.params and fl.meta["non_finite_params"] == ["FRAME"]
    assert len(fl.params) == len(flight_from_raw(full).params) - 1
    code, out, err = _run(capsys, "export", str(f), "-o", str(tmp_path / "exp"), "--types", "PARM")
    assert code == 0, err
    code, out, err = _run(capsys, "segment", str(f), "--json")
    assert code == 0, err


def test_gps_week_65535_gives_no_start_time_not_a_crash(capsys, tmp_path):
    p, data, full = _intact(AC313)
    b = bytearray(data)
    w_off = _field_offset(full, "GPS", "Week")
    for o in full.meta["offsets"]["GPS"].tolist():
        b[o + 3 + w_off : o + 3 + w_off + 2] = b"\xff\xff"
    f = tmp_path / "week.bin"
    f.write_bytes(bytes(b))
    code, out, err = _run(capsys, "info", str(f), "--json")
    assert code == 0, err
    assert json.loads(out)["gps_start_utc"] is None
    assert flight_from_raw(full).meta["gps_start_utc"] is not None


def test_text_log_field_of_1e38_is_blanked(tmp_path):
    p = real_log(AC31_TEXT)
    lines = p.read_bytes().split(b"\n")
    hit = [k for k, ln in enumerate(lines) if ln.startswith(b"CTUN,")][200]
    parts = lines[hit].split(b",")
    parts[3] = b" 1e38"  # BarAlt
    lines[hit] = b",".join(parts)
    f = tmp_path / "big.log"
    f.write_bytes(b"\n".join(lines))
    fl = flight_from_raw(read_raw(f))
    intact = flight_from_raw(read_raw(p))
    assert np.nanmax(np.abs(fl.position["z_m"].to_numpy())) < 1e5
    assert int(fl.position["z_m"].isna().sum()) == int(intact.position["z_m"].isna().sum()) + 1
    assert any("blanked" in w and "CTUN" in w for w in fl.warnings)


def test_non_regular_files_are_refused(capsys, tmp_path):
    code, out, err = _run(capsys, "info", "/dev/zero")
    assert code == 2 and "not a regular file" in err and len(err.strip().splitlines()) == 1
    fifo = tmp_path / "pipe.bin"
    os.mkfifo(fifo)
    code, out, err = _run(capsys, "info", str(fifo))  # would block for ever if it were opened
    assert code == 2 and "not a regular file" in err
    from logcheck.errors import LogFormatError

    with pytest.raises(LogFormatError, match="not a regular file"):
        read_raw(fifo)


def _text_log_with(tmp_path, message: bytes, mode: bytes):
    p = real_log(AC31_TEXT)
    data = p.read_bytes()
    data = data.replace(b"ArduCopter V3.1 (5c6503e2)", message)  # the preamble line and the MSG record
    data = data.replace(b"MODE, RTL, 271", b"MODE, " + mode + b", 271", 1)
    f = tmp_path / "hostile.log"
    f.write_bytes(data)
    return f


def test_control_characters_from_a_log_are_escaped_in_info(capsys, tmp_path):
    f = _text_log_with(tmp_path, b"ArduCopter V3.1 \x1b]0;owned\x07", b"RTL\x1b[31m\x9b2J")
    code, out, err = _run(capsys, "info", str(f))
    assert code == 0, err
    assert "\x1b" not in out and "\x07" not in out and "\x9b" not in out
    assert "RTL\\x1b[31m" in out  # mode name
    assert "firmware        ArduCopter V3.1 \\x1b]0;owned\\x07" in out
    assert "\x1b" not in err


def test_export_csv_cells_escaped_and_formula_guarded(capsys, tmp_path):
    f = _text_log_with(tmp_path, b'=HYPERLINK("http://example.invalid","x")\x1b]0;t\x07', b"-cmd|calc")
    out_dir = tmp_path / "exp"
    code, out, err = _run(capsys, "export", str(f), "-o", str(out_dir), "--types", "MSG")
    assert code == 0, err
    msg = (out_dir / "MSG.csv").read_text()
    modes = (out_dir / "modes.csv").read_text()
    assert "\x1b" not in msg and "\x07" not in msg
    assert "'=HYPERLINK" in msg and "\\x1b]0;t\\x07" in msg
    assert "'-cmd|calc" in modes


def test_textsafe_rules():
    from logcheck._textsafe import escape_control, guard_formula, safe_cell

    assert escape_control("a\x1b[0mb\u202ec\tZ") == "a\\x1b[0mb\\u202ec\\x09Z"
    assert escape_control("Höhe 高度") == "Höhe 高度"
    assert guard_formula("-12.5") == "-12.5" and guard_formula("-x") == "'-x" and guard_formula("@SUM") == "'@SUM"
    assert safe_cell("=1+1\x00") == "'=1+1\\x00"
    from logcheck.report.tables import csv_text

    assert csv_text(["a"], [["=cmd\x1b"]]).splitlines()[1] == "'=cmd\\x1b"


def _bench():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import bench_corruption

    return bench_corruption


@pytest.mark.parametrize("name", [AC313, AC33, "ac33dev_pxf_quad_nogps_althold_land_2014-10-20.bin",
                                  "ac402_chibios_quad_guided_hop_sample01.bin"])
def test_short_corruption_benchmark_meets_the_targets(name, tmp_path):
    """benchmarks/bench_corruption.py in short: 2 seeds; 0.1 % flipped keeps >= 99 %, 1 % keeps >= 95 %."""
    bc = _bench()
    p, data, full = _intact(name)
    kind, ref, _n, _t = bc.read_logcheck(p)
    assert kind == "ok"
    for rate, target in ((0.1, 0.99), (1.0, 0.95)):
        for seed in (11, 12):
            f = tmp_path / f"{rate}-{seed}.bin"
            f.write_bytes(bc.flip(data, rate, seed))
            kind, got, _n, _t = bc.read_logcheck(f)
            assert kind == "ok", kind
            assert bc.kept(ref, got) >= target, (rate, seed, bc.kept(ref, got))


def test_short_corruption_benchmark_against_pymavlink(tmp_path):
    """On the same damaged file (0.1 % flipped), logcheck keeps at least what pymavlink keeps."""
    bc = _bench()
    p, data, full = _intact(AC313)
    _k, ref, _n, _t = bc.read_logcheck(p)
    f = tmp_path / "flipped.bin"
    f.write_bytes(bc.flip(data, 0.1, 3))
    _k, ours, _n, _t = bc.read_logcheck(f)
    _k2, theirs, _n2, _t2 = bc.read_pymavlink(f, True)
    assert bc.kept(ref, ours) >= bc.kept(ref, theirs)
    assert bc.kept(ref, ours) >= 0.99
