"""Lyapunov spectra of the tethered UAV per flight phase and cable density (Tang et al. 2024, Section 3).

Flight phases as model inputs (a stated assumption; the paper gives none)
------------------------------------------------------------------------
Each phase is a vertical-speed reference ``v`` (``+v`` takeoff, ``0`` hover,
``-v`` landing; :class:`logcheck.model.params.PhaseParams`).  The aircraft
starts level at ``start_position_m`` with body vertical speed ``v``; the
collective thrust is::

    U1(t, X) = U1_ff(t) + m k (v - w),   U1_ff(t) = m g - F_cz(P_ref(t)),   P_ref(t) = P0 + (0, 0, v t)

i.e. a feed-forward for the weight and for the cable's vertical force *on
the reference path* (scheduled in time, so the cable's stiffness stays in the
dynamics) and a proportional loop with gain ``k`` on the body vertical
speed ``w``.  ``U2 = U3 = U4 = 0``: the paper's model has no attitude or
horizontal controller, so the aircraft drifts horizontally under the cable's
pull.  Before integrating, the reference path is checked: the rotors must be
able to lift the aircraft plus the hanging cable and the cable must be long
enough, else :class:`~logcheck.errors.ParameterError` names the key.

Two spectrum methods
--------------------
``method="spectrum"``
    The full 12-exponent spectrum, sorted, by the generic Benettin/QR code
    (:func:`logcheck.lyapunov.spectrum.lyapunov_spectrum`) with the analytic
    closed-loop Jacobian, the tolerances and transient of ``[lyapunov]``.
``method="paper"``
    The paper's own procedure as far as the text allows (Section 3.1 and
    Govorukhin's ``lyapunov.m`` it resembles): continuous Gram-Schmidt from
    ``Y0 = I``, re-orthonormalised every 0.5 s up to 100 s, RK45 with ode45's
    default tolerances (rtol 1e-3, atol 1e-6), no transient.

For both, ``per_channel`` holds the exponents of the *unsorted* Gram-Schmidt
columns that started as the unit vectors of x, y, z, phi, theta, psi: the
reading of the paper's Eq. (25) under which its Tables 2-4 (six values of a
twelve-dimensional spectrum, with lambda(x) < lambda(y)) make sense.  It is
labelled as the paper's quantity in every output.

Size: about 330 lines of code; the rest documents the paper's per-channel convention and what was
checked against it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from logcheck.errors import ParameterError

from .dynamics import TetheredUAV
from .params import PHASES, ModelParams
from .cable import catenary, force_scalar

__all__ = ["PhaseSystem", "ModelSpectrum", "phase_spectrum", "spectrum_table", "format_table", "CHANNELS",
           "PER_CHANNEL_LABEL", "table_rows"]

from ..vocabulary import CHANNEL_SYMBOLS as _CHANNEL_SYMBOL  # noqa: E402
from ..vocabulary import CHANNELS  # noqa: E402  (re-exported: the model's per-channel table uses the paper's six)
PER_CHANNEL_LABEL = ("paper's Eq. (25) reading: exponents of the unsorted Gram-Schmidt columns that started as the "
                     "unit vectors of x, y, z, phi, theta, psi (not a per-channel exponent in the usual sense)")
PAPER_METHOD = dict(method="RK45", rtol=1e-3, atol=1e-6, dt_reorth=0.5, t_end=100.0, t_transient=0.0)


class PhaseSystem:
    """The closed-loop ODE of one phase: ``X' = f(t, X) = uav.rhs(t, X, U(t, X))``.

    Parameters
    ----------
    params : ModelParams
    phase : {"takeoff", "hover", "landing"}
    variant : {"consistent", "paper"}
    **switches
        Passed to :class:`~logcheck.model.dynamics.TetheredUAV`.

    Attributes
    ----------
    uav : TetheredUAV
    x0 : ndarray (12,)
        Initial state.
    v_ref, gain : float
        Vertical speed reference (m/s) and loop gain (1/s).
    """

    def __init__(self, params: ModelParams, phase: str, variant: str = "consistent", **switches):
        if phase not in PHASES:
            raise ParameterError(f"phase: unknown phase {phase!r} (known: {', '.join(PHASES)})")
        self.params = params
        self.phase = phase
        self.uav = TetheredUAV(params, variant, **switches)
        ph = params.phase(phase)
        self.v_ref = ph.vertical_speed_m_s
        self.gain = ph.speed_gain_1_s
        self.p0 = np.asarray(ph.start_position_m, dtype=float)
        self.x0 = np.zeros(12)
        self.x0[0:3] = self.p0
        self.x0[8] = self.v_ref
        self._m = self.uav.m
        self._consistent = self.uav.variant == "consistent"
        self._cable_length = params.cable.length_m
        self._ff_h = 0.05
        self._ff_tmax = -1.0
        self._ff_const = None

    # reference path and inputs ---------------------------------------------
    def reference_position(self, t: float) -> np.ndarray:
        """``P_ref(t) = P0 + (0, 0, v t)`` (m)."""
        return self.p0 + np.array([0.0, 0.0, self.v_ref * t])

    def feedforward_thrust_exact(self, t: float) -> float:
        """``U1_ff(t)`` (N) evaluated directly: weight and the variant's vertical cable force on the reference path."""
        return self.uav.hover_thrust(self.reference_position(t))

    def _ff_table(self, t_max: float) -> None:
        # cubic Hermite table of U1_ff on a uniform grid (values and exact slopes)
        h = self._ff_h
        n = int(math.ceil(max(t_max, 1.0) / h)) + 2
        ts = np.arange(n) * h
        vals = np.empty(n)
        slopes = np.empty(n)
        a = self.uav.anchor
        for i, t in enumerate(ts):
            P = self.reference_position(t)
            _, _, Fz, G, _, _ = force_scalar(P[0] - a[0], P[1] - a[1], P[2] - a[2], self.uav.eps, True)
            sv = self.uav._sv
            vals[i] = self._m * self.uav.g - sv * Fz
            slopes[i] = -sv * G[8] * self.v_ref
        self._ff_vals = vals.tolist()
        self._ff_slopes = (slopes * h).tolist()
        self._ff_tmax = ts[-2]

    def feedforward_thrust(self, t: float) -> float:
        """``U1_ff(t)`` (N): weight and the variant's vertical cable force on the reference path.

        A hover needs no table (constant); otherwise the value comes from a cubic
        Hermite table with exact slopes every ``0.05 s`` (relative error < 1e-11,
        tested against :meth:`feedforward_thrust_exact`).
        """
        if self.v_ref == 0.0:
            if self._ff_const is None:
                self._ff_const = self.feedforward_thrust_exact(0.0)
            return self._ff_const
        if t < 0.0:
            return self.feedforward_thrust_exact(t)
        if t > self._ff_tmax:
            self._ff_table(2.0 * t + 10.0)
        x = t / self._ff_h
        i = int(x)
        s = x - i
        s2 = s * s
        s3 = s2 * s
        y = self._ff_vals
        m = self._ff_slopes
        return ((2 * s3 - 3 * s2 + 1) * y[i] + (s3 - 2 * s2 + s) * m[i] + (-2 * s3 + 3 * s2) * y[i + 1]
                + (s3 - s2) * m[i + 1])

    def inputs(self, t: float, X) -> np.ndarray:
        """``U(t, X) = [U1_ff(t) + m k (v - w), 0, 0, 0]``."""
        return np.array([self.feedforward_thrust(t) + self._m * self.gain * (self.v_ref - X[8]), 0.0, 0.0, 0.0])

    # ODE interface (f(t, x, params) for lyapunov_spectrum) --------------------
    def fun(self, t, X, params=None):
        U1 = self.feedforward_thrust(t) + self._m * self.gain * (self.v_ref - X[8])
        return self.uav._eval(X, [U1, 0.0, 0.0, 0.0], False)[0]

    def fun_and_jac(self, t, X, params=None):
        U1 = self.feedforward_thrust(t) + self._m * self.gain * (self.v_ref - X[8])
        f, J = self.uav._eval(X, [U1, 0.0, 0.0, 0.0], True)
        # chain rule through U1's dependence on w: dU1/dw = -m k
        if self._consistent:
            J[8, 8] -= self.gain
        else:
            phi, theta, psi = X[3], X[4], X[5]
            cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                      math.cos(psi), math.sin(psi))
            J[6, 8] -= self.gain * (cf * st * cp + sf * sp)
            J[7, 8] -= self.gain * (cf * st * sp - sf * cp)
            J[8, 8] -= self.gain * (cf * ct)
        return f, J

    def jac(self, t, X, params=None):
        return self.fun_and_jac(t, X, params)[1]

    def check(self, t, X) -> str | None:
        """Ground contact, divergence, or more cable needed than is available."""
        reason = self.uav.check_state(X)
        if reason:
            return f"{reason} at t = {t:.4g} s"
        rel = np.asarray(X[0:3]) - self.uav.anchor
        st = catenary(rel[0], rel[1], rel[2], self.uav.eps)
        if st.tension_n > self.params.max_thrust_n:
            # the anchored catenary's tension grows without bound as the aircraft sinks towards
            # the anchor's height at a horizontal offset (the cable is pulled flat)
            return (f"divergence at t = {t:.4g} s: cable tension {st.tension_n:.4g} N exceeds the rotors' "
                    f"{self.params.max_thrust_n:.4g} N (z = {X[2]:.3g} m, {st.d_m:.3g} m from the anchor)")
        if st.arc_length_m > self._cable_length:
            return (f"cable_length_exceeded at t = {t:.4g} s: the hanging cable needs {st.arc_length_m:.4g} m, "
                    f"cable.length_m = {self._cable_length:g} m")
        return None

    def check_feasible(self, t_end: float) -> None:
        """Raise :class:`ParameterError` if the reference path needs more lift or cable than available."""
        ts = np.linspace(0.0, t_end, 201)
        need = 0.0
        worst = None
        az = float(self.uav.anchor[2])
        for t in ts:
            P = self.reference_position(t)
            if P[2] <= max(az, 0.0):
                raise ParameterError(
                    f"phase.{self.phase}.start_position_m: over {t_end:g} s the reference path reaches "
                    f"z = {P[2]:.4g} m, at or below the anchor / ground (start higher or shorten the run)")
            req = self.uav.required_thrust(P)
            if req > need:
                need, worst = req, P
            rel = P - self.uav.anchor
            st = catenary(rel[0], rel[1], rel[2], self.uav.eps)
            if st.arc_length_m > self._cable_length:
                raise ParameterError(
                    f"cable.length_m: the {self.phase} phase needs {st.arc_length_m:.4g} m of hanging cable at "
                    f"z = {P[2]:.4g} m but only {self._cable_length:g} m is available")
        cap = self.params.max_thrust_n
        if need > cap:
            raise ParameterError(
                f"cable.density_kg_m3: the aircraft cannot lift its cable: at {self.params.density_g_cm3:g} g/cm^3 "
                f"({self.params.cable_weight_per_m:.3g} N/m) the {self.phase} phase needs {need:.4g} N of thrust "
                f"at z = {worst[2]:.4g} m but the rotors give at most {cap:.4g} N "
                f"(4 x rotor.max_thrust_per_rotor_n)")


