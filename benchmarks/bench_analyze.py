"""Benchmark: ``logcheck analyze`` on a simulated 10-minute log, per stage, report included.

Usage::

    .venv/bin/python benchmarks/bench_analyze.py [--jobs N] [--baseline serial|none] [--log FILE]
        [--compare-with CHECKOUT [--repeat N]]

1. Simulates (once, cached in a temporary folder) a 10-minute tethered flight:
   ``logcheck simulate --density 0.92`` with a mission of a 12 m hover for 540 s
   (DataFlash .bin, ATT/IMU at 50 Hz, position at 10 Hz).  ``--log`` analyses
   another log instead (e.g. a real one).
2. Times a full analysis with ``--jobs`` workers (default: all cores, 2 on the
   CI machine; the report's figures use all cores too): read, segment,
   estimate (per-(phase, channel) exponents + model spectra), report
   (HTML + PDF + JSON + CSV), and names the slowest stage and tasks.
3. Baseline, measured in the same run: the same analysis with one worker
   (``--baseline serial``); the script prints the ratio parallel / serial.
   Issue 14's target is a total under 10 s with ``--jobs 2`` on a 2-core machine (an earlier
   issue's was 20 s).

Measured (2-core shared VM, 2026-12-13, the default simulated log: takeoff, one
540 s hover, landing): 12.7-12.8 s with ``--jobs 2`` (estimate 8.8 s, report 3.5 s)
and 18.5 s serially, ratio 0.69; before the neighbour-search, IAAFT,
surrogate-chunking and parallel-figure changes 16.8 s and 22.4 s (ratio 0.75).
See ``docs/analysis.md`` (Performance) for the table.

2026-12-17, after the pooled local-stability estimates (36 cells, two surrogate nulls each),
``--jobs 2 --compare-with <worktree of 18bf034>``: 52.4 s against 21.1 s (ratio 2.48) before the
speed work of that day, 32.6-34.9 s against 18.3-21.1 s (1.69-1.83) after it, 40.0 s against
21.8 s (1.84) with the richer report on a loaded machine; the issue's target is 1.5.
After the decision-preserving sequential stop, the figures drawn while the PDF is laid out,
numbers kept in PDF table cells and no ``scipy.ndimage`` in the workers, ``--repeat 3``
(alternating fresh processes): 26.0-27.9 s against 17.9-20.0 s, median pair ratio 1.45,
fastest-run ratio 1.46.  Single runs scatter by 10-15 % here (1.48-1.88 for the same code).
With 2x figures and the pooled nulls drawn in turns, ``--repeat 5``: 27.6-31.0 s against
19.0-19.9 s, median pair ratio 1.47, fastest-run ratio 1.45 (the issue's target is 1.5).

2026-12-18, after the blocked neighbour search and the faster PDF (quiet machine, load 1.7):
16.3 s with ``--jobs 2`` (estimate 13.0 s, report 2.9 s) against 22.5 s serially, ratio 0.72.
The issue-14 target is 10 s; the hover's 50 Hz attitude estimates (3-4 s each) are what is left.
Later that day (float32 neighbour pre-selection, pooled nulls drawn where they settle a cell, 2,000
surrogate references, one surrogate chunk in flight): 16.3 s with ``--jobs 2`` (estimate 12.9 s, report
2.9 s, 30.8 s CPU) against 19.6 s serially (24.2 s CPU), ratio 0.83.  The parallel run spends 6.6 s
more CPU than the serial one (two workers and the main process on two cores slow each other by
~20 %, each worker imports the model's scipy modules, surrogate chunks run ahead of need); the
hover's three 50 Hz estimates alone are 6.4 s of serial CPU.
2026-12-18, later (pooled autocorrelation by FFT, one BLAS thread per worker, the direct search of a
k schedule's last references), ``--compare-with <worktree of 5f3e727> --repeat 3``: 13.4-14.7 s against
16.9-20.3 s, median pair ratio 0.77; serial 20.8 s in the same run (a slower hour: the baseline measured
16.3 s at its start).  Results identical.
2026-12-18, next session (font subsets without layout tables, the padded search's last references searched
directly; the calibrated interval changes no run time), quiet machine (load 1.4), ``--compare-with <worktree
of 4d59c31> --repeat 3``: 11.8-12.0 s against 12.2-12.4 s, median pair ratio 0.96 (estimate 8.7 s, report
2.8 s, 22.5 s CPU; the sum of task times 16.5 s).  The session's first run, of 4d2af86, took 14.7 s on a
busier machine.  Still 1.2x the 10 s target.
2026-12-18, third session (a phase without any linear-region exponent draws no figures: the takeoff's two here),
load 1.2-1.5, ``--compare-with <worktree of 1d14a88> --repeat 3``: 12.7-15.5 s against 13.5-15.3 s, median pair
ratio 0.94 (estimate 9.1 s, report 2.9 s, 23.4 s CPU; the sum of task times 17.3 s).  The exponents are
identical; the intervals are wider (``INTERVAL_SCALE`` 0.36 -> 0.53).
2026-12-18, fourth session (every s-th reference of a densely sampled series, ``estimate.DENSE_MAX_REF``):
quietest run 11.1 s with ``--jobs 2`` (estimate 8.1 s, report 2.5 s, 20.7 s CPU), serial 21.8 s in the same
run; ``--compare-with <worktree of 94d39e3> --repeat 4``: 12.0-13.2 s against 12.6-14.4 s, median pair
ratio 0.96, fastest runs 0.95 (an earlier ``--repeat 3`` beside other work scattered 0.86-1.08).  Per task,
serially: the three 50 Hz hover estimates 2.8-3.1 -> 1.6-2.0 s each, the sum of task times 20.0 -> 15.1 s.  A trace of the workers shows them busy without
gaps: 20.7 s of CPU on two cores cannot finish in under 10.4 s (docs/analysis.md).
2026-12-18, fifth session (matplotlib loaded while the workers compute, PNGs at zlib level 3), ``--compare-with
<worktree of 04719f6> --repeat 4``: 11.1-11.4 s against 11.6-11.8 s, median pair ratio 0.95.  ``--log`` on the real
14-minute ac357 tlog: 4.7-4.8 s, its report 2.6-2.7 s (3.4 s before).  Then ``blocked_pays`` refitted per
dimension, ``--compare-with <worktree of b328ab7> --repeat 4``: 9.9-10.2 s against 10.5-10.7 s (median pair ratio
0.95; 19.1 s of CPU); beside other work 10.0-10.4 s.  Then 10 IAAFT iterations per surrogate (as the pooled
estimator's), ``--compare-with <worktree of 02900ae> --repeat 4``, load 1.9: 9.4-9.8 s against 10.1-10.2 s, median
pair ratio 0.95, 18.8 s of CPU: under the 10 s target in every run.
2026-12-18, seventh session (pool workers raise glibc's mmap/trim thresholds and freeze what they inherit from
the parent; docs/analysis.md), ``--compare-with <worktree of bd19c79> --repeat 4``: 9.0-9.1 s against 9.1-9.3 s,
median pair ratio 0.98, 17.2 s of CPU; the whole command in fresh processes 9.19-9.78 s.  Earlier that day, on a
busier hour, bd19c79 alone had measured 10.2-11.1 s.
With ``PYTHONDONTWRITEBYTECODE=1`` (set on the session machine) every process compiles logcheck's sources
again; run the benchmark with it unset, as an installed package runs.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

MISSION = """
name = "ten-minutes"
mode = "auto"
flights = 1
ground_before_s = 8.0
arm_to_takeoff_s = 3.0
takeoff_altitude_m = 12.0
hover_s = 540.0
climb_rate_m_s = 1.0
descent_rate_m_s = 0.5
vertical_accel_m_s2 = 1.0
disarm_delay_s = 2.0
ground_after_s = 4.0

