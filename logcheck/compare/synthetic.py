"""Synthetic "logs" whose analysis result is known: for tests and demos of the comparison pipeline.

A synthetic log is a small JSON file describing the exponents its flights
should have; :func:`synthetic_analyzer` turns it into a results dict in the
``logcheck.analysis/2`` layout (the contract of :func:`logcheck.analysis.analyze_log`),
so manifests, caching, parallel runs, statistics and reports can be exercised
without running the analysis engine::

    {"flights": [{"takeoff": {"x": 0.42, "y": 0.45, ...}, "hover": {...}, "landing": {...},
                  "displacement": {"x_amp_m": 0.3, "y_amp_m": 0.2}}],
     "fail": "optional error message",
     "density_g_cm3": 0.92}

Missing channels become ``lambda_max: null`` with a reason.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..errors import LogcheckError
from .stats import CHANNELS, PHASES

__all__ = ["synthetic_analyzer", "synthetic_result", "write_synthetic_log"]

_MAX_BYTES = 1 << 20


def synthetic_result(spec: dict, path: str = "synthetic.json", options=None) -> dict:
    """Build a results dict (analysis schema) from a synthetic spec."""
    flights = []
    t = 0.0
    for i, fs in enumerate(spec.get("flights", [])):
        phases = []
        pooled: dict = {}
        for p in PHASES:
            if p not in fs:
                continue
            vals = fs[p] or {}
            chans = {}
            for c in CHANNELS:
                v = vals.get(c)
                ok = isinstance(v, (int, float)) and math.isfinite(v)
                chans[c] = {"lambda_max": float(v) if ok else None, "ci_low": None, "ci_high": None,
                            "surrogate_p": None, "reason": None if ok else "synthetic: no value", "n": 500, "dt": 0.1}
            phases.append({"phase": p, "start_s": t, "end_s": t + 10.0, "duration_s": 10.0, "channels": chans})
            # the flight's pooled local-stability cell: one segment per phase here, so the same value
            pooled[p] = {c: {"lambda_s": chans[c]["lambda_max"], "lambda_s_ci": None, "surrogate_p": None,
                             "reason_s": chans[c]["reason"], "n_segments": 1, "significant": False}
                         for c in CHANNELS}
            t += 10.0
        disp = fs.get("displacement") or {}
        ax, ay = float(disp.get("x_amp_m", 0.1)), float(disp.get("y_amp_m", 0.1))
        n = 50
        ts = [k * 0.2 for k in range(n)]
        flights.append({
            "index": i, "start_s": phases[0]["start_s"] if phases else t, "end_s": t, "ended": "landed",
            "takeoff_displacement": {"t_s": ts, "x_m": [ax * math.sin(0.3 * s) for s in ts],
                                     "y_m": [ay * math.sin(0.2 * s + 0.5) for s in ts]},
            "phases": phases,
            "pooled": pooled,
        })
    dens = spec.get("density_g_cm3")
    if isinstance(options, dict) and options.get("cable_density_g_cm3") is not None:
        dens, src = options["cable_density_g_cm3"], "cli"
    else:
        src = "truth" if dens is not None else "default"
    return {
        "schema": "logcheck.analysis/2",
        "versions": {"logcheck": "synthetic"},
        "input": {"path": str(path), "name": Path(path).name},
        "summary": {"n_flights": len(flights), "cable": {"density_g_cm3": dens, "source": src}, "warnings": []},
        "options": dict(options) if isinstance(options, dict) else {},
        "flights": flights,
    }


def synthetic_analyzer(path, options=None) -> dict:
    """Analyzer with the ``analyze_log`` call shape, reading a synthetic JSON log.

    Raises :class:`LogcheckError` for a file that is not a synthetic log or whose
    spec has a ``fail`` message (to exercise failed-log handling).
    """
    p = Path(path)
    if p.stat().st_size > _MAX_BYTES:
        raise LogcheckError(f"{p}: too large for a synthetic log")
    try:
        spec = json.loads(p.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError):
        raise LogcheckError(f"{p}: not a synthetic log (not JSON)") from None
    if not isinstance(spec, dict):
        raise LogcheckError(f"{p}: not a synthetic log")
    if spec.get("fail"):
        raise LogcheckError(f"{p}: {spec['fail']}")
    return synthetic_result(spec, str(p), options)


def write_synthetic_log(path: str | os.PathLike, flights: list[dict], **extra) -> Path:
    """Write a synthetic log file (JSON spec) and return its path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps({"flights": flights, **extra}), encoding="utf-8")
    return p
