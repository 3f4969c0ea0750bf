"""Nearest neighbours of delay vectors under an exact Theiler exclusion.

Rosenstein's method pairs every reference vector with its closest vector
that is more than ``theiler`` samples away in time.  A plain k-d tree query
returns temporal neighbours first on densely sampled smooth signals, so
:func:`nearest_neighbors` asks :class:`scipy.spatial.cKDTree` for ``k1``,
then ``k2`` candidates (the second round only for the references still
without a valid one).  The schedule is chosen per call from a probe of
``_PROBE_N`` references and a measured cost model (``_plan_k``); references
left unresolved go to an exact search over recursive halves of the time
axis (``_nn_time_tree``), or, when they are few, to a direct search over all
candidates that answers as it does (``_direct_search``; 3 ms instead of 31-43
ms for the 11-30 references a surrogate's schedule leaves).  On the simulated 10-minute log's 50 Hz hover
attitude (N = 27,000, m = 6, w ~ 150) this took 0.53 s instead of 0.66 s for
all reference points, and 95 ms instead of 130 ms for a surrogate's 3,800.
Exact duplicates (distance 0, e.g. sample-and-hold logging) can be skipped.

For the sizes of a flight phase (up to ~8,000 candidates, Euclidean norm)
:func:`nearest_neighbors` uses the blocked exact search of
:mod:`logcheck.lyapunov.nnblock` where :func:`blocked_pays` expects it to be
faster, and answers exactly as the tree search would (same neighbours, same
distance bits; ties are handed to the tree search): 1.6-2.5 times faster on the
sample log's calls (``benchmarks/bench_neighbors.py``), results.json
unchanged on five logs (two simulated, three real: .bin, .log, .tlog).
"""

from __future__ import annotations

import numpy as np

__all__ = ["nearest_neighbors"]


