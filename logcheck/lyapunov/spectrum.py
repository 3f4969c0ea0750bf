"""Lyapunov spectra of ODEs by the Benettin / QR (continuous Gram-Schmidt) method.

The state ``x`` and an ``n x k`` matrix ``Y`` of tangent vectors are
integrated together, ``x' = f(t, x, params)``, ``Y' = J(t, x, params) Y``,
in one :func:`scipy.integrate.solve_ivp` call per re-orthonormalisation
interval ``dt_reorth`` (the tangent columns are advanced together as one
matrix product).  After each interval ``Y = Q R`` (QR with a non-negative
diagonal), ``Y <- Q`` and ``ln R_ii`` is accumulated; the exponents are the
accumulated logs divided by the elapsed time (Benettin et al. 1980; Shimada &
Nagashima 1979; the same scheme as Govorukhin's MATLAB ``lyapunov.m``).  The
integral of ``trace J`` rides along as one more component, so the time average
of the Jacobian's trace over exactly the same run is returned too: by
Liouville's formula it equals the sum of all ``n`` exponents.

Validated (``tests/test_spectrum.py``) against

* Lorenz, sigma = 10, rho = 28, beta = 8/3: spectrum 0.9056, 0, -14.5723 per unit
  time (Sprott, *Chaos and Time-Series Analysis*, OUP 2003), sum
  ``-(sigma + 1 + beta) = -41/3``.  Measured with ``t_transient = 20``,
  ``dt_reorth = 1``, DOP853, ``rtol = 1e-4``, ``atol = 1e-6`` from 6 random
  initial conditions: ``t_end = 800`` gives lambda1 in [0.890, 0.909]
  (-1.7 % .. +0.3 %), |lambda2| < 0.003, lambda3 within 0.1 %; ``t_end = 300``
  gives [0.885, 0.923] (+-2 %).  The spread is the finite-time fluctuation of
  a chaotic average, not integration error (the sum matches the trace mean
  to 1e-4 relative at rtol 1e-4 and 1e-8 at rtol 1e-7).
* Linear systems ``x' = A x``: the exponents after time T equal
  ``ln |diag R|`` of the QR decomposition of ``expm(A T)`` (to 1e-8).
* The Henon map (a = 1.4, b = 0.3) through :func:`lyapunov_spectrum_map`:
  0.4192, -1.6232 per iteration (Sprott 2003), sum ``ln b``.

The analytic Jacobian is optional: ``jac=None`` (or ``"fd"``) uses central
finite differences, ``jac="complex"`` the complex-step derivative (for ``f``
written with operations that accept complex numbers).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["SpectrumResult", "lyapunov_spectrum", "lyapunov_spectrum_map", "finite_difference_jacobian",
           "complex_step_jacobian"]


@dataclass(repr=False)
class SpectrumResult:
    """A Lyapunov spectrum and how it converged.

    Attributes
    ----------
    exponents : ndarray, shape (k,)
        The exponents, sorted, largest first (1 / unit of time of ``f``).
    exponents_unsorted : ndarray, shape (k,)
        The same exponents in Gram-Schmidt column order: entry ``i`` belongs to
        the column that started as the i-th column of ``Y0`` (the identity by
        default, i.e. the unit vector of state ``i``).
    history_t : ndarray, shape (n_reorth,)
        Elapsed time since the end of the transient at each re-orthonormalisation.
    history : ndarray, shape (n_reorth, k)
        Running estimates at those times, in column order (as ``exponents_unsorted``).
    trace_mean : float
        Time average of ``trace J`` over the same run; equals ``sum(exponents)``
        when ``k = n``.
    t_start, t_final : float
        Start (after the transient) and end of the averaging window.
    x_final : ndarray
        The state at ``t_final``.
    stopped : str or None
        Why the run ended early (integrator failure, or the reason returned by
        ``check``); ``None`` if it reached ``t_end``.
    settings : dict
        Everything that determines the numbers.
    nfev : int
        Right-hand-side evaluations of the augmented system.
    elapsed_s : float
        Wall-clock time.
    """

    exponents: np.ndarray
    exponents_unsorted: np.ndarray
    history_t: np.ndarray
    history: np.ndarray
    trace_mean: float
    t_start: float
    t_final: float
    x_final: np.ndarray
    stopped: str | None
    settings: dict = field(default_factory=dict)
    nfev: int = 0
    elapsed_s: float = 0.0

    @property
    def sum(self) -> float:
        """Sum of the exponents."""
        return float(np.sum(self.exponents))

    def sorted_history(self) -> np.ndarray:
        """``history`` with every row sorted, largest first."""
        return -np.sort(-self.history, axis=1)

    def to_dict(self, history: bool = True) -> dict[str, Any]:
        """JSON-able dict; ``history=False`` leaves out the convergence history."""
        d = {
            "exponents": self.exponents.tolist(),
            "exponents_unsorted": self.exponents_unsorted.tolist(),
            "sum": self.sum,
            "trace_mean": self.trace_mean,
            "t_start": self.t_start,
            "t_final": self.t_final,
            "stopped": self.stopped,
            "settings": self.settings,
            "nfev": self.nfev,
            "elapsed_s": self.elapsed_s,
        }
        if history:
            d["history_t"] = self.history_t.tolist()
            d["history"] = self.history.tolist()
        return d

    def __repr__(self) -> str:
        from .._textsafe import brief

        return f"<SpectrumResult {brief(self.exponents)} (t {self.t_start:g}..{self.t_final:g}, {self.nfev} evaluations)>"


# ---------------------------------------------------------------------------
def finite_difference_jacobian(f: Callable, t: float, x: np.ndarray, params=None, rel_step: float | None = None):
    """Central-difference Jacobian ``df/dx`` (n, n); step ``h_j = rel_step * max(1, |x_j|)``.

    The default ``rel_step`` is ``eps^(1/3) ~ 6e-6`` (truncation and rounding
    errors balanced for a central difference).
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    h0 = rel_step if rel_step is not None else np.finfo(float).eps ** (1.0 / 3.0)
    J = np.empty((n, n))
    for j in range(n):
        h = h0 * max(1.0, abs(x[j]))
        xp = x.copy()
        xm = x.copy()
        xp[j] += h
        xm[j] -= h
        J[:, j] = (np.asarray(f(t, xp, params), dtype=float) - np.asarray(f(t, xm, params), dtype=float)) / (2.0 * h)
    return J


