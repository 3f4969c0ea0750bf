"""``logcheck.analysis`` on synthetic flights with known content: series preparation, exponents, seeds, report."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import chromium_executable, synthetic_flight

from logcheck.analysis import (
    ALL_CHANNELS,
    ANALYSED_PHASES,
    CHANNELS,
    AnalysisOptions,
    AnalysisResult,
    analyze_flight,
    prepare_channel,
    preprocess,
    resolve_cable_density,
    task_seed,
)
from logcheck.errors import LogcheckError
from logcheck.report.analysis_report import write_report

# Fast estimator settings for most tests (the defaults are exercised in test_analysis_cli.py).
FAST = dict(n_surrogates=9, n_boot=30, linear_region_min_samples=300, local_surrogates=9)


@pytest.fixture(scope="module")
def analysed():
    fl = synthetic_flight(hover_s=150.0)  # 1500 hover samples: Rosenstein is good to ~30 % there
    res = analyze_flight(fl, AnalysisOptions(cable_density_g_cm3=1.38, **FAST))
    return fl, res


# --------------------------------------------------------------------------- series preparation


def test_preprocess_methods():
    k = np.arange(100, dtype=float)
    x = 3.0 + 0.5 * k + np.sin(k)
    assert abs(preprocess(x, "demean").mean()) < 1e-12
    d = preprocess(x, "detrend")
    assert abs(np.polyfit(k, d, 1)[0]) < 1e-12 and abs(d.mean()) < 1e-12
    df = preprocess(x, "diff")
    assert df.size == 99 and abs(df.mean()) < 1e-12
    np.testing.assert_allclose(df + 0.5 + np.diff(np.sin(k)).mean(), 0.5 + np.diff(np.sin(k)), atol=1e-12)
    with pytest.raises(ValueError):
        preprocess(x, "bleach")


def test_yaw_is_unwrapped_and_detrended():
    fl = synthetic_flight()
    pre = prepare_channel(fl, "yaw", 150.0, 240.0, "detrend", min_samples=100)
    assert pre["reason"] is None and pre["preprocessing"] == "unwrap+detrend"
    y = pre["x"]
    # The raw yaw jumps by ~2 pi where it crosses +-pi; the prepared series never does.
    raw = fl.attitude["yaw_rad"].to_numpy()
    assert np.abs(np.diff(raw)).max() > 6.0
    assert np.abs(np.diff(y)).max() < 0.2
    assert abs(np.polyfit(np.arange(y.size), y, 1)[0]) < 1e-10


def test_sample_and_hold_position_is_reduced_to_its_native_rate():
    fl = synthetic_flight()
    pos = fl.position
    # Upsample 10 Hz position to 50 Hz by holding each value (what some loggers do with GPS).
    t50 = np.arange(pos.index[0], pos.index[-1], 0.02)
    held = pos.reindex(pd.Index(t50, name="time_s"), method="ffill")
    fl.position = held
    pre = prepare_channel(fl, "x", 150.0, 240.0, "detrend", min_samples=100)
    assert pre["hold_removed"] > 0.7 * pre["n_raw"]
    assert pre["dt"] == pytest.approx(0.1, rel=0.02)


def test_missing_and_short_channels_get_reasons():
    fl = synthetic_flight(gps=False)
    pre = prepare_channel(fl, "x", 150.0, 240.0, "detrend")
    assert pre["x"] is None and "no horizontal position" in pre["reason"]
    pre = prepare_channel(fl, "roll", 150.0, 160.0, "demean", min_samples=500)
    assert pre["x"] is None and pre["reason"].startswith("phase too short for roll: 101 samples")
    fl.attitude["pitch_rad"] = 0.0
    pre = prepare_channel(fl, "pitch", 150.0, 240.0, "demean")
    assert "constant" in pre["reason"]


def test_task_seed_is_stable_and_distinct():
    assert task_seed(0, "f0/p1/hover/x") == task_seed(0, "f0/p1/hover/x")
    seeds = {task_seed(s, f"f0/p1/hover/{c}") for s in (0, 1) for c in CHANNELS}
    assert len(seeds) == 12
    assert all(0 <= s < 2 ** 32 for s in seeds)


# --------------------------------------------------------------------------- options and cable


def test_options_round_trip_and_validation(tmp_path):
    o = AnalysisOptions(cable_density_g_cm3=0.92, seed=3, preprocessing={"x": "diff"}, jobs=4)
    d = o.to_dict()
    assert "jobs" not in d and d["preprocessing"]["x"] == "diff" and d["preprocessing"]["roll"] == "demean"
    o2 = AnalysisOptions.from_dict(d)
    assert o2.to_dict() == d
    with pytest.raises(LogcheckError, match="cable-density"):
        AnalysisOptions(cable_density_g_cm3=-1)
    with pytest.raises(LogcheckError, match="preprocessing"):
        AnalysisOptions(preprocessing={"x": "bleach"})


def test_cable_density_sources(tmp_path):
    log = tmp_path / "f.bin"
    log.write_bytes(b"")
    assert resolve_cable_density(AnalysisOptions(cable_density_g_cm3=1.84), log)["source"] == "cli"
    toml = tmp_path / "c.toml"
    toml.write_text('[cable]\nname = "PVC"\ndensity_kg_m3 = 1380.0\n')
    c = resolve_cable_density(AnalysisOptions(cable_path=str(toml)), log)
    assert c["source"] == "toml" and c["density_g_cm3"] == pytest.approx(1.38) and c["name"] == "PVC"
    (tmp_path / "f.bin.truth.json").write_text(json.dumps({"cable": {"density_g_cm3": 0.92}}))
    c = resolve_cable_density(AnalysisOptions(), log)
    assert c == {"density_g_cm3": 0.92, "source": "truth", "detail": "f.bin.truth.json"}
    (tmp_path / "f.bin.truth.json").unlink()
    from logcheck.model import load_params

    c = resolve_cable_density(AnalysisOptions(), log, load_params())
    assert c["source"] == "default" and c["density_g_cm3"] == pytest.approx(0.92) and "warning" in c
    bad = tmp_path / "bad.toml"
    bad.write_text("density = 'heavy'\n")
    with pytest.raises(LogcheckError, match="bad.toml"):
        resolve_cable_density(AnalysisOptions(cable_path=str(bad)), log)


# --------------------------------------------------------------------------- the analysis


def test_every_phase_and_channel_has_an_exponent_or_a_reason(analysed):
    _, res = analysed
    d = res.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["schema"] == "logcheck.analysis/2" and d["summary"]["n_flights"] == 1
    f = d["flights"][0]
    names = [p["phase"] for p in f["phases"]]
    assert names == ["takeoff", "hover", "landing"]
    for p in f["phases"]:
        assert set(p["channels"]) == set(ALL_CHANNELS) - {"vx", "vy", "vz", "p", "q", "r"}  # no velocity/rates
        for ch, c in p["channels"].items():
            for k in ("lambda_max", "ci_low", "ci_high", "surrogate_p", "reason"):
                assert k in c
            assert (c["lambda_max"] is None) == bool(c["reason"]), (p["phase"], ch, c)
            if c["lambda_max"] is not None:
                assert c["ci_low"] <= c["ci_high"] and 0 < c["surrogate_p"] <= 1
                assert c["n"] >= FAST["linear_region_min_samples"] and c["dt"] == pytest.approx(0.1, rel=1e-3)


def test_hover_roll_is_the_estimators_value_on_the_phase_series(analysed):
    """The pipeline adds nothing to the number: same series, same seed -> the estimator's exact result."""
    from logcheck.lyapunov import estimate_lle

    fl, res = analysed
    hover = res.phase(0, "hover")
    c = hover.channels["roll"]
    roll = fl.attitude["roll_rad"]
    sel = (roll.index >= hover.start_s) & (roll.index <= hover.end_s)
    x = roll[sel].to_numpy()
    est = estimate_lle(x - x.mean(), 0.1, n_surrogates=FAST["n_surrogates"], n_boot=FAST["n_boot"],
                       min_n=FAST["linear_region_min_samples"], seed=c.seed)
    assert c.seed == task_seed(0, f"f0/p{hover.index}/hover/roll")
    assert c.lambda_max == pytest.approx(est.lambda_max, rel=1e-9)
    assert (c.ci_low, c.ci_high) == pytest.approx((est.ci_low, est.ci_high), rel=1e-9)
    assert c.surrogate_p == est.surrogate_p
    # The channel carries the estimator's whole result, typed.
    assert c.estimate.lambda_max == pytest.approx(est.lambda_max, rel=1e-9) and c.estimate.lag == est.lag
    # Against the truth (Lorenz x: 0.906 per Lorenz time unit = 0.181 /s at this sampling): Rosenstein on
    # 1500 samples (~15 mean periods) scatters by about +-30 % between segments.
    assert 0.6 * 0.181 < c.lambda_max < 1.6 * 0.181
    assert c.surrogate_p <= 0.1 + 1e-12  # 9 surrogates: the smallest p is 0.1
    assert c.preprocessing == "demean"
    assert hover.channels["x"].preprocessing == "detrend"
    curve = c.to_dict()["divergence_curve"]
    assert len(curve["t_s"]) == len(curve["mean_log_distance"]) == len(c.estimate.times) > 10


