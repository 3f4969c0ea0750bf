"""Put an irregularly timed series on a uniform time grid for the Lyapunov estimators."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["resample_uniform"]


def resample_uniform(t, x, dt: float | None = None, max_gap: float = 5.0, max_growth: float = 20.0):
    """Resample an irregularly timed series onto a uniform grid by linear interpolation.

    Never sample-and-hold: held values create zero neighbour distances and
    fake smoothness.  Duplicate timestamps are merged (their values averaged);
    unsorted timestamps are sorted (stable).

    Parameters
    ----------
    t : array_like, shape (N,)
        Timestamps (seconds, or any unit; the output uses the same).
    x : array_like, shape (N,) or (N, d)
        Values.
    dt : float, optional
        Grid step; default the median positive timestamp difference (the native rate).
    max_gap : float
        Intervals longer than ``max_gap * dt`` are reported as gaps (they are
        still interpolated across; split the series there if it matters).
    max_growth : float
        Refuse (ValueError) when the grid would have more than
        ``max_growth * N + 1000`` points (a timestamp glitch or a wrong ``dt``
        must not make us allocate without bound).

    Returns
    -------
    t_uniform : numpy.ndarray
        ``t[0] + dt * arange(M)``.
    x_uniform : numpy.ndarray
    info : dict
        ``dt, n_in, n_out, n_duplicates, n_unsorted, n_gaps, max_gap_s, n_nonfinite, method, warnings``.
    """
    tt = np.asarray(t, dtype=np.float64)
    xx = np.asarray(x, dtype=np.float64)
    if tt.ndim != 1 or xx.shape[0] != tt.size:
        raise ValueError(f"t and x must have the same length (got {tt.shape} and {xx.shape})")
    warnings: list[str] = []
    finite = np.isfinite(tt) & (np.isfinite(xx) if xx.ndim == 1 else np.isfinite(xx).all(axis=1))
    n_nonfinite = int((~finite).sum())
    if n_nonfinite:
        warnings.append(f"{n_nonfinite} samples with non-finite time or value dropped")
        tt = tt[finite]
        xx = xx[finite]
    n_unsorted = int(np.sum(np.diff(tt) < 0)) if tt.size > 1 else 0
    if n_unsorted:
        order = np.argsort(tt, kind="stable")
        tt = tt[order]
        xx = xx[order]
        warnings.append(f"{n_unsorted} timestamps out of order (sorted)")
    n_dup = 0
    if tt.size > 1:
        uniq, inv, counts = np.unique(tt, return_inverse=True, return_counts=True)
        n_dup = int(tt.size - uniq.size)
        if n_dup:
            if xx.ndim == 1:
                xx = np.bincount(inv, weights=xx) / counts
            else:
                xx = np.column_stack([np.bincount(inv, weights=xx[:, c]) / counts for c in range(xx.shape[1])])
            tt = uniq
            warnings.append(f"{n_dup} duplicate timestamps merged (values averaged)")
    if tt.size < 2:
        raise ValueError("fewer than 2 distinct finite timestamps")
    diffs = np.diff(tt)
    if dt is None:
        dt = float(np.median(diffs))
    dt = float(dt)
    if not dt > 0:
        raise ValueError(f"dt must be > 0 (got {dt})")
    # already uniform (to rounding of the written timestamps): keep the samples as they are,
    # so a time column of step 1 gives exactly the series that --dt 1 gives
    if np.all(np.abs(diffs - dt) <= 1e-6 * dt):
        info = {"dt": dt, "n_in": int(np.asarray(t).size), "n_out": int(tt.size), "n_duplicates": n_dup,
                "n_unsorted": n_unsorted, "n_gaps": 0, "max_gap_s": float(diffs.max()), "n_nonfinite": n_nonfinite,
                "method": "uniform (no interpolation)", "warnings": warnings}
        return tt[0] + dt * np.arange(tt.size), xx.copy(), info
    span = (tt[-1] - tt[0]) / dt
    limit = max_growth * tt.size + 1000
    if not span < limit:
        raise ValueError(f"a uniform grid at dt={dt:g} over {tt[-1] - tt[0]:g} would need {span:.3g} points "
                         f"for {tt.size} samples (timestamp glitch or wrong dt?)")
    m = int(math.floor(span + 1e-9)) + 1
    grid = tt[0] + dt * np.arange(m)
    if xx.ndim == 1:
        out = np.interp(grid, tt, xx)
    else:
        out = np.column_stack([np.interp(grid, tt, xx[:, c]) for c in range(xx.shape[1])])
    gaps = diffs > max_gap * dt
    n_gaps = int(gaps.sum())
    if n_gaps:
        warnings.append(f"{n_gaps} gaps longer than {max_gap:g} x dt (longest {diffs.max():.3g}) interpolated linearly")
    info = {
        "dt": dt,
        "n_in": int(np.asarray(t).size),
        "n_out": int(m),
        "n_duplicates": n_dup,
        "n_unsorted": n_unsorted,
        "n_gaps": n_gaps,
        "max_gap_s": float(diffs.max()),
        "n_nonfinite": n_nonfinite,
        "method": "linear",
        "warnings": warnings,
    }
    return grid, out, info
