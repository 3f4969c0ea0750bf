"""The cable density of an analysis: from the options, a cable TOML, the log's truth sidecar or the preset."""

from __future__ import annotations

import json
import os
import warnings as _warnings
from pathlib import Path

from ..errors import LogcheckError, input_error
from .options import AnalysisOptions
from .result import _finite_float


def _find_density(obj, depth: int = 0) -> float | None:
    if depth > 4 or not isinstance(obj, dict):
        return None
    for k in ("density_g_cm3", "cable_density_g_cm3"):
        if k in obj:
            v = _finite_float(obj[k])
            if v is not None:
                return v
    if "density_kg_m3" in obj:  # the model's [cable] layout
        v = _finite_float(obj["density_kg_m3"])
        if v is not None:
            return v / 1000.0
    for k in ("cable", "truth", "mission"):
        if isinstance(obj.get(k), dict):
            v = _find_density(obj[k], depth + 1)
            if v is not None:
                return v
    return None


def truth_sidecar(path: Path) -> Path | None:
    """``<log>.truth.json`` or ``<stem>.truth.json`` beside the log, if present."""
    for cand in (path.with_name(path.name + ".truth.json"), path.with_suffix(".truth.json")):
        if cand.is_file():
            return cand
    return None


def _read_toml(path: str) -> dict:
    from .._toml import read_toml

    return read_toml(path, error=LogcheckError)


def _default_density(params) -> float | None:
    for attr in ("cable_density_g_cm3", "density_g_cm3"):
        v = _finite_float(getattr(params, attr, None))
        if v is not None:
            return v
    cable = getattr(params, "cable", None)
    if cable is not None:
        for attr in ("density_g_cm3", "cable_density_g_cm3"):
            v = _finite_float(getattr(cable, attr, None))
            if v is not None:
                return v
    try:
        return _find_density(params.to_dict())
    except Exception:  # noqa: BLE001
        return None


def resolve_cable_density(options: AnalysisOptions, log_path: Path | None, params=None) -> dict:
    """Where the cable density comes from: ``{"density_g_cm3", "source", "detail", "warning"}``.

    Order: ``options.cable_density_g_cm3`` (``"cli"``), ``options.cable_path``
    (``"toml"``), the log's truth sidecar (``"truth"``), the parameter set's
    default (``"default"``, with a warning).
    """
    if options.cable_density_g_cm3 is not None:
        return {"density_g_cm3": options.cable_density_g_cm3, "source": "cli", "detail": "--cable-density"}
    if options.cable_path:
        d = _read_toml(options.cable_path)
        v = _find_density(d)
        if v is None or not (0 < v < 25):
            raise input_error(options.cable_path, "no plausible density_g_cm3 (top level or in [cable])")
        out = {"density_g_cm3": v, "source": "toml", "detail": os.path.basename(options.cable_path)}
        cable = d.get("cable", d)
        for k in ("name", "length_m", "cross_section_m2", "material"):
            if k in cable:
                out[k] = cable[k]
        return out
    if options.use_truth_sidecar and log_path is not None:
        side = truth_sidecar(log_path)
        if side is not None:
            try:
                if side.stat().st_size > (4 << 20):
                    raise ValueError("too large")
                v = _find_density(json.loads(side.read_text(encoding="utf-8")))
            except (OSError, ValueError) as exc:
                v = None
                warn = f"{side.name}: ignored ({exc})"
            else:
                warn = None if v is not None else f"{side.name}: has no cable density"
            if v is not None:
                return {"density_g_cm3": v, "source": "truth", "detail": side.name}
            if warn:
                _warnings.warn(warn)
    v = _default_density(params) if params is not None else None
    return {
        "density_g_cm3": v,
        "source": "default",
        "detail": "model parameter set",
        "warning": ("no cable density given (--cable-density, --cable, or a truth sidecar): "
                    f"using the model parameter set's default {v if v is not None else 'unknown'} g/cm^3"),
    }
