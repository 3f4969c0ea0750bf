"""The persistent per-log result cache."""

from __future__ import annotations

import hashlib
import json

import pytest

from logcheck.cache import (CACHE_SCHEMA, ResultCache, cache_key, check_entry, code_fingerprint, content_sha256,
                            default_cache_dir, file_sha256)


@pytest.fixture(autouse=True)
def _tmp_cache_env(tmp_path, monkeypatch):
    monkeypatch.setenv("LOGCHECK_CACHE_DIR", str(tmp_path / "cache-root"))


def test_default_dir_honours_env(tmp_path, monkeypatch):
    assert default_cache_dir() == tmp_path / "cache-root"
    monkeypatch.delenv("LOGCHECK_CACHE_DIR")
    assert default_cache_dir().name == "logcheck"


def test_file_sha256_matches_hashlib(tmp_path):
    p = tmp_path / "f.bin"
    data = bytes(range(256)) * 9000  # > 1 MiB chunk
    p.write_bytes(data)
    assert file_sha256(p) == hashlib.sha256(data).hexdigest()


def test_key_depends_on_hash_options_version_analyzer_not_dict_order():
    k = cache_key("a" * 64, {"seed": 0, "n_boot": 200}, "0.1.0")
    assert k == cache_key("a" * 64, {"n_boot": 200, "seed": 0}, "0.1.0")
    others = {
        cache_key("b" * 64, {"seed": 0, "n_boot": 200}, "0.1.0"),
        cache_key("a" * 64, {"seed": 1, "n_boot": 200}, "0.1.0"),
        cache_key("a" * 64, {"seed": 0, "n_boot": 200}, "0.1.1"),
        cache_key("a" * 64, {"seed": 0, "n_boot": 200}, "0.1.0", analyzer="other:fn"),
    }
    assert k not in others and len(others) == 4


def test_roundtrip_and_layout(tmp_path):
    c = ResultCache()
    key = cache_key("c" * 64, {}, "0.1.0")
    assert c.get(key) is None and c.misses == 1
    result = {"schema": "logcheck.analysis/1", "flights": [{"x": 0.25, "s": "é"}]}
    path = c.put(key, result)
    assert path == tmp_path / "cache-root" / "results" / key[:2] / f"{key}.json"
    entry = json.loads(path.read_text(encoding="utf-8"))
    assert entry["cache_schema"] == CACHE_SCHEMA and entry["key"] == key
    assert entry["content_sha256"] == content_sha256(None, result)
    assert c.get(key) == result and c.hits == 1
    # no temporary files left behind
    assert [p.name for p in path.parent.iterdir()] == [path.name]


@pytest.mark.parametrize("garbage", [b"{not json", b"\xff\xfe\x00", b"[1, 2]",
                                     b'{"cache_schema": "logcheck.cache/2", "key": "wrong", "result": {}}',
                                     b'{"cache_schema": "logcheck.cache/2", "result": 3}', b"[" * 100000])
def test_corrupt_entries_are_misses_and_removed(garbage):
    c = ResultCache()
    key = cache_key("d" * 64, {}, "0.1.0")
    path = c.put(key, {"ok": True})
    path.write_bytes(garbage)
    assert c.get(key) is None
    assert c.corrupt == 1 and not path.exists()
    c.put(key, {"ok": True})
    assert c.get(key) == {"ok": True}


def _analysis_result() -> dict:
    """A results dict in the layout of logcheck.analysis (the committed sample report's, when present)."""
    from pathlib import Path

    p = Path(__file__).resolve().parents[1] / "reports" / "sim_d092_s1" / "results.json"
    return json.loads(p.read_text(encoding="utf-8"))


def _rewrite(path, change):
    """Edit an entry's result in place, keeping it well-formed JSON (and, optionally, a matching checksum)."""
    entry = json.loads(path.read_text(encoding="utf-8"))
    change(entry)
    path.write_text(json.dumps(entry), encoding="utf-8")
    return entry


