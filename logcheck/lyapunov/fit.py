"""Straight-line fits to a mean log-divergence curve, and the choice of their window.

The slope of ``y(k)`` over its linear region, divided by the sampling
interval, is the largest Lyapunov exponent.  :func:`fit_fixed` fits a window
the caller gives; :func:`initial_rise` and :func:`fit_linear_region` find one
(the rise before the first turning point or saturation, the longest stretch of
near-constant local slope).  The validation of the chosen windows against
reference systems is tabulated in :mod:`logcheck.lyapunov.estimate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["LinearFit", "fit_fixed", "initial_rise", "fit_linear_region"]


@dataclass
class LinearFit:
    """Least-squares line over ``k[start..end]`` (inclusive) of a divergence curve.

    ``slope`` is per sample; ``stderr`` its OLS standard error; ``r_squared``
    the coefficient of determination; ``method`` says how the window was chosen.
    """

    start: int
    end: int
    slope: float
    intercept: float
    stderr: float
    r_squared: float
    method: str
    reason: str | None = None
    diagnostics: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.reason is None and math.isfinite(self.slope)


def _ols(k: np.ndarray, y: np.ndarray):
    n = k.size
    kb = k.mean()
    yb = y.mean()
    sxx = float(np.sum((k - kb) ** 2))
    if n < 2 or sxx <= 0:
        return math.nan, math.nan, math.nan, math.nan
    slope = float(np.sum((k - kb) * (y - yb)) / sxx)
    icpt = float(yb - slope * kb)
    res = y - (icpt + slope * k)
    ss_res = float(np.sum(res**2))
    ss_tot = float(np.sum((y - yb) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan
    se = math.sqrt(ss_res / (n - 2) / sxx) if n > 2 else math.nan
    return slope, icpt, se, r2


def fit_fixed(mean, start: int, end: int, method: str = "fixed") -> LinearFit:
    """OLS fit of ``mean[start..end]`` against the step index."""
    y = np.asarray(mean, dtype=np.float64)
    start = int(max(0, start))
    end = int(min(end, y.size - 1))
    k = np.arange(start, end + 1, dtype=np.float64)
    yy = y[start : end + 1]
    good = np.isfinite(yy)
    if good.sum() < 2:
        return LinearFit(start, end, math.nan, math.nan, math.nan, math.nan, method, reason="fit window has fewer than 2 finite points")
    slope, icpt, se, r2 = _ols(k[good], yy[good])
    return LinearFit(start, end, slope, icpt, se, r2, method)


def _first_turning_point(y: np.ndarray, drop_frac: float, skip: int = 0) -> int | None:
    """First local maximum after which the curve falls by more than ``drop_frac`` of its total rise.

    A chaotic divergence curve rises monotonically until it saturates; an
    earlier significant fall means the pair distances are modulated by an
    oscillation (periodic or strongly filtered signals), and the curve
    beyond that point is no scaling region.

    Turning points at ``k <= skip`` are ignored: with measurement noise a
    delay-embedded curve dips at multiples of the lag for ``k <= (m-1) lag``,
    because the noisy samples that made the pair nearest neighbours re-enter
    the vectors there (an artefact of the neighbour selection, not dynamics).
    """
    run_max = np.maximum.accumulate(y)
    is_new = np.r_[True, y[1:] > run_max[:-1]]
    arg = np.maximum.accumulate(np.where(is_new, np.arange(y.size), 0))
    fall = run_max - y
    thresh = drop_frac * max(float(run_max[-1] - y[0]), 0.0)
    hit = np.nonzero(fall > thresh)[0] if thresh > 0 else np.array([], dtype=np.int64)
    hit = hit[arg[hit] > skip]
    if hit.size == 0:
        return None
    return int(arg[hit[0]])


def initial_rise(mean, sat_frac: float = 0.7, drop_frac: float = 0.1, skip: int = 0) -> tuple[int, int] | None:
    """Window ``(0, k_end)`` of the curve's initial rise, for a short-term divergence rate.

    ``k_end`` is the first step at which the curve reaches ``sat_frac`` of its
    total rise, or its first significant turning point (see
    :func:`fit_linear_region`), whichever comes first.  None when the curve
    does not rise or the window has fewer than 3 points.
    """
    y = np.asarray(mean, dtype=np.float64)
    fin = np.isfinite(y)
    if y.size < 3 or not fin[0]:
        return None
    if not fin.all():
        y = y[: int(np.argmin(fin))]
    rise = float(np.max(y) - y[0])
    if not rise > 0:
        return None
    over = np.nonzero(y >= y[0] + sat_frac * rise)[0]
    k_end = int(over[0]) if over.size else y.size - 1
    k_osc = _first_turning_point(y, drop_frac, skip)
    if k_osc is not None:
        k_end = min(k_end, k_osc)
    return (0, k_end) if k_end >= 2 else None


def fit_linear_region(
    mean,
    *,
    min_points: int = 4,
    slope_tol: float = 0.15,
    sat_frac: float = 0.7,
    drop_frac: float = 0.1,
    grid: int = 80,
    skip: int = 0,
    smooth_div: float = 40.0,
) -> LinearFit:
    """Choose the linear (scaling) region of a divergence curve automatically and fit it.

    Algorithm
    ---------
    1. The *rise* is ``max(y) - y(0)``; only steps before the curve first
       reaches ``y(0) + sat_frac * rise`` are eligible (this keeps the window
       clear of saturation, where the slope bends down), and only steps up
       to the first local maximum after which the curve falls by more than
       ``drop_frac`` of the total rise (an oscillation-modulated curve, as
       from periodic or heavily filtered signals, has no scaling region past
       that point); turning points at ``k <= skip`` are ignored (pass
       ``(m - 1) * lag``: see ``_first_turning_point``).
    2. Local slopes are central differences of the curve over ``+-h`` steps,
       ``h = max(1, round(K / smooth_div))`` (K/40: on Lorenz with 5 % noise at
       N = 5,000, K/80 let the curve's small wiggles refuse 1 of 12 segments and
       doubled the scatter); windows shorter than ``4 h`` are checked with the
       one-step differences instead.
    3. Among candidate windows ``[a, b]`` with ends on a grid of at most
       ``grid`` points, keep those with at least ``min_points`` steps, a
       positive least-squares slope, and every local slope inside
       ``slope * (1 +- slope_tol)``.  The *noise jump* (the first steps after
       ``k = 0`` are much steeper when neighbours are closer than the noise
       level) and the steeper initial transient of flows (the separation
       turning into the most unstable direction: about 2x the final slope for
       Lorenz over the first ~0.75 time units) fail this test and are left out.
    4. The longest surviving window wins (ties: the smaller residual).

    Measured (automatic embedding, 10 independent segments each, mean +- SD
    of the relative error of slope/dt; see ``docs/lyapunov.md``): Lorenz
    N = 5,000: +1 +- 20 %; N = 20,000: -5 +- 3.5 %; Lorenz-16 N = 10,000:
    -5.5 +- 3 %; Rossler-c10 N = 10,000: -20 +- 8 %; Henon N = 5,000:
    -1.1 +- 0.8 %; logistic N = 5,000: -0.1 +- 0.2 %; Lorenz + 5 % noise
    N = 5,000: 0.78 +- 0.09 (12 segments, none refused).  Other settings
    tried (tolerance 0.2-0.25, saturation at 60-80 % of the rise, smoothing
    K/25-K/80, a half-window curvature test, preferring the earliest window)
    were no better overall; preferring early windows sometimes latched onto
    the transient (+20 to +60 %).

    Returns
    -------
    LinearFit
        With ``reason`` set (and NaN slope) when no window qualifies.
    """
    y = np.asarray(mean, dtype=np.float64)
    K = y.size - 1

    def fail(reason, end):
        return LinearFit(0, int(max(end, 0)), math.nan, math.nan, math.nan, math.nan, "auto", reason=reason)

    if K < min_points or not np.isfinite(y[0]):
        return fail("divergence curve too short", K)
    fin = np.isfinite(y)
    if not fin.all():
        y = y[: int(np.argmin(fin))]
        K = y.size - 1
        if K < min_points:
            return fail("divergence curve too short", K)
    rise = float(np.max(y) - y[0])
    if not rise > 0:
        return fail("divergence curve does not rise", K)
    over = np.nonzero(y >= y[0] + sat_frac * rise)[0]
    k_sat = int(over[0]) if over.size else K
    k_osc = _first_turning_point(y, drop_frac, skip)
    if k_osc is not None and k_osc < k_sat:
        k_sat = k_osc
    k_sat = max(k_sat, min(min_points, K))
    # smoothed local slopes (central differences over +-h, one-sided at the ends)
    h = max(1, int(round(K / smooth_div)))
    kk = np.arange(K + 1)
    lo_i = np.maximum(kk - h, 0)
    hi_i = np.minimum(kk + h, K)
    s = (y[hi_i] - y[lo_i]) / (hi_i - lo_i)
    ds = np.diff(y)
    ks = np.unique(np.round(np.linspace(0, k_sat, min(grid, k_sat + 1))).astype(int))
    kf = kk.astype(np.float64)
    cs_k = np.r_[0.0, np.cumsum(kf)]
    cs_y = np.r_[0.0, np.cumsum(y)]
    cs_kk = np.r_[0.0, np.cumsum(kf * kf)]
    cs_ky = np.r_[0.0, np.cumsum(kf * y)]
    cs_yy = np.r_[0.0, np.cumsum(y * y)]
    best = None
    for ai, a in enumerate(ks[:-1]):
        run_max = np.maximum.accumulate(ds[a:k_sat]) if k_sat > a else ds[a : a + 1]
        run_min = np.minimum.accumulate(ds[a:k_sat]) if k_sat > a else ds[a : a + 1]
        srun_max = np.maximum.accumulate(s[a : k_sat + 1])
        srun_min = np.minimum.accumulate(s[a : k_sat + 1])
        b = ks[ai + 1 :]
        n = b - a + 1
        sk = cs_k[b + 1] - cs_k[a]
        sy = cs_y[b + 1] - cs_y[a]
        sxx = (cs_kk[b + 1] - cs_kk[a]) - sk * sk / n
        sxy = (cs_ky[b + 1] - cs_ky[a]) - sk * sy / n
        syy = (cs_yy[b + 1] - cs_yy[a]) - sy * sy / n
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = sxy / sxx
        short = (n - 1) <= 4 * h
        hi = np.where(short, run_max[np.minimum(b - a - 1, run_max.size - 1)], srun_max[b - a])
        lo = np.where(short, run_min[np.minimum(b - a - 1, run_min.size - 1)], srun_min[b - a])
        good = (n >= min_points) & (sxx > 0) & (slope > 0)
        good &= (hi <= slope * (1 + slope_tol)) & (lo >= slope * (1 - slope_tol))
        if not good.any():
            continue
        idx = np.nonzero(good)[0]
        ss_res = np.maximum(syy[idx] - slope[idx] ** 2 * sxx[idx], 0.0) / n[idx]
        # longest, then smallest mean squared residual
        order = np.lexsort((ss_res, -n[idx]))
        cand = idx[order[0]]
        score = (int(n[cand]), -float(ss_res[order[0]]))
        if best is None or score > best[0]:
            best = (score, int(a), int(b[cand]))
    if best is None:
        return fail("no linear region (no window of constant positive slope before saturation)", k_sat)
    _, a, b = best
    fit = fit_fixed(y, a, b, method="auto")
    fit.diagnostics = {"k_saturation": int(k_sat), "k_turning_point": k_osc, "rise": rise, "slope_tol": slope_tol,
                       "sat_frac": sat_frac, "drop_frac": drop_frac, "smoothing": h}
    return fit