def _query_valid(tree, offset, P, qi, theiler, p, workers, exclude_zero, k0, max_k, k_from=0):
    """Nearest point of ``tree`` (holding points ``offset..``) outside the Theiler window of each query.

    ``k`` grows (k0, 4 k0, ...) only for the queries still unresolved; ``k_from``
    neighbours already seen to be invalid only raise the first ``k``.  Every
    round reads ranks ``1..k`` again, not only the new ones: among points at
    exactly the same distance (quantised logs) cKDTree may order them
    differently for another ``k``, so a valid neighbour seen at rank ``k + 1``
    of one query can sit at rank ``k`` of the next (reading only the new ranks
    then returned a farther neighbour; found on the sample log's roll).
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
        ks = np.arange(1, k + 1)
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
    r = np.sort(np.asarray(rank, dtype=np.float64))
    grid = [k for k in (1, 2, 4, 8, 12, 16, 24, 32, 48, 64, 96, 128) if k <= kmax] or [max(1, kmax)]
    # share of the probe whose first valid neighbour lies beyond k, for every k the schedule may use
    ks = sorted(set(grid) | {_PROBE_K})
    shares = (r.size - np.searchsorted(r, ks, side="right")) / r.size if r.size else np.ones(len(ks))
    share = dict(zip(ks, (float(v) for v in shares)))

    def tail(k):
        return share[k]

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


def _probe_points(nref: int, kcap: int):
    """Positions (in the reference array) of the probe, or None when the fixed schedule is used."""
    if nref > 4 * _PROBE_N and kcap > 8:
        return np.unique(np.linspace(0, nref - 1, _PROBE_N).round().astype(np.int64))
    return None


def _fixed_plan(kcap: int) -> list[int]:
    return [min(8, kcap), min(32, kcap)] if kcap > 8 else [kcap]


def _probe(tree, P, qi, ncand, theiler, p, exclude_zero, kcap):
    """First valid neighbour among the ``min(_PROBE_K, kcap)`` nearest of each probe point: (j, d, 1-based rank)."""
    kp = int(min(_PROBE_K, kcap))
    d, j = tree.query(P[qi], k=kp, p=p, workers=1)
    d = d.reshape(qi.size, -1)
    j = j.reshape(qi.size, -1)
    ok = (j < ncand) & (np.abs(j - qi[:, None]) > theiler)
    if exclude_zero:
        ok &= d > 0
    found = ok.any(axis=1)
    first = ok.argmax(axis=1)
    rows = np.arange(qi.size)
    return (np.where(found, j[rows, first], -1), np.where(found, d[rows, first], np.inf),
            np.where(found, first + 1, np.inf))


def _tree_search(P, ref, ncand, theiler, p, workers, exclude_zero, k0, max_k, subset=None, plan=None, direct=True,
                 answer_rows=None):
    """The k-d tree search (probe, k schedule, time-halving search) for the references ``ref[subset]``.

    The probe and the k schedule are those of the whole ``ref`` (as when all
    of them are searched), and every reference's answer depends only on its
    own queries, so the answers for ``subset`` are those that a search of all
    of ``ref`` gives them, ties included.  ``plan``, when given, is the
    schedule the probe of all of ``ref`` leads to (only the probe points in
    ``subset`` are then queried with the probe's ``k``).  ``P`` is C-contiguous
    float64 and ``theiler >= 0``; ``ncand >= 1`` and ``ref`` non-empty.
    ``direct=False`` leaves every unresolved reference to the time-halving
    search (:func:`_direct_search` is not tried).  ``answer_rows`` (sorted
    indices below ``ncand``), when given, are the only rows that can be an
    answer the caller keeps: the direct search then looks at these alone (the
    others, e.g. the far-away padding of :func:`padded_search`, would only be
    nearest where none of these is valid, and then the caller discards them).
    """
    from scipy.spatial import cKDTree

    sub = np.arange(ref.size) if subset is None else np.asarray(subset, dtype=np.int64)
    nn = np.full(ref.size, -1, dtype=np.int64)
    dist = np.full(ref.size, np.inf)
    tree = cKDTree(P[:ncand])
    if k0 is not None:
        mk = 32 if max_k is None else int(max_k)
        j, d = _query_valid(tree, 0, P, ref[sub], theiler, p, workers, exclude_zero, int(k0), max(int(k0), mk))
        nn[sub] = j
        dist[sub] = d
    else:
        kcap = int(min(ncand, 128 if max_k is None else max(int(max_k), 1)))
        todo = sub
        pi = _probe_points(ref.size, kcap)
        if pi is not None:
            if plan is not None:
                pi = np.intersect1d(pi, sub)
            if pi.size:
                j, d, rank = _probe(tree, P, ref[pi], ncand, theiler, p, exclude_zero, kcap)
                rows = np.nonzero(j >= 0)[0]
                nn[pi[rows]] = j[rows]
                dist[pi[rows]] = d[rows]
                if plan is None:
                    plan = _plan_k(rank, kcap)
                todo = np.setdiff1d(todo, pi[rows])
        elif plan is None:
            plan = _fixed_plan(kcap)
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
    todo = sub[nn[sub] < 0]
    if todo.size:
        leaf = _leaf_size(theiler)
        inside = todo[ref[todo] < ncand]
        n_direct = ncand if answer_rows is None else int(answer_rows.size)
        if direct and inside.size and _direct_pays(inside.size, n_direct, P.shape[1], p, leaf, ncand):
            j, d, ok = _direct_search(P, ref[inside], ncand, theiler, p, exclude_zero, leaf, answer_rows)
            nn[inside[ok]] = j[ok]
            dist[inside[ok]] = d[ok]
            inside = inside[~ok]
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
    return nn[sub], dist[sub]


#: Modelled cost (microseconds) of the time-halving search, ``_HALVING_BUILD`` per candidate
#: and level of halving (its k-d trees are built whatever the number of queries) plus
#: ``_HALVING_QUERY`` per query, and of the direct search, a fixed part plus a cost per
#: (query, candidate) pair.  Measured on the 10-minute benchmark log's 50 Hz hover roll
#: (27,000 vectors, w = 150, d = 1..7, 10-400 queries; 2-core machine): the halving search
#: took 31-43 ms for 10-30 queries and 64-90 ms for 400; the direct one 2 ms plus 2-3 ns a
#: pair (Euclidean, d >= 3; 8-20 ns for d = 1, 2, where the float32 pre-selection resolves
#: little) and 4 + 1.7 d ns a pair (maximum norm).
_HALVING_BUILD, _HALVING_QUERY = 0.26, 85.0


def _direct_pays(n_query: int, ncand: int, d: int, p: float, leaf: int, n_halving: int | None = None) -> bool:
    """Whether :func:`_direct_search` over ``ncand`` candidates is expected to beat the time-halving search.

    ``n_halving`` is the number of rows the halving search would build its trees
    over (default ``ncand``).
    """
    nh = ncand if n_halving is None else int(n_halving)
    if p not in (2, np.inf) or nh <= leaf:
        return False
    levels = max(1, int(np.ceil(np.log2(nh / leaf))))
    halving = _HALVING_BUILD * nh * levels + _HALVING_QUERY * n_query
    if p == 2:
        fixed, pair_ns = 2000.0, (2.5 if d >= 3 else 20.0)
    else:
        fixed, pair_ns = 500.0, 4.0 + 1.7 * d
    return fixed + 1e-3 * pair_ns * n_query * ncand < halving


def _leaf_dist(A, B):
    """Euclidean distances of the row pairs ``(A[i], B[i])``, bit for bit as :func:`_pair_dist`'s einsum."""
    diff = A - B
    return np.sqrt(np.einsum("ij,ij->i", diff, diff))


def _direct_search(P, qi, ncand, theiler, p, exclude_zero, leaf, rows=None):
    """The time-halving search's answer for a few queries, by a direct search of all candidates.

    Returns ``(j, d, ok)``: where ``ok`` the answer (neighbour, and its
    distance with the same bits) is the one :func:`_nn_time_tree` gives; the
    rest must be searched by it.  That search keeps the first of equally near
    candidates in its own order, so exact ties are left to it (and, for the
    Euclidean norm, near-ties within :data:`~logcheck.lyapunov.nnblock.NEAR_TIE`:
    it compares tree distances with direct ones, which may differ by an ulp).
    Its distance is the k-d tree's where it found the neighbour in the other
    half of a split and the einsum of :func:`_pair_dist` where it found it in
    the query's own final span; both are reproduced (the maximum norm has no
    rounding, so its distances agree in either case).
    """
    lo = np.clip(qi - theiler, 0, ncand)
    hi = np.clip(qi + theiler + 1, 0, ncand)
    C = P[:ncand]
    if rows is not None:
        # only these rows may answer: search them alone (the window stays one range of them)
        C = P[rows]
        lo = np.searchsorted(rows, lo)
        hi = np.searchsorted(rows, hi)
    if p == 2:
        from .nnblock import blocked_nn

        j, e, tie, _, _ = blocked_nn(C, P[qi], lo, hi, exclude_zero=exclude_zero)
        if rows is not None:
            j = np.where(j >= 0, rows[np.maximum(j, 0)], -1)
        d = np.sqrt(e)
        ok = tie == 0
        llo, lhi = _own_leaf(qi, ncand, leaf)
        in_leaf = np.nonzero(ok & (j >= 0) & (j >= llo) & (j < lhi))[0]
        if in_leaf.size:
            d[in_leaf] = _leaf_dist(P[qi[in_leaf]], P[j[in_leaf]])
        return j, d, ok
    j = np.full(qi.size, -1, dtype=np.int64)
    d = np.full(qi.size, np.inf)
    ok = np.ones(qi.size, dtype=bool)
    cols = np.arange(C.shape[0])
    step = max(1, (4 * 2**20) // (8 * max(C.shape[0], 1)))
    for s0 in range(0, qi.size, step):
        block = slice(s0, s0 + step)
        Q = P[qi[block]]
        D = np.abs(Q[:, None, 0] - C[None, :, 0])
        for k in range(1, C.shape[1]):
            np.maximum(D, np.abs(Q[:, None, k] - C[None, :, k]), out=D)
        D[(cols[None, :] >= lo[block, None]) & (cols[None, :] < hi[block, None])] = np.inf
        if exclude_zero:
            D[D <= 0] = np.inf
        arg = D.argmin(axis=1)
        dmin = D[np.arange(arg.size), arg]
        found = np.isfinite(dmin)
        j[block] = np.where(found, arg if rows is None else rows[arg], -1)
        d[block] = dmin
        ok[block] = (D == dmin[:, None]).sum(axis=1) <= 1
    return j, d, ok


def _leaf_size(theiler: int) -> int:
    """Largest time span that :func:`_nn_time_tree` searches by direct distances."""
    return int(max(4 * (theiler + 1), 1024))


def blocked_pays(ncand: int, d: int, theiler: int) -> bool:
    """Whether the blocked search (:mod:`logcheck.lyapunov.nnblock`) is expected to beat the tree search.

    A cost model per reference point (microseconds on the 2-core CI machine), fitted to
    timings of both searches on delay vectors of the 10-minute benchmark log's hover
    (50 Hz roll and yaw, 10 Hz x; m = 3, 4, 6; 1,000-12,000 points; 2026-12-18;
    ``benchmarks/bench_neighbors.py --model-grid`` times them again):

    * tree: ``1.5 * 1.464 ** (d - 3) * (1 + w / 60)``.  A k-d tree's query grows with the
      dimension, and its k with the Theiler window (the temporal neighbours closer than
      the first valid one); it hardly grows with the number of points.
    * blocked: ``2.2 + 0.018 w + 0.00055 ncand``: a matrix product over every candidate,
      nearly independent of ``d`` for ``d >= 3``.

    Over m = 2-6 on five channels of that hover (105 cases, ``--model-grid``) it picks the
    faster search in 95 and costs 1.01x the faster searches' time in all, at worst 1.37x
    (roll, m = 3, 1,000 vectors: 7.2 against 5.3 microseconds).  The rule it replaced
    (``1.8 + 0.0018 ncand (d + 1) / 7 < 2.5 + 0.085 w``, fitted on m = 6 alone, before the
    blocked search's float32 pre-selection) cost 2.27x, at worst 22x: at m = 2 it chose
    the blocked search where the tree takes 1.5-2.5 microseconds per reference.  Both
    searches give the same answers, so the choice changes only the time.  On
    low-dimensional attractors the tree is faster than modelled (Lorenz x at m = 3-6:
    1.4-4 microseconds), and the blocked search is still chosen for some of their sizes.
    """
    w = min(int(theiler), 400)
    tree = 1.5 * 1.464 ** (int(d) - 3) * (1.0 + w / 60.0)
    return 2.2 + 0.018 * w + 0.00055 * int(ncand) < tree


def _own_leaf(ref, ncand, leaf):
    """The time span ``[lo, hi)`` in which :func:`_nn_time_tree` ends for each reference (``ref < ncand``)."""
    lo = np.zeros(ref.size, dtype=np.int64)
    hi = np.full(ref.size, ncand, dtype=np.int64)
    while True:
        big = hi - lo > leaf
        if not big.any():
            return lo, hi
        mid = (lo + hi) // 2
        left = ref < mid
        hi = np.where(big & left, mid, hi)
        lo = np.where(big & ~left, mid, lo)


def _blocked_search(P, ref, ncand, theiler, workers, exclude_zero, max_k):
    """Euclidean search by :func:`logcheck.lyapunov.nnblock.blocked_nn`, answering as :func:`_tree_search` does.

    The neighbour is the exact minimum in the tree's arithmetic.  Its distance
    is the tree's, except where the tree search would have found it by direct
    distances (``_nn_time_tree``'s final span, ``numpy.einsum``, which adds in
    another order): the rank of the neighbour and the k schedule tell which,
    and the einsum value is recomputed for that pair (a band point at exactly
    the neighbour's distance makes its rank a range, ``r_lo .. r_hi``).
    References whose answer the tree search may break differently are searched
    by it: an exact tie (the tree's order decides) and a near-tie (within
    ``NEAR_TIE``) unless the tree's queries certainly find it.
    """
    from .nnblock import blocked_nn

    lo = np.clip(ref - theiler, 0, ncand)
    hi = np.clip(ref + theiler + 1, 0, ncand)
    j, e, tie, n_less, n_tie = blocked_nn(P[:ncand], P[ref], lo, hi, exclude_zero=exclude_zero, need_rank=True)
    found = j >= 0
    r_lo = 1 + n_less  # rank of the neighbour in the tree's sorted answer: r_lo .. r_lo + n_tie
    r_hi = r_lo + n_tie
    kcap = int(min(ncand, 128 if max_k is None else max(int(max_k), 1)))
    pi = _probe_points(ref.size, kcap)
    in_probe = np.zeros(ref.size, dtype=bool)
    kp = int(min(_PROBE_K, kcap))
    if pi is None:
        plan = _fixed_plan(kcap)
    else:
        in_probe[pi] = True
        if (found[pi] & (n_tie[pi] > 0)).any():
            from scipy.spatial import cKDTree

            rank = _probe(cKDTree(P[:ncand]), P, ref[pi], ncand, theiler, 2.0, exclude_zero, kcap)[2]
        else:
            rank = np.where(found[pi] & (r_lo[pi] <= kp), r_lo[pi], np.inf)
        plan = _plan_k(rank, kcap)
    K = max(plan)
    outside = ref >= ncand  # never reach the time-halving search
    tree_lo = (r_lo <= K) | (in_probe & (r_lo <= kp)) | outside  # found by a tree query at rank r_lo ...
    tree_hi = (r_hi <= K) | (in_probe & (r_hi <= kp)) | outside  # ... and at rank r_hi
    sure_tree = tree_lo & tree_hi
    sure_halving = ~tree_lo & ~tree_hi
    llo, lhi = _own_leaf(ref, ncand, _leaf_size(theiler))
    in_leaf = found & ~outside & (j >= llo) & (j < lhi)
    redo = (tie == 2) | ((tie == 1) & ~sure_tree) | (in_leaf & ~sure_tree & ~sure_halving)
    dist = np.sqrt(e)
    direct = np.nonzero(in_leaf & sure_halving & ~redo)[0]
    if direct.size:
        dist[direct] = _leaf_dist(P[ref[direct]], P[j[direct]])
    redo = np.nonzero(redo)[0]
    if redo.size:
        j[redo], dist[redo] = _tree_search(P, ref, ncand, theiler, 2.0, workers, exclude_zero, None, max_k,
                                           subset=redo, plan=plan)
    return j, dist


def padded_positions(seg, theiler):
    """Positions of the stacked vectors on one axis with ``theiler + 1`` empty rows between segments."""
    n = seg.size
    starts = np.r_[0, np.flatnonzero(np.diff(seg)) + 1]
    shift = np.zeros(n, dtype=np.int64)
    shift[starts[1:]] = theiler + 1
    return np.arange(n, dtype=np.int64) + np.cumsum(shift)


def padded_search(Y, pos, eligible, theiler, workers, refs, subset=None):
    """The k-d tree search for pooled segments (``refs[subset]``, indices into ``Y``), on a padded copy.

    The stacked segments are laid out on one index axis with more than ``theiler``
    far-away padding rows between segments, so that its Theiler exclusion
    excludes temporal neighbours within a segment and nothing across segments.
    Points that may not be neighbours (too close to their segment's end) are
    moved far away in the copy as well.
    """
    scale = float(np.max(np.abs(Y))) if Y.size else 1.0
    far = 1e6 * (scale + 1.0)
    P = np.full((int(pos[-1]) + 1, Y.shape[1]), far)
    P[pos[eligible]] = Y[eligible]
    back = np.full(P.shape[0], -1, dtype=np.int64)
    back[pos] = np.arange(pos.size)
    # the direct search of the last references looks at the eligible rows alone: the far rows would set
    # the blocked products' rounding bound (it scales with the largest candidate), so that every
    # candidate was recomputed exactly, and they are never an answer kept below
    nn, dist = _tree_search(P, pos[refs], P.shape[0], int(max(theiler, 0)), 2.0, workers, True, None, None,
                            subset=subset, answer_rows=pos[eligible])
    ok = (nn >= 0) & (dist < 0.5 * far)
    out = np.full(nn.size, -1, dtype=np.int64)
    out[ok] = back[nn[ok]]
    return out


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
    P = np.ascontiguousarray(np.asarray(points, dtype=np.float64))
    if P.ndim == 1:
        P = P[:, None]
    n = P.shape[0]
    ncand = n if candidates is None else int(min(candidates, n))
    ref = np.arange(n, dtype=np.int64) if ref is None else np.asarray(ref, dtype=np.int64)
    if ncand < 1 or ref.size == 0:
        return np.full(ref.size, -1, dtype=np.int64), np.full(ref.size, np.inf)
    theiler = int(max(theiler, 0))
    if k0 is None and p == 2 and blocked_pays(ncand, P.shape[1], theiler) and np.isfinite(P).all():
        return _blocked_search(P, ref, ncand, theiler, workers, exclude_zero, max_k)
    return _tree_search(P, ref, ncand, theiler, p, workers, exclude_zero, k0, max_k)
