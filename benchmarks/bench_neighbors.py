"""Benchmark: the exact Theiler-excluded neighbour search, the k-d tree search against the blocked one.

Run by hand (not a test)::

    .venv/bin/python benchmarks/bench_neighbors.py [--repeat 5] [--grid] [--model-grid]

Both searches run in this process on the same inputs, alternating, and the
figure is the smallest CPU time (user + sys) of ``--repeat`` runs; the
answers are compared (indices and distances bit for bit).  The cases are the
call sizes of ``logcheck analyze sample_logs/sim_d092_s1.bin`` (the 50 Hz
attitude channels of a hover, delay vectors of ``m = 6``): the pooled local
estimator's search over 700 and 1,170 points (Theiler window 28-34, lag 6),
and the Rosenstein curve's over 700-1,150 vectors (w = 54-60, lag 12) and
3,500 vectors (w = 145, lag 41; 2,800 references of 5,600 for the
surrogates).  The series is the roll angle of that log's hover.  ``--grid`` times a grid of
sizes on the sample log's roll.  ``--model-grid`` times both searches on the hover of the
simulated 10-minute log of ``bench_analyze.py`` (made once in a temporary folder): 50 Hz roll,
pitch and yaw, 10 Hz x and z, m = 2-6, 1,000-12,000 vectors, and prints for each case what
:func:`logcheck.lyapunov.neighbors.blocked_pays` chooses and what the choice costs against the
faster search (the measurements behind its cost model).

2026-12-18, ``--model-grid`` (2-core machine, quiet, 105 cases): the cost model picks the faster
search in 95 and costs 1.01x the faster searches' time (at worst 1.37x); the rule before (fitted on
m = 6 alone) cost 2.27x, at worst 22x (at m = 2 it chose the blocked search where the tree takes
1.5-2.5 microseconds per reference).  With the 36 searches of 1,000-4,000 references among 20,000
vectors added (m = 4-7, as for surrogates and sensitivity variants): 123 of 141, 1.02x (before:
1.91x, at worst 21x).  A term for the tree's fixed cost shared by fewer references
(``(0.2 n + 1000) (1 / nref - 1 / n)`` microseconds) made those 36 cases 1.002x instead of 1.023x,
but the hover's roll, pitch and yaw estimates were no faster with it (1.88-1.95 s against
1.87-2.16 s, 1.59-1.60 against 1.57-1.63, 1.68-1.70 against 1.56-1.61), so it was left out.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


_ROLL = None


def series(n: int, seed: int) -> np.ndarray:
    """``n`` samples of the 50 Hz roll angle (rad) of ``sample_logs/sim_d092_s1.bin``, from a seed-dependent start.

    The log stores centidegrees, so the values are quantised (exact distance ties occur).
    """
    global _ROLL
    if _ROLL is None:
        from logcheck.logs import read_flight

        f = read_flight(Path(__file__).resolve().parents[1] / "sample_logs" / "sim_d092_s1.bin")
        a = f.attitude
        t = a.index.to_numpy()
        hover = (t > t[0] + 0.2 * (t[-1] - t[0])) & (t < t[0] + 0.9 * (t[-1] - t[0]))
        _ROLL = a["roll_rad"].to_numpy()[hover].astype(np.float64)
    start = (seed * 997) % max(1, _ROLL.size - n)
    x = _ROLL[start : start + n]
    if x.size < n:
        raise SystemExit(f"the sample log's hover has {_ROLL.size} samples, {n} asked for")
    return x - x.mean()


def embed(x: np.ndarray, m: int, lag: int) -> np.ndarray:
    n = x.size - (m - 1) * lag
    return np.column_stack([x[c * lag : c * lag + n] for c in range(m)])


def cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def timed(f, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = cpu()
        out = f()
        best = min(best, cpu() - t0)
    return best, out


def plain_case(n, m, lag, w, nref=None, ncand=None, seed=0):
    from logcheck.lyapunov import neighbors as N

    Y = np.ascontiguousarray(embed(series(n + (m - 1) * lag, seed), m, lag))
    ref = np.arange(n) if nref is None else np.unique(np.linspace(0, n - 1, nref).round().astype(np.int64))
    nc = n if ncand is None else ncand
    old = lambda: N._tree_search(Y, ref, nc, w, 2.0, 1, True, None, None)  # noqa: E731
    new = lambda: N.nearest_neighbors(Y, w, ref=ref, candidates=nc, workers=1)  # noqa: E731
    return old, new


def pooled_case(sizes, m, lag, w, ks, seed=0):
    from logcheck.lyapunov import neighbors as N
    from logcheck.lyapunov import pooled as PL

    segs = [series(s, seed + i) for i, s in enumerate(sizes)]
    Y, seg, loc, rem = PL._embed_all(segs, m, lag)
    eligible = np.flatnonzero(rem >= ks)
    pos = N.padded_positions(seg, w)
    old = lambda: N.padded_search(Y, pos, eligible, w, 1, eligible)  # noqa: E731
    new = lambda: PL._neighbours(Y, seg, loc, eligible, w, 1)  # noqa: E731
    return old, new, eligible.size


def run(label, old, new, repeat):
    t_old, a = timed(old, 1)
    t_new, b = timed(new, 1)
    for _ in range(repeat - 1):  # alternate, keep the minima
        t_old = min(t_old, timed(old, 1)[0])
        t_new = min(t_new, timed(new, 1)[0])
    same = all(np.array_equal(x, y) for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)))
    print(f"{label:52s} tree {1e3 * t_old:8.1f} ms   blocked {1e3 * t_new:8.1f} ms   "
          f"speed-up {t_old / max(t_new, 1e-9):5.2f}   identical: {same}")
    return t_old, t_new, same


def model_grid(repeat: int) -> None:
    """Both searches on the hover of the simulated 10-minute log, and what ``blocked_pays`` chooses."""
    import tempfile

    from logcheck.logs import read_flight
    from logcheck.lyapunov import embedding as E
    from logcheck.lyapunov import neighbors as N

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_analyze import simulated_log

    folder = Path(tempfile.gettempdir()) / "logcheck-bench-analyze"
    folder.mkdir(exist_ok=True)
    f = read_flight(simulated_log(folder))
    chans = {}
    for table, cols in ((f.attitude, ("roll_rad", "pitch_rad", "yaw_rad")), (f.position, ("x_m", "z_m"))):
        t = table.index.to_numpy()
        hover = (t > t[0] + 0.1 * (t[-1] - t[0])) & (t < t[0] + 0.9 * (t[-1] - t[0]))
        for c in cols:
            chans[c] = table[c].to_numpy()[hover].astype(np.float64)
    worst = {"rule": 1.0, "before": 1.0}
    tot = {"rule": 0.0, "before": 0.0, "faster": 0.0, "cases": 0, "right": 0}

    def before(n, d, w):  # the rule of blocked_pays until 2026-12-18 (fitted on m = 6 alone)
        return 1.8 + 0.0018 * n * (d + 1) / 7.0 < 2.5 + 0.085 * min(int(w), 400)

    print(f"{'channel':10s} {'m':>2s} {'n':>6s} {'refs':>5s} {'w':>4s}   tree   blocked  (us per reference)  choice  cost/faster"
          "  (rule before)")
    for name, x in chans.items():
        lag, _ = E.auto_lag(x)
        w = E.theiler_window(x)
        # every vector a reference (m = 2-6), and a surrogate's few references among many candidates (50 Hz only)
        sizes = [(m, n, n) for m in (2, 3, 4, 5, 6) for n in (1000, 2000, 4000, 8000, 12000)]
        if x.size > 20000:
            sizes += [(m, 20000, nref) for m in (4, 5, 6, 7) for nref in (1000, 2000, 4000)]
        for m, n, nref in sizes:
            if n + (m - 1) * lag > x.size:
                continue
            Y = np.ascontiguousarray(embed(x[: n + (m - 1) * lag] - x.mean(), m, lag))
            ref = np.unique(np.linspace(0, n - 1, nref).round().astype(np.int64))
            tree = lambda: N._tree_search(Y, ref, n, w, 2.0, 1, True, None, None)  # noqa: E731
            blocked = lambda: N._blocked_search(Y, ref, n, w, 1, True, None)  # noqa: E731
            t_t, a = timed(tree, repeat)
            t_b, b = timed(blocked, repeat)
            n_per = ref.size
            if not (np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])):
                raise SystemExit(f"{name} m={m} n={n}: the searches disagree")
            pays, was = N.blocked_pays(n, m, w), before(n, m, w)
            cost = (t_b if pays else t_t) / min(t_t, t_b)
            cost0 = (t_b if was else t_t) / min(t_t, t_b)
            worst["rule"], worst["before"] = max(worst["rule"], cost), max(worst["before"], cost0)
            tot["rule"] += t_b if pays else t_t
            tot["before"] += t_b if was else t_t
            tot["faster"] += min(t_t, t_b)
            tot["cases"] += 1
            tot["right"] += cost == 1.0
            print(f"{name:10s} {m:2d} {n:6d} {n_per:5d} {w:4d} {1e6 * t_t / n_per:7.1f} {1e6 * t_b / n_per:7.1f}"
                  f"                      {'blocked' if pays else 'tree':7s} {cost:5.2f}        {cost0:5.2f}")
    print(f"{tot['cases']} cases: blocked_pays picks the faster search in {tot['right']}, at worst "
          f"{worst['rule']:.2f}x the faster; all cases {tot['rule'] / tot['faster']:.2f}x the faster searches' time "
          f"(the rule before: at worst {worst['before']:.2f}x, all cases {tot['before'] / tot['faster']:.2f}x)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--grid", action="store_true")
    ap.add_argument("--model-grid", action="store_true",
                    help="only the grid behind blocked_pays' cost model (the 10-minute log's hover)")
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}, load average: {', '.join(f'{x:.1f}' for x in os.getloadavg())}; "
          f"CPU time, minimum of {args.repeat} alternating runs")
    if args.model_grid:
        model_grid(max(1, args.repeat // 2))
        return
    rows = []
    old, new, ne = pooled_case([693 + 30], 6, 6, 28, 27)
    rows.append(run(f"pooled, {ne} eligible, w = 28", old, new, args.repeat))
    old, new, ne = pooled_case([1172 + 30], 6, 6, 34, 27, seed=10)
    rows.append(run(f"pooled, {ne} eligible, w = 34", old, new, args.repeat))
    old, new, ne = pooled_case([300, 420, 250, 330], 6, 6, 34, 27, seed=20)
    rows.append(run(f"pooled, {ne} eligible of 4 segments, w = 34", old, new, args.repeat))
    old, new = plain_case(700, 6, 12, 54, seed=4)
    rows.append(run("Rosenstein, 700 vectors, w = 54", old, new, args.repeat))
    old, new = plain_case(1150, 6, 13, 60, seed=5)
    rows.append(run("Rosenstein, 1,150 vectors, w = 60", old, new, args.repeat))
    old, new = plain_case(3450, 6, 41, 145)
    rows.append(run("Rosenstein, 3,450 vectors, w = 145", old, new, args.repeat))
    old, new = plain_case(5600, 6, 41, 145, nref=2800, ncand=5500, seed=3)
    rows.append(run("Rosenstein, 5,600 vectors, 2,800 references, w = 145", old, new, args.repeat))
    if args.grid:
        for n in (500, 1000, 2000, 4000, 8000, 16000):
            for w in (10, 40, 150):
                if n < 4 * w + 10:
                    continue
                old, new = plain_case(n, 6, max(1, w // 4), w, seed=n + w)
                run(f"grid n = {n}, w = {w}", old, new, max(2, args.repeat // 2))
    print(f"total: tree {sum(r[0] for r in rows):.3f} s, blocked {sum(r[1] for r in rows):.3f} s, "
          f"all identical: {all(r[2] for r in rows)}")


if __name__ == "__main__":
    main()
