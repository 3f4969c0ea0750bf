"""The per-phase exponents of an analysis, kept in the result cache one series at a time.

``logcheck compare`` chooses the pooled local-stability parameters from all of
its logs together, and that choice is one of every log's analysis options: a
log added to a comparison changes it, so every log misses the per-log cache
and is analysed again.  Most of that analysis does not depend on the choice:
the per-phase linear-region estimates (:func:`~logcheck.lyapunov.estimate_lle`
on each phase's series) take only the series, its time step and their own
keyword arguments (lag, dimension, Theiler window, surrogates, bootstrap,
seed).  This module keys each such estimate by exactly those, plus the code
fingerprint and the recorded library versions, and stores it as an entry of kind
``"estimate"``; an analysis given the cache takes the estimates it finds and
runs the rest, and its results are the same as without it (the estimate's
``to_dict``/``from_dict`` round trip is exact, ``tests/test_analysis_result.py``).

Only the per-phase estimates are kept: the pooled cells depend on the shared
choice, and the model spectra cost little (0.2-0.3 s a phase).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

__all__ = ["KIND", "EstimateCache", "estimate_key"]

#: Kind of the cache entries (see :func:`logcheck.cache.check_entry`).
KIND = "estimate"


def estimate_key(x, dt: float, kwargs: dict[str, Any], versions: dict[str, str] | None = None) -> str:
    """Cache key of one per-phase estimate: SHA-256 over the series' float64 bytes, the step and the arguments.

    ``kwargs`` are :func:`~logcheck.lyapunov.estimate_lle`'s keyword arguments;
    ``workers`` (threads of the neighbour search, which do not change the
    answer) is left out.
    """
    from .._jsonutil import to_jsonable
    from ..cache import code_versions

    a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    payload = {
        "kind": KIND,
        "series_sha256": hashlib.sha256(a.tobytes()).hexdigest(),
        "n": int(a.size),
        "dt": float(dt).hex(),
        "kwargs": to_jsonable({k: v for k, v in sorted(kwargs.items()) if k != "workers"}),
        "versions": versions if versions is not None else code_versions(),
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


class EstimateCache:
    """Per-phase estimates of :func:`~logcheck.analysis.analyze_flight` in a :class:`~logcheck.cache.ResultCache`.

    ``hits`` and ``stored`` count the estimates taken from and written to it.
    """

    def __init__(self, cache):
        self.cache = cache
        self.hits = 0
        self.stored = 0
        self._entry: dict[str, str] = {}  # task key -> entry key, of the tasks split() left to run

    def split(self, lle_tasks: list) -> tuple[list, dict[str, tuple[Any, float]]]:
        """``(tasks to run, {task key: (estimate or refusal string, seconds when computed)})``."""
        from ..cache import code_versions
        from ..lyapunov import LyapunovEstimate

        versions = code_versions()
        todo: list = []
        found: dict[str, tuple[Any, float]] = {}
        for task in lle_tasks:
            key, x, dt, kw = task
            entry_key = estimate_key(x, dt, kw, versions)
            hit = self.cache.get(entry_key, kind=KIND)
            if hit is None:
                todo.append(task)
                self._entry[key] = entry_key
                continue
            if "reason" in hit:
                out: Any = hit["reason"]
            else:
                d = hit["estimate"]
                out = LyapunovEstimate.from_dict(d, times=d.get("times"), divergence=d.get("divergence"),
                                                 pairs=d.get("pairs"))
            found[key] = (out, float(hit["seconds"]))
            self.hits += 1
        return todo, found

    def store(self, results: dict, times: dict) -> None:
        """Write the results of the tasks :meth:`split` left to run into the cache (those in ``results``)."""
        for key, entry_key in self._entry.items():
            out = results.get(key)
            if out is None:
                continue
            if isinstance(out, str):
                entry: dict[str, Any] = {"reason": out}
            else:
                entry = {"estimate": out.to_dict(curves=True, versions=False)}
            entry["seconds"] = float(times.get(key, 0.0))
            if self.cache.put(entry_key, entry, meta={"task": key}, kind=KIND) is not None:
                self.stored += 1
