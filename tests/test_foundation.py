"""The shared plumbing: atomic output, strict JSON, and the CLI's exit codes."""

from __future__ import annotations

import json
import math

import pytest

from logcheck._atomic import atomic_output_dir, atomic_write_text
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
    final.mkdir()
    (final / "old.txt").write_text("keep")
    with pytest.raises(LogcheckError, match="--force"):
        with atomic_output_dir(final):
            pass
    assert (final / "old.txt").read_text() == "keep"
    with atomic_output_dir(final, force=True) as d:
        (d / "new.txt").write_text("new")
    assert sorted(x.name for x in final.iterdir()) == ["new.txt"]


def test_strict_json_turns_nan_into_null():
    text = dumps({"a": math.nan, "b": [1.5, math.inf], "c": (1, 2)})
    assert json.loads(text) == {"a": None, "b": [1.5, None], "c": [1, 2]}


def test_cli_usage_error_exits_2(capsys):
    assert main(["no-such-command"]) == 2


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