@dataclass(repr=False)
class ModelSpectrum:
    """The model's Lyapunov spectrum for one phase and cable density.

    Attributes
    ----------
    phase : str
    density_g_cm3 : float
    method : str
        ``"spectrum"`` or ``"paper"``.
    variant : str
    spectrum : ndarray (12,)
        All exponents, sorted, largest first (1/s).
    exponents_unsorted : ndarray (12,)
        In Gram-Schmidt column order (column i started as the unit vector of state i).
    trace_mean : float
        Time average of the closed-loop Jacobian's trace over the same run (1/s);
        equals ``spectrum.sum()`` (Liouville).
    per_channel : dict
        ``{"x", "y", "z", "roll", "pitch", "yaw"}`` -> the paper's Eq. (25)
        quantity (see :data:`PER_CHANNEL_LABEL`).
    history_t, history : ndarray
        Running estimates (column order) at each re-orthonormalisation (the paper's Figs. 8-10).
    parameters : dict
        The parameter set, model variant and switches, and spectrum settings used.
    warnings : list of str
    status : str
        ``"ok"`` or the reason the run stopped early (then the exponents cover ``[0, t_final]``).
    t_final : float
    elapsed_s : float
    """

    phase: str
    density_g_cm3: float
    method: str
    variant: str
    spectrum: np.ndarray
    exponents_unsorted: np.ndarray
    trace_mean: float
    per_channel: dict
    history_t: np.ndarray
    history: np.ndarray
    parameters: dict
    warnings: list = field(default_factory=list)
    status: str = "ok"
    t_final: float = 0.0
    elapsed_s: float = 0.0

    def to_dict(self, history: bool = False, parameters: bool = True) -> dict[str, Any]:
        """JSON-able dict (the ``logcheck model --json`` result layout, plus extras)."""
        d = {
            "phase": self.phase,
            "density_g_cm3": self.density_g_cm3,
            "spectrum": self.spectrum.tolist(),
            "trace_mean": self.trace_mean,
            "per_channel": dict(self.per_channel),
            "per_channel_definition": PER_CHANNEL_LABEL,
            "method": self.method,
            "variant": self.variant,
            "exponents_unsorted": self.exponents_unsorted.tolist(),
            "status": self.status,
            "t_final": self.t_final,
            "warnings": list(self.warnings),
        }
        if parameters:
            d["parameters"] = self.parameters
        if history:
            d["history_t"] = self.history_t.tolist()
            d["history"] = self.history.tolist()
        return d

    def __repr__(self) -> str:
        from .._textsafe import brief

        return (f"<ModelSpectrum {self.phase} at {self.density_g_cm3:g} g/cm^3 ({self.method}, {self.variant}): "
                f"{brief(self.spectrum)} 1/s; {self.status}>")


