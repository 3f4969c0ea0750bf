"""``logcheck lyapunov SERIES.csv``: JSON keys, units, plot, and one-line errors (exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from logcheck.cli import main
from logcheck.lyapunov.systems import REFERENCE, henon

KEYS = ("lambda_max", "ci_low", "ci_high", "stderr", "lag", "embedding_dimension", "theiler_window",
        "fit_range", "r_squared", "surrogate_p", "n", "dt", "parameters", "versions")


@pytest.fixture
def henon_csv(tmp_path):
    x = henon(3000)
    rng = np.random.default_rng(0)
    t = 0.1 * np.arange(x.size)
    p = tmp_path / "series.csv"
    with open(p, "w") as fh:
        fh.write("time_s,x,label\n")
        for ti, xi in zip(t, x):
            fh.write(f"{ti:.6f},{xi:.12g},{'ab'[rng.integers(2)]}\n")
    return p


def _run(capsys, *args):
    code = main(["lyapunov", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_per_sample_with_dt(henon_csv, capsys):
    code, out, err = _run(capsys, henon_csv, "--column", "x", "--dt", "1", "--json", "--surrogates", "19", "--boot", "50")
    assert code == 0, err
    d = json.loads(out)
    for k in KEYS:
        assert k in d, k
    assert d["lambda_max"] == pytest.approx(REFERENCE["henon"], rel=0.05)
    assert d["ci_low"] < d["lambda_max"] < d["ci_high"]
    assert d["lag"] == 1 and d["embedding_dimension"] == 2
    assert d["n"] == 3000 and d["dt"] == 1.0
    assert d["surrogate_p"] <= 0.05 + 1e-12 and d["surrogate_significant"] is True
    assert d["input"]["column"] == "x"
    assert d["parameters"]["seed"] == 0


def test_time_column_gives_per_second_and_plot(henon_csv, tmp_path, capsys):
    png = tmp_path / "out" / "curve.png"
    code, out, err = _run(capsys, henon_csv, "--column", "x", "--time-column", "time_s", "--json",
                          "--surrogates", "0", "--boot", "0", "--plot", png)
    assert code == 0, err
    d = json.loads(out)
    assert d["dt"] == pytest.approx(0.1)
    # per second: the per-iterate exponent divided by the 0.1 s step
    assert d["lambda_max"] == pytest.approx(REFERENCE["henon"] / 0.1, rel=0.05)
    assert d["fit_range"][1] == pytest.approx(d["fit_end"] * 0.1)
    assert d["input"]["resampling"]["method"] == "uniform (no interpolation)"  # already on a grid: samples kept
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(png.parent.glob(".tmp-*"))  # atomic write left nothing behind


def test_human_output(henon_csv, capsys):
    code, out, err = _run(capsys, henon_csv, "--column", "x", "--dt", "1", "--surrogates", "0", "--boot", "20")
    assert code == 0, err
    assert "lambda_max" in out and "embedding" in out


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--column", "nope", "--dt", "1"], "no column 'nope'"),
        (["--column", "label", "--dt", "1"], "no numeric values"),
        (["--column", "x"], "exactly one of"),
        (["--column", "x", "--dt", "1", "--time-column", "time_s"], "exactly one of"),
        (["--column", "x", "--dt", "-2"], "--dt"),
        (["--column", "x", "--dt", "1", "--fit-start", "1"], "both --fit-start"),
    ],
)
def test_usage_errors_exit_2_with_one_line(henon_csv, capsys, args, needle):
    code, out, err = _run(capsys, henon_csv, *args)
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("logcheck: error:") and needle in lines[0], err
    assert out == ""


def test_bad_files_exit_2(tmp_path, capsys):
    missing = tmp_path / "missing.csv"
    code, _, err = _run(capsys, missing, "--column", "x", "--dt", "1")
    assert code == 2 and "no such file" in err
    binary = tmp_path / "garbage.csv"
    binary.write_bytes(bytes(range(256)) * 20)
    code, _, err = _run(capsys, binary, "--column", "x", "--dt", "1")
    assert code == 2 and err.count("\n") == 1
    holes = tmp_path / "holes.csv"
    holes.write_text("x\n" + "\n".join(str(v) for v in henon(1000)) + "\n\nnan\n")
    code, _, err = _run(capsys, holes, "--column", "x", "--dt", "1")
    assert code == 2 and "missing" in err


@pytest.mark.parametrize("values,needle", [(henon(100), "too short"), (np.ones(2000), "constant"),
                                           (np.sin(2 * np.pi * np.arange(3000) / 1500.0), "Theiler window")])
def test_refusal_is_a_result_exit_0(tmp_path, capsys, values, needle):
    p = tmp_path / "refused.csv"
    p.write_text("x\n" + "\n".join(repr(float(v)) for v in values) + "\n")
    code, out, err = _run(capsys, p, "--column", "x", "--dt", "1", "--json", "--surrogates", "0", "--boot", "0")
    assert code == 0, err
    d = json.loads(out)
    assert d["lambda_max"] is None and needle in d["reason"]
    assert d["input"]["column"] == "x"
    code, out, err = _run(capsys, p, "--column", "x", "--dt", "1", "--surrogates", "0", "--boot", "0")
    assert code == 0 and out.startswith("no estimate:") and needle in out


def test_time_column_of_step_1_equals_dt_1_for_a_map(tmp_path, capsys):
    from logcheck.lyapunov.catalogue import lozi

    x = lozi(4000)
    p = tmp_path / "lozi.csv"
    with open(p, "w") as fh:
        fh.write("t,x\n")
        for i, v in enumerate(x):
            fh.write(f"{i + 100},{float(v)!r}\n")
    args = ("--column", "x", "--json", "--surrogates", "0", "--boot", "50")
    code, out, err = _run(capsys, p, *args, "--dt", "1")
    assert code == 0, err
    a = json.loads(out)
    code, out, err = _run(capsys, p, *args, "--time-column", "t")
    assert code == 0, err
    b = json.loads(out)
    assert b["input"]["resampling"]["method"].startswith("uniform")
    for key in ("lag", "embedding_dimension", "theiler_window", "lambda_max", "ci_low", "ci_high", "fit_range"):
        assert a[key] == b[key], key
    assert a["lag"] == 1 and a["embedding_dimension"] == 2
    assert a["lambda_max"] == pytest.approx(0.4703, rel=0.05)  # Lozi 1.7/0.5, Sprott (2003)
