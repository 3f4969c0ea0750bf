"""Benchmark: ``estimate_lle`` on a catalogue of chaotic flows, clean and noisy, against Benettin/QR truths.

Run by hand (not a test)::

    .venv/bin/python benchmarks/bench_catalogue.py                 # the default subset (~30 flows)
    .venv/bin/python benchmarks/bench_catalogue.py --all --jobs 2  # every dysts flow (truths cached for all
        # 129 since 2026-12-18: about 6 minutes of estimation per method on 2 cores; 100 are scored)
    .venv/bin/python benchmarks/bench_catalogue.py --systems Lorenz,Rossler --n 5000 --noise 0,0.05
    .venv/bin/python benchmarks/bench_catalogue.py --truths-only   # (re)compute missing truths and stop
    .venv/bin/python benchmarks/bench_catalogue.py --n 25000 --samples-per-period 150 --jobs 2
        # the sampling of a flight log's 50 Hz attitude: five times denser, the same periods as N = 5,000

Flows: the equations and parameters of the ``dysts`` package (in the ``bench`` extra).  dysts 0.96
requires ``gluonts``, whose requirements pull pandas back below 3; only the equations are used
here, so ``pip install --no-deps dysts==0.96`` is enough (and keeps pandas): the loader
(:func:`logcheck.lyapunov.catalogue.dysts_flows`) registers an empty stand-in for gluonts when it
is missing.  Nothing is downloaded at run time.  Without dysts the benchmark falls back to the
dozen flows written out in :mod:`logcheck.lyapunov.catalogue`.  Each flow is integrated
(LSODA, tolerance 1e-9) after 50 periods of transient and sampled at 30 points per dysts-tabulated
period (``--samples-per-period``); the first coordinate is observed.  ``--jobs N`` runs the systems
over N worker processes (the rows and the printed table are the same, in the same order).  Noise: Gaussian, white, of standard deviation 0, 5 or
10 % of the series' standard deviation (seeded).

Truths: the largest exponent by logcheck's own Benettin integration, cached in
``benchmarks/data/catalogue_truths.json`` and computed on demand for systems missing from it
(``--regenerate`` recomputes all asked for).  Default (``--truth-method ensemble``):
:func:`logcheck.lyapunov.catalogue.benettin_truth_ensemble`, 256 trajectories of 200 periods
integrated together (RK4 with a checked step, one tangent vector each, renormalised every
period), standard error from the trajectories' spread or from batch means, whichever is larger:
below 1 % for 23 of the default subset's 30 flows (2026-12-17; Shimizu-Morioka 3.1 %, Coullet
3.2 %, Moore-Spiegel 1.8 %, Hindmarsh-Rose 1.1 %, Sakarya 1.0 %, Pehlivan-Wei 5.8 %, Dequan Li no
usable value; 20-240 s each).  Where a
right-hand side takes no batch of states it falls back to ``--truth-method single``
(:func:`logcheck.lyapunov.catalogue.benettin_truth`: one DOP853 trajectory of
``--truth-periods`` periods, batch-means error; 1-4 % for most flows).  Systems whose truth is
not positive, or whose relative standard error exceeds ``--max-truth-se`` (default 5 %), are
listed but left out of the summary.  ``--max-truth-spread S`` also leaves out systems whose
ensemble trajectories disagree (the SD of their exponents above ``S`` of the truth): a second
attractor near the initial condition or transient chaos, where the cached truth need not be the
sampled series' (0.3 leaves out Coullet, Liu-Chen, Lorenz-84 and Pan-Xu-Zhou; see
:func:`logcheck.lyapunov.catalogue.benettin_truth_ensemble`).

Printed per case: the estimate, the truth, the relative error, the interval and whether it
covers the truth; then per (N, noise) cell: median |error|, share within 10 % and 20 %,
interval coverage (of the cases estimated) and share refused.  ``--out rows.json`` saves
every row, with the interval's parts.  ``--calibrate [LEVEL]`` (after a run, or with
``--rescore``) prints the interval scale that the split-conformal LEVEL quantile of the clean
cases gives (:func:`logcheck.lyapunov.calibration.calibrate_interval`) and the coverage per cell
at that scale, in-sample and leaving one flow out.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TRUTHS = ROOT / "benchmarks" / "data" / "catalogue_truths.json"

#: Default subset: the dozen of the tests plus eighteen more from other families
#: (hyperchaotic, multi-time-scale, small exponent, forced), chosen so that a full
#: run (two lengths, three noise levels) takes about half an hour on 2 cores.
SUBSET = [
    "Lorenz", "Rossler", "Chen", "Halvorsen", "Rucklidge", "SprottB", "SprottS", "GenesioTesi", "Arneodo",
    "ShimizuMorioka", "Thomas", "Duffing",
    "Chua", "Coullet", "Finance", "LuChen", "MooreSpiegel", "Sakarya", "SprottC", "SprottE", "SprottJ",
    "WangSun", "Laser", "RikitakeDynamo", "DequanLi", "HindmarshRose", "QiChen", "HyperLorenz", "Lorenz96",
    "PehlivanWei",
]


def _load_truths() -> dict:
    if TRUTHS.is_file():
        return json.loads(TRUTHS.read_text())
    return {"settings": {}, "systems": {}}


def _save_truths(d: dict) -> None:
    sys.path.insert(0, str(ROOT))
    from logcheck._atomic import atomic_write_text

    TRUTHS.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(TRUTHS, json.dumps(d, indent=1, sort_keys=True) + "\n")


def _flows(names):
    from logcheck.lyapunov import catalogue

    try:
        fl = catalogue.dysts_flows(names)
        source = "dysts"
    except ImportError as exc:
        print(f"# dysts not importable ({exc}); falling back to the dozen in logcheck.lyapunov.catalogue")
        fl = {n: f for n, f in catalogue.DOZEN.items() if names is None or n in names}
        source = "logcheck.lyapunov.catalogue"
    return fl, source


def _check_dozen(fl) -> None:
    """The dozen written out in the catalogue module must be the same equations as dysts'."""
    import numpy as np

    from logcheck.lyapunov import catalogue

    rng = np.random.default_rng(1)
    for name, f in catalogue.DOZEN.items():
        if name not in fl:
            continue
        for _ in range(3):
            x = np.asarray(f.ic) + rng.normal(size=len(f.ic))
            a = np.asarray(f.rhs(0.3, x), float)
            b = np.asarray(fl[name].rhs(0.3, x), float)
            if not np.allclose(a, b, rtol=1e-3, atol=1e-6):
                print(f"# WARNING: {name}: catalogue equations differ from dysts' ({a} vs {b})")
                break


