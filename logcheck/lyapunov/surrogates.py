"""Surrogate data for the test "the divergence is not explained by linear Gaussian noise".

* :func:`phase_randomized` (FT surrogates, Theiler et al. 1992): same power
  spectrum (periodogram), random Fourier phases; the amplitude distribution
  becomes Gaussian.  For a 2-D array the *same* phases are applied to every
  column, which keeps the cross-spectra (multivariate surrogates,
  Prichard & Theiler 1994).
* :func:`iaaft` (Schreiber & Schmitz 1996): iterated amplitude-adjusted FT
  surrogates with the exact amplitude distribution of the data and
  (almost) its power spectrum.

Both are seeded through a :class:`numpy.random.Generator` or an int.

Checked against: the surrogates keep the sorted values exactly (IAAFT) and
the periodogram within a few percent; phase randomisation keeps the
periodogram exactly (``tests/test_lyapunov_surrogates.py``).

References
----------
Theiler, J., Eubank, S., Longtin, A., Galdrikian, B. & Farmer, J. D. (1992).
Physica D 58, 77-94.
Schreiber, T. & Schmitz, A. (1996). Phys. Rev. Lett. 77, 635.
Prichard, D. & Theiler, J. (1994). Phys. Rev. Lett. 73, 951.
"""

from __future__ import annotations

import numpy as np

__all__ = ["IAAFT_ITERATIONS", "phase_randomized", "iaaft", "make_surrogates", "end_match"]


def _rng(seed):
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def phase_randomized(x, seed=0) -> np.ndarray:
    """Fourier-transform surrogate: random phases, identical periodogram and mean.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, d)
    seed : int or numpy.random.Generator

    Returns
    -------
    numpy.ndarray, same shape as ``x``
    """
    rng = _rng(seed)
    a = np.asarray(x, dtype=np.float64)
    squeeze = a.ndim == 1
    if squeeze:
        a = a[:, None]
    n = a.shape[0]
    mu = a.mean(axis=0)
    F = np.fft.rfft(a - mu, axis=0)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=F.shape[0])
    phases[0] = 0.0
    if n % 2 == 0:
        phases[-1] = 0.0  # the Nyquist term must stay real
    F = F * np.exp(1j * phases)[:, None]
    out = np.fft.irfft(F, n, axis=0) + mu
    return out[:, 0] if squeeze else out


#: IAAFT iterations per surrogate in logcheck's surrogate tests (the per-phase test of
#: :mod:`.surrogate_test` and the pooled one of :mod:`.pooled`).  The final rank-order step keeps
#: the data's values exactly; more iterations only refine the amplitude spectrum's last digits.
#: On the 10-minute benchmark log's hover: roll (26,244 samples) relative spectrum error 2.68e-3
#: after 10 iterations against 2.66e-3 once the rank order settles (16-31 iterations), 16.7 ms
#: instead of 25.4 ms per surrogate; x (4,608 samples) 1.22e-3 against 8.2e-4 (38-50 iterations),
#: 2.6 ms instead of 7.3 ms.
IAAFT_ITERATIONS = 10


