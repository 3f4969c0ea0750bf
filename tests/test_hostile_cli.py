"""Hostile options and paths, over every command: one line, exit 2, nothing left behind, nothing lost.

Each case runs ``logcheck`` in a fresh working folder that holds a real
(simulated) log, a CSV series, a regular file, a directory, a FIFO, a folder
of the user's own files and an earlier logcheck output.  After the run the
folder must be byte-for-byte what it was (no ``.tmp-...`` left, no user file
removed or changed), stderr must be one ``logcheck: error:`` line naming the
option or file, with no traceback, and stdout empty.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal

import pytest

from conftest import SAMPLE_LOGS
from logcheck.cli import main

LOG = "s.bin"

# (id, argv, text the one error line must contain)
CASES = [
    # info
    ("info-dev-zero", ["info", "/dev/zero"], "/dev/zero"),
    ("info-fifo", ["info", "fifo"], "fifo"),
    ("info-directory", ["info", "adir"], "adir"),
    ("info-missing", ["info", "missing.bin"], "missing.bin"),
    ("info-no-argument", ["info"], "'log'"),
    ("info-unknown-option", ["info", LOG, "--colour"], "--colour"),
    # export
    ("export-below-a-file", ["export", LOG, "-o", "afile/out"], "afile"),
    ("export-onto-a-file", ["export", LOG, "-o", "afile"], "afile"),
    ("export-dot-force", ["export", LOG, "-o", ".", "--force"], "current directory"),
    ("export-parent-force", ["export", LOG, "-o", "..", "--force"], "current directory"),
    ("export-user-folder-force", ["export", LOG, "-o", "userdir", "--force"], "userdir"),
    ("export-nonempty-no-force", ["export", LOG, "-o", "prev"], "--force"),
    ("export-fifo", ["export", "fifo", "-o", "new"], "fifo"),
    ("export-bad-format", ["export", LOG, "-o", "new", "--format", "xls"], "--format"),
    ("export-unknown-type", ["export", LOG, "-o", "new", "--types", "NOPE"], "NOPE"),
    # segment
    ("segment-plot-below-a-file", ["segment", LOG, "--plot", "afile/x.png"], "afile"),
    ("segment-plot-directory", ["segment", LOG, "--plot", "adir.png"], "adir.png"),
    ("segment-fifo", ["segment", "fifo"], "fifo"),
    ("segment-missing-config", ["segment", LOG, "--config", "missing.toml"], "missing.toml"),
    ("segment-config-is-fifo", ["segment", LOG, "--config", "fifo"], "fifo"),
    # lyapunov
    ("lyapunov-huge-boot", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--boot", "100000000"], "--boot"),
    ("lyapunov-huge-surrogates", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--surrogates", "1000000000"],
     "--surrogates"),
    ("lyapunov-fit-nan", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--fit-start", "nan", "--fit-end", "1"],
     "--fit-start"),
    ("lyapunov-fit-reversed", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--fit-start", "5", "--fit-end", "1"],
     "--fit-start"),
    ("lyapunov-fit-inf", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--fit-start", "0", "--fit-end", "inf"],
     "--fit-end"),
    ("lyapunov-dt-zero", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0"], "--dt"),
    ("lyapunov-dt-inf", ["lyapunov", "ser.csv", "-c", "v", "--dt", "inf"], "--dt"),
    ("lyapunov-dt-denormal", ["lyapunov", "ser.csv", "-c", "v", "--dt", "1e-320"], "--dt"),
    ("lyapunov-huge-lag", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--lag", "1000000000000"], "--lag"),
    ("lyapunov-huge-m", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--m", "100000"], "--m"),
    ("lyapunov-negative-seed", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--seed", "-1"], "--seed"),
    ("lyapunov-plot-below-a-file", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--plot", "afile/x.png"],
     "afile"),
    ("lyapunov-plot-directory", ["lyapunov", "ser.csv", "-c", "v", "--dt", "0.01", "--plot", "adir.png"], "adir.png"),
    ("lyapunov-dev-zero", ["lyapunov", "/dev/zero", "-c", "v", "--dt", "1"], "/dev/zero"),
    ("lyapunov-no-column", ["lyapunov", "ser.csv", "--dt", "1", "--column"], "--column"),
    # model
    ("model-density-huge", ["model", "--density", "1e308"], "--density"),
    ("model-density-nan", ["model", "--density", "nan"], "--density"),
    ("model-density-negative", ["model", "--density", "-1"], "density"),
    ("model-too-many-densities", ["model", *[a for i in range(21) for a in ("--density", f"{0.5 + 0.05 * i:g}")]],
     "--density"),
    ("model-plot-below-a-file", ["model", "--plot", "afile/x.png"], "afile"),
    ("model-plot-directory", ["model", "--plot", "adir.png"], "adir.png"),
    ("model-unknown-base", ["model", "--params", "badbase.toml"], "badbase.toml: base"),
    ("model-params-fifo", ["model", "--params", "fifo"], "fifo"),
    ("model-huge-jobs", ["model", "--jobs", "100000"], "--jobs"),
    ("model-huge-t-end", ["model", "--t-end", "1e308"], "--t-end"),
    ("model-bad-phase", ["model", "--phase", "cruise"], "--phase"),
    # simulate
    ("simulate-existing-log", ["simulate", "--density", "0.92", "-o", LOG], "--force"),
    ("simulate-onto-a-directory", ["simulate", "--density", "0.92", "-o", "adir.bin"], "adir.bin"),
    ("simulate-below-a-file", ["simulate", "--density", "0.92", "-o", "afile/x.bin"], "afile"),
    ("simulate-density-nan", ["simulate", "--density", "nan", "-o", "new.bin"], "density"),
    ("simulate-density-text", ["simulate", "--density", "abc", "-o", "new.bin"], "--density"),
    ("simulate-negative-seed", ["simulate", "--density", "0.92", "-o", "new.bin", "--seed", "-1"], "seed"),
    ("simulate-missing-mission", ["simulate", "--density", "0.92", "-o", "new.bin", "--mission", "missing.toml"],
     "missing.toml"),
    ("simulate-no-density", ["simulate", "-o", "new.bin"], "--density"),
    # analyze
    ("analyze-below-a-file", ["analyze", LOG, "-o", "afile/out"], "afile"),
    ("analyze-onto-a-file", ["analyze", LOG, "-o", "afile"], "afile"),
    ("analyze-dot-force", ["analyze", LOG, "-o", ".", "--force"], "current directory"),
    ("analyze-user-folder-force", ["analyze", LOG, "-o", "userdir", "--force"], "userdir"),
    ("analyze-nonempty-no-force", ["analyze", LOG, "-o", "prev"], "--force"),
    ("analyze-density-text", ["analyze", LOG, "--cable-density", "abc"], "--cable-density"),
    ("analyze-density-negative", ["analyze", LOG, "--cable-density", "-1"], "--cable-density"),
    ("analyze-density-inf", ["analyze", LOG, "--cable-density", "inf"], "--cable-density"),
    ("analyze-huge-boot", ["analyze", LOG, "--boot", "100000000"], "--boot"),
    ("analyze-huge-surrogates", ["analyze", LOG, "--surrogates", "100000"], "--surrogates"),
    ("analyze-huge-jobs", ["analyze", LOG, "--jobs", "100000"], "--jobs"),
    ("analyze-negative-seed", ["analyze", LOG, "--seed", "-5"], "--seed"),
    ("analyze-fifo", ["analyze", "fifo"], "fifo"),
    ("analyze-dev-zero", ["analyze", "/dev/zero"], "/dev/zero"),
    ("analyze-missing-params", ["analyze", LOG, "--params", "missing.toml"], "missing.toml"),
    ("analyze-no-argument", ["analyze"], "'log'"),
    # compare
    ("compare-below-a-file", ["compare", "-g", f"0.92={LOG}", "-g", "1.38=t.bin", "-o", "afile/out"], "afile"),
    ("compare-dot-force", ["compare", "-g", f"0.92={LOG}", "-g", "1.38=t.bin", "-o", ".", "--force"],
     "current directory"),
    ("compare-user-folder-force", ["compare", "-g", f"0.92={LOG}", "-g", "1.38=t.bin", "-o", "userdir", "--force"],
     "userdir"),
    ("compare-nonempty-no-force", ["compare", "-g", f"0.92={LOG}", "-g", "1.38=t.bin", "-o", "prev"], "--force"),
    ("compare-path-a-number", ["compare", "pathnum.toml", "-o", "new"], "path must be a string"),
    ("compare-label-a-boolean", ["compare", "labelbool.toml", "-o", "new"], "cable must be a string or a number"),
    ("compare-manifest-fifo", ["compare", "fifo", "-o", "new"], "fifo"),
    ("compare-negative-jobs", ["compare", "-g", f"0.92={LOG}", "-g", "1.38=t.bin", "--jobs", "-1"], "--jobs"),
    ("compare-huge-jobs", ["compare", "-g", f"0.92={LOG}", "-g", "1.38=t.bin", "--jobs", "100000"], "--jobs"),
    ("compare-huge-n-boot", ["compare", "-g", f"0.92={LOG}", "-g", "1.38=t.bin", "--n-boot", "1000000000"],
     "--n-boot"),
    ("compare-alpha-above-one", ["compare", "-g", f"0.92={LOG}", "-g", "1.38=t.bin", "--alpha", "2"], "--alpha"),
    ("compare-nothing-to-compare", ["compare", "-o", "new"], "compare"),
    # spectrum
    ("spectrum-fifo", ["spectrum", "fifo"], "fifo"),
    ("spectrum-dev-zero", ["spectrum", "/dev/zero"], "/dev/zero"),
    ("spectrum-directory", ["spectrum", "adir"], "adir"),
    ("spectrum-huge-boot", ["spectrum", LOG, "--boot", "100000000"], "--boot"),
    ("spectrum-density-nan", ["spectrum", LOG, "--cable-density", "nan"], "--cable-density"),
    ("spectrum-negative-seed", ["spectrum", LOG, "--seed", "-1"], "--seed"),
    ("spectrum-no-argument", ["spectrum"], "'log'"),
    # version
    ("version-unknown-option", ["version", "--yaml"], "--yaml"),
]


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """The working folder every case starts from (copied fresh per case)."""
    import numpy as np

    from logcheck._atomic import atomic_output_dir

    d = tmp_path_factory.mktemp("hostile-template") / "work"
    d.mkdir()
    shutil.copyfile(SAMPLE_LOGS / "sim_d092_s1.bin", d / LOG)
    shutil.copyfile(SAMPLE_LOGS / "sim_d092_s2.bin", d / "t.bin")
    t = np.arange(3000) * 0.01
    x = np.sin(3 * t) + 0.1 * np.random.default_rng(0).standard_normal(t.size)
    (d / "ser.csv").write_text("t,v\n" + "".join(f"{a:.2f},{b:.6f}\n" for a, b in zip(t, x)))
    (d / "afile").write_text("a regular file\n")
    (d / "adir").mkdir()
    (d / "adir.png").mkdir()
    (d / "adir.bin").mkdir()
    (d / "userdir").mkdir()
    (d / "userdir" / "notes.txt").write_text("the user's notes\n")
    (d / "userdir" / "position.csv").write_text("the user's own table\n")
    with atomic_output_dir(d / "prev") as out:  # an earlier logcheck output
        (out / "results.json").write_text("{}\n")
    (d / "badbase.toml").write_text('base = "no-such-preset"\n')
    (d / "pathnum.toml").write_text('[[log]]\npath = 5\ncable = "a"\n[[log]]\npath = "t.bin"\ncable = "b"\n')
    (d / "labelbool.toml").write_text('[[log]]\npath = "s.bin"\ncable = true\n[[log]]\npath = "t.bin"\ncable = "b"\n')
    return d


def _snapshot(root) -> dict:
    """Every entry under ``root`` (hidden ones included) with its kind and content hash."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames:
            out[os.path.relpath(os.path.join(dirpath, n), root)] = "dir"
        for n in filenames:
            p = os.path.join(dirpath, n)
            rel = os.path.relpath(p, root)
            if os.path.islink(p) or not os.path.isfile(p):
                out[rel] = "special"
            else:
                with open(p, "rb") as fh:
                    out[rel] = hashlib.sha256(fh.read()).hexdigest()
    return out


