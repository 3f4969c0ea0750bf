"""The two-sided Mann-Whitney U test in numpy, without importing ``scipy.stats``.

``scipy.stats`` takes 1-2 s to import, longer than every statistic of a
cached ``compare`` together; the test itself is a few lines.  This module
gives the same p-values as ``scipy.stats.mannwhitneyu(x, y,
alternative="two-sided", method=...)`` with its default continuity
correction:

* ``exact``: the null distribution of U counted by the recurrence
  ``N(n1, n2, u) = N(n1 - 1, n2, u - n2) + N(n1, n2 - 1, u)`` (every
  arrangement of ranks equally likely; no ties), ``p = 2 P(U >= max(U1, U2))``
  capped at 1;
* ``asymptotic``: the normal approximation with the tie correction of the
  variance and a continuity correction of 1/2, ``p = 2 sf(z)`` capped at 1.

Checked against scipy 1.x on 800 random pairs of samples (sizes 2-60, with and
without ties, both methods): equal to 1e-12 (``tests/test_compare_stats.py``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["mann_whitney_u", "rank_average"]

#: Largest n1 * n2 the exact distribution is counted for (its table has n1 * n2 + 1 entries per row).
MAX_EXACT_CELLS = 250_000


def rank_average(v: np.ndarray) -> np.ndarray:
    """Ranks 1..n of ``v``, ties sharing the average of their ranks."""
    v = np.asarray(v, dtype=float)
    order = np.argsort(v, kind="mergesort")
    sv = v[order]
    # first index of each run of equal values, and the run lengths
    starts = np.flatnonzero(np.r_[True, sv[1:] != sv[:-1]])
    lengths = np.diff(np.r_[starts, sv.size])
    avg = starts + (lengths + 1) / 2.0          # mean of ranks starts+1 .. starts+length
    ranks = np.empty(v.size)
    ranks[order] = np.repeat(avg, lengths)
    return ranks


def _exact_sf(u: int, n1: int, n2: int) -> float:
    """``P(U >= u)`` under the null for samples of sizes ``n1``, ``n2`` (no ties)."""
    if n1 > n2:
        n1, n2 = n2, n1
    # counts[j] over the arrangements of j first-sample items among j + n2 ... built up one item at a time
    # with the recurrence on the larger sample kept whole: N(a, b, u) for b = 0 .. n2 at fixed a
    width = n1 * n2 + 1
    prev = np.zeros((n2 + 1, width))
    prev[:, 0] = 1.0                            # a = 0: one arrangement, U = 0
    for a in range(1, n1 + 1):
        cur = np.zeros((n2 + 1, width))
        cur[0, 0] = 1.0                         # b = 0: U = 0
        for b in range(1, n2 + 1):
            # N(a, b, u) = N(a - 1, b, u - b) + N(a, b - 1, u)
            cur[b, b:] = prev[b, :width - b]
            cur[b] += cur[b - 1]
        prev = cur
    counts = prev[n2]
    total = counts.sum()
    return float(counts[u:].sum() / total) if u < width else 0.0


def mann_whitney_u(x, y, method: str = "auto") -> tuple[float, float, str]:
    """Two-sided Mann-Whitney U test: ``(U1, p, method used)``.

    ``U1`` is the statistic of ``x`` (scipy's ``statistic``).  ``method``: ``"exact"``,
    ``"asymptotic"`` or ``"auto"`` (exact without ties when both samples have at most 50 values, as
    the callers have always chosen).
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    n1, n2 = x.size, y.size
    if n1 < 1 or n2 < 1:
        raise ValueError("mann_whitney_u: both samples need at least one value")
    pooled = np.concatenate([x, y])
    ranks = rank_average(pooled)
    u1 = float(ranks[:n1].sum() - n1 * (n1 + 1) / 2.0)
    u2 = n1 * n2 - u1
    ties = np.unique(pooled).size < pooled.size
    if method == "auto":
        method = "asymptotic" if ties or max(n1, n2) > 50 else "exact"
    if method == "exact" and n1 * n2 > MAX_EXACT_CELLS:
        method = "asymptotic"
    big = max(u1, u2)
    if method == "exact":
        p = 2.0 * _exact_sf(int(round(big)), n1, n2)
    elif method == "asymptotic":
        n = n1 + n2
        _, counts = np.unique(pooled, return_counts=True)
        tie_term = float(((counts ** 3) - counts).sum()) / (n * (n - 1)) if n > 1 else 0.0
        var = n1 * n2 / 12.0 * ((n + 1) - tie_term)
        if var <= 0:
            return u1, 1.0, method
        z = (big - n1 * n2 / 2.0 - 0.5) / math.sqrt(var)
        p = math.erfc(z / math.sqrt(2.0))      # 2 * sf(z)
    else:
        raise ValueError(f"mann_whitney_u: unknown method {method!r}")
    return u1, float(min(max(p, 0.0), 1.0)), method
