"""Reference chaotic systems with known largest Lyapunov exponents (natural log).

Used by the tests, the benchmark and the documentation to validate the
time-series estimator.  Reference values (see ``lyapunov_methods.md``,
section 2):

================  ======================  =====================  =====================
system            parameters              lambda_1               source
================  ======================  =====================  =====================
logistic map      r = 4                   ln 2 = 0.693147 /iter  exact
Henon map         a = 1.4, b = 0.3        0.41922 /iter          Sprott (2003)
Lorenz            10, 28, 8/3             0.9056 /time unit      Sprott (2003)
Lorenz            16, 45.92, 4            1.50 /time unit        Wolf et al. (1985)
Rossler           a=0.15, b=0.2, c=10     0.090 /time unit       Wolf et al. (1985)
================  ======================  =====================  =====================
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["REFERENCE", "logistic", "henon", "lorenz", "rossler", "ar1", "cached"]

REFERENCE = {
    "logistic": 0.6931471805599453,
    "henon": 0.41922,
    "lorenz": 0.9056,
    "lorenz16": 1.50,
    "rossler": 0.090,
}


def logistic(n: int, r: float = 4.0, x0: float = 0.3141592653, discard: int = 1000) -> np.ndarray:
    """Logistic map ``x -> r x (1 - x)``; ``n`` iterates after ``discard``."""
    x = float(x0)
    out = np.empty(n + discard)
    for i in range(n + discard):
        x = r * x * (1.0 - x)
        out[i] = x
    return out[discard:]


def henon(n: int, a: float = 1.4, b: float = 0.3, discard: int = 1000, x0: float = 0.1, y0: float = 0.1) -> np.ndarray:
    """Henon map x component; ``n`` iterates after ``discard``."""
    x, y = float(x0), float(y0)
    out = np.empty(n + discard)
    for i in range(n + discard):
        x, y = 1.0 - a * x * x + y, b * x
        out[i] = x
    return out[discard:]


def ar1(n: int, phi: float, seed: int = 0) -> np.ndarray:
    """``n`` samples of the linear Gaussian AR(1) process ``x[i] = phi x[i-1] + e[i]``, ``x[0] = e[0]``.

    A stochastic reference with no positive exponent: what the surrogate test must
    not call deterministic divergence.  ``e`` is standard normal from
    ``numpy.random.default_rng(seed)``.
    """
    e = np.random.default_rng(seed).standard_normal(int(n))
    x = np.empty_like(e)
    acc = 0.0
    for i, ei in enumerate(e):  # n is a few thousand in every use; clarity over speed
        acc = phi * acc + ei
        x[i] = acc
    return x


def _ode(rhs, y0, n, dt, transient, rtol, atol):
    """Integrate with scipy's LSODA (``odeint``: compiled stepping, a few times faster
    than ``solve_ivp`` for long densely sampled runs) and return the samples after the transient."""
    from scipy.integrate import odeint

    t = np.r_[0.0, transient + dt * np.arange(n)]
    sol = odeint(lambda s, tt: rhs(tt, s), y0, t, rtol=rtol, atol=atol, mxstep=100000)
    return np.ascontiguousarray(sol[1:])


def lorenz(
    n: int,
    dt: float = 0.01,
    sigma: float = 10.0,
    rho: float = 28.0,
    beta: float = 8.0 / 3.0,
    transient: float = 100.0,
    y0=(1.0, 1.0, 1.0),
    rtol: float = 1e-8,
    atol: float = 1e-8,
) -> np.ndarray:
    """Lorenz system sampled every ``dt``; returns the state, shape (n, 3)."""

    def f(t, s):
        x, y, z = s
        return [sigma * (y - x), x * (rho - z) - y, x * y - beta * z]

    return _ode(f, list(y0), n, dt, transient, rtol, atol)


def rossler(
    n: int,
    dt: float = 0.1,
    a: float = 0.15,
    b: float = 0.2,
    c: float = 10.0,
    transient: float = 500.0,
    y0=(1.0, 1.0, 0.0),
    rtol: float = 1e-8,
    atol: float = 1e-8,
) -> np.ndarray:
    """Rossler system sampled every ``dt``; returns the state, shape (n, 3)."""

    def f(t, s):
        x, y, z = s
        return [-y - z, x + a * y, b + z * (x - c)]

    return _ode(f, list(y0), n, dt, transient, rtol, atol)


@functools.lru_cache(maxsize=8)
def _cached(name: str, n: int, kwargs: tuple) -> np.ndarray:
    out = {"logistic": logistic, "henon": henon, "lorenz": lorenz, "rossler": rossler}[name](n, **dict(kwargs))
    out.setflags(write=False)
    return out


def cached(name: str, n: int, **kwargs) -> np.ndarray:
    """A read-only trajectory of a reference system, generated once per process (tests, benchmarks)."""
    return _cached(name, int(n), tuple(sorted(kwargs.items())))
