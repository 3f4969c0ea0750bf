"""The shared plumbing: atomic output, strict JSON, and the CLI's exit codes."""

from __future__ import annotations

import json
import math

import pytest

from logcheck._atomic import (atomic_output_dir, atomic_write_text, output_entries, preflight_output_dir,
                              preflight_output_file, read_marker)
from logcheck._jsonutil import dumps
from logcheck.cli import main
from logcheck.errors import LogcheckError


def test_atomic_write_replaces_whole_file(tmp_path):
    p = tmp_path / "out.txt"
    atomic_write_text(p, "first")
    atomic_write_text(p, "second")
    assert p.read_text() == "second"
    assert [x.name for x in tmp_path.iterdir()] == ["out.txt"]


def test_atomic_dir_leaves_nothing_on_failure(tmp_path):
    final = tmp_path / "report"
    with pytest.raises(RuntimeError):
        with atomic_output_dir(final) as d:
            (d / "index.html").write_text("half")
            raise RuntimeError("boom")
    assert not final.exists()
    assert list(tmp_path.iterdir()) == []


def test_atomic_dir_refuses_existing_without_force(tmp_path):
    final = tmp_path / "report"
    with atomic_output_dir(final) as d:
        (d / "old.txt").write_text("first run")
    with pytest.raises(LogcheckError, match="--force"):
        with atomic_output_dir(final):
            pass
    assert (final / "old.txt").read_text() == "first run"
    with atomic_output_dir(final, force=True) as d:
        (d / "new.txt").write_text("new")
    assert output_entries(final) == ["new.txt"]
    assert read_marker(final)["files"] == ["new.txt"] and read_marker(final)["complete"] is True


def test_force_refuses_a_folder_logcheck_did_not_create(tmp_path):
    final = tmp_path / "mine"
    final.mkdir()
    (final / "notes.txt").write_text("the user's")
    with pytest.raises(LogcheckError, match="not created by logcheck") as ei:
        with atomic_output_dir(final, force=True) as d:
            (d / "index.html").write_text("x")
    assert "\n" not in str(ei.value) and str(final) in str(ei.value)
    assert sorted(p.name for p in final.iterdir()) == ["notes.txt"]
    assert (final / "notes.txt").read_text() == "the user's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no temporary left
    # an empty folder the user made is fine: there is nothing to lose
    empty = tmp_path / "empty"
    empty.mkdir()
    with atomic_output_dir(empty) as d:
        (d / "a.csv").write_text("1")
    assert output_entries(empty) == ["a.csv"]


def test_force_keeps_files_the_user_added_to_a_logcheck_folder(tmp_path):
    final = tmp_path / "out"
    with atomic_output_dir(final) as d:
        (d / "position.csv").write_text("old")
        (d / "gone.csv").write_text("old")
    (final / "notes.txt").write_text("mine")
    with atomic_output_dir(final, force=True) as d:
        (d / "position.csv").write_text("new")
    assert output_entries(final) == ["notes.txt", "position.csv"]
    assert (final / "notes.txt").read_text() == "mine" and (final / "position.csv").read_text() == "new"
    assert read_marker(final)["files"] == ["position.csv"]  # the user's file stays the user's
    # a sub-folder the user added cannot be carried over: refused before any work, nothing changed
    (final / "sub").mkdir()
    with pytest.raises(LogcheckError, match="'sub'"):
        with atomic_output_dir(final, force=True):
            pass
    assert output_entries(final) == ["notes.txt", "position.csv", "sub"]
    # a new output that would replace the user's file is refused at the end, the old folder intact
    (final / "sub").rmdir()
    with pytest.raises(LogcheckError, match="notes.txt"):
        with atomic_output_dir(final, force=True) as d:
            (d / "notes.txt").write_text("logcheck's")
    assert (final / "notes.txt").read_text() == "mine" and (final / "position.csv").read_text() == "new"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


