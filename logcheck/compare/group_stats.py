"""The statistics of a comparison, as typed records: per group x phase and channel the mean and its
bootstrap interval, the test against the baseline cable and the overall change (Tang et al. 2024's
sum of |% change|), and the takeoff displacement statistics (the paper's Fig. 15).

The statistical primitives (bootstrap, Mann-Whitney, permutation test, % change) are in
:mod:`logcheck.compare.stats`; the records in :mod:`logcheck.compare.result_stats`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .result_stats import ChannelStats, OverallChange, PhaseStats, VsBaseline
from . import stats as S


@dataclass(frozen=True)
class StatSettings:
    """The statistics' settings: seed, bootstrap and permutation draws, significance level, CI level."""

    seed: int
    n_boot: int
    n_perm: int
    alpha: float
    ci_level: float


def phase_stats(X, B, against_baseline: bool, pos: tuple, st: StatSettings) -> PhaseStats:
    """Statistics of one group x phase: per channel, and (not for the baseline) the overall change.

    ``X`` and ``B`` are the group's and the baseline's ``(n_flights,
    n_channels)`` exponents; ``pos`` = ``(seed, group index, phase index)``
    seeds one generator per channel (and one for the permutation test).
    """
    import numpy as np

    chans, pvals = {}, []
    for ci, c in enumerate(S.CHANNELS):
        rng = np.random.default_rng([*pos, ci])
        chans[c] = rec = _channel_stats(X[:, ci], rng, st)
        if against_baseline:
            rec.vs_baseline = _vs_baseline(X[:, ci], B[:, ci], rec.mean, rng, st)
            pvals.append(rec.vs_baseline.p_value)
    phase_rec = PhaseStats(channels=chans, n_flights=int(X.shape[0]))
    if against_baseline:
        for c, pa in zip(S.CHANNELS, S.holm(pvals)):
            vb = chans[c].vs_baseline
            vb.p_holm = pa
            vb.significant = None if pa is None else bool(pa < st.alpha)
        phase_rec.overall = _overall_change(chans, X, B, np.random.default_rng([*pos, 99]), st)
    return phase_rec


def _channel_stats(col, rng, st: StatSettings) -> ChannelStats:
    """Count, mean with its bootstrap CI, median, std and values of one channel's per-flight exponents."""
    import numpy as np

    fin = col[np.isfinite(col)]
    n = int(fin.size)
    lo, hi = S.bootstrap_mean_ci(fin, rng, st.n_boot, st.ci_level)
    return ChannelStats(
        n=n, n_missing=int(col.size - n), mean=_finite(float(fin.mean())) if n else None,
        median=_finite(float(np.median(fin))) if n else None,
        std=_finite(float(fin.std(ddof=1))) if n > 1 else None,
        ci_low=_finite(lo), ci_high=_finite(hi),
        values=[None if not math.isfinite(v) else float(v) for v in col],
        note=None if n >= 2 else (
            "no flight with an estimate" if n == 0 else "one flight: no CI and no significance claim"),
    )


def _finite(v: float | None) -> float | None:
    """``v``, or None when it is not finite (as strict JSON has it)."""
    return v if v is None or math.isfinite(v) else None


def _vs_baseline(col, bcol, mean, rng, st: StatSettings) -> VsBaseline:
    """One channel against the baseline: % change with its bootstrap CI, difference, Mann-Whitney test."""
    import numpy as np

    fin = col[np.isfinite(col)]
    bfin = bcol[np.isfinite(bcol)]
    bmean = float(bfin.mean()) if bfin.size else None
    pct = S.pct_change(mean, bmean, S.PCT_FLOOR)
    plo, phi = S.bootstrap_pct_change_ci(fin, bfin, rng, st.n_boot, st.ci_level)
    mw = S.mann_whitney(fin, bfin)
    note = mw["note"]
    if pct is None and mean is not None and bmean is not None:
        note = f"baseline mean is 0 (|mean| <= {S.PCT_FLOOR:g} 1/s): percentage change undefined"
    return VsBaseline(
        baseline_mean=_finite(bmean), pct_change=_finite(pct), arrow=S.arrow(pct),
        pct_ci_low=_finite(plo), pct_ci_high=_finite(phi),
        difference=_finite(mean - bmean) if mean is not None and bmean is not None else None,
        p_value=mw["p_value"], u=mw["u"], test_method=mw["method"],
        min_attainable_p=mw["min_attainable_p"],
        n_group=mw["n_group"], n_baseline=mw["n_baseline"], note=note,
    )


