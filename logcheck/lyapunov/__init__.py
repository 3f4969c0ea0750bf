"""Lyapunov exponents: from time series (Rosenstein) and from models (Benettin/QR).

Public entry points (imported lazily, so ``import logcheck.lyapunov`` is cheap):

* :func:`estimate_lle` (``estimate.py``) -> :class:`LyapunovEstimate` (``result.py``);
* :func:`resample_uniform` (``resample.py``) for irregularly timed series;
* submodules ``embedding``, ``rosenstein`` (with ``neighbors`` and ``fit``), ``surrogates``
  and ``surrogate_test``, ``bootstrap``,
  ``systems`` (reference systems) and ``spectrum`` (Benettin/QR model spectra).
"""

from __future__ import annotations

__all__ = ["estimate_lle", "LyapunovEstimate", "resample_uniform"]


def __getattr__(name: str):
    # The three entry points, imported on first use; a submodule is imported the usual way
    # (``from logcheck.lyapunov import embedding``).
    if name == "estimate_lle":
        from .estimate import estimate_lle as value
    elif name == "LyapunovEstimate":
        from .result import LyapunovEstimate as value
    elif name == "resample_uniform":
        from .resample import resample_uniform as value
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
