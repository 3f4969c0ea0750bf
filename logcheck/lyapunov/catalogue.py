"""A catalogue of chaotic flows for validating the time-series estimator, and their true exponents.

Two sources share one interface (:class:`Flow`):

* :data:`DOZEN`, twelve representative flows written out here (equations and
  parameters as tabulated by the ``dysts`` package, Gilpin 2021), so the tests
  need no extra package;
* :func:`dysts_flows` (benchmark only), every autonomous, non-delay flow of an
  installed ``dysts``.

The true largest exponent of a flow comes from logcheck's own Benettin/QR
integration (:func:`benettin_truth`, built on
:func:`logcheck.lyapunov.spectrum.lyapunov_spectrum`), with a batch-means
standard error; ``dysts``' own tabulated exponents are too rough to serve
(its Lorenz entry is 1.09 against 0.906).  :data:`DOZEN_TRUTH` holds the values
that ``benchmarks/bench_catalogue.py`` computed for the dozen (its cache file
``benchmarks/data/catalogue_truths.json`` has the settings and standard errors).

Sampling: :func:`sample` integrates with LSODA after a transient and samples
``samples_per_period`` points per (dysts-tabulated) dominant period, the
"some tens of points per period" of a typical logged flight channel.

Reference
---------
Gilpin, W. (2021). Chaos as an interpretable benchmark for forecasting and
data-driven modelling. NeurIPS Datasets and Benchmarks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["Flow", "DOZEN", "DOZEN_TRUTH", "sample", "add_noise", "benettin_truth", "dysts_flows", "lozi"]


@dataclass
class Flow:
    """An autonomous or periodically forced ODE ``x' = rhs(t, x)`` with a typical period."""

    name: str
    rhs: Callable
    ic: tuple
    period: float
    params: dict = field(default_factory=dict)
    jac: Callable | None = None


def _lorenz(t, s, sigma=10.0, rho=28.0, beta=2.667):
    x, y, z = s
    return [sigma * (y - x), x * (rho - z) - y, x * y - beta * z]


def _rossler(t, s, a=0.2, b=0.2, c=5.7):
    x, y, z = s
    return [-y - z, x + a * y, b + z * (x - c)]


def _chen(t, s, a=35.0, b=3.0, c=28.0):
    x, y, z = s
    return [a * (y - x), (c - a) * x - x * z + c * y, x * y - b * z]


def _halvorsen(t, s, a=1.4, b=4.0):
    x, y, z = s
    return [-a * x - b * (y + z) - y * y, -a * y - b * (z + x) - z * z, -a * z - b * (x + y) - x * x]


def _rucklidge(t, s, a=2.0, b=6.7):
    x, y, z = s
    return [-a * x + b * y - y * z, x, -z + y * y]


def _sprott_b(t, s):
    x, y, z = s
    return [y * z, x - y, 1.0 - x * y]


def _sprott_s(t, s):
    x, y, z = s
    return [-x - 4.0 * y, x + z * z, 1.0 + x]


def _genesio_tesi(t, s, a=0.44, b=1.1, c=1.0):
    x, y, z = s
    return [y, z, -c * x - b * y - a * z + x * x]


def _arneodo(t, s, a=-5.5, b=4.5, c=1.0, d=-1.0):
    x, y, z = s
    return [y, z, -a * x - b * y - c * z + d * x**3]


def _shimizu_morioka(t, s, a=0.85, b=0.5):
    x, y, z = s
    return [y, x - a * y - x * z, -b * z + x * x]


def _thomas(t, s, a=1.85, b=10.0):
    x, y, z = s
    return [-a * x + b * math.sin(y), -a * y + b * math.sin(z), -a * z + b * math.sin(x)]


def _duffing(t, s, alpha=1.0, beta=-1.0, delta=0.1, gamma=0.35, omega=1.4):
    # forced oscillator written autonomously: z is the forcing phase omega * t
    x, y, z = s
    return [y, -delta * y - beta * x - alpha * x**3 + gamma * math.cos(z), omega]


