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

__all__ = ["Flow", "DOZEN", "DOZEN_TRUTH", "sample", "add_noise", "benettin_truth", "benettin_truth_ensemble",
           "dysts_flows", "lozi"]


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
#: :func:`benettin_truth_ensemble` (256 trajectories of 200 periods; Thomas: stopped by the 240 s
#: cap), as cached in ``benchmarks/data/catalogue_truths.json``; relative standard errors 0.1-0.7 %
#: except Shimizu-Morioka (3.1 %).  Cross-checks: Lorenz 0.9056 and Rossler 0.0714 (Sprott 2003),
#: Chen 2.027 (Li et al. 2005) agree within two standard errors.
DOZEN_TRUTH: dict[str, tuple[float, float]] = {
    "Lorenz": (0.90572, 0.0014),
    "Rossler": (0.071558, 0.00054),
    "Chen": (2.0248, 0.0038),
    "Halvorsen": (0.6795, 0.0023),
    "Rucklidge": (0.19193, 0.00038),
    "SprottB": (0.20971, 0.00023),
    "SprottS": (0.18848, 0.00064),
    "GenesioTesi": (0.10201, 0.00045),
    "Arneodo": (0.20259, 0.0011),
    "ShimizuMorioka": (0.035296, 0.0011),
    "Thomas": (0.49329, 0.0014),
    "Duffing": (0.128, 0.00092),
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


def _batch_field(flow: Flow, n: int):
    """``F(t, X) -> (K, n)``: the vector field at time ``t`` at the ``K`` states in the rows of ``X``, or None.

    The flows' right-hand sides are written for one state; most also accept a batch, but in one
    of two layouts (rows or columns).  Each layout is tried on five random states against the
    one-state evaluation, and the first that agrees to 1e-12 (relative) is used.
    """
    rng = np.random.default_rng(0)
    X = np.asarray(flow.ic, float)[None, :] * (1.0 + 0.1 * rng.standard_normal((5, n))) + 0.01 * rng.standard_normal((5, n))
    try:
        ref = np.array([np.asarray(flow.rhs(0.3, x), dtype=float) for x in X])
    except Exception:
        return None
    for layout in ("rows", "columns"):
        def field_(t, Y, _layout=layout):
            comps = _raw_rhs(flow, t, Y if _layout == "rows" else Y.T)
            return np.stack(np.broadcast_arrays(*comps, np.empty(Y.shape[0])), axis=1)[:, :n]
        try:
            with np.errstate(all="ignore"):
                out = field_(0.3, X)
        except Exception:
            continue
        if out.shape == (5, n) and np.allclose(out, ref, rtol=1e-12, atol=1e-12 * (1.0 + np.abs(ref).max())):
            return field_
    return None


def _raw_rhs(flow: Flow, t, Y) -> list:
    """The components of ``flow``'s right-hand side at a batch of states, as returned (a component
    that does not depend on the state, e.g. a constant phase velocity, may come back as a scalar)."""
    rhs = getattr(flow.rhs, "_batch_rhs", None)
    out = rhs(t, Y) if rhs is not None else flow.rhs(t, Y)
    return [np.asarray(c, dtype=float) for c in out]


def benettin_truth_ensemble(flow: Flow, *, n_traj: int = 256, periods: float = 200.0, transient_periods: float = 30.0,
                            steps_per_period: int = 200, seed: int = 0, max_seconds: float | None = None,
                            start: str = "perturbed", start_transient_periods: float = 50.0) -> dict | None:
    """Largest exponent of ``flow`` from ``n_traj`` independent Benettin runs integrated together.

    Each trajectory carries one tangent vector; states and tangents are advanced together by a
    classical fourth-order Runge-Kutta step of ``period / steps_per_period``, the tangent by the
    variational equation with the Jacobian-vector product taken by central differences
    (``(F(x + e v) - F(x - e v)) / 2e``, ``e`` relative to the state's size), and the tangent is
    renormalised once per period.  The trajectories start at the flow's initial condition
    perturbed by 1e-3 of its size (``start="perturbed"``, the default).  Where another attractor
    coexists near the initial condition, part of that cloud settles there: Liu-Chen and
    Pan-Xu-Zhou have a regular attractor beside the chaotic one, 10-30 % of the trajectories had
    exponents near 0 (measured 2026-12-18), and their truths (0.097 and 0.47) fall between the
    attractors'.  ``start="trajectory"`` starts them instead at ``n_traj`` successive period ends
    of one trajectory from the initial condition after ``start_transient_periods`` periods (as
    :func:`sample` starts the series the estimator sees), each perturbed by 1e-6 of the
    attractor's size (unperturbed they would be one trajectory shifted in time): every one then
    lies where that series lies.  Liu-Chen gives 0.159 that way, as one DOP853 trajectory does.
    It is not the default because it fails the other way on transient chaos: from Coullet's
    initial condition the motion is chaotic for about 150 periods (finite-time exponents 0.14-0.17
    per 50 periods) and then settles (0.006-0.018), so 256 start states spread over 256 periods
    gave 0.046 where 64 (over 64 periods) gave 0.12.  For such a flow no single number is the
    truth of a long series: its catalogue truth (0.104) mixes the two regimes.
    Either way the trajectories are decorrelated by ``transient_periods`` periods before the
    averaging starts.  The exponent is the mean over trajectories of each one's average log
    growth rate; its standard error is the trajectories' standard deviation
    over ``sqrt(n_traj)``, and, as a check that the trajectories are independent, also the
    batch-means error of the pooled run (20 batches in time); the larger is reported.

    The fixed step is checked: over three periods from the same states (short enough that the
    two integrations follow the same paths), the mean growth rate with half the step must be
    within a third of the reported standard error of the full step's (``step_check``);
    otherwise the step is halved and the run repeated (at most twice), as it is when the
    transient leaves the finite numbers.  Returns None when the right-hand side cannot take a
    batch of states (see :func:`_batch_field`) or the integration still leaves the finite numbers.

    Checked against :func:`benettin_truth` (one DOP853 trajectory, 1,000 periods) on the
    catalogue: see ``benchmarks/bench_catalogue.py --truths-only --truth-method ensemble``.
    """
    import time

    n = len(flow.ic)
    F = _batch_field(flow, n)
    if F is None:
        return None
    wall = time.perf_counter()
    P = float(flow.period)
    rng = np.random.default_rng(seed)
    ic = np.asarray(flow.ic, float)
    scale0 = float(np.abs(ic).max()) or 1.0

    def run(X, V, n_periods, spp, record):
        # whole periods from t = 0, so a periodically forced flow sees its forcing in phase
        h = P / spp
        logs = np.zeros((X.shape[0], int(n_periods)))
        for k in range(int(n_periods)):
            for i in range(spp):
                X, V = _rk4_tangent(F, k * P + i * h, X, V, h)
            nv = np.sqrt(np.einsum("ij,ij->i", V, V))
            if not (np.all(np.isfinite(X)) and np.all(np.isfinite(nv)) and np.all(nv > 0)):
                return None
            logs[:, k] = np.log(nv)
            V = V / nv[:, None]
            if max_seconds is not None and time.perf_counter() - wall > max_seconds:
                return X, V, logs[:, : k + 1] if record else None, "stopped"
        return X, V, logs if record else None, None

    if start not in ("trajectory", "perturbed"):
        raise ValueError(f"start must be 'trajectory' or 'perturbed', got {start!r}")
    X_pert = ic[None, :] + 1e-3 * scale0 * rng.standard_normal((int(n_traj), n))
    V = rng.standard_normal((int(n_traj), n))
    V /= np.sqrt(np.einsum("ij,ij->i", V, V))[:, None]
    spp = int(steps_per_period)

    def on_trajectory(spp):
        """States at ``n_traj`` successive period ends of the trajectory from the initial condition (or None)."""
        x, v = ic[None, :].copy(), np.ones((1, n)) / math.sqrt(n)
        with np.errstate(all="ignore"):
            got = run(x, v, start_transient_periods, spp, record=False)
            if got is None:
                return None
            x, v = got[0], got[1]
            states = np.empty((int(n_traj), n))
            for i in range(int(n_traj)):
                got = run(x, v, 1, spp, record=False)
                if got is None:
                    return None
                x, v = got[0], got[1]
                states[i] = x[0]
        # successive period ends of one trajectory are that trajectory shifted in time, and the same
        # steps would keep them so: a perturbation of 1e-6 of the attractor's size lets the chaos
        # decorrelate them during the transient, and keeps them in the attractor's basin
        size = float(np.abs(states).max()) or 1.0
        return states + 1e-6 * size * rng.standard_normal(states.shape)

    for attempt in range(3):
        X = X_pert if start == "perturbed" else on_trajectory(spp)
        if X is None:
            if attempt == 2:
                return None
            spp *= 2
            continue
        with np.errstate(all="ignore"):
            out = run(X, V, transient_periods, spp, record=False)
        if out is None:  # the step is too long for this flow: a trajectory left the finite numbers
            if attempt == 2:
                return None
            spp *= 2
            continue
        Xt, Vt = out[0], out[1]
        # over a few periods the two steps still follow the same trajectories, so the difference
        # of their growth rates is the step's bias, not the chaos of diverging paths
        short = 3
        a = run(Xt, Vt, short, spp, record=True)
        b = run(Xt, Vt, short, 2 * spp, record=True)
        if a is None or b is None:
            return None
        la = a[2].sum(axis=1) / (short * P)
        lb = b[2].sum(axis=1) / (short * P)
        diff = float(np.mean(la - lb))
        diff_se = float(np.std(la - lb, ddof=1) / math.sqrt(la.size))
        main = run(Xt, Vt, periods, spp, record=True)
        if main is None:
            return None
        logs, stopped = main[2], main[3]
        T = logs.shape[1] * P
        per_traj = logs.sum(axis=1) / T
        lam = float(per_traj.mean())
        se_traj = float(per_traj.std(ddof=1) / math.sqrt(per_traj.size))
        pooled = logs.mean(axis=0)
        nb = 20
        se_batch = math.nan
        if pooled.size >= 2 * nb:
            idx = np.linspace(0, pooled.size, nb + 1).round().astype(int)
            bm = np.array([pooled[i:j].sum() / ((j - i) * P) for i, j in zip(idx[:-1], idx[1:])])
            se_batch = float(bm.std(ddof=1) / math.sqrt(nb))
        se = float(np.nanmax([se_traj, se_batch]))
        if abs(diff) <= se / 3 or attempt == 2:
            break
        spp *= 2
    return {"lambda": lam, "stderr": se, "rel_stderr": abs(se / lam) if lam else math.nan, "periods": periods,
            "n_traj": int(n_traj), "t_total": float(T * n_traj), "stopped": stopped,
            "elapsed_s": time.perf_counter() - wall, "jacobian": "finite-difference JVP",
            "method": f"benettin ensemble RK4 ({spp} steps per period)"
                      + (", started on the trajectory" if start == "trajectory" else ""),
            "start": start, "se_trajectories": se_traj,
            "se_batches": se_batch, "step_check": {"half_step_minus_step": -diff, "its_se": diff_se}}


def _rk4_tangent(F, t, X, V, h):
    """One RK4 step of ``x' = F(t, x)`` and its tangent ``v' = DF(t, x) v`` (central-difference JVP)."""
    def jvp(tt, Y, W):
        e = 1e-6 * (1.0 + np.abs(Y).max(axis=1, keepdims=True))
        return (F(tt, Y + e * W) - F(tt, Y - e * W)) / (2.0 * e)

    th = t + 0.5 * h
    k1 = F(t, X)
    q1 = jvp(t, X, V)
    X2, V2 = X + 0.5 * h * k1, V + 0.5 * h * q1
    k2 = F(th, X2)
    q2 = jvp(th, X2, V2)
    X3, V3 = X + 0.5 * h * k2, V + 0.5 * h * q2
    k3 = F(th, X3)
    q3 = jvp(th, X3, V3)
    X4, V4 = X + h * k3, V + h * q3
    k4 = F(t + h, X4)
    q4 = jvp(t + h, X4, V4)
    return X + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), V + h / 6.0 * (q1 + 2 * q2 + 2 * q3 + q4)


def _dysts_jacobian(s, ic):
    """The analytic Jacobian ``jac(t, x)`` of a dysts system, or None where it has none (or a broken one)."""
    try:
        J = np.asarray(s.jac(ic, 0.0), dtype=float)
    except Exception:  # dysts raises NotImplementedError or fails inside _jac for systems without one
        return None
    if J.shape != (ic.size, ic.size) or not np.all(np.isfinite(J)):
        return None

    def jac(t, x, _s=s):
        return np.asarray(_s.jac(np.asarray(x), t), dtype=float)

    return jac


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

    # a stand-in registered by an earlier call has no __spec__, which makes find_spec raise
    if "gluonts" not in sys.modules and importlib.util.find_spec("gluonts") is None:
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

        rhs._batch_rhs = (lambda t, X, _s=s: _s.rhs(np.asarray(X), t))  # components as dysts returns them

        out[name] = Flow(name, rhs, tuple(ic), float(m["period"]), dict(s.params), _dysts_jacobian(s, ic))
    return out