def phase_spectrum(
    params: ModelParams,
    phase: str,
    density_g_cm3: float | None = None,
    method: str = "spectrum",
    *,
    variant: str = "consistent",
    switches: dict | None = None,
    t_end: float | None = None,
    dt_reorth: float | None = None,
    t_transient: float | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    integrator: str | None = None,
    jacobian: str = "analytic",
) -> ModelSpectrum:
    """Lyapunov spectrum of the tethered UAV in one flight phase.

    Parameters
    ----------
    params : ModelParams
    phase : {"takeoff", "hover", "landing"}
    density_g_cm3 : float, optional
        Cable density (g/cm^3); default the parameter set's.
    method : {"spectrum", "paper"}
        See the module docstring.  Explicit keyword arguments override the
        method's settings.
    variant : {"consistent", "paper"}
        Model variant (:class:`~logcheck.model.dynamics.TetheredUAV`).
    switches : dict, optional
        Model switches (``vertical_cable_sign``, ``horizontal_cable_sign``, ...).
    t_end, dt_reorth, t_transient, rtol, atol, integrator
        Overrides of the spectrum settings (s, s, s, -, -, solve_ivp method).
    jacobian : {"analytic", "fd"}
        ``"fd"`` uses finite differences (the benchmark's baseline).

    Returns
    -------
    ModelSpectrum

    Raises
    ------
    ParameterError
        Unknown phase or method, or a parameter set under which the aircraft
        cannot lift its cable (or the cable is too short) on the phase's path.
    """
    from logcheck.lyapunov.spectrum import lyapunov_spectrum

    if method not in ("spectrum", "paper"):
        raise ParameterError(f"method: unknown spectrum method {method!r} (known: spectrum, paper)")
    if jacobian not in ("analytic", "fd"):
        raise ParameterError(f"jacobian: expected 'analytic' or 'fd', got {jacobian!r}")
    if density_g_cm3 is not None:
        params = params.with_density(density_g_cm3)
    ly = params.lyapunov
    if method == "paper":
        cfg = dict(PAPER_METHOD)
    else:
        cfg = dict(method=ly.method, rtol=ly.rtol, atol=ly.atol, dt_reorth=ly.dt_reorth_s, t_end=ly.t_end_s,
                   t_transient=ly.t_transient_s)
    for key, val in (("t_end", t_end), ("dt_reorth", dt_reorth), ("t_transient", t_transient), ("rtol", rtol),
                     ("atol", atol), ("method", integrator)):
        if val is not None:
            cfg[key] = val
    system = PhaseSystem(params, phase, variant, **(switches or {}))
    system.check_feasible(cfg["t_transient"] + cfg["t_end"])
    if jacobian == "analytic":
        kw = dict(jac=system.jac, fun_and_jac=system.fun_and_jac)
    else:
        kw = dict(jac="fd")
    res = lyapunov_spectrum(system.fun, system.x0, cfg["t_end"], dt_reorth=cfg["dt_reorth"],
                            t_transient=cfg["t_transient"], rtol=cfg["rtol"], atol=cfg["atol"],
                            method=cfg["method"], check=system.check, **kw)
    warnings = list(params.warnings)
    status = "ok"
    if res.stopped:
        status = res.stopped
        warnings.append(f"{phase} at {params.density_g_cm3:g} g/cm^3: run stopped early ({res.stopped}); "
                        f"exponents cover {res.t_final - res.t_start:.4g} s")
    unsorted = res.exponents_unsorted
    per_channel = {ch: float(unsorted[i]) for i, ch in enumerate(CHANNELS)}
    parameters = {
        "parameter_set": params.to_dict(),
        "model": system.uav.describe(),
        "phase_input": {"vertical_speed_m_s": system.v_ref, "speed_gain_1_s": system.gain,
                        "start_position_m": system.p0.tolist(),
                        "thrust": "U1 = m g - F_cz(P_ref(t)) + m k (v_ref - w); U2 = U3 = U4 = 0"},
        "spectrum_method": method,
        "spectrum_settings": {**res.settings, "jacobian": jacobian},
    }
    return ModelSpectrum(
        phase=phase, density_g_cm3=params.density_g_cm3, method=method, variant=variant,
        spectrum=res.exponents, exponents_unsorted=unsorted, trace_mean=res.trace_mean, per_channel=per_channel,
        history_t=res.history_t, history=res.history, parameters=parameters, warnings=warnings, status=status,
        t_final=res.t_final, elapsed_s=res.elapsed_s)


