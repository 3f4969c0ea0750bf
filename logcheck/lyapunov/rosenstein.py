"""Rosenstein's largest-Lyapunov-exponent method: the divergence curve (neighbours and fits in siblings).

Rosenstein, Collins & De Luca (1993): for every reference delay vector
``Y_i`` find its nearest neighbour ``Y_j`` outside the Theiler window
(``|i - j| > w``), follow both for ``k`` steps and average
``ln ||Y_{i+k} - Y_{j+k}||`` over the pairs.  The mean log-divergence curve
``y(k)`` grows like ``lambda_1 * k * dt`` between an initial transient (the
separation turning into the most unstable direction, and the noise jump)
and saturation at the attractor size.

Implementation
--------------
* Neighbours (:mod:`logcheck.lyapunov.neighbors`): :class:`scipy.spatial.cKDTree`
  with an **exact** Theiler exclusion, ``k1``/``k2`` chosen per search by a
  probe and a cost model, an exact time-halving search for the rest.
* A curve on a sub-segment of the series (the surrogate test's end-matched
  segment) reuses the full curve's neighbours where they fall inside it
  (:func:`subsegment_neighbors`): exact, since the nearest among all
  candidates is the nearest among a subset containing it.  Exact duplicates
  (distance 0, e.g. sample-and-hold logging) are skipped, not logged as ``ln 0``.
* Divergence: for a scalar delay embedding the squared distance at step
  ``k`` is ``sum_c (x[i+k+c*lag] - x[j+k+c*lag])**2``, so one gathered block
  of squared differences per chunk of pairs (rows of a sliding-window view)
  serves all ``m`` coordinates.  Chunks are sized to a fixed memory budget
  (16 MB), so memory is linear in N.
* Per-block sums (blocks of reference points, at least a Theiler window
  long) are kept so that the block bootstrap
  (:mod:`logcheck.lyapunov.bootstrap`) needs no second pass.

Measured bias (see :mod:`logcheck.lyapunov.estimate` for the full table):
about -5 % on Lorenz at large N, which is a property of the method
(the notes in ``lyapunov_methods.md`` find 0.84-0.86 even from the true state).

References
----------
Rosenstein, M. T., Collins, J. J. & De Luca, C. J. (1993). A practical method
for calculating largest Lyapunov exponents from small data sets.
Physica D 65, 117-134.
Kantz, H. (1994). Phys. Lett. A 185, 77 (scaling region, noise jump).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# The neighbour search and the line fits live in sibling modules; they are
# re-exported here, where callers have always found them.
from .fit import LinearFit, _first_turning_point, fit_fixed, fit_linear_region, initial_rise  # noqa: F401
from .neighbors import _plan_k, nearest_neighbors  # noqa: F401

__all__ = [
    "nearest_neighbors",
    "initial_rise",
    "DivergenceCurve",
    "divergence_curve",
    "LinearFit",
    "fit_linear_region",
    "fit_fixed",
    "saturated",
    "subsegment_neighbors",
]

#: bytes per gathered work array in the divergence loop
_CHUNK_BYTES = 16 * 2**20


@dataclass
class DivergenceCurve:
    """Mean log-divergence curve with the per-block sums the bootstrap needs.

    Attributes
    ----------
    k : numpy.ndarray of int, shape (K + 1,)
        Steps ``0..K`` (samples).
    mean : numpy.ndarray, shape (K + 1,)
        Mean of ``ln ||Y_{i+k} - Y_{j+k}||`` over the valid pairs (NaN where none).
    counts : numpy.ndarray of int, shape (K + 1,)
        Pairs that contributed at each step.
    block_sums, block_counts : numpy.ndarray, shape (n_blocks, K + 1)
        The same sums and counts per block of reference points (consecutive
        reference indices; ``block_len`` samples each).
    block_len : int
        Samples per block.
    ref_stride : int
        Every ``ref_stride``-th vector is a reference point.
    n_vectors, n_ref, n_pairs, n_unresolved : int
        Embedded vectors, reference points, pairs found, reference points without a neighbour.
    nn_dist_median : float
        Median initial distance.
    """

    k: np.ndarray
    mean: np.ndarray
    counts: np.ndarray
    block_sums: np.ndarray
    block_counts: np.ndarray
    block_len: int
    ref_stride: int
    n_vectors: int
    n_ref: int
    n_pairs: int
    n_unresolved: int
    nn_dist_median: float
    settings: dict = field(default_factory=dict)
    #: Reference indices, their neighbours (-1: none) and initial distances, so that
    #: a curve on a sub-segment of the same series can reuse them (``neighbors=``).
    ref: np.ndarray | None = None
    nn: np.ndarray | None = None
    nn_dist: np.ndarray | None = None


class _Coords:
    """Coordinates of embedded vectors as shifted views of 1-D series (no N x m copy needed)."""

    def __init__(self, x, lag: int, m: int, dtype):
        a = np.asarray(x)
        if a.ndim == 1:
            self.series = [np.ascontiguousarray(a, dtype=dtype)]
            self.offsets = [c * lag for c in range(m)]
            self.scalar = True
            self.n_vectors = a.size - (m - 1) * lag
        else:
            self.series = [np.ascontiguousarray(a[:, c], dtype=dtype) for c in range(a.shape[1])]
            self.offsets = [0] * a.shape[1]
            self.scalar = False
            self.n_vectors = a.shape[0]
        self.lag = lag
        self.m = len(self.offsets)
        self.dtype = dtype
        self.extra = self.offsets[-1] if self.scalar else 0

    def matrix(self) -> np.ndarray:
        out = np.empty((self.n_vectors, self.m), dtype=np.float64)
        if self.scalar:
            s = self.series[0]
            for c, o in enumerate(self.offsets):
                out[:, c] = s[o : o + self.n_vectors]
        else:
            for c, s in enumerate(self.series):
                out[:, c] = s
        return out

    def sq_dist(self, i: np.ndarray, j: np.ndarray, k_lo: int, nk: int, last=None) -> np.ndarray:
        """Squared distances of pairs (i, j) at steps ``k_lo .. k_lo + nk - 1``, shape (P, nk).

        Rows are gathered from a sliding-window view of the series (one
        contiguous row per pair), so no index matrix is built.  With ``last``
        (the last valid step of each pair) the rows are clipped to stay inside
        the series; the caller masks the steps beyond ``last``.
        """
        from numpy.lib.stride_tricks import sliding_window_view

        T = nk + self.extra
        if last is not None:
            # how far a row may start early and still cover every valid step
            upper = np.maximum(k_lo + nk - 1 - last, 0)
        out = None
        for s in self.series:
            W = sliding_window_view(s, T)
            if last is None:
                A = W[i + k_lo]
                B = W[j + k_lo]
            else:
                A = _shifted_rows(W, i + k_lo, upper)
                B = _shifted_rows(W, j + k_lo, upper)
            A -= B
            np.multiply(A, A, out=A)
            if self.scalar:
                out = A[:, :nk].copy()
                for o in self.offsets[1:]:
                    out += A[:, o : o + nk]
            else:
                out = A if out is None else out + A
        return out


def _shifted_rows(W, start, upper):
    """Row ``start`` of W for trajectories that end inside the window.

    The row is taken ``shift = min(upper, start)`` places earlier (so that it
    lies inside the series) and its columns are moved back by ``shift``:
    column c then holds element ``start + c`` for every valid step; columns
    past the pair's end are garbage, which the caller masks.
    """
    shift = np.minimum(upper, start)
    rows = W[start - shift]
    if np.any(shift):
        cols = np.arange(W.shape[1])[None, :] + shift[:, None]
        cols = np.minimum(cols, W.shape[1] - 1)
        rows = np.take_along_axis(rows, cols, axis=1)
    return rows


def _add_logs(d2, mask, bb, sums, cnts):
    """Add ln(d2) (masked, zeros excluded) to per-block sums and counts (in place).

    The squared distances are computed in the working precision; their
    logarithm is taken in float32 (relative error ~1e-7 of d2, i.e. ~6e-8 in
    ln d: far below the statistical error) and summed in float64.
    """
    with np.errstate(divide="ignore", invalid="ignore", under="ignore", over="ignore"):
        lg = np.log(d2.astype(np.float32, copy=False))
    bad = ~np.isfinite(lg)  # zero distances (duplicates) and float32 underflow
    if bad.any():
        mask = ~bad if mask is None else (mask & ~bad)
    d2 = lg
    if mask is not None:
        d2[~mask] = 0.0
    nkc = d2.shape[1]
    if sums.shape[0] == 1:
        sums[0, :nkc] += d2.sum(axis=0, dtype=np.float64)
        cnts[0, :nkc] += d2.shape[0] if mask is None else np.count_nonzero(mask, axis=0)
        return
    # blocks are contiguous runs in bb (reference points are sorted)
    starts = np.flatnonzero(np.r_[True, bb[1:] != bb[:-1]])
    ub = bb[starts]
    sums[ub, :nkc] += np.add.reduceat(d2, starts, axis=0, dtype=np.float64)
    if mask is None:
        rows = np.diff(np.r_[starts, bb.size])
        cnts[ub, :nkc] += rows[:, None]
    else:
        cnts[ub, :nkc] += np.add.reduceat(mask, starts, axis=0, dtype=np.float64)


def _noise_floor(d2, c):
    """Squared distances less the noise's expected share ``c``, floored at ``c / 4`` (in place)."""
    if c > 0:
        d2 -= d2.dtype.type(c)
        np.maximum(d2, d2.dtype.type(0.25 * c), out=d2)
    return d2


