"""Benchmark: ``logcheck compare`` with ``--jobs 2`` against ``--jobs 1``, and a cached re-run against a cold run.

All measured in the same run on the same logs (default: the simulated
``sample_logs/*.bin``, two cable densities), with a fresh temporary cache
directory:

1. cold, ``jobs=1``, no cache            (baseline)
2. cold, ``jobs=2``, writing the cache   -> speed-up of --jobs 2 = t1 / t2
3. warm, ``jobs=2``, every log cached    -> speed-up of the cache on a re-run = t2 / t3
4. one log added to a warm cache         -> t4 and the count analysed (every log: the shared choice moves;
                                             the per-phase estimates of the others come from the cache)

The comparisons of runs 1-3 must be identical (checked).  The model
prediction is off by default (it is per cable, not per log, and cached too);
``--model`` includes it.  ``--light`` uses analysis options without
surrogates and without per-estimate bootstrap (faster, for a quick look).

Usage::

    .venv/bin/python benchmarks/bench_compare.py [--logs 'sample_logs/*.bin'] [--n-logs 6] [--light] [--model]
                                                 [--repeat 2] [--dask]

Measured 2026-12-18 (default options, the four .bin samples of 0.92 and 1.84 g/cm3, load 1.7):
cold ``--jobs 1`` 67.4 s, ``--jobs 2`` 43.5 s (1.55x), all cached 0.24 s; Dask LocalCluster
1 worker 89.5 s, 2 workers 60.6 s (1.48x); all comparisons identical.
Later that day, after the float32 neighbour pre-selection, the pooled nulls drawn where they can
settle a cell, 2,000 surrogate references and one pool for the analyses and the cross-log work:
cold ``--jobs 1`` 55.9 s, ``--jobs 2`` 39.5 s (1.42x), all cached 0.26 s; Dask 1 worker 80.5 s,
2 workers 50.7 s (1.59x); all comparisons identical.  (The README's six-log command, report
included: 58.4-59.1 s cold, 3.0-3.1 s cached with the figure cache.)

Later still (pooled autocorrelation by FFT, one BLAS thread per pool worker, the direct search of a
k schedule's last references), the README's six-log command cold, report included, alternating with a
worktree of 5f3e727 in the same session: 47.0-59.6 s against 53.3-70.3 s in four pairs (ratios
0.79-0.96, median 0.87), identical comparisons.  Run 4 analyses every log again (the shared
estimator choice is an analysis option, chosen from all logs), but since the per-phase estimates are
kept one series at a time (logcheck/analysis/estimate_cache.py) only the added log's are computed:
the README's comparison with its sixth log added took 29.6 s against 41.6 s for the code before (paired, 0.71).

``--dask`` adds two cold runs on a ``distributed.LocalCluster`` (1 and 2 single-threaded worker
processes) and prints the speed-up of 2 workers over 1, the issue's Dask figure.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", default=str(ROOT / "sample_logs" / "*.bin"), help="glob of logs (truth sidecars give groups)")
    ap.add_argument("--n-logs", type=int, default=6, help="logs to use (spread over the densities found)")
    ap.add_argument("--light", action="store_true", help="no surrogates / per-estimate bootstrap in the analysis")
    ap.add_argument("--model", action="store_true", help="include the model prediction")
    ap.add_argument("--dask", action="store_true",
                    help="also cold runs on a Dask LocalCluster of 1 and of 2 worker processes (needs .[dask])")
    ap.add_argument("--repeat", type=int, default=1,
                    help="alternate the cold --jobs 1 / --jobs 2 runs this many times and keep the best of each "
                         "(on a shared machine other load distorts single runs)")
    args = ap.parse_args(argv)

    from logcheck.analysis import AnalysisOptions
    from logcheck.cache import ResultCache
    from logcheck.compare import Group, LogEntry, compare_groups, truth_density

    paths = sorted(Path(p) for p in glob.glob(args.logs))
    by: dict[str, list[Path]] = {}
    for p in paths:
        d = truth_density(p)
        by.setdefault("unknown" if d is None else f"{d:g}", []).append(p)
    if len(by) < 2:
        # no sidecars: split the logs in two arbitrary groups
        by = {"A": paths[0::2], "B": paths[1::2]}
    if "unknown" in by or len(by) > 2 and not all(k.replace(".", "").isdigit() for k in by):
        by = {"A": paths[0::2], "B": paths[1::2]}
    # the lightest and the heaviest cable, n_logs / 2 logs each
    keys = sorted(by, key=lambda k: float(k) if k.replace(".", "").isdigit() else 0.0)
    labels = [keys[0], keys[-1]]
    half = max(2, args.n_logs // 2)
    chosen = {lab: by[lab][:half] for lab in labels}
    if any(len(v) < 2 for v in chosen.values()):
        print("need at least two groups of two logs", file=sys.stderr)
        return 2

    def groups(drop_last: bool = False):
        out = []
        for lab, ps in chosen.items():
            dens = None if lab in ("A", "B", "unknown") else float(lab)
            use = ps[:-1] if drop_last and lab == labels[-1] else ps
            out.append(Group(lab, dens, "truth" if dens else "unknown", entries=[LogEntry(p, "bench") for p in use]))
        return out

    # Pin the code fingerprint for the benchmark's duration: in a checkout that is being edited the cache
    # key would otherwise change between runs (by design: changed code must not hit old entries).
    import logcheck.cache as lc

    pinned = lc.code_fingerprint()
    lc.code_fingerprint = lambda root=None: pinned

    opts = AnalysisOptions(model=False, n_surrogates=0, n_boot=0) if args.light else AnalysisOptions(model=False)
    n_total = sum(map(len, chosen.values()))
    print(f"logs: {n_total} ({', '.join(f'{k}: {len(v)}' for k, v in chosen.items())}); cores: {os.cpu_count()}; "
          f"analysis options: {'light' if args.light else 'default'}; model: {args.model}")

    def run(jobs, cache, grp=None, scheduler=None):
        t0 = time.perf_counter()
        res = compare_groups(grp or groups(), labels[0], opts, jobs=jobs, cache=cache, model=args.model,
                             n_boot=500, n_perm=500, scheduler=scheduler)
        return time.perf_counter() - t0, res.to_dict()

    def dask_run(n_workers):
        """A cold run on a fresh LocalCluster of ``n_workers`` single-threaded worker processes."""
        from distributed import Client, LocalCluster

        with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
                Client(lc) as client:
            return run(1, None, scheduler=client)

    with tempfile.TemporaryDirectory(prefix="bench-compare-") as tmp:
        t1 = t2 = float("inf")
        for k in range(max(1, args.repeat)):
            a, d1 = run(1, None)
            b, d2 = run(2, ResultCache(Path(tmp) / f"c1-{k}"))
            t1, t2 = min(t1, a), min(t2, b)
            if args.repeat > 1:
                print(f"   round {k + 1}: --jobs 1 {a:.2f} s, --jobs 2 {b:.2f} s")
        print(f"1. cold, --jobs 1, no cache      : {t1:8.2f} s  ({d1['run']['analysed']} analysed)")
        print(f"2. cold, --jobs 2, writing cache : {t2:8.2f} s  ({d2['run']['analysed']} analysed)")
        per = lambda d: ", ".join(f"{x['seconds']:.1f}" for x in d["run"]["logs"])  # noqa: E731
        print(f"   seconds per log, run 1: {per(d1)}; run 2: {per(d2)}")
        t3, d3 = run(2, ResultCache(Path(tmp) / f"c1-{max(1, args.repeat) - 1}"))
        print(f"3. re-run, all cached            : {t3:8.2f} s  ({d3['run']['cached']} cached, "
              f"{d3['run']['analysed']} analysed)")
        c2 = ResultCache(Path(tmp) / "c2")
        run(2, c2, groups(drop_last=True))
        t4, d4 = run(2, ResultCache(Path(tmp) / "c2"))
        print(f"4. one log added to a warm cache : {t4:8.2f} s  ({d4['run']['analysed']} analysed, "
              f"{d4['run']['cached']} cached)")
    dask_same = True
    if args.dask:
        t5, d5 = dask_run(1)
        t6, d6 = dask_run(2)
        print(f"5. cold, Dask LocalCluster, 1 worker  : {t5:8.2f} s")
        print(f"6. cold, Dask LocalCluster, 2 workers : {t6:8.2f} s")
        for d in (d5, d6):
            d.pop("run")
    for d in (d1, d2, d3):
        d.pop("run")
    same = d1 == d2 == d3
    if args.dask:
        dask_same = d5 == d1 and d6 == d1
    print(f"\nspeed-up of --jobs 2 over --jobs 1 : {t1 / t2:5.2f}x   (baseline: run 1)")
    print(f"speed-up of the cache on a re-run  : {t2 / t3:5.1f}x   (baseline: run 2, cold with --jobs 2)")
    print(f"adding one log costs               : {t4 / t2:5.2f} of a cold run")
    print(f"comparisons of runs 1-3 identical  : {same}")
    if args.dask:
        print(f"Dask: 2 workers over 1 worker       : {t5 / t6:5.2f}x   (baseline: run 5); over --jobs 1: {t1 / t6:5.2f}x")
        print(f"Dask comparisons identical to run 1 : {dask_same}")
    print(f"load average at the end            : {', '.join(f'{x:.1f}' for x in os.getloadavg())} "
          f"(the --jobs ratio needs idle cores)")
    return 0 if same and dask_same else 1


if __name__ == "__main__":
    sys.exit(main())
