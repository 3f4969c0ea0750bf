"""``logcheck segment`` end to end, with the reader replaced by synthetic flights.

(The real-log CLI run is in ``tests/test_phases_real.py``.)
"""

from __future__ import annotations

import json

import pytest

import logcheck
from logcheck.cli import main

from conftest import MISSION, make_flight, profile


@pytest.fixture
def fake_log(tmp_path, monkeypatch):
    """A log path whose reading yields the synthetic MISSION flight."""
    path = tmp_path / "mission.bin"
    path.write_bytes(b"not read: read_log is replaced")
    t, z, x, joints = profile(MISSION)
    flight = make_flight(t, z, x, armed=[(102.0, True), (172.0, False)])
    monkeypatch.setattr(logcheck, "read_log", lambda p, **kw: flight)
    return path, joints


def test_table_output(fake_log, capsys):
    path, j = fake_log
    assert main(["segment", str(path)]) == 0
    out = capsys.readouterr().out
    assert "mission.bin: 1 flight (automatic" in out
    assert "ended landed" in out
    lines = [ln.split() for ln in out.splitlines() if ln.strip().startswith(("takeoff", "hover", "landing", "maneuver"))]
    assert [ln[0] for ln in lines] == ["takeoff", "hover", "maneuver", "hover", "landing"]
    assert abs(float(lines[0][1]) - j[1]) <= 1.0


def test_json_output_and_set(fake_log, capsys):
    path, _ = fake_log
    assert main(["segment", str(path), "--json", "--set", "min_hover_s=25"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["parameters"]["min_hover_s"] == 25.0
    # with a 25 s minimum neither hold (20 s, 10 s) is a hover any more
    assert [p["phase"] for p in d["flights"][0]["phases"]] == ["takeoff", "maneuver", "landing"]


def test_config_file_and_bad_keys(fake_log, tmp_path, capsys):
    path, _ = fake_log
    cfg = tmp_path / "seg.toml"
    cfg.write_text("[segment]\nmin_hover_s = 15.0\n")
    assert main(["segment", str(path), "--json", "--config", str(cfg)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [p["phase"] for p in d["flights"][0]["phases"]] == ["takeoff", "hover", "maneuver", "landing"]
    assert main(["segment", str(path), "--set", "hover_sped=1"]) == 2
    err = capsys.readouterr().err
    assert "hover_sped" in err and len(err.strip().splitlines()) == 1
    assert main(["segment", str(path), "--set", "novalue"]) == 2
    cfg.write_text("[segment]\nbogus = 1\n")
    assert main(["segment", str(path), "--config", str(cfg)]) == 2
    assert "bogus" in capsys.readouterr().err


def test_override_from_cli(fake_log, tmp_path, capsys):
    path, _ = fake_log
    ov = tmp_path / "phases.toml"
    ov.write_text('[[flight]]\nended = "landed"\n[[flight.phase]]\nphase = "hover"\nstart_s = 120\nend_s = 130\n')
    assert main(["segment", str(path), "--json", "--phases", str(ov)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["source"] == "override"
    assert d["flights"][0]["phases"] == [
        {"phase": "hover", "start_s": 120.0, "end_s": 130.0, "duration_s": 10.0,
         "alt_min_m": d["flights"][0]["phases"][0]["alt_min_m"], "alt_max_m": d["flights"][0]["phases"][0]["alt_max_m"],
         "mean_climb_m_s": d["flights"][0]["phases"][0]["mean_climb_m_s"],
         "evidence": ["start: manual override", "end: manual override"], "episode": 0, "modes": []}
    ]
    assert 4.8 < d["flights"][0]["phases"][0]["alt_min_m"] < 5.2
    ov.write_text('[[flight]]\n[[flight.phase]]\nphase = "hoover"\nstart_s = 1\nend_s = 2\n')
    assert main(["segment", str(path), "--phases", str(ov)]) == 2
    assert "hoover" in capsys.readouterr().err


def test_plot_is_written(fake_log, tmp_path, capsys):
    path, _ = fake_log
    png = tmp_path / "out" / "seg.png"
    assert main(["segment", str(path), "--plot", str(png)]) == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert [p.name for p in png.parent.iterdir()] == ["seg.png"]  # atomic: no temporary left
    assert main(["segment", str(path), "--plot", str(tmp_path / "seg.gif")]) == 2


def test_no_flight_message(tmp_path, monkeypatch, capsys):
    path = tmp_path / "bench.tlog"
    path.write_bytes(b"x")
    t, z, x, _ = profile([(20, 0, 0)])
    monkeypatch.setattr(logcheck, "read_log", lambda p, **kw: make_flight(t, z, x, armed=[(100.0, False)]))
    assert main(["segment", str(path)]) == 0
    assert "no flight found" in capsys.readouterr().out
    assert main(["segment", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["flights"] == []


def test_no_altitude_is_exit_2(tmp_path, monkeypatch, capsys):
    import pandas as pd

    path = tmp_path / "empty.bin"
    path.write_bytes(b"x")
    t, z, x, _ = profile([(20, 0, 0)])
    f = make_flight(t, z, x)
    f.position = pd.DataFrame()
    f.altitude = pd.DataFrame()
    monkeypatch.setattr(logcheck, "read_log", lambda p, **kw: f)
    assert main(["segment", str(path)]) == 2
    assert "no altitude source" in capsys.readouterr().err


def test_missing_file_is_exit_2(tmp_path, capsys):
    assert main(["segment", str(tmp_path / "nope.bin")]) == 2
    assert "nope.bin: no such file" in capsys.readouterr().err


def test_set_items_go_through_the_one_assignment_parser():
    """``--set`` of segment/analyze and of model share one KEY=VALUE parser (logcheck.cli._checks)."""
    from logcheck.cli._checks import segment_set_options, split_assignment
    from logcheck.errors import ParameterError

    assert segment_set_options(["segment.min-hover-s = 5", "hover_radius_m=2"]) == {
        "min_hover_s": "5", "hover_radius_m": "2"}
    assert split_assignment(" uav.mass_kg = 1.5 ", "--set") == ("uav.mass_kg", "1.5")
    for bad in ("bogus", "=3", "k=" + "x" * 600):
        with pytest.raises(ParameterError, match=r"^--set '.*': expected"):
            split_assignment(bad, "--set")
