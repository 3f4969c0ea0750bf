"""Pooled (ensemble) Rosenstein divergence and local dynamic stability over declared horizons.

A controlled aircraft is not a chaotic attractor.  What a short, noisy,
closed-loop flight series supports is a *finite-time local divergence rate*:
how fast neighbouring states of the controlled motion separate over a fixed,
declared horizon.  This is how the gait-stability literature treats human
walking (Dingwell & Cusumano 2000; Bruijn et al. 2013): a short-horizon
exponent ``lambda_S`` over about one characteristic time, a long-horizon
exponent ``lambda_L`` over a later window, many short cycles pooled, and the
same embedding and horizons for every condition compared.

Pooling
-------
Every segment (a hover piece, a takeoff, one flight of a cable group) is
delay-embedded on its own.  Nearest neighbours are searched over *all*
segments together: a neighbour may come from any segment, the Theiler
exclusion applies only within a segment, and a pair is followed only while
both of its points stay inside their own segments.  The mean log distance at
each horizon averages all valid pairs.  References and neighbours must both
reach the short horizon, so the pairs behind ``lambda_S`` are the same at
every step of its window.

Uncertainty
-----------
The reference points are grouped into *units*: a short segment is one unit,
a long one is cut into blocks of consecutive reference points.  The
bootstrap resamples units with replacement (neighbours kept) and refits both
slopes; the percentile interval is reported.  Significance comes from
surrogates run through the same pipeline with the same parameters:
IAAFT (linear Gaussian process with the data's spectrum and amplitude
distribution) and AR-residual surrogates (an AR model fitted to each segment,
driven by its own shuffled residuals: a linear, noise-driven closed loop, the
natural null for a position hold).  ``lambda_S`` is positive even for white
noise, so it is always reported beside the surrogates' mean and the excess
over it.

Validation (``tests/test_lyapunov_pooled.py``)
----------------------------------------------
* Lorenz x (dt = 0.01) cut into 20 segments of 300 samples: the pooled
  estimate over the linear region agrees with the long-series estimate
  within its CI; pooled and one-segment curves coincide for one segment.
* White noise, AR(1) and a noise-driven PD-controlled mass sampled at 10 Hz
  (a hovering drone's position hold) are not significant against either null.
* Known limitations: with a few hundred reference points the CI of
  ``lambda_S`` is wide (tens of percent); ``lambda_L`` needs pairs that
  survive ``5`` characteristic times, which short phases often do not give.

References
----------
Rosenstein, M. T., Collins, J. J. & De Luca, C. J. (1993). Physica D 65, 117-134.
Dingwell, J. B. & Cusumano, J. P. (2000). Chaos 10, 848-863.
Bruijn, S. M., Meijer, O. G., Beek, P. J. & van Dieen, J. H. (2013).
J. R. Soc. Interface 10, 20120999.
Schreiber, T. & Schmitz, A. (1996). Phys. Rev. Lett. 77, 635.
Besag, J. & Clifford, P. (1991). Sequential Monte Carlo p-values. Biometrika 78, 301-304.

Size: about 820 lines (some 180 of docstrings): one algorithm, the pooled local-stability estimate,
with the two surrogate nulls and the sequential stop that decide its verdict; splitting the nulls
from the estimate would spread one decision rule over two modules.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

# IAAFT iterations per surrogate, the same in the pooled and the per-phase tests (measured in surrogates.py)
from .surrogates import IAAFT_ITERATIONS

__all__ = [
    "EstimatorChoice",
    "PooledCurve",
    "LocalStability",
    "choose_parameters",
    "pooled_divergence",
    "estimate_local_stability",
    "ar_residual_surrogate",
    "fit_ar",
    "pooled_mean_period",
    "MIN_REFERENCE_POINTS",
]

#: Default floor of reference points (pairs followed to the short horizon) for an estimate.
MIN_REFERENCE_POINTS = 10
#: Bounds on what a choice may ask for (sizes are bounded before any work).
MAX_DIMENSION = 12
MAX_LAG = 500
MAX_HORIZON_STEPS = 2000
#: Reference points used at most for the estimate and for each surrogate (evenly spaced);
#: beyond them more references only shrink an interval that the data's own variability dominates.
#: A surrogate needs only its mean slope: on the analyze benchmark's 540 s hover (p, z, yaw;
#: 39-99 surrogates per null) 1,500 instead of 3,000 moved the surrogates' mean lambda_S by
#: under 0.5 % and the p-values within their Monte Carlo error, at 20-30 % less cost.
MAX_REFERENCE_POINTS = 8_000
SURROGATE_REFERENCE_POINTS = 1_500
#: Sequential surrogate test: a null stops once this many surrogates reach the data, or more
#: where the test could still reach 0.05 (5 of 99; :func:`.surrogate_test.sequential_stop`).
SEQUENTIAL_STOP = 3
#: Long horizon in characteristic times (start, end).
LONG_HORIZON_PERIODS = (2.0, 5.0)


@dataclass
class EstimatorChoice:
    """The parameters of one (phase type, channel) estimate, shared by every scope compared.

    Attributes
    ----------
    dt : float
        Sampling interval of the uniform series (s).
    lag, m, theiler : int
        Delay (samples), embedding dimension, Theiler window (samples, within a segment).
    period_s : float
        Characteristic time of the channel: its mean period (1 / mean frequency of the
        periodogram, averaged over segments), in seconds.
    horizon_s, horizon_l : tuple of float
        ``[start, end]`` of the short and long fit windows, seconds.
    min_reference_points : int
        Fewest reference points with a neighbour, both reaching the short horizon.
    chosen_from : str
        What the choice was made on (e.g. ``"pooled data of this log"``).
    """

    dt: float
    lag: int
    m: int
    theiler: int
    period_s: float
    horizon_s: tuple[float, float]
    horizon_l: tuple[float, float]
    min_reference_points: int = MIN_REFERENCE_POINTS
    chosen_from: str = "pooled data"

    def __post_init__(self) -> None:
        from ..errors import LogcheckError

        self.dt = float(self.dt)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise LogcheckError(f"estimator: dt must be a positive number of seconds (got {self.dt!r})")
        for name, hi in (("lag", MAX_LAG), ("m", MAX_DIMENSION), ("theiler", 100_000),
                         ("min_reference_points", 10_000_000)):
            v = int(getattr(self, name))
            lo = 0 if name == "theiler" else 1
            if not lo <= v <= hi:
                raise LogcheckError(f"estimator: {name} = {v} is out of range ({lo}..{hi})")
            setattr(self, name, v)
        self.horizon_s = (float(self.horizon_s[0]), float(self.horizon_s[1]))
        self.horizon_l = (float(self.horizon_l[0]), float(self.horizon_l[1]))
        for name in ("horizon_s", "horizon_l"):
            a, b = getattr(self, name)
            if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b and b / self.dt <= MAX_HORIZON_STEPS):
                raise LogcheckError(f"estimator: {name} = [{a}, {b}] s must satisfy 0 <= start < end "
                                    f"<= {MAX_HORIZON_STEPS} samples")

    @property
    def steps_s(self) -> tuple[int, int]:
        """Short window in samples (start, end), end >= start + 2."""
        a = int(round(self.horizon_s[0] / self.dt))
        return a, max(a + 2, int(round(self.horizon_s[1] / self.dt)))

    @property
    def steps_l(self) -> tuple[int, int]:
        a = int(round(self.horizon_l[0] / self.dt))
        return a, max(a + 2, int(round(self.horizon_l[1] / self.dt)))

    @property
    def window(self) -> int:
        """Embedding window ``(m - 1) * lag`` in samples."""
        return (self.m - 1) * self.lag

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["horizon_s"] = list(self.horizon_s)
        d["horizon_l"] = list(self.horizon_l)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "EstimatorChoice":
        from ..errors import LogcheckError

        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - names)
        if unknown:
            raise LogcheckError(f"estimator: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(names))})")
        missing = sorted(n for n in ("dt", "lag", "m", "theiler", "period_s", "horizon_s", "horizon_l") if n not in d)
        if missing:
            raise LogcheckError(f"estimator: missing key(s) {', '.join(missing)}")
        try:
            return cls(**d)
        except (TypeError, ValueError, IndexError) as exc:
            raise LogcheckError(f"estimator: {' '.join(str(exc).split())}") from None


# ----------------------------------------------------------------------------- parameter choice


def _segments(segments) -> list[np.ndarray]:
    out = []
    for s in segments:
        a = np.asarray(s, dtype=np.float64).ravel()
        if a.size and np.isfinite(a).all():
            out.append(a)
    return out


def pooled_mean_period(segs: list[np.ndarray]) -> float:
    """Mean period in samples from the length-weighted average of the segments' mean frequencies."""
    num = den = 0.0
    for a in segs:
        if a.size < 4:
            continue
        b = a - a.mean()
        p = np.abs(np.fft.rfft(b)) ** 2
        p[0] = 0.0
        tot = p.sum()
        if not tot > 0:
            continue
        f = np.fft.rfftfreq(b.size)
        num += a.size * float(np.sum(f * p) / tot)
        den += a.size
    if den == 0 or num <= 0:
        return math.inf
    return den / num