def _one(args):
    params, phase, dens, method, kw = args
    return phase_spectrum(params, phase, dens, method, **kw)


def spectrum_table(params: ModelParams, phases: Iterable[str] = PHASES, densities: Iterable[float] | None = None,
                   method: str = "spectrum", *, jobs: int = 1, **kwargs) -> list[ModelSpectrum]:
    """:func:`phase_spectrum` over phases x densities (phase-major order).

    Parameters
    ----------
    densities : iterable of float, optional
        g/cm^3; default ``params.lyapunov.densities_g_cm3``.  The first is the
        baseline of the percentage changes in :func:`format_table`.
    jobs : int
        Worker processes (1 = serial).  Results do not depend on ``jobs``.
    **kwargs
        Passed to :func:`phase_spectrum`.
    """
    phases = list(phases)
    dens = list(params.lyapunov.densities_g_cm3 if densities is None else densities)
    if not dens:
        raise ParameterError("density: at least one density is needed")
    for ph in phases:
        if ph not in PHASES:
            raise ParameterError(f"phase: unknown phase {ph!r} (known: {', '.join(PHASES)}, all)")
    # validate densities and feasibility up front so that errors are immediate and serial
    tasks = [(params, ph, params.with_density(d).density_g_cm3, method, kwargs) for ph in phases for d in dens]
    jobs = max(1, min(int(jobs), len(tasks), os.cpu_count() or 1))
    if jobs == 1:
        return [_one(t) for t in tasks]
    import multiprocessing as mp

    from logcheck._parallel import process_pool

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with process_pool(jobs, mp_context=ctx) as ex:
        return list(ex.map(_one, tasks))


