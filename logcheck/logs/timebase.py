"""Time bases shared by the readers: untimestamped messages and reboots.

Both functions work on one array holding, *in file order*, the timestamp of
every message (NaN where the message carries none).
"""

from __future__ import annotations

import numpy as np

#: A backwards step larger than this (seconds) is a new boot segment, not jitter.
REBOOT_STEP_S = 1.0


def fill_forward(t: np.ndarray) -> tuple[np.ndarray, int]:
    """Give every NaN entry the value of the nearest earlier non-NaN entry (in array order).

    Entries before the first timestamped message get the first timestamp.

    Returns
    -------
    filled : ndarray of float64
    n_leading : int
        How many leading entries had no earlier timestamp.
    """
    t = np.asarray(t, dtype=np.float64)
    ok = ~np.isnan(t)
    if not ok.any():
        return t.copy(), len(t)
    idx = np.where(ok, np.arange(len(t)), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(ok))
    filled = t[idx]
    filled[:first] = t[first]
    return filled, first


def make_monotonic(t: np.ndarray, step_s: float = REBOOT_STEP_S) -> tuple[np.ndarray, list[tuple[int, float]]]:
    """Remove large backwards jumps (reboots, concatenated logs) from a file-order time array.

    Where the time drops by more than ``step_s`` from one message to the next,
    a new segment starts; it is shifted forward so that it begins at the
    largest time seen before it.  Smaller backwards steps (messages of
    different types logged slightly out of order) are left alone.

    Returns
    -------
    t_fixed : ndarray
    jumps : list of (index, shift_s)
        Where segments start and by how much they were shifted.
    """
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2:
        return t.copy(), []
    drops = np.flatnonzero(t[1:] < t[:-1] - step_s) + 1
    if len(drops) == 0:
        return t.copy(), []
    out = t.copy()
    jumps: list[tuple[int, float]] = []
    bounds = [int(d) for d in drops] + [len(t)]
    prev_max = float(np.max(out[: bounds[0]]))
    for k in range(len(drops)):
        start, end = bounds[k], bounds[k + 1]
        shift = prev_max - float(t[start])
        out[start:end] += shift
        jumps.append((start, shift))
        prev_max = max(prev_max, float(np.max(out[start:end])))
    return out, jumps


def drop_time_outliers(t: np.ndarray, step_s: float = REBOOT_STEP_S) -> tuple[np.ndarray, int]:
    """Blank isolated corrupt timestamps (file order) so they do not look like reboots.

    A timestamp is an outlier when it differs by more than ``step_s`` from both
    the previous and the next timestamp while those two agree within
    ``step_s`` (a flipped byte in one message's ``TimeUS``).  Outliers become
    NaN, i.e. they are then treated like untimestamped messages.

    Returns
    -------
    t_clean : ndarray
    n_outliers : int
    """
    t = np.asarray(t, dtype=np.float64).copy()
    ok = np.flatnonzero(np.isfinite(t))
    if len(ok) < 3:
        return t, 0
    v = t[ok]
    prev_, cur, next_ = v[:-2], v[1:-1], v[2:]
    out = (np.abs(cur - prev_) > step_s) & (np.abs(cur - next_) > step_s) & (np.abs(next_ - prev_) <= step_s)
    bad = ok[1:-1][out]
    # first and last timestamp: compare with their two neighbours on one side
    if abs(v[0] - v[1]) > step_s and abs(v[1] - v[2]) <= step_s:
        bad = np.concatenate([[ok[0]], bad])
    if abs(v[-1] - v[-2]) > step_s and abs(v[-2] - v[-3]) <= step_s and v[-1] > v[-2] + 3600:
        bad = np.concatenate([bad, [ok[-1]]])
    t[bad] = np.nan
    return t, int(len(bad))


def time_field(name: str, cols: list[str]) -> tuple[str, float] | None:
    """The DataFlash column holding time since boot for message type ``name``, and its scale to seconds.

    ``TimeUS`` (4.x) wins; GPS messages of the TimeMS era carry GPS time of week in
    ``TimeMS`` and boot time in ``T``; other 3.x messages have ``TimeMS``.  None
    when the type carries no boot timestamp (MODE, EV, ERR before 3.3).
    """
    if "TimeUS" in cols:
        return "TimeUS", 1e-6
    if name.startswith("GPS"):
        return ("T", 1e-3) if "T" in cols else None
    if "TimeMS" in cols:
        return "TimeMS", 1e-3
    return None
