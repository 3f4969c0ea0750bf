"""Exact nearest neighbours outside a band of excluded candidates, by blocked brute force.

Used by :func:`logcheck.lyapunov.neighbors.nearest_neighbors` and by the
pooled estimator for the problem sizes of a flight phase (up to a few
thousand delay vectors), where a k-d tree pays for the Theiler window: on
densely sampled smooth data the first valid neighbour of a point has rank
about ``2 w`` in the tree's answer.

The search runs over blocks of reference points.  For a block, one matrix
product (BLAS) gives ``|c|^2 - 2 q.c`` for every candidate ``c``, which
differs from ``|q - c|^2 - |q|^2`` by at most a rounding bound ``delta`` (a
generous multiple of the machine epsilon times the squared norms of the
centred points).  The product runs in float32 where the centred coordinates
allow it (``precision="auto"``; float32's epsilon in the bound): it only
pre-selects, so the answer is the same, and the product and the passes over
its result take half the time (17 to 10 ms for 1,500 references among 5,960
six-dimensional vectors).  The excluded band of each reference (its Theiler window)
is masked, the row minimum taken, and every candidate within ``2 delta`` of
it (plus a relative :data:`NEAR_TIE`) is recomputed exactly from the
original coordinates with :func:`sq_dist_ckdtree`, which adds the squares in
the order scipy's ``cKDTree`` does.  The chosen neighbour is therefore the
exact minimum under the same arithmetic as the tree search, and every other
candidate within :data:`NEAR_TIE` of it is known, so that the caller can
send such (near-)ties to the search it used before and keep its choice.

Checked against a full pairwise search in ``tests/test_neighbors.py`` (random,
oversampled sine and Lorenz, quantised data with ties, duplicates, pooled
segments).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NEAR_TIE", "blocked_nn", "sq_dist_ckdtree"]

#: Relative gap below which another candidate counts as tied with the nearest one.
#: (Two exact searches that add the squares in different orders differ by a few
#: ulps, about 1e-15; anything closer than this is reported, not decided here.)
NEAR_TIE = 1e-12
#: Multiple of ``eps * (|q|^2 + max |c|^2)`` taken as the error bound of the BLAS
#: pre-selection (the worst case of the product is about ``(d + 4) eps`` times that).
_DELTA_FACTOR = 8.0


def sq_dist_ckdtree(diff: np.ndarray) -> np.ndarray:
    """Squared Euclidean norm of each row of ``diff``, bit for bit as scipy's cKDTree computes it.

    scipy (``sqeuclidean_distance_double``) keeps four partial sums over the
    columns in groups of four, adds them ``((s0 + s1) + s2) + s3`` and then
    the remaining columns one by one.  Checked against ``cKDTree.query``
    distances for d = 1..9 in ``tests/test_neighbors.py``.
    """
    n, d = diff.shape
    if d < 4:
        s = diff[:, 0] * diff[:, 0]
        for k in range(1, d):
            s += diff[:, k] * diff[:, k]
        return s
    acc = [diff[:, t] * diff[:, t] for t in range(4)]
    i = 4
    while i + 4 <= d:
        for t in range(4):
            acc[t] += diff[:, i + t] * diff[:, i + t]
        i += 4
    s = acc[0] + acc[1]
    s += acc[2]
    s += acc[3]
    for k in range(i, d):
        s += diff[:, k] * diff[:, k]
    return s


def _exact_pairs(Q, C, r, c):
    return sq_dist_ckdtree(C[c] - Q[r])


#: Largest ``m * n * k`` of one matrix product.  OpenBLAS runs a product on one thread
#: below ``2 * 65536 * GEMM_MULTITHREAD_THRESHOLD`` (= 524,288) and on two above it;
#: two threads took 10-20 times longer here on the shared 2-core machine (measured
#: with 3251 x 7 x 24), and worker processes share the cores anyway.
_GEMM_MAX = (1 << 19) - 1
#: Reference points per block.
BLOCK_ROWS = 128


#: Centred coordinates (in absolute value) within which the pre-selection may run in float32:
#: far from float32's overflow and underflow, so that its rounding error stays relative.
_F32_RANGE = (1e-12, 1e12)


def _work_dtype(Cc, Qc, precision: str):
    """float32 or float64 for the pre-selection's matrix products ("auto": float32 where it is safe)."""
    if precision not in ("auto", "float32", "float64"):
        raise ValueError(f"precision must be 'auto', 'float32' or 'float64', got {precision!r}")
    if precision == "float64":
        return np.float64
    top = max(float(np.abs(Cc).max(initial=0.0)), float(np.abs(Qc).max(initial=0.0)))
    if precision == "auto" and not (_F32_RANGE[0] <= top <= _F32_RANGE[1]):
        return np.float64
    return np.float32