#: Exponents at most this large in magnitude (1/s) are numerical zeros (e.g. the yaw column,
#: 1e-11...1e-7): no percentage change is computed against them, because its size would only
#: measure integration noise.  The comparison of cables (``logcheck.compare``) uses the same floor.
ZERO_EXPONENT_1_S = 1e-6


def _pct(base: float, val: float) -> float | None:
    if not (math.isfinite(base) and math.isfinite(val)) or abs(base) <= ZERO_EXPONENT_1_S:
        return None
    return 100.0 * (val - base) / abs(base)


def table_rows(results: list[ModelSpectrum]) -> list[dict]:
    """Per phase: the Tables 2-4 numbers (values, % change vs the first density, overall sum).

    Returns a list of ``{"phase", "densities", "rows": {channel: [{"value", "pct"}...]},
    "overall_pct": [...], "overall_signed_pct": [...], "spectrum_sum": [...], "trace_mean": [...]}``.
    ``overall_pct`` is the paper's "overall stability" change as its text defines it
    (Section 3.3.1: the sum over the six channels of the magnitude of the
    percentage change); ``overall_signed_pct`` is the signed sum, which is what
    reproduces the paper's printed totals (e.g. Table 2 at 1.38 g/cm^3:
    10.56 + 9.84 + 13.14 + 0 - 0.53 - 0.54 = 32.47 %).  Channels whose baseline
    exponent is a numerical zero (``|lambda| <= ZERO_EXPONENT_1_S``) get no
    percentage and do not enter either sum (the paper's totals include such
    changes of values near 1e-8).
    """
    out = []
    phases = []
    for r in results:
        if r.phase not in phases:
            phases.append(r.phase)
    for ph in phases:
        rs = [r for r in results if r.phase == ph]
        rows = {}
        overall = [0.0] * len(rs)
        signed = [0.0] * len(rs)
        for ch in CHANNELS:
            base = rs[0].per_channel[ch]
            cells = []
            for j, r in enumerate(rs):
                pct = None if j == 0 else _pct(base, r.per_channel[ch])
                if pct is not None:
                    overall[j] += abs(pct)
                    signed[j] += pct
                cells.append({"value": r.per_channel[ch], "pct": pct})
            rows[ch] = cells
        out.append({"phase": ph, "densities": [r.density_g_cm3 for r in rs], "rows": rows,
                    "overall_pct": [None] + overall[1:], "overall_signed_pct": [None] + signed[1:],
                    "spectrum_sum": [float(np.sum(r.spectrum)) for r in rs],
                    "trace_mean": [r.trace_mean for r in rs], "status": [r.status for r in rs],
                    "max_exponent": [float(r.spectrum[0]) for r in rs]})
    return out