def iaaft(x, seed=0, max_iter: int = 50, rank_tol: float = 1e-3) -> np.ndarray:
    """Iterated amplitude-adjusted Fourier-transform surrogate of a 1-D series.

    The iteration alternates between imposing the data's Fourier amplitudes
    and its sorted values, starting from a random permutation, and stops when
    at most ``rank_tol * N`` positions of the rank order changed in the last
    iteration (0 = until it is fixed) or after ``max_iter`` iterations.  The
    result has exactly the data's values (a permutation of them); its
    amplitude spectrum matches the data's to about 1-3 % (relative L2 norm).
    From the second iteration on, the rank order is found by sorting along the
    previous order (nearly sorted input for the stable sort): the same
    permutation, about 4x faster at N = 27,000 (19 surrogates of a 540 s
    hover at 50 Hz: 0.42 s instead of 0.78 s for 5).

    Parameters
    ----------
    x : array_like, shape (N,)
    seed : int or numpy.random.Generator
    max_iter : int
    rank_tol : float

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    from scipy import fft as sfft

    rng = _rng(seed)
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError("iaaft expects a 1-D series")
    n = a.size
    sorted_x = np.sort(a)
    amp = np.abs(sfft.rfft(a))
    s = rng.permutation(a)
    prev = None
    tol_changes = int(n * rank_tol)
    ranks = np.empty(n, dtype=np.int64)
    arange = np.arange(n)
    for _ in range(max_iter):
        S = sfft.rfft(s)
        mag = np.abs(S)
        S = np.where(mag > 0, S * (amp / np.where(mag > 0, mag, 1.0)), amp)
        s = sfft.irfft(S, n)
        if prev is None:
            order = np.argsort(s, kind="stable")
        else:
            # the rank order changes little between iterations: sorting along the previous
            # order is nearly sorted input, which the stable sort (timsort) does ~4x faster;
            # the result is the same permutation (ties aside, which continuous values do not have)
            order = prev[np.argsort(s[prev], kind="stable")]
        ranks[order] = arange
        s = sorted_x[ranks]
        if prev is not None and np.count_nonzero(order != prev) <= tol_changes:
            break
        prev = order
    return s


def make_surrogates(x, n: int, kind: str = "iaaft", seed=0, indices=None, max_iter: int = 50):
    """Yield ``n`` independent surrogates of ``x`` (a generator; one array at a time).

    ``kind`` is ``"iaaft"`` or ``"phase"`` (alias ``"ft"``, ``"phase_randomized"``).
    For a 2-D ``x`` (states) IAAFT is applied column by column after a shared
    phase randomisation, so the cross-correlations are approximately kept.
    Surrogate ``i`` uses the stream ``SeedSequence(seed).spawn(n)[i]``, so it
    does not depend on how many were asked for.  ``indices`` (optional) yields
    only those surrogates, in that order: the same arrays as in the full run,
    so a set of surrogates can be split over processes.  ``max_iter`` is passed
    to :func:`iaaft` (1-D series).
    """
    kind = kind.lower()
    if kind not in {"iaaft", "phase", "ft", "phase_randomized"}:
        raise ValueError(f"unknown surrogate kind {kind!r} (use 'iaaft' or 'phase')")
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    a = np.asarray(x, dtype=np.float64)
    children = ss.spawn(int(n))
    if indices is not None:
        children = [children[int(i)] for i in indices]
    for child in children:
        rng = np.random.default_rng(child)
        if kind == "iaaft":
            if a.ndim == 1:
                yield iaaft(a, rng, max_iter=max_iter)
            else:
                base = phase_randomized(a, rng)
                cols = []
                for c in range(a.shape[1]):
                    # rank-order the shared-phase surrogate onto the data's values, then refine
                    order = np.argsort(base[:, c], kind="stable")
                    col = np.empty(a.shape[0])
                    col[order] = np.sort(a[:, c])
                    cols.append(col)
                yield np.column_stack(cols)
        else:
            yield phase_randomized(a, rng)


def end_match(x, max_trim: float = 0.1, max_candidates: int = 512, fast_length: bool = True) -> tuple[int, int]:
    """Sub-segment ``x[a:b]`` whose ends match, for Fourier-based surrogates.

    FT and IAAFT surrogates treat the series as periodic; a jump between the
    last and the first value (or their slopes) becomes spurious broadband
    power in every surrogate.  Up to ``max_trim`` of the series is trimmed at
    each end, choosing the pair ``(a, b)`` that minimises
    ``(x[a] - x[b-1])**2 + ((x[a+1] - x[a]) - (x[b-1] - x[b-2]))**2``
    (values and first differences; at most ``max_candidates`` evenly spaced
    candidates per end).  For a 2-D array the mismatch is summed over the
    z-scored columns.  With ``fast_length`` the segment is then shortened to
    the nearest FFT-friendly (11-smooth) length, sliding it over the freed
    positions to keep the best-matching ends: an IAAFT iteration on a length
    with a large prime factor costs several times more.

    Returns
    -------
    (a, b) : tuple of int
        Slice bounds; ``(0, N)`` when the series is too short to trim.

    References
    ----------
    Schreiber, T. & Schmitz, A. (2000). Physica D 142, 346 (end-point mismatch);
    TISEAN ``endtoend``.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    n = a.shape[0]
    L = int(max_trim * n)
    if L < 2 or n < 10:
        return 0, n
    sd = a.std(axis=0)
    sd[sd == 0] = 1.0
    z = (a - a.mean(axis=0)) / sd
    starts = np.unique(np.linspace(0, L - 1, min(L, max_candidates)).astype(np.int64))
    ends = np.unique(np.linspace(n - L + 1, n, min(L, max_candidates)).astype(np.int64))  # exclusive ends
    va = z[starts]
    da = z[starts + 1] - z[starts]
    vb = z[ends - 1]
    db = z[ends - 1] - z[ends - 2]
    cost = ((va[:, None, :] - vb[None, :, :]) ** 2 + (da[:, None, :] - db[None, :, :]) ** 2).sum(axis=2)
    # prefer longer segments among (nearly) equal costs
    cost = cost + 1e-9 * ((starts[:, None] + (n - ends)[None, :]) / n)
    i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    a0, b0 = int(starts[i]), int(ends[j])
    if not fast_length:
        return a0, b0
    # shorten to an FFT-friendly length (11-smooth: fast in scipy.fft), sliding the
    # window over the few positions this frees to keep the best-matching ends
    from scipy.fft import next_fast_len

    L0 = b0 - a0
    L = L0
    while L > 1 and next_fast_len(L, real=True) != L:
        L -= 1
    if L == L0:
        return a0, b0
    cand_a = np.arange(a0, a0 + (L0 - L) + 1)
    cand_b = cand_a + L
    ok = (cand_a + 1 < cand_b - 1) & (cand_b <= n)
    cand_a, cand_b = cand_a[ok], cand_b[ok]
    c = ((z[cand_a] - z[cand_b - 1]) ** 2 + ((z[cand_a + 1] - z[cand_a]) - (z[cand_b - 1] - z[cand_b - 2])) ** 2).sum(axis=1)
    k = int(np.argmin(c))
    return int(cand_a[k]), int(cand_b[k])