#: Twelve flows covering the catalogue's families (Lorenz-like, spiral, jerk,
#: cyclically symmetric, forced); parameters and periods as in dysts 0.96.
DOZEN: dict[str, Flow] = {
    f.name: f
    for f in [
        Flow("Lorenz", _lorenz, (-9.7869, -15.0385, 20.534), 1.5008),
        Flow("Rossler", _rossler, (6.5134, 0.4772, 0.3416), 5.9086),
        Flow("Chen", _chen, (3.269, 5.299, 19.4353), 0.58689),
        Flow("Halvorsen", _halvorsen, (-8.6807, -2.4741, 0.0708), 1.4889),
        Flow("Rucklidge", _rucklidge, (1.9257, 3.1924, 5.783), 6.0721),
        Flow("SprottB", _sprott_b, (1.6878, 1.4848, -0.5371), 11.050142857142857),
        Flow("SprottS", _sprott_s, (0.1264, 0.1226, 1.2215), 3.3505),
        Flow("GenesioTesi", _genesio_tesi, (-0.0538, -0.2616, 0.335), 5.9431),
        Flow("Arneodo", _arneodo, (-2.7516, 0.1908, 3.4704), 3.1641),
        Flow("ShimizuMorioka", _shimizu_morioka, (0.0168, 0.0349, 0.3535), 12.038),
        Flow("Thomas", _thomas, (2.1994, 2.3634, 3.2202), 4.969),
        Flow("Duffing", _duffing, (-1.1635, -0.5092, 0.0), 7.4496),
    ]
}

#: True largest exponents (per time unit) of :data:`DOZEN` and their standard errors, from
#: :func:`benettin_truth` over 1,000 periods (Thomas: 440 periods, the 60 s cap), as cached in
#: ``benchmarks/data/catalogue_truths.json``.  Cross-checks: Lorenz 0.9056 and Rossler 0.0714
#: (Sprott 2003), Chen 2.027 (Li et al. 2005) agree within the standard errors.
DOZEN_TRUTH: dict[str, tuple[float, float]] = {
    "Lorenz": (0.90498, 0.004),
    "Rossler": (0.071824, 0.0028),
    "Chen": (2.0032, 0.037),
    "Halvorsen": (0.66639, 0.013),
    "Rucklidge": (0.19079, 0.0016),
    "SprottB": (0.20949, 0.0015),
    "SprottS": (0.18095, 0.0035),
    "GenesioTesi": (0.10397, 0.0032),
    "Arneodo": (0.19551, 0.007),
    "ShimizuMorioka": (0.035702, 0.00054),
    "Thomas": (0.46999, 0.01),
    "Duffing": (0.13304, 0.0058),
}


def lozi(n: int, a: float = 1.7, b: float = 0.5, discard: int = 1000) -> np.ndarray:
    """x component of the Lozi map ``x' = 1 - a |x| + y, y' = b x`` (piecewise linear).

    Largest exponent 0.4703 per iteration at a = 1.7, b = 0.5 (Sprott 2003).
    """
    x, y = 0.1, 0.1
    out = np.empty(int(n) + int(discard))
    for i in range(out.size):
        x, y = 1.0 - a * abs(x) + y, b * x
        out[i] = x
    return out[int(discard):]


def sample(flow: Flow, n: int, samples_per_period: float = 30.0, transient_periods: float = 50.0,
           rtol: float = 1e-9, atol: float = 1e-9) -> tuple[np.ndarray, float]:
    """Integrate ``flow`` and return (states of shape (n, d), sampling step)."""
    from scipy.integrate import odeint

    dt = float(flow.period) / float(samples_per_period)
    t = np.r_[0.0, transient_periods * flow.period + dt * np.arange(int(n))]
    sol = odeint(lambda s, tt: flow.rhs(tt, s), list(flow.ic), t, rtol=rtol, atol=atol, mxstep=200000,
                 tfirst=False)
    return np.ascontiguousarray(sol[1:]), dt


def add_noise(x, level: float, seed: int = 0, kind: str = "white", phi: float = 0.0) -> np.ndarray:
    """``x`` plus Gaussian observational noise of standard deviation ``level * std(x)`` (white or AR(1))."""
    x = np.asarray(x, dtype=np.float64)
    rng = np.random.default_rng(seed)
    e = rng.standard_normal(x.size)
    if kind == "ar1" and phi:
        from scipy.signal import lfilter

        e = lfilter([1.0], [1.0, -phi], e) * math.sqrt(1.0 - phi * phi)
    return x + float(level) * float(x.std()) * e


