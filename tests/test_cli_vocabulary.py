"""One CLI vocabulary: every command spells the shared options the same way, prints a ``schema`` in its JSON,
and the default report directories of ``x.bin`` and ``x.tlog`` differ.

The option checks read the Click command Typer builds (no subprocess); the JSON
checks run each command once on the shipped sample log with its cheapest settings.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import logcheck
from logcheck.cli import _register, main
from logcheck.cli.app import app

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_logs" / "sim_d092_s1.bin"
SAMPLE_TLOG = ROOT / "sample_logs" / "sim_d092_s1.tlog"

COMMANDS = ["analyze", "compare", "export", "info", "lyapunov", "model", "segment", "simulate", "spectrum", "version"]

#: concept -> (the one spelling, the commands that have the option)
SHARED = {
    "output": ({"-o", "--output"}, {"analyze", "compare", "export", "simulate"}),
    "jobs": ({"-j", "--jobs"}, {"analyze", "compare", "model"}),
    "quiet": ({"-q", "--quiet"}, set(COMMANDS) - {"version"}),
    "json": ({"--json"}, set(COMMANDS)),
    "seed": ({"--seed"}, {"analyze", "compare", "lyapunov", "simulate", "spectrum"}),
    "boot": ({"--boot"}, {"analyze", "compare", "lyapunov", "spectrum"}),
}
#: spellings that must not be shown (old ones stay as hidden aliases)
RETIRED = {"--out", "--n-boot"}


def _group():
    import typer.main

    _register()
    return typer.main.get_command(app)


def _visible_options(cmd) -> list[set[str]]:
    return [set(p.opts) | set(p.secondary_opts) for p in cmd.params
            if getattr(p, "param_type_name", "") == "option" and not getattr(p, "hidden", False)]


def _help(capsys, *argv) -> str:
    assert main([*argv, "--help"]) == 0
    return capsys.readouterr().out


def test_every_command_is_covered():
    assert sorted(_group().commands) == sorted(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_shared_options_have_one_spelling(command, capsys):
    cmd = _group().commands[command]
    opts = _visible_options(cmd)
    for concept, (spelling, owners) in SHARED.items():
        matching = [o for o in opts if o & spelling]
        if command in owners:
            assert matching == [spelling], f"{command}: {concept} is {matching}, expected {sorted(spelling)}"
        else:
            assert matching == [], f"{command} has {concept} options {matching} but is not listed as an owner"
    shown = set().union(*opts) if opts else set()
    assert not shown & RETIRED, f"{command} still shows {shown & RETIRED}"
    if command in SHARED["jobs"][1]:
        jobs = next(p for p in cmd.params if "--jobs" in p.opts)
        assert getattr(jobs, "min", getattr(getattr(jobs, "type", None), "min", None)) == 0  # 0 = all cores
    text = _help(capsys, command)
    assert "<bool>" not in text and "--debug" in text
    for spelling in SHARED["quiet"][0] if command in SHARED["quiet"][1] else ():
        assert spelling in text


def test_root_help_version_debug_and_completion(capsys):
    text = _help(capsys)
    for opt in ("--version", "--debug", "--install-completion", "--show-completion"):
        assert opt in text
    assert "<bool>" not in text
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"logcheck {logcheck.__version__}\n"


@pytest.mark.parametrize("args", [["compare", "--jobs", "0"], ["model", "--jobs", "0", "--list-presets"]])
def test_jobs_zero_is_accepted(args, capsys):
    main(args)  # compare fails later (no groups given), but not on --jobs
    assert "--jobs" not in capsys.readouterr().err


@pytest.mark.parametrize("args, named", [
    (["export", str(SAMPLE)], "--output"),
    (["export", str(SAMPLE), "-o", "a", "--out", "b"], "--output"),
    (["compare", "-g", "a=x", "-g", "b=y", "--boot", "300", "--n-boot", "400"], "--boot"),
])
def test_missing_or_conflicting_output_is_one_line_exit_2(args, named, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("logcheck: error: ") and named in err[0]


# -- default report directory ---------------------------------------------------------------------------------

@pytest.mark.parametrize("name, expected", [
    ("x.bin", "reports/x"), ("x.tlog", "reports/x-tlog"), ("x.log", "reports/x-log"), ("x.BIN", "reports/x-BIN"),
    ("dir/sim_d092_s1.bin", "reports/sim_d092_s1"), ("x", "reports/x-nosuffix"), ("a.b.tlog", "reports/a.b-tlog"),
])
def test_default_report_dir_rule(name, expected):
    from logcheck.cli.cmd_analyze import default_report_dir

    assert default_report_dir(Path(name)) == Path(expected)


def test_bin_and_tlog_get_different_default_directories(tmp_path, monkeypatch, capsys):
    """The CLI path logic with the analysis engine stubbed (the real run is in test_json_has_schema)."""
    import logcheck.analysis
    import logcheck.report.analysis_report

    class FakeResult:
        warnings: list = []

        def to_dict(self):
            return {"schema": "logcheck.analysis/2", "flights": [], "summary": {}}

    def fake_write(res, outdir, fmts, force=False, progress=None):
        outdir.mkdir(parents=True)
        (outdir / "results.json").write_text("{}")
        return [outdir / "results.json"]

    monkeypatch.setattr(logcheck.analysis, "analyze_log", lambda log, opts, progress=None: FakeResult())
    monkeypatch.setattr(logcheck.report.analysis_report, "write_report", fake_write)
    monkeypatch.chdir(tmp_path)
    for log in (SAMPLE, SAMPLE_TLOG):
        assert main(["analyze", str(log), "-q", "--no-model"]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "reports").iterdir()) == ["sim_d092_s1", "sim_d092_s1-tlog"]


# -- the schema key of every JSON output ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("vocab")


@pytest.fixture(scope="module")
def exported(workdir):
    """position.csv of the sample log (the lyapunov command's input)."""
    out = workdir / "exported"
    assert main(["export", str(SAMPLE), "-o", str(out), "-q"]) == 0
    return out / "position.csv"


@pytest.fixture(scope="module")
def synthetic_groups(workdir):
    from logcheck.compare.synthetic import write_synthetic_log

    folder = workdir / "synthetic"
    folder.mkdir()
    base = {"x": 0.42, "y": 0.45, "z": 0.37, "roll": 0.025, "pitch": 0.03, "yaw": 0.02}
    for label, scale in (("light", 1.0), ("heavy", 1.2)):
        for i in range(3):
            flights = [{p: {c: v * scale * (1 + 0.01 * (i - 1)) for c, v in base.items()}
                        for p in ("takeoff", "hover", "landing")}]
            write_synthetic_log(folder / f"{label}_{i}.json", flights)
    return ["-g", f"0.92={folder}/light_*.json", "-g", f"1.84={folder}/heavy_*.json"]


def _json_cases(workdir, exported, groups):
    w, log = workdir, str(SAMPLE)
    compare = ["compare", *groups, "--analyzer", "logcheck.compare.synthetic:synthetic_analyzer", "-j", "1",
               "--no-cache", "--no-model", "--format", "json", "--force", "--n-perm", "200"]
    return {
        "analyze": ["analyze", log, "-o", str(w / "an"), "--no-model", "--surrogates", "0", "--boot", "0", "-j", "1",
                    "--format", "json"],
        "compare": [*compare, "-o", str(w / "cmp"), "--boot", "200"],
        "compare-old-n-boot": [*compare, "-o", str(w / "cmp2"), "--n-boot", "200"],
        "export": ["export", log, "-o", str(w / "exp")],
        "info": ["info", log],
        "lyapunov": ["lyapunov", str(exported), "-c", "z_m", "-t", "time_s", "--surrogates", "0", "--boot", "0"],
        "lyapunov-spectrum": ["lyapunov", str(exported), "--columns", "x_m,y_m,z_m", "--spectrum", "-t", "time_s",
                              "--boot", "0"],
        "model": ["model", "--phase", "hover", "--density", "0.92", "--t-end", "2"],
        "segment": ["segment", log],
        "simulate": ["simulate", "--density", "0.92", "-o", str(w / "sim.bin")],
        "spectrum": ["spectrum", log, "--phase", "hover", "--no-model", "--boot", "0", "--states", "z,vz,roll,p"],
        "version": ["version"],
    }


SCHEMAS = {"analyze": "logcheck.analysis/2", "compare": "logcheck.compare/1", "compare-old-n-boot": "logcheck.compare/1",
           "lyapunov-spectrum": "logcheck.lyapunov-spectrum/1"}


@pytest.mark.parametrize("case", ["analyze", "compare", "compare-old-n-boot", "export", "info", "lyapunov",
                                  "lyapunov-spectrum", "model", "segment", "simulate", "spectrum", "version"])
def test_json_has_schema(case, workdir, exported, synthetic_groups, capsys):
    args = _json_cases(workdir, exported, synthetic_groups)[case]
    code = main([*args, "--json", *(["-q"] if case != "version" else [])])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    assert isinstance(d, dict)
    expected = SCHEMAS.get(case, f"logcheck.{case}/1")
    assert d["schema"] == expected and re.fullmatch(r"logcheck\.[a-z-]+/\d+", d["schema"])
    assert err == ""  # -q: nothing on stderr
    if case.startswith("compare"):
        assert d["settings"]["n_boot"] == 200  # --boot and its old spelling --n-boot


def test_quiet_hides_the_summary_lines(workdir, capsys):
    assert main(["simulate", "--density", "0.92", "-o", str(workdir / "quiet.bin"), "-q"]) == 0
    assert capsys.readouterr() == ("", "")
    assert main(["export", str(SAMPLE), "-o", str(workdir / "quiet-exp"), "-q"]) == 0
    assert capsys.readouterr() == ("", "")
