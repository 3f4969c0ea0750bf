"""``logcheck analyze`` end to end on logs written by ``logcheck simulate``: files, exit codes, escaping."""

from __future__ import annotations

import json

import pytest

from logcheck.analysis import ALL_CHANNELS, CHANNELS
from logcheck.cli import main

SHORT_MISSION = """
name = "short-hover"
mode = "auto"
flights = 1
ground_before_s = 6.0
arm_to_takeoff_s = 2.0
takeoff_altitude_m = 8.0
hover_s = 30.0
climb_rate_m_s = 1.0
descent_rate_m_s = 0.5
vertical_accel_m_s2 = 1.0
disarm_delay_s = 2.0
ground_after_s = 3.0

[wind]
mean_m_s = 1.5
from_deg = 270.0
gust_sigma_m_s = 0.7
gust_tau_s = 2.0
"""

FAST = ["--surrogates", "4", "--boot", "10", "--quiet"]
EVIL = b"<script>alert(1)</script>"


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    mission = d / "short.toml"
    mission.write_text(SHORT_MISSION)
    log = d / "short092.bin"
    assert main(["simulate", "--density", "0.92", "-o", str(log), "--mission", str(mission), "--quiet"]) == 0
    assert log.is_file() and (d / "short092.truth.json").is_file()
    return log


@pytest.fixture(scope="module")
def default_report(sim_log, tmp_path_factory):
    """The defaults path (19 surrogates, 200 bootstrap resamples, model on) on a short log."""
    out = tmp_path_factory.mktemp("rep") / "short092"
    code = main(["analyze", str(sim_log), "-o", str(out), "--quiet"])
    assert code == 0
    return out


@pytest.mark.slow
def test_default_analysis_writes_every_file(default_report):
    names = sorted(p.name for p in default_report.iterdir() if p.name != ".logcheck-output.json")
    assert names == ["exponents.csv", "flight_vs_model.csv", "index.html", "local_stability.csv", "phases.csv",
                     "report.pdf", "results.json"]
    d = json.loads((default_report / "results.json").read_text())
    assert d["options"]["n_surrogates"] == 19 and d["options"]["n_boot"] == 200
    assert d["summary"]["cable"]["source"] == "truth" and d["summary"]["cable"]["density_g_cm3"] == 0.92
    assert d["input"]["name"] == "short092.bin" and len(d["input"]["sha256"]) == 64
    assert d["versions"]["logcheck"] and d["versions"]["numpy"]
    f = d["flights"][0]
    assert [p["phase"] for p in f["phases"]][:1] == ["takeoff"] and f["ended"] == "landed"
    analysed = [p for p in f["phases"] if "channels" in p]
    assert {p["phase"] for p in analysed} == {"takeoff", "hover", "landing"}
    n_est = 0
    for p in analysed:
        assert set(CHANNELS) <= set(p["channels"]) <= set(ALL_CHANNELS)
        for c in p["channels"].values():
            assert (c["lambda_max"] is None) == bool(c["reason"])
            n_est += c["lambda_max"] is not None
        assert set(p["model"]["per_channel"]) == set(CHANNELS)
    assert n_est >= 1  # the 30 s hover at 50 Hz attitude is long enough for at least one channel


def test_default_report_pdf_and_html(default_report):
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(str(default_report / "report.pdf"))
    text = "\n".join(p.extract_text() for p in reader.pages)
    assert len(reader.pages) >= 5
    assert "short092.bin" in text and "Flight against model" in text
    html = (default_report / "index.html").read_text()
    assert "http://" not in html and "https://" not in html and html.count("<img ") >= 5


def test_existing_report_needs_force(sim_log, default_report, capsys):
    before = sorted(p.name for p in default_report.iterdir() if p.name != ".logcheck-output.json")
    code = main(["analyze", str(sim_log), "-o", str(default_report), *FAST])
    assert code == 2
    assert "--force" in capsys.readouterr().err
    assert sorted(p.name for p in default_report.iterdir() if p.name != ".logcheck-output.json") == before


def test_format_selection_and_force(sim_log, tmp_path, capsys):
    from logcheck._atomic import atomic_output_dir

    out = tmp_path / "r"
    with atomic_output_dir(out) as d:  # an earlier logcheck output: --force may replace what it wrote
        (d / "stale.txt").write_text("old")
    code = main(["analyze", str(sim_log), "-o", str(out), "--format", "json", "--force", "--no-model",
                 "--cable-density", "1.38", "--surrogates", "4", "--boot", "10"])
    assert code == 0
    assert sorted(p.name for p in out.iterdir() if p.name != ".logcheck-output.json") == ["exponents.csv", "flight_vs_model.csv",
                                                                                         "local_stability.csv", "phases.csv",
                                                                                         "results.json"]
    cap = capsys.readouterr()
    assert "report written to" in cap.out
    # stderr is not a terminal here: no progress display, only the one warning that the log's own
    # truth sidecar disagrees with --cable-density.
    assert cap.err.splitlines() == ["logcheck: warning: short092.truth.json says the cable density is 0.92 g/cm^3, "
                                    "but 1.38 g/cm^3 (cli) is used"]
    d = json.loads((out / "results.json").read_text())
    assert d["summary"]["cable"]["source"] == "cli" and d["options"]["model"] is False


@pytest.mark.slow
def test_msg_text_is_escaped_end_to_end(sim_log, tmp_path):
    raw = sim_log.read_bytes()
    old = b"APM 2.8 simulated by logcheck; tethered quad"
    assert raw.count(old) == 1
    evil_log = tmp_path / "evil.bin"
    evil_log.write_bytes(raw.replace(old, EVIL + b"\0" * (len(old) - len(EVIL))))
    out = tmp_path / "evil"
    assert main(["analyze", str(evil_log), "-o", str(out), "--format", "html,pdf,json", "--no-model", *FAST]) == 0
    html = (out / "index.html").read_text()
    assert "<script" not in html.lower()
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    d = json.loads((out / "results.json").read_text())
    assert any(m["text"] == EVIL.decode() for m in d["log_messages"])
    pypdf = pytest.importorskip("pypdf")
    text = "\n".join(p.extract_text() for p in pypdf.PdfReader(str(out / "report.pdf")).pages)
    assert EVIL.decode() in text


@pytest.mark.parametrize(
    "args, message",
    [
        (["analyze", "/nonexistent/flight.bin"], "no such file"),
        (["analyze", "{log}", "--format", "docx"], "unknown format"),
        (["analyze", "{log}", "--cable-density", "-3"], "cable-density"),
        (["analyze", "{log}", "--cable", "/nonexistent/cable.toml"], "no such file"),
        (["analyze", "{garbage}"], "garbage.bin"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, sim_log, tmp_path, capsys):
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(b"\x00\x01 not a log " * 100)
    args = [a.format(log=sim_log, garbage=garbage) for a in args]
    code = main(args + ["-o", str(tmp_path / "out"), *FAST])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()
