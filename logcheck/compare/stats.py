"""Statistics of ``logcheck compare``: per-flight exponents per cable, changes against a baseline, tests.

Definitions (all stated in the report)
--------------------------------------
* **per-flight exponent**: for each flight of each log, phase and channel, the
  largest Lyapunov exponent of that phase (``lambda_max``, 1/s).  A flight with
  several segments of one phase (e.g. two hovers) contributes one value, the
  duration-weighted mean of its segments' finite estimates.  Flights whose
  estimate is null (with a reason) are counted as missing, not as zeros.
* **mean and CI**: the mean across flights and its percentile bootstrap CI
  (``n_boot`` resamples of flights with replacement, seeded).
* **percentage change** against the baseline group, as in Tang et al. (2024),
  Tables 2-4: ``100 * (mean_g - mean_b) / |mean_b|`` (``|mean_b|`` so the sign
  follows the exponent even when the baseline mean is negative); arrows ``↑``
  (exponent larger: less stable), ``↓`` (smaller), ``─`` (unchanged at two
  decimals).  Its CI is a percentile bootstrap resampling both groups.
* **significance of a change**: two-sided Mann-Whitney U test of the group's
  per-flight exponents against the baseline's (:mod:`logcheck._ranktest`, the same p as scipy's,
  exact for small samples without ties, else the normal approximation with
  tie correction).  Within one group x phase the six channel p-values are
  Holm-adjusted; a change is called significant when the Holm-adjusted p is
  below ``alpha``.  No claim is made when either group has fewer than two
  flights with an estimate (the smallest attainable p is reported too).
* **overall stability change**: the paper's sum over channels of the
  percentage-change magnitudes, ``sum_c |%change_c|``.  Because magnitudes are
  summed it is positive even between identical cables drawn at random; its
  significance is therefore a label-permutation test of that very statistic
  (flights' six-channel vectors are permuted between the two groups; exact
  enumeration when there are at most ``n_perm`` relabellings, seeded Monte
  Carlo otherwise, p = (1 + #{T* >= T}) / (1 + n_perm)).

Validation: the percentage changes reproduce Tang et al. (2024) Table 2
(x: 0.42195 -> 0.46652 is +10.56 %); identical groups give 0 % and p = 1;
Mann-Whitney p-values match the exact null distribution enumerated by brute
force (tests/test_compare_stats.py).
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Iterable, Sequence

import numpy as np

from ..vocabulary import ANALYSED_PHASES as PHASES  # noqa: E402
from ..vocabulary import CHANNELS  # noqa: E402
UNCHANGED = "─"  # U+2500, as in the paper's tables
UP, DOWN = "↑", "↓"

__all__ = [
    "PCT_FLOOR", "CHANNELS", "PHASES", "arrow", "bootstrap_mean_ci", "bootstrap_pct_change_ci", "flight_values",
    "holm", "mann_whitney", "min_attainable_p", "overall_permutation_test", "pct_change",
]


def _finite(x) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    return a[np.isfinite(a)]


#: Exponents smaller than this in magnitude (1/s) count as zero: no percentage change is computed
#: against them (the model's yaw exponent, e.g., is integration noise around 0).  The model's own
#: tables use the same floor (``logcheck.model.spectra.ZERO_EXPONENT_1_S``).
PCT_FLOOR = 1e-6


def pct_change(value: float | None, baseline: float | None, floor: float = 0.0) -> float | None:
    """Percentage change ``100 * (value - baseline) / |baseline|``.

    None when undefined: a missing value, or ``|baseline| <= floor`` (1/s).
    """
    if value is None or baseline is None:
        return None
    if not (math.isfinite(value) and math.isfinite(baseline)) or abs(baseline) <= floor:
        return None
    return 100.0 * (value - baseline) / abs(baseline)


def arrow(pct: float | None) -> str | None:
    """The paper's arrow for a percentage change: ↑, ↓, or ─ when it rounds to 0.00 %."""
    if pct is None or not math.isfinite(pct):
        return None
    if round(pct, 2) == 0:
        return UNCHANGED
    return UP if pct > 0 else DOWN