def _accumulate(coords: _Coords, i, j, block_id, n_blocks, k_lo, k_hi, n_valid, noise_d2: float = 0.0):
    """Per-block sums of ln-distance and pair counts for steps k_lo..k_hi."""
    nk = k_hi - k_lo + 1
    sums = np.zeros((n_blocks, nk))
    cnts = np.zeros((n_blocks, nk))
    if i.size == 0:
        return sums, cnts
    last = n_valid - 1 - np.maximum(i, j)  # last step at which both trajectories exist
    itemsize = np.dtype(coords.dtype).itemsize
    chunk = int(max(256, _CHUNK_BYTES // (itemsize * (nk + coords.extra))))
    full = np.nonzero(last >= k_hi)[0]
    for s0 in range(0, full.size, chunk):
        sel = full[s0 : s0 + chunk]
        d2 = _noise_floor(coords.sq_dist(i[sel], j[sel], k_lo, nk), noise_d2)
        _add_logs(d2, None, block_id[sel], sums, cnts)
    part = np.nonzero((last < k_hi) & (last >= k_lo))[0]
    kk = np.arange(k_lo, k_hi + 1)
    for s0 in range(0, part.size, chunk):
        sel = part[s0 : s0 + chunk]
        d2 = _noise_floor(coords.sq_dist(i[sel], j[sel], k_lo, nk, last=last[sel]), noise_d2)
        mask = kk[None, :] <= last[sel][:, None]
        _add_logs(d2, mask, block_id[sel], sums, cnts)
    sums *= 0.5  # ln of the distance, not of its square
    return sums, cnts


def saturated(mean: np.ndarray, frac: float = 0.1) -> bool:
    """True when the curve gained less than ``frac`` of its total rise over its last quarter."""
    y = np.asarray(mean, dtype=np.float64)
    y = y[np.isfinite(y)]
    if y.size < 8:
        return False
    rise = np.nanmax(y) - y[0]
    if not rise > 0:
        return True
    q = max(2, y.size // 4)
    tail_gain = y[-1] - y[-q]
    return bool(tail_gain < frac * rise)


def divergence_curve(
    x,
    *,
    lag: int = 1,
    m: int = 2,
    theiler: int,
    max_horizon: int | str = "auto",
    ref_stride: int = 1,
    block_len: int | None = None,
    dtype=np.float64,
    workers: int = -1,
    horizon_cap: int | None = None,
    min_horizon: int = 16,
    followable: bool = False,
    neighbors=None,
    noise_d2: float = 0.0,
) -> DivergenceCurve:
    """Mean log-divergence curve of Rosenstein's method.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, d)
        Scalar series (delay-embedded with ``lag``, ``m``) or a state matrix
        (used as it is; ``lag`` and ``m`` are ignored).
    lag, m : int
        Delay (samples) and embedding dimension.
    theiler : int
        Theiler window (samples); temporal neighbours ``|i - j| <= theiler`` are excluded.
    max_horizon : int or "auto"
        Largest step ``K``.  ``"auto"`` starts at ``max(min_horizon, 2 * theiler)``
        and grows by 1.5x until the curve saturates (see :func:`saturated`) or
        ``horizon_cap`` is reached.
    ref_stride : int
        Use every ``ref_stride``-th vector as a reference point (all vectors
        stay candidates, so neighbours are as close as with the full set).
    block_len : int, optional
        Samples per bootstrap block (default ``max(theiler, 1)``); 0 keeps no
        per-block sums (one block: faster, for surrogates and sensitivity runs).
    dtype : numpy dtype
        float64 (default) or float32 for the divergence arithmetic.
    workers : int
        Threads for the KD-tree queries.
    horizon_cap : int, optional
        Upper bound for ``K`` (default ``n_vectors // 4``).
    followable : bool
        Only vectors that can be followed for all ``K`` steps are reference
        points and candidates (a fixed pair set, as nolds and TISEAN do; needs
        an integer ``max_horizon``).  By default every vector is used and a
        pair contributes to the steps at which both trajectories exist.
    neighbors : (nn, dist) arrays, optional
        Neighbours already known for the reference points (aligned with them;
        ``nn = -1`` where unknown): only the unknown ones are searched.  The
        caller guarantees that a known neighbour is the exact Theiler-excluded
        nearest neighbour among this call's candidates (see
        :func:`subsegment_neighbors`).
    noise_d2 : float
        Expected squared distance that observational noise adds to a pair
        (``2 m s**2`` for white noise of SD ``s`` on every coordinate); it is
        subtracted from every squared distance before the log (floored at a
        quarter of it), so the curve follows the separation of the underlying
        states instead of levelling off at the noise.  Neighbours are chosen as
        before.  0 (default) changes nothing.

    Returns
    -------
    DivergenceCurve
    """
    coords = _Coords(x, int(lag), int(m), dtype)
    nv = coords.n_vectors
    ncand = _n_candidates(nv, theiler, max_horizon, followable)
    ref = np.arange(0, ncand, max(1, int(ref_stride)), dtype=np.int64)
    nn, d0 = _reference_neighbors(coords, ref, theiler, ncand, neighbors, workers)
    ok = nn >= 0
    i = ref[ok]
    j = nn[ok]
    n_unresolved = int((~ok).sum())
    if block_len is None:
        block_len = max(int(theiler), 1)
    if int(block_len) <= 0:
        block_len = int(nv + 1)
    block_len = int(max(block_len, 1))
    block_id = i // block_len
    n_blocks = int(nv // block_len + 1)
    if horizon_cap is None:
        horizon_cap = max(min_horizon, nv // 4)
    horizon_cap = int(horizon_cap)
    if max_horizon == "auto":
        K = int(min(max(min_horizon, 2 * int(theiler)), horizon_cap))
    else:
        K = int(min(int(max_horizon), nv - 1))
    pairs = (coords, i, j, block_id, n_blocks)
    sums, cnts = _accumulate(*pairs, 0, K, nv, noise_d2)
    if max_horizon == "auto":
        sums, cnts, K = _extend_to_saturation(pairs, sums, cnts, K, horizon_cap, nv, noise_d2)
    keep = cnts.any(axis=1)
    sums = sums[keep]
    cnts = cnts[keep]
    tot_c = cnts.sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(tot_c > 0, sums.sum(0) / np.maximum(tot_c, 1), np.nan)
    return DivergenceCurve(
        k=np.arange(K + 1),
        mean=mean,
        counts=tot_c.astype(np.int64),
        block_sums=sums,
        block_counts=cnts,
        block_len=block_len,
        ref_stride=int(max(1, ref_stride)),
        n_vectors=int(nv),
        n_ref=int(ref.size),
        n_pairs=int(i.size),
        n_unresolved=n_unresolved,
        nn_dist_median=float(np.median(d0[ok])) if ok.any() else math.nan,
        settings={"lag": int(lag), "m": coords.m, "theiler": int(theiler), "dtype": np.dtype(dtype).name},
        ref=ref,
        nn=nn,
        nn_dist=d0,
    )


def _n_candidates(nv: int, theiler: int, max_horizon, followable: bool) -> int:
    """How many leading vectors may be neighbours: all, or (``followable``) those followable ``max_horizon`` steps.

    Raises ``ValueError`` when too few vectors remain for the Theiler window.
    """
    if nv < 2 * theiler + 4:
        raise ValueError(f"{nv} vectors are too few for a Theiler window of {theiler}")
    if not followable:
        return nv
    if max_horizon == "auto":
        raise ValueError("followable=True needs an integer max_horizon")
    ncand = nv - int(max_horizon)
    if ncand < 2 * theiler + 4:
        raise ValueError(f"{nv} vectors are too few for a horizon of {max_horizon} and a Theiler window of {theiler}")
    return ncand


def _reference_neighbors(coords: "_Coords", ref, theiler: int, ncand: int, neighbors, workers: int):
    """Nearest neighbour (index, distance) of every reference point; ``-1`` where none was found.

    ``neighbors``, when given, is used as it is except where its index is
    negative (searched for here).
    """
    if neighbors is not None:
        nn = np.array(neighbors[0], dtype=np.int64)
        d0 = np.array(neighbors[1], dtype=np.float64)
        if nn.shape != ref.shape or d0.shape != ref.shape:
            raise ValueError("neighbors must be aligned with the reference points")
        unknown = np.nonzero(nn < 0)[0]
        if not unknown.size:
            return nn, d0
    Y = coords.matrix()
    if neighbors is None:
        return nearest_neighbors(Y, theiler, ref=ref, candidates=ncand, workers=workers)
    j_u, d_u = nearest_neighbors(Y, theiler, ref=ref[unknown], candidates=ncand, workers=workers)
    nn[unknown] = j_u
    d0[unknown] = d_u
    return nn, d0


def _extend_to_saturation(pairs: tuple, sums, cnts, K: int, horizon_cap: int, nv: int, noise_d2: float):
    """Lengthen the curve by 1.5x (at least 8 steps) until it saturates or reaches ``horizon_cap``.

    ``pairs`` is ``(coords, i, j, block_id, n_blocks)`` as for
    :func:`_accumulate`; returns the extended sums, counts and horizon.
    """
    while True:
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = sums.sum(0) / cnts.sum(0)
        if saturated(mean) or K >= horizon_cap:
            return sums, cnts, K
        K2 = int(min(max(K + 8, int(1.5 * K)), horizon_cap))
        s2, c2 = _accumulate(*pairs, K + 1, K2, nv, noise_d2)
        sums = np.concatenate([sums, s2], axis=1)
        cnts = np.concatenate([cnts, c2], axis=1)
        K = K2


def subsegment_neighbors(curve: DivergenceCurve, start: int, n_cand: int, ref_sub) -> tuple[np.ndarray, np.ndarray]:
    """Reuse a curve's neighbours for a curve on the sub-series starting at sample ``start``.

    The vectors of the sub-series ``x[start:]`` (same lag and m) are the
    vectors ``start + v`` of the full series, and a constant offset (the
    sub-series' own de-meaning) changes no distance.  For a reference vector
    whose full-series neighbour ``j`` lies among the sub-series' ``n_cand``
    candidates (``start <= j < start + n_cand``), ``j`` is also its exact
    Theiler-excluded nearest neighbour there: it was the minimum over a
    superset of candidates.  The others get ``-1`` (to be searched).

    Parameters
    ----------
    curve : DivergenceCurve
        From :func:`divergence_curve` on the full series (with ``ref``/``nn`` kept).
    start : int
        First sample of the sub-series in the full series.
    n_cand : int
        Candidate vectors of the sub-series.
    ref_sub : array_like of int
        Reference indices in the sub-series.

    Returns
    -------
    nn, dist : numpy.ndarray
        Aligned with ``ref_sub``, in sub-series indices (``-1`` / ``inf`` unknown).
    """
    ref_sub = np.asarray(ref_sub, dtype=np.int64)
    nn = np.full(ref_sub.size, -1, dtype=np.int64)
    dist = np.full(ref_sub.size, np.inf)
    if curve.ref is None or curve.nn is None or curve.ref.size == 0:
        return nn, dist
    full = ref_sub + int(start)
    pos = np.searchsorted(curve.ref, full)
    pos_c = np.minimum(pos, curve.ref.size - 1)
    have = curve.ref[pos_c] == full
    j = np.where(have, curve.nn[pos_c], -1)
    inside = have & (j >= start) & (j < start + int(n_cand))
    nn[inside] = j[inside] - int(start)
    dist[inside] = curve.nn_dist[pos_c][inside]
    return nn, dist


