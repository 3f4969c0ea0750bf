"""Rosenstein's largest-Lyapunov-exponent method: neighbours, divergence curve, linear fit.

Rosenstein, Collins & De Luca (1993): for every reference delay vector
``Y_i`` find its nearest neighbour ``Y_j`` outside the Theiler window
(``|i - j| > w``), follow both for ``k`` steps and average
``ln ||Y_{i+k} - Y_{j+k}||`` over the pairs.  The mean log-divergence curve
``y(k)`` grows like ``lambda_1 * k * dt`` between an initial transient (the
separation turning into the most unstable direction, and the noise jump)
and saturation at the attractor size.

Implementation
--------------
* Neighbours: :class:`scipy.spatial.cKDTree` with an **exact** Theiler
  exclusion: ``k1``, then ``k2`` neighbours are queried (the second round only
  for the reference points still unresolved), with ``k1``/``k2`` chosen per
  search from a probe of 128 reference points and a cost model (e.g. 32/64 for
  50 Hz attitude at m = 6, where a median of 19 temporal neighbours are closer
  than the true one; 8 for 10 Hz position); the rest, typical of densely
  sampled smooth signals whose ``2 w`` temporal neighbours are all closer than
  any other point, go to an exact search over recursive halves of the time
  axis.  Measured on the simulated 10-minute log's 50 Hz hover attitude
  (N = 27,000, m = 6, w ~ 150): 0.53 s instead of 0.66 s for all reference
  points, 95 ms instead of 130 ms with a surrogate's 3,800.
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


def _query_valid(tree, offset, P, qi, theiler, p, workers, exclude_zero, k0, max_k, k_from=0):
    """Nearest point of ``tree`` (holding points ``offset..``) outside the Theiler window of each query.

    ``k`` grows (k0, 4 k0, ...) only for the queries still unresolved; ``k_from``
    neighbours already seen to be invalid are skipped.
    Returns (j, d) with j = -1 / d = inf when nothing valid was found within ``max_k``.
    """
    nq = qi.size
    jj = np.full(nq, -1, dtype=np.int64)
    dd = np.full(nq, np.inf)
    npts = tree.n
    max_k = int(min(max_k, npts))
    pending = np.arange(nq)
    k_done = int(min(max(k_from, 0), max_k))  # the first k_from neighbours are known to be invalid
    k = int(min(max(k0, k_done + 1, 1), max_k))
    while pending.size and k_done < max_k:
        ks = np.arange(k_done + 1, k + 1)
        # threads cost more than they save on small query sets
        d, j = tree.query(P[qi[pending]], k=ks, p=p, workers=workers if pending.size >= 20000 else 1)
        d = d.reshape(pending.size, -1)
        j = j.reshape(pending.size, -1)
        ok = j < npts
        jg = j + offset
        ok &= np.abs(jg - qi[pending][:, None]) > theiler
        if exclude_zero:
            ok &= d > 0
        found = ok.any(axis=1)
        first = ok.argmax(axis=1)
        rows = np.nonzero(found)[0]
        jj[pending[rows]] = jg[rows, first[rows]]
        dd[pending[rows]] = d[rows, first[rows]]
        pending = pending[~found]
        k_done = k
        k = int(min(4 * k, max_k))
    return jj, dd


def _pair_dist(A, B, p):
    diff = A[:, None, :] - B[None, :, :]
    if np.isinf(p):
        return np.abs(diff).max(axis=2)
    if p == 2:
        return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    return (np.abs(diff) ** p).sum(axis=2) ** (1.0 / p)


def _nn_time_tree(P, qi, ncand, theiler, p, workers, exclude_zero, leaf):
    """Exact Theiler-excluded nearest neighbours by recursive halving of the time axis.

    For a query in one half, the other half holds only ``<= theiler`` excluded
    points (next to the split), so a KD-tree on it resolves the query with a
    small ``k``; recursing into the query's own half and brute-forcing the
    final leaf (at most ``leaf`` points) covers every candidate exactly once.
    Cost: about ``log2(N / leaf)`` small-k queries per point, whatever the
    sampling rate, where plain k-growth would need up to ``2 w + 2`` neighbours.
    """
    from scipy.spatial import cKDTree

    best_j = np.full(qi.size, -1, dtype=np.int64)
    best_d = np.full(qi.size, np.inf)
    stack = [(0, int(ncand), np.arange(qi.size))]
    while stack:
        lo, hi, sel = stack.pop()
        if sel.size == 0:
            continue
        if hi - lo <= leaf:
            pts = P[lo:hi]
            jidx = np.arange(lo, hi)
            step = max(1, (8 * 2**20) // (8 * max(1, hi - lo) * P.shape[1]))
            for s0 in range(0, sel.size, step):
                ss = sel[s0 : s0 + step]
                D = _pair_dist(P[qi[ss]], pts, p)
                bad = np.abs(qi[ss][:, None] - jidx[None, :]) <= theiler
                if exclude_zero:
                    bad |= D <= 0
                D[bad] = np.inf
                arg = D.argmin(axis=1)
                dmin = D[np.arange(ss.size), arg]
                better = dmin < best_d[ss]
                best_d[ss[better]] = dmin[better]
                best_j[ss[better]] = jidx[arg[better]]
            continue
        mid = (lo + hi) // 2
        left = sel[qi[sel] < mid]
        right = sel[qi[sel] >= mid]
        for qs, (slo, shi) in ((left, (mid, hi)), (right, (lo, mid))):
            if qs.size == 0:
                continue
            tree = cKDTree(P[slo:shi])
            j, d = _query_valid(tree, slo, P, qi[qs], theiler, p, workers, exclude_zero, 1, shi - slo)
            better = d < best_d[qs]
            best_d[qs[better]] = d[better]
            best_j[qs[better]] = j[better]
        stack.append((lo, mid, left))
        stack.append((mid, hi, right))
    return best_j, best_d


#: Cost model of one cKDTree query (microseconds per point): ``a + b * k`` for
#: ``k`` neighbours, and ``c`` per point for the time-halving search.  Measured
#: on delay-embedded 50 Hz attitude series (m = 6, N = 4,000-27,000) on the
#: 2-core CI machine; only the ratios matter (they pick the k schedule).
_COST_A, _COST_B, _COST_TIME_TREE = 0.6, 0.35, 40.0
#: Reference points probed to choose the k schedule, and the k they are probed with.
_PROBE_N, _PROBE_K = 128, 64


def _plan_k(rank: np.ndarray, kmax: int) -> list[int]:
    """k schedule minimising the modelled cost, given the rank of the first valid neighbour in a probe.

    ``rank`` is 1-based (``inf`` when no valid neighbour was among the probe's
    ``k``).  A schedule ``[k1, k2]`` queries every point with ``k1``, the points
    still unresolved with ``k2``, and sends the rest to the time-halving search.
    """
    r = np.asarray(rank, dtype=np.float64)
    grid = [k for k in (1, 2, 4, 8, 12, 16, 24, 32, 48, 64, 96, 128) if k <= kmax] or [max(1, kmax)]

    def tail(k):
        return float(np.mean(r > k)) if r.size else 1.0

    best = None
    for i, k1 in enumerate(grid):
        t1 = tail(k1)
        plans = [([k1], t1 * _COST_TIME_TREE)]
        for k2 in grid[i + 1:]:
            # the probe only sees ranks up to _PROBE_K: beyond it assume the worst
            t2 = tail(k2) if k2 <= _PROBE_K else tail(_PROBE_K)
            plans.append(([k1, k2], t1 * (_COST_A + _COST_B * k2) + t2 * _COST_TIME_TREE))
        for ks, rest in plans:
            cost = _COST_A + _COST_B * k1 + rest
            if best is None or cost < best[0] - 1e-12:
                best = (cost, ks)
    return best[1]


def nearest_neighbors(
    points,
    theiler: int,
    *,
    ref=None,
    candidates: int | None = None,
    p: float = 2.0,
    k0: int | None = None,
    workers: int = -1,
    exclude_zero: bool = True,
    max_k: int | None = None,
):
    """Nearest neighbour of each reference point outside the Theiler window (exact).

    A KD-tree over all candidates is queried for the ``k`` nearest points and
    the first one outside the window is kept; the points whose ``k`` nearest
    all lie inside it are queried again with a larger ``k``, and those still
    unresolved (typical of densely sampled smooth signals, whose ``2 w``
    temporal neighbours are all closer than any other point) go to a search
    over recursive halves of the time axis (``_nn_time_tree``), which is exact
    and needs only small ``k``.

    By default the ``k`` schedule is chosen per call: a probe of
    ``_PROBE_N`` evenly spaced reference points (queried with ``k = 64``; their
    answers are kept) measures how far down the neighbour list the first valid
    point lies, and the one- or two-stage schedule with the least modelled cost
    is used (e.g. ``[32, 64]`` for 50 Hz attitude, ``[8]`` for 10 Hz position).
    This only changes how fast the answer is found, never the answer.

    Parameters
    ----------
    points : array_like, shape (N, d)
    theiler : int
        Neighbours with ``|i - j| <= theiler`` are excluded.
    ref : array_like of int, optional
        Indices of the reference points (default: all).
    candidates : int, optional
        Only ``points[:candidates]`` may be neighbours (default: all).
    p : float
        Minkowski norm (2 = Euclidean, ``inf`` = maximum norm).
    k0 : int, optional
        Neighbours asked for in the first round; with ``k0`` given, ``k`` grows
        x4 up to ``max_k`` (default 32) for the unresolved points (the fixed
        schedule).  Default: the adaptive schedule described above.
    workers : int
        Threads for the cKDTree queries (-1 = all cores).
    exclude_zero : bool
        Skip neighbours at distance 0 (exact duplicates, e.g. sample-and-hold).
    max_k : int, optional
        Largest ``k`` before switching to the time-halving search.

    Returns
    -------
    nn : numpy.ndarray of int64, shape (len(ref),)
        Neighbour index, or -1 when there is none.
    dist : numpy.ndarray of float64
        Distance to it (``inf`` when none).
    """
    from scipy.spatial import cKDTree

    P = np.ascontiguousarray(np.asarray(points, dtype=np.float64))
    if P.ndim == 1:
        P = P[:, None]
    n = P.shape[0]
    ncand = n if candidates is None else int(min(candidates, n))
    ref = np.arange(n, dtype=np.int64) if ref is None else np.asarray(ref, dtype=np.int64)
    nn = np.full(ref.size, -1, dtype=np.int64)
    dist = np.full(ref.size, np.inf)
    if ncand < 1 or ref.size == 0:
        return nn, dist
    theiler = int(max(theiler, 0))
    tree = cKDTree(P[:ncand])
    if k0 is not None:
        mk = 32 if max_k is None else int(max_k)
        nn, dist = _query_valid(tree, 0, P, ref, theiler, p, workers, exclude_zero, int(k0), max(int(k0), mk))
    else:
        kcap = int(min(ncand, 128 if max_k is None else max(int(max_k), 1)))
        todo = np.arange(ref.size)
        if ref.size > 4 * _PROBE_N and kcap > 8:
            # probe: the rank of the first valid neighbour decides the k schedule
            pi = np.unique(np.linspace(0, ref.size - 1, _PROBE_N).round().astype(np.int64))
            kp = int(min(_PROBE_K, kcap))
            d, j = tree.query(P[ref[pi]], k=kp, p=p, workers=1)
            d = d.reshape(pi.size, -1)
            j = j.reshape(pi.size, -1)
            ok = (j < ncand) & (np.abs(j - ref[pi][:, None]) > theiler)
            if exclude_zero:
                ok &= d > 0
            found = ok.any(axis=1)
            first = ok.argmax(axis=1)
            rank = np.where(found, first + 1, np.inf)
            rows = np.nonzero(found)[0]
            nn[pi[rows]] = j[rows, first[rows]]
            dist[pi[rows]] = d[rows, first[rows]]
            plan = _plan_k(rank, kcap)
            todo = np.setdiff1d(todo, pi[rows], assume_unique=True)
        else:
            plan = [min(8, kcap), min(32, kcap)] if kcap > 8 else [kcap]
        k_done = 0
        for k in plan:
            if todo.size == 0 or k <= k_done:
                continue
            jj, dd = _query_valid(tree, 0, P, ref[todo], theiler, p, workers, exclude_zero, k, k, k_from=k_done)
            hit = jj >= 0
            nn[todo[hit]] = jj[hit]
            dist[todo[hit]] = dd[hit]
            todo = todo[~hit]
            k_done = k
    del tree
    todo = np.nonzero(nn < 0)[0]
    if todo.size:
        leaf = int(max(4 * (theiler + 1), 1024))
        inside = todo[ref[todo] < ncand]
        if inside.size:
            j, d = _nn_time_tree(P, ref[inside], ncand, theiler, p, workers, exclude_zero, leaf)
            nn[inside] = j
            dist[inside] = d
        outside = todo[ref[todo] >= ncand]
        if outside.size:  # references beyond the candidate range: brute force is bounded by ncand
            tree = cKDTree(P[:ncand])
            j, d = _query_valid(tree, 0, P, ref[outside], theiler, p, workers, exclude_zero, 8, ncand)
            nn[outside] = j
            dist[outside] = d
    return nn, dist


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
    if nv < 2 * theiler + 4:
        raise ValueError(f"{nv} vectors are too few for a Theiler window of {theiler}")
    ncand = nv
    if followable:
        if max_horizon == "auto":
            raise ValueError("followable=True needs an integer max_horizon")
        ncand = nv - int(max_horizon)
        if ncand < 2 * theiler + 4:
            raise ValueError(f"{nv} vectors are too few for a horizon of {max_horizon} and a Theiler window of {theiler}")
    ref = np.arange(0, ncand, max(1, int(ref_stride)), dtype=np.int64)
    if neighbors is not None:
        nn = np.array(neighbors[0], dtype=np.int64)
        d0 = np.array(neighbors[1], dtype=np.float64)
        if nn.shape != ref.shape or d0.shape != ref.shape:
            raise ValueError("neighbors must be aligned with the reference points")
        unknown = np.nonzero(nn < 0)[0]
    else:
        nn = d0 = None
        unknown = None
    if nn is None or unknown.size:
        Y = coords.matrix()
        if nn is None:
            nn, d0 = nearest_neighbors(Y, theiler, ref=ref, candidates=ncand, workers=workers)
        else:
            j_u, d_u = nearest_neighbors(Y, theiler, ref=ref[unknown], candidates=ncand, workers=workers)
            nn[unknown] = j_u
            d0[unknown] = d_u
        del Y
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
        auto = True
    else:
        K = int(min(int(max_horizon), nv - 1))
        auto = False
    sums, cnts = _accumulate(coords, i, j, block_id, n_blocks, 0, K, nv, noise_d2)
    while auto:
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = sums.sum(0) / cnts.sum(0)
        if saturated(mean) or K >= horizon_cap:
            break
        K2 = int(min(max(K + 8, int(1.5 * K)), horizon_cap))
        s2, c2 = _accumulate(coords, i, j, block_id, n_blocks, K + 1, K2, nv, noise_d2)
        sums = np.concatenate([sums, s2], axis=1)
        cnts = np.concatenate([cnts, c2], axis=1)
        K = K2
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
