"""Lyapunov spectrum from a measured multivariate state: local linear maps and QR.

When a log records (nearly) the whole state of a system, the spectrum can
be estimated in that state space directly, with no delay embedding
(Eckmann & Ruelle 1985, *Rev. Mod. Phys.* 57, 617; Sano & Sawada 1985,
*Phys. Rev. Lett.* 55, 1082; Eckmann, Kamphorst, Ruelle & Ciliberto 1986,
*Phys. Rev. A* 34, 4971):

1. every state column is centred and scaled by its standard deviation
   (pooled over the segments), so that distances weigh the states alike
   (exponents do not depend on a linear change of coordinates);
2. at every reference point ``x_i`` the ``k`` nearest neighbours ``x_j`` are
   found (KD-tree) among the points of *any* segment whose image ``x_{j+m}``
   lies in the same segment, excluding points of the reference's own segment
   closer than the Theiler window ``w`` in time;
3. an affine map ``x_{j+m} ~ c + A (x_j - x_i)`` is fitted by least squares;
   ``A`` is the local Jacobian of the ``m``-step flow;
4. the maps are multiplied along the reference trajectory ``i, i+m,
   i+2m, ...`` (within its segment, one chain per start offset ``0..m-1``)
   with QR re-orthonormalisation at every map; the exponents are the means of
   ``ln |R_ii|`` divided by ``m dt``, sorted, largest first.  The orthonormal
   frame is carried from one chain to the next;
5. confidence intervals: the per-map ``ln |R_ii|`` are grouped by segment (when
   there are at least 10 segments) or by contiguous blocks (at least 10 in
   all), the groups are resampled with replacement and the means recomputed
   (percentile intervals).

Automatic choices (all reported)
--------------------------------
* ``w``: the largest over the columns of the first lag where the pooled
  autocorrelation falls below 1/e (at least 1 sample);
* ``k`` and ``m``: on a grid (``k`` in 2, 3, 5, 8, 13, ..., 144 times ``d + 1``,
  at most 1000 and a third of the points; ``m`` in 1, 2, 4, 8, 16 samples,
  bounded by the segments' length) the local affine maps predict the
  ``m``-step change ``x_{i+m} - x_i`` of 300 held-out reference points; the
  error is taken relative to the change's size.  Starting from ``m = 1``, the
  step is doubled while doubling cuts that error below 0.7 of its value: state
  noise adds a relative error ~ noise / (change over m samples), which halves
  when ``m`` doubles, while the deterministic error (curvature of the flow)
  does not shrink.  Clean data therefore keep ``m = 1`` (Henon, Lorenz, the
  linear test system) and noisy, densely sampled data get a longer step
  (Lorenz at dt = 0.01 with 1 % noise: ``m = 16``, which brings the
  contracting exponent from -218 at ``m = 1`` to -14.9).  ``k`` is the count
  with the smallest error at the chosen step.  Too few neighbours over-fit the
  noise, too many average over curvature: a chaotic map picks few (Henon: 6),
  a noisy linear system many.

Validation (``tests/test_statespace.py``; numbers measured there)
-----------------------------------------------------------------
* Henon map (a = 1.4, b = 0.3) from (x, y), 5000 iterates: 0.4192, -1.6232
  per iteration (Sprott 2003) measured as 0.415, -1.613 (errors 0.004,
  0.011); the sum, ln 0.3 = -1.204, as -1.198;
* Lorenz (10, 28, 8/3) from (x, y, z) at dt = 0.01, 20 000 samples:
  0.906, 0, -14.57 measured as 0.865, 0.038, -14.63 (0.04, 0.04, 0.06); the
  sum (the constant trace of the Jacobian, -41/3) to 0.05; with 1 % noise on
  every state (10 000 samples) the step becomes 16 samples and the spectrum
  0.73, 0.12, -16.5;
* a noise-driven linear stable system (4 states, eigenvalues -0.2 +- i,
  -0.5, -1.0, a random non-orthogonal basis; dt = 0.1 s, 6000 samples):
  -0.183, -0.213, -0.453, -1.114, i.e. the real parts to 0.02, 0.01, 0.05
  and 0.11 1/s; the sum (the trace, -1.9) to 0.06.  A global VAR(1) fit of
  the same samples is 0.08 off on the fastest pole: that error is sampling,
  not the method.

The tests' tolerances are about three times these errors.

Limits: the state must be (close to) the whole state (hidden controller
states make a measured state non-Markov; the estimator then measures the
spectrum of the best local linear predictor on the measured coordinates);
exponents much more negative than ``-ln(noise-to-signal) / (m dt)`` are lost
in the noise; with measurement noise the fitted maps are biased towards
contraction (errors in the regressors).  ``docs/lyapunov.md`` gives the
lengths and noise levels measured.

Size: under 400 lines of code; the rest is the method and its validation record.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from logcheck.errors import LogcheckError

__all__ = ["StateSpaceSpectrum", "statespace_spectrum", "MAX_DIM", "MAX_POINTS"]

MAX_DIM = 24
MAX_POINTS = 2_000_000
K_FACTORS = (2, 3, 5, 8, 13, 21, 34, 55, 89, 144)
MAX_NEIGHBOURS = 1000
M_CANDIDATES = (1, 2, 4, 8, 16, 32)
#: keep doubling the step while that cuts the relative prediction error to less than this fraction
STEP_GAIN = 0.7


@dataclass(repr=False)
class StateSpaceSpectrum:
    """The spectrum measured in a state space, with its choices and CIs.

    Attributes
    ----------
    exponents : ndarray (d,)
        Sorted, largest first, in 1 / (time unit of ``dt``).
    ci_low, ci_high : ndarray (d,)
        Percentile bootstrap interval at level ``ci_level``.
    n : int
        Points used (all segments).
    n_segments, n_reference_points : int
        Segments pooled; local maps fitted and multiplied.
    neighbours, step : int
        ``k`` and ``m`` (samples); ``step_time = m dt``.
    theiler : int
        Temporal exclusion window (samples).
    radius : float
        Median distance to the k-th neighbour, in scaled units (standard deviations).
    columns : list of str
    scale : list of float
        Standard deviation of each column (the scaling used).
    ci_method : str
        ``"segments"`` or ``"blocks"`` (see the module docstring).
    selection : list of dict
        The (k, m) grid with the relative prediction errors.
    history_t, history : ndarray
        Running exponents (sorted) against elapsed map time.
    """

    exponents: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    n: int
    n_segments: int
    n_reference_points: int
    neighbours: int
    step: int
    dt: float
    theiler: int
    radius: float
    columns: list
    scale: list
    ci_level: float
    ci_method: str
    n_boot: int
    selection: list = field(default_factory=list)
    history_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    warnings: list = field(default_factory=list)
    elapsed_s: float = 0.0

    @property
    def sum(self) -> float:
        return float(np.sum(self.exponents))

    @property
    def step_time(self) -> float:
        return self.step * self.dt

    def to_dict(self, history: bool = False) -> dict[str, Any]:
        """The ``logcheck lyapunov --spectrum --json`` layout plus the details."""
        d = {
            "exponents": self.exponents.tolist(), "ci_low": self.ci_low.tolist(), "ci_high": self.ci_high.tolist(),
            "n": self.n, "neighbours": self.neighbours, "step": self.step, "sum": self.sum,
            "step_time": self.step_time, "dt": self.dt, "n_segments": self.n_segments,
            "n_reference_points": self.n_reference_points, "theiler": self.theiler, "radius": self.radius,
            "columns": list(self.columns), "scale": list(self.scale), "ci_level": self.ci_level,
            "ci_method": self.ci_method, "n_boot": self.n_boot, "selection": self.selection,
            "warnings": list(self.warnings),
            "method": "local linear maps on nearest neighbours + QR (Eckmann & Ruelle 1985; Sano & Sawada 1985)",
        }
        if history:
            d["history_t"] = self.history_t.tolist()
            d["history"] = self.history.tolist()
        return d

    def __repr__(self) -> str:
        from .._textsafe import brief

        return (f"<StateSpaceSpectrum {brief(self.exponents)} per unit time; {len(self.columns)} states, n={self.n} "
                f"in {self.n_segments} segment(s), {self.neighbours} neighbours, step {self.step}>")


def _as_segments(segments, names) -> tuple[list[np.ndarray], list[str]]:
    if isinstance(segments, np.ndarray):
        segments = [segments]
    elif not isinstance(segments, (list, tuple)):
        raise LogcheckError("state-space spectrum: expected an array (samples x states) or a list of them")
    segs = []
    d = None
    for s in segments:
        a = np.asarray(s, dtype=float)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise LogcheckError("state-space spectrum: every segment must be a 2-D array (samples x states)")
        if d is None:
            d = a.shape[1]
        elif a.shape[1] != d:
            raise LogcheckError(f"state-space spectrum: segments have {d} and {a.shape[1]} columns")
        # a non-finite row splits the segment (a gap)
        bad = ~np.all(np.isfinite(a), axis=1)
        if bad.any():
            cuts = np.flatnonzero(bad)
            start = 0
            for c in list(cuts) + [a.shape[0]]:
                if c > start:
                    segs.append(a[start:c])
                start = c + 1
        else:
            segs.append(a)
    if d is None or not segs:
        raise LogcheckError("state-space spectrum: no finite samples")
    if not 1 <= d <= MAX_DIM:
        raise LogcheckError(f"state-space spectrum: {d} state columns; at most {MAX_DIM} are supported")
    names = list(names) if names is not None else [f"s{i}" for i in range(d)]
    if len(names) != d:
        raise LogcheckError(f"state-space spectrum: {len(names)} names for {d} columns")
    return segs, names


def _decorrelation(segs: list[np.ndarray], max_lag: int) -> int:
    """Largest over the columns of the first lag where the pooled autocorrelation drops below 1/e."""
    worst = 1
    for j in range(segs[0].shape[1]):
        num = np.zeros(max_lag + 1)
        den = 0.0
        for s in segs:
            x = s[:, j] - s[:, j].mean()
            den += float(x @ x)
            L = min(max_lag, x.size - 1)
            for lag in range(1, L + 1):
                num[lag] += float(x[:-lag] @ x[lag:])
        if den <= 0:
            continue
        ac = num / den
        below = np.flatnonzero(ac[1:] < math.exp(-1.0))
        lag = int(below[0]) + 1 if below.size else max_lag
        worst = max(worst, lag)
    return worst


class _Pool:
    """All points of all segments, with the bookkeeping for neighbours and images."""

    def __init__(self, segs: list[np.ndarray]):
        self.X = np.concatenate(segs)
        self.seg = np.concatenate([np.full(len(s), i) for i, s in enumerate(segs)])
        self.pos = np.concatenate([np.arange(len(s)) for s in segs])
        self.start = np.cumsum([0] + [len(s) for s in segs])[:-1]
        self.length = np.array([len(s) for s in segs])

    def valid(self, m: int) -> np.ndarray:
        """Global indices of points whose m-step image lies in the same segment."""
        return np.flatnonzero(self.pos + m < self.length[self.seg])


#: above this many state columns a KD-tree is no faster than brute force; below this many candidate x
#: reference pairs per call brute force (BLAS distances + partial sort) is used
BRUTE_DIM = 6
BRUTE_PAIRS = 4_000_000_000


def _query(pool: _Pool, tree, cand: np.ndarray, r: np.ndarray, kq: int) -> np.ndarray:
    """Indices into ``cand`` of the ``kq`` nearest candidates of each reference, nearest first."""
    X = pool.X
    if X.shape[1] >= BRUTE_DIM and cand.size * r.size <= BRUTE_PAIRS:
        C = X[cand]
        cn = np.einsum("ij,ij->i", C, C)
        out = np.empty((r.size, kq), dtype=np.int64)
        step = max(1, 4_000_000 // max(cand.size, 1))
        for b in range(0, r.size, step):
            Q = X[r[b:b + step]]
            D = cn[None, :] - 2.0 * (Q @ C.T)      # |q|^2 omitted: the same for every candidate of a row
            if kq < cand.size:
                part = np.argpartition(D, kq - 1, axis=1)[:, :kq]
            else:
                part = np.broadcast_to(np.arange(cand.size), (Q.shape[0], cand.size)).copy()
            order = np.argsort(np.take_along_axis(D, part, axis=1), axis=1, kind="stable")
            out[b:b + step] = np.take_along_axis(part, order, axis=1)
        return out
    _, idx = tree.query(X[r], k=kq)
    return np.asarray(idx).reshape(r.size, kq)


def _neighbours(pool: _Pool, tree, cand: np.ndarray, refs: np.ndarray, k: int, w: int):
    """k nearest valid neighbours of each reference (global indices), Theiler-excluded; -1 where missing."""
    kq = min(cand.size, k + 2 * w + 1)
    out = np.full((refs.size, k), -1, dtype=np.int64 if pool.X.shape[0] > 2**31 - 1 else np.int32)
    chunk = max(1, 200_000 // max(kq, 1))
    for a in range(0, refs.size, chunk):
        r = refs[a:a + chunk]
        idx = _query(pool, tree, cand, r, kq)
        g = cand[np.minimum(idx, cand.size - 1)]
        ok = idx < cand.size
        same = pool.seg[g] == pool.seg[r][:, None]
        near = np.abs(pool.pos[g] - pool.pos[r][:, None]) <= w
        ok &= ~(same & near)
        # keep the first k admissible (the query returns them nearest first)
        rank = np.cumsum(ok, axis=1)
        keep = ok & (rank <= k)
        rows, cols = np.nonzero(keep)
        out_r = out[a:a + r.size]
        out_r[rows, rank[rows, cols] - 1] = g[rows, cols]
    return out


def _fit_maps(pool: _Pool, refs: np.ndarray, nb: np.ndarray, m: int):
    """Affine local fits: returns A (N, d, d), ok mask (N,), and the fitted offsets c (N, d)."""
    X = pool.X
    N, k = nb.shape
    d = X.shape[1]
    A = np.zeros((N, d, d))
    C = np.zeros((N, d))
    okm = np.all(nb >= 0, axis=1)
    chunk = max(1, 4_000_000 // max(k * (d + 1), 1))
    idx_all = np.flatnonzero(okm)
    for a in range(0, idx_all.size, chunk):
        ii = idx_all[a:a + chunk]
        J = nb[ii]
        Y = X[J] - X[refs[ii]][:, None, :]
        Z = X[J + m]
        # normal equations of [1, Y] beta = Z, assembled from batched matrix products (BLAS) and sums
        Yt = np.swapaxes(Y, 1, 2)
        GtG = np.empty((ii.size, d + 1, d + 1))
        GtG[:, 0, 0] = k
        sy = Y.sum(axis=1)
        GtG[:, 0, 1:] = sy
        GtG[:, 1:, 0] = sy
        GtG[:, 1:, 1:] = Yt @ Y
        GtZ = np.empty((ii.size, d + 1, d))
        GtZ[:, 0, :] = Z.sum(axis=1)
        GtZ[:, 1:, :] = Yt @ Z
        lam = 1e-10 * np.trace(GtG, axis1=1, axis2=2)[:, None, None]
        beta = np.linalg.solve(GtG + lam * np.eye(d + 1), GtZ)
        C[ii] = beta[:, 0, :]
        A[ii] = np.swapaxes(beta[:, 1:, :], 1, 2)
    return A, okm, C


def _select(pool: _Pool, tree_cache, d: int, w: int, m_list, k_list, rng, n_test: int = 300):
    """Choose (k, m) by the held-out relative prediction error of the m-step change (see the module docstring).

    Steps are tried in increasing order and the search stops at the first doubling that no longer pays.  For
    one step, a single neighbour query with the largest k serves every k (the first k admissible neighbours
    are a prefix of the first k_max).
    """
    rows = []
    best_m: dict[int, tuple] = {}
    current = None
    for m in sorted(m_list):
        cand = pool.valid(m)
        ks = [k for k in k_list if k + 2 * w + 1 <= cand.size]
        if not ks:
            continue
        tree = tree_cache(m, cand)
        refs = rng.choice(cand, size=min(n_test, cand.size), replace=False)
        # fit on the neighbours, predict the reference's own image (the reference is not its own neighbour:
        # the Theiler exclusion removes it)
        nb_all = _neighbours(pool, tree, cand, refs, max(ks), w)
        for k in ks:
            nb = np.ascontiguousarray(nb_all[:, :k])
            A, ok, C = _fit_maps(pool, refs, nb, m)
            if ok.sum() < 10:
                continue
            pred = C[ok]  # the map at y = 0 is the prediction of x_{i+m}
            actual = pool.X[refs[ok] + m]
            change = actual - pool.X[refs[ok]]
            err = float(np.median(np.linalg.norm(pred - actual, axis=1)) /
                        max(np.median(np.linalg.norm(change, axis=1)), 1e-300))
            rows.append({"neighbours": int(k), "step": int(m), "relative_error": err})
            if m not in best_m or err < best_m[m][0]:
                best_m[m] = (err, k, m)
        if m not in best_m:
            continue
        # noise in the states contributes a relative error ~ noise / (m dt |velocity|), which halves when the
        # step doubles; the deterministic (curvature) part does not shrink.  Double the step while it pays.
        if current is None or best_m[m][0] < STEP_GAIN * best_m[current][0]:
            current = m
        else:
            break
    if current is None:
        return None, rows
    return best_m[current], rows


def statespace_spectrum(segments, dt: float, *, names: Sequence[str] | None = None, neighbours: int | None = None,
                        step: int | None = None, theiler: int | None = None, max_reference: int = 20_000,
                        n_boot: int = 500, ci_level: float = 0.95, seed: int = 0,
                        history_points: int = 200) -> StateSpaceSpectrum:
    """Lyapunov spectrum of a measured state (see the module docstring for the method and its validation).

    Parameters
    ----------
    segments : array (n, d) or list of arrays (n_s, d)
        Uniformly sampled states; several segments (flights, phases) are pooled.  A non-finite row splits its
        segment.
    dt : float
        Sampling interval (exponents come out in 1 / unit of ``dt``).
    names : list of str, optional
        Column names (recorded).
    neighbours, step, theiler : int, optional
        Override the automatic ``k``, ``m`` (samples) and Theiler window (samples).
    max_reference : int
        At most this many local maps (chains are subsampled by start offset beyond it); 100..1e6.
    n_boot : int
        Bootstrap resamples for the CIs (0..10000; 0: no CI).
    ci_level : float
    seed : int
        Seeds the bootstrap and the held-out points of the (k, m) selection.

    Returns
    -------
    StateSpaceSpectrum

    Raises
    ------
    LogcheckError
        Bad shapes, too few points for the dimension, a constant column, out-of-range options.
    """
    wall = time.perf_counter()
    _check_options(dt, max_reference, n_boot, ci_level)
    segs, names = _as_segments(segments, names)
    d = segs[0].shape[1]
    segs_s, sd, total = _standardised(segs, names, d)
    pool = _Pool(segs_s)
    warnings: list[str] = []
    rng = np.random.default_rng(seed)
    max_len = int(pool.length.max())
    w = _theiler_window(segs_s, theiler, total, max_len)
    tree_cache = _tree_cache(pool)
    m_list, k_list = _candidates(step, neighbours, d, w, total, max_len)
    best, selection = _select(pool, tree_cache, d, w, m_list, k_list, rng)
    if best is None:
        raise LogcheckError(f"state-space spectrum: too few points ({total}) for {d} states with a Theiler window "
                            f"of {w} samples")
    _, k, m = best
    cand = pool.valid(m)
    chains = _reference_chains(pool, m, max_reference, rng, warnings)
    refs = np.concatenate([c[1] for c in chains])
    chain_seg = np.concatenate([np.full(c[1].size, c[0]) for c in chains])
    nb = _neighbours(pool, tree_cache(m, cand), cand, refs, k, w)
    A, ok, _ = _fit_maps(pool, refs, nb, m)
    radius_rows = nb[ok, -1]
    radius = float(np.median(np.linalg.norm(pool.X[radius_rows] - pool.X[refs[ok]], axis=1))) if ok.any() else math.nan
    if (~ok).any():
        warnings.append(f"{int((~ok).sum())} reference points had fewer than {k} admissible neighbours and were skipped")
    contrib, used = _accumulate_qr(A, ok, d)
    if used.sum() < 10:
        raise LogcheckError("state-space spectrum: fewer than 10 usable local maps")
    tau = m * dt
    cu = contrib[used]
    mean = cu.mean(axis=0) / tau
    exps = mean[np.argsort(-mean, kind="stable")]
    hist_t, hist = _history(cu, tau, history_points)
    lo, hi_ci, ci_method, n_units = _bootstrap_ci(cu, chain_seg[used], refs[used], tau, n_boot, ci_level, rng)
    if n_units < 10:
        warnings.append(f"only {n_units} resampling units: the CI is rough")
    return StateSpaceSpectrum(
        exponents=exps, ci_low=lo, ci_high=hi_ci, n=int(total), n_segments=len(segs_s),
        n_reference_points=int(used.sum()), neighbours=int(k), step=int(m), dt=float(dt), theiler=int(w),
        radius=radius, columns=names, scale=sd.tolist(), ci_level=float(ci_level), ci_method=ci_method,
        n_boot=int(n_boot), selection=selection, history_t=hist_t, history=hist, warnings=warnings,
        elapsed_s=time.perf_counter() - wall)


def _check_options(dt, max_reference, n_boot, ci_level) -> None:
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise LogcheckError(f"state-space spectrum: dt must be a positive number, got {dt!r}")
    if not 100 <= int(max_reference) <= 1_000_000:
        raise LogcheckError(f"state-space spectrum: max_reference must be in [100, 1e6], got {max_reference}")
    if not 0 <= int(n_boot) <= 10_000:
        raise LogcheckError(f"state-space spectrum: n_boot must be in [0, 10000], got {n_boot}")
    if not 0.5 <= ci_level < 1.0:
        raise LogcheckError(f"state-space spectrum: ci_level must be in [0.5, 1), got {ci_level}")


def _standardised(segs: list, names: list, d: int):
    """``(segments centred and scaled by the pooled sd, that sd, the number of points)``; refuses too few points
    for the dimension and constant columns."""
    total = sum(len(s) for s in segs)
    if total > MAX_POINTS:
        raise LogcheckError(f"state-space spectrum: {total} points; at most {MAX_POINTS} are supported")
    need = 20 * (d + 1)
    segs = [s for s in segs if len(s) >= 4]
    total = sum(len(s) for s in segs)
    if total < need:
        raise LogcheckError(f"state-space spectrum: {total} usable points for {d} states; at least {need} needed "
                            f"(20 per fitted parameter of a local map)")
    pooled = np.concatenate(segs)
    mu = pooled.mean(axis=0)
    sd = pooled.std(axis=0)
    if np.any(~(sd > 0)):
        bad = [names[i] for i in np.flatnonzero(~(sd > 0))]
        raise LogcheckError(f"state-space spectrum: column(s) {', '.join(bad)} constant; drop them")
    return [(s - mu) / sd for s in segs], sd, total


def _theiler_window(segs_s: list, theiler, total: int, max_len: int) -> int:
    """The given Theiler window (checked) or the automatic one (decorrelation lag, capped by the data)."""
    if theiler is None:
        w = _decorrelation(segs_s, max_lag=max(1, min(500, max_len // 4)))
        return min(w, max(1, total // (20 * len(segs_s) + 1)))
    w = int(theiler)
    if not 0 <= w <= total // 4:
        raise LogcheckError(f"state-space spectrum: theiler must be in [0, {total // 4}] samples, got {theiler}")
    return w


def _tree_cache(pool: _Pool):
    """A function ``(m, cand) -> KD-tree of the candidates of step m``, built once per step."""
    from scipy.spatial import cKDTree

    trees: dict[int, Any] = {}

    def tree_cache(m, cand):
        if m not in trees:
            trees[m] = cKDTree(pool.X[cand])
        return trees[m]

    return tree_cache


def _candidates(step, neighbours, d: int, w: int, total: int, max_len: int):
    """The steps and neighbour counts the selection may choose from (a given one alone, checked)."""
    m_list = [step] if step is not None else [m for m in M_CANDIDATES if m <= max(1, max_len // 8)]
    k_list = [neighbours] if neighbours is not None else sorted({f * (d + 1) for f in K_FACTORS})
    if step is not None and not 1 <= int(step) <= max(1, max_len // 4):
        raise LogcheckError(f"state-space spectrum: step must be in [1, {max(1, max_len // 4)}] samples, got {step}")
    if neighbours is not None and not d + 2 <= int(neighbours) <= 2000:
        raise LogcheckError(f"state-space spectrum: neighbours must be in [{d + 2}, 2000], got {neighbours}")
    if neighbours is not None and int(neighbours) + 2 * w + 1 > total // 3:
        raise LogcheckError(f"state-space spectrum: neighbours {neighbours} too many for {total} points with a Theiler "
                            f"window of {w} (at most {max(total // 3 - 2 * w - 1, 0)})")
    if neighbours is None:
        k_list = [k for k in k_list if k <= MAX_NEIGHBOURS and k + 2 * w + 1 <= total // 3] or [d + 2]
    return m_list, k_list


def _reference_chains(pool: _Pool, m: int, max_reference: int, rng, warnings: list) -> list:
    """Reference chains ``(segment, global indices i, i+m, ...)``, one per segment and start offset, whole chains
    subsampled (spread over segments and offsets) when there are more than ``max_reference`` maps."""
    chains = []
    for s in range(len(pool.length)):
        L = int(pool.length[s])
        for o in range(min(m, max(L - m, 0))):
            loc = np.arange(o, L - m, m)
            if loc.size:
                chains.append((s, pool.start[s] + loc))
    n_maps = sum(c[1].size for c in chains)
    if n_maps > max_reference:
        keep = rng.permutation(len(chains))
        acc, chosen = 0, []
        for i in keep:
            if acc >= max_reference:
                break
            chosen.append(i)
            acc += chains[i][1].size
        chains = [chains[i] for i in sorted(chosen)]
        warnings.append(f"{n_maps} local maps available; {acc} used (max_reference = {max_reference})")
    return chains


def _accumulate_qr(A: np.ndarray, ok: np.ndarray, d: int):
    """``ln|R_jj|`` of each map along the chains (``A Q = Q' R``, the frame carried from map to map) and which
    maps were usable."""
    from scipy.linalg.lapack import dgeqrf, dorgqr

    Q = np.eye(d)
    contrib = np.zeros((A.shape[0], d))
    used = np.zeros(A.shape[0], dtype=bool)
    for t in np.flatnonzero(ok):
        # LAPACK directly (Householder QR, then Q formed): the same factorisation as numpy.linalg.qr without
        # its per-call Python overhead, which dominates for d ~ 12
        qr, tau_h, _, info = dgeqrf(A[t] @ Q)
        diag = qr.diagonal().copy()
        if info != 0 or not np.all(np.isfinite(diag)) or np.any(diag == 0):
            continue
        Qn, _, info = dorgqr(qr, tau_h)
        if info != 0:
            continue
        Q = Qn * np.where(diag < 0, -1.0, 1.0)
        contrib[t] = np.log(np.abs(diag))
        used[t] = True
    return contrib, used


def _history(cu: np.ndarray, tau: float, history_points: int):
    """Running sorted estimates at up to ``history_points`` map counts: ``(times, values)``."""
    csum = np.cumsum(cu, axis=0)
    nh = min(history_points, cu.shape[0])
    hi = np.unique(np.linspace(0, cu.shape[0] - 1, nh).astype(int))
    return (hi + 1) * tau, -np.sort(-(csum[hi] / (hi + 1)[:, None] / tau), axis=1)


def _bootstrap_ci(cu: np.ndarray, seg_used: np.ndarray, refs_used: np.ndarray, tau: float, n_boot: int,
                  ci_level: float, rng):
    """Percentile CIs by resampling segments (>= 10) or >= 10 contiguous blocks: ``(lo, hi, method, units)``."""
    d = cu.shape[1]
    n_seg = len(set(int(s) for s in seg_used))
    if n_seg >= 10:
        units = seg_used
        ci_method = "segments"
    else:
        units = np.zeros(cu.shape[0], dtype=np.int64)
        per = max(1, int(math.ceil(10 / max(n_seg, 1))))
        uid = 0
        for s in np.unique(seg_used):
            idx = np.flatnonzero(seg_used == s)
            # blocks in time order within the segment: sort its maps by reference position
            idx = idx[np.argsort(refs_used[idx], kind="stable")]
            for part in np.array_split(idx, per):
                units[part] = uid
                uid += 1
        ci_method = "blocks"
    uniq, inv = np.unique(units, return_inverse=True)
    U = len(uniq)
    sums = np.zeros((U, d))
    np.add.at(sums, inv, cu)
    counts = np.bincount(inv, minlength=U).astype(float)
    lo = np.full(d, np.nan)
    hi = np.full(d, np.nan)
    if n_boot > 0 and U >= 2:
        draws = rng.integers(0, U, size=(int(n_boot), U))
        bs = sums[draws].sum(axis=1) / counts[draws].sum(axis=1)[:, None] / tau
        bs = -np.sort(-bs, axis=1)
        a = (1.0 - ci_level) / 2.0
        lo = np.quantile(bs, a, axis=0)
        hi = np.quantile(bs, 1.0 - a, axis=0)
    return lo, hi, ci_method, U
