"""Benchmark: logcheck's Rosenstein estimator against nolds 0.6.2 ``lyap_r``.

Run by hand (not a test)::

    .venv/bin/python benchmarks/bench_lyapunov.py            # full run (nolds needs ~7 GB at N = 20,000)
    .venv/bin/python benchmarks/bench_lyapunov.py --quick    # N = 5,000 and 100,000 only

Every case runs in its own subprocess; the figures are the compute time
(imports and data loading excluded) and the peak resident set size of that
process (``ru_maxrss``), together with the RSS before computing, so the
interpreter/import baseline is visible.

Matched settings (nolds vs logcheck, Lorenz 10/28/8/3, x component, dt = 0.01):
the same lag, embedding dimension and Theiler window (logcheck's automatic
choices on the N = 20,000 series), the same trajectory length (301 steps) and
fit window (k = 80..300), a least-squares line (nolds ``fit="poly"``).
logcheck runs the public :func:`logcheck.lyapunov.estimate_lle` with those
overrides and nolds' fixed pair set (``fixed_pairs=True``: only vectors that
can be followed for the whole trajectory), no surrogates and no sensitivity
runs, but with its 200-replicate block bootstrap; the estimate with
logcheck's default pair set is printed as well.  The large-N cases (100,000 and 1,000,000) run logcheck
alone with automatic parameters (lag, m, Theiler window, horizon, fit window)
and the bootstrap; above :data:`logcheck.lyapunov.estimate.MAX_REF`
embedded vectors every s-th vector is a reference point (all stay neighbour
candidates).

Requires ``pip install nolds==0.6.2`` (the ``bench`` extra) for the nolds cases.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DT = 0.01
TRAJ_LEN = 301
FIT = (80, 300)
REF = 0.9056


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _current_rss_mb() -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def run_case(args) -> None:
    """Child process: one estimate, printed as one JSON line."""
    import numpy as np

    x = np.load(args.data, mmap_mode="r")[: args.n].copy()
    out = {"tool": args.tool, "n": args.n}
    if args.tool == "nolds":
        import warnings

        import nolds

        base = _current_rss_mb()
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lam = nolds.lyap_r(x, emb_dim=args.m, lag=args.lag, min_tsep=args.theiler, tau=DT,
                               trajectory_len=TRAJ_LEN, fit="poly", fit_offset=FIT[0])
        out["time_s"] = time.perf_counter() - t0
        out["lambda"] = float(lam)
    else:
        sys.path.insert(0, str(ROOT))
        from logcheck.lyapunov import estimate_lle
        import scipy.spatial  # noqa: F401  (import cost outside the timing)

        base = _current_rss_mb()
        t0 = time.perf_counter()
        matched = dict(lag=args.lag, m=args.m, theiler=args.theiler, fit_range=(FIT[0] * DT, FIT[1] * DT),
                       max_horizon=TRAJ_LEN - 1, n_surrogates=0, sensitivity=False, n_boot=200,
                       max_ref=None)  # every vector a reference, as nolds (no dense stride)
        if args.tool == "logcheck-matched":
            e = estimate_lle(x, DT, fixed_pairs=True, **matched)
        else:
            e = estimate_lle(x, DT, n_surrogates=0, sensitivity=False, n_boot=200)
        out["time_s"] = time.perf_counter() - t0
        out["peak_rss_mb"] = _rss_mb()
        if args.tool == "logcheck-matched":
            # logcheck's default pair set (every vector, pairs drop out at the end), not timed
            out["lambda_all_pairs"] = estimate_lle(x, DT, **matched).lambda_max
        out["lambda"] = e.lambda_max
        out["ci"] = [e.ci_low, e.ci_high]
        out["settings"] = {"lag": e.lag, "m": e.embedding_dimension, "theiler": e.theiler_window,
                           "fit_range": e.fit_range, "horizon": e.parameters["horizon"],
                           "ref_stride": e.parameters["ref_stride"]}
    out["rss_before_mb"] = base
    out.setdefault("peak_rss_mb", _rss_mb())
    print(json.dumps(out))


def _spawn(tool, n, data, lag, m, theiler):
    cmd = [sys.executable, __file__, "--case", "--tool", tool, "--n", str(n), "--data", str(data),
           "--lag", str(lag), "--m", str(m), "--theiler", str(theiler)]
    env = dict(os.environ, OMP_NUM_THREADS="2", OPENBLAS_NUM_THREADS="2")
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        return {"tool": tool, "n": n, "error": (p.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--tool", default="logcheck")
    ap.add_argument("--n", type=int, default=0)
    ap.add_argument("--data", default="")
    ap.add_argument("--lag", type=int, default=0)
    ap.add_argument("--m", type=int, default=0)
    ap.add_argument("--theiler", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="N = 5,000 (both tools) and 100,000 only")
    ap.add_argument("--no-nolds", action="store_true", help="skip the nolds cases")
    args = ap.parse_args()
    if args.case:
        run_case(args)
        return

    sys.path.insert(0, str(ROOT))
    import numpy as np

    from logcheck.lyapunov import embedding as E
    from logcheck.lyapunov import systems as S

    small = [5000] if args.quick else [5000, 20000]
    large = [100_000] if args.quick else [100_000, 1_000_000]
    n_max = max(small + large)
    print(f"generating Lorenz x, {n_max} samples at dt = {DT} ...", flush=True)
    t0 = time.perf_counter()
    x = S.lorenz(n_max, dt=DT, rtol=1e-7, atol=1e-7)[:, 0]
    print(f"  {time.perf_counter() - t0:.1f} s", flush=True)
    ref_series = x[:20000]
    lag, _ = E.auto_lag(ref_series)
    theiler = E.theiler_window(ref_series)
    m, _ = E.auto_dimension(ref_series, lag, theiler=theiler)
    print(f"matched settings: lag={lag} m={m} theiler={theiler} trajectory_len={TRAJ_LEN} fit k={FIT[0]}..{FIT[1]}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "lorenz_x.npy"
        np.save(data, x)
        rows = []
        for n in small:
            lc = _spawn("logcheck-matched", n, data, lag, m, theiler)
            nd = None if args.no_nolds else _spawn("nolds", n, data, lag, m, theiler)
            rows.append((n, lc, nd))
        big = [(n, _spawn("logcheck", n, data, lag, m, theiler)) for n in large]

    print()
    print("Matched settings: logcheck.estimate_lle (with 200 bootstrap reps) vs nolds.lyap_r")
    hdr = f"{'N':>9} | {'logcheck s':>10} {'peak MB':>8} {'lambda':>8} | {'nolds s':>8} {'peak MB':>8} {'lambda':>8} | {'speedup':>7} {'mem ratio':>9} {'est diff':>8}"
    print(hdr)
    print("-" * len(hdr))
    for n, lc, nd in rows:
        if "error" in lc:
            print(f"{n:>9} | logcheck failed: {lc['error']}")
            continue
        line = f"{n:>9} | {lc['time_s']:>10.3f} {lc['peak_rss_mb']:>8.0f} {lc['lambda']:>8.4f} | "
        if nd is None or "error" in nd:
            line += f"{'n/a':>8} {'':>8} {'':>8} | " + ("(nolds skipped)" if nd is None else f"nolds failed: {nd['error']}")
        else:
            sp = nd["time_s"] / lc["time_s"]
            mem = nd["peak_rss_mb"] / lc["peak_rss_mb"]
            diff = 100 * (lc["lambda"] / nd["lambda"] - 1)
            line += f"{nd['time_s']:>8.2f} {nd['peak_rss_mb']:>8.0f} {nd['lambda']:>8.4f} | {sp:>6.1f}x {mem:>8.1f}x {diff:>+7.2f}%"
        print(line)
        if nd is not None and "error" not in nd and "lambda_all_pairs" in lc:
            print(f"{'':>9}   (logcheck's default pair set gives {lc['lambda_all_pairs']:.4f}, "
                  f"{100 * (lc['lambda_all_pairs'] / nd['lambda'] - 1):+.2f}% vs nolds)")
    print()
    print("logcheck alone, automatic parameters (lag, m, Theiler window, horizon, fit window) + bootstrap")
    print(f"{'N':>9} | {'time s':>7} {'RSS before':>10} {'peak MB':>8} {'lambda':>8} {'err vs 0.9056':>13} | settings")
    for n, r in big:
        if "error" in r:
            print(f"{n:>9} | failed: {r['error']}")
            continue
        print(f"{n:>9} | {r['time_s']:>7.2f} {r['rss_before_mb']:>10.0f} {r['peak_rss_mb']:>8.0f} {r['lambda']:>8.4f} "
              f"{100 * (r['lambda'] / REF - 1):>+12.1f}% | {r['settings']}")
    if len(big) == 2 and all("error" not in r for _, r in big):
        (n1, a), (n2, b) = big
        print(f"scaling {n1} -> {n2}: time x{b['time_s'] / a['time_s']:.1f}, "
              f"peak memory above baseline x{(b['peak_rss_mb'] - b['rss_before_mb']) / max(a['peak_rss_mb'] - a['rss_before_mb'], 1e-9):.1f} "
              f"(N x{n2 / n1:.0f})")
    print(f"cores: {os.cpu_count()}, load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
