"""The surrogate test of a Rosenstein estimate: is the exponent above what linear noise gives?

Theiler et al. (1992): surrogates that keep the series' amplitude
distribution and spectrum but are otherwise random (IAAFT by default) go
through the same divergence curve and the same fit window as the data; the
rank of the data's exponent among theirs is the p-value.  A
:class:`SurrogatePlan` holds all a test needs, so the surrogates can be
computed elsewhere (:func:`surrogate_exponents`) and the p-value filled in
afterwards (:func:`finish_surrogate_test`); a sequential stop (Besag &
Clifford 1991) saves draws when the test cannot become significant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import rosenstein as _ros
from .result import LyapunovEstimate
from .surrogates import IAAFT_ITERATIONS

__all__ = ["SURROGATE_MAX_REF", "SURROGATE_STOP_AFTER", "SURROGATE_IAAFT_ITERATIONS", "sequential_stop", "SurrogatePlan", "plan_surrogate_test",
           "surrogate_exponents", "finish_surrogate_test"]

#: Default cap on reference points for each surrogate (and the data's test
#: statistic, recomputed on the same references so that data and surrogates stay
#: exchangeable).  A surrogate needs only its mean slope, and neighbouring reference
#: points of a densely sampled series follow nearly the same pair.  On the 24 series of
#: the sample log and the 10-minute benchmark log (720-27,000 samples) 2,000 instead of
#: 4,000 moved the data's statistic by under 1.2 % (median 0.1 %), kept every decision at
#: 0.05 and moved the stopped p-values within their Monte Carlo error, at 13 % less time
#: per estimate (1,500: 22 % less, but the stopped p of the 27,000-sample roll went from
#: 0.3 to 1.0).
SURROGATE_MAX_REF = 2_000
#: Sequential surrogate test (Besag & Clifford 1991): a test stops once this many surrogates
#: reach the data, or once the test can no longer be significant at level 0.05 if that
#: takes more (:func:`sequential_stop`).  A non-significant exponent (the usual case on
#: flight data) then costs about seven surrogates instead of 19; a significant one is
#: unaffected, and so is every decision at 0.05.
SURROGATE_STOP_AFTER = 3
#: The level at which the sequential test keeps the decision of the full test.
SEQUENTIAL_ALPHA = 0.05
#: IAAFT iterations per surrogate: the pooled estimator's too (:data:`.surrogates.IAAFT_ITERATIONS`).
SURROGATE_IAAFT_ITERATIONS = IAAFT_ITERATIONS


def sequential_stop(n: int, at_least: int | None = SURROGATE_STOP_AFTER,
                    alpha: float = SEQUENTIAL_ALPHA) -> int | None:
    """Surrogates reaching the data after which a test of ``n`` surrogates stops (None: never).

    The full test rejects when ``(1 + c) / (n + 1) <= alpha``, i.e. while ``c`` stays below
    ``floor(alpha (n + 1))``; stopping at that count or later never changes a decision at
    ``alpha`` (19 or 39 surrogates: 1 or 2; 99: 5).  ``at_least`` more keep the stopped
    ``p = stop / draws`` a usable number rather than a single draw's verdict; ``at_least``
    None or 0 asks for no sequential stop (every surrogate is drawn).
    """
    if not at_least:
        return None
    need = max(1, int(math.floor(alpha * (int(n) + 1) + 1e-9)))
    return max(need, int(at_least))


@dataclass
class SurrogatePlan:
    """Everything the surrogate test of one estimate needs (picklable, so it can run elsewhere).

    ``src`` is the (end-matched, de-meaned) series the surrogates are made from;
    each surrogate goes through Rosenstein's curve with the estimate's lag, m,
    Theiler window, reference stride and horizon, and is fitted over the
    estimate's window ``[fit_start, fit_end]``.  Surrogate ``i`` is seeded by
    child ``i`` of ``SeedSequence([seed, 1])``, so any subset of indices can be
    computed separately (e.g. in several processes) with the same result.
    """

    src: np.ndarray
    n: int
    kind: str
    seed: int
    lag: int
    m: int
    theiler: int
    horizon: int
    ref_stride: int
    fit_start: int
    fit_end: int
    dt: float
    dtype: str
    workers: int
    lambda_data: float
    warn_pos: int = 0
    noise_d2: float = 0.0
    stop_after: int | None = None

    def stop_index(self, lams) -> int | None:
        """Draws the sequential test needs (the index after the ``stop_after``-th surrogate at or
        above the data, in index order), or None when ``lams`` never get there."""
        if not self.stop_after:
            return None
        la = np.asarray(list(lams), dtype=np.float64)
        hits = np.flatnonzero(~(la < self.lambda_data))  # NaN counts as reaching the data
        return int(hits[self.stop_after - 1]) + 1 if hits.size >= self.stop_after else None


def surrogate_exponents(plan: SurrogatePlan, indices=None, sequential: bool = False) -> list[float]:
    """Exponents (per unit time) of the surrogates ``indices`` (default all) of ``plan``; NaN where the curve fails.

    With ``sequential`` (and ``plan.stop_after``) the draws stop as soon as the
    sequential test is decided (see :func:`finish_surrogate_test`).
    """
    from .surrogates import make_surrogates

    idx = list(range(plan.n)) if indices is None else [int(i) for i in indices]
    np_dtype = np.float32 if str(plan.dtype) == "float32" else np.float64
    lams: list[float] = []
    gen = make_surrogates(plan.src, plan.n, kind=plan.kind, seed=np.random.SeedSequence([int(plan.seed), 1]), indices=idx,
                          max_iter=SURROGATE_IAAFT_ITERATIONS)
    for s in gen:
        s = s - s.mean(axis=0)
        try:
            c = _ros.divergence_curve(
                s, lag=plan.lag, m=plan.m, theiler=plan.theiler, max_horizon=plan.horizon, ref_stride=plan.ref_stride,
                block_len=0, dtype=np_dtype, workers=plan.workers, noise_d2=float(plan.noise_d2),
            )
            f = _ros.fit_fixed(c.mean, plan.fit_start, plan.fit_end)
            lams.append(f.slope / plan.dt)
        except ValueError:
            lams.append(math.nan)
        if sequential and plan.stop_index(lams) is not None:
            break
    return lams


def finish_surrogate_test(est: LyapunovEstimate, lams, plan: SurrogatePlan | None = None) -> LyapunovEstimate:
    """Put the surrogates' exponents (all of them, in index order) into ``est``: p-value, flag, warning."""
    plan = plan if plan is not None else est.surrogate_plan
    la = np.asarray(list(lams), dtype=np.float64)
    lam_data = plan.lambda_data
    stop = plan.stop_index(la)
    if stop is not None:
        # Besag & Clifford (1991): the test stopped at the stop_after-th surrogate reaching the data
        la = la[:stop]
    # a NaN surrogate counts against significance (conservative)
    ge = int(np.sum(~(la < lam_data)))
    est.surrogate_p = ge / la.size if stop is not None else (1.0 + ge) / (la.size + 1)
    est.parameters["surrogate_n_at_or_above"] = ge
    est.parameters["surrogate_n_drawn"] = int(la.size)
    est.parameters["surrogate_sequential_stop"] = plan.stop_after
    # the tiny tolerance keeps 1/20 <= 0.05 true in floating point
    est.surrogate_significant = bool(est.surrogate_p <= 0.05 + 1e-12)
    est.surrogate_lambdas = [float(v) for v in la]
    if plan.n < 19:
        # at the place the warning had when the test was planned (the order does not depend on deferral)
        est.warnings.insert(min(plan.warn_pos, len(est.warnings)), f"only {la.size} surrogates: p cannot reach 0.05")
    est.surrogate_plan = None
    return est