def test_takeoff_too_short_is_stated(analysed):
    _, res = analysed
    tk = res.phase(0, "takeoff")
    for ch in CHANNELS:
        c = tk.channels[ch]
        assert c.lambda_max is None and "too short" in c.reason, c


def test_model_prediction_and_comparison(analysed):
    _, res = analysed
    d = res.to_dict()
    assert d["summary"]["cable"] == {"density_g_cm3": 1.38, "source": "cli", "detail": "--cable-density"}
    hover = res.phase(0, "hover")
    per = hover.model.per_channel
    assert set(per) == set(CHANNELS) and all(isinstance(v, float) for v in per.values())
    assert hover.model.density_g_cm3 == 1.38
    comp = hover.comparison["roll"]
    assert comp.model == per["roll"]
    assert comp.difference == pytest.approx(hover.channels["roll"].lambda_max - per["roll"])
    assert isinstance(comp.model_in_ci, bool)
    ms = d["model"]["phases"]["hover"]
    assert len(ms["history_t"]) == len(ms["history"]) > 10 and len(ms["spectrum"]) == 12
    n_missing = 0
    for p in d["flights"][0]["phases"]:
        for ch, c in p["comparison"].items():
            if c["flight"] is None:  # no estimate: nothing is compared, and the reason is carried over
                n_missing += 1
                assert c["model_in_ci"] is None and c["same_sign"] is None and c["difference"] is None
                assert c["reason"] == p["channels"][ch]["reason"]
            elif abs(c["model"]) < 1e-6:  # numerically zero model value: no ratio, no sign
                assert c["ratio"] is None and c["same_sign"] is None and "numerically zero" in c["note"]
    assert n_missing >= 6  # the whole takeoff


