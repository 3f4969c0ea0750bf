"""Preparing one channel's samples within one phase for an estimator: holds, resampling, preprocessing.

Shared by the per-phase estimates (:mod:`logcheck.analysis`) and the pooled
local-stability estimates (:mod:`logcheck.stability`), so that both see the
same series.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["PREPROCESSING_METHODS", "DEFAULT_PREPROCESSING", "PREPROCESSING_WHY", "HOLD_FRACTION",
           "HOLD_REGULARITY", "preprocess", "antialias", "regular_holds", "remove_holds", "PhaseSeries", "phase_series"]

#: Preprocessing methods: what is removed from the phase's series before embedding.
PREPROCESSING_METHODS = {
    "none": "used as logged",
    "demean": "mean removed",
    "detrend": "least-squares straight line removed",
    "diff": "first difference (per-sample increment), then mean removed",
}

#: Per-channel default (see docs/analysis.md for the reasoning).  Yaw is always
#: unwrapped before its method is applied.
DEFAULT_PREPROCESSING = {
    "x": "detrend", "y": "detrend", "z": "detrend",
    "roll": "demean", "pitch": "demean", "yaw": "detrend",
    "vx": "detrend", "vy": "detrend", "vz": "detrend",
    "p": "demean", "q": "demean", "r": "demean",
}

PREPROCESSING_WHY = {
    "x": "horizontal position drifts within a phase (wind, GPS walk, slow repositioning); a linear trend is removed so "
         "that the exponent measures divergence around the trajectory, not the drift itself",
    "y": "as x",
    "z": "takeoff and landing are ramps in altitude; removing the straight line leaves the fluctuation about the climb "
         "or descent (in hover it removes the mean and any slow drift)",
    "roll": "attitude is held near a trim angle by the controller: only the offset (trim, sensor bias) is removed",
    "pitch": "as roll",
    "yaw": "heading is unwrapped (no 2 pi jumps) and a linear trend removed, since a vehicle may turn slowly in a phase",
    "vx": "velocities change slowly within a phase (a climb accelerating or slowing): the straight line is removed",
    "vy": "as vx",
    "vz": "as vx",
    "p": "body rates fluctuate about zero; only a gyro offset is removed",
    "q": "as p",
    "r": "as p",
}

#: A series whose fraction of exactly repeated consecutive values exceeds this is
#: treated as sample-and-hold upsampled: only the samples where it changes are kept.
HOLD_FRACTION = 0.3
#: Share of value runs that must have the same length for the repeats to count as sample-and-hold.
HOLD_REGULARITY = 0.8


def preprocess(x, method: str):
    """Apply one of :data:`PREPROCESSING_METHODS` to a uniformly sampled series."""
    import numpy as np

    x = np.asarray(x, dtype=float)
    if method == "none":
        return x.copy()
    if method == "demean":
        return x - x.mean()
    if method == "detrend":
        k = np.arange(x.size, dtype=float)
        if x.size < 2:
            return x - x.mean()
        slope, icpt = np.polyfit(k, x, 1)
        return x - (slope * k + icpt)
    if method == "diff":
        d = np.diff(x)
        return d - d.mean() if d.size else d
    raise ValueError(f"unknown preprocessing {method!r}")


def regular_holds(rep) -> bool:
    """True when repeated values come in runs of one regular length >= 2 (a value held for k samples).

    Upsampling by sample-and-hold repeats every value the same number of times
    (e.g. 5 Hz GPS written at 10 Hz: runs of 2); quantisation of a slowly
    changing signal gives runs of irregular length (1, 2, 3, 7, ...), which are
    real data and are kept.
    """
    import numpy as np

    starts = np.flatnonzero(~rep)
    runs = np.diff(np.r_[starts, rep.size])
    if runs.size < 4:
        return False
    counts = np.bincount(runs)
    mode = int(np.argmax(counts))
    return mode >= 2 and counts[mode] >= HOLD_REGULARITY * runs.size


def remove_holds(t, x):
    """``(t, x, n_removed, n_repeats_kept)``: regular sample-and-hold repeats dropped, irregular ones kept."""
    import numpy as np

    if t.size <= 2:
        return t, x, 0, 0
    rep = np.r_[False, x[1:] == x[:-1]]
    if rep.mean() > HOLD_FRACTION and regular_holds(rep):
        return t[~rep], x[~rep], int(rep.sum()), 0
    if rep.mean() > HOLD_FRACTION:
        return t, x, 0, int(rep.sum())
    return t, x, 0, 0


def native_dt(t) -> float | None:
    """Median positive sampling interval, or None."""
    import numpy as np

    d = np.diff(t)
    d = d[d > 0]
    if d.size == 0:
        return None
    return float(np.median(d))


@dataclass
class PhaseSeries:
    """One channel cut to one phase, cleaned (holds removed), not yet resampled.

    ``t``/``x`` are the raw samples (yaw unwrapped over the log); ``source`` the
    ``MESSAGE.field`` they came from; ``reason`` says why there is nothing to use.
    """

    channel: str
    start_s: float
    end_s: float
    t: Any
    x: Any
    source: str | None
    dt_native: float | None
    hold_removed: int = 0
    repeats_kept: int = 0
    reason: str | None = None

    def uniform(self, dt: float, method: str, max_growth: float = 20.0):
        """Resampled to ``dt`` and preprocessed; raises ValueError on a bad grid.

        At or near the native interval this is linear interpolation.  An interval
        more than 1.5 times the native one is a decimation: the series is first
        made uniform at its native interval, low-passed below the new Nyquist
        frequency (:func:`antialias`), then interpolated onto the coarser grid, so
        that motion faster than the new rate does not alias into it.
        """
        import numpy as np

        from .lyapunov import resample_uniform

        d0 = self.dt_native
        if d0 and dt > 1.5 * d0:
            tu, xu, info = resample_uniform(self.t, self.x, dt=d0, max_growth=max_growth)
            xf = antialias(xu, dt / d0)
            n = int(np.floor((tu[-1] - tu[0]) / dt + 1e-9)) + 1
            xu = np.interp(tu[0] + dt * np.arange(n), tu, xf)
            info = dict(info, decimated_from_dt=float(d0))
        else:
            _, xu, info = resample_uniform(self.t, self.x, dt=dt, max_growth=max_growth)
        return preprocess(xu, method), info


def antialias(x, factor: float):
    """Zero-phase low-pass of ``x`` before decimating it by ``factor`` (> 1).

    A Blackman-windowed sinc of ``16 factor + 1`` taps with its cutoff at 0.75
    of the new Nyquist frequency, applied by convolution over a mirrored
    extension of the ends (so the ends are not pulled towards zero).  In units
    of the new Nyquist frequency the gain is within 1 % of one up to about 0.4
    and below -70 dB from about 1.1; a series with 32 or more samples per mean
    period after decimation has its power far inside the flat band.
    """
    import numpy as np

    a = np.asarray(x, dtype=np.float64)
    r = float(factor)
    if not r > 1 or a.size < 3:
        return a.copy()
    half = int(np.ceil(8 * r))
    fc = 0.75 * 0.5 / r  # cycles per native sample
    n = np.arange(-half, half + 1)
    h = 2 * fc * np.sinc(2 * fc * n) * np.blackman(2 * half + 1)
    h /= h.sum()
    pad = min(half, a.size - 1)
    ext = np.pad(a, pad, mode="reflect")
    if pad < half:  # a series shorter than the filter: pad the mirror further with its end values
        ext = np.pad(ext, half - pad, mode="edge")
    return np.convolve(ext, h, mode="valid")


def phase_series(data, start_s: float, end_s: float) -> PhaseSeries:
    """Cut a :class:`logcheck.logs.channels.ChannelData` to ``[start_s, end_s]``.

    Where the phase holds samples of more than one source (a navigation-position
    gap filled from GPS), only the source with the most samples in the phase is
    used, so that one segment never mixes two estimators.
    """
    import numpy as np

    ch = data.name
    t, x = data.t, data.x
    if ch == "yaw" and x.size:
        x = np.unwrap(x)
    sel = (t >= start_s) & (t <= end_s)
    lab = data.label[sel] if data.label is not None else np.zeros(int(sel.sum()), np.int8)
    t, x = t[sel], x[sel]
    out = PhaseSeries(ch, start_s, end_s, t, x, None, None)
    if t.size < 2:
        out.reason = f"no {ch} samples in this phase" if len(data.t) else f"the log has no {ch} data"
        return out
    counts = np.bincount(lab.astype(np.int64), minlength=len(data.sources))
    main = int(np.argmax(counts))
    if counts.size > 1 and (counts > 0).sum() > 1:
        keep = lab == main
        t, x = t[keep], x[keep]
    out.source = data.sources[main] if data.sources else None
    t, x, out.hold_removed, out.repeats_kept = remove_holds(t, x)
    out.t, out.x = t, x
    out.dt_native = native_dt(t)
    if t.size < 2 or out.dt_native is None:
        out.reason = f"no {ch} samples in this phase"
    elif np.ptp(x) == 0:
        out.reason = f"{ch} is constant in this phase (nothing to analyse)"
    return out