def _truth(flow, periods, wall_limit, method="ensemble", start="perturbed"):
    from logcheck.lyapunov.catalogue import benettin_truth, benettin_truth_ensemble

    if method == "ensemble":
        tr = benettin_truth_ensemble(flow, max_seconds=wall_limit, start=start)
        if tr is not None:
            return tr
    return benettin_truth(flow, periods=periods, max_seconds=wall_limit)


def _estimate(x, dt, seed, n_boot, method="rosenstein"):
    """``(estimate, seconds)``: ``estimate_lle`` at automatic settings, or Wolf's consensus at its choices."""
    from logcheck.lyapunov import estimate_lle
    from logcheck.lyapunov.wolf import wolf_estimate

    t0 = time.perf_counter()
    if method == "wolf":
        est = wolf_estimate(x, dt)
    else:
        est = estimate_lle(x, dt, n_surrogates=0, n_boot=n_boot, seed=seed, workers=1)
    return est, time.perf_counter() - t0


def _summary(rows, label):
    import numpy as np

    print(f"\n## summary {label}")
    print(f"{'N':>6} {'noise':>5} {'cases':>5} {'median|err|':>11} {'<=10%':>6} {'<=20%':>6} {'coverage':>8} {'refused':>7}")
    cells = sorted({(r["n"], r["noise"]) for r in rows})
    out = []
    for n, nz in cells:
        rr = [r for r in rows if r["n"] == n and r["noise"] == nz and r["scored"]]
        if not rr:
            continue
        ok = [r for r in rr if r["lambda"] is not None]
        err = np.array([abs(r["rel_error"]) for r in ok])
        cov = [r["covers"] for r in ok if r["covers"] is not None]
        med = float(np.median(err)) if err.size else math.nan
        w10 = float(np.mean(err <= 0.10)) if err.size else math.nan
        w20 = float(np.mean(err <= 0.20)) if err.size else math.nan
        covr = float(np.mean(cov)) if cov else math.nan
        refused = 1.0 - len(ok) / len(rr)
        print(f"{n:>6} {nz:>5.2f} {len(rr):>5} {100 * med:>10.1f}% {100 * w10:>5.0f}% {100 * w20:>5.0f}% "
              f"{100 * covr:>7.0f}% {100 * refused:>6.0f}%")
        out.append({"n": n, "noise": nz, "cases": len(rr), "median_abs_error": med, "within_10": w10,
                    "within_20": w20, "coverage": covr, "refused": refused})
    return out


