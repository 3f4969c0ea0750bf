"""The persistent per-log result cache."""

from __future__ import annotations

import hashlib
import json

import pytest

from logcheck.cache import CACHE_SCHEMA, ResultCache, cache_key, code_fingerprint, default_cache_dir, file_sha256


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
    assert c.get(key) == result and c.hits == 1
    # no temporary files left behind
    assert [p.name for p in path.parent.iterdir()] == [path.name]


@pytest.mark.parametrize("garbage", [b"{not json", b"\xff\xfe\x00", b"[1, 2]",
                                     b'{"cache_schema": "logcheck.cache/1", "key": "wrong", "result": {}}',
                                     b'{"cache_schema": "logcheck.cache/1", "result": 3}'])
def test_corrupt_entries_are_misses_and_removed(garbage):
    c = ResultCache()
    key = cache_key("d" * 64, {}, "0.1.0")
    path = c.put(key, {"ok": True})
    path.write_bytes(garbage)
    assert c.get(key) is None
    assert c.corrupt == 1 and not path.exists()
    c.put(key, {"ok": True})
    assert c.get(key) == {"ok": True}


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