def _fmt_val(v: float) -> str:
    if not math.isfinite(v):
        return "nan"
    if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e4):
        return f"{v:.3g}"
    return f"{v:.5f}"


def _fmt_pct(p: float | None, base: float | None = None) -> str:
    if p is None:
        if base is not None and math.isfinite(base) and abs(base) <= ZERO_EXPONENT_1_S:
            return " (n/a: baseline ~0)"
        return ""
    if abs(p) < 0.005:
        return " (─)"
    return f" ({'↑' if p > 0 else '↓'} {abs(p):.2f}%)"


def format_table(results: list[ModelSpectrum], title: str | None = None) -> str:
    """The paper's Tables 2-4 layout, one table per phase, as text.

    Values are the per-channel (Eq. (25) reading) exponents; parentheses give
    the percentage change from the first density (↑ increase, ↓ decrease,
    ─ unchanged to 0.005%), and the last rows the paper's "overall stability"
    change (sum of magnitudes as the text defines it, and the signed sum that
    reproduces the paper's totals), the largest exponent of the sorted spectrum
    and its sum vs the trace mean.
    """
    lines = []
    if title:
        lines.append(title)
    for tab in table_rows(results):
        dens = tab["densities"]
        hdr = ["Parameter"] + [f"ρ = {d:g}" for d in dens]
        body = []
        for ch in CHANNELS:
            body.append([_CHANNEL_SYMBOL[ch]] + [_fmt_val(c["value"]) + _fmt_pct(c["pct"], tab["rows"][ch][0]["value"] if k else None)
                                         for k, c in enumerate(tab["rows"][ch])])
        body.append(["overall Σ|Δ%|"] + ["(baseline)"] + [f"{o:.2f}%" for o in tab["overall_pct"][1:]])
        body.append(["overall ΣΔ%"] + ["(baseline)"] + [f"{o:+.2f}%" for o in tab["overall_signed_pct"][1:]])
        body.append(["λ1 (sorted)"] + [_fmt_val(v) for v in tab["max_exponent"]])
        body.append(["Σλ / tr J"] + [f"{s:.4g} / {t:.4g}" for s, t in zip(tab["spectrum_sum"], tab["trace_mean"])])
        widths = [max(len(r[i]) for r in [hdr] + body) for i in range(len(hdr))]
        lines.append("")
        lines.append(f"{tab['phase']} (cable density in g/cm^3)")
        lines.append("  ".join(h.ljust(w) for h, w in zip(hdr, widths)))
        lines.append("  ".join("-" * w for w in widths))
        for r in body:
            lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths)))
        bad = [f"ρ = {d:g}: {s}" for d, s in zip(dens, tab["status"]) if s != "ok"]
        for b in bad:
            lines.append(f"  note: {b}")
    lines.append("")
    lines.append("λ(·): " + PER_CHANNEL_LABEL + "; 1/s.")
    return "\n".join(lines)
