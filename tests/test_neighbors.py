"""The blocked exact neighbour search against a full pairwise search, and against the k-d tree search it stands in for.

Reference: every pair's squared distance, summed as cKDTree sums it
(:func:`logcheck.lyapunov.nnblock.sq_dist_ckdtree`, itself checked against
cKDTree here), the Theiler band and distance-0 candidates masked, the minimum
taken.  Data: random points, oversampled sine and Lorenz series (the first
valid neighbour lies far down a k-d tree's list), quantised series (exact
distance ties and duplicates), pooled segments.  Fixed seeds.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from logcheck.lyapunov import neighbors as N
from logcheck.lyapunov import pooled as PL
from logcheck.lyapunov.nnblock import NEAR_TIE, blocked_nn, sq_dist_ckdtree
from logcheck.lyapunov.systems import lorenz


def _embed(x, m, lag):
    n = x.size - (m - 1) * lag
    return np.ascontiguousarray(np.column_stack([x[c * lag : c * lag + n] for c in range(m)]))


def _data(kind: str, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    if kind == "random":
        return rng.normal(size=(n, 4))
    if kind == "sine":  # 100 samples per period: the band holds the nearest points
        t = np.arange(n + 40) * 2 * np.pi / 100
        return _embed(np.sin(t) + 0.3 * np.sin(2.7 * t) + 1e-3 * rng.normal(size=t.size), 5, 10)
    if kind == "lorenz":
        x = lorenz(n + 60, dt=0.01, transient=20.0)[:, 0] + 1e-9 * rng.normal(size=n + 60)
        return _embed(x, 3, 15)
    if kind == "quantised":  # centidegree-like steps: ties and duplicates
        x = np.cumsum(rng.normal(size=n + 20)) * 0.3
        return _embed(np.round(x) * 0.01, 6, 4)
    if kind == "offset":  # a large offset, tiny spread and clusters closer than float32 resolves
        base = rng.normal(size=(n // 4, 4)) * 1e-3
        return 1e4 + np.repeat(base, 4, axis=0) + rng.normal(size=(n // 4 * 4, 4)) * 1e-12
    raise ValueError(kind)


def _reference(P, ref, ncand, w, exclude_zero=True):
    """Exact minimum (index, squared distance) and the set of all minimisers, by all pairs."""
    C = P[:ncand]
    best_j = np.full(ref.size, -1)
    best_e = np.full(ref.size, np.inf)
    ties = []
    for a, q in enumerate(ref):
        e = sq_dist_ckdtree(C - P[q])
        bad = np.abs(np.arange(ncand) - q) <= w
        if exclude_zero:
            bad |= e == 0
        e[bad] = np.inf
        j = int(np.argmin(e))
        if np.isfinite(e[j]):
            best_j[a], best_e[a] = j, e[j]
            ties.append(set(np.flatnonzero(e <= e[j] * (1 + NEAR_TIE)).tolist()))
        else:
            ties.append(set())
    return best_j, best_e, ties


@pytest.mark.parametrize("d", [1, 2, 3, 4, 5, 6, 7, 8, 9])
def test_squared_distance_sums_as_ckdtree(d):
    rng = np.random.default_rng(d)
    P = rng.normal(size=(500, d)) * rng.uniform(0.01, 100, size=d)
    dist, j = cKDTree(P).query(P[:40], k=25)
    mine = np.sqrt(sq_dist_ckdtree((P[j] - P[:40, None, :]).reshape(-1, d))).reshape(dist.shape)
    assert np.array_equal(mine, dist)


@pytest.mark.parametrize("kind,n,w", [("random", 300, 3), ("sine", 700, 40), ("lorenz", 900, 25),
                                      ("quantised", 800, 12), ("quantised", 600, 0), ("offset", 400, 2)])
@pytest.mark.parametrize("block_rows", [7, 128])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_blocked_search_is_the_exact_minimum(kind, n, w, block_rows, precision):
    # the pre-selection's arithmetic (float32 by default) never changes the answer, only its cost
    P = _data(kind, n)
    n = P.shape[0]
    ref = np.arange(n)
    j, e, tie, _, _ = blocked_nn(P, P, np.clip(ref - w, 0, n), np.clip(ref + w + 1, 0, n), block_rows=block_rows,
                                 precision=precision)
    bj, be, ties = _reference(P, ref, n, w)
    assert np.array_equal(e, be)  # the minimum, bit for bit
    assert np.array_equal(j >= 0, bj >= 0)
    for a in np.flatnonzero(bj >= 0):
        assert j[a] in ties[a]
        assert (tie[a] > 0) == (len(ties[a]) > 1)
        if tie[a] == 0:
            assert j[a] == bj[a]


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_blocked_search_ranks_and_band_ties(precision):
    P = _data("quantised", 700, seed=3)
    n, w = P.shape[0], 9
    ref = np.arange(0, n, 3)
    j, e, tie, n_less, n_tie = blocked_nn(P, P[ref], np.clip(ref - w, 0, n), np.clip(ref + w + 1, 0, n), need_rank=True,
                                          precision=precision)
    for a, q in enumerate(ref):
        if j[a] < 0:
            continue
        full = sq_dist_ckdtree(P - P[q])
        band = np.abs(np.arange(n) - q) <= w
        assert n_less[a] == np.sum(band & (full < e[a])) + np.sum(~band & (full == 0))
        assert n_tie[a] == np.sum(band & (full == e[a]))


def test_float32_pre_selection_only_where_its_bound_holds():
    from logcheck.lyapunov.nnblock import _work_dtype

    P = _data("random", 50)
    assert _work_dtype(P, P, "auto") is np.float32
    assert _work_dtype(P * 1e14, P * 1e14, "auto") is np.float64  # float32's squares would overflow
    assert _work_dtype(P * 1e-14, P * 1e-14, "auto") is np.float64  # ... or lose their relative precision
    assert _work_dtype(P, P, "float64") is np.float64
    with pytest.raises(ValueError, match="precision"):
        _work_dtype(P, P, "half")
    # and the fallback gives the same neighbours as the float32 path does on representable data
    n, w = P.shape[0], 2
    ref = np.arange(n)
    lo, hi = np.clip(ref - w, 0, n), np.clip(ref + w + 1, 0, n)
    big = blocked_nn(P * 1e14, P * 1e14, lo, hi)
    small = blocked_nn(P, P, lo, hi)
    assert np.array_equal(big[0], small[0])


@pytest.mark.parametrize("kind,n,w", [("random", 800, 5), ("sine", 1200, 60), ("lorenz", 1500, 40),
                                      ("quantised", 1000, 20), ("quantised", 2600, 70)])
def test_nearest_neighbors_answers_as_the_tree_search(kind, n, w, monkeypatch):
    P = _data(kind, n, seed=1)
    n = P.shape[0]
    monkeypatch.setattr(N, "blocked_pays", lambda *a: True)
    for ref, ncand in ((np.arange(n), n), (np.arange(0, n, 3), n - 50), (np.arange(n - 30, n), n - 60)):
        jt, dt = N._tree_search(P, ref, ncand, w, 2.0, 1, True, None, None)
        jb, db = N.nearest_neighbors(P, w, ref=ref, candidates=ncand, workers=1)
        assert np.array_equal(jb, jt)
        assert np.array_equal(db, dt)  # distances bit for bit (einsum where the tree search used it)
        bj, be, ties = _reference(P, ref, ncand, w)
        # the exact minimum distance everywhere; with ties (quantised data) any of the tied points
        np.testing.assert_allclose(db ** 2, be, rtol=1e-13)
        if kind != "quantised":
            assert np.array_equal(jb, bj)
        else:
            assert all(int(j) in t for j, t in zip(jb, ties))


def test_nearest_neighbors_edge_cases(monkeypatch):
    monkeypatch.setattr(N, "blocked_pays", lambda *a: True)
    rng = np.random.default_rng(5)
    P = rng.normal(size=(12, 3))
    nn, d = N.nearest_neighbors(P, 20)  # everything inside the window
    assert (nn == -1).all() and np.isinf(d).all()
    nn, d = N.nearest_neighbors(P[:1], 0)
    assert nn.tolist() == [-1]
    Q = np.repeat(P, 3, axis=0)  # triplicates: distance 0 is skipped
    nn, d = N.nearest_neighbors(Q, 0)
    assert (d > 0).all() and (nn >= 0).all()
    bj, be, _ = _reference(Q, np.arange(Q.shape[0]), Q.shape[0], 0)
    np.testing.assert_allclose(d, np.sqrt(be), rtol=1e-14)
    nn0, d0 = N.nearest_neighbors(Q, 0, exclude_zero=False)
    assert (d0 == 0).all() and (np.abs(nn0 - np.arange(Q.shape[0])) >= 1).all()
    C = np.zeros((30, 2))  # all identical: no valid neighbour at all
    nn, d = N.nearest_neighbors(C, 2)
    assert (nn == -1).all()


def _pooled_reference(Y, seg, loc, eligible, w, refs):
    out = np.full(refs.size, -1)
    ties = []
    for a, r in enumerate(refs):
        e = sq_dist_ckdtree(Y[eligible] - Y[r])
        bad = (seg[eligible] == seg[r]) & (np.abs(loc[eligible] - loc[r]) <= w)
        bad |= e == 0
        e[bad] = np.inf
        k = int(np.argmin(e))
        if np.isfinite(e[k]):
            out[a] = eligible[k]
            ties.append(set(eligible[np.flatnonzero(e <= e[k] * (1 + NEAR_TIE))].tolist()))
        else:
            ties.append(set())
    return out, ties


@pytest.mark.parametrize("kind", ["sine", "quantised"])
def test_pooled_neighbours_follow_the_segment_rules(kind, monkeypatch):
    import logcheck.lyapunov.neighbors as NB

    rng = np.random.default_rng(7)
    if kind == "sine":
        segs = [np.sin(np.arange(s) * 0.07 + rng.uniform(0, 6)) + 1e-3 * rng.normal(size=s) for s in (260, 330, 120, 400)]
    else:
        segs = [np.round(np.cumsum(rng.normal(size=s)) * 5) * 0.01 for s in (260, 330, 120, 400)]
    m, lag, w, ks = 4, 5, 25, 15
    Y, seg, loc, rem = PL._embed_all(segs, m, lag)
    eligible = np.flatnonzero(rem >= ks)
    refs = eligible[::2]
    monkeypatch.setattr(NB, "blocked_pays", lambda *a: True)
    got = PL._neighbours(Y, seg, loc, eligible, w, 1, refs=refs)
    old = N.padded_search(Y, N.padded_positions(seg, w), eligible, w, 1, refs)
    assert np.array_equal(got, old)
    ref_j, ties = _pooled_reference(Y, seg, loc, eligible, w, refs)
    assert np.array_equal(got >= 0, ref_j >= 0)
    # the references the blocked search decided itself (no tie, also none with a band point)
    pos = N.padded_positions(seg, w)
    pe = pos[eligible]
    lo = np.searchsorted(pe, pos[refs] - w, side="left")
    hi = np.searchsorted(pe, pos[refs] + w, side="right")
    _, _, tie, _, n_tie = blocked_nn(Y[eligible], Y[refs], lo, hi, need_rank=True)
    own = (tie == 0) & (n_tie == 0) & (ref_j >= 0)
    assert own.sum() > 0.2 * refs.size
    for a in np.flatnonzero(own):
        assert got[a] == ref_j[a] and len(ties[a]) == 1
    # with ties the k-d tree search decides; its neighbour is then at least as near as a tie
    # allows, except where a band point ties with the true neighbour at a k-stage boundary
    # (the tree search's second round looks only at ranks k1+1..k2; kept for identical results)
    same = (seg[got] == seg[refs]) & (np.abs(loc[got] - loc[refs]) <= w)
    assert not same.any()


def test_blocked_pays_follows_the_measured_costs():
    # the faster search as measured on the 10-minute log's hover (benchmarks/bench_neighbors.py --model-grid,
    # and its channels taken every 4th or 12th sample for the small Theiler windows)
    assert N.blocked_pays(700, 6, 28)
    assert N.blocked_pays(5600, 6, 145)
    assert N.blocked_pays(1000, 6, 13)  # x every 3rd sample: tree 5.8, blocked 2.6 microseconds per reference
    assert N.blocked_pays(4000, 4, 157)  # roll: 7.2 against 6.5
    assert not N.blocked_pays(27000, 6, 150)
    assert not N.blocked_pays(6000, 2, 157)  # roll at m = 2: 1.9 against 14.0 (the rule before chose blocked)
    assert not N.blocked_pays(8000, 3, 124)  # yaw: 3.1 against 10.4
    assert not N.blocked_pays(8000, 4, 157)  # roll: 5.8 against 8.8


@pytest.mark.parametrize("p", [2.0, np.inf])
@pytest.mark.parametrize("kind,n,w", [("sine", 3000, 60), ("lorenz", 3200, 40), ("quantised", 3000, 20),
                                      ("random", 2600, 5)])
def test_direct_search_answers_as_the_time_halving_search(kind, n, w, p):
    """The direct search of a few unresolved references gives the halving search's bits, or defers to it."""
    P = _data(kind, n, seed=2)
    n = P.shape[0]
    leaf = 256  # several levels of halving at these sizes
    for ncand in (n, n - 100):
        qi = np.unique(np.linspace(0, ncand - 1, 60).round().astype(np.int64))
        jh, dh = N._nn_time_tree(P, qi, ncand, w, p, 1, True, leaf)
        jd, dd, ok = N._direct_search(P, qi, ncand, w, p, True, leaf)
        assert ok.any() and (kind == "quantised" or ok.mean() > 0.5)
        assert np.array_equal(jd[ok], jh[ok])
        assert np.array_equal(dd[ok], dh[ok])  # distances bit for bit, wherever the halving search found them
        if kind == "quantised":
            assert not ok.all()  # exact ties are left to the halving search's own order
        # what is deferred is a tie: another valid candidate as near (within NEAR_TIE for the Euclidean norm)
        C = P[:ncand]
        for a in np.flatnonzero(~ok):
            diff = np.abs(C - P[qi[a]])
            e = diff.max(axis=1) if np.isinf(p) else np.sqrt(sq_dist_ckdtree(C - P[qi[a]]))
            e[(np.abs(np.arange(ncand) - qi[a]) <= w) | (e == 0)] = np.inf
            assert (e <= e.min() * (1 + NEAR_TIE)).sum() >= 2