def _overall_change(chans: dict, X, B, rng, st: StatSettings) -> OverallChange:
    """The phase's overall change over the channels with a % change, with its permutation test.

    :func:`common_overall` later restricts it to the channel set shared by every group.
    """
    import numpy as np

    ov = S.overall_permutation_test(X, B, rng, st.n_perm)
    used = [c for c in S.CHANNELS if chans[c].vs_baseline.pct_change is not None]
    total = sum(abs(chans[c].vs_baseline.pct_change) for c in used) if used else None
    signed = sum(chans[c].vs_baseline.pct_change for c in used) if used else None
    return OverallChange(
        overall_change_pct=total,
        signed_sum_pct=signed,
        channels_used=used,
        direction=_direction(signed),
        p_value=ov["p_value"], n_perm=ov["n_perm"], exact=ov["exact"],
        significant=None if ov["p_value"] is None else bool(ov["p_value"] < st.alpha),
        n_group=int(np.isfinite(X).any(axis=1).sum()) if X.size else 0,
        n_baseline=int(np.isfinite(B).any(axis=1).sum()) if B.size else 0,
        note=ov["note"],
    )


def _direction(signed: float | None) -> str | None:
    """What the sign of the signed sum of % changes says (> 0: less stable)."""
    return None if signed is None else ("less stable" if signed > 0 else "more stable" if signed < 0 else "unchanged")


def common_overall(groups, baseline, stats_out) -> None:
    """Overall change of every group over ONE channel set per phase (defined for every group), in place.

    Channels whose baseline mean is not distinguishable from zero are flagged and left out, so that a
    near-zero baseline cannot turn into a 1,000 % change.
    """
    others = [g.label for g in groups if g.label != baseline]
    for p in S.PHASES:
        base = stats_out[baseline][p].channels
        flagged = [c for c in S.CHANNELS
                   if base[c].ci_low is not None and base[c].ci_low <= 0 <= base[c].ci_high]
        common = [c for c in S.CHANNELS if c not in flagged
                  and all(stats_out[g][p].channels[c].vs_baseline.pct_change is not None for g in others)]
        for g in others:
            chans = stats_out[g][p].channels
            for c in flagged:
                chans[c].vs_baseline.baseline_ci_covers_zero = True
            ov = stats_out[g][p].overall
            if ov is None:
                continue
            pcts = [chans[c].vs_baseline.pct_change for c in common]
            ov.channels_used = common
            ov.channels_flagged_near_zero_baseline = flagged
            ov.signed_sum_pct = sum(pcts) if pcts else None
            ov.sum_abs_pct = sum(abs(v) for v in pcts) if pcts else None
            ov.overall_change_pct = ov.sum_abs_pct
            ov.direction = _direction(ov.signed_sum_pct)


def displacement_stats(groups, baseline, flights, seed, n_boot, ci_level, alpha) -> dict:
    """Group statistics of the largest |x| and |y| displacement during takeoff (the paper's Fig. 15)."""
    import numpy as np

    def col(label: str, k: str):
        return np.array([getattr(f, k) for f in flights if f.group == label and getattr(f, k) is not None],
                        dtype=float)

    base = {k: col(baseline, k) for k in ("takeoff_max_abs_x_m", "takeoff_max_abs_y_m")}
    out: dict[str, Any] = {}
    for gi, g in enumerate(groups):
        rec = {}
        for ki, k in enumerate(("takeoff_max_abs_x_m", "takeoff_max_abs_y_m")):
            vals = col(g.label, k)
            rng = np.random.default_rng([seed, gi, 7, ki])
            mean = float(vals.mean()) if vals.size else None
            lo, hi = S.bootstrap_mean_ci(vals, rng, n_boot, ci_level)
            r = {"n": int(vals.size), "mean": mean, "ci_low": lo, "ci_high": hi}
            if g.label != baseline:
                bmean = float(base[k].mean()) if base[k].size else None
                pct = S.pct_change(mean, bmean, S.PCT_FLOOR)
                mw = S.mann_whitney(vals, base[k])
                r.update(pct_change=pct, arrow=S.arrow(pct), p_value=mw["p_value"], note=mw["note"],
                         significant=None if mw["p_value"] is None else bool(mw["p_value"] < alpha))
            rec[k] = r
        out[g.label] = rec
    return out
