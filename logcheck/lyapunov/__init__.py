"""Lyapunov exponents: from time series (Rosenstein) and from models (Benettin/QR).

Public entry points (imported lazily, so ``import logcheck.lyapunov`` is cheap):

* :func:`estimate_lle` (``estimate.py``) -> :class:`LyapunovEstimate` (``result.py``);
* :func:`resample_uniform` (``resample.py``) for irregularly timed series;
* submodules ``embedding``, ``rosenstein`` (with ``neighbors`` and ``fit``), ``surrogates``
  and ``surrogate_test``, ``bootstrap``,
  ``systems`` (reference systems) and ``spectrum`` (Benettin/QR model spectra).
"""

from __future__ import annotations

import importlib

__all__ = ["estimate_lle", "LyapunovEstimate", "resample_uniform"]

_LAZY = {
    "estimate_lle": ("estimate", "estimate_lle"),
    "LyapunovEstimate": ("result", "LyapunovEstimate"),
    "resample_uniform": ("resample", "resample_uniform"),
}
_SUBMODULES = {"embedding", "rosenstein", "neighbors", "fit", "surrogates", "surrogate_test", "bootstrap", "estimate",
               "result", "resample", "systems", "spectrum"}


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