def _spy_direct_search(monkeypatch) -> list:
    """Record the number of queries of every :func:`_direct_search` call (the list returned)."""
    calls = []
    direct = N._direct_search

    def spy(*a, **k):
        calls.append(a[1].size)
        return direct(*a, **k)

    monkeypatch.setattr(N, "_direct_search", spy)
    return calls


def test_nearest_neighbors_with_few_unresolved_references_is_unchanged(monkeypatch):
    """The tree search with the direct search for its last references answers as without it."""
    x = lorenz(6200, dt=0.005, transient=20.0)[:, 0]
    P = _embed(np.round(x * 50) / 50, 4, 20)  # oversampled, quantised: deep ranks and ties
    ref = np.arange(0, P.shape[0], 7)
    used = _spy_direct_search(monkeypatch)
    for p in (2.0, np.inf):
        used.clear()
        monkeypatch.setattr(N, "_direct_pays", lambda *a: True)
        j1, d1 = N._tree_search(P, ref, P.shape[0], 60, p, 1, True, None, None)
        assert used and used[0] > 0
        monkeypatch.setattr(N, "_direct_pays", lambda *a: False)
        j0, d0 = N._tree_search(P, ref, P.shape[0], 60, p, 1, True, None, None)
        assert np.array_equal(j1, j0) and np.array_equal(d1, d0)


