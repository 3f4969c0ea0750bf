"""logcheck compare on synthetic logs with known exponents: inputs, statistics, cache, parallel runs, Dask, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from logcheck.cache import ResultCache
from logcheck.compare import compare_groups, groups_from_specs, read_manifest
from logcheck.compare.stats import CHANNELS, PHASES
from logcheck.compare.synthetic import synthetic_analyzer, write_synthetic_log
from logcheck.errors import LogcheckError

ANALYZER = "logcheck.compare.synthetic:synthetic_analyzer"
CALLS: list[str] = []


def counting_analyzer(path, options=None):
    """Counts analyses (in-process runs only, jobs=1)."""
    CALLS.append(Path(path).name)
    return synthetic_analyzer(path, options)


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LOGCHECK_CACHE_DIR", str(tmp_path / "cache"))
    CALLS.clear()


def _flight(rng, scale=1.0, disp=0.2, phases=PHASES):
    base = {"x": 0.42, "y": 0.45, "z": 0.37, "roll": 0.025, "pitch": 0.03, "yaw": 0.02}
    out = {}
    for p in phases:
        out[p] = {c: float(v * (scale if c in ("x", "y", "z") else 1.0) * (1 + 0.03 * rng.standard_normal()))
                  for c, v in base.items()}
    out["displacement"] = {"x_amp_m": disp * scale, "y_amp_m": 0.8 * disp * scale}
    return out


def _make_logs(folder: Path, prefix: str, n_logs: int, scale: float, seed: int, flights_per_log: int = 2):
    rng = np.random.default_rng(seed)
    paths = []
    for i in range(n_logs):
        paths.append(write_synthetic_log(folder / f"{prefix}_{i:02d}.json",
                                         [_flight(rng, scale) for _ in range(flights_per_log)]))
    return paths


def _groups(tmp_path, scale_heavy=1.2, n=5, seed_heavy=2):
    _make_logs(tmp_path / "logs", "light", n, 1.0, 1)
    _make_logs(tmp_path / "logs", "heavy", n, scale_heavy, seed_heavy)
    return groups_from_specs([f"0.92={tmp_path}/logs/light_*.json", f"1.84={tmp_path}/logs/heavy_*.json"])


def _cmp(groups, **kw):
    kw.setdefault("analyzer", ANALYZER)
    kw.setdefault("jobs", 1)
    kw.setdefault("model", False)
    kw.setdefault("n_boot", 500)
    kw.setdefault("n_perm", 500)
    return compare_groups(groups, "0.92", {"seed": 0}, **kw).to_dict()


# ------------------------------------------------------------------------------------------------ statistics
def test_identical_groups_give_zero_change_and_no_significance(tmp_path):
    _make_logs(tmp_path / "a", "f", 4, 1.0, 7)
    _make_logs(tmp_path / "b", "f", 4, 1.0, 7)  # same seed: the very same exponents
    groups = groups_from_specs([f"0.92={tmp_path}/a/*.json", f"1.38={tmp_path}/b/*.json"])
    d = _cmp(groups)
    for p in PHASES:
        for c in CHANNELS:
            vb = d["stats"]["1.38"][p]["channels"][c]["vs_baseline"]
            assert vb["pct_change"] == pytest.approx(0.0, abs=1e-9)
            assert vb["arrow"] == "─" and vb["p_value"] == pytest.approx(1.0) and vb["significant"] is False
        ov = d["stats"]["1.38"][p]["overall"]
        assert ov["overall_change_pct"] == pytest.approx(0.0, abs=1e-9) and ov["significant"] is False


def test_shifted_group_is_significant_in_xyz_only(tmp_path):
    d = _cmp(_groups(tmp_path))
    assert d["groups"][0]["n_flights"] == 10 and d["groups"][1]["n_flights"] == 10
    for p in PHASES:
        chans = d["stats"]["1.84"][p]["channels"]
        for c in ("x", "y", "z"):
            vb = chans[c]["vs_baseline"]
            assert vb["arrow"] == "↑" and 14 < vb["pct_change"] < 26
            assert 0 < vb["pct_ci_low"] < vb["pct_change"] < vb["pct_ci_high"] < 30
            assert vb["significant"] is True and vb["n_group"] == 10 and vb["n_baseline"] == 10
        # attitude channels: same distribution in both groups
        assert sum(chans[c]["vs_baseline"]["significant"] for c in ("roll", "pitch", "yaw")) <= 1
        ov = d["stats"]["1.84"][p]["overall"]
        assert ov["significant"] is True and ov["direction"] == "less stable"
        assert ov["overall_change_pct"] == pytest.approx(
            sum(abs(chans[c]["vs_baseline"]["pct_change"]) for c in CHANNELS))
    # baseline mean equals the mean of its per-flight values
    rec = d["stats"]["0.92"]["takeoff"]["channels"]["x"]
    assert rec["mean"] == pytest.approx(np.mean(rec["values"])) and rec["ci_low"] < rec["mean"] < rec["ci_high"]
    # displacement during takeoff scales with the synthetic amplitude (1.2x)
    dx = d["displacement"]["1.84"]["takeoff_max_abs_x_m"]
    assert dx["arrow"] == "↑" and 15 < dx["pct_change"] < 25


def test_results_are_reproducible_for_a_seed(tmp_path):
    groups = _groups(tmp_path)
    a = _cmp(groups, cache=False)
    b = _cmp(groups, cache=False)
    a.pop("run"), b.pop("run")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_single_flight_group_gets_numbers_but_no_claim(tmp_path):
    _make_logs(tmp_path / "a", "base", 3, 1.0, 1)
    _make_logs(tmp_path / "b", "one", 1, 1.3, 2, flights_per_log=1)
    groups = groups_from_specs([f"0.92={tmp_path}/a/*.json", f"1.38={tmp_path}/b/*.json"])
    d = _cmp(groups)
    rec = d["stats"]["1.38"]["takeoff"]["channels"]["x"]
    assert rec["n"] == 1 and rec["mean"] is not None and rec["ci_low"] is None
    vb = rec["vs_baseline"]
    assert vb["pct_change"] > 0 and vb["p_value"] is None and vb["significant"] is None
    assert "1 flight" in vb["note"]
    assert d["stats"]["1.38"]["takeoff"]["overall"]["p_value"] is None


def test_failed_and_empty_logs_are_listed_and_skipped(tmp_path):
    groups = _groups(tmp_path, n=3)
    bad = tmp_path / "logs" / "heavy_bad.json"
    bad.write_text(json.dumps({"fail": "corrupt <script>alert(1)</script> block"}))
    (tmp_path / "logs" / "heavy_junk.json").write_bytes(b"\x00\x01binary")
    groups = groups_from_specs([f"0.92={tmp_path}/logs/light_*.json", f"1.84={tmp_path}/logs/heavy_*.json"])
    d = _cmp(groups)
    names = sorted(f["name"] for f in d["failed"])
    assert names == ["heavy_bad.json", "heavy_junk.json"]
    assert any("<script>" in f["error"] for f in d["failed"])
    assert d["run"]["failed"] == 2 and d["groups"][1]["n_logs"] == 5 and d["groups"][1]["n_logs_ok"] == 3
    assert d["stats"]["1.84"]["takeoff"]["channels"]["x"]["n"] == 6


def test_missing_phase_and_null_estimates_are_missing_not_zero(tmp_path):
    rng = np.random.default_rng(0)
    fl = [_flight(rng, phases=("takeoff", "hover")) for _ in range(3)]
    fl[0]["takeoff"]["yaw"] = None
    write_synthetic_log(tmp_path / "a" / "a.json", fl)
    write_synthetic_log(tmp_path / "b" / "b.json", [_flight(rng) for _ in range(3)])
    d = _cmp(groups_from_specs([f"0.92={tmp_path}/a/*.json", f"1.38={tmp_path}/b/*.json"]))
    base = d["stats"]["0.92"]
    assert base["landing"]["channels"]["x"]["n"] == 0 and base["landing"]["channels"]["x"]["n_missing"] == 3
    assert base["takeoff"]["channels"]["yaw"]["n"] == 2
    assert d["stats"]["1.38"]["landing"]["channels"]["x"]["vs_baseline"]["pct_change"] is None


# ------------------------------------------------------------------------------------------------ cache and runners
def test_rerun_analyses_only_new_logs_and_ignores_corrupt_entries(tmp_path):
    groups = _groups(tmp_path, n=3)
    cache = ResultCache()
    d1 = _cmp(groups, analyzer=counting_analyzer, cache=cache)
    assert len(CALLS) == 6 and d1["run"]["analysed"] == 6 and d1["run"]["cached"] == 0
    CALLS.clear()
    d2 = _cmp(groups, analyzer=counting_analyzer, cache=ResultCache())
    assert CALLS == [] and d2["run"]["cached"] == 6
    d1.pop("run"), d2.pop("run")
    assert d1 == d2
    # add one log -> only that one is analysed
    _make_logs(tmp_path / "logs", "heavy_new", 1, 1.2, 9)
    groups = groups_from_specs([f"0.92={tmp_path}/logs/light_*.json", f"1.84={tmp_path}/logs/heavy*.json"])
    d3 = _cmp(groups, analyzer=counting_analyzer, cache=ResultCache())
    assert CALLS == ["heavy_new_00.json"] and d3["run"]["cached"] == 6
    # a corrupted entry is ignored and re-analysed
    entries = sorted((tmp_path / "cache" / "results").glob("*/*.json"))
    assert len(entries) == 7
    entries[0].write_text("{truncated")
    CALLS.clear()
    d4 = _cmp(groups, analyzer=counting_analyzer, cache=ResultCache())
    assert len(CALLS) == 1 and d4["run"]["cache"]["corrupt"] == 1
    # other analysis options -> other keys; --no-cache analyses everything and writes nothing
    CALLS.clear()
    compare_groups(groups, "0.92", {"seed": 1}, analyzer=counting_analyzer, jobs=1, model=False, n_boot=200,
                   n_perm=200, cache=ResultCache())
    assert len(CALLS) == 7
    CALLS.clear()
    _cmp(groups, analyzer=counting_analyzer, cache=ResultCache(enabled=False))
    assert len(CALLS) == 7 and len(list((tmp_path / "cache" / "results").glob("*/*.json"))) == 14


def test_editing_a_log_invalidates_its_entry(tmp_path):
    groups = _groups(tmp_path, n=2)
    _cmp(groups, analyzer=counting_analyzer, cache=ResultCache())
    CALLS.clear()
    p = tmp_path / "logs" / "light_00.json"
    spec = json.loads(p.read_text())
    spec["flights"][0]["takeoff"]["x"] = 9.0
    p.write_text(json.dumps(spec))
    d = _cmp(groups, analyzer=counting_analyzer, cache=ResultCache())
    assert CALLS == ["light_00.json"]
    assert 9.0 in d["stats"]["0.92"]["takeoff"]["channels"]["x"]["values"]


def test_two_processes_give_the_same_comparison(tmp_path):
    groups = _groups(tmp_path, n=3)
    serial = _cmp(groups, cache=False)
    parallel = _cmp(groups, cache=False, jobs=2)
    assert parallel["run"]["analysed"] == 6
    serial.pop("run"), parallel.pop("run")
    assert serial == parallel


def test_dask_local_cluster_runs_the_same_tasks(tmp_path):
    distributed = pytest.importorskip("distributed")
    groups = _groups(tmp_path, n=2)
    local = _cmp(groups, cache=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cl:
        d = _cmp(groups, cache=ResultCache(), scheduler=cl.scheduler_address)
        assert d["run"]["analysed"] == 4 and d["run"]["scheduler"] == cl.scheduler_address
        again = _cmp(groups, cache=ResultCache(), scheduler=cl.scheduler_address)
        assert again["run"]["cached"] == 4 and again["run"]["analysed"] == 0
    local.pop("run"), d.pop("run")
    assert local == d


def test_unreachable_scheduler_is_a_clean_error(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr("logcheck.compare.runner.DASK_CONNECT_TIMEOUT", "1s")
    groups = _groups(tmp_path, n=1)
    with pytest.raises(LogcheckError, match="cannot connect"):
        _cmp(groups, cache=False, scheduler="tcp://127.0.0.1:9")


# ------------------------------------------------------------------------------------------------ inputs
def test_manifest_csv_and_toml(tmp_path):
    _make_logs(tmp_path / "flights", "pe", 2, 1.0, 1)
    _make_logs(tmp_path / "flights", "pvc", 2, 1.2, 2)
    (tmp_path / "m.csv").write_text(
        "# cable test\npath,cable,density_g_cm3,length_m,cross_section_m2,notes\n"
        "flights/pe_00.json,PE,0.92,30,,first\nflights/pe_01.json,PE,0.92,30,,\n"
        "flights/pvc_00.json,PVC,1.38,,,\n\nflights/pvc_01.json,PVC,,,,\n", encoding="utf-8")
    groups, base = read_manifest(tmp_path / "m.csv")
    assert [g.label for g in groups] == ["PE", "PVC"] and base is None
    assert groups[0].density_g_cm3 == 0.92 and groups[0].length_m == 30 and groups[0].density_source == "manifest"
    assert [e.path for e in groups[1].entries] == [tmp_path / "flights/pvc_00.json", tmp_path / "flights/pvc_01.json"]
    assert groups[0].entries[0].notes == "first"
    (tmp_path / "m.toml").write_text(
        'baseline = "PVC"\n[[log]]\npath = "flights/pe_00.json"\ncable = "PE"\ndensity_g_cm3 = 0.92\n'
        '[[log]]\npath = "flights/pvc_00.json"\nlabel = "PVC"\ndensity_g_cm3 = 1.38\n', encoding="utf-8")
    groups, base = read_manifest(tmp_path / "m.toml")
    assert base == "PVC" and [g.density_g_cm3 for g in groups] == [0.92, 1.38]


@pytest.mark.parametrize("body, message", [
    ("path,cable,density_g_cm3\nflights/pe_00.json,PE,0.92\nflights/nope.json,PE,0.92\n", "m.csv row 3: flights/nope.json: file not found"),
    ("path,cable,colour\nflights/pe_00.json,PE,red\n", "unknown column"),
    ("path,cable,density_g_cm3\nflights/pe_00.json,PE,heavy\n", "density_g_cm3 must be a number"),
    ("path,cable,density_g_cm3\nflights/pe_00.json,PE,-1\n", "positive"),
    ("path,cable,density_g_cm3\nflights/pe_00.json,PE,0.92\nflights/pe_01.json,PE,1.38\n", "disagrees"),
    ("path,cable\nflights/pe_00.json,PE\nflights/pe_00.json,PVC\n", "already listed under cable 'PE'"),
    ("path,cable\nflights/pe_00.json,\n", "empty cable label"),
    ("path,cable\n", "lists no logs"),
])
def test_manifest_errors_name_the_row(tmp_path, body, message):
    _make_logs(tmp_path / "flights", "pe", 2, 1.0, 1)
    (tmp_path / "m.csv").write_text(body, encoding="utf-8")
    with pytest.raises(LogcheckError, match=message.replace("(", r"\(")):
        read_manifest(tmp_path / "m.csv")


def test_group_specs_merge_labels_and_find_densities(tmp_path):
    a = _make_logs(tmp_path, "a", 2, 1.0, 1)
    b = _make_logs(tmp_path, "b", 2, 1.0, 2)
    _make_logs(tmp_path, "c", 1, 1.0, 3)
    for p in b:
        p.with_suffix(".truth.json").write_text(json.dumps({"cable": {"density_g_cm3": 1.38}}))
    groups = groups_from_specs([f"0.92={tmp_path}/a_00.json", f"0.92={tmp_path}/a_*.json",
                                f"PVC={tmp_path}/b_*.json", f"PU={tmp_path}/c_*.json"],
                               density_specs=["PU=1.2"])
    g = {x.label: x for x in groups}
    assert [e.path for e in g["0.92"].entries] == a  # same label twice adds, duplicates once
    assert (g["0.92"].density_g_cm3, g["0.92"].density_source) == (0.92, "label")
    assert (g["PVC"].density_g_cm3, g["PVC"].density_source) == (1.38, "truth")
    assert (g["PU"].density_g_cm3, g["PU"].density_source) == (1.2, "--density")
    assert len(g["PVC"].entries) == 2  # sidecars are not logs
    with pytest.raises(LogcheckError, match="no files match"):
        groups_from_specs([f"A={tmp_path}/zzz*.bin"])
    with pytest.raises(LogcheckError, match="already in group"):
        groups_from_specs([f"A={tmp_path}/a_*.json", f"B={tmp_path}/a_00.json"])
    with pytest.raises(LogcheckError, match="no group labelled"):
        groups_from_specs([f"A={tmp_path}/a_*.json"], ["B=1"])
    b[1].with_suffix(".truth.json").write_text(json.dumps({"density_g_cm3": 1.84}))
    with pytest.raises(LogcheckError, match="disagree"):
        groups_from_specs([f"PVC={tmp_path}/b_*.json"])


def test_bad_group_sets_are_rejected(tmp_path):
    groups = _groups(tmp_path, n=1)
    with pytest.raises(LogcheckError, match="at least two"):
        compare_groups(groups[:1], None, {}, analyzer=ANALYZER, cache=False, model=False)
    with pytest.raises(LogcheckError, match="--baseline nope"):
        compare_groups(groups, "nope", {}, analyzer=ANALYZER, cache=False, model=False)


# ------------------------------------------------------------------------------------------------ CLI
def test_cli_end_to_end_on_synthetic_logs(tmp_path, capsys, monkeypatch):
    from logcheck.cli import main

    _groups(tmp_path, n=3)
    monkeypatch.chdir(tmp_path)
    args = ["compare", "--analyzer", ANALYZER, "--group", "0.92=logs/light_*.json", "--group",
            "1.84=logs/heavy_*.json", "--baseline", "0.92", "--jobs", "1", "--no-model", "--n-boot", "200",
            "--n-perm", "200", "--format", "json"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "6 analysed, 0 from cache" in out and "overall change (signed sum) takeoff" in out
    # one summary line per group: flights, and per-flight cells with lambda_S (every synthetic cell has one)
    import re

    for label in ("0.92", "1.84"):
        m = re.search(rf"{re.escape(label)}: 6 flight\(s\), (\d+) of (\d+) per-flight cells with lambda_S", out)
        assert m and m.group(1) == m.group(2) and int(m.group(1)) >= 6 * 6, out
    assert "(baseline)" in out
    rep = tmp_path / "reports" / "compare-0.92-1.84"
    assert sorted(p.name for p in rep.iterdir() if p.name != ".logcheck-output.json") == ["comparison.csv", "comparison.json", "flights.csv"]
    data = json.loads((rep / "comparison.json").read_text(encoding="utf-8"))
    assert data["schema"] == "logcheck.compare/1" and data["baseline"] == "0.92"
    # existing output without --force: exit 2; with --force the re-run is served from the cache
    assert main(args) == 2
    assert "use --force" in capsys.readouterr().err
    assert main(args + ["--force"]) == 0
    assert "0 analysed, 6 from cache" in capsys.readouterr().out


def test_cli_manifest_missing_file_exits_2(tmp_path, capsys):
    from logcheck.cli import main

    (tmp_path / "m.csv").write_text("path,cable,density_g_cm3\nnowhere.bin,PE,0.92\n")
    assert main(["compare", str(tmp_path / "m.csv"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "m.csv row 2: nowhere.bin: file not found" in err and not (tmp_path / "out").exists()


def test_cli_all_logs_failing_is_an_error(tmp_path, capsys):
    from logcheck.cli import main

    for lab in ("a", "b"):
        (tmp_path / f"{lab}.json").write_text(json.dumps({"fail": "bad"}))
    code = main(["compare", "--analyzer", ANALYZER, "-g", f"A={tmp_path}/a.json", "-g", f"B={tmp_path}/b.json",
                 "--jobs", "1", "--no-model", "-o", str(tmp_path / "out")])
    assert code == 2 and "none of the 2 logs" in capsys.readouterr().err


def test_progress_callback_counts_every_log(tmp_path):
    groups = _groups(tmp_path, n=2)
    ticks = []
    _cmp(groups, cache=False, progress=lambda done, total, name: ticks.append((done, total, name)))
    assert [t[0] for t in ticks] == [1, 2, 3, 4] and {t[1] for t in ticks} == {4}
    assert sorted(t[2] for t in ticks) == ["heavy_00.json", "heavy_01.json", "light_00.json", "light_01.json"]


def test_cli_scheduler_option_uses_the_cluster(tmp_path, capsys, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from logcheck.cli import main

    _groups(tmp_path, n=2)
    monkeypatch.chdir(tmp_path)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cl:
        code = main(["compare", "--analyzer", ANALYZER, "-g", "0.92=logs/light_*.json", "-g", "1.84=logs/heavy_*.json",
                     "--scheduler", cl.scheduler_address, "--no-model", "--format", "json", "--quiet", "-o", "out",
                     "--n-boot", "200", "--n-perm", "200"])
    assert code == 0
    run = json.loads((tmp_path / "out" / "comparison.json").read_text())["run"]
    assert run["scheduler"] == cl.scheduler_address and run["analysed"] == 4
    assert capsys.readouterr().out == ""  # --quiet


def changing_analyzer(path, options=None):
    """Returns a result whose input hash is not the file's (as if the file changed mid-analysis)."""
    res = synthetic_analyzer(path, options)
    res["input"]["sha256"] = "0" * 64
    return res