@pytest.mark.parametrize("target", [".", "..", "/"])
def test_output_dir_cannot_be_the_current_directory(tmp_path, monkeypatch, target):
    work = tmp_path / "w"
    work.mkdir()
    (work / "data.bin").write_bytes(b"x")
    monkeypatch.chdir(work)
    with pytest.raises(LogcheckError, match="current directory"):
        with atomic_output_dir(target, force=True):
            pass
    assert sorted(p.name for p in work.iterdir()) == ["data.bin"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w"]


def test_output_paths_below_a_file_or_onto_a_directory(tmp_path):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    with pytest.raises(LogcheckError, match="afile is not a directory"):
        preflight_output_dir(tmp_path / "afile" / "out")
    with pytest.raises(LogcheckError, match="not a directory"):
        atomic_write_text(tmp_path / "afile" / "x.png", "data")
    with pytest.raises(LogcheckError, match="is a directory"):
        atomic_write_text(tmp_path / "adir", "data")
    with pytest.raises(LogcheckError, match="exists"):
        preflight_output_file(tmp_path / "afile", force=False)
    assert (tmp_path / "afile").read_text() == "x" and list((tmp_path / "adir").iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "afile"]


def _dead_pid() -> int:
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_temporaries_of_ended_runs_are_removed(tmp_path):
    import json
    import os

    from logcheck._atomic import MARKER, clean_stale_temporaries

    dead = _dead_pid()
    final = tmp_path / "out"
    stale = tmp_path / f".tmp-out.{dead}.abc123xy"
    stale.mkdir()
    (stale / MARKER).write_text(json.dumps({"kind": "logcheck-output", "files": [], "pid": dead}))
    (stale / "index.html").write_text("half")
    stale_file = tmp_path / f".tmp-out.{dead}.q1w2e3r4"
    stale_file.write_text("half a file")
    alien = tmp_path / f".tmp-out.{dead}.zzzzzzzz"  # same pattern but no marker: not ours
    alien.mkdir()
    live = tmp_path / f".tmp-out.{os.getpid()}.livelive"  # a run still going
    live.mkdir()
    (live / MARKER).write_text(json.dumps({"kind": "logcheck-output", "files": []}))
    other = tmp_path / f".tmp-other.{dead}.abc123xy"  # beside another output
    other.mkdir()
    (other / MARKER).write_text(json.dumps({"kind": "logcheck-output", "files": []}))
    with atomic_output_dir(final) as d:
        (d / "index.html").write_text("whole")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["out", alien.name, live.name, other.name])
    # an output folder a killed run had moved aside comes back when the output is missing
    old = tmp_path / f".tmp-old-back.{dead}"
    old.mkdir()
    (old / MARKER).write_text(json.dumps({"kind": "logcheck-output", "files": ["a.csv"]}))
    (old / "a.csv").write_text("complete old output")
    assert clean_stale_temporaries(tmp_path / "back") == [tmp_path / "back"]
    assert (tmp_path / "back" / "a.csv").read_text() == "complete old output" and not old.exists()


def test_strict_json_turns_nan_into_null():
    text = dumps({"a": math.nan, "b": [1.5, math.inf], "c": (1, 2)})
    assert json.loads(text) == {"a": None, "b": [1.5, None], "c": [1, 2]}


@pytest.mark.parametrize("args, names", [
    (["no-such-command"], "no-such-command"),
    (["analyze", "x.bin", "--cable-density", "abc"], "--cable-density"),
    (["analyze", "x.bin", "--cable-density", "nan"], "--cable-density"),
    (["analyze"], "'log'"),
    (["simulate", "-o", "x.bin"], "--density"),
    (["lyapunov", "s.csv", "--column"], "--column"),
    (["info", "x.bin", "--no-such-option"], "--no-such-option"),
    (["compare", "--jobs", "-1"], "--jobs"),
])
def test_cli_usage_errors_are_one_line_exit_2(capsys, args, names):
    assert main(args) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    # the argument's name in any case (typer writes 'LOG' or 'log' depending on its version)
    assert len(err) == 1 and err[0].startswith("logcheck: error: ") and names.lower() in err[0].lower(), cap.err
    assert "Traceback" not in cap.err and "\u256d" not in cap.err  # no box drawing
    assert cap.out == ""


def test_no_arguments_shows_help(capsys):
    assert main([]) == 2
    assert "Usage" in capsys.readouterr().out


def test_ctrl_c_exits_130_one_line(monkeypatch, capsys):
    import logcheck._versions as V

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(V, "versions", interrupted)
    assert main(["version"]) == 130
    assert capsys.readouterr().err.strip().splitlines() == ["logcheck: interrupted"]


def test_os_error_on_a_named_path_is_a_one_line_input_error(monkeypatch, capsys):
    import logcheck._versions as V

    def refused():
        raise IsADirectoryError(21, "Is a directory", "/some/out")

    monkeypatch.setattr(V, "versions", refused)
    assert main(["version"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == ["logcheck: error: /some/out: is a directory"]


def test_version_json_lists_dependencies(capsys):
    assert main(["version", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["logcheck"]
    assert out["numpy"] and out["pymavlink"]


def test_atomic_outputs_get_ordinary_permissions(tmp_path):
    import os
    import stat

    umask = os.umask(0o022)
    try:
        p = atomic_write_text(tmp_path / "f.txt", "x")
        assert stat.S_IMODE(p.stat().st_mode) == 0o644
        with atomic_output_dir(tmp_path / "d") as d:
            (d / "a").write_text("y")
        assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755
    finally:
        os.umask(umask)
