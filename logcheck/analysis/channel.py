"""One channel of one phase as the per-phase linear-region estimate sees it: cut, cleaned of holds, resampled."""

from __future__ import annotations

from typing import Any

from ..series import HOLD_FRACTION, preprocess
from ..series import native_dt as _native_dt
from ..series import regular_holds as _regular_holds


#: (Flight table attribute, column) of each channel of the per-phase linear-region estimate.
_SOURCES = {
    "x": ("position", "x_m"),
    "y": ("position", "y_m"),
    "z": ("position", "z_m"),
    "roll": ("attitude", "roll_rad"),
    "pitch": ("attitude", "pitch_rad"),
    "yaw": ("attitude", "yaw_rad"),
}


def _table_column(flight, attr: str, col: str):
    """``(t, x)`` numpy arrays of one Flight column (empty when absent)."""
    from ..logs.channels import tidy_column

    return tidy_column(flight, attr, col)


def channel_series(flight, channel: str, start_s: float, end_s: float):
    """Raw ``(t, x)`` of ``channel`` within ``[start_s, end_s]``, finite and time-sorted, yaw unwrapped.

    Duplicate timestamps keep their last value.
    """
    import numpy as np

    attr, col = _SOURCES[channel]
    t, x = _table_column(flight, attr, col)
    if channel == "yaw" and x.size:
        ok = np.isfinite(x)
        # Unwrap over the whole log (so a phase starting near +-pi has no jump).
        x = x.copy()
        x[ok] = np.unwrap(x[ok])
    from ..logs.channels import clean_samples

    sel = (t >= start_s) & (t <= end_s)
    return clean_samples(t[sel], x[sel])


def _uniform(t, x):
    """Resample to a uniform grid at the native rate (median interval) with the Lyapunov module's resampler."""
    from ..lyapunov import resample_uniform

    tu, xu, info = resample_uniform(t, x)
    return tu, xu, float(info["dt"]), info


def prepare_channel(flight, channel: str, start_s: float, end_s: float, method: str,
                    min_samples: int = 500) -> dict:
    """Cut, clean, resample and preprocess one channel for one phase.

    Returns a dict with ``x`` (the series for the estimator, or None), ``dt``,
    ``n_raw``, ``hold_removed``, ``preprocessing`` and ``reason`` (None when ``x`` is usable).
    """
    import numpy as np

    label = method if channel != "yaw" else f"unwrap+{method}"
    info: dict[str, Any] = {"x": None, "dt": None, "n_raw": 0, "hold_removed": 0, "preprocessing": label,
                            "reason": None}
    attr, col = _SOURCES[channel]
    t_all, x_all = _table_column(flight, attr, col)
    if x_all.size == 0 or not np.isfinite(x_all).any():
        what = "horizontal position (no GPS fix or no position source)" if channel in ("x", "y") else f"{col}"
        info["reason"] = f"the log has no {what}"
        return info
    t, x = channel_series(flight, channel, start_s, end_s)
    info["n_raw"] = int(t.size)
    if t.size < 2:
        what = "horizontal position (GPS)" if channel in ("x", "y") else channel
        info["reason"] = f"no {what} samples in this phase"
        return info
    rep = np.r_[False, x[1:] == x[:-1]]
    if t.size > 2 and rep.mean() > HOLD_FRACTION and _regular_holds(rep):
        # Sample-and-hold upsampling: keep the instants where the value changes.
        keep = ~rep
        info["hold_removed"] = int(rep.sum())
        t, x = t[keep], x[keep]
    elif t.size > 2 and rep.mean() > HOLD_FRACTION:
        info["repeats_kept"] = int(rep.sum())  # irregular repeats: quantisation of a slow signal, not a hold
    if t.size < 2 or np.ptp(x) == 0:
        info["reason"] = f"{channel} is constant in this phase (nothing to analyse)"
        return info
    dt_native = _native_dt(t)
    n_uniform = 0 if dt_native is None else int((t[-1] - t[0]) / dt_native + 1e-9) + 1
    if dt_native is None or n_uniform < max(min_samples, 2):
        rate = "" if dt_native is None else f" at the native {1.0 / dt_native:.3g} Hz"
        need = "" if dt_native is None else f", i.e. a phase of at least {max(min_samples, 2) * dt_native:.0f} s"
        info["reason"] = (f"phase too short for {channel}: {n_uniform} samples{rate} "
                          f"(the estimator needs at least {min_samples}{need})")
        info["dt"] = dt_native
        info["n"] = n_uniform
        return info
    _, xu, dt, rinfo = _uniform(t, x)
    info["resample_gaps"] = int(rinfo.get("n_gaps", 0))
    y = preprocess(xu, method)
    info.update(x=y, dt=dt)
    if not np.isfinite(y).all() or np.ptp(y) == 0:
        info.update(x=None, reason=f"{channel} has no variation after {label}")
    return info
