"""Calibrating the bias allowance of :func:`~logcheck.lyapunov.estimate_lle`'s interval on known systems.

The reported interval (``docs/lyapunov.md``, "Intervals") is, on each side of
the estimate ``lam``, the bootstrap half-width and the largest departure of
the method's variants added in quadrature, plus a bias allowance::

    low  = lam - hypot(b_lo, lam - v_lo) - (r c + k_lo eta) |lam|
    high = lam + hypot(b_hi, v_hi - lam) + (c + k_hi eta) |lam|

with ``eta`` the estimated relative noise level, ``r`` the lower-side ratio
and ``c`` the scale that this module calibrates.  For a case with a known
truth, :func:`needed_scale` is the smallest ``c`` whose interval covers it.
:func:`calibrate_interval` takes the split-conformal quantile of these scores
over the clean cases of a catalogue run (the ``ceil((n + 1) q)``-th smallest
of ``n``: for a new case exchangeable with them, the interval then covers
the truth with probability at least ``q``; Vovk et al. 2005, Lei et al.
2018), and checks it by leaving one system out at a time (all of a
system's cases are correlated, so that is the honest check for a system
the catalogue does not hold).

Used by ``benchmarks/bench_catalogue.py --calibrate``; the value in
:data:`logcheck.lyapunov.estimate.INTERVAL_SCALE` came from it.

References
----------
Vovk, V., Gammerman, A. & Shafer, G. (2005). *Algorithmic Learning in a Random World.* Springer.
Lei, J., G'Sell, M., Rinaldo, A., Tibshirani, R. J. & Wasserman, L. (2018). Distribution-free
predictive inference for regression. *JASA* 113, 1094-1111.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

__all__ = ["IntervalCalibration", "needed_scale", "conformal_quantile", "calibrate_interval"]


def needed_scale(row: Mapping) -> float:
    """Smallest scale ``c`` whose interval covers ``row["truth"]`` (0 when the variants and bootstrap already do).

    ``row`` holds ``lambda`` (the estimate), ``truth`` and ``interval`` (the
    estimate's ``parameters["interval"]``: ``boot``, ``variant_range``,
    ``noise_level_rel``, ``lower_ratio``, ``noise_coefficients``).
    """
    lam = float(row["lambda"])
    t = float(row["truth"])
    iv = row["interval"]
    b_lo, b_hi = (float(v) for v in iv["boot"])
    v_lo, v_hi = (float(v) for v in iv["variant_range"])
    eta = float(iv.get("noise_level_rel") or 0.0)
    ratio = float(iv["lower_ratio"])
    k_lo, k_hi = (float(v) for v in iv["noise_coefficients"])
    scale = abs(lam)
    if not scale > 0:
        return math.inf
    half_lo = math.hypot(max(lam - b_lo, 0.0) if math.isfinite(b_lo) else 0.0, lam - v_lo)
    half_hi = math.hypot(max(b_hi - lam, 0.0) if math.isfinite(b_hi) else 0.0, v_hi - lam)
    above = (t - lam - half_hi) / scale - k_hi * eta  # the truth above the estimate needs c >= this
    below = ((lam - t - half_lo) / scale - k_lo * eta) / ratio
    return float(max(above, below, 0.0))


def conformal_quantile(scores: Iterable[float], level: float) -> float:
    """The ``ceil((n + 1) level)``-th smallest of ``n`` scores (``inf`` when that exceeds ``n``)."""
    s = np.sort(np.asarray(list(scores), dtype=np.float64))
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    k = int(math.ceil((s.size + 1) * level))
    return float(s[k - 1]) if 1 <= k <= s.size else math.inf


@dataclass
class IntervalCalibration:
    """Result of :func:`calibrate_interval`.

    ``scale`` is calibrated on all systems; ``coverage`` is the in-sample
    share of covered cases per ``(n, noise)`` cell at that scale;
    ``coverage_loso`` the share covered when each system's cases are judged
    at the scale calibrated on the other systems; ``n_calibration`` the
    number of clean cases the quantile was taken over.
    """

    level: float
    scale: float
    n_calibration: int
    coverage: dict = field(default_factory=dict)
    coverage_loso: dict = field(default_factory=dict)


def _covered(rows, needed, scale_of) -> dict:
    cells: dict = {}
    for r, s in zip(rows, needed):
        cells.setdefault((int(r["n"]), float(r["noise"])), []).append(s <= scale_of(r))
    return {k: float(np.mean(v)) for k, v in sorted(cells.items())}


def _scale(clean, level: float, cellwise: bool) -> float:
    """The conformal quantile of the clean scores, over all of them or, ``cellwise``, the largest of each N's."""
    if not cellwise:
        return conformal_quantile((s for _, _, s in clean), level)
    cells: dict = {}
    for _, n, s in clean:
        cells.setdefault(n, []).append(s)
    return max(conformal_quantile(v, level) for v in cells.values())


def calibrate_interval(rows: Iterable[Mapping], level: float = 0.8, cellwise: bool = False) -> IntervalCalibration:
    """Calibrate the interval's scale on catalogue rows (estimated cases with a truth).

    Parameters
    ----------
    rows : iterable of mappings
        One per estimated case: ``system``, ``n``, ``noise``, ``lambda``,
        ``truth`` and ``interval`` (see :func:`needed_scale`).  Refused cases
        (``lambda`` None) are skipped.
    level : float
        Target coverage of the conformal quantile, taken over the clean
        (``noise == 0``) cases only: the noise terms of the allowance are
        kept as they are, and with them the noisy cells of the 2026-12-18 run
        were covered at least as often as the clean ones.
    cellwise : bool
        Take the quantile within each series length ``n`` of the clean cases
        and keep the largest, so that every clean cell, not only their pool,
        gets the coverage (a run at another sampling density is another
        ``n``: the catalogue at 30, 90 and 150 samples per period used 5,000
        and 20,000, 15,000 and 25,000).

    Returns
    -------
    IntervalCalibration
    """
    rows = [r for r in rows if r.get("lambda") is not None and r.get("truth") is not None]
    needed = [needed_scale(r) for r in rows]
    clean = [(r["system"], int(r["n"]), s) for r, s in zip(rows, needed) if float(r["noise"]) == 0.0]
    if not clean:
        raise ValueError("no clean estimated case to calibrate on")
    scale = _scale(clean, level, cellwise)
    loso = {name: _scale([c for c in clean if c[0] != name], level, cellwise)
            for name in {r["system"] for r in rows}}
    return IntervalCalibration(
        level=float(level), scale=scale, n_calibration=len(clean),
        coverage=_covered(rows, needed, lambda r: scale),
        coverage_loso=_covered(rows, needed, lambda r: loso[r["system"]]),
    )
