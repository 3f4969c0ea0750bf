"""The simulator's hover as a linear-Gaussian system, and the spectrum a log of it can show.

Why this module exists
----------------------
The closed-loop model spectrum (:mod:`logcheck.model.closed_loop`) is the
spectrum of the loop's own dynamics: 23 states, no disturbances.  A log
records 12 of those states, corrupted by estimator errors, while coloured
disturbances (gusts, turbulence torque, slowly wandering navigation errors)
drive the loop.  The state-space estimator
(:func:`logcheck.lyapunov.statespace.statespace_spectrum`) fitted to such a
log does not converge to the loop's spectrum: for jointly Gaussian data the
best local linear map of the logged state is the same everywhere, the
one-step linear predictor ``A_m = R(m) R(0)^-1`` (``R(k)`` the logged state's
lag-``k`` covariance), and the exponents it reports are ``ln|eig A_m| / (m
dt)``.  Those mix the loop's modes that the log can see with the
disturbances' own correlation times.

This module computes that limit from the equations: the simulator's 100 Hz
hover step (:class:`~logcheck.model.controller.CascadeController`, the mixer,
one RK4 step of :class:`~logcheck.model.dynamics.TetheredUAV`, wind drag and
torque as :func:`logcheck.sim.run.simulate` applies them), augmented by every
disturbance and estimator error of the mission as a first-order
Gauss-Markov state (white ones with correlation 0), is linearised by central
differences at its converged trim: ``s' = Phi s + Gamma xi``.  The
stationary covariance ``P`` solves ``P = Phi P Phi^T + Gamma Gamma^T``; the
logged state is ``y = H s`` sampled every ``log_dt``; its covariances give
``A_m`` and the *logged-state spectrum* of the model, the quantity a
measured spectrum of that mission's log estimates.  The loop block of
``Phi`` alone gives back the closed-loop spectrum (checked below).

Validation (``tests/test_sim_linear.py``)
-----------------------------------------
* the loop block's poles, ``ln|mu| / dt``, equal the closed-loop ODE's
  eigenvalues' real parts: the slowest ten within 0.005 1/s (the check of
  ``tests/test_closed_loop.py`` on the same discrete loop);
* the predicted standard deviations of the twelve logged states match those
  of a 600 s simulated hover (same mission) within the sampling error;
* the state-space spectrum measured from the sample logs' hover lies within
  its CI of the logged-state spectrum computed here (``tests/test_spectrum_cli.py``).

Limits: hover only (take-off and landing are not fixed points); the mission's
disturbance levels are the simulator's, so for a real flight the logged-state
spectrum is a prediction under the simulator's noise model, labelled so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from logcheck.errors import ParameterError

from .render import _rotation

__all__ = ["LOGGED_STATES", "LinearHover", "LoggedPrediction", "linear_hover", "predict_measured"]

#: The logged state, in the order :mod:`logcheck.spectrum_log` builds it (model frame; signs do not matter).
LOGGED_STATES = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r")
_CTRL = ("i_vx", "i_vy", "i_az", "i_p", "i_q", "i_r", "az_f", "d_p", "d_q",
         "prev_vx", "prev_vy", "prev_p", "prev_q", "prev_r", "vz_prev")
_BODY = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


def _disturbances(mission) -> list[tuple[str, float, float]]:
    """``(name, sigma, tau_s)`` of every random input of the simulator (tau 0: white per controller step)."""
    nz, wc = mission.noise, mission.wind
    sc = nz.scale
    out = []
    for ax in ("x", "y"):
        out.append((f"e_pos_{ax}", sc * nz.inav_pos_m, nz.inav_pos_tau_s))
    out.append(("e_alt", sc * nz.inav_alt_m, nz.inav_alt_tau_s))
    for ax in ("x", "y", "z"):
        out.append((f"e_vel_{ax}", sc * nz.inav_vel_m_s, nz.inav_vel_tau_s))
    for ax in ("phi", "theta", "psi"):
        out.append((f"e_att_{ax}", sc * nz.att_est_rad, nz.att_est_tau_s))
    for ax in ("p", "q", "r"):
        out.append((f"e_gyro_{ax}", sc * nz.gyro_rad_s, 0.0))
    out.append(("e_acc_z", sc * nz.accel_m_s2, 0.0))
    for ax in ("x", "y"):
        out.append((f"gust_{ax}", wc.gust_sigma_m_s, wc.gust_tau_s))
    out.append(("gust_z", wc.vertical_sigma_m_s, wc.gust_tau_s))
    for ax in ("x", "y", "z"):
        out.append((f"torque_{ax}", wc.torque_sigma_n_m, wc.torque_tau_s))
    return out


@dataclass
class LinearHover:
    """The linearised hover step ``s' = Phi s + Gamma xi`` (``xi`` standard normal) and its logged output.

    Attributes
    ----------
    phi : ndarray (n, n)
        One controller step at the trim.
    gamma : ndarray (n, q)
        Innovation gains of the disturbance states.
    H : ndarray (12, n)
        Logged state (:data:`LOGGED_STATES`) as a linear function of ``s``.
    dt : float
        Controller period (s).
    names : list of str
        Names of the ``n`` states: rigid body, controller memory, disturbances.
    n_loop : int
        The first ``n_loop`` states are the loop (rigid body and controller); the rest are disturbances.
    trim : ndarray (n,)
        The trim the linearisation was taken at (disturbances zero).
    """

    phi: np.ndarray
    gamma: np.ndarray
    H: np.ndarray
    dt: float
    names: list
    n_loop: int
    trim: np.ndarray
    info: dict = field(default_factory=dict)
    _P: Any = None

    def loop_rates(self) -> np.ndarray:
        """``ln|mu| / dt`` of the loop block's eigenvalues, sorted, largest first (1/s).

        States that are pure one-step memories (eigenvalue 0) are left out.
        """
        L = self.phi[:self.n_loop, :self.n_loop]
        mu = np.linalg.eigvals(L)
        mu = mu[np.abs(mu) > 1e-8]
        return np.sort(np.log(np.abs(mu)) / self.dt)[::-1]

    @property
    def covariance(self) -> np.ndarray:
        """Stationary covariance of ``s`` (solves ``P = Phi P Phi^T + Gamma Gamma^T``)."""
        if self._P is None:
            from scipy.linalg import solve_discrete_lyapunov

            P = solve_discrete_lyapunov(self.phi, self.gamma @ self.gamma.T)
            self._P = 0.5 * (P + P.T)
        return self._P

    def _stride(self, log_dt: float) -> int:
        """Controller steps per logged sample (``log_dt`` must be a whole number of them)."""
        stride = int(round(log_dt / self.dt))
        if stride < 1 or abs(stride * self.dt - log_dt) > 1e-6 * log_dt:
            raise ParameterError(f"log_dt: must be a multiple of the controller period {self.dt:g} s, got {log_dt!r}")
        return stride

    def logged_covariances(self, log_dt: float, lags: Sequence[int]) -> list[np.ndarray]:
        """``Cov(y(t + k log_dt), y(t))`` for each ``k`` in ``lags`` (the logged state ``y = H s``)."""
        P = self.covariance
        Phis = np.linalg.matrix_power(self.phi, self._stride(log_dt))
        out = []
        for k in lags:
            out.append(self.H @ np.linalg.matrix_power(Phis, int(k)) @ P @ self.H.T)
        return out

    def logged_spectrum(self, log_dt: float = 0.1, step: int = 1, states: Sequence[str] = LOGGED_STATES) -> np.ndarray:
        """The spectrum the state-space estimator converges to on a log of this hover (1/s, sorted).

        ``states`` selects the logged columns (as ``logcheck spectrum --states``); ``step`` is the
        estimator's evolution step in samples of ``log_dt``.
        """
        idx = [LOGGED_STATES.index(s) for s in states]
        R0, Rm = (R[np.ix_(idx, idx)] for R in self.logged_covariances(log_dt, (0, step)))
        A = np.linalg.solve(R0.T, Rm.T).T          # Rm R0^-1
        mu = np.abs(np.linalg.eigvals(A))
        return np.sort(np.log(np.maximum(mu, 1e-300)) / (step * log_dt))[::-1]

    def _at_log_rate(self, log_dt: float):
        """``(Phi^s, chol(Q_s))``: the state and noise of ``s = log_dt / dt`` steps at once."""
        stride = self._stride(log_dt)
        Ps = np.linalg.matrix_power(self.phi, stride)
        GG = self.gamma @ self.gamma.T
        Q = np.zeros_like(GG)
        M = np.eye(len(GG))
        for _ in range(stride):
            Q += M @ GG @ M.T
            M = self.phi @ M
        return Ps, _psd_factor(Q)

    def sample_logs(self, lengths: Sequence[int], log_dt: float = 0.1, n_draws: int = 1, seed: int = 0,
                    states: Sequence[str] = LOGGED_STATES) -> list[list[np.ndarray]]:
        """Logs of this hover drawn from the linear-Gaussian model: ``n_draws`` lists of segments (n_i, d).

        Each segment starts in the stationary distribution (a phase caught mid-hover), independently.
        """
        if not 1 <= int(n_draws) <= 10_000:
            raise ParameterError(f"n_draws: must be in [1, 10000], got {n_draws!r}")
        if any(int(n) < 1 or int(n) > 1_000_000 for n in lengths):
            raise ParameterError("lengths: each segment must have 1 .. 1e6 samples")
        idx = [LOGGED_STATES.index(s) for s in states]
        Ps, Cq = self._at_log_rate(log_dt)
        C0 = _psd_factor(self.covariance)
        rng = np.random.default_rng(seed)
        H = self.H[idx]
        out = []
        for _ in range(int(n_draws)):
            segs = []
            for n in lengths:
                S = np.empty((int(n), len(Ps)))
                s = C0 @ rng.standard_normal(C0.shape[1])
                xi = rng.standard_normal((int(n), Cq.shape[1]))
                for i in range(int(n)):
                    S[i] = s
                    s = Ps @ s + Cq @ xi[i]
                segs.append(S @ H.T)
            out.append(segs)
        return out

    def logged_std(self) -> np.ndarray:
        """Stationary standard deviation of each logged state."""
        return np.sqrt(np.diag(self.H @ self.covariance @ self.H.T))


def _psd_factor(M: np.ndarray) -> np.ndarray:
    """A factor ``F`` with ``F F^T = M`` for a symmetric positive semi-definite ``M`` (eigen-decomposition)."""
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


def linear_hover(params, mission, *, density_g_cm3: float | None = None, position_m=None, wind_m_s=None,
                 rate_hz: float = 100.0, variant: str = "consistent", settle_steps: int = 4000) -> LinearHover:
    """Linearise the simulator's hover step with its disturbances (see the module docstring).

    Parameters
    ----------
    params : ModelParams
    mission : Mission
        Supplies the disturbance levels (``[noise]``, ``[wind]``) and the controller gains.
    density_g_cm3 : float, optional
        Cable density override.
    position_m, wind_m_s : sequence of 3 floats
        Hover reference position and mean wind in the model's ground frame (x north, y west, z up),
        as :class:`~logcheck.model.closed_loop.ClosedLoopSystem` takes them.
    rate_hz : float
        Controller rate (the simulator's default 100 Hz).
    settle_steps : int
        Noise-free steps from the ODE's trim to the discrete loop's own.

    Raises
    ------
    ParameterError
        No hover trim for this cable, or the discrete loop does not settle.
    """
    from logcheck.model.closed_loop import ClosedLoopSystem

    if density_g_cm3 is not None:
        params = params.with_density(density_g_cm3)
    wc = mission.wind
    sys_ = ClosedLoopSystem(params, "hover", gains=mission.controller, variant=variant, position_m=position_m,
                            wind_m_s=wind_m_s, drag=(wc.air_density_kg_m3, wc.drag_area_m2), rate_hz=rate_hz)
    z_eq = sys_.equilibrium()
    step = _HoverStep(sys_, params, mission, 1.0 / float(rate_hz))
    s = step.start(z_eq)
    for _ in range(int(settle_steps)):
        s = step(s)
    resid = float(np.abs(step(s) - s).max())
    if not np.all(np.isfinite(s)) or resid > 1e-8:
        raise ParameterError(f"hover: the discrete loop does not settle at its trim (step residual {resid:.1e})")
    G = np.zeros((s.size, len(step.dist)))
    G[step.nb + step.nc:, :] = np.diag(step.b_gm)
    dist = step.dist
    return LinearHover(phi=_central_jacobian(step, s), gamma=G, H=_logged_output(s, step.di), dt=step.dt,
                       names=list(_BODY) + list(_CTRL) + [d[0] for d in dist], n_loop=step.nb + step.nc, trim=s,
                       info={"reference_m": sys_.ref.tolist(), "wind_m_s": sys_.wind.tolist(),
                             "disturbances": [{"name": a, "sigma": b, "tau_s": c} for a, b, c in dist],
                             "ode_eigen_real_parts": np.sort(np.linalg.eigvals(sys_.jac(0.0, z_eq)).real)[::-1].tolist()})


class _HoverStep:
    """One 100 Hz step of the simulator's hover, disturbances as states: ``s -> s'`` (noise innovations zero)."""

    def __init__(self, sys_, params, mission, dt: float):
        from logcheck.model.controller import CascadeController

        self.af, self.uav = sys_.af, sys_.uav
        # the simulator's rule for the roll/pitch torque arm (simulate() sets it the same way)
        self.af.torque_arm_m = params.uav.arm_length_m if self.uav.switches.get("arm_in_torque", True) else 1.0
        self.ctrl = CascadeController(self.af, mission.controller, dt=dt)
        self.dt = dt
        wc = mission.wind
        self.kd = 0.5 * wc.air_density_kg_m3 * wc.drag_area_m2
        self.ref = {"x": float(sys_.ref[0]), "y": float(sys_.ref[1]), "z": float(sys_.ref[2]), "vx": 0.0, "vy": 0.0,
                    "vz": 0.0, "psi": 0.0}
        self.wind0 = sys_.wind
        self.dist = _disturbances(mission)
        self.nb, self.nc = len(_BODY), len(_CTRL)
        self.a_gm = np.array([math.exp(-dt / tau) if tau > 0 else 0.0 for _, _, tau in self.dist])
        self.b_gm = np.array([s * math.sqrt(1.0 - a * a) for (_, s, _), a in zip(self.dist, self.a_gm)])
        self.di = {name: self.nb + self.nc + j for j, (name, _, _) in enumerate(self.dist)}

    def start(self, z_eq: np.ndarray) -> np.ndarray:
        """The ODE's trim (integrators learnt) as a discrete-loop state, disturbances zero."""
        nb = self.nb
        s = np.zeros(nb + self.nc + len(self.dist))
        s[:nb] = z_eq[:12]
        s[nb:nb + 6] = z_eq[12:18]
        v0 = _rotation(*z_eq[3:6]) @ z_eq[6:9]
        s[nb + 9:nb + 15] = (v0[0], v0[1], z_eq[9], z_eq[10], z_eq[11], v0[2])
        return s

    def _estimate(self, X, vg, vz_prev, e) -> dict:
        return {"x": X[0] + e["e_pos_x"], "y": X[1] + e["e_pos_y"], "z": X[2] + e["e_alt"],
                "vx": vg[0] + e["e_vel_x"], "vy": vg[1] + e["e_vel_y"], "vz": vg[2] + e["e_vel_z"],
                "phi": X[3] + e["e_att_phi"], "theta": X[4] + e["e_att_theta"], "psi": X[5] + e["e_att_psi"],
                "p": X[9] + e["e_gyro_p"], "q": X[10] + e["e_gyro_q"], "r": X[11] + e["e_gyro_r"],
                "az": (vg[2] - vz_prev) / self.dt + e["e_acc_z"]}

    def __call__(self, s: np.ndarray) -> np.ndarray:
        from logcheck.model.controller import mix_and_saturate

        nb, nc, ctrl, af, dt = self.nb, self.nc, self.ctrl, self.af, self.dt
        X = s[:nb].copy()
        (ctrl.i_vx, ctrl.i_vy, ctrl.i_az, ctrl.i_p, ctrl.i_q, ctrl.i_r, ctrl.az_f, ctrl.d_p, ctrl.d_q,
         pvx, pvy, pp, pq, pr, vz_prev) = s[nb:nb + nc].tolist()
        ctrl.prev_vx, ctrl.prev_vy, ctrl.prev_rate = pvx, pvy, (pp, pq, pr)
        R = _rotation(*X[3:6])
        vg = R @ X[6:9]
        e = {k: s[i] for k, i in self.di.items()}
        U = np.asarray(mix_and_saturate(ctrl.update(self._estimate(X, vg, vz_prev, e), self.ref), af)[0])
        rel = self.wind0 + np.array([e["gust_x"], e["gust_y"], e["gust_z"]]) - vg
        c = self.kd * float(np.sqrt(rel @ rel)) / af.mass_kg
        acc = np.zeros(nb)
        acc[6:9] = c * (R.T @ rel)
        acc[9:12] = np.array([e["torque_x"] / af.ixx, e["torque_y"] / af.iyy, e["torque_z"] / af.izz])
        rhs = self.uav.rhs
        k1 = rhs(0.0, X, U)
        k2 = rhs(0.0, X + 0.5 * dt * k1, U)
        k3 = rhs(0.0, X + 0.5 * dt * k2, U)
        k4 = rhs(0.0, X + dt * k3, U)
        out = np.empty_like(s)
        out[:nb] = X + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4) + dt * acc
        # the controller's one-step memories hold what it saw (estimates); vz_prev is the true climb rate
        out[nb:nb + nc] = (ctrl.i_vx, ctrl.i_vy, ctrl.i_az, ctrl.i_p, ctrl.i_q, ctrl.i_r, ctrl.az_f, ctrl.d_p,
                           ctrl.d_q, ctrl.prev_vx, ctrl.prev_vy, *ctrl.prev_rate, vg[2])
        out[nb + nc:] = self.a_gm * s[nb + nc:]
        return out


