"""Benchmark: the tethered-UAV model's Lyapunov spectra (analytic Jacobian vs finite differences).

Measured in one run:

1. one full 12-exponent spectrum over 100 s of model time (f450-tethered,
   takeoff, 0.92 g/cm^3, ``method="spectrum"``) with the analytic closed-loop
   Jacobian (best of ``--repeat``);
2. the same spectrum with a central finite-difference Jacobian (24 extra
   right-hand-side evaluations per Jacobian): the baseline; the ratio is printed;
3. the whole 3 phases x 3 densities table, serially and with ``--jobs`` worker
   processes.

Targets (issue 5): < 0.5 s per spectrum and < 5 s for the table on 2 cores.

Usage::

    .venv/bin/python benchmarks/bench_model.py [--repeat 3] [--jobs 2] [--preset f450-tethered]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _cpu():
    """CPU seconds of this process and its reaped children (worker processes)."""
    import resource

    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _best(fn, repeat):
    """(best wall time, CPU time of that run, result)."""
    best, cpu_best, out = None, None, None
    for _ in range(repeat):
        c0 = _cpu()
        t = time.perf_counter()
        out = fn()
        wall = time.perf_counter() - t
        cpu = _cpu() - c0
        if best is None or wall < best:
            best, cpu_best = wall, cpu
    return best, cpu_best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--preset", default="f450-tethered")
    args = ap.parse_args(argv)

    import numpy as np

    from logcheck.model import load_params, phase_spectrum, spectrum_table

    params = load_params(args.preset)
    print(f"preset {params.name}; cpu_count {os.cpu_count()}; numpy {np.__version__}; "
          f"load average {os.getloadavg()[0]:.1f} (wall times inflate when the machine is shared; CPU times do not)")
    phase_spectrum(params, "hover", 0.92, t_end=5.0)  # warm-up (imports)

    t_an, c_an, r_an = _best(lambda: phase_spectrum(params, "takeoff", 0.92, "spectrum"), args.repeat)
    t_fd, c_fd, r_fd = _best(lambda: phase_spectrum(params, "takeoff", 0.92, "spectrum", jacobian="fd"),
                             max(1, args.repeat - 1))
    diff = float(np.max(np.abs(r_an.spectrum - r_fd.spectrum)))
    print(f"spectrum, 100 s, analytic Jacobian : wall {t_an:7.3f} s  cpu {c_an:7.3f} s  (target < 0.5 s)  "
          f"lambda1 = {r_an.spectrum[0]:.6f}, sum - trace = {r_an.spectrum.sum() - r_an.trace_mean:.1e}")
    print(f"spectrum, 100 s, finite differences: wall {t_fd:7.3f} s  cpu {c_fd:7.3f} s  (baseline)  "
          f"max |diff| = {diff:.1e}")
    print(f"speed-up analytic / finite-difference: wall {t_fd / t_an:5.1f}x  cpu {c_fd / c_an:5.1f}x")
    t_pp, c_pp, _ = _best(lambda: phase_spectrum(params, "takeoff", 0.92, "paper"), args.repeat)
    print(f"paper's method (RK45, ode45 tolerances, 0.5 s): wall {t_pp:7.3f} s  cpu {c_pp:7.3f} s")

    t_ser, c_ser, res = _best(lambda: spectrum_table(params, jobs=1), 1)
    print(f"table 3 phases x 3 densities, serial   : wall {t_ser:7.3f} s  cpu {c_ser:7.3f} s")
    t_par, c_par, res_p = _best(lambda: spectrum_table(params, jobs=args.jobs), 1)
    same = all(np.array_equal(a.spectrum, b.spectrum) for a, b in zip(res, res_p))
    print(f"table 3 phases x 3 densities, {args.jobs} jobs   : wall {t_par:7.3f} s  cpu {c_par:7.3f} s  "
          f"(target < 5 s)  identical to serial: {same}; wall speed-up {t_ser / t_par:4.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