def test_displacement_from_the_takeoff_point(analysed):
    fl, res = analysed
    f = res.flights[0]
    td = f.takeoff_displacement
    assert td["t_s"][0] == pytest.approx(f.origin_s, abs=0.11)
    assert td["x_m"][0] == pytest.approx(0.0, abs=1e-9) and td["y_m"][0] == pytest.approx(0.0, abs=1e-9)
    assert len(td["t_s"]) <= 500 and len(f.displacement["t_s"]) <= 1000
    i0 = np.searchsorted(fl.position.index.to_numpy(), f.origin_s)
    x0 = fl.position["x_m"].to_numpy()[i0]
    j = len(td["t_s"]) // 2
    t_mid = td["t_s"][j]
    x_mid = fl.position["x_m"].to_numpy()[np.searchsorted(fl.position.index.to_numpy(), t_mid)]
    assert td["x_m"][j] == pytest.approx(x_mid - x0, abs=1e-9)


def test_results_do_not_depend_on_jobs():
    fl = synthetic_flight(hover_s=60.0)
    kw = dict(cable_density_g_cm3=0.92, model=False, n_surrogates=4, n_boot=10, linear_region_min_samples=300, local_surrogates=4)
    a = analyze_flight(fl, AnalysisOptions(jobs=1, **kw)).to_dict()
    b = analyze_flight(fl, AnalysisOptions(jobs=2, **kw)).to_dict()
    assert a["flights"] == b["flights"]
    assert a["options"] == b["options"]