def _central_jacobian(step, s: np.ndarray) -> np.ndarray:
    """``d step / d s`` at ``s`` by central differences (relative step 1e-7)."""
    n = s.size
    J = np.zeros((n, n))
    for j in range(n):
        h = 1e-7 * max(1.0, abs(s[j]))
        a, b = s.copy(), s.copy()
        a[j] += h
        b[j] -= h
        J[:, j] = (step(a) - step(b)) / (2.0 * h)
    return J


def _logged_output(s: np.ndarray, di: dict) -> np.ndarray:
    """``H`` (12, n): the logged state at ``s``: estimates (truth + estimator error), gyro (rate + its error)."""
    nb = len(_BODY)
    Hm = np.zeros((12, s.size))
    for r_ in range(3):
        Hm[r_, r_] = 1.0
    Hm[0, di["e_pos_x"]] = Hm[1, di["e_pos_y"]] = Hm[2, di["e_alt"]] = 1.0
    # ground velocity = R(att) (u, v, w): linearised in attitude and body velocity
    eps = 1e-7
    for j in range(3):
        da, db = s[:nb].copy(), s[:nb].copy()
        da[3 + j] += eps
        db[3 + j] -= eps
        Hm[3:6, 3 + j] = (_rotation(*da[3:6]) @ da[6:9] - _rotation(*db[3:6]) @ db[6:9]) / (2 * eps)
    Hm[3:6, 6:9] = _rotation(*s[3:6])
    Hm[3, di["e_vel_x"]] = Hm[4, di["e_vel_y"]] = Hm[5, di["e_vel_z"]] = 1.0
    for j, name in enumerate(("phi", "theta", "psi")):
        Hm[6 + j, 3 + j] = 1.0
        Hm[6 + j, di[f"e_att_{name}"]] = 1.0
    for j, name in enumerate(("p", "q", "r")):
        Hm[9 + j, 9 + j] = 1.0
        Hm[9 + j, di[f"e_gyro_{name}"]] = 1.0
    return Hm