def bootstrap_mean_ci(x, rng: np.random.Generator, n_boot: int = 2000, level: float = 0.95) -> tuple[float | None, float | None]:
    """Percentile bootstrap CI of the mean of ``x`` (resampling values with replacement).

    Returns ``(None, None)`` for fewer than two finite values.
    """
    a = _finite(x)
    if a.size < 2:
        return None, None
    idx = rng.integers(0, a.size, size=(n_boot, a.size))
    means = a[idx].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def bootstrap_pct_change_ci(g, b, rng: np.random.Generator, n_boot: int = 2000,
                            level: float = 0.95) -> tuple[float | None, float | None]:
    """Percentile bootstrap CI of :func:`pct_change` of the means, resampling both groups independently.

    Resamples whose baseline mean is exactly 0 are dropped.  ``(None, None)``
    when either group has fewer than two finite values.
    """
    ga, ba = _finite(g), _finite(b)
    if ga.size < 2 or ba.size < 2:
        return None, None
    mg = ga[rng.integers(0, ga.size, size=(n_boot, ga.size))].mean(axis=1)
    mb = ba[rng.integers(0, ba.size, size=(n_boot, ba.size))].mean(axis=1)
    ok = mb != 0
    if not ok.any():
        return None, None
    pct = 100.0 * (mg[ok] - mb[ok]) / np.abs(mb[ok])
    lo, hi = np.quantile(pct, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def min_attainable_p(n1: int, n2: int) -> float:
    """Smallest two-sided exact Mann-Whitney p-value possible with samples of sizes n1, n2 (no ties).

    ``2 / C(n1 + n2, n1)``, capped at 1: e.g. 0.1 for 3 vs 3 flights, 0.0079 for 5 vs 5.
    """
    if n1 < 1 or n2 < 1:
        return 1.0
    return min(1.0, 2.0 / math.comb(n1 + n2, n1))


def mann_whitney(g, b) -> dict[str, Any]:
    """Two-sided Mann-Whitney U test of ``g`` against ``b``.

    Returns ``{"p_value", "u", "method", "n_group", "n_baseline", "min_attainable_p", "note"}``;
    ``p_value`` is None (with a ``note``) when either sample has fewer than two values.
    Identical pooled values give p = 1.
    """
    from .._ranktest import mann_whitney_u

    ga, ba = _finite(g), _finite(b)
    out: dict[str, Any] = {"n_group": int(ga.size), "n_baseline": int(ba.size), "u": None, "p_value": None,
                           "method": None, "min_attainable_p": min_attainable_p(ga.size, ba.size), "note": None}
    if ga.size < 2 or ba.size < 2:
        which = []
        if ga.size < 2:
            which.append(f"this group has {ga.size} flight{'s' if ga.size != 1 else ''} with an estimate")
        if ba.size < 2:
            which.append(f"the baseline has {ba.size} flight{'s' if ba.size != 1 else ''} with an estimate")
        out["note"] = "no significance test: " + " and ".join(which) + " (at least 2 each are needed)"
        return out
    pooled = np.concatenate([ga, ba])
    if np.all(pooled == pooled[0]):
        out.update(u=float(ga.size * ba.size / 2), p_value=1.0, method="all values equal")
        return out
    ties = np.unique(pooled).size < pooled.size
    method = "asymptotic" if ties or max(ga.size, ba.size) > 50 else "exact"
    u, p, _ = mann_whitney_u(ga, ba, method=method)
    out.update(u=float(u), p_value=float(min(1.0, p)), method=method)
    return out


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Holm-Bonferroni adjusted p-values (None entries are skipped and stay None)."""
    idx = [i for i, p in enumerate(pvalues) if p is not None]
    m = len(idx)
    out: list[float | None] = [None] * len(pvalues)
    order = sorted(idx, key=lambda i: pvalues[i])
    running = 0.0
    for rank, i in enumerate(order):
        adj = min(1.0, (m - rank) * float(pvalues[i]))
        running = max(running, adj)
        out[i] = running
    return out


def _overall_stat(mg: np.ndarray, mb: np.ndarray) -> np.ndarray:
    """Sum over channels (last axis) of |100 (mg - mb) / |mb||, skipping undefined channels (|mb| <= PCT_FLOOR)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        pct = np.abs(100.0 * (mg - mb) / np.abs(mb))
    pct[~np.isfinite(pct) | ~(np.abs(mb) > PCT_FLOOR)] = 0.0
    return pct.sum(axis=-1)


def overall_permutation_test(G: np.ndarray, B: np.ndarray, rng: np.random.Generator,
                             n_perm: int = 2000) -> dict[str, Any]:
    """Permutation test of the overall stability change ``sum_c |%change_c|``.

    Parameters
    ----------
    G, B : ndarray, shape (n_flights, n_channels)
        Per-flight exponents of the group and of the baseline (NaN = missing).
    rng : numpy Generator
    n_perm : int
        Relabellings: all of them when C(n_g + n_b, n_g) <= n_perm (exact
        test), else ``n_perm`` random ones.

    Returns
    -------
    dict
        ``overall_change_pct`` (observed), ``p_value``, ``n_perm``, ``exact``, ``note``.
        ``p_value`` is None when either group has fewer than two flights.
    """
    G = np.atleast_2d(np.asarray(G, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    X = np.vstack([G, B])
    V = np.isfinite(X)
    X0 = np.where(V, X, 0.0)
    ng, nb = G.shape[0], B.shape[0]
    def _colmeans(A: np.ndarray) -> np.ndarray:
        ok = np.isfinite(A)
        cnt = ok.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(cnt > 0, np.where(ok, A, 0.0).sum(axis=0) / np.maximum(cnt, 1), np.nan)

    mg_obs, mb_obs = _colmeans(G), _colmeans(B)
    # only the channels where the observed change is defined take part, in the data and in every relabelling
    keep = np.isfinite(mg_obs) & np.isfinite(mb_obs) & (np.abs(mb_obs) > PCT_FLOOR)
    G, B, X = G[:, keep], B[:, keep], X[:, keep]
    V, X0 = V[:, keep], X0[:, keep]
    obs = float(_overall_stat(mg_obs[keep], mb_obs[keep]))
    out: dict[str, Any] = {"overall_change_pct": obs, "p_value": None, "n_perm": 0, "exact": None, "note": None}
    ng_eff = int(np.isfinite(G).any(axis=1).sum()) if G.size else 0
    nb_eff = int(np.isfinite(B).any(axis=1).sum()) if B.size else 0
    if ng_eff < 2 or nb_eff < 2:
        out["note"] = (f"no permutation test: each group needs at least 2 flights with an estimate "
                       f"(have {ng_eff} and {nb_eff} in the baseline)")
        if ng_eff == 0 or nb_eff == 0 or not keep.any():
            out["overall_change_pct"] = None
        return out
    if not keep.any():
        out.update(overall_change_pct=None, note="no channel with a defined change in both groups")
        return out
    n = ng + nb
    total = math.comb(n, ng)
    if total <= n_perm:
        M = np.zeros((total, n), dtype=bool)
        for r, comb in enumerate(itertools.combinations(range(n), ng)):
            M[r, list(comb)] = True
        exact = True
    else:
        keys = rng.random((n_perm, n))
        order = np.argsort(keys, axis=1)[:, :ng]
        M = np.zeros((n_perm, n), dtype=bool)
        np.put_along_axis(M, order, True, axis=1)
        exact = False
    Mf = M.astype(float)
    Nf = (~M).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        mg = (Mf @ X0) / (Mf @ V)
        mb = (Nf @ X0) / (Nf @ V)
    T = _overall_stat(mg, mb)
    tol = 1e-9 * max(1.0, abs(obs))
    ge = int(np.count_nonzero(T >= obs - tol))
    if exact:
        p = ge / total
    else:
        p = (1 + ge) / (1 + n_perm)
    out.update(p_value=float(min(1.0, p)), n_perm=int(M.shape[0]), exact=exact)
    return out


#: Quantities a comparison can be made on: the short-horizon local exponent of each flight's pooled
#: segments (default), or the per-segment linear-region exponent (duration-weighted over segments).
QUANTITIES = ("lambda_s", "lambda_max")


def _pooled_values(fl: dict, phases, channels, present) -> tuple[dict, dict]:
    values, reasons = {}, {}
    pooled = fl.get("pooled") if isinstance(fl.get("pooled"), dict) else {}
    for p in phases:
        values[p] = {}
        for c in channels:
            cell = (pooled.get(p) or {}).get(c) if isinstance(pooled.get(p), dict) else None
            v = cell.get("lambda_s") if isinstance(cell, dict) else None
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                values[p][c] = float(v)
            else:
                values[p][c] = None
                if p in present:
                    why = (cell or {}).get("reason_s") or (cell or {}).get("reason") or "no estimate"
                    reasons.setdefault(p, {})[c] = str(why)[:200]
    return values, reasons


def flight_values(result: dict, phases: Iterable[str] = PHASES, channels: Iterable[str] = CHANNELS,
                  quantity: str = "lambda_s") -> list[dict]:
    """Per-flight exponents of one results dict (``results.json`` layout).

    ``quantity="lambda_s"`` takes each flight's pooled short-horizon exponent
    (``flights[i].pooled[phase][channel].lambda_s``: all segments of that phase in the
    flight, the parameters shared across the comparison); ``"lambda_max"`` the
    per-segment linear-region exponents, combined as below.

    Returns one record per flight: ``{"flight": index, "start_s", "values":
    {phase: {channel: float|None}}, "reasons": {phase: {channel: str}},
    "phases_present": [...], "takeoff_displacement": {...} or None}``.
    Several segments of one phase in a flight are combined by their
    duration-weighted mean (finite estimates only).
    """
    phases = tuple(phases)
    channels = tuple(channels)
    out = []
    for fi, fl in enumerate(result.get("flights") or []):
        if not isinstance(fl, dict):
            continue
        acc: dict[str, dict[str, list[tuple[float, float]]]] = {p: {c: [] for c in channels} for p in phases}
        reasons: dict[str, dict[str, str]] = {}
        present = []
        for ph in fl.get("phases") or []:
            if not isinstance(ph, dict):
                continue
            name = ph.get("phase")
            if name not in acc or not isinstance(ph.get("channels"), dict):
                continue
            present.append(name)
            dur = ph.get("duration_s")
            if not isinstance(dur, (int, float)) or not math.isfinite(dur) or dur <= 0:
                try:
                    dur = float(ph["end_s"]) - float(ph["start_s"])
                except (KeyError, TypeError, ValueError):
                    dur = 1.0
                if not math.isfinite(dur) or dur <= 0:
                    dur = 1.0
            for c in channels:
                ch = ph["channels"].get(c)
                if not isinstance(ch, dict):
                    reasons.setdefault(name, {})[c] = "channel missing"
                    continue
                lam = ch.get("lambda_max")
                if isinstance(lam, (int, float)) and not isinstance(lam, bool) and math.isfinite(lam):
                    acc[name][c].append((float(lam), float(dur)))
                else:
                    reasons.setdefault(name, {})[c] = str(ch.get("reason") or "no estimate")[:200]
        values = {}
        for p in phases:
            values[p] = {}
            for c in channels:
                pts = acc[p][c]
                if pts:
                    lam = np.array([v for v, _ in pts])
                    w = np.array([d for _, d in pts])
                    values[p][c] = float(np.sum(lam * w) / np.sum(w))
                else:
                    values[p][c] = None
        if quantity == "lambda_s":
            values, reasons = _pooled_values(fl, phases, channels, set(present))
        elif quantity != "lambda_max":
            raise ValueError(f"unknown quantity {quantity!r} (known: {', '.join(QUANTITIES)})")
        disp = fl.get("takeoff_displacement")
        out.append({
            "flight": fl.get("index", fi),
            "start_s": fl.get("start_s"),
            "values": values,
            "reasons": {p: {c: why for c, why in r.items() if values[p].get(c) is None}
                        for p, r in reasons.items() if p in phases},
            "phases_present": sorted(set(present), key=list(phases).index),
            "takeoff_displacement": disp if isinstance(disp, dict) else None,
        })
    return out