def _truth_spread(tr: dict) -> float | None:
    """Spread of an ensemble truth's trajectories relative to it (SD of their exponents / |lambda|), or None."""
    se, n, lam = tr.get("se_trajectories"), tr.get("n_traj"), tr.get("lambda")
    if not (se and n and lam):
        return None
    return float(se) * math.sqrt(float(n)) / abs(float(lam))


def _scored(tr: dict, max_se: float, max_spread: float | None = None) -> bool:
    """Whether a system's cached truth is good enough to score against."""
    truth = tr.get("lambda")
    rse = tr.get("rel_stderr")
    if truth is None or not truth > 0 or rse is None or not math.isfinite(rse) or rse > max_se:
        return False
    spread = _truth_spread(tr)
    return not (max_spread is not None and spread is not None and spread > max_spread)


def _rescore(paths, max_se, label, max_spread=None) -> list:
    """Summarise saved rows (merged) against the cached truths; return the rows, scored."""
    truths = _load_truths()["systems"]
    rows = []
    for p in paths:
        rows.extend(json.loads(Path(p).read_text())["rows"])
    for r in rows:
        tr = truths.get(r["system"], {})
        truth = tr.get("lambda")
        r["truth"] = truth
        r["scored"] = _scored(tr, max_se, max_spread)
        lam = r["lambda"]
        r["rel_error"] = (lam / truth - 1.0) if (lam is not None and truth) else None
        lo, hi = r["ci"]
        r["covers"] = bool(lo <= truth <= hi) if (lam is not None and truth is not None and lo is not None
                                                   and math.isfinite(lo)) else None
    systems = sorted({r["system"] for r in rows if r["scored"]})
    print(f"# {len(rows)} rows from {len(paths)} file(s); scored systems ({len(systems)}): {', '.join(systems)}")
    _summary(rows, label)
    ft = [r for r in rows if r["scored"] and r["lambda"] is not None and r["rel_error"] is not None]
    warned = [r for r in ft if any("finite-time" in w for w in r.get("warnings", []))]
    if warned:
        import numpy as np

        print(f"# finite-time warning on {len(warned)} of {len(ft)} estimates: median |error| "
              f"{100 * np.median([abs(r['rel_error']) for r in warned]):.0f}% with it, "
              f"{100 * np.median([abs(r['rel_error']) for r in ft if r not in warned]):.0f}% without")
    return rows


def _calibrate(rows, level) -> None:
    """Print the interval scale calibrated on the scored rows, and the coverage it gives."""
    from logcheck.lyapunov.calibration import calibrate_interval
    from logcheck.lyapunov.estimate import INTERVAL_SCALE

    use = [r for r in rows if r["scored"] and r["lambda"] is not None]
    missing = [r for r in use if not r.get("interval") or "variant_range" not in r["interval"]]
    if missing:
        print(f"# --calibrate: {len(missing)} rows carry no interval parts (rows saved before 2026-12-18); "
              "run the benchmark again")
        return
    for cellwise in (False, True):
        cal = calibrate_interval(use, level, cellwise=cellwise)
        how = "per N of the clean cases, the largest" if cellwise else f"over {cal.n_calibration} clean cases"
        print(f"\n## interval calibration: {100 * level:.0f} % split-conformal quantile {how} -> scale "
              f"{cal.scale:.3f} (estimate.INTERVAL_SCALE is {INTERVAL_SCALE})")
        print(f"{'N':>6} {'noise':>5} {'in-sample':>9} {'one flow left out':>17}")
        for (n, nz), v in cal.coverage.items():
            print(f"{n:>6} {nz:>5.2f} {100 * v:>8.0f}% {100 * cal.coverage_loso[(n, nz)]:>16.0f}%")