def plan_surrogate_test(est: LyapunovEstimate, curve, fit, src, *, states: bool, full_n: int, lag: int, m: int,
                        theiler: int, stride: int, n_surrogates: int, kind: str, seed: int, end_match_ends: bool,
                        max_ref, surrogate_max_ref, fixed_pairs: bool, dtype: str, workers: int, noise_d2: float,
                        stop_after) -> SurrogatePlan:
    """Set up the surrogate test of a finished fit and leave its plan in ``est.surrogate_plan``.

    ``src`` is the series the estimate embedded (the de-meaned, possibly
    smoothed scalar, or the z-scored states), ``curve`` and ``fit`` the data's
    divergence curve and fit.  With ``end_match_ends`` the series is trimmed
    so that its ends match (when the trimmed segment still supports the
    curve).  When the segment or the reference stride differ from the
    estimate's, the data's exponent is recomputed on the same segment and
    reference points as the surrogates get, reusing the curve's neighbours
    where they are exact, so data and surrogates stay exchangeable under the
    null hypothesis.  Records the segment, stride and data statistic in
    ``est.parameters``.
    """
    from .surrogates import end_match

    params = est.parameters
    dt = est.dt
    fit_h = int(fit.end)
    skip = 0 if states else (m - 1) * lag
    cut = (0, src.shape[0])
    if end_match_ends:
        c0, c1 = end_match(src)
        nv_cut = (c1 - c0) - skip
        if nv_cut - fit_h >= 4 * (2 * theiler + 1):  # the trimmed segment must still support the curve
            cut = (c0, c1)
            src = src[c0:c1]
            src = src - src.mean(axis=0)
    params["surrogate_segment"] = [int(cut[0]), int(cut[1])]
    nv_s = src.shape[0] - skip
    cap = surrogate_max_ref or max_ref
    t_stride = stride if not cap else int(max(stride, math.ceil(nv_s / int(cap))))
    lam_data = est.lambda_max
    if t_stride != stride or cut != (0, full_n):
        known = None
        if not fixed_pairs:
            # the data curve's neighbours are exact for the segment wherever they fall inside it
            known = _ros.subsegment_neighbors(curve, cut[0], nv_s, np.arange(0, nv_s, t_stride))
            params["surrogate_data_neighbors_reused"] = int(np.sum(known[0] >= 0))
        c = _ros.divergence_curve(
            src, lag=lag, m=m, theiler=theiler, max_horizon=fit_h, ref_stride=t_stride,
            block_len=0, dtype=np.float32 if str(dtype) == "float32" else np.float64, workers=workers,
            neighbors=known, noise_d2=noise_d2,
        )
        lam_data = _ros.fit_fixed(c.mean, fit.start, fit.end).slope / dt
    params["surrogate_ref_stride"] = int(t_stride)
    params["surrogate_lambda_data"] = float(lam_data)
    if str(kind).lower() == "iaaft":
        params["surrogate_iaaft_iterations"] = SURROGATE_IAAFT_ITERATIONS
    plan = SurrogatePlan(
        src=np.ascontiguousarray(src), n=int(n_surrogates), kind=kind, seed=int(seed), lag=int(lag),
        m=int(m), theiler=int(theiler), horizon=int(fit_h), ref_stride=int(t_stride), fit_start=int(fit.start),
        fit_end=int(fit.end), dt=dt, dtype=str(dtype), workers=int(workers), lambda_data=float(lam_data),
        warn_pos=len(est.warnings), noise_d2=float(noise_d2),
        stop_after=sequential_stop(n_surrogates, stop_after),
    )
    est.surrogate_plan = plan
    return plan
