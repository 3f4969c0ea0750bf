"""``logcheck model``: JSON layout, the Tables 2-4 text, plots, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from logcheck.cli import main


def test_json_layout(capsys):
    code = main(["model", "--preset", "f450-tethered", "--phase", "hover", "--density", "0.92", "--density", "1.84",
                 "--t-end", "20", "--json", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0
    d = json.loads(out)
    assert set(d) == {"schema", "preset", "parameters", "results"} and d["schema"] == "logcheck.model/1"
    assert d["preset"] == "f450-tethered"
    assert d["parameters"]["cable"]["cross_section_m2"] == pytest.approx(7.07e-6)
    assert d["parameters"]["spectrum_method"] == "spectrum" and d["parameters"]["model"]["variant"] == "consistent"
    assert [(r["phase"], r["density_g_cm3"]) for r in d["results"]] == [("hover", 0.92), ("hover", 1.84)]
    for r in d["results"]:
        s = np.array(r["spectrum"])
        assert s.shape == (12,) and np.all(np.diff(s) <= 0)
        assert s.sum() == pytest.approx(r["trace_mean"], abs=1e-6)
        assert set(r["per_channel"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
        # per_channel are the first six unsorted Gram-Schmidt columns
        np.testing.assert_allclose([r["per_channel"][k] for k in ("x", "y", "z", "roll", "pitch", "yaw")],
                                   r["exponents_unsorted"][:6])
    # a heavier cable changes the model's exponents
    assert d["results"][0]["per_channel"]["z"] != d["results"][1]["per_channel"]["z"]


def test_text_table_and_plot(capsys, tmp_path):
    png = tmp_path / "fig.png"
    code = main(["model", "--phase", "landing", "--density", "0.92", "--density", "1.38", "--method", "paper",
                 "--t-end", "10", "--plot", str(png), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0
    assert "landing" in out and "λ(x)" in out and "λ(ψ)" in out and "ρ = 1.38" in out and "overall" in out
    assert any(a in out for a in ("↑", "↓", "─"))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paper_variant_and_params_file(capsys, tmp_path):
    toml = tmp_path / "mine.toml"
    toml.write_text('base = "tang2024-as-computed"\n[cable]\nlength_m = 80.0\n')
    code = main(["model", "--params", str(toml), "--variant", "paper", "--phase", "takeoff", "--density", "0.92",
                 "--t-end", "5", "--json", "--quiet"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["preset"] is None
    assert d["parameters"]["model"]["vertical_cable_sign"] == "printed"
    assert d["parameters"]["cable"]["length_m"] == 80.0


@pytest.mark.parametrize("args,needle", [
    (["--preset", "nope"], "unknown preset"),
    (["--phase", "cruise"], "--phase"),
    (["--method", "wolf"], "--method"),
    (["--density", "-1"], "cable.density"),
    (["--preset", "tang2024-table1", "--phase", "hover"], "cannot lift"),
])
def test_bad_input_exits_2_with_one_line(capsys, args, needle):
    code = main(["model", *args, "--t-end", "1"])
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.startswith("logcheck: error:")]
    assert len(lines) == 1 and needle in lines[0]


def test_closed_loop_json_and_text(capsys):
    """``--closed-loop`` adds the closed loop's 23-state spectrum to each result; the text shows both sorted spectra."""
    code = main(["model", "--closed-loop", "--phase", "hover", "--density", "0.92", "--t-end", "3", "--json", "--quiet"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    r = d["results"][0]
    cl = r["closed_loop"]
    s = np.array(cl["spectrum"])
    assert len(cl["states"]) == 23 and s.shape == (23,) and np.all(np.diff(s) <= 0)
    assert cl["states"][:12] == ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
    # the autopilot makes the hover asymptotically stable: every exponent negative, unlike the open loop
    assert s[0] < -0.05 and max(r["spectrum"]) > s[0]
    # the paper's per-channel quantity is still there, labelled as the paper's
    assert set(r["per_channel"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert "paper" in d["parameters"]["per_channel_definition"]
    code = main(["model", "--closed-loop", "--phase", "hover", "--density", "0.92", "--t-end", "2", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0 and "closed loop" in out and "open loop" in out and "i_vx" in out