def _pooled_acf(segs: list[np.ndarray], max_lag: int) -> np.ndarray:
    """Autocorrelation averaged over segments (weighted by the pairs each contributes).

    Each segment's lagged products come from one real FFT of the zero-padded
    segment, not from a BLAS call per lag: the former loop of ``numpy.dot``
    took 2.7 ms for a 27,000-sample cell alone but 90 ms in the main process
    of ``analyze --jobs 2``, whose BLAS threads competed with the two workers
    (the FFT takes 2.5 ms either way), and its last bits depended on the BLAS
    thread count.  It agrees with the direct sums to 1e-15 (300 random AR(1)
    pools, no first lag below ``1/e`` moved); only that lag is read from it.
    """
    num = np.zeros(max_lag + 1)
    den = np.zeros(max_lag + 1)
    for a in segs:
        b = a - a.mean()
        top = min(max_lag, b.size - 1)
        nfft = 1 << int(b.size + top).bit_length()  # a power of two >= size + top + 1: no wrap-around
        f = np.fft.rfft(b, nfft)
        s = np.fft.irfft(f.real ** 2 + f.imag ** 2, nfft)
        v = float(s[0])
        if not v > 0:
            continue
        num[: top + 1] += s[: top + 1] / v * b.size
        den[: top + 1] += b.size
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