def _system_cases(work, flows=None):
    """Every (N, noise) case of one system: ``(printed lines, rows)``; top-level for worker processes."""
    import numpy as np

    from logcheck.lyapunov import catalogue

    name, tr, ns, noises, spp, boot, max_se, max_spread, method = work
    f = (flows if flows is not None else _flows([name])[0])[name]
    truth = tr.get("lambda")
    scored = _scored(tr, max_se, max_spread)
    lines, rows = [], []
    try:
        states, dt = catalogue.sample(f, max(ns), samples_per_period=spp)
    except Exception as exc:
        return [f"{name:<16} integration failed: {exc}"], []
    if not np.all(np.isfinite(states)):
        return [f"{name:<16} integration diverged"], []
    for n in ns:
        clean = states[:n, 0]
        for nz in noises:
            seed = zlib.crc32(f"{name}/{n}/{nz}".encode())
            x = catalogue.add_noise(clean, nz, seed=seed) if nz > 0 else clean
            est, el = _estimate(x, dt, seed=0, n_boot=boot, method=method)
            lam = est.lambda_max if est.ok else None
            warns = list(getattr(est, "warnings", []))  # (a WolfEstimate has none)
            err = (lam / truth - 1.0) if (lam is not None and truth) else None
            covers = (bool(est.ci_low <= truth <= est.ci_high) if lam is not None and truth is not None
                      and math.isfinite(est.ci_low) else None)
            row = {"system": name, "n": n, "noise": nz, "dt": dt, "lambda": lam, "truth": truth,
                   "rel_error": err, "ci": [est.ci_low, est.ci_high], "covers": covers, "reason": est.reason,
                   "warnings": warns, "seconds": el, "scored": scored,
                   "lag": est.lag, "m": est.embedding_dimension, "samples_per_period": spp,
                   "interval": est.parameters.get("interval") if lam is not None else None, "method": method}
            if method == "wolf":
                row["run_exponents"] = list(est.run_exponents)
                row["rosenstein"] = est.rosenstein if math.isfinite(est.rosenstein) else None
            rows.append(row)
            note = est.reason or ""
            if not scored:
                note = "(truth not scored) " + note
            if any("finite-time" in w for w in warns):
                note += " [finite-time warning]"
            es = f"{lam:10.4g}" if lam is not None else f"{'-':>10}"
            ers = f"{100 * err:+6.1f}%" if err is not None else f"{'-':>7}"
            ci = f"[{est.ci_low:8.4g},{est.ci_high:8.4g}]" if lam is not None else f"{'-':>21}"
            cv = {True: "yes", False: "no", None: "-"}[covers]
            lines.append(f"{name:<16} {n:>6} {nz:>5.2f} {es} {truth if truth is not None else math.nan:9.4g} {ers} "
                         f"{ci:>21} {cv:>6} {el:5.1f}  {note[:60]}")
    return lines, rows


