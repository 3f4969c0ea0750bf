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
    it = np.int32 if len(t) < (1 << 31) else np.int64
    idx = np.where(ok, np.arange(len(t), dtype=it), it(0))
    del ok
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(np.isfinite(t)))
    filled = t[idx]
    filled[:first] = t[first]
    return filled, first


def make_monotonic(t: np.ndarray, step_s: float = REBOOT_STEP_S, copy: bool = True,
                   block: int = 1 << 18) -> tuple[np.ndarray, list[tuple[int, float]]]:
    """Remove large backwards jumps (reboots, concatenated logs) from a file-order time array.

    Where the time drops by more than ``step_s`` from one message to the next,
    a new segment starts; it is shifted forward so that it begins at the
    largest time seen before it.  Smaller backwards steps (messages of
    different types logged slightly out of order) are left alone.  With
    ``copy=False`` a float64 ``t`` is shifted in place and returned (a reader's
    file-order array of every message is not held twice).  The drops are found
    ``block`` entries at a time, so the temporaries are one block's; a segment is
    shifted only after the segments before it, so its first value is still the
    unshifted one when its shift is computed.

    Returns
    -------
    t_fixed : ndarray
    jumps : list of (index, shift_s)
        Where segments start and by how much they were shifted.
    """
    t = np.asarray(t, dtype=np.float64)
    out = t.copy() if copy else t
    n = len(out)
    if n < 2:
        return out, []
    drops = np.concatenate([np.flatnonzero(out[a + 1 : b + 1] < out[a:b] - step_s) + (a + 1)
                            for a, b in ((a, min(n - 1, a + block)) for a in range(0, n - 1, block))])
    if len(drops) == 0:
        return out, []
    jumps: list[tuple[int, float]] = []
    bounds = [int(d) for d in drops] + [n]
    prev_max = float(np.max(out[: bounds[0]]))
    for k in range(len(drops)):
        start, end = bounds[k], bounds[k + 1]
        shift = prev_max - float(out[start])
        out[start:end] += shift
        jumps.append((start, shift))
        prev_max = max(prev_max, float(np.max(out[start:end])))
    return out, jumps


