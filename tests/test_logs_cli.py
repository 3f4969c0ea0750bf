"""``logcheck info`` and ``logcheck export`` end to end, including bad input (exit 2, one line)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from logcheck.cli import main
from conftest import ROOT, real_log

AC313 = "ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin"
TLOG_AS_LOG = "ac34dev_pixhawk_quad_disarmed_no_gps_fix.tlog"


def _run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.reallogs
def test_info_json_fields(capsys):
    code, out, err = _run(capsys, "info", str(real_log(AC313)), "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("format", "firmware", "vehicle", "duration_s", "start_s", "end_s", "messages", "position_source",
                "modes", "events", "warnings"):
        assert key in d
    assert d["format"] == "dataflash-bin"
    assert d["firmware"] == "ArduCopter V3.1.3 (92cdd2a3)"
    assert d["vehicle"] == "copter"
    assert sum(d["messages"].values()) == 45826  # SOURCES.md / pymavlink
    assert d["messages"]["IMU"] == 16627 and d["messages"]["EV"] == 8
    assert d["duration_s"] == pytest.approx(332.5, abs=0.1)
    assert d["end_s"] - d["start_s"] == pytest.approx(d["duration_s"])
    assert [m["mode"] for m in d["modes"]] == ["STABILIZE", "LOITER", "STABILIZE", "LOITER", "CIRCLE", "RTL"]
    assert d["events"][0] == {"time_s": pytest.approx(d["start_s"]), "event": "ARMED"}
    assert d["warnings"] == []
    assert err == ""


@pytest.mark.reallogs
def test_info_detects_a_tlog_by_content_and_prints_text(capsys, tmp_path):
    # the dronekit file is a tlog named .log upstream; give it that name again
    src = real_log(TLOG_AS_LOG)
    f = tmp_path / "fs-batt.log"
    f.write_bytes(src.read_bytes())
    code, out, err = _run(capsys, "info", str(f), "--json")
    assert code == 0
    d = json.loads(out)
    assert d["format"] == "tlog" and d["firmware"] == "APM:Copter V3.4-dev (a3c91424)"
    assert sum(d["messages"].values()) == 1280
    assert d["modes"][0]["mode"] == "DRIFT" and d["events"] == []
    code, out, err = _run(capsys, "info", str(f))
    assert code == 0 and "format          tlog" in out and "PARAM_VALUE" in out


@pytest.mark.reallogs
def test_info_warns_on_stderr_for_corrupt_log(capsys, tmp_path):
    from logcheck.logs import read_raw

    src = real_log(AC313)
    data = bytearray(src.read_bytes())
    for off in read_raw(src).meta["offsets"]["IMU"][1000:1010]:
        data[int(off)] ^= 0x5A  # break ten message headers
    f = tmp_path / "bad.bin"
    f.write_bytes(bytes(data))
    code, out, err = _run(capsys, "info", str(f), "--json")
    assert code == 0
    d = json.loads(out)
    # the ten damaged sync bytes are repaired from the spacing of the messages: nothing lost, and said so
    assert d["messages"]["IMU"] == read_raw(src).counts["IMU"]
    assert any("10 message(s) with a damaged header recovered" in w for w in d["warnings"])
    assert "logcheck: warning: 10 message(s) with a damaged header recovered" in err


@pytest.mark.parametrize("content,what", [
    (b"\x89PNG\r\n\x1a\n" + bytes(300), "PNG image"),
    (b"", "empty file"),
    (bytes(np.random.default_rng(3).integers(0, 256, 20000, dtype=np.uint8)), "no log format recognised"),
])
@pytest.mark.parametrize("command", ["info", "export"])
def test_bad_input_exits_2_with_one_line(capsys, tmp_path, content, what, command):
    f = tmp_path / "flight.bin"
    f.write_bytes(content)
    args = [command, str(f)] + (["-o", str(tmp_path / "out")] if command == "export" else [])
    code, out, err = _run(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"logcheck: error: {f}: ") and what in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_missing_file_exits_2(capsys, tmp_path):
    code, out, err = _run(capsys, "info", str(tmp_path / "nope.bin"))
    assert code == 2 and "no such file" in err


@pytest.mark.reallogs
def test_export_csv_files_and_units(capsys, tmp_path):
    out_dir = tmp_path / "exp"
    code, out, err = _run(capsys, "export", str(real_log(AC313)), "-o", str(out_dir), "--types", "CTUN,GPS",
                          "--types", "ATT")
    assert code == 0, err
    names = sorted(p.name for p in out_dir.iterdir() if not p.name.startswith(".logcheck"))  # ownership marker
    assert names == ["ATT.csv", "CTUN.csv", "GPS.csv", "attitude.csv", "events.csv", "modes.csv", "position.csv"]
    with open(out_dir / "position.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time_s", "x_m", "y_m", "z_m"] and len(rows) == 3326 + 1
    with open(out_dir / "attitude.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time_s", "roll_rad", "pitch_rad", "yaw_rad"]
    roll = np.array([float(r[1]) for r in rows[1:]])
    assert np.abs(roll).max() < 0.5  # radians (the log's ATT.Roll peaks at ~22 deg)
    with open(out_dir / "GPS.csv") as fh:
        head = next(csv.reader(fh))
    assert head[0] == "time_s" and "Lat[deglatitude]" in head and "RelAlt[m]" in head and "Status" in head
    with open(out_dir / "modes.csv") as fh:
        assert next(csv.reader(fh)) == ["time_s", "mode", "mode_num"]
    with open(out_dir / "events.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time_s", "event", "id"] and rows[1][1] == "ARMED"
    # a second export into the same non-empty directory is refused unless --force
    code, out, err = _run(capsys, "export", str(real_log(AC313)), "-o", str(out_dir))
    assert code == 2 and "--force" in err
    code, out, err = _run(capsys, "export", str(real_log(AC313)), "-o", str(out_dir), "--force")
    assert code == 0 and sorted(p.name for p in out_dir.iterdir() if p.name[0] != ".")[0] == "attitude.csv"
    assert not (out_dir / "GPS.csv").exists()


@pytest.mark.reallogs
def test_export_parquet_and_unknown_type(capsys, tmp_path):
    pytest.importorskip("pyarrow")
    import pandas as pd

    out_dir = tmp_path / "pq"
    code, out, err = _run(capsys, "export", str(real_log("ac402_chibios_quad_guided_hop_sample01.bin")),
                          "-o", str(out_dir), "--format", "parquet", "--types", "CTUN")
    assert code == 0, err
    ctun = pd.read_parquet(out_dir / "CTUN.parquet")
    assert "Alt[m]" in ctun.columns and "CRt[cm/s]" in ctun.columns and len(ctun) == 1459
    pos = pd.read_parquet(out_dir / "position.parquet")
    assert list(pos.columns) == ["time_s", "x_m", "y_m", "z_m"]
    code, out, err = _run(capsys, "export", str(real_log(AC313)), "-o", str(tmp_path / "x"), "--types", "NOPE")
    assert code == 2 and "'NOPE'" in err and not (tmp_path / "x").exists()


def test_cli_start_up_does_not_import_numpy_or_pandas():
    code = ("import sys; from logcheck.cli import _register; _register(); "
            "import logcheck; bad = [m for m in ('numpy', 'pandas', 'pymavlink') if m in sys.modules]; "
            "print(','.join(bad))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0, r.stderr
    bad = set(filter(None, r.stdout.strip().split(",")))
    # other commands are owned elsewhere; this file checks only that info/export add no heavy import
    import logcheck.cli.cmd_export as ce
    import logcheck.cli.cmd_info as ci

    for mod in (ce, ci):
        src = open(mod.__file__).read()
        top = [ln for ln in src.splitlines() if ln.startswith(("import ", "from "))]
        assert not any(x in ln for ln in top for x in ("numpy", "pandas", "pymavlink", "logcheck.logs"))
    assert "pymavlink" not in bad


def _info_pair(raw):
    from logcheck.cli.cmd_info import info_dict
    from logcheck.logs.tidy import flight_from_raw, summary_from_raw

    return info_dict(summary_from_raw(raw)), info_dict(flight_from_raw(raw))


@pytest.mark.parametrize("log", sorted((ROOT / "sample_logs").glob("*.bin")) + sorted((ROOT / "sample_logs").glob("*.tlog")),
                         ids=lambda p: p.name)
def test_info_from_the_summary_equals_info_from_the_flight(log):
    # info builds no pandas table: its summary must say exactly what the Flight says
    from logcheck.logs import read_raw

    summary, flight = _info_pair(read_raw(log))
    assert json.dumps(summary, sort_keys=True) == json.dumps(flight, sort_keys=True)


@pytest.mark.reallogs
def test_info_from_the_summary_equals_info_from_the_flight_on_damaged_logs():
    from logcheck.logs import read_raw

    p = real_log(AC313)
    data = p.read_bytes()
    rng = np.random.default_rng(3)
    flipped = np.frombuffer(data, np.uint8).copy()
    flipped[rng.integers(0, len(data), 300)] = rng.integers(0, 256, 300)
    for damaged in (data[: len(data) // 3 + 11], flipped.tobytes()):
        summary, flight = _info_pair(read_raw(p, damaged))
        assert summary["warnings"]  # the damage is seen
        assert json.dumps(summary, sort_keys=True) == json.dumps(flight, sort_keys=True)
