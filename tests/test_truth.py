"""One truth-sidecar rule: analyze, compare and spectrum find the same sidecar and read the same density."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from logcheck.analysis import AnalysisOptions, resolve_cable_density
from logcheck.compare import truth_density as compare_density
from logcheck.spectrum_log import read_truth
from logcheck.truth import MAX_SIDECAR_BYTES, find_density, read_sidecar, sidecar_path, truth_density

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "sim_d138_s1.bin"


def _density_everywhere(log: Path):
    a = resolve_cable_density(AnalysisOptions(), log, None)
    return (a["density_g_cm3"] if a["source"] == "truth" else None), compare_density(log), truth_density(log)


def test_the_shipped_samples_agree_everywhere():
    assert _density_everywhere(SAMPLE) == (1.38, 1.38, 1.38)
    assert read_truth(SAMPLE)["density_g_cm3"] == 1.38


def test_both_names_are_found_and_the_stem_wins(tmp_path):
    log = tmp_path / "f.bin"
    log.write_bytes(b"")
    (tmp_path / "f.bin.truth.json").write_text(json.dumps({"cable": {"density_kg_m3": 1500.0}}))
    assert sidecar_path(log).name == "f.bin.truth.json"
    assert _density_everywhere(log) == (1.5, 1.5, 1.5)
    (tmp_path / "f.truth.json").write_text(json.dumps({"mission": {"density_g_cm3": 0.5}}))
    assert sidecar_path(log).name == "f.truth.json"
    assert _density_everywhere(log) == (0.5, 0.5, 0.5)


@pytest.mark.parametrize("doc, want", [
    ({"density_g_cm3": 0.92}, 0.92),
    ({"cable": {"density_kg_m3": 920.0}}, 0.92),
    ({"x": [{"y": {"cable_density_g_cm3": 2.0}}]}, 2.0),
    ({"density_g_cm3": -1, "cable": {"density_g_cm3": True}}, None),
    ({"density_g_cm3": float("nan")}, None),
    ([[[[[[[[{"density_g_cm3": 1.0}]]]]]]]], None),  # deeper than the bound
])
def test_where_a_density_sits(doc, want):
    assert find_density(doc) == (pytest.approx(want) if want is not None else None)


def test_a_broken_or_oversized_sidecar_is_reported_not_fatal(tmp_path):
    log = tmp_path / "g.tlog"
    log.write_bytes(b"")
    side = tmp_path / "g.truth.json"
    side.write_text("{not json")
    path, doc, problem = read_sidecar(log)
    assert path == side and doc is None and problem.startswith("g.truth.json: ignored")
    with pytest.warns(UserWarning, match="g.truth.json: ignored"):
        got = resolve_cable_density(AnalysisOptions(), log, None)
    assert got["source"] == "default"
    side.write_bytes(b" " * (MAX_SIDECAR_BYTES + 1))
    assert read_sidecar(log)[2].startswith("g.truth.json: ignored (") and truth_density(log) is None
