"""The result of a largest-Lyapunov-exponent estimate.

:class:`LyapunovEstimate` carries the exponent, its interval, the surrogate
test's outcome, the divergence curve and every parameter needed to repeat the
estimate; :func:`_refuse` marks one as impossible (NaN exponent, a reason).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["LyapunovEstimate"]


@dataclass(repr=False)
class LyapunovEstimate:
    """Result of :func:`estimate_lle`.

    Attributes
    ----------
    lambda_max : float
        Largest Lyapunov exponent per unit time (NaN when refused; see ``reason``).
    lambda_per_sample : float
        The fitted slope per sample (``lambda_max * dt``).
    ci_low, ci_high : float
        Interval for the exponent, per unit time: the 95 % moving-block-bootstrap
        percentile interval widened by the method's own uncertainty (the spread of
        the fit-window, m + 1 and noise-smoothing variants, in quadrature, plus a
        bias allowance measured on the catalogue benchmark; see
        ``_method_interval``).  Covered the Benettin truth in 82-100 % of the
        estimates on 24 catalogue flows (N = 5,000 and 20,000, 0-10 % noise;
        ``docs/lyapunov.md``), against 0-41 % for the bootstrap-only interval of the
        estimator before issue 17.
    ci_boot_low, ci_boot_high : float
        The bootstrap's interval alone (sampling noise of the reference points).
    stderr : float
        Standard deviation of the bootstrap slopes, per unit time (the OLS
        standard error of the fit is ``parameters["fit_stderr"]``).
    lag, embedding_dimension, theiler_window : int
        Delay, dimension and Theiler window (samples).
    fit_range : tuple of float
        Fit window (start, end) in time units (``k * dt``).
    fit_start, fit_end : int
        The same as indices into ``times`` / ``divergence`` (inclusive).
    r_squared : float
        R^2 of the fit.
    surrogate_p : float
        One-sided rank p-value ``(1 + c) / (n_s + 1)`` where ``c`` is the number
        of surrogates whose exponent is at least the data's (a NaN surrogate
        counts as at least).  With 19 surrogates the smallest possible value is
        0.05, reached exactly when no surrogate reaches the data: the exact rank
        test at level 0.05 (Theiler et al. 1992) rejects when
        ``surrogate_p <= 0.05``.
    surrogate_significant : bool or None
        ``surrogate_p <= 0.05`` (None when not run).
    surrogate_lambdas : list of float
        The surrogates' exponents (per unit time), same fit window.
    n, dt : int, float
        Samples used and sampling interval.
    times, divergence, pairs : numpy.ndarray
        The mean log-divergence curve: ``divergence[k]`` at ``times[k] = k * dt``
        from ``pairs[k]`` neighbour pairs.
    sensitivity : dict
        Exponents (per unit time) with the fit window shifted/narrowed/widened
        by 25 % and with ``m - 1``, ``m + 1`` (same window), and the largest
        relative change.
    lambda_short_term : float
        Short-term divergence rate per unit time (the "lambda_S" of the gait
        literature): the least-squares slope over the curve's initial rise,
        ``short_term_range`` (from k = 0 to 70 % of the rise or the first
        turning point of an oscillating curve).  Descriptive only: it includes
        the initial transient and is not surrogate-tested; it is reported
        even when ``lambda_max`` is refused for lack of a scaling region.
    reason : str or None
        Why no estimate was possible (None when ``lambda_max`` is finite).
    warnings : list of str
    parameters : dict
        Everything needed to reproduce the result (including the seed).
    """

    lambda_max: float = math.nan
    lambda_per_sample: float = math.nan
    ci_low: float = math.nan
    ci_high: float = math.nan
    stderr: float = math.nan
    lag: int | None = None
    embedding_dimension: int | None = None
    theiler_window: int | None = None
    fit_range: tuple[float, float] | None = None
    fit_start: int | None = None
    fit_end: int | None = None
    r_squared: float = math.nan
    surrogate_p: float = math.nan
    surrogate_significant: bool | None = None
    surrogate_lambdas: list = field(default_factory=list)
    n: int = 0
    dt: float = math.nan
    times: np.ndarray = field(default_factory=lambda: np.array([]))
    divergence: np.ndarray = field(default_factory=lambda: np.array([]))
    pairs: np.ndarray = field(default_factory=lambda: np.array([], dtype=np.int64))
    sensitivity: dict = field(default_factory=dict)
    lambda_short_term: float = math.nan
    short_term_range: tuple[float, float] | None = None
    reason: str | None = None
    warnings: list = field(default_factory=list)
    ci_boot_low: float = math.nan
    ci_boot_high: float = math.nan
    parameters: dict = field(default_factory=dict)
    #: With ``estimate_lle(..., defer_surrogates=True)``: the surrogate test still to
    #: run (:func:`surrogate_exponents`, then :func:`finish_surrogate_test`).
    surrogate_plan: Any = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """True when an exponent was estimated."""
        return self.reason is None and math.isfinite(self.lambda_max)

    def to_dict(self, curves: bool = False, versions: bool = True) -> dict[str, Any]:
        """Plain, strict-JSON-able dict (NaN -> None).

        Parameters
        ----------
        curves : bool
            Include ``times``, ``divergence`` and ``pairs`` (lists).
        versions : bool
            Include the versions of logcheck and its dependencies.
        """
        from logcheck._jsonutil import to_jsonable

        d: dict[str, Any] = {
            "lambda_max": self.lambda_max,
            "lambda_per_sample": self.lambda_per_sample,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "stderr": self.stderr,
            "lag": self.lag,
            "embedding_dimension": self.embedding_dimension,
            "theiler_window": self.theiler_window,
            "fit_range": list(self.fit_range) if self.fit_range is not None else None,
            "fit_start": self.fit_start,
            "fit_end": self.fit_end,
            "r_squared": self.r_squared,
            "surrogate_p": self.surrogate_p,
            "surrogate_significant": self.surrogate_significant,
            "surrogate_lambdas": list(self.surrogate_lambdas),
            "n": self.n,
            "dt": self.dt,
            "sensitivity": self.sensitivity,
            "lambda_short_term": self.lambda_short_term,
            "short_term_range": list(self.short_term_range) if self.short_term_range is not None else None,
            "ci_boot_low": self.ci_boot_low,
            "ci_boot_high": self.ci_boot_high,
            "reason": self.reason,
            "warnings": list(self.warnings),
            "parameters": self.parameters,
        }
        if curves:
            d["times"] = np.asarray(self.times).tolist()
            d["divergence"] = np.asarray(self.divergence).tolist()
            d["pairs"] = np.asarray(self.pairs).tolist()
        if versions:
            from logcheck._versions import versions as _v

            d["versions"] = _v()
        return to_jsonable(d)


    @classmethod
    def from_dict(cls, d: dict[str, Any], times=None, divergence=None, pairs=None) -> "LyapunovEstimate":
        """The estimate whose :meth:`to_dict` (``curves=False, versions=False``) is ``d``.

        ``None`` becomes NaN in the float fields, ``fit_range`` and ``short_term_range``
        become tuples; unknown keys are ignored.  ``times``, ``divergence`` and ``pairs``
        (the curve, not part of ``d``) are optional sequences (``None`` entries become NaN).
        Round trip: ``LyapunovEstimate.from_dict(e.to_dict(curves=False, versions=False)).to_dict(...)``
        equals the dict it came from (``tests/test_analysis_result.py``).
        """
        from dataclasses import fields

        kw: dict[str, Any] = {}
        for f in fields(cls):
            if f.name in ("times", "divergence", "pairs", "surrogate_plan") or f.name not in d:
                continue
            v = d[f.name]
            if v is None and isinstance(f.default, float):
                v = math.nan
            elif f.name in ("fit_range", "short_term_range") and v is not None:
                v = tuple(float(a) for a in v)
            elif f.name in ("surrogate_lambdas", "warnings"):
                v = list(v or [])
            elif f.name in ("sensitivity", "parameters"):
                v = dict(v or {})
            kw[f.name] = v
        for name, seq, dtype in (("times", times, float), ("divergence", divergence, float), ("pairs", pairs, np.int64)):
            if seq is not None:
                kw[name] = np.array([math.nan if a is None else a for a in seq], dtype=dtype)
        return cls(**kw)

    def __repr__(self) -> str:
        if not self.ok:
            return f"<LyapunovEstimate refused: {str(self.reason)[:120]} (n={self.n})>"
        p = "" if math.isnan(self.surrogate_p) else f", surrogate p {self.surrogate_p:.3g}"
        return (f"<LyapunovEstimate lambda_max {self.lambda_max:.4g} [{self.ci_low:.4g}, {self.ci_high:.4g}] per unit "
                f"time{p}; n={self.n}, dt={self.dt:g}, lag={self.lag}, m={self.embedding_dimension}>")


def _refuse(est: LyapunovEstimate, reason: str) -> LyapunovEstimate:
    est.reason = reason
    est.lambda_max = math.nan
    est.lambda_per_sample = math.nan
    return est