def complex_step_jacobian(f: Callable, t: float, x: np.ndarray, params=None, h: float = 1e-30):
    """Complex-step Jacobian ``Im f(x + i h e_j) / h`` (exact to rounding for analytic ``f``)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    J = np.empty((n, n))
    for j in range(n):
        xc = x.astype(complex)
        xc[j] += 1j * h
        J[:, j] = np.imag(np.asarray(f(t, xc, params))) / h
    return J


def _make_jac(f, jac, fd_step):
    if callable(jac):
        return jac, "analytic"
    if jac is None or jac == "fd":
        return (lambda t, x, p: finite_difference_jacobian(f, t, x, p, fd_step)), "finite-difference"
    if jac == "complex":
        return (lambda t, x, p: complex_step_jacobian(f, t, x, p)), "complex-step"
    raise ValueError(f"jac: expected a callable, None, 'fd' or 'complex', got {jac!r}")


def lyapunov_spectrum(
    f: Callable,
    x0,
    t_end: float,
    *,
    jac: Callable | str | None = None,
    params: Any = None,
    dt_reorth: float = 0.5,
    t_transient: float = 0.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    method: str = "DOP853",
    n_exponents: int | None = None,
    t0: float = 0.0,
    Y0=None,
    fun_and_jac: Callable | None = None,
    check: Callable | None = None,
    fd_step: float | None = None,
    max_step: float = np.inf,
) -> SpectrumResult:
    """Lyapunov spectrum of ``x' = f(t, x, params)`` by Benettin's QR method.

    Parameters
    ----------
    f : callable
        ``f(t, x, params) -> array (n,)``.
    x0 : array_like, shape (n,)
        Initial state (at ``t0``).
    t_end : float
        Length of the averaging window after the transient (time units of ``f``).
    jac : callable or {"fd", "complex"} or None
        ``jac(t, x, params) -> array (n, n)``; ``None`` / ``"fd"``: central
        finite differences (2n evaluations of ``f`` per Jacobian);
        ``"complex"``: complex step.
    params : any
        Passed through to ``f`` and ``jac``.
    dt_reorth : float
        Re-orthonormalisation interval.  Choose it so that ``exp(|lambda| dt)``
        stays far from overflow and the columns do not collapse onto each
        other; 0.5-1 time unit suits Lorenz.
    t_transient : float
        Time integrated before averaging starts (the state only).
    rtol, atol : float
        Integrator tolerances for the augmented state.
    method : str
        A :func:`scipy.integrate.solve_ivp` method ("DOP853", "RK45", "LSODA", ...).
        ``method="RK45"`` with ``rtol=1e-3, atol=1e-6`` is MATLAB ode45's default.
    n_exponents : int, optional
        Compute only the k largest exponents (``Y`` is n x k).  Default ``n``.
    t0 : float
        Initial time.
    Y0 : array_like (n, k), optional
        Initial tangent vectors (orthonormalised first).  Default: the first k
        columns of the identity.
    fun_and_jac : callable, optional
        ``fun_and_jac(t, x, params) -> (f, J)``: one call for both when they share
        work (overrides ``f``/``jac`` inside the augmented system).
    check : callable, optional
        ``check(t, x) -> str | None`` called after every interval; a string stops
        the run and is reported in :attr:`SpectrumResult.stopped`.
    fd_step : float, optional
        Relative step for the finite-difference Jacobian.
    max_step : float
        Passed to ``solve_ivp``.

    Returns
    -------
    SpectrumResult

    Notes
    -----
    Validation and reference values: see the module docstring.
    """
    wall = time.perf_counter()
    x0 = np.asarray(x0, dtype=float).ravel()
    n = x0.size
    k = n if n_exponents is None else int(n_exponents)
    if not 1 <= k <= n:
        raise ValueError(f"n_exponents: must be between 1 and {n}, got {n_exponents}")
    if not (t_end > 0 and dt_reorth > 0 and t_transient >= 0):
        raise ValueError("t_end and dt_reorth must be > 0 and t_transient >= 0")
    jfun, jac_kind = _make_jac(f, jac, fd_step)
    fun_and_jac, fonly = _rhs_functions(f, jfun, fun_and_jac, params)
    settings = dict(method=method, rtol=rtol, atol=atol, dt_reorth=dt_reorth, t_transient=t_transient,
                    t_end=t_end, t0=t0, n=n, n_exponents=k, jacobian=jac_kind)
    ivp = _Integrator(method, rtol, atol, max_step)
    run = _Benettin(x=x0.copy(), t=float(t0), logsum=np.zeros(k))
    if t_transient > 0:
        _settle(run, fonly, t_transient, ivp, check)
    t_start = run.t
    run.Y = _initial_frame(Y0, n, k)
    if run.stopped is None:
        _reorthonormalise(run, _augmented_rhs(fun_and_jac, params, n, k), t_start, t_end, dt_reorth, ivp, check)
    elapsed_t = run.t - t_start
    if elapsed_t > 0:
        unsorted = run.logsum / elapsed_t
        trace_mean = run.trace_int / elapsed_t
    else:
        unsorted = np.full(k, np.nan)
        trace_mean = float("nan")
    return SpectrumResult(
        exponents=-np.sort(-unsorted),
        exponents_unsorted=unsorted,
        history_t=np.asarray(run.hist_t, dtype=float),
        history=np.asarray(run.hist, dtype=float).reshape(-1, k),
        trace_mean=float(trace_mean),
        t_start=t_start,
        t_final=run.t,
        x_final=run.x,
        stopped=run.stopped,
        settings=settings,
        nfev=int(run.nfev),
        elapsed_s=time.perf_counter() - wall,
    )


def _rhs_functions(f, jfun, fun_and_jac, params):
    """``fun_and_jac(t, x, p) -> (f, J)`` (built from ``f`` and ``jfun`` when not given) and ``fonly(t, x)``."""
    if fun_and_jac is None:
        def fun_and_jac(t, x, p, _f=f, _j=jfun):  # noqa: E306
            return _f(t, x, p), _j(t, x, p)
        def fonly(t, x, _f=f, _p=params):  # noqa: E306
            return _f(t, x, _p)
    else:
        _fj = fun_and_jac
        def fonly(t, x, _p=params):  # noqa: E306
            return _fj(t, x, _p)[0]
    return fun_and_jac, fonly


def _initial_frame(Y0, n: int, k: int) -> np.ndarray:
    """The ``(n, k)`` orthonormal tangent frame to start from: the first ``k`` axes, or ``Y0`` orthonormalised."""
    if Y0 is None:
        return np.eye(n)[:, :k].copy()
    Y = np.asarray(Y0, dtype=float).reshape(n, k)
    Y, R0 = np.linalg.qr(Y)
    return Y * np.where(np.diag(R0) < 0, -1.0, 1.0)


def _augmented_rhs(fun_and_jac, params, n: int, k: int):
    """Right-hand side of the augmented state ``[x, Y (row-major n x k), integral of trace J]``."""
    nk = n * k

    def aug(tt, z):
        fx, J = fun_and_jac(tt, z[:n], params)
        J = np.asarray(J, dtype=float)
        out = np.empty(n + nk + 1)
        out[:n] = fx
        np.dot(J, z[n:n + nk].reshape(n, k), out=out[n:n + nk].reshape(n, k))
        out[-1] = J.trace()
        return out

    return aug


@dataclass(frozen=True)
class _Integrator:
    """The ``solve_ivp`` settings shared by the transient and every re-orthonormalisation interval."""

    method: str
    rtol: float
    atol: float
    max_step: float


@dataclass
class _Benettin:
    """State of a Benettin run: trajectory point, tangent frame and what has been accumulated.

    ``logsum`` holds the summed ``ln |R_ii|``, ``trace_int`` the integral of
    the Jacobian's trace, ``hist_t`` / ``hist`` the running estimates after
    each interval, ``nfev`` the right-hand-side evaluations and ``stopped``
    why the run ended early (``None``: it did not).
    """

    x: np.ndarray
    t: float
    logsum: np.ndarray
    Y: np.ndarray | None = None
    trace_int: float = 0.0
    hist_t: list = field(default_factory=list)
    hist: list = field(default_factory=list)
    nfev: int = 0
    stopped: str | None = None


def _settle(run: _Benettin, fonly, t_transient: float, ivp: _Integrator, check) -> None:
    """Integrate the trajectory alone over the transient (no tangent vectors), then ask ``check``."""
    sol = solve_ivp(fonly, (run.t, run.t + t_transient), run.x, method=ivp.method, rtol=ivp.rtol, atol=ivp.atol,
                    max_step=ivp.max_step)
    run.nfev += sol.nfev
    if sol.status != 0:
        run.stopped = f"integrator failed during the transient at t = {sol.t[-1]:.6g}: {sol.message}"
    run.x = sol.y[:, -1].copy()
    run.t = float(sol.t[-1])
    if run.stopped is None and check is not None:
        run.stopped = check(run.t, run.x)


def _reorthonormalise(run: _Benettin, aug, t_start: float, t_end: float, dt_reorth: float, ivp: _Integrator,
                      check) -> None:
    """Integrate the augmented system interval by interval, QR-decomposing the tangent frame after each.

    Stops early when the integrator fails, the state stops being finite, the
    tangent vectors collapse or ``check`` gives a reason.
    """
    n, k = run.Y.shape
    nk = n * k
    n_int = max(1, int(math.ceil(t_end / dt_reorth - 1e-9)))
    z = np.empty(n + nk + 1)
    first_step = None
    for i in range(n_int):
        t_next = t_start + min((i + 1) * dt_reorth, t_end)
        z[:n] = run.x
        z[n:n + nk] = run.Y.ravel()
        z[-1] = 0.0
        sol = solve_ivp(aug, (run.t, t_next), z, method=ivp.method, rtol=ivp.rtol, atol=ivp.atol,
                        max_step=ivp.max_step, first_step=first_step)
        run.nfev += sol.nfev
        # carry the step size over to the next interval (saves the initial-step search)
        steps = np.diff(sol.t)
        if steps.size >= 2:
            first_step = float(min(steps[-2], ivp.max_step))
        elif steps.size == 1 and sol.status == 0:
            first_step = float(min(steps[0], ivp.max_step))
        if sol.status != 0 or not np.all(np.isfinite(sol.y[:, -1])):
            reason = check(float(sol.t[-1]), sol.y[:n, -1]) if check is not None else None
            run.stopped = reason or f"integrator failed at t = {sol.t[-1]:.6g}: {sol.message}"
            return
        zf = sol.y[:, -1]
        Q, R = np.linalg.qr(zf[n:n + nk].reshape(n, k))
        d = np.diag(R)
        if np.any(d == 0.0) or not np.all(np.isfinite(d)):
            run.stopped = f"tangent vectors collapsed at t = {t_next:.6g} (reduce dt_reorth)"
            return
        run.logsum += np.log(np.abs(d))
        run.trace_int += zf[-1]
        run.x = zf[:n].copy()
        run.Y = Q * np.where(d < 0, -1.0, 1.0)
        run.t = t_next
        run.hist_t.append(t_next - t_start)
        run.hist.append(run.logsum / (t_next - t_start))
        if check is not None:
            reason = check(run.t, run.x)
            if reason:
                run.stopped = reason
                return


def lyapunov_spectrum_map(g: Callable, jac: Callable, x0, n_iter: int, *, params=None, n_transient: int = 100,
                          reorth_every: int = 1) -> SpectrumResult:
    """Lyapunov spectrum of a map ``x_{i+1} = g(x_i, params)`` with Jacobian ``jac(x, params)``.

    Exponents are per iteration; the "trace mean" is the mean of
    ``ln |det J|`` (the map analogue: it equals the sum of the exponents).
    Checked against Henon (a = 1.4, b = 0.3): 0.4192, -1.6232, sum ln 0.3.
    """
    wall = time.perf_counter()
    x = np.asarray(x0, dtype=float).ravel().copy()
    n = x.size
    for _ in range(int(n_transient)):
        x = np.asarray(g(x, params), dtype=float)
    Y = np.eye(n)
    logsum = np.zeros(n)
    logdet = 0.0
    hist_t, hist = [], []
    for i in range(1, int(n_iter) + 1):
        J = np.asarray(jac(x, params), dtype=float)
        Y = J @ Y
        logdet += math.log(abs(np.linalg.det(J)))
        x = np.asarray(g(x, params), dtype=float)
        if i % reorth_every == 0 or i == n_iter:
            Q, R = np.linalg.qr(Y)
            d = np.diag(R)
            logsum += np.log(np.abs(d))
            Y = Q * np.where(d < 0, -1.0, 1.0)
            hist_t.append(float(i))
            hist.append(logsum / i)
    unsorted = logsum / n_iter
    return SpectrumResult(
        exponents=-np.sort(-unsorted), exponents_unsorted=unsorted, history_t=np.asarray(hist_t),
        history=np.asarray(hist).reshape(-1, n), trace_mean=logdet / n_iter, t_start=0.0, t_final=float(n_iter),
        x_final=x, stopped=None,
        settings=dict(kind="map", n_iter=n_iter, n_transient=n_transient, reorth_every=reorth_every),
        nfev=int(n_iter), elapsed_s=time.perf_counter() - wall)