def benettin_truth(flow: Flow, periods: float = 1000.0, transient_periods: float = 20.0, n_batches: int = 20,
                   rtol: float = 1e-7, atol: float = 1e-9, max_seconds: float | None = None) -> dict:
    """Largest exponent of ``flow`` by Benettin/QR and its batch-means standard error.

    One tangent vector, re-orthonormalised once per period, integrated by
    :func:`~logcheck.lyapunov.spectrum.lyapunov_spectrum` (DOP853; analytic
    Jacobian when ``flow.jac`` is set, else central differences) for
    ``periods`` periods; the run is cut into ``n_batches`` equal batches and
    the standard error is the batch exponents' standard deviation over
    ``sqrt(n_batches)``.  ``max_seconds`` stops a slow (stiff) run early; the
    exponent is then the average over the time reached (``t_total``).
    """
    import time

    from .spectrum import lyapunov_spectrum

    t_wall = time.perf_counter()

    def check(t, x):
        if max_seconds is not None and time.perf_counter() - t_wall > max_seconds:
            return f"stopped after {max_seconds:g} s of computing"
        return None

    P = float(flow.period)
    jac = (lambda t, x, p: np.asarray(flow.jac(t, x), dtype=float)) if flow.jac is not None else None
    res = lyapunov_spectrum(lambda t, x, p: np.asarray(flow.rhs(t, x), dtype=float), np.asarray(flow.ic, float),
                            periods * P, jac=jac, dt_reorth=P, t_transient=transient_periods * P, rtol=rtol,
                            atol=atol, method="DOP853", n_exponents=1, check=check)
    h = res.history[:, 0] * res.history_t
    t = res.history_t
    lam = float(res.exponents[0])
    se = math.nan
    if t.size >= 2 * n_batches:
        idx = np.linspace(0, t.size - 1, n_batches + 1).round().astype(int)
        b = np.diff(h[idx]) / np.diff(t[idx])
        se = float(b.std(ddof=1) / math.sqrt(n_batches))
    return {"lambda": lam, "stderr": se, "rel_stderr": abs(se / lam) if lam else math.nan, "periods": periods,
            "t_total": float(res.t_final - res.t_start), "stopped": res.stopped, "elapsed_s": res.elapsed_s,
            "jacobian": "analytic" if jac is not None else "finite-difference", "method": "benettin-qr DOP853",
            "rtol": rtol, "atol": atol}


def dysts_flows(names=None) -> dict[str, Flow]:
    """Flows of an installed ``dysts`` (autonomous or forced, no delay systems), as :class:`Flow`.

    ``dysts`` 0.96 imports ``gluonts`` (for writing data sets) at import time;
    when it is missing, an empty stand-in module is registered, since only the
    equations and parameters are used here.
    """
    import importlib.util
    import inspect
    import json
    import sys
    import types
    import warnings

    if importlib.util.find_spec("gluonts") is None:
        for name in ("gluonts", "gluonts.dataset", "gluonts.dataset.arrow"):
            sys.modules.setdefault(name, types.ModuleType(name))
        sys.modules["gluonts.dataset.arrow"].ArrowWriter = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import dysts.base as base
        import dysts.flows as flows
    from pathlib import Path

    meta = json.loads((Path(base.__file__).parent / "data" / "chaotic_attractors.json").read_text())
    out: dict[str, Flow] = {}
    classes = dict(inspect.getmembers(flows, inspect.isclass))
    wanted = names if names is not None else sorted(classes)
    for name in wanted:
        cls = classes.get(name)
        if cls is None or cls.__module__ != flows.__name__ or not issubclass(cls, base.DynSys):
            continue
        m = meta.get(name, {})
        if m.get("delay") or not m.get("period"):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = cls()
        ic = np.asarray(s.ic, dtype=float)

        def rhs(t, x, _s=s):
            return np.asarray(_s.rhs(np.asarray(x), t), dtype=float)

        jac = None
        try:
            J = np.asarray(s.jac(ic, 0.0), dtype=float)
            if J.shape == (ic.size, ic.size) and np.all(np.isfinite(J)):
                def jac(t, x, _s=s):  # noqa: E306
                    return np.asarray(_s.jac(np.asarray(x), t), dtype=float)
        except Exception:  # dysts raises NotImplementedError or fails inside _jac for systems without one
            jac = None
        out[name] = Flow(name, rhs, tuple(ic), float(m["period"]), dict(s.params), jac)
    return out
