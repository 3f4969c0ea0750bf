"""The tethered-UAV model of Tang et al. 2024: dynamics, catenary cable, parameter sets, spectra.

Everything is re-exported lazily so that ``import logcheck.model`` (and
the simulator in :mod:`logcheck.sim`, which builds on it) stay cheap::

    from logcheck.model import load_params, TetheredUAV, phase_spectrum
    p = load_params("f450-tethered")
    uav = TetheredUAV(p, variant="consistent")
    Xdot = uav.rhs(0.0, X, U)

See ``docs/model.md`` for the equations, the reading of the paper and the choices made.
"""

from __future__ import annotations

_EXPORTS = {
    "load_params": "params",
    "list_presets": "params",
    "ModelParams": "params",
    "PhaseParams": "params",
    "DEFAULT_PRESET": "params",
    "PHASES": "params",
    "TetheredUAV": "dynamics",
    "CableForce": "dynamics",
    "STATE_NAMES": "dynamics",
    "rotor_forces_from_inputs": "dynamics",
    "inputs_from_rotor_forces": "dynamics",
    "catenary": "cable",
    "CatenaryState": "cable",
    "phase_spectrum": "spectra",
    "spectrum_table": "spectra",
    "format_table": "spectra",
    "ModelSpectrum": "spectra",
    "PhaseSystem": "spectra",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'logcheck.model' has no attribute {name!r}")
    value = getattr(_submodule(mod), name)
    globals()[name] = value
    return value


def _submodule(mod: str):
    """The submodule ``mod``, imported on first use (plain imports, so that the import checks see them)."""
    if mod == "params":
        from . import params as m
    elif mod == "dynamics":
        from . import dynamics as m
    elif mod == "cable":
        from . import cable as m
    else:
        from . import spectra as m
    return m


def __dir__():
    return sorted(set(globals()) | set(__all__))