def _first_channel(r):
    for fl in r["flights"]:
        for ph in fl["phases"]:
            for c in (ph.get("channels") or {}).values():
                if c.get("lambda_max") is not None:
                    return c
    raise AssertionError("no estimate in the sample result")


# Well-formed JSON, wrong content: each is caught by the checksum (edited by hand) and, when the
# checksum is recomputed too (a buggy writer), by the layout check of the expected kind.
_WRONG = {
    "empty result": lambda r: r.clear(),
    "flights not a list": lambda r: r.__setitem__("flights", {"0": r["flights"][0]}),
    "flight without phases": lambda r: r["flights"][0].pop("phases"),
    "phase not an object": lambda r: r["flights"][0]["phases"].__setitem__(0, "hover"),
    "lambda as text": lambda r: _first_channel(r).__setitem__("lambda_max", "0.5"),
    "summary dropped": lambda r: r.pop("summary"),
    "other schema": lambda r: r.__setitem__("schema", "something/1"),
}


@pytest.mark.parametrize("case", sorted(_WRONG))
@pytest.mark.parametrize("recompute_checksum", [False, True])
def test_wrong_analysis_entries_are_never_served(case, recompute_checksum):
    result = _analysis_result()
    assert check_entry("analysis", result) is None
    c = ResultCache()
    key = cache_key("a" * 64, {"seed": 0}, "0.1.0")
    path = c.put(key, result, kind="analysis")
    assert c.get(key, kind="analysis") == json.loads(json.dumps(result))

    def change(entry):
        _WRONG[case](entry["result"])
        if recompute_checksum:
            entry["content_sha256"] = content_sha256(entry["kind"], entry["result"])

    _rewrite(path, change)
    assert c.get(key, kind="analysis") is None
    assert c.corrupt == 1 and not path.exists()
    assert c.stats()["corrupt_reasons"] and c.stats()["corrupt"] == 1


def test_changed_number_fails_the_checksum():
    result = _analysis_result()
    c = ResultCache()
    key = cache_key("b" * 64, {}, "0.1.0")
    path = c.put(key, result, kind="analysis")

    def change(entry):
        ch = _first_channel(entry["result"])
        ch["lambda_max"] = ch["lambda_max"] + 1.0  # still a perfectly valid layout

    _rewrite(path, change)
    assert c.get(key, kind="analysis") is None and c.corrupt == 1
    assert "checksum" in c.corrupt_reasons[0]


@pytest.mark.parametrize("entry_result", [{}, {"per_channel": {}}, {"per_channel": {"x": "big"}},
                                          {"per_channel": [1, 2]}, {"per_channel": {"x": 0.1}, "warnings": 3}])
def test_wrong_model_entries_are_misses(entry_result):
    c = ResultCache()
    key = cache_key("0" * 64, {"phase": "hover"}, "0.1.0", "logcheck.model:phase_spectrum")
    good = {"per_channel": {"x": -0.5, "roll": None}, "status": "ok", "warnings": []}
    path = c.put(key, good, kind="model")
    assert c.get(key, kind="model") == good

    def change(entry):
        entry["result"] = entry_result
        entry["content_sha256"] = content_sha256("model", entry_result)

    _rewrite(path, change)
    assert c.get(key, kind="model") is None and c.corrupt == 1 and not path.exists()


def test_kind_mismatch_and_refused_puts():
    c = ResultCache()
    key = cache_key("9" * 64, {}, "0.1.0")
    c.put(key, {"per_channel": {"x": 1.0}}, kind="model")
    assert c.get(key, kind="analysis") is None and c.corrupt == 1
    # a result that would be rejected on load is not written at all
    assert c.put(key, {"flights": "none"}, kind="analysis") is None
    assert c.write_errors and "not a valid analysis entry" in c.write_errors[0]
    assert c.get(key, kind="analysis") is None and c.corrupt == 1  # a plain miss now


def test_entries_of_the_previous_layout_are_plain_misses():
    c = ResultCache()
    key = cache_key("8" * 64, {}, "0.1.0")
    path = c.put(key, {"v": 1})
    path.write_text(json.dumps({"cache_schema": "logcheck.cache/1", "key": key, "result": {"v": 1}}))
    assert c.get(key) is None and c.corrupt == 0 and c.misses == 1 and not path.exists()


