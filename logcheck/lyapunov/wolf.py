"""Largest Lyapunov exponent by following one pair of neighbours and replacing it (Wolf et al. 1985).

Rosenstein's divergence curve (:mod:`~logcheck.lyapunov.rosenstein`) measures how the
separation of every pair of neighbours grows until it saturates. On a short series the
neighbours are far apart, the curve bends within one or two e-folds and the fitted slope is
biased; on the catalogue of flows (``benchmarks/bench_catalogue.py``) that, not sampling, is
most of its error. Wolf's fixed-evolution-time method never lets a separation grow large. It
follows one *fiducial* trajectory through the whole series with one neighbour at a time. Every
``evolve`` samples it adds ``ln(d1 / d0)``: the neighbour's distance after those steps against
the distance before. Once the separation exceeds ``eps_max`` (or the neighbour has come within
the Theiler window of the fiducial point), it replaces the neighbour. The new one is the
candidate within ``eps_max`` whose separation points most nearly the old way, so the growth keeps
being measured along the expanding direction; if there is none, the nearest. The exponent is the
sum of the logarithms over the time followed.

The method is known to depend on ``evolve`` and ``eps_max``; :func:`wolf_consensus` takes the
median over a fixed 3 x 3 grid of them, scaled by the Theiler window (the mean period) and the
attractor's extent, which on the catalogue was steadier than any single setting.

Validated (``tests/test_lyapunov_wolf.py``; catalogue figures in ``docs/lyapunov.md``), at the
automatic lag, dimension, Theiler window and noise smoothing of
:func:`~logcheck.lyapunov.estimate_lle` (:func:`wolf_estimate`): the Henon map 0.414 against
0.419 and the logistic map at r = 4 0.677 against ln 2 (N = 5,000); the dysts Lorenz flow
(x, 30 samples per period) 0.897 against 0.906 at N = 5,000, -2.4 % with 5 % noise; the
catalogue dozen 8.7 % median |error| clean and 9.9 % with 5 % noise. On the 28 scored flows of
the catalogue's default subset (``bench_catalogue.py --method wolf``) the median |error| is
11.5 / 12.1 / 14.3 % at N = 5,000 with 0 / 5 / 10 % noise and 8.7 / 11.1 / 15.0 % at N = 20,000,
none refused, the interval covering the truth in 79-93 % of cases (Rosenstein there: 17.5 / 12.7 /
21.9 % and 11.7 / 19.7 / 20.6 %, 7-29 % refused). On 28 flows never used to choose the grid:
13.6 / 20.7 / 23.1 % and 7.7 / 13.2 / 16.7 %, coverage 64-82 % (Rosenstein 20.4 / 28.7 / 25.5 % and
16.1 / 27.4 / 30.4 %, 11-36 % refused). It fails where Rosenstein does not, on other flows (clean,
N = 5,000: Laser +213 %, Wang-Sun +88 %, Moore-Spiegel +71 %, Lu-Chen +67 %), and it refuses
nothing: white noise gets a positive exponent, so the surrogate test is what must tell noise from
chaos. On the 43 flows of the catalogue that tuned nothing (truths added 2026-12-18) it is no
better than Rosenstein clean (24.0 against 20.7 % at N = 5,000) and better with noise (22.6 against
29.6 % at 5 %), its interval covering 58-67 %; over all 100 scored flows (``bench_catalogue.py
--all``) 16.0 / 16.8 / 24.5 % at N = 5,000 and 10.2 / 14.3 / 17.6 % at N = 20,000, coverage 67-77 %
(Rosenstein 20.2 / 26.5 / 26.9 % and 15.0 / 25.4 / 26.6 %; docs/lyapunov.md, "The whole catalogue").
Speed: 0.06-0.2 s for the nine runs on a 5,000-sample flow, 0.3 s on a map (short
evolution times).

References
----------
Wolf, Swift, Swinney & Vastano (1985) Physica D 16:285. Rosenstein, Collins & De Luca (1993)
Physica D 65:117.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["WolfResult", "WolfEstimate", "wolf_lle", "wolf_consensus", "wolf_estimate", "CONSENSUS_EVOLVE",
           "CONSENSUS_EPS_MAX", "INTERVAL_FACTOR"]

#: The consensus grid: evolution times as fractions of the Theiler window (the mean period) ...
CONSENSUS_EVOLVE = (0.35, 0.5, 0.75)
#: ... and replacement distances as fractions of the attractor's extent (the largest distance of
#: a delay vector from their mean).  Chosen on the catalogue's default subset (2026-12-18) from
#: evolve 0.25-1.5 and eps_max 0.05-0.4; larger separations bend, smaller ones reach the
#: neighbour distances of a 5,000-sample series and leave few candidates.
CONSENSUS_EPS_MAX = (0.10, 0.15, 0.20)
#: Candidates outside the Theiler window examined per replacement: the query asks for this many
#: nearest neighbours of the fiducial point plus the ``2 w + 1`` points its window can hold, so that
#: a densely sampled smooth series, whose nearest points are all its own recent past, still offers
#: some (with 30 alone, an AR(1) series with a 238-sample window was followed for 3 steps).
CANDIDATES = 30
#: The interval of :func:`wolf_estimate`: the consensus runs' smallest exponent divided by this and
#: their largest times it.  The runs' range alone covered the truth in 43 % of the catalogue
#: subset's cases (36 % on 28 unseen flows); widened by 1.25, in 79-93 % of each cell of the subset
#: and 64-82 % of the unseen flows' (N = 5,000 and 20,000, noise 0-10 %).  A split-conformal
#: calibration on the subset's 56 clean cases at 80 % gives 1.20, rounded up here.
INTERVAL_FACTOR = 1.25


@dataclass
class WolfResult:
    """One run of :func:`wolf_lle`, or the consensus of :func:`wolf_consensus`.

    Attributes
    ----------
    lambda_max : float
        Exponent per unit time (NaN where the pair could not be followed).
    time_followed : float
        Time over which the logarithms were summed (time units).
    replacements : int
        How often the neighbour was replaced.
    log_ratios : ndarray
        ``ln(d1 / d0)`` of every evolution step, in order (their sum over
        ``time_followed`` is the exponent).
    settings : dict
        The run's ``evolve`` (samples), ``eps_max`` (absolute and as a fraction of the extent).
    runs : list of WolfResult
        For the consensus: the runs whose median it is.
    """

    lambda_max: float
    time_followed: float = 0.0
    replacements: int = 0
    log_ratios: np.ndarray = field(default_factory=lambda: np.zeros(0))
    settings: dict = field(default_factory=dict)
    runs: list = field(default_factory=list)

    @property
    def spread(self) -> tuple[float, float]:
        """Smallest and largest exponent of the consensus' runs (NaN, NaN without runs)."""
        v = [r.lambda_max for r in self.runs if math.isfinite(r.lambda_max)]
        return (min(v), max(v)) if v else (math.nan, math.nan)