def _mirrored(v: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """``v[lo:hi]`` with ``v`` mirrored about its first and last entries outside ``0..len(v)-1``.

    Index ``-k`` reads ``v[k]`` and index ``n-1+k`` reads ``v[n-1-k]`` (the end
    sample itself is not repeated).  Inside the array this is a view.
    """
    n = len(v)
    if lo >= 0 and hi <= n:
        return v[lo:hi]
    parts = []
    if lo < 0:  # indices lo..-1 read v[-lo], ..., v[1]
        parts.append(v[1 : 1 - lo][::-1])
    parts.append(v[max(lo, 0) : min(hi, n)])
    if hi > n:  # indices n..hi-1 read v[n-2], ..., v[2n-1-hi]
        parts.append(v[2 * n - 1 - hi : n - 1][::-1])
    return np.concatenate(parts)


def _median_windows(v: np.ndarray, half: int, chunk: int = 1 << 16):
    """``(a, b, median)``: the centred running median of ``v[a:b]`` over ``2*half+1`` samples, chunk by chunk.

    The window is mirrored at both ends of ``v`` (see :func:`_mirrored`); only
    one chunk's windows exist at a time, so the temporaries stay a few MB
    whatever the length of ``v``.  ``len(v) > 2 * half`` is required.
    """
    n = len(v)
    w = 2 * half + 1
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        win = np.lib.stride_tricks.sliding_window_view(_mirrored(v, a - half, b + half), w)
        yield a, b, np.partition(win, half, axis=1)[:, half]


def _rolling_median(v: np.ndarray, half: int, chunk: int = 1 << 16) -> np.ndarray:
    """Centred running median of ``v`` over ``2*half+1`` samples, mirrored at both ends (chunked)."""
    n = len(v)
    if n == 0:
        return v.copy()
    if n <= 2 * half:
        return np.full(n, np.median(v))
    out = np.empty(n)
    for a, b, med in _median_windows(v, half, chunk):
        out[a:b] = med
    return out


def _far_from_median(v: np.ndarray, half: int, step_s: float) -> np.ndarray:
    """``abs(v - running median of v) > step_s`` (see :func:`_rolling_median`), without the median array."""
    n = len(v)
    if n <= 2 * half:
        return np.abs(v - _rolling_median(v, half)) > step_s
    far = np.empty(n, bool)
    for a, b, med in _median_windows(v, half):
        np.subtract(v[a:b], med, out=med)
        far[a:b] = np.abs(med, out=med) > step_s
    return far


def drop_time_outliers(t: np.ndarray, step_s: float = REBOOT_STEP_S, half: int = 7,
                       copy: bool = True) -> tuple[np.ndarray, int]:
    """Blank corrupt timestamps (file order) so they neither stretch the time base nor look like reboots.

    Messages are written in time order, so the timestamps of a stretch of the
    file agree to well under ``step_s`` whatever their types.  A timestamp more
    than ``step_s`` from the running median of the ``2*half+1`` timestamps
    around it (mirrored at the ends of the file) is corrupt: a flipped byte in
    one message's ``TimeUS``/``TimeMS``, or up to ``half`` such messages in a
    row (two neighbouring flips would otherwise look like a reboot, shifting
    the rest of the log).  A real reboot or logging gap is a step, which a
    running median follows, so it is kept.  Corrupt timestamps become NaN,
    i.e. the messages are kept and take the nearest earlier time like
    untimestamped ones.

    Checked on the real logs: no timestamp of an intact log is blanked, and
    with 1 % of bytes flipped no table's time span grows (tests/test_logs_corruption.py).

    With ``copy=False`` a float64 ``t`` is blanked in place and returned.  The
    running median is computed chunk by chunk and never held whole: besides
    ``t``, the temporaries are the finite entries, their positions and one
    flag per entry (about 13 bytes per message, against 60 for a median array
    and its differences).

    Returns
    -------
    t_clean : ndarray
    n_outliers : int
    """
    t = np.asarray(t, dtype=np.float64)
    if copy:
        t = t.copy()
    fin = np.isfinite(t)
    if fin.sum() < 3:
        return t, 0
    if fin.all():
        del fin
        far = _far_from_median(t, half, step_s)
        t[far] = np.nan
        return t, int(far.sum())
    ok = np.flatnonzero(fin)
    if len(t) < (1 << 31):
        ok = ok.astype(np.int32)
    del fin
    v = t[ok]
    far = _far_from_median(v, half, step_s)
    del v
    t[ok[far]] = np.nan
    return t, int(far.sum())


def drop_type_spikes(t: np.ndarray, step_s: float = REBOOT_STEP_S) -> tuple[np.ndarray, int]:
    """Blank the timestamps of one message type that break its own monotone order (type order).

    A sample more than ``step_s`` above the next one while the next is not
    below the previous one (an up-spike), or more than ``step_s`` below the
    previous one while the next is back at the previous level (a down-spike),
    is blanked; a reboot (every later sample lower) is left alone.  Two passes
    catch two corrupt samples in a row.
    """
    t = np.asarray(t, dtype=np.float64).copy()
    total = 0
    for _ in range(2):
        ok = np.flatnonzero(np.isfinite(t))
        if len(ok) < 3:
            break
        v = t[ok]
        prev_, cur, next_ = v[:-2], v[1:-1], v[2:]
        up = (cur > next_ + step_s) & (next_ >= prev_ - step_s)
        down = (cur < prev_ - step_s) & (next_ >= prev_ - step_s)
        bad = ok[1:-1][up | down]
        if len(bad) == 0:
            break
        t[bad] = np.nan
        total += len(bad)
    return t, total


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
