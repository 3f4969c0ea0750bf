"""Interrupted runs: a killed or Ctrl-C'd ``analyze`` / ``compare`` leaves no worker running and no half output.

Each test starts ``logcheck`` as a separate process (its own session, as a
shell job would be), waits until it has worker processes (or, for the
report-writing case, until its temporary output folder appears), then
either SIGKILLs it or sends SIGINT to its whole process group (what Ctrl-C
in a terminal does).  Checked: every worker it had ends soon after; the
output folder is absent, the old complete one or a new complete one (its
ownership marker lists every file and says complete); Ctrl-C exits 130 with
one line and no traceback; the next run removes what a killed run left.

The waits below are liveness bounds (generous, the machine may be busy),
not timings.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import SAMPLE_LOGS

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to find worker processes")

LOGCHECK = [sys.executable, "-m", "logcheck"]
#: how long a worker may outlive its killed parent (it checks four times a second; the kernel signal is immediate)
ORPHAN_BOUND_S = 15.0


def _ppid_map() -> dict[int, int]:
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                st = fh.read()
        except OSError:
            continue
        out[int(d)] = int(st.rsplit(")", 1)[1].split()[1])
    return out


def _descendants(pid: int) -> set[int]:
    ppids = _ppid_map()
    found, frontier = set(), {pid}
    while frontier:
        nxt = {c for c, p in ppids.items() if p in frontier and c not in found}
        found |= nxt
        frontier = nxt
    return found


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _wait_for(cond, timeout: float, what: str):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def _start(args, cwd, env_extra=None) -> subprocess.Popen:
    """Start logcheck in its own session; output goes to files (an orphan holding a pipe cannot block the test)."""
    env = dict(os.environ)
    env.update(env_extra or {})
    cwd = Path(cwd)
    n = len(list(cwd.glob("run*.err")))
    err = open(cwd / f"run{n}.err", "w+")
    proc = subprocess.Popen(LOGCHECK + list(args), cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=err,
                            start_new_session=True, text=True)
    proc.err_file = err
    return proc


def _stderr(proc) -> str:
    proc.err_file.flush()
    proc.err_file.seek(0)
    return proc.err_file.read()


def _interrupt(proc: subprocess.Popen, how: str) -> None:
    if how == "kill":
        proc.kill()
    else:  # Ctrl-C in a terminal: SIGINT to the whole foreground process group
        os.killpg(proc.pid, signal.SIGINT)


def _old_output(folder: Path) -> None:
    from logcheck._atomic import atomic_output_dir

    with atomic_output_dir(folder) as d:
        (d / "results.json").write_text('{"old": true}\n')


def _state(folder: Path) -> str:
    """'absent', 'old' or 'new' for a complete output folder; fails on anything half-written."""
    from logcheck._atomic import output_entries, read_marker

    if not folder.exists():
        return "absent"
    marker = read_marker(folder)
    assert marker is not None and marker["complete"] is True, f"{folder}: no complete ownership marker"
    assert output_entries(folder) == sorted(marker["files"]), f"{folder}: files do not match its marker"
    if (folder / "results.json").is_file() and json.loads((folder / "results.json").read_text()) == {"old": True}:
        return "old"
    return "new"


def _temporaries(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(".tmp-"))


def _check_interrupted(proc, how, workers):
    """Wait for the interrupted run; every worker gone; Ctrl-C gives 130 and one line."""
    try:
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise AssertionError(f"logcheck did not end within 120 s after SIG{'KILL' if how == 'kill' else 'INT'}: "
                                 f"{_stderr(proc)}") from None
        _wait_for(lambda: not any(_running(w) for w in workers), ORPHAN_BOUND_S,
                  f"the workers {sorted(w for w in workers if _running(w))} to end after their parent")
    finally:
        for w in workers:  # never leave an orphan of a failed check behind
            if _running(w):
                with contextlib.suppress(OSError):
                    os.kill(w, signal.SIGKILL)
    err = _stderr(proc)
    if how == "kill":
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 130, err
        assert err.strip().splitlines()[-1] == "logcheck: interrupted", err
        assert "Traceback" not in err and "KeyboardInterrupt" not in err, err


@pytest.mark.parametrize("how", ["kill", "ctrl-c"])
def test_interrupted_analyze_leaves_no_workers_and_the_old_output(tmp_path, how):
    out = tmp_path / "report"
    _old_output(out)
    log = SAMPLE_LOGS / "sim_d092_s1.bin"
    proc = _start(["analyze", str(log), "-o", str(out), "--force", "--jobs", "2", "-q"], tmp_path)
    try:
        workers = _wait_for(lambda: _descendants(proc.pid), 300, "analyze to start its worker processes")
        time.sleep(0.5)
        workers |= _descendants(proc.pid)
        _interrupt(proc, how)
        _check_interrupted(proc, how, workers)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert _state(out) == "old"
    assert _temporaries(tmp_path) == []


_SLOW = '''
import time

from logcheck.compare.synthetic import synthetic_analyzer


def slow(path, options=None):
    time.sleep(120)
    return synthetic_analyzer(path, options)
'''


def _synthetic_groups(folder: Path) -> list[str]:
    import numpy as np

    from logcheck.compare.synthetic import write_synthetic_log

    rng = np.random.default_rng(3)
    base = {"x": 0.42, "y": 0.45, "z": 0.37, "roll": 0.025, "pitch": 0.03, "yaw": 0.02}
    for label, scale in (("light", 1.0), ("heavy", 1.2)):
        for i in range(3):
            flights = [{p: {c: float(v * scale * (1 + 0.03 * rng.standard_normal())) for c, v in base.items()}
                        for p in ("takeoff", "hover", "landing")} for _ in range(2)]
            write_synthetic_log(folder / f"{label}_{i}.json", flights)
    return ["-g", f"0.92={folder}/light_*.json", "-g", f"1.84={folder}/heavy_*.json"]


@pytest.mark.parametrize("how", ["kill", "ctrl-c"])
def test_interrupted_compare_leaves_no_workers_and_the_old_output(tmp_path, how):
    (tmp_path / "slowmod.py").write_text(_SLOW)
    groups = _synthetic_groups(tmp_path / "logs")
    out = tmp_path / "cmp"
    _old_output(out)
    proc = _start(["compare", *groups, "--analyzer", "slowmod:slow", "--jobs", "2", "--no-cache", "--no-model",
                   "-o", str(out), "--force", "-q"], tmp_path, {"PYTHONPATH": str(tmp_path)})
    try:
        workers = _wait_for(lambda: len(_descendants(proc.pid)) >= 2 and _descendants(proc.pid), 120,
                            "compare to start its two workers")
        _interrupt(proc, how)
        _check_interrupted(proc, how, workers)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert _state(out) == "old"
    assert _temporaries(tmp_path) == []


@pytest.mark.slow
def test_compare_killed_while_writing_then_rerun(tmp_path):
    """SIGKILL at the moment the report folder is being written: old or new complete, never half; the next run tidies up."""
    groups = _synthetic_groups(tmp_path / "logs")
    out = tmp_path / "cmp"
    _old_output(out)
    args = ["compare", *groups, "--analyzer", "logcheck.compare.synthetic:synthetic_analyzer", "--jobs", "1",
            "--no-cache", "--no-model", "-o", str(out), "--force", "-q", "--n-boot", "200", "--n-perm", "200"]
    outcomes = []
    for _ in range(3):
        proc = _start(args, tmp_path)
        try:
            caught = _wait_for(lambda: _temporaries(tmp_path) or proc.poll() is not None, 300,
                               "compare to start writing its report")
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        outcomes.append((caught is True, _state(out)))
        assert outcomes[-1][1] in ("old", "new")
    # a complete run afterwards removes the temporary folders the killed runs left
    done = _start(args, tmp_path)
    try:
        assert done.wait(timeout=600) == 0, _stderr(done)
    finally:
        if done.poll() is None:
            done.kill()
            done.wait()
    assert _state(out) == "new"
    assert _temporaries(tmp_path) == []
    # the killed runs did leave their temporary folder (else this test never saw a kill mid-write)
    assert any(not finished for finished, _ in outcomes), outcomes


_POOL_SCRIPT = '''
import os, sys, time
from logcheck._parallel import process_pool

def nap(s):
    time.sleep(s)
    return os.getpid()

def pid():
    return os.getpid()

if __name__ == "__main__":
    with process_pool(2) as pool:
        pids = {pool.submit(pid).result() for _ in range(4)}
        futs = [pool.submit(nap, 120) for _ in range(2)]
        print(" ".join(map(str, sorted(pids))), flush=True)
        time.sleep(120)
'''


def test_library_pool_workers_end_with_a_killed_parent(tmp_path):
    """process_pool outside the CLI (how logcheck.analysis and the model use it): no fork hooks, still no orphans."""
    script = tmp_path / "pool.py"
    script.write_text(_POOL_SCRIPT)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, start_new_session=True)
    workers: set[int] = set()
    try:
        line = proc.stdout.readline()
        workers = {int(x) for x in line.split()} | _descendants(proc.pid)
        assert workers and all(_running(w) for w in workers)
        proc.kill()
        proc.wait(timeout=60)
        _wait_for(lambda: not any(_running(w) for w in workers), ORPHAN_BOUND_S, "the pool's workers to end")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for w in workers:
            if _running(w):
                os.kill(w, signal.SIGKILL)


def test_leaving_the_pool_block_on_an_error_ends_busy_workers_at_once():
    from logcheck._parallel import process_pool

    with pytest.raises(RuntimeError):
        with process_pool(2) as pool:
            futs = [pool.submit(time.sleep, 120) for _ in range(2)]
            workers = _wait_for(lambda: set(getattr(pool, "_processes", {}) or {}), 60, "the workers to start")
            raise RuntimeError("stop")
    # the block did not wait for the two-minute tasks: they never finished, and their workers are gone
    assert not any(_running(w) for w in workers)
    assert all(f.cancelled() or (f.done() and f.exception() is not None) for f in futs)


def test_a_child_forked_during_ctrl_c_does_not_raise(monkeypatch):
    """The CLI's Ctrl-C handler stops the children and raises only in the process that installed it; a worker
    forked in that instant inherits the handler before its guard ignores SIGINT (Python's at-fork hooks such
    as random's reseeding run first) and must not print 'Exception ignored ... KeyboardInterrupt'."""
    import os

    import logcheck._parallel as par

    stopped = []
    monkeypatch.setattr(par, "stop_children", lambda: stopped.append(1) or 0)
    monkeypatch.setattr(par, "_sigint_owner", os.getpid() + 1)   # as seen from a forked child
    assert par._on_sigint(2, None) is None and stopped == []
    monkeypatch.setattr(par, "_sigint_owner", os.getpid())
    with pytest.raises(KeyboardInterrupt):
        par._on_sigint(2, None)
    assert stopped == [1]