def _prepare(x, lag: int, m: int):
    """The standardised series' delay vectors, their KD-tree and the attractor's extent (the largest
    distance of a vector from their mean): what every run on one series shares."""
    from scipy.spatial import cKDTree

    from .embedding import delay_embed

    a = np.asarray(x, dtype=float)
    if a.ndim != 1 or a.size < 10 or not np.all(np.isfinite(a)):
        raise ValueError("Wolf's method needs a finite 1-D series of at least 10 samples")
    Y = delay_embed((a - a.mean()) / (a.std() or 1.0), int(m), int(lag))
    return Y, cKDTree(Y), float(np.sqrt(((Y - Y.mean(axis=0)) ** 2).sum(axis=1)).max())


def _query_k(theiler: int, candidates: int, n: int) -> int:
    """Neighbours asked for at a replacement: ``candidates`` plus the points a Theiler window holds."""
    return int(min(int(candidates) + 2 * int(theiler) + 1, n))


class _CandidateTable:
    """The ``k`` nearest neighbours of the fiducial points ``0, evolve, 2 evolve, ...``, queried in blocks.

    The fiducial trajectory visits those points whatever the neighbour does, so their queries need
    not wait for the walk: one batched KD-tree query per block of rows (at most 2**20 distances)
    replaces a query per replacement, and the runs of one evolution time share it.  A row is the
    same answer a query of that point alone gives.
    """

    def __init__(self, tree, Y: np.ndarray, evolve: int, k: int):
        self.tree, self.Y, self.evolve, self.k = tree, Y, int(evolve), int(k)
        self.rows = max(1, (1 << 20) // max(self.k, 1))
        self._blocks: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def row(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        t = i // self.evolve
        b, r = divmod(t, self.rows)
        got = self._blocks.get(b)
        if got is None:
            pts = self.Y[b * self.rows * self.evolve : (b + 1) * self.rows * self.evolve : self.evolve]
            d, j = self.tree.query(pts, k=self.k)
            got = (np.asarray(d).reshape(len(pts), -1), np.asarray(j).reshape(len(pts), -1))
            self._blocks = {b: got}  # one block at a time: the walk only moves forward
        return got[0][r], got[1][r]


def wolf_lle(x, dt: float, lag: int, m: int, theiler: int, evolve: int, eps_max_frac: float = 0.15,
             candidates: int = CANDIDATES) -> WolfResult:
    """Largest exponent of a scalar series by Wolf's fixed-evolution-time method.

    Parameters
    ----------
    x : array_like, shape (N,)
        Uniformly sampled scalar series (standardised here).
    dt : float
        Sampling interval (time units per sample).
    lag, m : int
        Delay (samples) and embedding dimension.
    theiler : int
        Neighbours closer in time than this (samples) are never used.
    evolve : int
        Samples between two measurements of the separation (>= 1).
    eps_max_frac : float
        Separation, as a fraction of the attractor's extent (the largest distance of a
        delay vector from their mean), beyond which the neighbour is replaced.
    candidates : int
        Nearest neighbours of the fiducial point outside its Theiler window examined at a
        replacement (at most; the query asks for ``candidates + 2 theiler + 1``).

    Returns
    -------
    WolfResult
    """
    evolve = int(evolve)
    if evolve < 1:
        raise ValueError("evolve must be at least 1 sample")
    Y, tree, extent = _prepare(x, lag, m)
    table = _CandidateTable(tree, Y, evolve, _query_k(theiler, candidates, len(Y)))
    return _follow(Y, extent, table, dt, lag, m, theiler, evolve, eps_max_frac)


def _follow(Y: np.ndarray, extent: float, table, dt: float, lag: int, m: int, theiler: int, evolve: int,
            eps_max_frac: float) -> WolfResult:
    """One run of :func:`wolf_lle` on prepared delay vectors (:func:`_prepare`) and their candidate table."""
    n = len(Y)
    eps_max = float(eps_max_frac) * extent
    w = int(theiler)
    settings = {"evolve_samples": evolve, "eps_max": eps_max, "eps_max_frac": float(eps_max_frac), "lag": int(lag),
                "m": int(m), "theiler": w}

    def pick(i: int, sep: np.ndarray | None):
        d, j = table.row(i)
        ok = (np.abs(j - i) > w) & (j < n - evolve) & (d > 0) & np.isfinite(d)
        d, j = d[ok], j[ok]
        if not len(j):
            return None, None
        if sep is not None:
            near = np.flatnonzero(d < eps_max)
            if len(near):  # the candidate whose separation turns least away from the old one
                v = Y[j[near]] - Y[i]
                cos = (v @ sep) / (np.sqrt(np.einsum("ij,ij->i", v, v)) * math.sqrt(float(sep @ sep)))
                s = int(near[np.argmax(cos)])
                return int(j[s]), float(d[s])
        return int(j[0]), float(d[0])

    i = 0
    jj, d0 = pick(i, None)
    logs: list[float] = []
    replacements = 0
    if jj is None:
        return WolfResult(math.nan, settings=settings)
    while i + evolve < n and jj + evolve < n:
        i2, j2 = i + evolve, jj + evolve
        sep = Y[j2] - Y[i2]
        d1 = math.sqrt(float(sep @ sep))
        if d1 > 0.0:  # (0: the pair met exactly, a repeated stretch of samples; no ratio, a new neighbour)
            logs.append(math.log(d1 / d0))
        i = i2
        if i + evolve >= n:
            break
        if d1 <= 0.0 or d1 > eps_max or abs(j2 - i) <= w:
            jj, d0 = pick(i, sep if d1 > 0.0 else None)
            replacements += 1
            if jj is None:
                break
        else:
            jj, d0 = j2, d1
    lr = np.asarray(logs)
    t = lr.size * evolve * float(dt)
    lam = float(lr.sum() / t) if t > 0 else math.nan
    return WolfResult(lam, t, replacements, lr, settings)


def wolf_consensus(x, dt: float, lag: int, m: int, theiler: int, evolve_fracs=CONSENSUS_EVOLVE,
                   eps_max_fracs=CONSENSUS_EPS_MAX) -> WolfResult:
    """Median of :func:`wolf_lle` over evolution times and replacement distances.

    ``evolve`` is each fraction of ``theiler`` (the mean period; at least 1 sample; equal
    values run once) and ``eps_max`` each fraction of the attractor's extent. The result's
    ``lambda_max`` is the median of the finite runs' exponents (NaN when none is finite), its
    ``runs`` the runs themselves; ``time_followed`` and ``replacements`` are the medians' run's.
    """
    Y, tree, extent = _prepare(x, lag, m)
    evolves = sorted({max(1, int(round(f * theiler))) for f in evolve_fracs})
    k = _query_k(theiler, CANDIDATES, len(Y))
    runs = []
    for e in evolves:
        table = _CandidateTable(tree, Y, e, k)  # the runs of one evolution time visit the same points
        runs += [_follow(Y, extent, table, dt, lag, m, theiler, e, f) for f in eps_max_fracs]
    fin = [r for r in runs if math.isfinite(r.lambda_max)]
    if not fin:
        return WolfResult(math.nan, runs=runs, settings={"evolve_samples": evolves, "eps_max_fracs": list(eps_max_fracs)})
    lam = float(np.median([r.lambda_max for r in fin]))
    mid = min(fin, key=lambda r: abs(r.lambda_max - lam))
    return WolfResult(lam, mid.time_followed, mid.replacements, mid.log_ratios,
                      {"evolve_samples": evolves, "eps_max_fracs": list(eps_max_fracs), "lag": int(lag), "m": int(m),
                       "theiler": int(theiler)}, runs)


@dataclass
class WolfEstimate:
    """:func:`wolf_estimate`: Wolf's consensus at the automatic settings of :func:`~logcheck.lyapunov.estimate_lle`.

    Attributes
    ----------
    lambda_max : float
        The consensus exponent per unit time (NaN with ``reason`` when refused).
    ci_low, ci_high : float
        The runs' range widened by :data:`INTERVAL_FACTOR` (see there for its coverage).
    lag, embedding_dimension, theiler_window : int
        As :func:`~logcheck.lyapunov.estimate_lle` chose them (samples).
    smoothing_sigma : float
        Gaussian smoothing applied first (samples; 0 = none), as that estimator's noise treatment chose it.
    run_exponents : list of float
        The exponent of every run of the consensus grid.
    rosenstein : float
        Rosenstein's exponent from the same call (NaN when it refused), for comparison.
    reason : str or None
    parameters : dict
        The settings, for the record.
    """

    lambda_max: float
    ci_low: float = math.nan
    ci_high: float = math.nan
    lag: int = 0
    embedding_dimension: int = 0
    theiler_window: int = 0
    smoothing_sigma: float = 0.0
    run_exponents: list = field(default_factory=list)
    rosenstein: float = math.nan
    reason: str | None = None
    parameters: dict = field(default_factory=dict)
    surrogate_p: float = math.nan
    surrogate_lambdas: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return math.isfinite(self.lambda_max)

    @property
    def surrogate_significant(self) -> bool | None:
        """``surrogate_p <= 0.05`` (None when no surrogates were run)."""
        return None if not self.surrogate_lambdas else bool(self.surrogate_p <= 0.05)

    def to_dict(self) -> dict:
        return {"method": "wolf consensus", "lambda_max": self.lambda_max if self.ok else None,
                "ci": [self.ci_low, self.ci_high] if self.ok else None, "lag": self.lag,
                "embedding_dimension": self.embedding_dimension, "theiler_window": self.theiler_window,
                "smoothing_sigma_samples": self.smoothing_sigma, "run_exponents": list(self.run_exponents),
                "rosenstein_lambda_max": self.rosenstein if math.isfinite(self.rosenstein) else None,
                "surrogate_p": self.surrogate_p if self.surrogate_lambdas else None,
                "surrogate_significant": self.surrogate_significant,
                "surrogate_lambdas": [v if math.isfinite(v) else None for v in self.surrogate_lambdas],
                "reason": self.reason, "parameters": dict(self.parameters)}


def wolf_estimate(x, dt: float = 1.0, *, est=None, smooth: bool = True, noise="auto",
                  workers: int = 1, n_surrogates: int = 0, seed: int = 0) -> WolfEstimate:
    """Wolf's consensus (:func:`wolf_consensus`) at the choices of Rosenstein's estimator.

    ``est`` is a :class:`~logcheck.lyapunov.LyapunovEstimate` of ``x`` (its Theiler window,
    lag, noise treatment and embedding dimension are used); without it,
    :func:`~logcheck.lyapunov.estimate_lle` is run once at automatic settings (no surrogates, no
    bootstrap).  With ``smooth`` the series is smoothed as it was there before the consensus runs
    on it.  Refused (NaN, ``reason`` set) where that estimator refused before choosing an
    embedding (too short, not finite, constant), or for a state matrix.  Accuracy on the
    catalogue: see the module docstring and ``docs/lyapunov.md``.

    With ``n_surrogates`` (>= 19 for a test at 0.05), the consensus is also run on that many
    IAAFT surrogates of the series it was run on (same lag, dimension and window; surrogate ``i``
    from ``SeedSequence(seed).spawn(n)[i]``, :data:`~logcheck.lyapunov.surrogates.IAAFT_ITERATIONS`
    iterations).  The test is one-sided in the *lower* tail: a linear stochastic process's
    neighbours separate faster than a deterministic flow's, so chaos shows as an exponent below
    its surrogates'.  ``surrogate_p = (1 + c) / (n + 1)`` with ``c`` the surrogates at or below the
    data's exponent (a NaN one counts as below).  Measured on the catalogue dozen at N = 5,000:
    every flow below all 19 of its surrogates (p = 0.05); white noise p = 0.85, an AR(1) series
    with phi = 0.95 p = 0.15 (``docs/lyapunov.md``).  Beyond the dozen: 39 of 44 further flows
    rejected clean, 38 of 44 with 5 % noise; none of 35 linear noise series (white, AR(1) with phi
    0.5-0.99, a resonant AR(2), pink noise); a quasi-periodic signal is rejected, with an exponent
    near zero.
    """
    from .estimate import _smooth, estimate_lle

    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        return WolfEstimate(math.nan, reason="Wolf's consensus takes a scalar series (delay-embedded), not a state")
    if est is None:
        est = estimate_lle(a, dt, n_surrogates=0, n_boot=0, sensitivity=False, workers=workers, noise=noise)
    lag, m, w = int(est.lag or 0), int(est.embedding_dimension or 0), int(est.theiler_window or 0)
    if lag < 1 or m < 1:
        return WolfEstimate(math.nan, reason=est.reason or "no embedding chosen")
    width = float(est.parameters.get("noise_smoothing_sigma_samples") or 0.0) if smooth else 0.0
    series = _smooth(a - a.mean(), width) if width > 0 else a
    try:
        res = wolf_consensus(series, float(est.dt), lag, m, w)
    except ValueError as exc:
        return WolfEstimate(math.nan, lag=lag, embedding_dimension=m, theiler_window=w, reason=str(exc))
    runs = [r.lambda_max for r in res.runs]
    lo, hi = res.spread
    out = WolfEstimate(res.lambda_max, lag=lag, embedding_dimension=m, theiler_window=w, smoothing_sigma=width,
                       run_exponents=runs, rosenstein=est.lambda_max if est.ok else math.nan,
                       parameters={"evolve_samples": res.settings.get("evolve_samples"),
                                   "eps_max_fracs": res.settings.get("eps_max_fracs"),
                                   "interval_factor": INTERVAL_FACTOR, "candidates": CANDIDATES,
                                   "time_followed": res.time_followed, "replacements": res.replacements})
    if not out.ok:
        out.reason = "no neighbour pair could be followed"
        return out
    # an interval in the exponent's own sign: the range of the runs widened by the factor on each side
    out.ci_low = lo / INTERVAL_FACTOR if lo > 0 else lo * INTERVAL_FACTOR
    out.ci_high = hi * INTERVAL_FACTOR if hi > 0 else hi / INTERVAL_FACTOR
    if n_surrogates:
        from .surrogates import IAAFT_ITERATIONS, make_surrogates

        lams = [wolf_consensus(sx, float(est.dt), lag, m, w).lambda_max
                for sx in make_surrogates(series, int(n_surrogates), kind="iaaft", seed=seed, max_iter=IAAFT_ITERATIONS)]
        below = sum(1 for v in lams if not (math.isfinite(v) and v > out.lambda_max))
        out.surrogate_lambdas = lams
        out.surrogate_p = (1 + below) / (len(lams) + 1)
        out.parameters.update({"surrogates": int(n_surrogates), "surrogate_kind": "iaaft", "surrogate_seed": int(seed),
                               "surrogate_iaaft_iterations": IAAFT_ITERATIONS, "surrogate_tail": "lower"})
    return out
