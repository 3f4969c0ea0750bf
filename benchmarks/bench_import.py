"""Benchmark: import time of the CLI's start-up, measured with ``python -X importtime``.

For each command line below, a fresh interpreter runs the ``logcheck``
console-script entry point (``logcheck.cli:main``) with ``-X importtime``;
the import time is the sum of the cumulative times of the top-level imports
it prints (every module the run imported, once).  The baseline, measured in
the same run, is the interpreter alone (``python -X importtime -c pass``:
``encodings``, ``site`` and what they pull in).  Each command runs
``--repeat`` times (default 7) and the minimum and median are printed (the
machine is shared: the minimum is the least disturbed run), with the heaviest
top-level imports of the fastest run and whether numpy, pandas, scipy,
matplotlib or pymavlink were loaded at all.

Commands: ``--help``; ``info LOG --json`` on the smallest sample log of each
format in ``sample_logs/`` (a .bin and a .tlog) and on the smallest real log.

Each command runs once first: it writes logcheck's bytecode cache
(``__pycache__``), as the first run on a user's machine does, and the runs
measured read it.  The children run with ``PYTHONDONTWRITEBYTECODE`` removed
from their environment (this sandbox sets it; without a cache every run would
also compile logcheck's sources, 0.05-0.1 s, which a user pays once).

Usage::

    .venv/bin/python benchmarks/bench_import.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "real_logs"
HEAVY = ("numpy", "pandas", "scipy", "matplotlib", "pymavlink")
_LINE = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)")
_RUN = "import sys; from logcheck.cli import main; sys.exit(main(sys.argv[1:]))"


def _child_env() -> dict:
    """The children's environment: bytecode caching on, as on a user's machine (see the module docstring)."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def import_profile(args: list[str]) -> tuple[float, list[tuple[str, float]], set[str]]:
    """(total import seconds, top-level imports with their cumulative seconds, every module imported)."""
    cmd = [sys.executable, "-X", "importtime", "-c", _RUN, *args] if args is not None else None
    if args == ["<python>"]:
        cmd = [sys.executable, "-X", "importtime", "-c", "pass"]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=str(ROOT), env=_child_env())
    top: list[tuple[str, float]] = []
    mods: set[str] = set()
    for line in res.stderr.splitlines():
        m = _LINE.match(line)
        if not m:
            continue
        mods.add(m.group(4))
        if len(m.group(3)) == 1:  # one space: imported by the top level, not by another module
            top.append((m.group(4), int(m.group(2)) / 1e6))
    return sum(t for _n, t in top), top, mods


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    logs = []
    for suffix in (".bin", ".tlog"):
        cand = sorted((ROOT / "sample_logs").glob(f"*{suffix}"), key=lambda p: p.stat().st_size)
        if cand:
            logs.append(cand[0])
    if REAL.is_dir():
        real = sorted((p for p in REAL.iterdir() if p.suffix in (".bin", ".log", ".tlog")), key=lambda p: p.stat().st_size)
        if real:
            logs.append(real[0])
    cases = [("python alone (baseline)", ["<python>"]), ("logcheck --help", ["--help"])]
    cases += [(f"logcheck info {p.name} --json", ["info", str(p), "--json"]) for p in logs]
    import typer

    print(f"python {sys.version.split()[0]}, typer {typer.__version__}; {args.repeat} runs each after one warm-up "
          f"run; seconds of import time (-X importtime), bytecode cache in use")
    base_min = None
    worst = 0.0
    for label, a in cases:
        import_profile(a)  # warm-up: writes the bytecode cache, fills the page cache
        runs = [import_profile(a) for _ in range(args.repeat)]
        totals = [r[0] for r in runs]
        best = min(range(len(runs)), key=lambda i: totals[i])
        _t, top, mods = runs[best]
        heavy = [h for h in HEAVY if h in mods]
        if base_min is None:
            base_min = min(totals)
        else:
            worst = max(worst, min(totals))
        print(f"\n{label}\n  min {min(totals):.3f} s  median {statistics.median(totals):.3f} s  "
              f"(min minus the interpreter's own {min(totals) - base_min:.3f} s)")
        print(f"  heavy modules loaded: {', '.join(heavy) if heavy else 'none'}")
        print("  heaviest top-level imports (fastest run): "
              + ", ".join(f"{n} {t:.3f}" for n, t in sorted(top, key=lambda x: -x[1])[:8]))
    print(f"\nworst command: {worst:.3f} s of import time (target < 0.3 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