def _floor(names, ns, spp, max_se, max_spread) -> None:
    """The statistical floor: how far an exponent measured over the series' span can be from the truth.

    Even the exponent of the observed orbit segment itself (Benettin along it, with the exact
    equations) differs from the infinite-time truth by that segment's finite-time fluctuation.
    Its relative SD over a span of ``S`` periods is taken from the cached ensemble truth: the SD of
    its trajectories' exponents over ``P`` periods, times ``sqrt(P / S)`` (the fluctuation of a time
    average decorrelates within a few periods).  The expected median |error| over the flows of an
    estimator with no error of its own is then found by drawing one normal error per flow
    (2,000 draws, seeded).
    """
    import numpy as np

    systems = _load_truths()["systems"]
    picked = [(n, systems[n]) for n in names if n in systems and _scored(systems[n], max_se, max_spread)]
    rng = np.random.default_rng(20261218)
    print(f"{'system':<16}" + "".join(f"{f'rel SD, N = {n:,}':>20}" for n in ns))
    sds = {n: [] for n in ns}
    for name, tr in picked:
        spread = _truth_spread(tr)
        if spread is None:
            continue
        line = f"{name:<16}"
        for n in ns:
            sd = spread * math.sqrt(float(tr["periods"]) / (n / spp))
            sds[n].append(sd)
            line += f"{100 * sd:19.1f}%"
        print(line)
    for n in ns:
        sd = np.asarray(sds[n])
        draws = np.median(np.abs(rng.standard_normal((2000, sd.size)) * sd), axis=1)
        print(f"N = {n:,} ({n / spp:.0f} periods, {sd.size} flows): median relative SD {100 * np.median(sd):.1f} %, "
              f"expected median |error| with no error of the method's own {100 * draws.mean():.1f} % "
              f"(90 % of draws within {100 * np.quantile(draws, 0.05):.1f}-{100 * np.quantile(draws, 0.95):.1f} %)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--systems", help="comma-separated flow names (default: the built-in subset)")
    ap.add_argument("--all", action="store_true", help="every dysts flow")
    ap.add_argument("--n", default="5000,20000", help="series lengths (comma-separated)")
    ap.add_argument("--noise", default="0,0.05,0.1", help="noise levels as fractions of the std")
    ap.add_argument("--boot", type=int, default=100, help="bootstrap replicates")
    ap.add_argument("--samples-per-period", type=float, default=30.0, metavar="SPP",
                    help="sampling of the series, in points per tabulated period (default 30; flight logs' 50 Hz "
                         "attitude is about 150: pass --n 25000 for the periods of N = 5,000 at 30)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes, one system at a time each")
    ap.add_argument("--truth-periods", type=float, default=1000.0)
    ap.add_argument("--truth-seconds", type=float, default=60.0, help="compute-time cap per truth")
    ap.add_argument("--truth-method", choices=("ensemble", "single"), default="ensemble",
                    help="ensemble: 256 trajectories, 200 periods each, RK4 (falls back to single where the "
                         "right-hand side takes no batch); single: one DOP853 trajectory of --truth-periods")
    ap.add_argument("--truth-start", choices=("perturbed", "trajectory"), default="perturbed",
                    help="ensemble starts: a cloud around the initial condition, or states along the trajectory "
                         "the sampled series follows (for a flow with a second attractor near the initial "
                         "condition; see benettin_truth_ensemble)")
    ap.add_argument("--max-truth-se", type=float, default=0.05, help="relative truth SE above which a system is not scored")
    ap.add_argument("--max-truth-spread", type=float, default=None,
                    help="also leave out systems whose ensemble trajectories disagree: SD of their exponents "
                         "above this share of the truth (e.g. 0.3 leaves out Coullet, Liu-Chen, Lorenz-84, "
                         "Pan-Xu-Zhou: a second attractor or transient chaos); default: none left out")
    ap.add_argument("--regenerate", action="store_true", help="recompute the truths of the systems asked for")
    ap.add_argument("--truths-only", action="store_true")
    ap.add_argument("--out", help="write every row as JSON here")
    ap.add_argument("--label", default="", help="label printed with the summary")
    ap.add_argument("--rescore", nargs="+", metavar="ROWS.json",
                    help="no estimation: summarise saved rows (merged) against the cached truths")
    ap.add_argument("--calibrate", type=float, nargs="?", const=0.8, default=None, metavar="LEVEL",
                    help="with --rescore (or after a run): calibrate the interval's bias-allowance scale as the "
                         "split-conformal LEVEL quantile (default 0.8) over the scored clean cases, and print "
                         "the coverage it gives, in-sample and leaving one flow out")
    ap.add_argument("--method", choices=("rosenstein", "wolf"), default="rosenstein",
                    help="rosenstein: estimate_lle (the default estimator); wolf: Wolf's consensus at the same "
                         "automatic settings (logcheck.lyapunov.wolf.wolf_estimate)")
    ap.add_argument("--floor", action="store_true",
                    help="no estimation: the statistical floor of the median |error| (the finite-time fluctuation "
                         "of an exponent over the series' span, from the cached truths)")
    args = ap.parse_args(argv)

    if args.floor:
        names = args.systems.split(",") if args.systems else SUBSET
        _floor(names, [int(v) for v in args.n.split(",")], args.samples_per_period, args.max_truth_se,
               args.max_truth_spread)
        return 0
    if args.rescore:
        rows = _rescore(args.rescore, args.max_truth_se, args.label, args.max_truth_spread)
        if args.calibrate is not None:
            _calibrate(rows, args.calibrate)
        return 0

    from logcheck.lyapunov import catalogue

    names = None if args.all else (args.systems.split(",") if args.systems else SUBSET)
    fl, source = _flows(names)
    _check_dozen(fl)
    print(f"# flows from {source}: {len(fl)}; logcheck from {Path(catalogue.__file__).resolve().parents[2]}")
    truths = _load_truths()
    changed = False
    for name, f in fl.items():
        have = truths["systems"].get(name)
        if have is None or args.regenerate:
            t0 = time.perf_counter()
            try:
                truths["systems"][name] = _truth(f, args.truth_periods, args.truth_seconds, args.truth_method,
                                                 args.truth_start)
            except Exception as exc:  # an integrator failure on one system must not stop the catalogue
                truths["systems"][name] = {"lambda": None, "error": f"{type(exc).__name__}: {exc}"}
            tr = truths["systems"][name]
            print(f"# truth {name}: {tr.get('lambda')} +- {tr.get('stderr')} ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
            changed = True
            _save_truths(truths)
    if changed:
        truths["settings"] = {"periods": args.truth_periods, "reorth": "1 period", "source": source,
                              "method": args.truth_method}
        _save_truths(truths)
    if args.truths_only:
        return 0

    ns = [int(v) for v in args.n.split(",")]
    noises = [float(v) for v in args.noise.split(",")]
    rows = []
    print(f"\n{'system':<16} {'N':>6} {'noise':>5} {'estimate':>10} {'truth':>9} {'error':>7} "
          f"{'interval':>21} {'covers':>6} {'s':>5}  note")
    t_all = time.perf_counter()
    work = [(name, truths["systems"].get(name, {}), ns, noises, args.samples_per_period, args.boot,
             args.max_truth_se, args.max_truth_spread, args.method) for name in fl]
    if args.jobs > 1 and len(work) > 1:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
            results = pool.imap(_system_cases, work)  # in system order, as each finishes
            for lines, sys_rows in results:
                print("\n".join(lines), flush=True)
                rows.extend(sys_rows)
    else:
        for w in work:
            lines, sys_rows = _system_cases(w, flows=fl)
            print("\n".join(lines), flush=True)
            rows.extend(sys_rows)
    print(f"\n# estimation wall time {time.perf_counter() - t_all:.0f} s for {len(rows)} cases"
          f" ({args.samples_per_period:g} samples per period, {args.jobs} process(es))")
    unscored = sorted({r["system"] for r in rows if not r["scored"]})
    if unscored:
        why = f"truth <= 0 or its SE > {100 * args.max_truth_se:g} %"
        if args.max_truth_spread is not None:
            why += f", or its trajectories' spread > {100 * args.max_truth_spread:g} % of it"
        print(f"# not scored ({why}): {', '.join(unscored)}")
    summ = _summary(rows, args.label)
    if args.calibrate is not None:
        _calibrate(rows, args.calibrate)
    if args.out:
        from logcheck._atomic import atomic_write_text

        atomic_write_text(args.out, json.dumps({"rows": rows, "summary": summ, "label": args.label}, indent=1,
                                               default=float) + "\n")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