[wind]
mean_m_s = 2.0
from_deg = 270.0
gust_sigma_m_s = 0.8
gust_tau_s = 2.0
"""


def simulated_log(folder: Path) -> Path:
    from logcheck.cli import main

    log = folder / "ten_minutes_092.bin"
    if not log.is_file():
        mission = folder / "ten_minutes.toml"
        mission.write_text(MISSION)
        t0 = time.perf_counter()
        code = main(["simulate", "--density", "0.92", "-o", str(log), "--mission", str(mission), "--quiet"])
        if code != 0:
            sys.exit(f"simulation failed (exit {code})")
        print(f"simulated {log.name} ({log.stat().st_size / 1e6:.1f} MB) in {time.perf_counter() - t0:.1f} s "
              "(not part of the benchmark)")
    return log


def run(log: Path, jobs: int, outdir: Path) -> dict:
    from logcheck.analysis import AnalysisOptions, analyze_log
    from logcheck.report.analysis_report import write_report
    from logcheck.report.deferred import preloading_progress

    import resource

    def cpu() -> float:
        a = resource.getrusage(resource.RUSAGE_SELF)
        b = resource.getrusage(resource.RUSAGE_CHILDREN)
        return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime

    c0 = cpu()
    t0 = time.perf_counter()
    res = analyze_log(log, AnalysisOptions(jobs=jobs), progress=preloading_progress(None, jobs))  # as the CLI does
    t1 = time.perf_counter()
    if outdir.exists():
        shutil.rmtree(outdir)
    write_report(res, outdir, ("html", "pdf", "json"))
    t2 = time.perf_counter()
    cpu_s = cpu() - c0
    tim = res.timings
    stages = {
        "read": tim.get("read", 0.0),
        "segment": tim.get("segment", 0.0),
        "estimate": tim.get("estimate", 0.0),
        "report": t2 - t1,
    }
    stages["other"] = max((t2 - t0) - sum(stages.values()), 0.0)
    d = res.to_dict()
    n_est = sum(1 for f in d["flights"] for p in f["phases"] for c in (p.get("channels") or {}).values()
                if c["lambda_max"] is not None)
    n_ch = sum(len(p.get("channels") or {}) for f in d["flights"] for p in f["phases"])
    return {"total": t2 - t0, "cpu": cpu_s, "stages": stages, "tasks": tim.get("tasks_cpu_s", {}),
            "n_est": n_est, "n_ch": n_ch,
            "n_phases": sum(1 for f in d["flights"] for p in f["phases"] if p.get("channels")),
            "duration": d["summary"]["duration_s"]}


def report(label: str, r: dict) -> None:
    print(f"\n{label}: total {r['total']:.1f} s wall, {r['cpu']:.1f} s CPU (this process and its workers) "
          f"for a {r['duration']:.0f} s log "
          f"({r['n_phases']} analysed phases, {r['n_est']}/{r['n_ch']} channel estimates)")
    for k, v in r["stages"].items():
        print(f"  {k:9s} {v:7.2f} s  {100 * v / r['total']:5.1f} %")
    slow = max(r["stages"], key=r["stages"].get)
    print(f"  slowest stage: {slow}")
    top = sorted(r["tasks"].items(), key=lambda kv: -kv[1])[:5]
    if top:
        print("  slowest tasks (seconds inside the worker): " + ", ".join(f"{k} {v:.1f}" for k, v in top))
        print(f"  sum of task times: {sum(r['tasks'].values()):.1f} s")


def _run_other(checkout: Path, log: Path, jobs: int) -> float:
    """Wall time of analyze + report with the logcheck package of ``checkout`` (a child process)."""
    import subprocess

    code = (
        "import sys, time, shutil, tempfile, pathlib\n"
        "from logcheck.analysis import AnalysisOptions, analyze_log\n"
        "try:\n"
        "    from logcheck.report.analysis_report import write_report\n"
        "except ImportError:  # a checkout from before the analysis package\n"
        "    from logcheck.analysis import write_report\n"
        "try:  # as the command line does: matplotlib loaded while the workers compute\n"
        "    from logcheck.report.deferred import preloading_progress\n"
        f"    prog = preloading_progress(None, {int(jobs)})\n"
        "except ImportError:  # a checkout from before it\n"
        "    prog = None\n"
        "t0 = time.perf_counter()\n"
        f"res = analyze_log({str(log)!r}, AnalysisOptions(jobs={int(jobs)}), progress=prog)\n"
        "d = pathlib.Path(tempfile.mkdtemp()) / 'r'\n"
        "write_report(res, d, ('html', 'pdf', 'json'))\n"
        "print(time.perf_counter() - t0)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(checkout.resolve()))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                         cwd=str(checkout))
    return float(out.stdout.strip().splitlines()[-1])


def _repeat(here: Path, other: Path, log: Path, jobs: int, n: int) -> None:
    """Alternate fresh-process runs of this checkout and ``other``; print the robust ratios."""
    import statistics

    mine, theirs = [], []
    for i in range(n):
        mine.append(_run_other(here, log, jobs))
        theirs.append(_run_other(other, log, jobs))
        print(f"  pair {i + 1}: this checkout {mine[-1]:.1f} s, baseline {theirs[-1]:.1f} s, "
              f"ratio {mine[-1] / theirs[-1]:.2f}")
    pairs = [a / b for a, b in zip(mine, theirs)]
    print(f"ratio of the fastest runs ({n} each, fresh processes): {min(mine) / min(theirs):.2f} "
          f"({min(mine):.1f} s / {min(theirs):.1f} s); median of the pairs {statistics.median(pairs):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--baseline", choices=("serial", "none"), default="serial")
    ap.add_argument("--log", type=Path, default=None)
    ap.add_argument("--compare-with", type=Path, default=None, metavar="CHECKOUT",
                    help="also time the same analysis with another logcheck checkout (e.g. a git worktree of an "
                         "earlier commit), in a child process, in this run, and print the ratio")
    ap.add_argument("--repeat", type=int, default=1, metavar="N",
                    help="with --compare-with: also time both checkouts N times more, alternating, each in a "
                         "fresh process, and print the ratio of the fastest runs and the median of the pairs "
                         "(a shared machine's speed drifts by 10-15 %% between runs)")
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}, load average: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory(prefix="bench_analyze_") as tmp:
        tmp = Path(tmp)
        log = args.log or simulated_log(tmp)
        r = run(log, args.jobs, tmp / "report")
        report(f"logcheck analyze --jobs {args.jobs}", r)
        # issue 14: under 10 s with --jobs 2, report included (an earlier issue asked for 20 s)
        print(f"  target: < 10 s with --jobs 2 on 2 cores -> ratio to target {r['total'] / 10.0:.2f}")
        if args.compare_with is not None:
            other = _run_other(args.compare_with, log, args.jobs)
            print(f"\nbaseline: {args.compare_with} (same log, --jobs {args.jobs}): total {other:.1f} s wall")
            print(f"ratio this checkout / baseline checkout: {r['total'] / other:.2f}")
            if args.repeat > 1:
                _repeat(Path(__file__).resolve().parents[1], args.compare_with, log, args.jobs, args.repeat)
        if args.baseline == "serial" and args.jobs != 1:
            b = run(log, 1, tmp / "report1")
            report("baseline: logcheck analyze --jobs 1 (serial, same run)", b)
            print(f"\nratio --jobs {args.jobs} / serial: {r['total'] / b['total']:.2f} "
                  f"(speed-up {b['total'] / r['total']:.2f}x)")


if __name__ == "__main__":
    main()
