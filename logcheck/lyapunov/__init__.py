"""Lyapunov exponents: from time series (Rosenstein) and from models (Benettin/QR).

Public entry points (imported lazily, so ``import logcheck.lyapunov`` is cheap):

* :func:`estimate_lle` -> :class:`LyapunovEstimate` (``estimate.py``);
* :func:`resample_uniform` for irregularly timed series;
* submodules ``embedding``, ``rosenstein``, ``surrogates``, ``bootstrap``,
  ``systems`` (reference systems) and ``spectrum`` (Benettin/QR model spectra).
"""

from __future__ import annotations

import importlib

__all__ = ["estimate_lle", "LyapunovEstimate", "resample_uniform"]

_LAZY = {
    "estimate_lle": ("estimate", "estimate_lle"),
    "LyapunovEstimate": ("estimate", "LyapunovEstimate"),
    "resample_uniform": ("estimate", "resample_uniform"),
}
_SUBMODULES = {"embedding", "rosenstein", "surrogates", "bootstrap", "estimate", "systems", "spectrum"}


def __getattr__(name: str):
    if name in _LAZY:
        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(f"{__name__}.{mod}"), attr)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | _SUBMODULES)
