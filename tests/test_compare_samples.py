"""logcheck compare with the real analysis engine and model: model column, sample logs, real logs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import SAMPLE_LOGS
from logcheck.cache import ResultCache
from logcheck.compare import Group, LogEntry, compare_groups, model_predictions, read_manifest, truth_density
from logcheck.compare.stats import CHANNELS, PHASES
from logcheck.compare.synthetic import write_synthetic_log

SYNTH = "logcheck.compare.synthetic:synthetic_analyzer"


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LOGCHECK_CACHE_DIR", str(tmp_path / "cache"))


def _synthetic_groups(tmp_path):
    flights = [{p: {c: 0.4 + 0.01 * k for c in CHANNELS} for p in PHASES} for k in range(2)]
    a = write_synthetic_log(tmp_path / "a.json", flights)
    b = write_synthetic_log(tmp_path / "b.json", flights)
    return [Group("PE", 0.92, "manifest", entries=[LogEntry(a, "test")]),
            Group("PVC", 1.38, "manifest", entries=[LogEntry(b, "test")])]


def test_model_column_equals_the_model_modules_output(tmp_path):
    from logcheck.model import load_params, phase_spectrum

    groups = _synthetic_groups(tmp_path)
    res = compare_groups(groups, "PE", {"seed": 0}, analyzer=SYNTH, jobs=2, cache=ResultCache(), n_boot=200,
                         n_perm=200, model=True).to_dict()
    m = res["model"]
    assert m["available"] and m["method"] == "spectrum"
    params = load_params()
    for g in groups:
        direct = phase_spectrum(params, "hover", g.density_g_cm3, method="spectrum").per_channel
        assert m["groups"][g.label]["hover"]["per_channel"] == {c: float(direct[c]) for c in CHANNELS}
    b, h = (m["groups"][k]["takeoff"]["per_channel"] for k in ("PE", "PVC"))
    for c in CHANNELS:
        pct = m["groups"]["PVC"]["takeoff"]["pct_change"][c]
        if abs(b[c]) > 1e-6:
            assert pct == pytest.approx(100 * (h[c] - b[c]) / abs(b[c]))
        else:
            assert pct is None
    # a second run takes the predictions from the cache, unchanged
    again = compare_groups(groups, "PE", {"seed": 0}, analyzer=SYNTH, jobs=1, cache=ResultCache(), n_boot=200,
                           n_perm=200, model=True).to_dict()
    assert again["model"]["groups"] == m["groups"]


def test_manifest_cable_length_reaches_the_model(tmp_path):
    from logcheck.model import load_params, phase_spectrum

    groups = _synthetic_groups(tmp_path)
    groups[1].length_m = 30.0
    m = model_predictions(groups, "PE", {}, phases=("hover",), cache=None, jobs=1)
    direct = phase_spectrum(load_params(overrides={"cable.length_m": 30.0}), "hover", 1.38).per_channel
    assert m["groups"]["PVC"]["hover"]["per_channel"] == {c: float(direct[c]) for c in CHANNELS}
    assert m["inputs"]["PVC"]["overrides"] == {"cable.length_m": 30.0}


def _sample_groups(per_group=2) -> list[Group]:
    """The lightest and the heaviest cable of the sample logs, ``per_group`` .bin logs each."""
    by: dict[float, list[Path]] = {}
    for p in sorted(SAMPLE_LOGS.glob("*.bin")):
        d = truth_density(p)
        if d is not None:
            by.setdefault(d, []).append(p)
    assert len(by) >= 2, f"the shipped sample logs in {SAMPLE_LOGS} should cover at least two cable densities"
    chosen = [min(by), max(by)]
    return [Group(f"{d:g}", d, "truth", entries=[LogEntry(p, "sample") for p in by[d][:per_group]]) for d in chosen]


@pytest.mark.slow
def test_compare_on_sample_logs(tmp_path):
    from logcheck.model import load_params, phase_spectrum
    from logcheck.report.compare_report import write_comparison_report

    from logcheck.analysis import AnalysisOptions

    groups = _sample_groups()
    # light analysis settings (no surrogates, no per-estimate bootstrap) keep the test short
    opts = AnalysisOptions(model=False, n_surrogates=0, n_boot=50, local_surrogates=9)
    res = compare_groups(groups, groups[0].label, opts, jobs=2, cache=ResultCache(), n_boot=300, n_perm=300)
    d = res.to_dict()
    assert d["failed"] == [], d["failed"]
    assert d["run"]["analysed"] == sum(len(g.entries) for g in groups)
    # real results carry the hash of the bytes analysed, equal to ours, so they were cached
    assert all(o.result["input"]["sha256"] == o.sha256 for o in res.outcomes)
    assert d["warnings"] == [] or not any("file changed" in w for w in d["warnings"])
    # per log one analysis and its per-phase estimates, per cable three model phases and its pooled cells,
    # one shared estimator choice
    n_est = sum(_n_estimates(o.result) for o in res.outcomes)
    assert n_est >= 6 * len(res.outcomes)
    kinds = [json.loads(p.read_text(encoding="utf-8"))["kind"] for p in (tmp_path / "cache").glob("results/*/*.json")]
    assert kinds.count("analysis") == d["run"]["analysed"] and kinds.count("estimate") == n_est
    assert len(list((tmp_path / "cache").glob("results/*/*.json"))) == (d["run"]["analysed"] + n_est
                                                                        + 4 * len(groups) + 1)
    assert [g["density_source"] for g in d["groups"]] == ["truth", "truth"]
    # the analysis was told each group's density and used it
    for o in res.outcomes:
        grp = next(g for g in groups if g.label == o.task.group)
        assert o.result["summary"]["cable"]["density_g_cm3"] == grp.density_g_cm3
    assert [g["label"] for g in d["groups"]] == [g.label for g in groups]
    for g in d["groups"]:
        assert g["n_flights"] >= len(g["logs"])  # every sample log has at least one flight
        for ph in PHASES:
            chans = d["stats"][g["label"]][ph]["channels"]
            assert set(chans) == set(CHANNELS)
            for c in CHANNELS:
                vals = [v for v in chans[c]["values"] if v is not None]
                assert chans[c]["n"] == len(vals)
                if vals:
                    assert chans[c]["mean"] == pytest.approx(np.mean(vals))
    # one estimator choice for every log of every group, recorded in each log's results
    shared = [o.result["estimator_config"] for o in res.outcomes]
    assert shared[0] and all(c == shared[0] for c in shared)
    assert d["settings"]["quantity"] == "lambda_s"
    for g in d["groups"]:
        for ph in PHASES:
            chans = d["stats"][g["label"]][ph]["channels"]
            for c in CHANNELS:  # no blank panel: every flight has lambda_S in every cell
                assert chans[c]["n"] == g["n_flights"], (g["label"], ph, c)
                cell = d["group_pooled"][g["label"]][ph][c]
                assert cell["lambda_s"] is not None and cell["lambda_s_ci"] is not None
                assert cell["parameters_shared"] is True and cell["n_segments"] == g["n_flights"]
        for ph in PHASES:
            if g["label"] != d["baseline"]:
                ov = d["stats"][g["label"]][ph]["overall"]
                assert set(ov["channels_used"]) <= set(CHANNELS) and "signed_sum_pct" in ov and "sum_abs_pct" in ov
    # the model column is the model module's own output for each cable's density
    params = load_params()
    for g in groups:
        direct = phase_spectrum(params, "takeoff", g.density_g_cm3, method="spectrum").per_channel
        assert d["model"]["groups"][g.label]["takeoff"]["per_channel"] == {c: float(direct[c]) for c in CHANNELS}
    # takeoff displacement traces reach the comparison (the report draws them: test_compare_report.py)
    traces = [f["takeoff_displacement"] for f in d["flights"]]
    assert all(t and len(t["t_s"]) == len(t["x_m"]) == len(t["y_m"]) > 10 for t in traces)
    written = write_comparison_report(tmp_path / "rep", d, ("json",))
    assert json.loads((tmp_path / "rep" / "comparison.json").read_text(encoding="utf-8"))["stats"] == d["stats"]
    assert len(written) == 3
    _rerun_reads_no_log(groups, opts, d, tmp_path)


def _n_estimates(result: dict) -> int:
    """Per-phase estimates an analysis ran (channels with a seed)."""
    return sum(c.get("seed") is not None for f in result["flights"] for p in f["phases"]
               for c in (p.get("channels") or {}).values())


@pytest.mark.slow
def test_a_log_added_to_a_comparison_reuses_the_other_logs_estimates(tmp_path, monkeypatch):
    """The shared choice moves, so every log is analysed again, but not its per-phase estimates: those of
    the logs analysed before come from the cache, and the comparison is the one a cold run gives."""
    import logcheck.lyapunov as lyapunov
    from logcheck.analysis import AnalysisOptions

    opts = AnalysisOptions(model=False, n_surrogates=0, n_boot=50, local_surrogates=9)
    small, full = _sample_groups(per_group=1), _sample_groups(per_group=2)
    first = compare_groups(small, small[0].label, opts, jobs=2, cache=ResultCache(), n_boot=200, n_perm=200)
    calls = []
    run = lyapunov.estimate_lle
    monkeypatch.setattr(lyapunov, "estimate_lle", lambda *a, **k: calls.append(1) or run(*a, **k))
    res = compare_groups(full, full[0].label, opts, jobs=1, cache=ResultCache(), n_boot=200, n_perm=200)
    assert res.to_dict()["run"]["analysed"] == len(res.outcomes) == 4  # the shared choice moved
    new = [o for o in res.outcomes if str(o.task.path) not in {str(e.path) for g in small for e in g.entries}]
    assert len(new) == 2 and len(calls) == sum(_n_estimates(o.result) for o in new) > 0
    assert sum(_n_estimates(o.result) for o in first.outcomes) > 0
    monkeypatch.setattr(lyapunov, "estimate_lle", run)
    cold = compare_groups(full, full[0].label, opts, jobs=2, cache=ResultCache(tmp_path / "other"), n_boot=200,
                          n_perm=200).to_dict()
    a, b = res.to_dict(), cold
    a.pop("run"), b.pop("run")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def _rerun_reads_no_log(groups, opts, first: dict, tmp_path) -> None:
    """A cached re-run serves the shared estimator choice and the pooled cells from the cache: no log is read
    or pooled again, and the comparison is the same (run counters aside)."""
    import logcheck.compare.core as core
    import logcheck.stability as stability

    def refuse(*a, **k):
        raise AssertionError("a cached re-run recomputed cross-log work")

    saved = stability.shared_estimator_config, core._group_pooled
    stability.shared_estimator_config, core._group_pooled = refuse, refuse
    try:
        again = compare_groups(groups, groups[0].label, opts, jobs=2, cache=ResultCache(), n_boot=300,
                               n_perm=300).to_dict()
    finally:
        stability.shared_estimator_config, core._group_pooled = saved
    assert again["run"]["cached"] == first["run"]["analysed"]
    a, b = dict(first), dict(again)
    a.pop("run"), b.pop("run")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    # another seed is another key: the pooled cells are recomputed
    calls = []
    core._group_pooled = lambda *a, **k: calls.append(1) or {}
    try:
        compare_groups(groups, groups[0].label, opts, jobs=1, cache=ResultCache(), n_boot=50, n_perm=50, seed=1)
    finally:
        core._group_pooled = saved[1]
    assert calls == [1]


@pytest.mark.slow
@pytest.mark.reallogs
def test_compare_groups_of_real_logs_lists_failures(tmp_path, capsys, real_logs_dir):
    from logcheck.cli import main

    names_a = ["ac3x_pixhawk_quad_five_flights_2015-07-05.tlog", "ac301_apm2_tradheli_auto_brownout_truncated.log"]
    names_b = ["ac357_pixhawk_quad_auto_missions_2018-09-17.tlog", "ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin"]
    for n in names_a + names_b:
        if not (real_logs_dir / n).is_file():
            pytest.skip(f"real log {n} not available")
    # SOURCES.md is not a log: it must be listed as failed and skipped
    manifest = tmp_path / "m.csv"
    rows = ["path,cable,notes"] + [f"{real_logs_dir / n},groupA," for n in names_a] + \
           [f"{real_logs_dir / n},groupB," for n in names_b] + [f"{real_logs_dir / 'SOURCES.md'},groupB,not a log"]
    manifest.write_text("\n".join(rows) + "\n")
    groups, _ = read_manifest(manifest)
    assert [g.density_g_cm3 for g in groups] == [None, None]
    out = tmp_path / "rep"
    code = main(["compare", str(manifest), "-o", str(out), "--jobs", "2", "--no-model", "--format", "json",
                 "--n-boot", "200", "--n-perm", "200"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "SOURCES.md" in captured.err and "skipped" in captured.err
    d = json.loads((out / "comparison.json").read_text(encoding="utf-8"))
    assert [f["name"] for f in d["failed"]] == ["SOURCES.md"]
    by = {g["label"]: g for g in d["groups"]}
    assert by["groupA"]["n_logs_ok"] == 2 and by["groupB"]["n_logs"] == 3 and by["groupB"]["n_logs_ok"] == 2
    assert by["groupA"]["n_flights"] >= 5  # the five-flight tlog alone has five
    # the density the analysis used (its default) is recorded with its source
    assert by["groupA"]["density_source"].startswith("analysis")
    for lab in by:
        for ph in PHASES:
            assert set(d["stats"][lab][ph]["channels"]) == set(CHANNELS)
    # every flight's missing estimate carries the analysis' reason
    f0 = d["flights"][0]
    for ph in f0["phases_present"]:
        for c in CHANNELS:
            assert (f0["exponents"][ph][c] is None) == (c in f0["reasons"].get(ph, {}))


def test_model_convergence_per_cable_is_kept_and_drawn_like_figs_8_to_10(tmp_path):
    from logcheck.model import load_params, phase_spectrum
    from logcheck.report import FigureBlock
    from logcheck.report.compare_report import build_report

    groups = _synthetic_groups(tmp_path)
    m = model_predictions(groups, "PE", {}, phases=("hover",), cache=None, jobs=1)
    direct = phase_spectrum(load_params(), "hover", groups[1].density_g_cm3)
    rec = m["groups"]["PVC"]["hover"]
    assert len(rec["history_t"]) == len(rec["history"]) <= 300 and len(rec["history"][0]) == len(CHANNELS)
    assert rec["history_t"][-1] == pytest.approx(float(direct.history_t[-1]))
    assert rec["history"][-1] == pytest.approx([float(v) for v in direct.history[-1][:len(CHANNELS)]])
    data = compare_groups(groups, "PE", {"seed": 0}, analyzer=SYNTH, cache=None, jobs=1, n_boot=50, n_perm=50,
                          model=False).to_dict()
    data["model"] = m
    figs = [b for b in build_report(data).blocks if isinstance(b, FigureBlock) and "Figs. 8-10" in b.caption]
    assert len(figs) == 1 and "Hover" in figs[0].caption


@pytest.mark.slow
def test_cross_log_work_runs_on_the_dask_cluster_with_the_same_comparison(tmp_path, monkeypatch):
    # the groups' pooled cells and the model's predictions go to the cluster too, and the comparison is the one
    # of a run in this process
    distributed = pytest.importorskip("distributed")
    import logcheck.compare.runner as R
    from logcheck.analysis import AnalysisOptions

    groups = _sample_groups(per_group=1)
    opts = AnalysisOptions(model=False, n_surrogates=0, n_boot=20, local_surrogates=9)
    here = compare_groups(groups, groups[0].label, opts, jobs=1, cache=None, n_boot=100, n_perm=100).to_dict()
    sent = []
    real = R.DaskSubmitter.submit

    def spy(self, fn, *args):
        sent.append(fn.__name__)
        return real(self, fn, *args)

    monkeypatch.setattr(R.DaskSubmitter, "submit", spy)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        there = compare_groups(groups, groups[0].label, opts, scheduler=client, cache=None, n_boot=100,
                               n_perm=100).to_dict()
    assert sent and set(sent) == {"run_local_task"}  # every group cell went to the cluster
    assert len(sent) == sum(len(p) for g in there["group_pooled"].values() for p in g.values())
    for d in (here, there):
        d.pop("run")
    assert json.dumps(here, sort_keys=True) == json.dumps(there, sort_keys=True)