#: Exponents compared by :func:`predict_measured` (the slow end: the modes a 10 Hz log resolves) and the
#: familywise 95 % bound on each one's z (Bonferroni over five: two-sided 1 % each).
N_COMPARED = 5
Z_BOUND = 2.576


@dataclass(repr=False)
class LoggedPrediction:
    """What the model predicts a log's measured spectrum to be, and whether the measurement agrees.

    ``exponents``: the estimator's limit on an endless log (:meth:`LinearHover.logged_spectrum`).
    ``draws_mean``, ``draws_sd``, ``draws_low``, ``draws_high`` (2.5 / 97.5 %): the same estimator, with
    the measurement's own settings (neighbours, step, Theiler window), on ``n_draws`` logs drawn from the
    model with the measured segments' lengths; this includes the estimator's finite-sample bias and spread.
    ``z``: (measured - draws_mean) / draws_sd per exponent; ``agrees``: ``|z| < Z_BOUND`` for the leading
    ``n_compared``.
    """

    exponents: np.ndarray
    draws_mean: np.ndarray
    draws_sd: np.ndarray
    draws_low: np.ndarray
    draws_high: np.ndarray
    n_draws: int
    z: np.ndarray
    n_compared: int
    agrees: bool
    disturbances: str
    loop_rates: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        def f(a):
            return [float(v) for v in a]

        return {"exponents": f(self.exponents), "draws_mean": f(self.draws_mean), "draws_sd": f(self.draws_sd),
                "draws_low": f(self.draws_low), "draws_high": f(self.draws_high), "n_draws": int(self.n_draws),
                "z": f(self.z), "n_compared": int(self.n_compared), "z_bound": Z_BOUND, "agrees": bool(self.agrees),
                "disturbances": self.disturbances, "loop_rates": f(self.loop_rates[:12])}

    def __repr__(self) -> str:
        from .._textsafe import brief

        verdict = "agrees" if self.agrees else "does not agree"
        return (f"<LoggedPrediction limit {brief(self.exponents, 5)}, mean of {self.n_draws} model logs "
                f"{brief(self.draws_mean, 5)} 1/s; z {brief(self.z, 5, '.2f')}: {verdict}>")


