"""Moving-block bootstrap of the Rosenstein slope over reference points.

Neighbouring reference trajectories are strongly correlated (they follow
almost the same path for a Theiler window), so reference points are
resampled in *blocks* at least one Theiler window long.  The divergence
curve keeps per-block sums (:class:`~logcheck.lyapunov.rosenstein.DivergenceCurve`),
so each replicate is a weighted sum of those blocks: no neighbour search and
no divergence computation is repeated.

Blocks of ``run`` consecutive base blocks are drawn with replacement from
every possible starting base block (a moving-block bootstrap whose starting
points are quantised to one base block), until the replicate has as many
base blocks as the data.  Each replicate's curve is fitted over the *same*
window as the estimate.

References
----------
Kunsch, H. R. (1989). Ann. Statist. 17, 1217 (moving-block bootstrap).
Gencay, R. (1996). Physica D 89, 261 (bootstrap for Lyapunov exponents).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["block_bootstrap_ci", "BootstrapResult"]

from dataclasses import dataclass


@dataclass
class BootstrapResult:
    """Percentile interval and standard deviation of the bootstrap slopes (per sample)."""

    ci_low: float
    ci_high: float
    stderr: float
    n_boot: int
    n_blocks: int
    run: int
    level: float
    slopes: np.ndarray


def block_bootstrap_ci(
    block_sums,
    block_counts,
    start: int,
    end: int,
    *,
    n_boot: int = 200,
    run: int = 1,
    level: float = 0.95,
    seed=0,
) -> BootstrapResult:
    """Confidence interval of the fitted slope from a moving-block bootstrap.

    Parameters
    ----------
    block_sums, block_counts : array_like, shape (n_blocks, K + 1)
        Per-block sums of ``ln`` distance and pair counts at each step.
    start, end : int
        Fit window (inclusive step indices), the same as the estimate's.
    n_boot : int
        Replicates.
    run : int
        Base blocks per resampled block; ``run * base block length`` must be at
        least the Theiler window (the caller arranges this).
    level : float
        Two-sided confidence level of the percentile interval.
    seed : int or numpy.random.Generator

    Returns
    -------
    BootstrapResult
        ``stderr`` is the standard deviation of the replicate slopes.  NaNs
        when there are fewer than 2 blocks or ``n_boot`` < 2.
    """
    S = np.asarray(block_sums, dtype=np.float64)[:, start : end + 1]
    C = np.asarray(block_counts, dtype=np.float64)[:, start : end + 1]
    nb = S.shape[0]
    if nb < 2 or n_boot < 2 or S.shape[1] < 2:
        return BootstrapResult(math.nan, math.nan, math.nan, int(n_boot), nb, run, level, np.array([]))
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    run = int(max(1, min(run, nb)))
    n_runs = int(math.ceil(nb / run))
    starts = rng.integers(0, nb - run + 1, size=(n_boot, n_runs))
    idx = (starts[:, :, None] + np.arange(run)).reshape(n_boot, -1)[:, :nb]
    flat = (idx + (np.arange(n_boot) * nb)[:, None]).ravel()
    W = np.bincount(flat, minlength=n_boot * nb).reshape(n_boot, nb).astype(np.float64)
    # einsum, not BLAS: multithreaded BLAS is slow on a shared, loaded 2-core machine
    with np.errstate(invalid="ignore", divide="ignore"):
        curves = np.einsum("rb,bk->rk", W, S, optimize=False) / np.einsum("rb,bk->rk", W, C, optimize=False)
    k = np.arange(start, end + 1, dtype=np.float64)
    kc = k - k.mean()
    good = np.isfinite(curves).all(axis=1)
    curves = curves[good]
    slopes = np.einsum("rk,k->r", curves - curves.mean(axis=1, keepdims=True), kc) / np.sum(kc * kc)
    if slopes.size < 2:
        return BootstrapResult(math.nan, math.nan, math.nan, int(n_boot), nb, run, level, slopes)
    q = (1.0 - level) / 2.0
    lo, hi = np.quantile(slopes, [q, 1.0 - q])
    return BootstrapResult(float(lo), float(hi), float(np.std(slopes, ddof=1)), int(n_boot), nb, run, level, slopes)
