"""Benchmark: the 12-state Lyapunov spectrum of a 10-minute hover log.

Run by hand (not a test)::

    .venv/bin/python benchmarks/bench_spectrum.py            # 600 s hover (about 6000 states at 10 Hz)
    .venv/bin/python benchmarks/bench_spectrum.py --quick    # 120 s

A simulated log (``logcheck simulate``'s model, default preset, 0.92 g/cm^3, a
20 m hover of 600 s) is written to a temporary ``.bin``, read back, and its
hover's 12-state series (x, y, z, vx, vy, vz, roll, pitch, yaw, p, q, r) built
as ``logcheck spectrum`` does.  Then, on that one series and with the same
neighbour count, step and Theiler window:

* baseline: the textbook loop, one KD-tree query, one ``numpy.linalg.lstsq``
  and one QR per reference point (what a direct transcription of Sano &
  Sawada 1985 does);
* logcheck: :func:`logcheck.lyapunov.statespace.statespace_spectrum`, timed
  twice: with the fixed choices (the like-for-like figure) and with its
  automatic choices and the 500-replicate bootstrap (what ``logcheck
  spectrum`` runs).

Printed: times, the ratio baseline / logcheck (same run), and the largest
difference between the two spectra (they compute the same numbers).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def make_log(hover_s: float, out: Path) -> Path:
    from logcheck.model.params import load_params
    from logcheck.sim.mission import load_mission, mission_from_dict
    from logcheck.sim.render import write_simulation
    from logcheck.sim.run import simulate

    doc = load_mission(name="hover").to_dict()
    doc = {k: v for k, v in doc.items() if k != "source" and v is not None}
    doc["hover"] = [{"altitude_m": 20.0, "duration_s": hover_s}]
    mission = mission_from_dict(doc, "bench")
    res = simulate(load_params(), mission, density_g_cm3=0.92, seed=7)
    path = out / "bench_hover.bin"
    write_simulation(res, path)
    return path


def baseline(X, dt, k, m, w):
    """Per-point loop: query, lstsq, QR."""
    from scipy.spatial import cKDTree

    mu, sd = X.mean(axis=0), X.std(axis=0)
    Z = (X - mu) / sd
    n, d = Z.shape
    valid = np.arange(n - m)
    tree = cKDTree(Z[valid])
    Q = np.eye(d)
    logs = np.zeros(d)
    count = 0
    for o in range(m):
        for i in range(o, n - m, m):
            _, idx = tree.query(Z[i], k=k + 2 * w + 1)
            idx = [j for j in np.atleast_1d(idx) if abs(j - i) > w][:k]
            if len(idx) < k:
                continue
            idx = np.asarray(idx)
            G = np.hstack([np.ones((k, 1)), Z[idx] - Z[i]])
            beta, *_ = np.linalg.lstsq(G, Z[idx + m], rcond=None)
            A = beta[1:].T
            Q, R = np.linalg.qr(A @ Q)
            s = np.sign(np.diag(R))
            Q = Q * s
            logs += np.log(np.abs(np.diag(R)))
            count += 1
    return np.sort(logs / count / (m * dt))[::-1]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    from logcheck.logs import read_flight
    from logcheck.lyapunov.statespace import statespace_spectrum
    from logcheck.phases import segment
    from logcheck.spectrum_log import state_segments

    hover_s = 120.0 if args.quick else 600.0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        path = make_log(hover_s, Path(tmp))
        t_sim = time.perf_counter() - t0
        flight = read_flight(path)
        seg = segment(flight)
        wins = [(p.start_s, p.end_s) for f in seg.flights for p in f.phases if p.phase == "hover"]
        segs, dt, used, _, _ = state_segments(flight, wins)
    X = max(segs, key=len)
    print(f"log: {hover_s:.0f} s hover simulated in {t_sim:.1f} s; hover series {X.shape[0]} x {X.shape[1]} "
          f"at dt = {dt:.3g} s ({', '.join(used)})")
    t0 = time.perf_counter()
    auto = statespace_spectrum(X, dt, n_boot=500)
    t_auto = time.perf_counter() - t0
    k, m, w = auto.neighbours, auto.step, auto.theiler
    t0 = time.perf_counter()
    fixed = statespace_spectrum(X, dt, neighbours=k, step=m, theiler=w, n_boot=0, max_reference=10 ** 6)
    t_fixed = time.perf_counter() - t0
    t0 = time.perf_counter()
    base = baseline(X, dt, k, m, w)
    t_base = time.perf_counter() - t0
    print(f"choices: neighbours {k}, step {m}, Theiler window {w}")
    print(f"baseline (per-point loop)          {t_base:8.2f} s")
    print(f"logcheck, same choices             {t_fixed:8.2f} s   ratio baseline/logcheck {t_base / t_fixed:6.1f}x")
    print(f"logcheck, automatic + 500 bootstrap {t_auto:7.2f} s")
    print(f"largest |difference| of the spectra: {np.max(np.abs(base - fixed.exponents)):.2e} 1/s")
    print("spectrum (1/s):", np.array2string(fixed.exponents, precision=3))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