def test_disabled_cache_never_reads_or_writes(tmp_path):
    on = ResultCache()
    key = cache_key("e" * 64, {}, "0.1.0")
    on.put(key, {"v": 1})
    off = ResultCache(enabled=False)
    assert off.get(key) is None
    assert off.put(key, {"v": 2}) is None
    assert on.get(key) == {"v": 1}


def test_unwritable_cache_is_not_fatal(tmp_path):
    blocker = tmp_path / "file-not-dir"
    blocker.write_text("x")
    c = ResultCache(blocker)
    key = cache_key("f" * 64, {}, "0.1.0")
    assert c.put(key, {"v": 1}) is None
    assert c.write_errors and c.get(key) is None


def test_clear_and_bad_key():
    c = ResultCache()
    for ch in "abc":
        c.put(cache_key(ch * 64, {}, "0.1.0"), {"v": ch})
    assert c.clear() == 3
    with pytest.raises(ValueError):
        c.get("../../etc/passwd")


def test_code_fingerprint_tracks_analysis_code_only(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "compare").mkdir(parents=True)
    (pkg / "model" / "presets").mkdir(parents=True)
    (pkg / "analysis.py").write_text("A = 1\n")
    (pkg / "model" / "presets" / "p.toml").write_text("m = 1\n")
    (pkg / "compare" / "core.py").write_text("C = 1\n")
    f0 = code_fingerprint(pkg)
    assert f0 == code_fingerprint(pkg) and len(f0) == 64
    (pkg / "compare" / "core.py").write_text("C = 2\n")
    assert code_fingerprint(pkg) == f0  # comparison code does not change analysis results
    (pkg / "model" / "presets" / "p.toml").write_text("m = 2\n")
    f1 = code_fingerprint(pkg)
    assert f1 != f0
    (pkg / "analysis.py").write_text("A = 2\n")
    assert code_fingerprint(pkg) not in (f0, f1)
    assert code_fingerprint() == code_fingerprint()  # the installed package


# --------------------------------------------------------------------------- through compare


def _synthetic_groups(folder):
    import numpy as np

    from logcheck.compare import groups_from_specs
    from logcheck.compare.synthetic import write_synthetic_log

    rng = np.random.default_rng(5)
    base = {"x": 0.42, "y": 0.45, "z": 0.37, "roll": 0.025, "pitch": 0.03, "yaw": 0.02}
    for label, scale in (("light", 1.0), ("heavy", 1.25)):
        for i in range(3):
            flights = [{p: {c: float(v * scale * (1 + 0.03 * rng.standard_normal())) for c, v in base.items()}
                        for p in ("takeoff", "hover", "landing")} for _ in range(2)]
            write_synthetic_log(folder / f"{label}_{i}.json", flights)
    return groups_from_specs([f"0.92={folder}/light_*.json", f"1.84={folder}/heavy_*.json"])


def _numbers(d):
    d = json.loads(json.dumps(d))
    d.pop("run")
    return d


# Well-formed JSON that is wrong; "+sum" also rewrites the checksum (what a buggy writer would do).
_ENTRY_DAMAGE = {
    "empty result": lambda e: e.__setitem__("result", {}),
    "flights a dict": lambda e: e["result"].__setitem__("flights", {}),
    "flights a string": lambda e: e["result"].__setitem__("flights", "none"),
    "no flights": lambda e: e["result"].__setitem__("flights", []),
    "exponent changed": lambda e: e["result"]["flights"][0]["phases"][1]["channels"]["x"].__setitem__(
        "lambda_max", 9.0),
    "exponent as text": lambda e: e["result"]["flights"][0]["phases"][1]["channels"]["x"].__setitem__(
        "lambda_max", "9"),
    "phases dropped": lambda e: e["result"]["flights"][0].pop("phases"),
    "result a list": lambda e: e.__setitem__("result", []),
    "schema renamed": lambda e: e["result"].__setitem__("schema", "x"),
    "kind changed": lambda e: e.__setitem__("kind", "model"),
}