def predict_measured(lin: LinearHover, measured, lengths: Sequence[int], *, states: Sequence[str] = LOGGED_STATES,
                     n_draws: int = 40, seed: int = 0, disturbances: str = "mission") -> LoggedPrediction:
    """Set a measured state-space spectrum against the model's prediction for a log like it.

    Parameters
    ----------
    lin : LinearHover
    measured : StateSpaceSpectrum
        From :func:`logcheck.lyapunov.statespace.statespace_spectrum` on the log's hover segments.
    lengths : sequence of int
        The measured segments' lengths (samples).
    states : the measured columns (names from :data:`LOGGED_STATES`).
    n_draws : int
        Model logs to draw (2..1000); 40 give the band's sd to about 11 %.
    seed : int
    disturbances : str
        Where the disturbance levels came from (recorded).
    """
    from logcheck.lyapunov.statespace import statespace_spectrum

    if not 2 <= int(n_draws) <= 1000:
        raise ParameterError(f"model draws: must be in [2, 1000], got {n_draws!r}")
    dt = float(measured.dt)
    asym = lin.logged_spectrum(dt, int(measured.step), states)
    draws = lin.sample_logs(list(lengths), dt, n_draws=int(n_draws), seed=seed, states=states)
    E = np.array([statespace_spectrum(segs, dt, names=list(states), n_boot=0, neighbours=measured.neighbours,
                                      step=measured.step, theiler=measured.theiler, seed=seed).exponents
                  for segs in draws])
    mu, sd = E.mean(axis=0), E.std(axis=0, ddof=1)
    z = (np.asarray(measured.exponents) - mu) / np.where(sd > 0, sd, np.nan)
    nc = min(N_COMPARED, z.size)
    return LoggedPrediction(exponents=asym, draws_mean=mu, draws_sd=sd, draws_low=np.quantile(E, 0.025, axis=0),
                            draws_high=np.quantile(E, 0.975, axis=0), n_draws=int(n_draws), z=z, n_compared=nc,
                            agrees=bool(np.all(np.abs(z[:nc]) < Z_BOUND)), disturbances=disturbances,
                            loop_rates=lin.loop_rates())