def blocked_nn(C, Q, lo, hi, *, exclude_zero: bool = True, need_rank: bool = False, block_rows: int = BLOCK_ROWS,
               precision: str = "auto"):
    """Nearest row of ``C`` to each row of ``Q`` outside the excluded columns ``lo[i] <= j < hi[i]``.

    Parameters
    ----------
    C : numpy.ndarray, shape (nc, d)
        Candidate points (finite).
    Q : numpy.ndarray, shape (nq, d)
        Reference points (finite).
    lo, hi : numpy.ndarray of int, shape (nq,)
        Excluded band of each reference, as a half-open range of candidate indices.
    exclude_zero : bool
        Skip candidates at distance exactly 0.
    need_rank : bool
        Also count, for each reference, the candidates nearer than its neighbour
        (those inside its band and those at distance 0), and the band candidates
        exactly as near (the neighbour's rank in a k-d tree's sorted answer).
    block_rows : int
        Reference points per block.
    precision : {"auto", "float32", "float64"}
        Arithmetic of the pre-selection only (the answer is exact either way): "auto"
        uses float32, with its rounding bound, unless the centred coordinates are
        outside :data:`_F32_RANGE`.  float32 halves the time of the matrix products
        and of the passes over their result; the wider bound sends a few more
        candidates to the exact recomputation.

    Returns
    -------
    j : numpy.ndarray of int64
        Index of the nearest valid candidate (-1: none); the lowest index among exact ties.
    e : numpy.ndarray of float64
        Its squared distance as cKDTree computes it (``inf``: none).
    tie : numpy.ndarray of int8
        2: another valid candidate at exactly the same distance; 1: one within
        :data:`NEAR_TIE` (relative); 0: none.
    n_less, n_band_tie : numpy.ndarray of int64
        With ``need_rank``: candidates (band or distance 0) strictly nearer, and
        band candidates at exactly the same distance (zeros otherwise).
    """
    C = np.ascontiguousarray(C, dtype=np.float64)
    Q = np.ascontiguousarray(Q, dtype=np.float64)
    nc, d = C.shape
    nq = Q.shape[0]
    lo = np.clip(np.asarray(lo, dtype=np.int64), 0, nc)
    hi = np.maximum(np.clip(np.asarray(hi, dtype=np.int64), 0, nc), lo)
    j_out = np.full(nq, -1, dtype=np.int64)
    e_out = np.full(nq, np.inf)
    tie = np.zeros(nq, dtype=np.int8)
    n_less = np.zeros(nq, dtype=np.int64)
    n_tie = np.zeros(nq, dtype=np.int64)
    if nc == 0 or nq == 0:
        return j_out, e_out, tie, n_less, n_tie
    mu = C.mean(axis=0)
    Cc = C - mu
    Qc = Q - mu
    cn = np.einsum("ij,ij->i", Cc, Cc)
    qn = np.einsum("ij,ij->i", Qc, Qc)
    work = _work_dtype(Cc, Qc, precision)
    eps = float(np.finfo(work).eps)
    # float32: the coordinates are rounded to it as well (about 3 eps of the squared norms), inside the factor
    delta = _DELTA_FACTOR * (d + 4) * eps * (qn + cn.max()) + 1e-300
    Qaug = np.empty((nq, d + 1), dtype=work)
    Qaug[:, :d] = -2.0 * Qc
    Qaug[:, d] = 1.0
    B = int(max(1, min(block_rows, nq)))
    step = int(max(1, _GEMM_MAX // (B * (d + 1))))
    chunks = []  # contiguous column chunks of [Cc | cn]^T, one BLAS product each
    for c in range(0, nc, step):
        ch = np.empty((d + 1, min(step, nc - c)), dtype=work)
        ch[:d] = Cc[c : c + step].T
        ch[d] = cn[c : c + step]
        chunks.append((c, ch))
    order = np.argsort(lo, kind="stable")
    width = hi - lo
    wmax = int(width.max())
    span = np.arange(wmax)[None, :]
    buf = np.empty((B, nc), dtype=work)
    for a in range(0, nq, B):
        rows = order[a : a + B]
        nb = rows.size
        G = buf[:nb]
        Qb = Qaug[rows]
        for c, ch in chunks:  # |c|^2 - 2 q.c, within delta of |q - c|^2 - |q|^2
            np.matmul(Qb, ch, out=G[:, c : c + ch.shape[1]])
        lb, hb = lo[rows], hi[rows]
        band = None
        if wmax > 0:
            # each reference's excluded band, gathered as (row, lb + 0..wmax-1): no pass over the block's span
            bcol = np.minimum(lb[:, None] + span, nc - 1)
            inband = (lb[:, None] + span) < hb[:, None]
            flat = (bcol + (np.arange(nb) * nc)[:, None]).ravel()
            Gf = G.reshape(-1)  # a view: G is the leading rows of buf
            whole = bool(inband.all())
            if need_rank:
                band = Gf.take(flat).reshape(bcol.shape)
                if not whole:
                    band[~inband] = np.inf
            Gf[flat if whole else flat[inband.ravel()]] = np.inf  # (setitem: 2.5x faster than put here)
        qb, db = qn[rows], delta[rows]
        ar = np.arange(nb)
        j1 = G.argmin(axis=1)
        m = G[ar, j1].astype(np.float64)
        extra_r = extra_c = None
        multi = np.zeros(nb, dtype=bool)
        if exclude_zero:
            zr = np.nonzero(m <= db - qb)[0]
            if zr.size:  # candidates that may be duplicates of the reference: decide exactly
                Gz = G[zr]
                zi, zc = np.nonzero(Gz <= (db[zr] - qb[zr])[:, None])
                ez = _exact_pairs(Q, C, rows[zr[zi]], zc)
                zero = ez == 0
                n_less[rows] += np.bincount(zr[zi[zero]], minlength=nb)
                extra_r, extra_c = zr[zi[~zero]], zc[~zero]
                Gz[zi, zc] = np.inf
                G[zr] = Gz
                j1[zr] = Gz.argmin(axis=1)
                m[zr] = G[zr, j1[zr]].astype(np.float64)
                multi[zr] = True
        thr = m + 2.0 * db + NEAR_TIE * np.maximum(m + qb + db, 0.0)
        thr[~np.isfinite(m)] = -np.inf
        G[ar, j1] = np.inf
        multi |= G.min(axis=1) <= thr  # another candidate within the tolerance: decide exactly
        G[ar, j1] = m
        one = np.nonzero(~multi & np.isfinite(m))[0]
        ri, ci = one, j1[one]
        mr = np.nonzero(multi)[0]
        if mr.size:
            mi, mc = np.nonzero(G[mr] <= thr[mr][:, None])
            parts_r, parts_c = [ri, mr[mi]], [ci, mc]
            if extra_r is not None:
                parts_r.append(extra_r)
                parts_c.append(extra_c)
            ri = np.concatenate(parts_r)
            ci = np.concatenate(parts_c)
        if ri.size == 0:
            continue
        e = _exact_pairs(Q, C, rows[ri], ci)
        best = np.full(nb, np.inf)
        jb = np.full(nb, -1, dtype=np.int64)
        if mr.size:
            srt = np.lexsort((ci, e, ri))
            ri, ci, e = ri[srt], ci[srt], e[srt]
            first = np.r_[True, ri[1:] != ri[:-1]]
            best[ri[first]] = e[first]
            jb[ri[first]] = ci[first]
            same = np.bincount(ri[e == best[ri]], minlength=nb)
            near = np.bincount(ri[e <= best[ri] * (1.0 + NEAR_TIE)], minlength=nb)
            tie[rows] = np.where(same > 1, 2, np.where(near > 1, 1, 0))
        else:
            best[ri] = e
            jb[ri] = ci
        j_out[rows] = jb
        e_out[rows] = best
        if band is not None:
            t_lo = np.where(jb >= 0, best - qb - db, -np.inf)[:, None]
            t_hi = np.where(jb >= 0, best - qb + db, -np.inf)[:, None]
            below = (band < t_lo).sum(axis=1)
            n_less[rows] += below
            unsure = np.nonzero((band <= t_hi).sum(axis=1) > below)[0]
            if unsure.size:  # band points about as near as the neighbour: decide exactly
                bu = band[unsure]
                ui, uc = np.nonzero((bu >= t_lo[unsure]) & (bu <= t_hi[unsure]))
                ui = unsure[ui]
                eu = _exact_pairs(Q, C, rows[ui], bcol[ui, uc])
                n_less[rows] += np.bincount(ui[eu < best[ui]], minlength=nb)
                n_tie[rows] += np.bincount(ui[eu == best[ui]], minlength=nb)
    return j_out, e_out, tie, n_less, n_tie