def choose_parameters(segments: Sequence, dt: float, *, m: int | None = None, lag: int | None = None,
                      theiler: int | None = None, min_reference_points: int = MIN_REFERENCE_POINTS,
                      chosen_from: str = "pooled data") -> EstimatorChoice:
    """Choose lag, dimension, Theiler window and horizons once from pooled segments.

    Rules (each can be overridden):

    * characteristic time ``T``: mean period of the pooled periodogram (samples);
    * lag: first lag where the pooled autocorrelation falls below ``1/e`` (1 when
      the series decorrelates within a sample, as maps and noise do), at most ``T/4``;
    * dimension: Cao's E1 on the concatenated segments (2..6), default 4 when the
      data are too few for the statistic;
    * ``T``, the short horizon and the embedding window ``(m-1) lag`` are each capped
      at a quarter of the median segment, so a median segment keeps reference
      points that reach the horizon;
    * Theiler window: ``ceil(T)``, at most a quarter of the median segment;
    * horizons: short ``[0, T]``, long ``[2 T, 5 T]`` (seconds).
    """
    from .embedding import CAO_REFERENCE_POINTS, auto_dimension

    segs = _segments(segments)
    if not segs:
        raise ValueError("no finite segment to choose parameters from")
    lens = np.array([a.size for a in segs])
    med = int(np.median(lens))
    longest = int(lens.max())
    T = pooled_mean_period(segs)
    if not math.isfinite(T):
        T = 4.0
    # One characteristic time must fit a median segment several times over, or no pair
    # of neighbours would be followed that far: T <= median length / 4.
    T = float(min(max(T, 2.0), max(2.0, med / 4.0)))
    if lag is None:
        r = _pooled_acf(segs, int(min(MAX_LAG, max(2, longest // 3))))
        below = np.nonzero(np.isfinite(r) & (r < 1.0 / math.e))[0]
        lag = int(below[0]) if below.size else int(max(1, T // 4))
        lag = int(max(1, min(lag, max(1, int(T // 4)))))
    if m is None:
        conc = np.concatenate([a - a.mean() for a in segs])
        if conc.size >= 200:
            try:
                m, _ = auto_dimension(conc, lag, max_dim=6, theiler=int(math.ceil(T)), min_dim=2, workers=1,
                                      n_ref=CAO_REFERENCE_POINTS)
            except (ValueError, IndexError):
                m = 4
        else:
            m = 3
    m = int(m)
    # Keep room in a median segment for reference points that reach the short horizon.
    ks = int(max(2, round(T)))
    # ... and the embedding window too: a median segment keeps at least half its samples as references.
    while m > 2 and (m - 1) * lag > med / 4.0:
        m -= 1
    while lag > 1 and (m - 1) * lag > med / 4.0:
        lag -= 1
    ks = int(max(2, min(ks, longest - (m - 1) * lag - 2)))
    if theiler is None:
        theiler = int(min(math.ceil(T), max(1, med // 4)))
    period_s = T * dt
    hs = (0.0, ks * dt)
    hl = (LONG_HORIZON_PERIODS[0] * period_s, max(LONG_HORIZON_PERIODS[1] * period_s,
                                                  LONG_HORIZON_PERIODS[0] * period_s + 2 * dt))
    return EstimatorChoice(dt=dt, lag=int(lag), m=m, theiler=int(theiler), period_s=period_s, horizon_s=hs,
                           horizon_l=hl, min_reference_points=int(min_reference_points), chosen_from=chosen_from)


# ----------------------------------------------------------------------------- divergence


@dataclass
class PooledCurve:
    """Mean log divergence of pooled segments, with per-unit sums for resampling.

    ``mean[k]`` is the mean of ``ln d`` over valid pairs at step ``k`` (NaN where
    none), ``count[k]`` how many; ``unit_sum``/``unit_count`` hold the same per
    resampling unit (shape ``(n_units, K + 1)``).
    """

    dt: float
    mean: np.ndarray
    count: np.ndarray
    unit_sum: np.ndarray
    unit_count: np.ndarray
    n_reference_points: int
    n_segments: int
    n_segments_used: int

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.mean.size) * self.dt


def _embed_all(segs: list[np.ndarray], m: int, lag: int):
    """Delay vectors of every segment stacked, with segment id and steps left in the segment."""
    blocks, seg_id, loc, rem = [], [], [], []
    w = (m - 1) * lag
    for s, a in enumerate(segs):
        n = a.size - w
        if n <= 0:
            continue
        Y = np.lib.stride_tricks.sliding_window_view(a, w + 1)[:, ::lag] if lag > 0 else a[:, None]
        blocks.append(np.ascontiguousarray(Y[:n]))
        seg_id.append(np.full(n, s, dtype=np.int64))
        loc.append(np.arange(n, dtype=np.int64))
        rem.append(np.arange(n - 1, -1, -1, dtype=np.int64))
    if not blocks:
        return None
    return (np.concatenate(blocks), np.concatenate(seg_id), np.concatenate(loc), np.concatenate(rem))


def _neighbours(Y, seg, loc, eligible, theiler, workers, refs=None):
    """Nearest valid neighbour (index into ``Y``, or -1) of each reference among the eligible points.

    ``refs`` (indices into ``Y``, all eligible) default to every eligible point.

    Neighbours come from the eligible points, excluding those of the reference's
    own segment within ``theiler`` steps.  Where it pays
    (:func:`logcheck.lyapunov.neighbors.blocked_pays`) the search is the blocked
    exact one of :func:`logcheck.lyapunov.nnblock.blocked_nn` (the Theiler band
    of a reference is a contiguous run of the eligible points, which are
    consecutive within a segment); references with an exact or near tie go to
    the k-d tree search on a padded copy
    (:func:`logcheck.lyapunov.neighbors.padded_search`, the search used before),
    so that every answer is the one that search gives.  Measured against it in
    ``benchmarks/bench_neighbors.py``; identical answers on every call of the
    five logs checked (``tests/test_neighbors.py`` for the segment rules).
    """
    from .neighbors import blocked_pays, padded_positions, padded_search
    from .nnblock import blocked_nn

    refs = eligible if refs is None else refs
    if eligible.size < 2:
        return np.full(refs.size, -1, dtype=np.int64)
    if eligible.size <= BRUTE_FORCE_MAX:
        return _neighbours_brute(Y, seg, loc, eligible, theiler, refs)
    pos = padded_positions(seg, theiler)
    if not blocked_pays(eligible.size, Y.shape[1], theiler) or not np.isfinite(Y[eligible]).all():
        return padded_search(Y, pos, eligible, theiler, workers, refs)
    pe = pos[eligible]
    lo = np.searchsorted(pe, pos[refs] - theiler, side="left")
    hi = np.searchsorted(pe, pos[refs] + theiler, side="right")
    j, _, tie, _, _ = blocked_nn(Y[eligible], Y[refs], lo, hi, exclude_zero=True)
    out = np.where(j >= 0, eligible[np.maximum(j, 0)], -1)
    redo = np.nonzero(tie > 0)[0]
    if redo.size:
        out[redo] = padded_search(Y, pos, eligible, theiler, workers, refs, redo)
    return out


#: Up to this many candidate points the neighbours are found from the full distance matrix
#: (exact, and cheaper than building and querying a tree for short flight phases).
BRUTE_FORCE_MAX = 400


def _neighbours_brute(Y, seg, loc, eligible, theiler, refs):
    """Exact nearest valid neighbours by direct distances (same rules as :func:`_neighbours`)."""
    C = Y[eligible]
    out = np.full(refs.size, -1, dtype=np.int64)
    step = int(max(1, (4 << 20) // max(1, eligible.size)))
    for a in range(0, refs.size, step):
        r = refs[a : a + step]
        diff = Y[r][:, None, :] - C[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)
        bad = (seg[r][:, None] == seg[eligible][None, :]) & (np.abs(loc[r][:, None] - loc[eligible][None, :]) <= theiler)
        bad |= ~(d2 > 0)
        d2[bad] = np.inf
        j = np.argmin(d2, axis=1)
        ok = np.isfinite(d2[np.arange(r.size), j])
        out[a : a + step][ok] = eligible[j[ok]]
    return out


def pooled_divergence(segments: Sequence, choice: EstimatorChoice, *, k_max: int | None = None,
                      workers: int = 1, block_len: int | None = None, units: bool = True,
                      max_reference_points: int | None = None) -> PooledCurve:
    """Pooled Rosenstein divergence curve of ``segments`` under ``choice`` (steps 0..k_max).

    ``units=False`` skips the per-unit sums (nothing to resample, e.g. for surrogates).
    ``max_reference_points`` caps the references (evenly spaced over the pooled
    data; every eligible point stays a candidate neighbour), which bounds the cost
    of long, densely sampled phases.
    """
    segs = _segments(segments)
    ks = choice.steps_s[1]
    if k_max is None:
        k_max = max(ks, choice.steps_l[1])
    k_max = int(min(k_max, MAX_HORIZON_STEPS))
    emb = _embed_all(segs, choice.m, choice.lag)
    empty = PooledCurve(choice.dt, np.full(k_max + 1, np.nan), np.zeros(k_max + 1, np.int64),
                        np.zeros((0, k_max + 1)), np.zeros((0, k_max + 1)), 0, len(segs), 0)
    if emb is None:
        return empty
    Y, seg, loc, rem = emb
    eligible = np.flatnonzero(rem >= ks)
    refs = eligible
    if max_reference_points is not None and eligible.size > max_reference_points:
        refs = eligible[np.unique(np.linspace(0, eligible.size - 1, int(max_reference_points)).round().astype(np.int64))]
    nn = _neighbours(Y, seg, loc, eligible, choice.theiler, workers, refs=refs)
    ok = nn >= 0
    i, j = refs[ok], nn[ok]
    if i.size == 0:
        return empty
    if block_len is None:
        block_len = int(max(4, ks, choice.theiler // 2))
    # Units: (segment, block of reference positions); renumbered densely.
    unit_key = seg[i] * (10**9) + loc[i] // block_len
    _, unit = np.unique(unit_key, return_inverse=True)
    n_units = int(unit.max()) + 1
    lim = np.minimum(rem[i], rem[j])
    K = int(min(k_max, lim.max()))
    # Scalar series of all segments end to end: vector v starts at start[v] in it.
    xs = np.concatenate(segs)
    offs = np.r_[0, np.cumsum([a.size for a in segs])[:-1]]
    start = offs[seg] + loc
    mean = np.full(k_max + 1, np.nan)
    count = np.zeros(k_max + 1, np.int64)
    usum = np.zeros((n_units, k_max + 1))
    ucnt = np.zeros((n_units, k_max + 1))
    w, lag = choice.window, choice.lag
    L = K + w + 1
    steps = np.arange(L)
    ks_ = np.arange(K + 1)
    chunk = int(max(1, (4 << 20) // L))
    tot = np.zeros(K + 1)
    for c0 in range(0, i.size, chunk):
        ii, jj = i[c0 : c0 + chunk], j[c0 : c0 + chunk]
        ia = np.minimum(start[ii][:, None] + steps, xs.size - 1)
        ja = np.minimum(start[jj][:, None] + steps, xs.size - 1)
        sq = (xs[ia] - xs[ja]) ** 2
        d2 = sq[:, : K + 1].copy()
        for c in range(1, choice.m):
            d2 += sq[:, c * lag : c * lag + K + 1]
        valid = (ks_[None, :] <= lim[c0 : c0 + chunk, None]) & (d2 > 0)
        ld = np.where(valid, 0.5 * np.log(np.where(valid, d2, 1.0)), 0.0)
        if units:
            u = unit[c0 : c0 + chunk]
            flat = (u[:, None] * (k_max + 1) + ks_[None, :]).ravel()
            usum += np.bincount(flat, weights=ld.ravel(), minlength=n_units * (k_max + 1)).reshape(n_units, -1)
            ucnt += np.bincount(flat, weights=valid.ravel(), minlength=n_units * (k_max + 1)).reshape(n_units, -1)
        tot += ld.sum(axis=0)
        count[: K + 1] += valid.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean[: K + 1] = np.where(count[: K + 1] > 0, tot / np.maximum(count[: K + 1], 1), np.nan)
    return PooledCurve(choice.dt, mean, count, usum, ucnt, int(i.size), len(segs), int(np.unique(seg[i]).size))


# ----------------------------------------------------------------------------- slopes


def _slopes(curves: np.ndarray, counts: np.ndarray, a: int, b: int, dt: float, min_pairs: int) -> np.ndarray:
    """OLS slope (1/s) of each row of ``curves`` over steps ``a..b`` where every step has pairs."""
    y = curves[:, a : b + 1]
    c = counts[:, a : b + 1]
    ok = np.isfinite(y) & (c >= min_pairs)
    k = np.arange(a, b + 1, dtype=np.float64) * dt
    out = np.full(curves.shape[0], np.nan)
    good = ok.all(axis=1)
    if not good.any():
        return out
    yy = y[good]
    kb = k.mean()
    sxx = float(np.sum((k - kb) ** 2))
    out[good] = ((yy - yy.mean(axis=1, keepdims=True)) @ (k - kb)) / sxx
    return out


@dataclass
class LocalStability:
    """Short- and long-horizon divergence exponents of pooled segments (all rates in 1/s).

    ``lambda_s``/``lambda_l`` are None with ``reason_s``/``reason_l`` when the data
    do not reach the window.  ``lambda_max`` is the automatically found linear
    region of the pooled curve (None with ``reason``).  Surrogate fields hold the
    same short-horizon quantity on IAAFT and AR-residual surrogates.
    """

    choice: EstimatorChoice
    n_segments: int
    n_segments_used: int
    n_reference_points: int
    lambda_s: float | None = None
    lambda_s_ci: list | None = None
    lambda_l: float | None = None
    lambda_l_ci: list | None = None
    lambda_max: float | None = None
    lambda_max_fit_s: list | None = None
    reason: str | None = None
    reason_s: str | None = None
    reason_l: str | None = None
    surrogate_p: float | None = None
    surrogate_p_iaaft: float | None = None
    surrogate_p_ar: float | None = None
    n_surrogates: int = 0
    lambda_s_surrogate: float | None = None
    lambda_s_surrogate_ar: float | None = None
    lambda_s_excess: float | None = None
    curve_t: list = field(default_factory=list)
    curve: list = field(default_factory=list)
    curve_pairs: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.lambda_s is not None

    def to_dict(self, curves: bool = True) -> dict[str, Any]:
        c = self.choice
        d = {
            "lambda_max": self.lambda_max,
            "reason": self.reason,
            "lambda_max_fit_s": self.lambda_max_fit_s,
            "lambda_s": self.lambda_s, "lambda_s_ci": self.lambda_s_ci, "reason_s": self.reason_s,
            "lambda_l": self.lambda_l, "lambda_l_ci": self.lambda_l_ci, "reason_l": self.reason_l,
            "horizon_s_s": list(c.horizon_s), "horizon_l_s": list(c.horizon_l),
            "n_segments": self.n_segments, "n_segments_used": self.n_segments_used,
            "n_reference_points": self.n_reference_points,
            "min_reference_points": c.min_reference_points,
            "surrogate_p": self.surrogate_p, "surrogate_p_iaaft": self.surrogate_p_iaaft,
            "surrogate_p_ar": self.surrogate_p_ar, "n_surrogates": self.n_surrogates,
            "lambda_s_surrogate": self.lambda_s_surrogate, "lambda_s_surrogate_ar": self.lambda_s_surrogate_ar,
            "lambda_s_excess": self.lambda_s_excess,
            "estimator": c.to_dict(),
            "rate_hz": 1.0 / c.dt,
        }
        if curves:
            d["divergence_curve"] = {"t_s": self.curve_t, "mean_log_distance": self.curve, "pairs": self.curve_pairs}
        return d


def _fnum(v) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def _bootstrap(curve: PooledCurve, choice: EstimatorChoice, n_boot: int, rng, min_pairs: int):
    """Percentile 95 % intervals of (lambda_s, lambda_l) from resampled units."""
    n_units = curve.unit_sum.shape[0]
    if n_boot <= 0 or n_units < 2:
        return None, None
    w = rng.multinomial(n_units, np.full(n_units, 1.0 / n_units), size=n_boot).astype(np.float64)
    # einsum, not BLAS: a threaded matrix product rounds differently with the number of threads, and the
    # group cells of a comparison came out in their last digits different on a Dask worker (one BLAS thread)
    S = np.einsum("bu,uk->bk", w, curve.unit_sum, optimize=False)
    C = np.einsum("bu,uk->bk", w, curve.unit_count, optimize=False)
    with np.errstate(invalid="ignore", divide="ignore"):
        M = np.where(C > 0, S / np.where(C > 0, C, 1.0), np.nan)
    out = []
    for a, b in (choice.steps_s, choice.steps_l):
        if b >= M.shape[1]:
            out.append(None)
            continue
        s = _slopes(M, C, a, b, choice.dt, min_pairs)
        s = s[np.isfinite(s)]
        out.append([float(np.percentile(s, 2.5)), float(np.percentile(s, 97.5))] if s.size >= max(10, n_boot // 2)
                   else None)
    return out[0], out[1]


def fit_ar(x, max_order: int = 10):
    """Least-squares AR fit of the de-meaned series, order by AIC among stable fits.

    Returns ``(mean, coef, residuals)``; ``coef`` is empty when no stable fit exists.
    """
    a = np.asarray(x, dtype=np.float64)
    mu = float(a.mean())
    b = a - mu
    n = b.size
    top = int(max(1, min(max_order, n // 5)))
    best = None
    for p in range(1, top + 1):
        X = np.column_stack([b[p - i - 1 : n - i - 1] for i in range(p)])
        yv = b[p:]
        coef, *_ = np.linalg.lstsq(X, yv, rcond=None)
        res = yv - X @ coef
        s2 = float(np.mean(res**2))
        if not s2 > 0:
            continue
        roots = np.roots(np.r_[1.0, -coef])
        if roots.size and np.max(np.abs(roots)) >= 1.0:
            continue
        aic = yv.size * math.log(s2) + 2 * p
        if best is None or aic < best[0]:
            best = (aic, coef, res)
    if best is None:
        return mu, np.zeros(0), b
    return mu, best[1], best[2]


def ar_residual_surrogate(x, rng, max_order: int = 10, fit=None) -> np.ndarray:
    """Surrogate of ``x`` from an AR model (order by AIC) driven by its own shuffled residuals.

    The surrogate continues from the data's first ``p`` values, so it has the data's
    linear correlations and residual distribution and nothing else: a linear,
    noise-driven closed loop.  Without a stable AR fit it is a random permutation.
    ``fit`` (from :func:`fit_ar`) avoids refitting for every surrogate.
    """
    a = np.asarray(x, dtype=np.float64)
    mu, coef, res = fit if fit is not None else fit_ar(a, max_order)
    p = coef.size
    if p == 0:
        return rng.permutation(a)
    n = a.size
    y = np.empty(n)
    y[:p] = a[:p] - mu
    y[p:] = ar_recursion(coef, y[:p], rng.permutation(res)[: n - p])
    return y + mu


def ar_recursion(coef, start, e) -> np.ndarray:
    """``y[t] = sum_i coef[i] y[t-1-i] + e[t]``, continuing from the ``p`` values ``start``.

    The recursion is a unit lower-triangular banded system, solved by LAPACK
    (``scipy.linalg.solve_banded``, already loaded with the neighbour search),
    which spares worker processes the 1.5 s import of ``scipy.signal``.  It
    agrees with ``scipy.signal.lfilter`` to rounding (``tests/test_lyapunov_pooled.py``).
    """
    from scipy.linalg import solve_banded

    coef = np.asarray(coef, dtype=np.float64)
    start = np.asarray(start, dtype=np.float64)
    b = np.array(e, dtype=np.float64)
    p, n = coef.size, b.size
    if n == 0:
        return b
    for t in range(min(p, n)):  # what the known start values contribute to the first p steps
        for i in range(t, p):  # y[t - 1 - i] with t - 1 - i < 0 is start[p + t - 1 - i]
            b[t] += coef[i] * start[p + t - 1 - i]
    ab = np.zeros((p + 1, n))
    ab[0] = 1.0
    for k in range(1, p + 1):
        ab[k] = -coef[k - 1]
    return solve_banded((p, 0), ab, b, check_finite=False)


def _surrogate_lambda_s(segs, choice, kind, rng, workers, min_pairs, fits):
    from .surrogates import iaaft

    sur = []
    for a, fit in zip(segs, fits):
        if kind == "iaaft":
            sur.append(iaaft(a, seed=rng, max_iter=IAAFT_ITERATIONS) if a.size >= 8 else rng.permutation(a))
        else:
            sur.append(ar_residual_surrogate(a, rng, fit=fit))
    c = pooled_divergence(sur, choice, k_max=choice.steps_s[1], workers=workers, units=False,
                          max_reference_points=SURROGATE_REFERENCE_POINTS)
    if c.n_reference_points < choice.min_reference_points:
        return math.nan
    a, b = choice.steps_s
    return float(_slopes(c.mean[None, :], c.count[None, :], a, b, choice.dt, min_pairs)[0])


def _sequential_tests(draws: dict, observed: float, n_max: int, stop_after: int | None) -> dict:
    """Rank p-values of ``observed`` against several nulls, drawn where they can settle the cell, stopping early.

    A cell is significant only if it beats every null, so once one null has ``stop_after``
    draws at or above ``observed`` the verdict is settled and every null stops (Besag &
    Clifford 1991): that null's p is ``stop_after / draws``, the sequential Monte Carlo
    p-value, exact under the null (its own draws are stopped at its own ``stop_after``-th
    hit, whatever the other nulls drew meanwhile).  Each draw goes to the null most likely
    to settle the cell: the highest ``(hits + 1) / (draws + 2)``, ties to the null with fewer
    attempts, then to the first.  At the start that alternates between the nulls; once one
    of them has hits it takes the draws, and a null the observation clearly beats is drawn
    little (drawing in strict turns spent as many draws on it as on the null that
    settled the cell).  Each null is attempted at most ``n_max`` times; non-finite draws
    are attempts but not draws.  A null that did not stop has ``(1 + c) / (n + 1)`` over
    its ``n`` draws.  Without a stop every null has all ``n_max`` attempts and the full
    test's p, so a significant cell (which needs every null at full length) and every
    decision at 0.05 (``stop_after`` is at least the count that rules it out,
    :func:`~logcheck.lyapunov.surrogate_test.sequential_stop`) do not depend on the order
    of the draws.  With one null this is the single sequential test.  Returns
    ``{kind: (finite draws, p)}``.
    """
    kinds = list(draws)
    vals: dict = {k: [] for k in kinds}
    hits = {k: 0 for k in kinds}
    tries = {k: 0 for k in kinds}
    stopped = None
    while stopped is None:
        open_ = [k for k in kinds if tries[k] < int(n_max)]
        if not open_:
            break
        k = max(open_, key=lambda q: ((hits[q] + 1) / (len(vals[q]) + 2), -tries[q], -kinds.index(q)))
        tries[k] += 1
        v = draws[k]()
        if not math.isfinite(v):
            continue
        vals[k].append(v)
        hits[k] += v >= observed
        if stop_after is not None and hits[k] >= stop_after:
            stopped = k
    out = {}
    for k in kinds:
        a = np.asarray(vals[k], dtype=np.float64)
        out[k] = (a, hits[k] / a.size if k == stopped else (1 + hits[k]) / (a.size + 1))
    return out


def estimate_local_stability(segments: Sequence, choice: EstimatorChoice, *, n_boot: int = 200,
                             n_surrogates: int = 39, seed: int = 0, workers: int = 1,
                             stop_after: int | None = SEQUENTIAL_STOP,
                             surrogate_kinds: tuple[str, ...] = ("iaaft", "ar"), curve_points: int = 200
                             ) -> LocalStability:
    """``lambda_S``, ``lambda_L`` (1/s) with bootstrap CIs and surrogate tests, for pooled segments.

    Parameters
    ----------
    segments : sequence of array_like
        Uniformly sampled, preprocessed series (one per segment), all at ``choice.dt``.
    choice : EstimatorChoice
        Shared parameters (see :func:`choose_parameters`).
    n_boot : int
        Bootstrap resamples of units (segments, blocks within long ones).
    n_surrogates : int
        Surrogates per null (IAAFT and AR-residual); the one-sided rank p-value of
        each is ``(1 + #{lambda_S(surrogate) >= lambda_S}) / (n + 1)``; ``surrogate_p``
        is the larger of the two (the estimate must beat both nulls).
    stop_after : int, optional
        Sequential test: the nulls are drawn where they can settle the cell and all stop once
        one of them has this many surrogates at or above ``lambda_S``, or as many as rule out
        its rejection at 0.05 if that takes more
        (:func:`~logcheck.lyapunov.surrogate_test.sequential_stop`; :func:`_sequential_tests`),
        so clearly non-significant cells cost a few surrogates instead of ``n_surrogates`` per
        null and no decision at 0.05 changes; None draws them all.
    """
    from .rosenstein import fit_linear_region
    from .surrogate_test import sequential_stop

    rng = np.random.default_rng(seed)
    segs = _segments(segments)
    curve = pooled_divergence(segs, choice, workers=workers, max_reference_points=MAX_REFERENCE_POINTS)
    out = LocalStability(choice=choice, n_segments=len(segs), n_segments_used=curve.n_segments_used,
                         n_reference_points=curve.n_reference_points)
    keep = np.isfinite(curve.mean)
    out.curve_t = [float(v) for v in curve.t[keep][:curve_points]]
    out.curve = [float(v) for v in curve.mean[keep][:curve_points]]
    out.curve_pairs = [int(v) for v in curve.count[keep][:curve_points]]
    need = choice.min_reference_points
    have = curve.n_reference_points
    if have < need:
        n_samples = int(sum(a.size for a in segs))
        out.reason = out.reason_s = out.reason_l = (
            f"too little data: {have} reference points reach the {choice.horizon_s[1]:.3g} s horizon "
            f"({len(segs)} segment(s), {n_samples} samples at {1 / choice.dt:.3g} Hz, m={choice.m}, "
            f"lag={choice.lag}); at least {need} are needed")
        return out
    min_pairs = max(5, need // 3)
    M, C = curve.mean[None, :], curve.count[None, :]
    a, b = choice.steps_s
    ls = float(_slopes(M, C, a, b, choice.dt, min_pairs)[0])
    out.lambda_s = _fnum(ls)
    if out.lambda_s is None:
        out.reason_s = "the short-horizon window has steps without pairs"
    la, lb = choice.steps_l
    if lb < curve.mean.size and curve.count[lb] >= min_pairs:
        out.lambda_l = _fnum(float(_slopes(M, C, la, lb, choice.dt, min_pairs)[0]))
    if out.lambda_l is None:
        reach = int(np.max(np.flatnonzero(curve.count >= min_pairs))) if (curve.count >= min_pairs).any() else 0
        out.reason_l = (f"pairs do not reach the long horizon {choice.horizon_l[1]:.3g} s "
                        f"(at least {min_pairs} pairs last to {reach * choice.dt:.3g} s)")
    ci_s, ci_l = _bootstrap(curve, choice, n_boot, rng, min_pairs)
    out.lambda_s_ci = ci_s if out.lambda_s is not None else None
    out.lambda_l_ci = ci_l if out.lambda_l is not None else None
    if out.lambda_s is not None and out.lambda_s_ci is None and n_boot > 0:
        out.reason_s = "one resampling unit only: no interval"
    # Linear region of the pooled curve (kept for chaotic series; often absent in flight data).
    fin = curve.mean[: int(np.argmin(np.isfinite(curve.mean))) or curve.mean.size]
    fit = fit_linear_region(fin, skip=choice.window)
    if fit.ok:
        out.lambda_max = float(fit.slope / choice.dt)
        out.lambda_max_fit_s = [fit.start * choice.dt, fit.end * choice.dt]
    else:
        out.reason = f"no linear region in the pooled divergence curve ({fit.reason}); see lambda_s"
    if n_surrogates > 0 and out.lambda_s is not None:
        ps = {}
        used = []
        fits = [fit_ar(a) if "ar" in surrogate_kinds else None for a in segs]
        draws = {kind: (lambda kind=kind: _surrogate_lambda_s(segs, choice, kind, rng, workers, min_pairs, fits))
                 for kind in surrogate_kinds}
        tests = _sequential_tests(draws, out.lambda_s, n_surrogates,
                                  sequential_stop(n_surrogates, stop_after))
        for kind in surrogate_kinds:
            vals, p = tests[kind]
            if vals.size == 0:
                continue
            ps[kind] = p
            used.append(int(vals.size))
            if kind == "iaaft":
                out.lambda_s_surrogate = float(vals.mean())
            else:
                out.lambda_s_surrogate_ar = float(vals.mean())
        out.n_surrogates = int(max(used)) if used else 0
        out.surrogate_p_iaaft = ps.get("iaaft")
        out.surrogate_p_ar = ps.get("ar")
        out.surrogate_p = max(ps.values()) if ps else None
        ref = [v for v in (out.lambda_s_surrogate, out.lambda_s_surrogate_ar) if v is not None]
        if ref:
            out.lambda_s_excess = float(out.lambda_s - max(ref))
    return out