def test_surrogates_split_over_workers_give_identical_results(monkeypatch):
    # long series have their surrogates computed in chunks by the worker pool: same numbers as serial
    import logcheck.analysis.tasks as A

    monkeypatch.setattr(A, "SPLIT_MIN_SAMPLES", 300)
    monkeypatch.setattr(A, "SURROGATE_CHUNK", 2)
    fl = synthetic_flight(hover_s=60.0)
    kw = dict(cable_density_g_cm3=0.92, model=False, n_surrogates=5, n_boot=10, linear_region_min_samples=300, local_surrogates=4)
    a = analyze_flight(fl, AnalysisOptions(jobs=1, **kw)).to_dict()
    res = analyze_flight(fl, AnalysisOptions(jobs=2, **kw))
    assert a["flights"] == res.to_dict()["flights"]
    hover = res.phase(0, "hover")
    tested = [c for c in hover.channels.values() if c.surrogate_p is not None]
    assert tested
    for c in tested:  # every draw the sequential test made is there: all 5, or up to the 3rd at or above the data
        prm = c.estimate.parameters
        lams = c.estimate.surrogate_lambdas
        assert len(lams) == prm["surrogate_n_drawn"] <= 5
        hits = sum(v >= prm["surrogate_lambda_data"] for v in lams)
        assert len(lams) == 5 or hits == prm["surrogate_sequential_stop"] == 3
    # every task key has its time, chunks included
    assert all(t > 0 for t in res.timings["tasks_cpu_s"].values())