# A changed number or an empty flight list under a recomputed checksum is a valid entry (of another
# result): only the checksum, not re-summed, can tell, so those combinations are not cases.
_VALID_LAYOUT = ("exponent changed", "no flights")
_DAMAGE_CASES = [pytest.param(d, r, id=d + ("+sum" if r else "")) for d in sorted(_ENTRY_DAMAGE)
                 for r in (False, True) if not (r and d in _VALID_LAYOUT)]


@pytest.mark.parametrize("damage, resum", _DAMAGE_CASES)
def test_compare_with_damaged_entries_equals_a_cold_run(tmp_path, damage, resum):
    from logcheck.compare import compare_groups

    groups = _synthetic_groups(tmp_path / "logs")
    kw = dict(analyzer="logcheck.compare.synthetic:synthetic_analyzer", jobs=1, model=False, n_boot=200, n_perm=200)
    cold = compare_groups(groups, "0.92", {"seed": 0}, cache=ResultCache(enabled=False), **kw).to_dict()
    warm = compare_groups(groups, "0.92", {"seed": 0}, cache=ResultCache(), **kw).to_dict()
    assert warm["run"]["analysed"] == 6
    entries = sorted((tmp_path / "cache-root" / "results").glob("*/*.json"))
    assert len(entries) == 6
    for p in entries[::2]:  # damage every other entry
        e = json.loads(p.read_text(encoding="utf-8"))
        _ENTRY_DAMAGE[damage](e)
        if resum and isinstance(e.get("result"), dict):
            e["content_sha256"] = content_sha256(e.get("kind"), e["result"])
        p.write_text(json.dumps(e), encoding="utf-8")
    again = compare_groups(groups, "0.92", {"seed": 0}, cache=ResultCache(), **kw).to_dict()
    assert again["run"]["cache"]["corrupt"] == 3 and again["run"]["analysed"] == 3 and again["run"]["cached"] == 3
    assert _numbers(again) == _numbers(cold)
    # the damaged entries were replaced by good ones
    last = compare_groups(groups, "0.92", {"seed": 0}, cache=ResultCache(), **kw).to_dict()
    assert last["run"]["cached"] == 6 and last["run"]["cache"]["corrupt"] == 0
    assert _numbers(last) == _numbers(cold)


@pytest.mark.parametrize("payload", [{}, {"per_channel": {}}, {"per_channel": None}, {"status": "ok"}])
def test_emptied_model_prediction_entry_is_recomputed(tmp_path, monkeypatch, payload):
    """The model's cached predictions: a damaged entry is a miss (recomputed), not a crash or a wrong number."""
    import logcheck.compare.model as core

    calls = []

    def fake_model_task(preset, path, overrides, phase, density, method):
        calls.append((phase, density))
        return "ok", {"per_channel": {c: -0.1 * density - 0.01 * len(phase) for c in
                                      ("x", "y", "z", "roll", "pitch", "yaw")}, "status": "ok", "warnings": []}

    monkeypatch.setattr(core, "model_task", fake_model_task)
    groups = _synthetic_groups(tmp_path / "logs")
    first = core.model_predictions(groups, "0.92", {}, cache=ResultCache(), jobs=1)
    n = len(calls)
    assert n == 6 and first["groups"]
    cached = core.model_predictions(groups, "0.92", {}, cache=ResultCache(), jobs=1)
    assert len(calls) == n and cached == first
    entries = [p for p in (tmp_path / "cache-root" / "results").glob("*/*.json")
               if json.loads(p.read_text())["kind"] == "model"]
    assert len(entries) == 6
    e = json.loads(entries[0].read_text())
    e["result"] = payload
    e["content_sha256"] = content_sha256("model", payload)
    entries[0].write_text(json.dumps(e))
    c = ResultCache()
    again = core.model_predictions(groups, "0.92", {}, cache=c, jobs=1)
    assert len(calls) == n + 1 and c.corrupt == 1
    assert again == first
