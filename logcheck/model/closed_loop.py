"""The closed loop as one autonomous ODE: tethered airframe plus the ArduCopter-like cascade, and its spectrum.

What the simulator flies (:mod:`logcheck.sim.run`) is the tethered
model of :mod:`logcheck.model.dynamics` under the cascade of
:mod:`logcheck.model.controller`, sampled at 100 Hz with a zero-order hold.
With sensor noise and gusts off and the estimate equal to the true state,
that loop is a deterministic dynamical system; this module writes it as one
ODE ``z' = F(z)`` over the closed-loop state

``z = [x y z phi theta psi u v w p q r | i_vx i_vy i_az i_p i_q i_r | f_az f_vx f_vy f_p f_q]``

(23 states: the rigid body, the six integrators of the cascade and five
filter states) and hands it to the generic Benettin/QR code
(:func:`logcheck.lyapunov.spectrum.lyapunov_spectrum`).  The result is the
Lyapunov spectrum of the aircraft *with its autopilot*, the quantity a
flight log measures, as opposed to the open-loop spectrum of
:mod:`logcheck.model.spectra` (fixed input law, no attitude control).

Continuous-time re-expression of the discrete controller
--------------------------------------------------------
* integrators: ``i' = k_i e`` (the controller's ``i += k_i e dt``), held when at
  their limit and pushed further out (the clamp);
* the 20 Hz first-order low-pass on the measured vertical acceleration
  (``az_f += a (az - az_f)``, pole ``2 pi f_c``) applied to ``d vz / dt`` is the
  filtered derivative ``az_f = w_c (vz - f_az)`` with ``f_az' = w_c (vz - f_az)``;
* the rate loop's D term on the measured rate (filtered difference of ``-p``)
  is ``d_p = -w_d (p - f_p)``, ``f_p' = w_d (p - f_p)``; likewise ``q``;
* the velocity loop's D term (an unfiltered difference over one controller
  period ``T``) is the derivative filtered at ``1/T``:
  ``dvx = (vx - f_vx) / T``, ``f_vx' = (vx - f_vx) / T``;
* every limit of the cascade (velocity, acceleration, lean angle, rate and
  thrust limits) is kept; the motor mixer is modelled by the collective
  clip only: the run stops (``status``) if a rotor would leave
  ``[f_idle, f_max]``, where the mixer's priorities would start to act;
* the sample-and-hold of the 100 Hz loop is not modelled (a delay of half a
  period, 5 ms: it shifts the fastest exponents, ~ -100 1/s, by a few per
  cent and the slow ones, the ones a log can measure, by far less;
  checked against the discrete loop in ``tests/test_closed_loop.py``).

Phases
------
``hover``: hold the phase's position (altitude loop closed).  ``takeoff``
and ``landing``: hold the horizontal position and climb/descend at the
phase's vertical speed with the altitude loop open (climb-rate control, as
ArduCopter's LAND does); the trajectory is then not a fixed point and one
exponent belongs to the direction along it (about 0).  The phase inputs come
from the parameter set's ``[phase.*]`` tables (start position, vertical
speed), as for the open-loop spectrum; ``position_m`` and
``vertical_speed_m_s`` override them, ``wind_m_s`` adds a steady wind
(quadratic drag as in the simulator).

Validation (``tests/test_closed_loop.py``)
------------------------------------------
* the analytic-plus-finite-difference Jacobian agrees with a central
  difference of the whole right-hand side to 1e-5 relative;
* at the hover trim ``F(z*) = 0`` to 1e-9, with thrust = weight + the
  cable's pull (the controller's integrator learns it);
* in hover the Benettin spectrum equals the sorted real parts of the
  Jacobian's eigenvalues at the trim (a fixed point: Lyapunov exponents are
  the real parts of the eigenvalues): the slowest five to 1e-3 1/s after 10 s, all to 0.1 1/s (complex
  pairs split by an oscillation that decays as 1/T);
* the sum of the exponents equals the time-averaged trace (Liouville);
* the simulator's own discrete loop (:class:`~logcheck.model.controller.CascadeController`, the mixer and
  one RK4 step per 10 ms, noise off), linearised by finite differences at its converged hover, has the same
  poles: the slowest ten (-0.125 .. -0.98 1/s) within 0.003 1/s, the faster ones within 8 % (the
  sample-and-hold).

Size: about 330 lines of code; the rest is the derivation of the continuous-time controller and the
validation record.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from logcheck.errors import ParameterError

__all__ = ["CLOSED_LOOP_STATES", "ClosedLoopSystem", "ClosedLoopSpectrum", "closed_loop_spectrum",
           "closed_loop_table", "ordered_eigenbasis"]

CLOSED_LOOP_STATES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
                      "i_vx", "i_vy", "i_az", "i_p", "i_q", "i_r", "f_az", "f_vx", "f_vy", "f_p", "f_q")
N_STATE = len(CLOSED_LOOP_STATES)
#: Default Benettin settings of the closed loop (s): the fastest exponents are ~ -100 1/s, so the tangent
#: columns are re-orthonormalised every 50 ms (a factor e^-5 at most between two QR steps).
DEFAULTS = dict(t_end=20.0, dt_reorth=0.05, t_transient=None, rtol=1e-5, atol=1e-8, method="DOP853")


def _clip(v, lo, hi):
    return np.minimum(np.maximum(v, lo), hi)


class ClosedLoopSystem:
    """The closed loop of one phase as ``z' = F(z)`` (see the module docstring).

    Parameters
    ----------
    params : ModelParams
    phase : {"takeoff", "hover", "landing"}
    gains : ControllerGains, optional
        Default: the simulator's defaults.
    variant : {"consistent", "paper"}
    position_m : sequence of 3 floats, optional
        Reference position in the model's ground frame (x north, y west, z up; m).
    vertical_speed_m_s : float, optional
        Climb (+) / descent (-) rate of takeoff / landing.
    wind_m_s : sequence of 3 floats, optional
        Steady wind in the model's ground frame (m/s); drag area and air density from ``drag``.
    drag : (float, float)
        ``(air density kg/m^3, drag area m^2)`` (the simulator's defaults).
    rate_hz : float
        Controller rate; only its period enters (the velocity D-term filter).
    """

    def __init__(self, params, phase: str, gains=None, variant: str = "consistent", position_m=None,
                 vertical_speed_m_s: float | None = None, wind_m_s=None, drag=(1.225, 0.05), rate_hz: float = 100.0):
        from .controller import ControllerGains
        from .dynamics import TetheredUAV
        from .params import PHASES
        from .controller import airframe_from_params

        if phase not in PHASES:
            raise ParameterError(f"phase: unknown phase {phase!r} (known: {', '.join(PHASES)})")
        self.params = params
        self.phase = phase
        self.uav = TetheredUAV(params, variant=variant)
        self.af = airframe_from_params(params, variant)
        self.k = gains or ControllerGains()
        ph = params.phase(phase)
        pos = ph.start_position_m if position_m is None else position_m
        self.ref = np.asarray(pos, dtype=float).reshape(3)
        self.v_ref = float(ph.vertical_speed_m_s if vertical_speed_m_s is None else vertical_speed_m_s)
        if phase == "hover":
            self.v_ref = 0.0
        self.hold_altitude = phase == "hover"
        self.wind = np.zeros(3) if wind_m_s is None else np.asarray(wind_m_s, dtype=float).reshape(3)
        self.kd = 0.5 * float(drag[0]) * float(drag[1])
        self.T = 1.0 / float(rate_hz)
        self.w_az = 2.0 * math.pi * self.k.accel_filter_hz
        self.w_d = 2.0 * math.pi * self.k.dterm_filter_hz
        self.psi_ref = 0.0
        self.n = N_STATE

    # ------------------------------------------------------------------ the controller, vectorised
    def _control(self, Z):
        """Controller outputs, controller-state derivatives and drag for states ``Z`` (23,) or (23, m).

        Returns ``(U (4, ...), cdot (11, ...), drag_body_accel (3, ...), vg (3, ...))``.
        """
        k, af = self.k, self.af
        g = af.g
        x, y, zz, phi, th, psi, u, v, w, p, q, r = Z[:12]
        i_vx, i_vy, i_az, i_p, i_q, i_r, f_az, f_vx, f_vy, f_p, f_q = Z[12:23]
        cf, sf = np.cos(phi), np.sin(phi)
        ct, st = np.cos(th), np.sin(th)
        cp, sp = np.cos(psi), np.sin(psi)
        R00 = ct * cp; R01 = sf * st * cp - cf * sp; R02 = cf * st * cp + sf * sp  # noqa: E702
        R10 = ct * sp; R11 = sf * st * sp + cf * cp; R12 = cf * st * sp - sf * cp  # noqa: E702
        R20 = -st; R21 = sf * ct; R22 = cf * ct  # noqa: E702
        vgx = R00 * u + R01 * v + R02 * w
        vgy = R10 * u + R11 * v + R12 * w
        vgz = R20 * u + R21 * v + R22 * w
        # horizontal position -> velocity -> acceleration
        vx_t = k.pos_xy_p * (self.ref[0] - x)
        vy_t = k.pos_xy_p * (self.ref[1] - y)
        vn = np.hypot(vx_t, vy_t)
        s = np.where(vn > k.vel_xy_max, k.vel_xy_max / np.maximum(vn, 1e-300), 1.0)
        vx_t = vx_t * s
        vy_t = vy_t * s
        ex, ey = vx_t - vgx, vy_t - vgy
        dvx = (vgx - f_vx) / self.T
        dvy = (vgy - f_vy) / self.T
        ax_t = k.vel_xy_p * ex + i_vx - k.vel_xy_d * dvx
        ay_t = k.vel_xy_p * ey + i_vy - k.vel_xy_d * dvy
        an = np.hypot(ax_t, ay_t)
        amax = min(k.accel_xy_max, g * math.tan(k.angle_max))
        s = np.where(an > amax, amax / np.maximum(an, 1e-300), 1.0)
        ax_t = ax_t * s
        ay_t = ay_t * s
        a_fwd = ax_t * cp + ay_t * sp
        a_left = -ax_t * sp + ay_t * cp
        theta_t = _clip(np.arctan2(a_fwd, g), -k.angle_max, k.angle_max)
        phi_t = _clip(np.arctan2(-a_left * np.cos(theta_t), g), -k.angle_max, k.angle_max)
        # vertical
        if self.hold_altitude:
            vz_t = k.pos_z_p * (self.ref[2] - zz)
        else:
            vz_t = self.v_ref + 0.0 * zz
        vz_t = _clip(vz_t, -k.descent_max, k.climb_max)
        az_t = k.vel_z_p * (vz_t - vgz)
        az_f = self.w_az * (vgz - f_az)
        eaz = az_t - az_f
        tilt = np.maximum(cf * ct, 0.5)
        thrust = _clip(af.mass_kg * (g + az_t + k.accel_z_p * eaz + i_az) / tilt, 0.0, af.thrust_max_n)
        # angle -> rate targets
        e_psi = (self.psi_ref - psi + math.pi) % (2.0 * math.pi) - math.pi
        dphi = k.ang_rp_p * (phi_t - phi)
        dtheta = k.ang_rp_p * (theta_t - th)
        dpsi = _clip(k.ang_yaw_p * e_psi, -k.rate_yaw_max, k.rate_yaw_max)
        p_t = _clip(dphi - dpsi * st, -k.rate_rp_max, k.rate_rp_max)
        q_t = _clip(dtheta * cf + dpsi * sf * ct, -k.rate_rp_max, k.rate_rp_max)
        r_t = _clip(-dtheta * sf + dpsi * cf * ct, -k.rate_yaw_max, k.rate_yaw_max)
        ep, eq, er = p_t - p, q_t - q, r_t - r
        d_p = -self.w_d * (p - f_p)
        d_q = -self.w_d * (q - f_q)
        alpha_p = k.rate_rp_p * ep + i_p + k.rate_rp_d * d_p
        alpha_q = k.rate_rp_p * eq + i_q + k.rate_rp_d * d_q
        alpha_r = k.rate_yaw_p * er + i_r
        lf = af.torque_arm_m
        U = np.array([thrust, af.ixx * alpha_p / lf, af.iyy * alpha_q / lf, af.izz * alpha_r])

        def integ(i, rate, imax):
            return np.where(((i >= imax) & (rate > 0)) | ((i <= -imax) & (rate < 0)), 0.0, rate)

        cdot = np.array([
            integ(i_vx, k.vel_xy_i * ex, k.vel_xy_imax), integ(i_vy, k.vel_xy_i * ey, k.vel_xy_imax),
            integ(i_az, k.accel_z_i * eaz, k.accel_z_imax),
            integ(i_p, k.rate_rp_i * ep, k.rate_rp_imax), integ(i_q, k.rate_rp_i * eq, k.rate_rp_imax),
            integ(i_r, k.rate_yaw_i * er, k.rate_yaw_imax),
            az_f, dvx, dvy, -d_p, -d_q,
        ])
        # steady-wind drag, applied as the simulator does (body-frame acceleration R^T F / m)
        fx, fy, fz = self.wind[0] - vgx, self.wind[1] - vgy, self.wind[2] - vgz
        c = self.kd * np.sqrt(fx * fx + fy * fy + fz * fz) / af.mass_kg
        drag = np.array([c * (R00 * fx + R10 * fy + R20 * fz), c * (R01 * fx + R11 * fy + R21 * fz),
                         c * (R02 * fx + R12 * fy + R22 * fz)])
        return U, cdot, drag

    # ------------------------------------------------------------------ ODE interface
    def rhs(self, t, z, params=None):
        """``z'`` (23,)."""
        z = np.asarray(z, dtype=float)
        U, cdot, drag = self._control(z)
        Xd = self.uav.rhs(t, z[:12], U)
        Xd[6:9] += drag
        return np.concatenate([Xd, cdot])

    def fun_and_jac(self, t, z, params=None):
        """``(z', dz'/dz)``: the airframe's analytic Jacobian chained with a finite-difference controller Jacobian."""
        z = np.asarray(z, dtype=float)
        n = self.n
        h = 1e-6 * np.maximum(1.0, np.abs(z))
        Zc = np.empty((n, 2 * n + 1))
        Zc[:] = z[:, None]
        idx = np.arange(n)
        Zc[idx, 1 + idx] += h
        Zc[idx, 1 + n + idx] -= h
        U, cdot, drag = self._control(Zc)
        inv2h = 1.0 / (2.0 * h)
        dU = (U[:, 1:1 + n] - U[:, 1 + n:]) * inv2h
        dc = (cdot[:, 1:1 + n] - cdot[:, 1 + n:]) * inv2h
        dd = (drag[:, 1:1 + n] - drag[:, 1 + n:]) * inv2h
        U0 = U[:, 0]
        f, A = self.uav.rhs_and_jacobian(t, z[:12], U0)
        B = self.uav.input_matrix(t, z[:12], U0)
        J = np.zeros((n, n))
        J[:12, :12] = A
        J[:12, :] += B @ dU
        J[6:9, :] += dd
        J[12:, :] = dc
        f = f.copy()
        f[6:9] += drag[:, 0]
        return np.concatenate([f, cdot[:, 0]]), J

    def jac(self, t, z, params=None):
        return self.fun_and_jac(t, z, params)[1]

    def fun_and_jac_reusing(self, tol: float, pos_tol_m: float = 0.0):
        """``fun_and_jac`` that reuses the last Jacobian while the state stays within ``tol`` of where it was taken.

        ``|z - z_J| <= tol * max(1, |z|)`` componentwise; the right-hand side is always evaluated afresh.  In a
        hover the state sits at its fixed point and one Jacobian serves the whole run; on a climb it is
        re-evaluated at (nearly) every call.  With ``tol = 1e-7`` the Jacobian's entries (at most ~200 1/s in size,
        smooth in z) change by < 1e-4 between evaluations, far below the integration error.  ``pos_tol_m``
        (m) is a separate absolute tolerance for the position (:func:`closed_loop_spectrum` uses 1 cm: on a
        0.5 m/s climb the exponents agree with a fresh Jacobian per call to 1e-6 1/s, 25 % faster).
        """
        cache = {"z": None, "J": None}
        # the position enters the Jacobian only through the cable's force gradient, which varies on the scale of
        # the cable's sag (metres): a climb may move pos_tol before the Jacobian is taken again
        pos_tol = pos_tol_m

        def fj(t, z, params=None):
            z = np.asarray(z, dtype=float)
            zc = cache["z"]
            if zc is not None and np.all(np.abs(z[3:] - zc[3:]) <= tol * np.maximum(1.0, np.abs(z[3:]))) and \
                    np.all(np.abs(z[:3] - zc[:3]) <= max(pos_tol, tol * 1.0)):
                return self.rhs(t, z), cache["J"]
            f, J = self.fun_and_jac(t, z)
            cache["z"], cache["J"] = z.copy(), J
            return f, J

        return fj

    def inputs(self, z) -> np.ndarray:
        """Controller output ``U`` (4,) at state ``z``."""
        return self._control(np.asarray(z, dtype=float))[0]

    def rotor_forces(self, z) -> np.ndarray:
        from .dynamics import rotor_forces_from_inputs

        return rotor_forces_from_inputs(self.inputs(z), self.af.yaw_k)

    def check(self, t, z) -> str | None:
        """Divergence, ground contact, or a rotor outside ``[f_idle, f_max]`` (the mixer would act)."""
        reason = self.uav.check_state(z[:12])
        if reason:
            return f"{reason} at t = {t:.4g} s"
        F = self.rotor_forces(z)
        if F.min() < self.af.f_idle_n - 1e-9 or F.max() > self.af.f_max_n + 1e-9:
            return (f"mixer saturation at t = {t:.4g} s: rotor thrusts {F.min():.3g}..{F.max():.3g} N outside "
                    f"[{self.af.f_idle_n:.3g}, {self.af.f_max_n:.3g}] N (the ODE no longer is the simulator's loop)")
        return None

    # ------------------------------------------------------------------ operating point
    def trim_guess(self) -> np.ndarray:
        """Initial closed-loop state: at the reference, level, integrators holding the cable's pull."""
        z = np.zeros(self.n)
        z[0:3] = self.ref
        z[8] = self.v_ref
        F = self.uav.cable_force(z[:12]).applied_ground_n
        m = self.af.mass_kg
        z[12] = -F[0] / m
        z[13] = -F[1] / m
        z[14] = -F[2] / m
        z[18] = self.v_ref
        return z

    def equilibrium(self) -> np.ndarray:
        """Hover trim ``F(z*) = 0`` by Newton's method from :meth:`trim_guess` (hover only)."""
        if not self.hold_altitude:
            raise ParameterError(f"phase.{self.phase}: only the hover has a fixed point")
        from scipy.optimize import root

        z0 = self.trim_guess()
        sol = root(lambda z: self.rhs(0.0, z), z0, jac=lambda z: self.jac(0.0, z), method="hybr", tol=1e-12)
        if not sol.success or np.max(np.abs(self.rhs(0.0, sol.x))) > 1e-7:
            raise ParameterError(f"phase.hover: no hover trim found at {self.ref.tolist()} ({sol.message})")
        return sol.x


@dataclass(repr=False)
class ClosedLoopSpectrum:
    """The closed loop's Lyapunov spectrum for one phase and cable density.

    Attributes
    ----------
    phase : str
    density_g_cm3 : float
    spectrum : ndarray (23,)
        All exponents, sorted, largest first (1/s).
    states : tuple of str
        The closed-loop state (:data:`CLOSED_LOOP_STATES`).
    history_t, history : ndarray
        Running estimates at each re-orthonormalisation (rows sorted, largest first).
    trace_mean : float
        Time average of the Jacobian's trace (1/s); equals ``spectrum.sum()``.
    eigen_real_parts : ndarray or None
        Hover: sorted real parts of the Jacobian's eigenvalues at the trim (the exact spectrum of a fixed point).
    eigenvalues : ndarray or None
        Hover: the eigenvalues themselves (complex, 1/s), sorted by real part.
    operating_point : dict
        Reference, thrust, cable force at the start, equilibrium (hover).
    settings : dict
    status : str
        ``"ok"`` or why the run stopped early.
    elapsed_s : float
    """

    phase: str
    density_g_cm3: float
    spectrum: np.ndarray
    states: tuple
    history_t: np.ndarray
    history: np.ndarray
    trace_mean: float
    eigen_real_parts: np.ndarray | None
    eigenvalues: np.ndarray | None
    operating_point: dict
    settings: dict
    status: str = "ok"
    elapsed_s: float = 0.0
    warnings: list = field(default_factory=list)

    @property
    def sum(self) -> float:
        return float(np.sum(self.spectrum))

    def to_dict(self, history: bool = False) -> dict[str, Any]:
        """JSON-able dict (``closed_loop`` of ``logcheck model --closed-loop --json``)."""
        d = {
            "phase": self.phase, "density_g_cm3": self.density_g_cm3,
            "spectrum": self.spectrum.tolist(), "states": list(self.states), "sum": self.sum,
            "trace_mean": self.trace_mean,
            "eigen_real_parts": None if self.eigen_real_parts is None else self.eigen_real_parts.tolist(),
            "eigenvalues": None if self.eigenvalues is None else
            [{"re": float(e.real), "im": float(e.imag)} for e in self.eigenvalues],
            "operating_point": self.operating_point, "settings": self.settings, "status": self.status,
            "elapsed_s": self.elapsed_s, "warnings": list(self.warnings),
            "definition": ("Lyapunov spectrum of the closed loop (tethered airframe + ArduCopter-like cascade, "
                           "noise and gusts off), all 23 states, sorted, by Benettin/QR"),
        }
        if history:
            d["history_t"] = self.history_t.tolist()
            d["history"] = self.history.tolist()
        return d

    def __repr__(self) -> str:
        from .._textsafe import brief

        return (f"<ClosedLoopSpectrum {self.phase} at {self.density_g_cm3:g} g/cm^3: {brief(self.spectrum)} 1/s "
                f"({len(self.states)} states); {self.status}>")


def closed_loop_spectrum(params, phase: str, density_g_cm3: float | None = None, *, gains=None,
                         variant: str = "consistent", position_m=None, vertical_speed_m_s: float | None = None,
                         wind_m_s=None, t_end: float | None = None, dt_reorth: float | None = None,
                         t_transient: float | None = None, rtol: float | None = None, atol: float | None = None,
                         method: str | None = None, start_aligned: bool = True,
                         jacobian_reuse: float = 1e-7) -> ClosedLoopSpectrum:
    """Lyapunov spectrum of the closed loop in one phase (see the module docstring).

    Parameters
    ----------
    params : ModelParams
    phase : {"takeoff", "hover", "landing"}
    density_g_cm3 : float, optional
        Cable density (g/cm^3); default the parameter set's.
    gains, variant, position_m, vertical_speed_m_s, wind_m_s
        See :class:`ClosedLoopSystem`.
    t_end, dt_reorth, t_transient, rtol, atol, method
        Benettin settings (default :data:`DEFAULTS`: 20 s, QR every 50 ms, DOP853 at rtol 1e-5; the
        transient is 0 in hover, which starts at the trim, and 2 s otherwise).
    jacobian_reuse : float
        Relative distance within which the last Jacobian is reused (:meth:`ClosedLoopSystem.fun_and_jac_reusing`;
        0 = a fresh Jacobian at every call; the position gets an absolute 1 cm).  The default changes the
        exponents by < 1e-4 1/s (tested) and makes a hover 3 times faster.
    start_aligned : bool
        Start the tangent vectors from the orthonormalised eigenbasis of the Jacobian at the initial state,
        ordered by real part (:func:`ordered_eigenbasis`), instead of the identity.  It changes the
        limit of nothing; it removes the slow alignment transient of the Gram-Schmidt columns, whose
        bias decays only as 1/T (from the identity, 20 s leave the slowest hover exponent 0.2 1/s too
        low; aligned, it is right to 1e-3 1/s after 10 s).

    Notes
    -----
    Cost: about 1500-2000 evaluations of the 23-state right-hand side and its Jacobian per simulated
    second (the loop's fastest poles, ~ -190 1/s, set the step), i.e. 10-30 s of CPU per phase and
    density at the defaults.

    Returns
    -------
    ClosedLoopSpectrum

    Raises
    ------
    ParameterError
        Unknown phase, infeasible phase (the aircraft cannot lift its cable, or the path leaves the cable's
        reach), or no hover trim.
    """
    from logcheck.lyapunov.spectrum import lyapunov_spectrum

    wall = time.perf_counter()
    if density_g_cm3 is not None:
        params = params.with_density(density_g_cm3)
    cfg = dict(DEFAULTS)
    for key, val in (("t_end", t_end), ("dt_reorth", dt_reorth), ("t_transient", t_transient), ("rtol", rtol),
                     ("atol", atol), ("method", method)):
        if val is not None:
            cfg[key] = val
    if cfg["t_transient"] is None:
        cfg["t_transient"] = 0.0 if phase == "hover" else 2.0
    if not (0 < cfg["t_end"] <= 1e4 and 0 < cfg["dt_reorth"] <= 1.0 and 0 <= cfg["t_transient"] <= 1e4):
        raise ParameterError("closed-loop spectrum: t_end must be in (0, 1e4] s, dt_reorth in (0, 1] s, "
                             "t_transient in [0, 1e4] s")
    sysm = ClosedLoopSystem(params, phase, gains=gains, variant=variant, position_m=position_m,
                            vertical_speed_m_s=vertical_speed_m_s, wind_m_s=wind_m_s)
    _check_path(sysm, cfg["t_transient"] + cfg["t_end"])
    eig = eig_re = None
    if phase == "hover":
        z0 = sysm.equilibrium()
        ev = np.linalg.eigvals(sysm.jac(0.0, z0))
        order = np.argsort(-ev.real, kind="stable")
        eig = ev[order]
        eig_re = eig.real.copy()
    else:
        z0 = sysm.trim_guess()
    U0 = sysm.inputs(z0)
    Y0 = ordered_eigenbasis(sysm.jac(0.0, z0)) if start_aligned else None
    if not 0.0 <= jacobian_reuse <= 1e-3:
        raise ParameterError(f"jacobian_reuse: must be in [0, 1e-3], got {jacobian_reuse!r}")
    fj = sysm.fun_and_jac_reusing(jacobian_reuse, 0.01) if jacobian_reuse > 0 else sysm.fun_and_jac
    res = lyapunov_spectrum(sysm.rhs, z0, cfg["t_end"], fun_and_jac=fj, jac=sysm.jac,
                            dt_reorth=cfg["dt_reorth"], t_transient=cfg["t_transient"], rtol=cfg["rtol"],
                            atol=cfg["atol"], method=cfg["method"], check=sysm.check, Y0=Y0)
    warnings = []
    status = "ok"
    if res.stopped:
        status = res.stopped
        warnings.append(f"closed loop, {phase} at {params.density_g_cm3:g} g/cm^3: run stopped early "
                        f"({res.stopped}); exponents cover {res.t_final - res.t_start:.4g} s")
    op = {"reference_position_m": sysm.ref.tolist(), "vertical_speed_m_s": sysm.v_ref,
          "wind_m_s": sysm.wind.tolist(), "thrust_n": float(U0[0]),
          "cable_force_n": sysm.uav.cable_force(z0[:12]).applied_ground_n.tolist(),
          "initial_state": z0.tolist()}
    settings = {**res.settings, "jacobian_reuse": jacobian_reuse, "start_aligned": start_aligned,
                "model": sysm.uav.describe(), "gains": sysm.k.to_dict(),
                "controller_rate_hz": 1.0 / sysm.T}
    return ClosedLoopSpectrum(
        phase=phase, density_g_cm3=params.density_g_cm3, spectrum=res.exponents, states=CLOSED_LOOP_STATES,
        history_t=res.history_t, history=res.sorted_history(), trace_mean=res.trace_mean,
        eigen_real_parts=eig_re, eigenvalues=eig, operating_point=op, settings=settings, status=status,
        elapsed_s=time.perf_counter() - wall, warnings=warnings)


def ordered_eigenbasis(J) -> np.ndarray:
    """Orthonormal basis whose first k columns span the invariant subspace of J's k right-most eigenvalues.

    Eigenvectors sorted by real part, largest first (a complex pair contributes its real and imaginary
    parts), then QR.  A defective or near-defective J (nearly parallel eigenvectors) falls back to the
    identity.
    """
    w, V = np.linalg.eig(np.asarray(J, dtype=float))
    order = np.argsort(-w.real, kind="stable")
    w, V = w[order], V[:, order]
    cols = []
    i = 0
    while i < w.size:
        if abs(w[i].imag) > 1e-12 * max(1.0, abs(w[i])) and i + 1 < w.size:
            cols += [V[:, i].real, V[:, i].imag]
            i += 2
        else:
            cols.append(V[:, i].real)
            i += 1
    M = np.array(cols).T
    if np.linalg.cond(M) > 1e10:
        return np.eye(w.size)
    Q, R = np.linalg.qr(M)
    return Q * np.where(np.diag(R) < 0, -1.0, 1.0)


def _check_path(sysm: ClosedLoopSystem, t_total: float) -> None:
    """Refuse a phase whose reference path the aircraft cannot fly with its cable."""
    from .cable import catenary

    p = sysm.params
    zs = sysm.ref[2] + sysm.v_ref * np.linspace(0.0, t_total, 101)
    if zs.min() <= max(float(sysm.uav.anchor[2]), 0.0) + 0.5:
        raise ParameterError(f"phase.{sysm.phase}.start_position_m: over {t_total:g} s the path reaches "
                             f"z = {zs.min():.4g} m, at or below the anchor / ground (start higher or shorten the run)")
    for zz in zs:
        P = np.array([sysm.ref[0], sysm.ref[1], zz])
        need = sysm.uav.required_thrust(P)
        if need > 0.95 * p.max_thrust_n:
            raise ParameterError(
                f"cable.density_kg_m3: at {p.density_g_cm3:g} g/cm^3 the {sysm.phase} phase needs {need:.4g} N "
                f"at z = {zz:.4g} m, more than 95% of the rotors' {p.max_thrust_n:.4g} N")
        rel = P - sysm.uav.anchor
        st = catenary(rel[0], rel[1], rel[2], sysm.uav.eps)
        if st.arc_length_m > p.cable.length_m:
            raise ParameterError(f"cable.length_m: the {sysm.phase} phase needs {st.arc_length_m:.4g} m of cable "
                                 f"at z = {zz:.4g} m but only {p.cable.length_m:g} m is available")


def closed_loop_table(params, phases, densities, **kwargs) -> list[ClosedLoopSpectrum]:
    """:func:`closed_loop_spectrum` over phases x densities (phase-major, as :func:`~logcheck.model.spectra.spectrum_table`)."""
    return [closed_loop_spectrum(params, ph, d, **kwargs) for ph in phases for d in densities]