@pytest.mark.slow
def test_report_files_are_the_same_whether_figures_are_drawn_while_the_pdf_is_laid_out(tmp_path):
    # jobs=2: the figures are drawn in a pool while the PDF reads them one by one; jobs=1: in this process
    fl = synthetic_flight(hover_s=60.0)
    d = analyze_flight(fl, AnalysisOptions(cable_density_g_cm3=0.92, model=False, **FAST)).to_dict()
    write_report(d, tmp_path / "one", ("html", "pdf"), jobs=1)
    write_report(d, tmp_path / "two", ("html", "pdf"), jobs=2)
    for name in ("index.html", "report.pdf"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes(), name
    assert (tmp_path / "one" / "index.html").read_text().count("data:image/png;base64,") >= 4


def test_report_figures_rendered_in_parallel_are_identical():
    from logcheck.report.analysis_report import build_report

    fl = synthetic_flight(hover_s=60.0)
    d = analyze_flight(fl, AnalysisOptions(cable_density_g_cm3=0.92, model=False, **FAST)).to_dict()
    one = build_report(d, jobs=1)
    two = build_report(d, jobs=2)
    png1 = [b.png for b in one.iter_blocks() if hasattr(b, "png")]
    png2 = [b.png for b in two.iter_blocks() if hasattr(b, "png")]
    assert len(png1) >= 4 and png1 == png2
    assert [type(b).__name__ for b in one.blocks] == [type(b).__name__ for b in two.blocks]


def test_phases_without_a_linear_region_exponent_share_one_table_and_draw_no_figures(analysed):
    # Real logs' phases are mostly seconds long: every channel's lambda_max is refused, and each phase had a
    # table of refusals, six empty divergence panels repeating the reasons and a figure of the model alone.
    from logcheck.report import FigureBlock, Heading, Table
    from logcheck.report.analysis_report import _fmt, build_report

    _, res = analysed
    d = res.to_dict()
    sections: dict[str, list] = {}
    current = None
    for b in build_report(d, jobs=1).iter_blocks():
        if isinstance(b, Heading):
            current = b.text if b.text.startswith("Flight 0: ") else None
            if current:
                sections[current] = []
        elif current:
            sections[current].append(b)
    phases = {p["phase"]: p for p in d["flights"][0]["phases"]}
    has = {name for name, p in phases.items() if any(c.get("lambda_max") is not None for c in p["channels"].values())}
    assert "takeoff" not in has and {"hover", "landing"} <= has  # the fixture has both kinds
    assert "Flight 0: takeoff" not in sections
    short = sections["Flight 0: phases without a linear-region exponent"]
    assert not any(isinstance(b, FigureBlock) for b in short)
    (table,) = [b for b in short if isinstance(b, Table)]
    assert [row[0] for row in table.rows] == ["takeoff"]
    row = table.rows[0]
    assert [table.cell(0, j).text for j in range(3, 3 + len(CHANNELS))] == \
        [_fmt(phases["takeoff"]["channels"][c]["lambda_s"]) for c in CHANNELS]
    assert "too short" in row[-1]
    from logcheck.report.analysis_report import _short_phase_cell

    none = _short_phase_cell({"lambda_s": None, "reason_s": "too little data: 0 reference points"})
    assert (none.text, none.mark, none.title) == ("\u2014", "na", "too little data: 0 reference points")
    assert _short_phase_cell({"lambda_s": 0.5, "lambda_s_significant": False}).mark == "fail"
    assert _short_phase_cell({"lambda_s": 0.5, "lambda_s_significant": True}).mark is None
    for phase in has:  # the phases with an exponent keep their table and figures
        assert any(isinstance(b, FigureBlock) and "Rosenstein divergence curves" in b.caption
                   for b in sections[f"Flight 0: {phase}"])


def test_the_exponent_tables_notes_are_given_once(analysed):
    # a real log has an exponent table for every few-second hover piece; the columns' notes came under each
    from logcheck.report import Table
    from logcheck.report.analysis_report import build_report

    _, res = analysed
    tables = [b for b in build_report(res.to_dict(), jobs=1).iter_blocks()
              if isinstance(b, Table) and (b.caption or "").endswith("largest Lyapunov exponent per channel")]
    assert len(tables) >= 2
    assert tables[0].note.startswith("sens.: largest relative change")
    first = tables[0].caption.split(":")[0]
    assert all(t.note == f"Columns, marks and notes as under the first of these tables ({first})." for t in tables[1:])


def test_no_flight_is_reported_not_an_error(tmp_path):
    fl = synthetic_flight()
    fl.position["z_m"] = 0.0 + np.random.default_rng(0).normal(0, 0.01, len(fl.position))
    fl.altitude["ctun_alt_m"] = fl.position["z_m"]
    res = analyze_flight(fl, AnalysisOptions(cable_density_g_cm3=0.92, model=False, **FAST))
    d = res.to_dict()
    assert d["flights"] == [] and d["summary"]["n_flights"] == 0
    assert any("no flight" in w for w in d["summary"]["warnings"])
    out = tmp_path / "rep"
    write_report(res, out, ("html", "pdf", "json"))
    html = (out / "index.html").read_text()
    assert "No flight was found in this log" in html


# --------------------------------------------------------------------------- report


@pytest.fixture(scope="module")
def report_dir(analysed, tmp_path_factory):
    _, res = analysed
    out = tmp_path_factory.mktemp("rep") / "synthetic"
    write_report(res, out, ("html", "pdf", "json"))
    return out


def test_report_files(report_dir):
    names = sorted(p.name for p in report_dir.iterdir() if p.name != ".logcheck-output.json")
    assert names == ["exponents.csv", "flight_vs_model.csv", "index.html", "local_stability.csv", "phases.csv",
                     "report.pdf", "results.json"]
    d = json.loads((report_dir / "results.json").read_text())
    AnalysisResult.from_dict(d)
    import csv

    local = list(csv.DictReader((report_dir / "local_stability.csv").open()))
    log_rows = [r for r in local if r["scope"] == "log"]
    assert len(log_rows) == sum(len(v) for v in d["pooled"].values()) > 0
    for r in log_rows:
        c = d["pooled"][r["phase"]][r["channel"]]
        assert (float(r["lambda_s_1_s"]) if r["lambda_s_1_s"] else None) == c["lambda_s"]

    rows = list(csv.DictReader((report_dir / "exponents.csv").open()))
    assert len(rows) == len(ANALYSED_PHASES) * len(CHANNELS)
    hover_roll = next(r for r in rows if r["phase"] == "hover" and r["channel"] == "roll")
    assert float(hover_roll["lambda_max_per_s"]) == d["flights"][0]["phases"][1]["channels"]["roll"]["lambda_max"]
    assert all(r["lambda_max_per_s"] or r["reason"] for r in rows)
    mrows = list(csv.DictReader((report_dir / "flight_vs_model.csv").open()))
    assert len(mrows) == 18 and all(r["model_lambda_per_s"] for r in mrows)


def test_report_html_escapes_log_strings_and_is_self_contained(report_dir):
    import re

    html = (report_dir / "index.html").read_text()
    assert "<script" not in html.lower()
    assert html.count("&lt;script&gt;alert(1)&lt;/script&gt;") >= 4  # MSG text, frame, warning, message type
    assert "http://" not in html and "https://" not in html
    for ref in re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)["']""", html):
        assert ref.startswith(("data:image/png;base64,", "#")), ref
    n_img = html.count("<img ")
    assert n_img >= 8  # timeline, 2 displacements, per-phase exponent + divergence, 3 model convergence
    # Every number of the exponent table is in results.json too.
    d = json.loads((report_dir / "results.json").read_text())
    lam = d["flights"][0]["phases"][1]["channels"]["roll"]["lambda_max"]
    from logcheck.report import fmt_num

    assert fmt_num(lam) in html