def test_result_of_a_file_changed_during_analysis_is_not_cached(tmp_path):
    groups = _groups(tmp_path, n=2)
    d = _cmp(groups, analyzer=changing_analyzer, cache=ResultCache())
    assert d["run"]["analysed"] == 4 and sum("file changed during the analysis" in w for w in d["warnings"]) == 4
    assert not list((tmp_path / "cache").glob("results/*/*.json"))


@pytest.mark.parametrize("body, message", [
    ("[[log]]\npath = 'flights/pe_00.json'\ncable = 'PE'\n[[log]]\npath = 'flights/gone.bin'\ncable = 'PE'\n",
     r"m.toml \[\[log\]\] #2: flights/gone.bin: file not found"),
    ("[[log]\n", "invalid TOML"),
    ("cables = 1\n", "unknown top-level key"),
    ("log = 3\n", "array of tables"),
])
def test_toml_manifest_errors(tmp_path, body, message):
    _make_logs(tmp_path / "flights", "pe", 1, 1.0, 1)
    (tmp_path / "m.toml").write_text(body, encoding="utf-8")
    with pytest.raises(LogcheckError, match=message):
        read_manifest(tmp_path / "m.toml")


def test_two_formats_of_one_simulated_flight_are_flagged(tmp_path):
    groups = _groups(tmp_path, n=2)
    # a second "format" of light_00 sharing its truth sidecar
    src = tmp_path / "logs" / "light_00.json"
    (tmp_path / "logs" / "light_00.truth.json").write_text(json.dumps({"density_g_cm3": 0.92}))
    twin = tmp_path / "logs" / "light_00.tlog"
    twin.write_bytes(src.read_bytes())
    groups = groups_from_specs([f"0.92={tmp_path}/logs/light_*", f"1.84={tmp_path}/logs/heavy_*.json"])
    d = _cmp(groups, cache=False)
    assert any("share the truth sidecar light_00.truth.json" in w for w in d["warnings"])