class _Hang(Exception):
    pass


@pytest.mark.parametrize("argv, text", [pytest.param(a, t, id=i) for i, a, t in CASES])
def test_hostile_input_is_one_line_exit_2_and_harmless(template, tmp_path, monkeypatch, capsys, argv, text):
    work = tmp_path / "work"
    shutil.copytree(template, work, symlinks=True)
    os.mkfifo(work / "fifo")
    monkeypatch.chdir(work)
    monkeypatch.setenv("LOGCHECK_CACHE_DIR", str(tmp_path / "cache"))
    before = _snapshot(tmp_path)

    def hang(signum, frame):
        raise _Hang(f"logcheck {' '.join(argv)} still running after 60 s")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(60)  # a hang (reading a FIFO, a huge allocation) fails the case instead of the suite
    try:
        code = main(list(argv))
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert code == 2, cap.err
    assert len(lines) == 1 and lines[0].startswith("logcheck: error: "), cap.err
    assert text in lines[0], lines[0]
    assert "Traceback" not in cap.err and "internal error" not in cap.err
    assert cap.out == ""
    assert _snapshot(tmp_path) == before  # nothing left behind, nothing of the user's removed or changed


def test_case_list_covers_every_command():
    from logcheck.cli import _register, app

    _register()
    commands = {c.name for c in app.registered_commands}
    assert len(commands) >= 10
    assert {a[0] for _, a, _ in CASES} == commands
    assert len({i for i, _, _ in CASES}) == len(CASES)