def test_report_pdf_pages(report_dir):
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(str(report_dir / "report.pdf"))
    text = [p.extract_text() for p in reader.pages]
    assert len(reader.pages) >= 6
    full = "\n".join(text)
    for key in ("Summary", "Phase timeline", "Flight 0", "Model prediction", "Flight against model", "Methods",
                "<script>alert(1)</script>"):
        assert key in full, key
    # The methods section starts on its own page.
    assert any(t.lstrip().startswith("Methods") for t in text)


def test_report_can_be_rebuilt_from_results_json(report_dir, tmp_path):
    d = json.loads((report_dir / "results.json").read_text())
    out = tmp_path / "again"
    write_report(d, out, ("html",))
    a = (report_dir / "index.html").read_text()
    b = (out / "index.html").read_text()
    assert a == b  # figures are rendered deterministically from the JSON


def test_report_renders_in_headless_chromium(report_dir, tmp_path):
    import subprocess

    exe = chromium_executable()
    if exe is None:
        pytest.skip("headless Chromium not installed (apt-get install chromium; .ci/run does it)")
    base = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run", "--enable-logging=stderr", "--v=0",
            f"--user-data-dir={tmp_path / 'profile'}"]
    page = (report_dir / "index.html").resolve()
    # 1. The report as shipped: no console message at all (errors, failed loads, CSP...).
    shot = tmp_path / "shot.png"
    p = subprocess.run(base + ["--window-size=1200,2400", f"--screenshot={shot}", page.as_uri()],
                       capture_output=True, text=True, timeout=120)
    assert shot.is_file() and shot.stat().st_size > 20_000, p.stderr[-2000:]
    console = [ln for ln in p.stderr.splitlines() if "CONSOLE" in ln]
    assert console == [], console
    # 2. A copy with a probe script appended: every image decoded with a non-zero size.
    probe = tmp_path / "probe.html"
    probe.write_text(page.read_text().replace(
        "</body>",
        "<script>window.addEventListener('load',()=>{const im=[...document.images];"
        "document.body.setAttribute('data-probe',im.length+':'+im.filter(i=>i.complete&&i.naturalWidth>0"
        "&&i.naturalHeight>0).length);});</script></body>"))
    p = subprocess.run(base + ["--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=120)
    import re

    m = re.search(r'data-probe="(\d+):(\d+)"', p.stdout)
    assert m, p.stderr[-2000:]
    total, ok = int(m.group(1)), int(m.group(2))
    assert total >= 8 and ok == total
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in p.stdout  # still text in the live DOM


def test_manual_phase_override_is_used(tmp_path):
    override = tmp_path / "phases.toml"
    override.write_text(
        "[[flight]]\nended = \"landed\"\n"
        "  [[flight.phase]]\n  phase = \"hover\"\n  start_s = 140.0\n  end_s = 220.0\n"
        "  [[flight.phase]]\n  phase = \"landing\"\n  start_s = 225.0\n  end_s = 245.0\n"
    )
    fl = synthetic_flight()
    res = analyze_flight(fl, AnalysisOptions(cable_density_g_cm3=0.92, model=False, phases_override=str(override),
                                             **FAST))
    d = res.to_dict()
    phases = [(p["phase"], p["start_s"], p["end_s"]) for p in d["flights"][0]["phases"]]
    assert phases == [("hover", 140.0, 220.0), ("maneuver", 220.0, 225.0), ("landing", 225.0, 245.0)]  # gap filled
    assert d["options"]["phases_override_sha256"] is not None
    assert d["flights"][0]["takeoff_displacement"]["reason"] == "no takeoff phase in this flight"
    assert d["flights"][0]["phases"][0]["channels"]["roll"]["n"] == 801


def test_quantised_repeats_are_kept():
    """Irregular repeats (a slow signal quantised to 1 cm) are data, not sample-and-hold."""
    fl = synthetic_flight()
    z = fl.position["z_m"].to_numpy()
    rng = np.random.default_rng(3)
    slow = 20.0 + np.cumsum(rng.normal(0, 0.004, z.size))
    fl.position["z_m"] = np.round(np.where((fl.position.index > 150) & (fl.position.index < 240), slow, z), 2)
    pre = prepare_channel(fl, "z", 150.0, 240.0, "detrend", min_samples=100)
    assert pre["hold_removed"] == 0 and pre["repeats_kept"] > 0.3 * pre["n_raw"]
    assert pre["dt"] == pytest.approx(0.1, rel=1e-6)


def test_progress_callback_reports_each_stage(tmp_path):
    calls = []
    fl = synthetic_flight(hover_s=60.0)
    res = analyze_flight(fl, AnalysisOptions(cable_density_g_cm3=0.92, model=False, n_surrogates=0, n_boot=0,
                                             linear_region_min_samples=300, local_surrogates=4), progress=lambda *a: calls.append(a))
    write_report(res, tmp_path / "r", ("json",), progress=lambda *a: calls.append(a))
    stages = [c[0] for c in calls]
    assert stages[0] == "segment" and stages[-1] == "report"
    est = [c for c in calls if c[0] == "estimate"]
    n_lle = sum(1 for p in res.flights[0].phases for c in (p.channels or {}).values() if c.seed is not None)
    n_tasks = len(res.timings["tasks_cpu_s"])  # per-phase estimates and pooled local-stability tasks
    assert n_tasks > n_lle and sum(k.startswith("pooled/") for k in res.timings["tasks_cpu_s"]) == n_tasks - n_lle
    assert est[0] == ("estimate", 0, n_tasks) and est[-1] == ("estimate", n_tasks, n_tasks)
    assert [c[1] for c in est] == list(range(n_tasks + 1))
