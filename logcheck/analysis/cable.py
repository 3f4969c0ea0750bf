"""The cable density of an analysis: from the options, a cable TOML, the log's truth sidecar or the preset."""

from __future__ import annotations

import os
import warnings as _warnings
from pathlib import Path

from ..errors import LogcheckError, input_error
from .options import AnalysisOptions
from ..truth import find_density, read_sidecar
from .result import _finite_float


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
        return find_density(params.to_dict())
    except Exception:  # noqa: BLE001
        return None


def resolve_cable_density(options: AnalysisOptions, log_path: Path | None, params=None,
                          problems: list[str] | None = None) -> dict:
    """Where the cable density comes from: ``{"density_g_cm3", "source", "detail", "warning"}``.

    Order: ``options.cable_density_g_cm3`` (``"cli"``), ``options.cable_path``
    (``"toml"``), the log's truth sidecar (``"truth"``), the parameter set's
    default (``"default"``, with a warning).  A sidecar that is there but gives no
    density is a problem: its one-line description goes to ``problems`` when that list
    is given (the analysis puts it among the result's warnings), else it is warned.
    """
    if options.cable_density_g_cm3 is not None:
        return {"density_g_cm3": options.cable_density_g_cm3, "source": "cli", "detail": "--cable-density"}
    if options.cable_path:
        d = _read_toml(options.cable_path)
        v = find_density(d)
        if v is None or not (0 < v < 25):
            raise input_error(options.cable_path, "no plausible density_g_cm3 (top level or in [cable])")
        out = {"density_g_cm3": v, "source": "toml", "detail": os.path.basename(options.cable_path)}
        cable = d.get("cable", d)
        for k in ("name", "length_m", "cross_section_m2", "material"):
            if k in cable:
                out[k] = cable[k]
        return out
    if options.use_truth_sidecar and log_path is not None:
        side, doc, problem = read_sidecar(log_path)
        v = None if doc is None else find_density(doc)
        if v is not None:
            return {"density_g_cm3": v, "source": "truth", "detail": side.name}
        if side is not None:
            note = problem or f"{side.name}: has no cable density"
            if problems is None:
                _warnings.warn(note, stacklevel=2)
            else:
                problems.append(note)
    v = _default_density(params) if params is not None else None
    return {
        "density_g_cm3": v,
        "source": "default",
        "detail": "model parameter set",
        "warning": ("no cable density given (--cable-density, --cable, or a truth sidecar): "
                    f"using the model parameter set's default {v if v is not None else 'unknown'} g/cm^3"),
    }
