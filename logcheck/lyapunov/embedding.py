"""Delay embedding and the automatic choice of its parameters.

Functions
---------
delay_embed
    Delay vectors ``[x(i), x(i+lag), ..., x(i+(m-1) lag)]`` of a scalar series.
acf
    Autocorrelation of the de-meaned series (FFT, O(N log N)).
mutual_information
    Average mutual information ``I(lag)`` on equiprobable (rank) bins.
auto_lag
    First minimum of the average mutual information, with a map detector
    (lag 1 when the series decorrelates within one sample) and a fallback to
    the autocorrelation ``1/e`` rule.
mean_period, theiler_window
    Mean period ``1 / (power-weighted mean frequency)`` in samples, and the
    Theiler window derived from it.
cao_e1e2, auto_dimension
    Cao's (1997) averaged false-neighbour statistics E1(d), E2(d) and the
    embedding dimension read from them (capped).

Every series is de-meaned before anything else: a large offset (altitude,
position) must not change the chosen lag (a non-centred autocorrelation is
what makes nolds' automatic lag run away on the logistic map).

Checked against (natural log, see ``tests/test_lyapunov_embedding.py``):
logistic map r = 4 and Henon 1.4/0.3 give lag 1 and m = 2; Lorenz 10/28/8/3
x at dt = 0.01 gives lag 14-18 (first AMI minimum; Fraser & Swinney report
~16-18 for this sampling), m = 3-4, mean period 70-90 samples.

References
----------
Fraser, A. M. & Swinney, H. L. (1986). Phys. Rev. A 33, 1134 (AMI lag).
Cao, L. (1997). Physica D 110, 43-50 (E1/E2 embedding dimension).
Theiler, J. (1986). Phys. Rev. A 34, 2427 (exclusion of temporal neighbours).
Rosenstein, M. T., Collins, J. J. & De Luca, C. J. (1993). Physica D 65, 117
(mean period as the Theiler window).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "delay_embed",
    "acf",
    "mutual_information",
    "auto_lag",
    "mean_period",
    "theiler_window",
    "cao_e1e2",
    "auto_dimension",
]

#: Largest number of samples the parameter-selection helpers look at.  Longer
#: series use their leading part (AMI, mean period) or a strided subset of
#: reference points (Cao); the statistics converge long before this.
SELECTION_MAX_N = 200_000
#: Reference vectors of Cao's statistics (evenly spaced; every vector is a candidate neighbour).
#: E1 is a mean distance ratio, so 1,000 references settle it: on the benchmark log's nine per-phase
#: series (5,400-27,000 samples) 1,000 and 2,000 chose the same dimension everywhere, and the
#: reference systems (logistic, Henon, Lorenz) keep theirs.
CAO_REFERENCE_POINTS = 1_000


def _as_1d(x) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"expected a 1-D series, got shape {a.shape}")
    return a


def delay_embed(x, m: int, lag: int) -> np.ndarray:
    """Delay vectors of a scalar series.

    Parameters
    ----------
    x : array_like, shape (N,)
        Uniformly sampled series.
    m : int
        Embedding dimension (>= 1).
    lag : int
        Delay in samples (>= 1).

    Returns
    -------
    numpy.ndarray, shape (N - (m - 1) * lag, m)
        Row ``i`` is ``[x[i], x[i + lag], ..., x[i + (m - 1) lag]]``
        (a C-contiguous float64 copy).

    Raises
    ------
    ValueError
        If the series is too short for one vector or ``m``/``lag`` < 1.
    """
    a = _as_1d(x)
    m = int(m)
    lag = int(lag)
    if m < 1 or lag < 1:
        raise ValueError(f"m and lag must be >= 1 (got m={m}, lag={lag})")
    n = a.size - (m - 1) * lag
    if n < 1:
        raise ValueError(f"series of {a.size} samples is too short for m={m}, lag={lag}")
    out = np.empty((n, m), dtype=np.float64)
    for c in range(m):
        out[:, c] = a[c * lag : c * lag + n]
    return out


def acf(x, max_lag: int) -> np.ndarray:
    """Autocorrelation of the de-meaned series for lags ``0..max_lag``.

    Uses the biased estimator (divided by N) through a zero-padded FFT.
    A constant series returns NaN for every lag > 0.
    """
    a = _as_1d(x)
    a = a - a.mean()
    n = a.size
    max_lag = int(min(max_lag, n - 1))
    nfft = 1 << int(math.ceil(math.log2(max(2 * n - 1, 2))))
    f = np.fft.rfft(a, nfft)
    r = np.fft.irfft(f * np.conj(f), nfft)[: max_lag + 1]
    if r[0] <= 0:
        out = np.full(max_lag + 1, np.nan)
        out[0] = 1.0
        return out
    return r / r[0]


def _rank_bins(a: np.ndarray, nbins: int) -> np.ndarray:
    order = np.argsort(a, kind="stable")
    ranks = np.empty(a.size, dtype=np.int64)
    ranks[order] = np.arange(a.size)
    return (ranks * nbins) // a.size


def mutual_information(x, max_lag: int, bins: int | None = None) -> np.ndarray:
    """Average mutual information ``I(x(t); x(t+lag))`` in nats for lags ``0..max_lag``.

    The values are binned on equiprobable bins (ranks), which makes the
    estimate invariant under monotone transformations and robust to outliers.

    Parameters
    ----------
    x : array_like, shape (N,)
    max_lag : int
    bins : int, optional
        Number of bins per axis; default ``clip(sqrt(N / 20), 8, 32)``.
    """
    a = _as_1d(x)[:SELECTION_MAX_N]
    n = a.size
    max_lag = int(min(max_lag, n - 2))
    if bins is None:
        bins = int(np.clip(np.sqrt(n / 20.0), 8, 32))
    b = _rank_bins(a, bins)
    out = np.empty(max_lag + 1)
    for lag in range(max_lag + 1):
        u = b[: n - lag]
        v = b[lag:]
        joint = np.bincount(u * bins + v, minlength=bins * bins).astype(np.float64)
        joint /= joint.sum()
        pu = joint.reshape(bins, bins).sum(1)
        pv = joint.reshape(bins, bins).sum(0)
        outer = np.outer(pu, pv).ravel()
        nz = joint > 0
        out[lag] = float(np.sum(joint[nz] * np.log(joint[nz] / outer[nz])))
    return out


def auto_lag(x, max_lag: int | None = None, map_threshold: float = 1.0 / math.e) -> tuple[int, str]:
    """Embedding delay in samples.

    Rules, in order:

    1. *Map detector*: if the de-meaned autocorrelation at lag 1 is below
       ``map_threshold`` (signed: the series decorrelates or alternates within
       one sample, as maps and white noise do; a negative ``r(1)``, as of the
       piecewise-linear Lozi map, -0.50, counts as a map), return 1.  Only the
       samples are looked at, never the time unit, so ``dt = 1`` and a time
       column of step 1 give the same lag.
    2. The first local minimum of the average mutual information
       (Fraser & Swinney 1986) within ``max_lag``.
    3. Fallback: the first lag at which the autocorrelation falls below
       ``1/e`` (Rosenstein et al. 1993), or ``max_lag``.

    Parameters
    ----------
    x : array_like, shape (N,)
    max_lag : int, optional
        Largest delay considered; default ``min(N // 20, 500)`` (>= 1).

    Returns
    -------
    lag : int
    method : str
        ``"acf-map"``, ``"ami-first-minimum"``, ``"acf-1/e"`` or ``"max_lag"``.

    Notes
    -----
    Checked on: logistic r = 4, Henon x and Lozi x (lag 1, rule 1; Lozi got
    lag 17 from the AMI before the rule was signed); Lorenz x at dt = 0.01
    (first AMI minimum at 15-18 samples).
    """
    a = _as_1d(x)
    n = a.size
    if max_lag is None:
        max_lag = max(1, min(n // 20, 500))
    max_lag = int(max(1, min(max_lag, n - 2)))
    r = acf(a[:SELECTION_MAX_N], max_lag)
    # signed: a flow sampled at >= 3 points per period has r(1) well above 1/e, while a map
    # that alternates (Lozi: r(1) = -0.50) is as far from smooth as one that decorrelates
    if not np.isfinite(r[1]) or r[1] < map_threshold:
        return 1, "acf-map"
    ami = mutual_information(a, max_lag)
    # first local minimum of the 3-point smoothed curve (the estimator wiggles
    # slightly; broad minima are flat, so no absolute tolerance is used)
    sm = ami.copy()
    if ami.size >= 3:
        sm[1:-1] = (ami[:-2] + ami[1:-1] + ami[2:]) / 3.0
    for lag in range(1, max_lag):
        if sm[lag] <= sm[lag - 1] and sm[lag] < sm[lag + 1]:
            return int(lag), "ami-first-minimum"
    below = np.nonzero(r < 1.0 / math.e)[0]
    if below.size:
        return int(max(1, below[0])), "acf-1/e"
    return int(max_lag), "max_lag"


def mean_period(x) -> float:
    """Mean period in samples: ``1 / sum(f P(f)) / sum(P(f))`` of the de-meaned series.

    The power spectrum is the plain periodogram (no DC term) of at most
    :data:`SELECTION_MAX_N` leading samples.  Returns ``inf`` for a constant series.
    """
    a = _as_1d(x)[:SELECTION_MAX_N]
    a = a - a.mean()
    p = np.abs(np.fft.rfft(a)) ** 2
    f = np.fft.rfftfreq(a.size)
    p[0] = 0.0
    tot = p.sum()
    if not np.isfinite(tot) or tot <= 0:
        return math.inf
    fm = float(np.sum(f * p) / tot)
    return 1.0 / fm if fm > 0 else math.inf


def theiler_window(x, minimum: int = 2) -> int:
    """Theiler window in samples: the mean period rounded up, at least ``minimum`` (never 0 or 1)."""
    mp = mean_period(x)
    if not math.isfinite(mp):
        return int(minimum)
    return int(max(minimum, math.ceil(mp)))


def cao_e1e2(x, lag: int, max_dim: int = 10, theiler: int = 0, n_ref: int = CAO_REFERENCE_POINTS, seed: int = 0, workers: int = -1,
             stop_at: float | None = None):
    """Cao's averaged false-neighbour statistics.

    For each dimension ``d = 1..max_dim`` the nearest neighbour (maximum norm,
    outside the Theiler window) of a reference vector in dimension ``d`` is
    found; ``a(i, d)`` is the ratio of their distances in ``d + 1`` and ``d``
    dimensions.  ``E(d)`` is its mean, ``E1(d) = E(d+1) / E(d)``; ``E2(d)``
    does the same for the single new coordinate and stays near 1 for noise.

    Parameters
    ----------
    x : array_like, shape (N,)
    lag : int
    max_dim : int
    theiler : int
        Temporal neighbours ``|i - j| <= theiler`` are excluded.
    n_ref : int
        Number of reference vectors (evenly spaced); all vectors are candidates.
    seed : int
        Unused (kept for a stable signature; the reference set is deterministic).
    stop_at : float, optional
        Stop as soon as ``E1(d) >= stop_at`` (the remaining entries are not computed).

    Returns
    -------
    E1, E2 : numpy.ndarray, shape (max_dim - 1,)
        ``E1[d-1]`` is ``E1(d)`` for ``d = 1..max_dim-1``.
    """
    from .rosenstein import nearest_neighbors

    a = _as_1d(x)[:SELECTION_MAX_N]
    a = a - a.mean()
    lag = int(lag)
    E = []
    Es = []
    for d in range(1, max_dim + 1):
        n_vec = a.size - d * lag  # vectors that also have a (d+1)-th coordinate
        if n_vec < 2 * theiler + 10:
            break
        Y = np.empty((n_vec, d))
        for c in range(d):
            Y[:, c] = a[c * lag : c * lag + n_vec]
        step = max(1, n_vec // n_ref)
        ref = np.arange(0, n_vec, step)
        nn, dist = nearest_neighbors(Y, theiler, ref=ref, p=np.inf, workers=workers, exclude_zero=True)
        ok = nn >= 0
        i = ref[ok]
        j = nn[ok]
        dd = dist[ok]
        extra = np.abs(a[i + d * lag] - a[j + d * lag])
        d_next = np.maximum(dd, extra)
        E.append(float(np.mean(d_next / dd)))
        Es.append(float(np.mean(extra)))
        if stop_at is not None and len(E) >= 2 and E[-1] / E[-2] >= stop_at:
            break
    E = np.asarray(E)
    Es = np.asarray(Es)
    if E.size < 2:
        return np.array([]), np.array([])
    return E[1:] / E[:-1], Es[1:] / Es[:-1]


def auto_dimension(
    x,
    lag: int,
    max_dim: int = 8,
    theiler: int = 0,
    threshold: float = 0.9,
    min_dim: int = 2,
    n_ref: int = CAO_REFERENCE_POINTS,
    workers: int = -1,
) -> tuple[int, dict]:
    """Embedding dimension from Cao's E1 statistic.

    The dimension is the smallest ``d`` with ``E1(d) >= threshold``
    (E1 has saturated: adding a coordinate no longer separates false
    neighbours), clipped to ``[min_dim, max_dim]``.  When E1 never saturates
    (noise, or too few data) ``max_dim`` is returned and the info says so.

    Returns
    -------
    m : int
    info : dict
        ``{"method": "cao", "E1": [...], "E2": [...], "saturated": bool}``.

    Notes
    -----
    Checked on: logistic r = 4 (m = 2 after the floor ``min_dim``), Henon x
    (m = 2), Lorenz x at dt = 0.01, lag ~16 (m = 3).
    """
    e1, e2 = cao_e1e2(x, lag, max_dim=max_dim + 1, theiler=theiler, n_ref=n_ref, workers=workers, stop_at=threshold)
    info = {"method": "cao", "E1": [float(v) for v in e1], "E2": [float(v) for v in e2], "saturated": False}
    m = max_dim
    for d, v in enumerate(e1, start=1):
        if np.isfinite(v) and v >= threshold:
            m = d
            info["saturated"] = True
            break
    return int(min(max(m, min_dim), max_dim)), info