def test_direct_pays_follows_the_measured_costs():
    assert N._direct_pays(30, 27000, 6, 2.0, 1024)  # a surrogate's last references (31-43 ms halving)
    assert N._direct_pays(100, 27000, 6, np.inf, 1024)
    assert not N._direct_pays(400, 27000, 6, np.inf, 1024)
    assert not N._direct_pays(2000, 27000, 1, np.inf, 1024)  # Cao's first dimension: the halving search
    assert not N._direct_pays(10, 800, 6, 2.0, 1024)  # one leaf: no halving to save


@pytest.mark.parametrize("kind", ["sine", "quantised"])
def test_padded_search_with_the_direct_search_of_eligible_rows_answers_as_before(kind, monkeypatch):
    """The pooled (padded) search's last references, searched directly over the eligible rows only, get the
    halving search's answers; the far padding rows neither answer nor spoil the blocked products' bound."""
    rng = np.random.default_rng(3)
    if kind == "sine":
        # densely sampled (1,000 samples a period), the amplitude drifting: the band holds the nearest
        # points, and the k schedule leaves references to the last stage
        segs = [(1 + np.arange(s) / s) * np.sin(np.arange(s) * 0.0063 + rng.uniform(0, 6)) + 1e-4 * rng.normal(size=s) for s in (2600, 1900, 3100)]
    else:
        segs = [np.round(np.cumsum(rng.normal(size=s)) * 5) * 0.01 for s in (2600, 1900, 3100)]
    m, lag, w, ks = 4, 8, 150, 30
    Y, seg, loc, rem = PL._embed_all(segs, m, lag)
    eligible = np.flatnonzero(rem >= ks)
    refs = eligible[::3]
    pos = N.padded_positions(seg, w)
    calls = _spy_direct_search(monkeypatch)
    monkeypatch.setattr(N, "_direct_pays", lambda *a: True)
    got = N.padded_search(Y, pos, eligible, w, 1, refs)
    assert calls and calls[0] > 0  # the direct search ran on the last references
    monkeypatch.setattr(N, "_direct_pays", lambda *a: False)
    calls.clear()
    old = N.padded_search(Y, pos, eligible, w, 1, refs)
    assert not calls
    assert np.array_equal(got, old)
    ref_j, _ = _pooled_reference(Y, seg, loc, eligible, w, refs)
    assert np.array_equal(got >= 0, ref_j >= 0)
