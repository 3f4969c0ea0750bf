"""The truth sidecar of a simulated log, and where a cable density sits in a document: one rule for everyone.

The simulator writes ``<stem>.truth.json`` beside the logs it renders
(``sim_d092_s1.bin`` and ``sim_d092_s1.tlog`` share ``sim_d092_s1.truth.json``);
a file named ``<name>.truth.json`` (``flight.bin.truth.json``) is accepted too.
``analyze`` (the cable density of a log), ``compare`` (a group's density, one
flight rendered twice) and ``spectrum`` (the simulated mission) all find the
sidecar and read a density through this module, so they cannot disagree.

A sidecar is data from disk: its size is bounded (:data:`MAX_SIDECAR_BYTES`)
before it is parsed, and a broken one is reported, never fatal.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

__all__ = ["MAX_SIDECAR_BYTES", "sidecar_path", "read_sidecar", "find_density", "truth_density"]

#: Largest sidecar read (bytes); the simulator's are a few hundred kB at most.
MAX_SIDECAR_BYTES = 4 << 20
#: How deep :func:`find_density` looks into nested tables and lists.
_MAX_DEPTH = 6


def sidecar_path(log_path) -> Path | None:
    """The truth sidecar of ``log_path`` (``<stem>.truth.json``, else ``<name>.truth.json``), or None."""
    p = Path(log_path)
    for cand in (p.with_suffix(".truth.json"), p.with_name(p.name + ".truth.json")):
        if cand.is_file():
            return cand
    return None


def read_sidecar(log_path) -> tuple[Path | None, dict | None, str | None]:
    """``(path, document, problem)`` of the sidecar of ``log_path``.

    ``path`` is None when there is no sidecar; ``document`` is None (and
    ``problem`` says why, in one line) when it is too large, unreadable, not
    JSON or not a JSON object.
    """
    side = sidecar_path(log_path)
    if side is None:
        return None, None, None
    try:
        size = side.stat().st_size
        if size > MAX_SIDECAR_BYTES:
            return side, None, f"{side.name}: ignored ({size} bytes, more than {MAX_SIDECAR_BYTES})"
        doc = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        return side, None, f"{side.name}: ignored ({' '.join(str(exc).split())[:200]})"
    if not isinstance(doc, dict):
        return side, None, f"{side.name}: ignored (not a JSON object)"
    return side, doc, None


def _positive(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    f = float(v)
    return f if math.isfinite(f) and f > 0 else None


def find_density(node: Any, depth: int = 0) -> float | None:
    """Cable density (g/cm^3) in a sidecar, cable TOML or parameter document, or None.

    At each level: ``density_g_cm3`` or ``cable_density_g_cm3``, else the
    model's ``density_kg_m3`` (divided by 1,000); then the tables ``cable``,
    ``truth`` and ``mission`` first, then every other value depth-first (at
    most six levels, the first 50 items of a list).  Only positive finite
    numbers count.
    """
    if depth > _MAX_DEPTH:
        return None
    if isinstance(node, dict):
        for k in ("density_g_cm3", "cable_density_g_cm3"):
            v = _positive(node.get(k))
            if v is not None:
                return v
        v = _positive(node.get("density_kg_m3"))
        if v is not None:
            return v / 1000.0
        first = [k for k in ("cable", "truth", "mission") if k in node]
        for k in first + [k for k in node if k not in first]:
            if isinstance(node[k], (dict, list)):
                r = find_density(node[k], depth + 1)
                if r is not None:
                    return r
    elif isinstance(node, list):
        for v in node[:50]:
            r = find_density(v, depth + 1)
            if r is not None:
                return r
    return None


def truth_density(log_path) -> float | None:
    """Cable density recorded in the truth sidecar of ``log_path``, or None (no sidecar, unreadable, none in it)."""
    _, doc, _ = read_sidecar(log_path)
    return None if doc is None else find_density(doc)
