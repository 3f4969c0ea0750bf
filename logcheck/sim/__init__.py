"""The closed-loop flight simulator: tethered flights flown through a mission, written as real logs.

It sits on top of the model (:mod:`logcheck.model`: airframe, cable,
controller) and the log writers (:mod:`logcheck.logs`); nothing in the model
imports from here.

* :mod:`~logcheck.sim.mission`: the mission as data (TOML), its checks, the vertical reference;
* :mod:`~logcheck.sim.run`: :func:`simulate`, the controller-rate loop with RK4 physics;
* :mod:`~logcheck.sim.result`: :class:`SimResult` and the true phase boundaries;
* :mod:`~logcheck.sim.render`: DataFlash ``.bin``, ``.tlog`` and the ``.truth.json`` sidecar;
* :mod:`~logcheck.sim.samples`: the shipped sample logs and the density study.

The names below are imported on first use, so ``import logcheck.sim`` is cheap.
"""

from __future__ import annotations

_EXPORTS = {
    "simulate": "run",
    "SimResult": "result",
    "Mission": "mission",
    "load_mission": "mission",
    "mission_from_dict": "mission",
    "write_simulation": "render",
    "regenerate_samples": "samples",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(_submodule(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _submodule(mod: str):
    """The submodule ``mod``, imported on first use (plain imports, so that the import checks see them)."""
    if mod == "run":
        from . import run as m
    elif mod == "result":
        from . import result as m
    elif mod == "mission":
        from . import mission as m
    elif mod == "render":
        from . import render as m
    else:
        from . import samples as m
    return m


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
