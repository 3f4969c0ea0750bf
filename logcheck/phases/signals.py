"""Signal helpers of the segmentation: runs of a mask, hysteresis, running mean and median, Savitzky-Golay.

References
----------
A. Savitzky and M. J. E. Golay, "Smoothing and differentiation of data by
simplified least squares procedures", Anal. Chem. 36 (1964) 1627-1639.
"""

from __future__ import annotations


def _runs(mask):
    """Start/end (exclusive) indices of the True runs of a boolean array."""
    import numpy as np

    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return np.zeros((0, 2), dtype=int)
    d = np.diff(np.concatenate(([0], m.view(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return np.column_stack((starts, ends))


def _clean(mask, close_n: int, min_n: int, keep_end: bool = False):
    """Bridge False gaps shorter than ``close_n`` samples, then drop True runs shorter than ``min_n``.

    With ``keep_end`` a True run that reaches the end of the array is kept
    however short (it was cut by the end of the data, not a blip).
    """
    import numpy as np

    m = np.asarray(mask, dtype=bool).copy()
    n = m.size
    if close_n > 0:
        for s, e in _runs(~m):
            if s > 0 and e < n and (e - s) < close_n:
                m[s:e] = True
    if min_n > 1:
        for s, e in _runs(m):
            if (e - s) < min_n and not (keep_end and e == n):
                m[s:e] = False
    return m


def _running_mean(x, n: int):
    """Centred running mean over ``n`` samples (odd-ised), ignoring NaN; ``n <= 1`` returns ``x``.

    Near the ends the window shrinks to the samples available.  Samples with no
    finite value in their window stay NaN.
    """
    import numpy as np

    x = np.asarray(x, dtype=float)
    if n <= 1 or x.size == 0:
        return x
    half = n // 2
    ok = np.isfinite(x)
    c = np.concatenate(([0.0], np.cumsum(np.where(ok, x, 0.0))))
    k = np.concatenate(([0], np.cumsum(ok)))
    i = np.arange(x.size)
    lo = np.clip(i - half, 0, x.size)
    hi = np.clip(i + half + 1, 0, x.size)
    cnt = k[hi] - k[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (c[hi] - c[lo]) / cnt
    out[cnt == 0] = np.nan
    return out


def _hysteresis(x, lo: float, hi: float):
    """Schmitt trigger: True once ``x > hi``, False again once ``x < lo``; starts False."""
    import numpy as np

    x = np.asarray(x, dtype=float)
    state = np.full(x.size, -1, dtype=np.int8)
    state[x > hi] = 1
    state[x < lo] = 0
    idx = np.where(state >= 0, np.arange(x.size), -1)
    idx = np.maximum.accumulate(idx) if x.size else idx
    out = np.zeros(x.size, dtype=bool)
    known = idx >= 0
    out[known] = state[idx[known]] == 1
    return out


def _savgol_matrix(half: int, order: int):
    """Least-squares polynomial coefficients from a window of ``2*half+1`` samples.

    Row ``k`` of the result applied to the window gives the coefficient of
    ``x**k`` of the fitted polynomial, ``x`` in samples from the window centre
    (Savitzky and Golay 1964).
    """
    import numpy as np

    x = np.arange(-half, half + 1, dtype=float)
    return np.linalg.pinv(np.vander(x, order + 1, increasing=True))


def _poly_eval(coef, x):
    """Value and first derivative of ``sum coef[k] x**k``."""
    import numpy as np

    k = np.arange(coef.size)
    xp = x[:, None] ** k[None, :]
    val = xp @ coef
    dxp = np.zeros_like(xp)
    dxp[:, 1:] = k[None, 1:] * x[:, None] ** (k[None, 1:] - 1)
    return val, dxp @ coef


def _savgol(y, n_window: int, order: int, dt: float):
    """Savitzky-Golay value and first derivative (per unit time) of a uniformly sampled series.

    Interior samples use the centred window; the first and last half-window
    use the polynomial fitted to the first / last full window, which is what
    ``scipy.signal.savgol_filter(..., mode="interp")`` does (checked to 1e-9 in
    ``tests/test_phases.py``).  Implemented with numpy so the CLI does not pay
    for importing ``scipy.signal``.  Short series fall back to ``numpy.gradient``.
    """
    import numpy as np
    from numpy.lib.stride_tricks import sliding_window_view

    y = np.asarray(y, dtype=float)
    n = y.size
    if n == 0:
        return y.copy(), y.copy()
    if n == 1:
        return y.copy(), np.zeros(1)
    w = min(n_window, n if n % 2 == 1 else n - 1)
    if w % 2 == 0:
        w -= 1
    if w <= order:
        return y.copy(), np.gradient(y, dt)
    half = w // 2
    P = _savgol_matrix(half, order)
    win = sliding_window_view(y, w)
    ys = np.empty(n)
    dy = np.empty(n)
    ys[half : n - half] = win @ P[0]
    dy[half : n - half] = (win @ P[1]) / dt if order >= 1 else 0.0
    if half:
        head = P @ y[:w]
        v, d = _poly_eval(head, np.arange(-half, 0, dtype=float))
        ys[:half], dy[:half] = v, d / dt
        tail = P @ y[n - w :]
        v, d = _poly_eval(tail, np.arange(1, half + 1, dtype=float))
        ys[n - half :], dy[n - half :] = v, d / dt
    return ys, dy


def _interp_masked(grid, t, v, max_gap_s: float):
    """Interpolate ``v(t)`` on ``grid``; NaN farther than ``max_gap_s`` from any sample."""
    import numpy as np

    if t.size == 0:
        return np.full(grid.size, np.nan)
    out = np.interp(grid, t, v)
    j = np.searchsorted(t, grid)
    left = np.abs(grid - t[np.clip(j - 1, 0, t.size - 1)])
    right = np.abs(t[np.clip(j, 0, t.size - 1)] - grid)
    out[np.minimum(left, right) > max_gap_s] = np.nan
    return out


def _despike(z, size: int):
    """Running median over ``size`` samples (edges padded with the end values).

    Removes glitches of up to ``size // 2`` samples and keeps monotonic ramps
    and steps exactly (unlike a mean), so climb and descent boundaries do not
    move.
    """
    import numpy as np
    from numpy.lib.stride_tricks import sliding_window_view

    if size <= 1 or z.size < size:
        return z
    half = size // 2
    padded = np.pad(z, (half, size - 1 - half), mode="edge")
    return np.median(sliding_window_view(padded, size), axis=1)


def _step_on_grid(grid, times, states, initial):
    """Piecewise-constant state on ``grid``: value of the last change at or before each grid time."""
    import numpy as np

    out = np.full(grid.size, initial, dtype=float)
    if len(times) == 0:
        return out
    order = np.argsort(times, kind="stable")
    t = np.asarray(times, dtype=float)[order]
    s = np.asarray(states, dtype=float)[order]
    j = np.searchsorted(t, grid, side="right") - 1
    have = j >= 0
    out[have] = s[j[have]]
    return out


