"""How the tidy layer contains damage in a log, step by step and sample by sample.

A log with a broken message layout must still give a ``Flight``: each tidy
step runs under :func:`_guarded`, which turns a failure into a warning and the
step's empty result.  Samples beyond the physical bounds of their channel
(garbage values such as 1e38 from a damaged record) are blanked to NaN by
:func:`_blank_absurd` and counted, so the count can be reported as a warning.
"""

from __future__ import annotations

import numpy as np

# Physical bounds of the tidy channels: a sample beyond them (a damaged or garbage value, e.g. a CTUN
# field of 1e38 in a text log) is blanked to NaN and counted in the warnings; nothing else changes.
_LIMITS = {"position": 1e6, "altitude": 1e5, "attitude": 1e3, "rates": 100.0, "velocity": 1e3, "throttle": 10.0}


def _blank_absurd(v: np.ndarray, limit: float, what: str, counts: dict[str, int]) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    bad = np.abs(v) > limit  # NaN compares False: already missing, not counted
    if bad.any():
        v = v.copy()
        v[bad] = np.nan
        counts[what] = counts.get(what, 0) + int(bad.sum())
    return v


def _guarded(fn, default, what: str, warnings: list[str]):
    """``fn()``, or ``default()`` with a warning when the log's tables lack what ``fn`` needs.

    A damaged FMT record that could not be repaired renames or drops the
    columns of its type; that costs the tidy layer at most what it built from
    that type (e.g. no GPS position), never the read.
    """
    try:
        return fn()
    except (KeyError, IndexError, ValueError, TypeError, OverflowError) as exc:
        detail = f"missing field {exc}" if isinstance(exc, KeyError) else f"{type(exc).__name__}: {exc}"
        warnings.append(f"{what} not available: {' '.join(detail.split())[:120]} (damaged message layout?)")
        return default()


def _blank_samples(series, what: str, counts: dict[str, int]):
    """A ``(t, *values, label)`` tuple with each value array checked against ``_LIMITS[what]``.

    Parameters
    ----------
    series : tuple or None
        Times first, then the value arrays, then the source label (the key
        under which blanked samples are counted).  None is passed through.
    what : str
        Key of :data:`_LIMITS`.
    counts : dict of str to int
        Blanked samples per label, updated in place.

    Returns
    -------
    tuple or None
    """
    if series is None:
        return None
    limit, label = _LIMITS[what], series[-1]
    return (series[0],) + tuple(_blank_absurd(v, limit, label, counts) for v in series[1:-1]) + (label,)
