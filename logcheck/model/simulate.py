"""Closed-loop simulation of a tethered quadcopter flying a mission, and its logs.

:func:`simulate` flies :class:`~logcheck.model.dynamics.TetheredUAV` (the
model issue's dynamics, cable attached to its anchor) under the cascaded
controller of :mod:`logcheck.model.controller` through a
:class:`~logcheck.model.mission.Mission`, with seeded sensor noise and wind
gusts, and returns a :class:`SimResult`.  :func:`to_dataflash` and
:func:`to_tlog` render it as an ArduCopter 3.2 DataFlash ``.bin`` and a
MAVLink ``.tlog``; :func:`write_simulation` writes the log and its
``.truth.json`` sidecar atomically.

Integration
-----------
Fixed-step classical RK4, ``substeps`` steps per controller period (default
one step at ``rate_hz`` = 100 Hz, the main-loop rate of ArduCopter 3.2 on an
APM 2.x), the controller updated once per period on the *estimated* state,
inputs held over the period (zero-order hold, as a real ESC update is).  Wind drag and the
turbulence torque are evaluated at the start of each step and held over it.
Ground contact: the aircraft rests on the ground (z = 0, level, at rest)
until its thrust exceeds its weight; it touches down when z would become
negative.  The numerical state is checked for divergence every step.

Frames
------
The model's ground frame is x = north, y = west, z = up (right-handed, body
axes forward-left-up).  Logs use ArduPilot's NED / FRD conventions:
north = x, east = -y, down = -z; roll = phi, pitch = -theta, yaw = -psi;
body rates (p, -q, -r); accelerometer (fx, -fy, -fz).

Regenerating the committed sample logs::

    python -m logcheck.model.simulate --regenerate-samples [DIR]

(see ``sample_logs/README.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from logcheck.errors import ParameterError

from .controller import Airframe, CascadeController, mix_and_saturate
from .mission import Mission, check_feasible, load_mission

FIRMWARE = "ArduCopter V3.2.1 (logcheck-sim)"
#: Boot time of every simulated log: 2026-06-01T10:00:00Z (+ one hour per seed, mod 1000).
UNIX_BOOT_BASE = 1780308000.0
HOME_LAT_DEG = 47.397742
HOME_LON_DEG = 8.545594
HOME_AMSL_M = 488.0
GPS_LEAP_S = 18
GPS_EPOCH_UNIX = 315964800

MODE_NUM = {"STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "LOITER": 5, "LAND": 9}
EV_ID = {"ARMED": 10, "DISARMED": 11, "AUTO_ARMED": 15, "LAND_COMPLETE_MAYBE": 17, "LAND_COMPLETE": 18,
         "NOT_LANDED": 28}
#: ArduCopter 3.2 land detector: "maybe" after 0.2 s, complete after 1 s on the ground at minimum throttle.
LAND_MAYBE_S = 0.2
LAND_COMPLETE_S = 1.0


def airframe_from_params(params, variant: str = "consistent") -> Airframe:
    """The controller's view of a :class:`~logcheck.model.params.ModelParams` (idle thrust 3% of maximum)."""
    fmax = params.rotor.max_thrust_per_rotor_n
    return Airframe(
        mass_kg=params.uav.mass_kg, g=params.environment.g_m_s2,
        ixx=params.uav.ixx_kg_m2, iyy=params.uav.iyy_kg_m2, izz=params.uav.izz_kg_m2,
        torque_arm_m=params.uav.arm_length_m if variant == "consistent" else 1.0, yaw_k=params.rotor.k_m,
        f_max_n=fmax, f_idle_n=0.03 * fmax,
    )


def _cable_force(params, pos):
    from .cable import cable_force_and_gradient

    rel = np.asarray(pos, float) - np.asarray(params.cable.anchor_m, float)
    F, _, _ = cable_force_and_gradient(rel, params.cable_weight_per_m, gradient=False)
    return F


def home_xy(params, mission: Mission) -> tuple[float, float]:
    """Take-off point in the model's ground frame: the mission's ``home_m``, else right above the cable anchor.

    The model's catenary has its vertex at the anchor, so an aircraft near the
    ground at a horizontal distance ``d`` from the anchor feels a horizontal
    tension ``H ~ eps d^2 / (2 h)`` that grows without bound as its height
    ``h -> 0``; taking off from above the anchor (as a tethered aircraft flown
    from its ground station does) keeps the cable near vertical.
    """
    if mission.home_m is not None:
        return float(mission.home_m[0]), float(mission.home_m[1])
    a = params.cable.anchor_m
    return float(a[0]), float(a[1])


def feasibility(params, mission: Mission) -> list[str]:
    """Refuse (``ParameterError``) a mission impossible with this cable; return warnings."""
    af = airframe_from_params(params)
    hx, hy = home_xy(params, mission)
    px, py = hx + mission.position_m[0], hy - mission.position_m[1]
    anchor = np.asarray(params.cable.anchor_m, float)

    def load(h):
        return float(-_cable_force(params, (px, py, h))[2])

    def dist(h):
        return float(np.linalg.norm(np.array([px, py, h]) - anchor))

    return check_feasible(mission, af, load, params.cable.length_m, dist)


# --------------------------------------------------------------------------- noise
def _gauss_markov(rng, n, dt, sigma, tau, dims=1):
    """Stationary first-order Gauss-Markov sequences, shape (n, dims): std ``sigma``, correlation time ``tau``."""
    from scipy.signal import lfilter

    if sigma == 0.0:
        return np.zeros((n, dims))
    a = math.exp(-dt / tau)
    xi = rng.standard_normal((n, dims))
    xi[0] *= 1.0 / math.sqrt(1.0 - a * a)  # start in the stationary distribution
    return sigma * math.sqrt(1.0 - a * a) * lfilter([1.0], [1.0, -a], xi, axis=0)


def _rotation(phi, theta, psi):
    """Body-to-ground rotation matrices R = Rz(psi) Ry(theta) Rx(phi); arrays broadcast, result (..., 3, 3)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    R = np.empty(np.shape(phi) + (3, 3))
    R[..., 0, 0] = ct * cp
    R[..., 0, 1] = sf * st * cp - cf * sp
    R[..., 0, 2] = cf * st * cp + sf * sp
    R[..., 1, 0] = ct * sp
    R[..., 1, 1] = sf * st * sp + cf * cp
    R[..., 1, 2] = cf * st * sp - sf * cp
    R[..., 2, 0] = -st
    R[..., 2, 1] = sf * ct
    R[..., 2, 2] = cf * ct
    return R


def _trapezoid(z0, z1, vmax, amax):
    """Vertical reference from z0 to z1: returns (duration, f(t) -> (z, vz)) with |v| <= vmax, |a| <= amax."""
    dz = z1 - z0
    s = 1.0 if dz >= 0 else -1.0
    D = abs(dz)
    if D == 0.0:
        return 0.0, lambda t: (z1, 0.0)
    ta = vmax / amax
    if amax * ta * ta >= D:  # triangular profile
        ta = math.sqrt(D / amax)
        vmax = amax * ta
        tc = 0.0
    else:
        tc = (D - amax * ta * ta) / vmax
    T = 2 * ta + tc

    def f(t):
        if t <= 0:
            return z0, 0.0
        if t < ta:
            return z0 + s * 0.5 * amax * t * t, s * amax * t
        if t < ta + tc:
            return z0 + s * (0.5 * amax * ta * ta + vmax * (t - ta)), s * vmax
        if t < T:
            r = T - t
            return z1 - s * 0.5 * amax * r * r, s * amax * r
        return z1, 0.0

    return T, f


# --------------------------------------------------------------------------- result
@dataclass
class SimResult:
    """Everything a simulation produced, sampled at the controller rate.

    ``t`` (s since boot), ``X`` (n, 12) true state, ``U`` (n, 4) applied inputs,
    ``thrust_frac`` (n,) collective thrust / maximum, ``targets`` and ``est``
    (dicts of (n,) arrays, model frame), ``sensors`` (noise sequences used by
    the log writers), ``events``/``modes``/``cmds`` (time-stamped lists),
    ``truth`` (phase boundaries and the rest of the sidecar), ``info``.
    """

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    thrust_frac: np.ndarray
    armed: np.ndarray
    targets: dict
    est: dict
    sensors: dict
    events: list
    modes: list
    cmds: list
    truth: dict
    info: dict = field(default_factory=dict)
    params: object = None
    mission: Mission | None = None

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])


# --------------------------------------------------------------------------- simulation
def simulate(params=None, mission: Mission | None = None, density_g_cm3: float | None = None, seed: int = 0,
             variant: str = "consistent", rate_hz: float = 100.0, substeps: int = 1) -> SimResult:
    """Fly ``mission`` with ``params`` (cable density overridden by ``density_g_cm3``).

    Parameters
    ----------
    params : ModelParams, optional
        Default: the default preset (``load_params()``).
    mission : Mission, optional
        Default: the built-in ``hover`` mission.
    density_g_cm3 : float, optional
        Cable material density (g/cm^3); default the parameter set's.
    seed : int
        Seeds every random sequence (noise, gusts); same inputs give the same result.
    variant : {"consistent", "paper"}
        Dynamics variant of :class:`~logcheck.model.dynamics.TetheredUAV`.
    rate_hz : float
        Controller rate (Hz); default 100 Hz, the main-loop rate of ArduCopter
        3.2 on an APM 2.x board.
    substeps : int
        RK4 steps per controller step (inputs held over all of them).

    Raises
    ------
    ParameterError
        Infeasible mission (see :func:`feasibility`), bad seed or rate.
    """
    from .params import load_params
    from .dynamics import TetheredUAV

    if params is None:
        params = load_params()
    if density_g_cm3 is not None:
        params = params.with_density(density_g_cm3)
    if mission is None:
        mission = load_mission(name="hover")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2 ** 32:
        raise ParameterError(f"seed: must be an integer in [0, 2**32), got {seed!r}")
    if not 50.0 <= rate_hz <= 2000.0:
        raise ParameterError(f"rate_hz: must be between 50 and 2000, got {rate_hz!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= 16:
        raise ParameterError(f"substeps: must be an integer from 1 to 16, got {substeps!r}")
    seed = int(seed)
    warnings = feasibility(params, mission)
    uav = TetheredUAV(params, variant=variant)
    af = airframe_from_params(params, variant)
    af.torque_arm_m = params.uav.arm_length_m if uav.switches.get("arm_in_torque", True) else 1.0
    ctrl = CascadeController(af, mission.controller, dt=1.0 / rate_hz)
    dt = 1.0 / rate_hz
    n = int(math.ceil((mission.planned_duration_s() + 60.0) * rate_hz))
    nz = mission.noise
    sc = nz.scale
    ws = np.random.SeedSequence(seed).spawn(12)
    rng = [np.random.default_rng(s) for s in ws]
    # estimator errors seen by the controller (model frame)
    e_pos = _gauss_markov(rng[0], n, dt, sc * nz.inav_pos_m, nz.inav_pos_tau_s, 2)
    e_alt = _gauss_markov(rng[1], n, dt, sc * nz.inav_alt_m, nz.inav_alt_tau_s, 1)[:, 0]
    e_vel = _gauss_markov(rng[2], n, dt, sc * nz.inav_vel_m_s, nz.inav_vel_tau_s, 3)
    e_att = _gauss_markov(rng[3], n, dt, sc * nz.att_est_rad, nz.att_est_tau_s, 3)
    e_gyro = sc * nz.gyro_rad_s * rng[4].standard_normal((n, 3))
    e_acc = sc * nz.accel_m_s2 * rng[5].standard_normal((n, 3))
    # wind (model frame) and turbulence torque
    wc = mission.wind
    frm = math.radians(wc.from_deg)
    w_north, w_east = -wc.mean_m_s * math.cos(frm), -wc.mean_m_s * math.sin(frm)
    gust = _gauss_markov(rng[6], n, dt, wc.gust_sigma_m_s, wc.gust_tau_s, 2)
    gust_z = _gauss_markov(rng[7], n, dt, wc.vertical_sigma_m_s, wc.gust_tau_s, 1)[:, 0]
    wind = np.column_stack([w_north + gust[:, 0], -w_east + gust[:, 1], gust_z])
    torque = _gauss_markov(rng[8], n, dt, wc.torque_sigma_n_m, wc.torque_tau_s, 3)
    # log-only sensor errors (GPS, baro), kept for the writers
    sensors = {
        "gps_pos": _gauss_markov(rng[9], n, dt, sc * nz.gps_pos_m, nz.gps_pos_tau_s, 2),
        "gps_alt": _gauss_markov(rng[10], n, dt, sc * nz.gps_alt_m, nz.gps_pos_tau_s, 1)[:, 0],
        "gps_vel": sc * nz.gps_vel_m_s * rng[10].standard_normal((n, 3)),
        "baro_white": sc * nz.baro_alt_m * rng[11].standard_normal(n),
        "baro_drift": _gauss_markov(rng[11], n, dt, sc * nz.baro_drift_m, nz.baro_drift_tau_s, 1)[:, 0],
        "gyro": e_gyro, "acc": e_acc,
    }
    kd = 0.5 * wc.air_density_kg_m3 * wc.drag_area_m2
    m, g = af.mass_kg, af.g
    weight = m * g
    heading = -math.radians(mission.heading_deg)  # model psi = -yaw
    hx, hy = home_xy(params, mission)
    px, py = hx + mission.position_m[0], hy - mission.position_m[1]

    # recorded arrays
    X_rec = np.zeros((n, 12))
    U_rec = np.zeros((n, 4))
    tgt_keys = ("roll", "pitch", "yaw", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "thrust")
    est_keys = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi")
    tgt_rec = np.zeros((n, len(tgt_keys)))
    est_rec = np.zeros((n, len(est_keys)))
    armed_rec = np.zeros(n, dtype=bool)
    events, modes, cmds = [], [], []
    flights_truth = []

    X = np.zeros(12)
    X[0], X[1] = hx, hy
    X[5] = heading
    on_ground = True
    vz_prev = 0.0
    init_mode = "STABILIZE" if mission.mode == "auto" else "LOITER"
    modes.append((0.0, init_mode))
    i = 0
    t = 0.0
    t_end_log = None
    flight_idx = 0
    # per-flight state machine
    state = "ground"
    t_state = 0.0
    next_arm = mission.ground_before_s
    plan = []          # list of (t0, t1, kind, f, leg)
    cur = None
    armed = False
    active = False
    ft = None
    diverged = None
    rhs = uav.rhs
    while i < n:
        t = i * dt
        # ---------------- mission state machine (decides reference and arming)
        if state == "ground" and flight_idx < mission.flights and t >= next_arm:
            armed = True
            events.append((t, "ARMED"))
            ft = {"index": flight_idx, "start_s": t_state, "armed_s": t, "phases": [], "legs": []}
            state, t_state = "armed", t
        elif state == "armed" and t >= t_state + mission.arm_to_takeoff_s:
            t0 = t
            if mission.mode == "auto":
                modes.append((t, "AUTO"))
            events.append((t, "NOT_LANDED"))
            plan = []
            z = 0.0
            for k, leg in enumerate(mission.hover):
                rate = mission.climb_rate_m_s if leg.altitude_m >= z else mission.descent_rate_m_s
                T, f = _trapezoid(z, leg.altitude_m, rate, mission.vertical_accel_m_s2)
                plan.append((t0, t0 + T, "move", f, k))
                plan.append((t0 + T, t0 + T + leg.duration_s, "hold", None, k))
                t0 += T + leg.duration_s
                z = leg.altitude_m
            ft["takeoff_cmd_s"] = t
            ft["plan"] = [(a, b, kind, k) for a, b, kind, _, k in plan]
            cur = 0
            if mission.mode == "auto":
                cmds.append((t, 22, 0.0, mission.hover[0].altitude_m))
            active = True
            state, t_state = "fly", t
        elif state == "fly" and t >= plan[-1][1]:
            state, t_state = "land", t
            if mission.mode == "auto":
                cmds.append((t, 21, 0.0, 0.0))
            else:
                modes.append((t, "LAND"))
            ft["land_cmd_s"] = t
        elif state == "touchdown":
            if "maybe" not in ft and t >= ft["touchdown_s"] + LAND_MAYBE_S:
                ft["maybe"] = t
                events.append((t, "LAND_COMPLETE_MAYBE"))
            if t >= ft["touchdown_s"] + LAND_COMPLETE_S:
                events.append((t, "LAND_COMPLETE"))
                ft["land_complete_s"] = t
                active = False
                state, t_state = "landed", t
        elif state == "landed" and t >= t_state + mission.disarm_delay_s:
            armed = False
            events.append((t, "DISARMED"))
            ft["disarmed_s"] = t
            flights_truth.append(ft)
            flight_idx += 1
            state, t_state = "ground", t
            next_arm = t + mission.ground_after_s
            if mission.mode == "loiter" and flight_idx < mission.flights:
                modes.append((next_arm - 0.5 * mission.ground_after_s, "LOITER"))
            elif mission.mode == "auto" and flight_idx < mission.flights:
                modes.append((next_arm - 0.5 * mission.ground_after_s, "STABILIZE"))
            if flight_idx >= mission.flights:
                t_end_log = t + mission.ground_after_s
        if t_end_log is not None and t >= t_end_log:
            break
        # ---------------- reference
        ref = {"x": px, "y": py, "vx": 0.0, "vy": 0.0, "psi": heading, "z": 0.0, "vz": 0.0}
        if state == "fly":
            while cur < len(plan) - 1 and t >= plan[cur][1]:
                cur += 1
                kind, k = plan[cur][2], plan[cur][4]
                # AUTO: TAKEOFF, then one WAYPOINT (Prm1 = hold time) per hover leg, started when
                # the take-off completes (leg 0) or when the move to the leg begins
                if mission.mode == "auto" and (kind == "move" or k == 0):
                    cmds.append((t, 16, mission.hover[k].duration_s, mission.hover[k].altitude_m))
            t0, t1, kind, f, k = plan[cur]
            if kind == "move":
                ref["z"], ref["vz"] = f(t - t0)
            else:
                ref["z"] = mission.hover[k].altitude_m
        elif state in ("land", "touchdown", "landed"):
            ramp = min((t - ft["land_cmd_s"]) * mission.vertical_accel_m_s2, mission.descent_rate_m_s)
            ref["z"] = None
            ref["vz"] = -ramp
        # ---------------- estimate
        x0, y0, z0, phi, theta, psi, u, v, w, p, q, r = X.tolist()
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        # rows of R = Rz(psi) Ry(theta) Rx(phi)
        r00, r01, r02 = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
        r10, r11, r12 = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
        r20, r21, r22 = -st, sf * ct, cf * ct
        vgx = r00 * u + r01 * v + r02 * w
        vgy = r10 * u + r11 * v + r12 * w
        vgz = r20 * u + r21 * v + r22 * w
        az_true = (vgz - vz_prev) / dt if i > 0 else 0.0
        vz_prev = vgz
        ep, ea, ev, eg = e_pos[i], e_att[i], e_vel[i], e_gyro[i]
        est = {
            "x": x0 + ep[0], "y": y0 + ep[1], "z": z0 + e_alt[i],
            "vx": vgx + ev[0], "vy": vgy + ev[1], "vz": vgz + ev[2],
            "phi": phi + ea[0], "theta": theta + ea[1], "psi": psi + ea[2],
            "p": p + eg[0], "q": q + eg[1], "r": r + eg[2],
            "az": az_true + e_acc[i, 2],
        }
        Uc = ctrl.update(est, ref, active=active and armed)
        if armed:
            Ua, _, _ = mix_and_saturate(Uc, af)
        else:
            Ua = (0.0, 0.0, 0.0, 0.0)
        # ---------------- record
        X_rec[i] = X
        U_rec[i] = Ua
        armed_rec[i] = armed
        tg = ctrl.targets
        tgt_rec[i] = (tg["roll"], tg["pitch"], tg["yaw"], ref["x"] - hx, ref["y"] - hy,
                      tg["z"] if state in ("fly", "land", "touchdown") else est["z"],
                      tg["vx"], tg["vy"], tg["vz"], tg["ax"], tg["ay"], tg["thrust"])
        est_rec[i] = (est["x"] - hx, est["y"] - hy, est["z"], est["vx"], est["vy"], est["vz"],
                      est["phi"], est["theta"], est["psi"])
        # ---------------- physics
        if on_ground:
            if state == "fly" and Ua[0] > weight * 1.0005:
                on_ground = False
                if ft is not None and "liftoff_s" not in ft:
                    ft["liftoff_s"] = t
        if not on_ground:
            fx, fy, fz = wind[i, 0] - vgx, wind[i, 1] - vgy, wind[i, 2] - vgz
            c = kd * math.sqrt(fx * fx + fy * fy + fz * fz) / m
            dist = np.array((0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                             c * (r00 * fx + r10 * fy + r20 * fz),   # R^T F / m (body frame)
                             c * (r01 * fx + r11 * fy + r21 * fz),
                             c * (r02 * fx + r12 * fy + r22 * fz),
                             torque[i, 0] / af.ixx, torque[i, 1] / af.iyy, torque[i, 2] / af.izz))
            Uv = np.asarray(Ua)
            h = dt / substeps
            for sub in range(substeps):
                ts = t + sub * h
                k1 = rhs(ts, X, Uv)
                k2 = rhs(ts + 0.5 * h, X + 0.5 * h * k1, Uv)
                k3 = rhs(ts + 0.5 * h, X + 0.5 * h * k2, Uv)
                k4 = rhs(ts + h, X + h * k3, Uv)
                X = X + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4) + h * dist
            if not np.all(np.isfinite(X)) or abs(X[3]) > 1.5 or abs(X[4]) > 1.5:
                diverged = t
                i += 1
                break
            if X[2] < 0.0:
                # touchdown: the ground stops the aircraft
                X[2] = 0.0
                X[3] = X[4] = 0.0
                X[6:] = 0.0
                on_ground = True
                if state in ("land",) and ft is not None:
                    ft["touchdown_s"] = t + dt
                    state, t_state = "touchdown", t
                elif ft is not None:
                    ft.setdefault("ground_contacts_s", []).append(t + dt)
        i += 1
    n_used = i
    if diverged is not None:
        raise ParameterError(
            f"simulation: the closed loop diverged at t = {diverged:.2f} s (controller gains or parameters "
            f"unsuitable for this aircraft and cable)")
    if t_end_log is None or len(flights_truth) < mission.flights:
        raise ParameterError(
            f"simulation: the mission did not complete within {n * dt:.0f} s "
            "(the aircraft did not land; check the descent rate and gains)")
    sl = slice(0, n_used)
    tt = np.arange(n_used) * dt
    X_rec = X_rec[sl]
    U_rec = U_rec[sl]
    truth = _truth(flights_truth, tt, X_rec, mission, t_end_log)
    res = SimResult(
        t=tt, X=X_rec, U=U_rec, thrust_frac=U_rec[:, 0] / af.thrust_max_n, armed=armed_rec[sl],
        targets={k: tgt_rec[sl, j].copy() for j, k in enumerate(tgt_keys)},
        est={k: est_rec[sl, j].copy() for j, k in enumerate(est_keys)},
        sensors={k: v[sl] for k, v in sensors.items()}, events=events, modes=modes, cmds=cmds, truth=truth,
        info={"seed": seed, "variant": variant, "rate_hz": rate_hz, "substeps": substeps, "density_g_cm3": params.density_g_cm3,
              "warnings": warnings, "airframe": af.__dict__.copy(),
              "hover_throttle": weight / af.thrust_max_n, "home_xy": (hx, hy)},
        params=params, mission=mission,
    )
    return res


def _round_times(obj):
    """Round every ``*_s`` value to the microsecond (step counts times dt carry float noise)."""
    if isinstance(obj, dict):
        return {k: (round(v, 6) if k.endswith("_s") and isinstance(v, float) else _round_times(v))
                for k, v in obj.items()}
    if isinstance(obj, list):
        return [_round_times(v) for v in obj]
    return obj


def _truth(flights, t, X, mission: Mission, t_end_log: float) -> dict:
    """True phase boundaries (s since boot) from the recorded state and the state machine's times."""
    out = []
    for k, ft in enumerate(flights):
        lift = ft["liftoff_s"]
        phases = []
        win_start = ft["start_s"] if k == 0 else flights[k - 1]["disarmed_s"]
        win_end = flights[k + 1]["armed_s"] if k + 1 < len(flights) else t_end_log
        phases.append({"phase": "ground", "start_s": win_start, "end_s": lift})
        prev_end = lift
        z_prev_alt = 0.0
        for a, b, kind, leg_i in ft["plan"]:
            if kind == "move":
                alt = mission.hover[leg_i].altitude_m
                # the true arrival: first time the aircraft is within 2% of the climb (at least 0.1 m,
                # at most 0.25 m) of the new altitude.  The cap: the altitude loop trails a steady climb
                # by about rate / pos_z_p (0.5 m at 0.5 m/s) whatever the height, so 2% of a 36 m climb
                # (0.72 m) would end the take-off while the aircraft still climbs at the full rate.
                tol = min(max(0.1, 0.02 * abs(alt - z_prev_alt)), 0.25)
                j0 = np.searchsorted(t, a)
                j1 = np.searchsorted(t, b + 30.0)
                close = np.nonzero(np.abs(X[j0:j1, 2] - alt) <= tol)[0]
                arrive = float(t[j0 + close[0]]) if close.size else b
                arrive = max(arrive, prev_end)
                name = "takeoff" if leg_i == 0 else "maneuver"
                if arrive > prev_end:  # a leg at the previous altitude has no move
                    phases.append({"phase": name, "start_s": prev_end, "end_s": arrive,
                                   "from_altitude_m": z_prev_alt, "to_altitude_m": alt})
                prev_end = arrive
                z_prev_alt = alt
            elif phases[-1]["phase"] == "hover":  # consecutive holds at one altitude: one hover
                phases[-1]["end_s"] = b
                prev_end = b
            else:
                phases.append({"phase": "hover", "start_s": prev_end, "end_s": b, "altitude_m": z_prev_alt})
                prev_end = b
        phases.append({"phase": "landing", "start_s": ft["land_cmd_s"], "end_s": ft["touchdown_s"]})
        phases.append({"phase": "ground", "start_s": ft["touchdown_s"], "end_s": win_end})
        out.append({
            "index": k, "start_s": win_start, "end_s": win_end,
            "armed_s": ft["armed_s"], "takeoff_cmd_s": ft["takeoff_cmd_s"],
            "takeoff_cmd_end_s": ft["plan"][0][1], "liftoff_s": lift,
            "land_cmd_s": ft["land_cmd_s"], "touchdown_s": ft["touchdown_s"],
            "land_complete_s": ft["land_complete_s"], "disarmed_s": ft["disarmed_s"],
            "phases": phases,
        })
    out = _round_times(out)
    return {"flights": out, "log_end_s": round(t_end_log, 6),
            "definitions": {
                "takeoff": "liftoff (thrust first exceeds weight) -> first time the true altitude is within "
                           "2% of the climb (at least 0.1 m, at most 0.25 m) of the hover altitude",
                "hover": "end of takeoff -> end of the commanded hold (LAND command / LAND mode)",
                "landing": "LAND command -> touchdown (true altitude reaches 0)",
                "ground": "flight window start (log start or previous DISARMED) -> liftoff, and touchdown -> "
                          "next ARMED or log end",
            }}


# --------------------------------------------------------------------------- log rendering
def _decimate(res: SimResult, hz: float):
    step = max(1, int(round(1.0 / (hz * res.dt))))
    return np.arange(0, res.t.size, step)


def _ned(res: SimResult, idx):
    """Helper arrays in ArduPilot frames at sample indices ``idx``."""
    X = res.X[idx]
    R = _rotation(X[:, 3], X[:, 4], X[:, 5])
    vg = np.einsum("nij,nj->ni", R, X[:, 6:9])
    return X, R, vg


def _wrap360(deg):
    return np.mod(deg, 360.0)


def _boot_unix(res: SimResult) -> float:
    return UNIX_BOOT_BASE + 3600.0 * (res.info["seed"] % 1000)


def _gps_week_ms(unix_t):
    gps = np.asarray(unix_t) - GPS_EPOCH_UNIX + GPS_LEAP_S
    week = np.floor(gps / 604800.0)
    ms = np.rint((gps - week * 604800.0) * 1000.0)
    return week, ms


def _latlon(north, east):
    r_e = 6378137.0
    lat = HOME_LAT_DEG + np.degrees(north / r_e)
    lon = HOME_LON_DEG + np.degrees(east / (r_e * math.cos(math.radians(HOME_LAT_DEG))))
    return lat, lon


def _specific_force_frd(res: SimResult):
    """True accelerometer reading (m/s^2, FRD) at every step: R^T (a + g e_z), from differentiated velocity."""
    X = res.X
    R = _rotation(X[:, 3], X[:, 4], X[:, 5])
    vg = np.einsum("nij,nj->ni", R, X[:, 6:9])
    a = np.gradient(vg, res.dt, axis=0)
    a[:, 2] += res.params.environment.g_m_s2
    f = np.einsum("nji,nj->ni", R, a)
    return f * np.array([1.0, -1.0, -1.0])


def _mode_at(res: SimResult, times):
    tm = np.array([m[0] for m in res.modes])
    nums = np.array([MODE_NUM[m[1]] for m in res.modes])
    j = np.searchsorted(tm, times, side="right") - 1
    return nums[np.clip(j, 0, None)]


def _params_table(res: SimResult) -> list[tuple[str, float]]:
    p, msn = res.params, res.mission
    return [
        ("SYSID_SW_TYPE", 10.0), ("SYSID_THISMAV", 1.0), ("FRAME", 1.0),
        ("ANGLE_MAX", round(math.degrees(msn.controller.angle_max) * 100.0)),
        ("THR_MID", round(1000.0 * res.info["hover_throttle"])),
        ("LAND_SPEED", round(100.0 * msn.descent_rate_m_s)),
        ("WPNAV_SPEED_UP", round(100.0 * msn.climb_rate_m_s)),
        ("WPNAV_SPEED_DN", round(100.0 * msn.descent_rate_m_s)),
        ("WPNAV_ACCEL_Z", round(100.0 * msn.vertical_accel_m_s2)),
        ("LOG_BITMASK", 26622.0),
        ("TETHER_DENS", p.density_g_cm3), ("TETHER_AREA", p.cable.cross_section_m2 * 1e6),
        ("TETHER_LEN", p.cable.length_m), ("SIM_SEED", float(res.info["seed"] % 16777216)),
    ]


def to_dataflash(res: SimResult, att_hz: float = 50.0):
    """Render ``res`` as a :class:`~logcheck.logs.dataflash_writer.DataFlashLog` (ArduCopter 3.2, APM 2.8 rates).

    Rates: ATT 50 Hz and IMU at the mission's ``imu_log_hz`` (default 50 Hz;
    LOG_BITMASK with ATTITUDE_FAST and IMU), CTUN,
    NTUN and BARO 10 Hz, GPS 5 Hz; PARM and MSG at start, MODE/EV/CMD when
    they happen.
    """
    from logcheck.logs.dataflash_writer import DataFlashLog

    log = DataFlashLog()
    log.add_one("MSG", 0.0, Message=FIRMWARE)
    log.add_one("MSG", 0.0, Message="APM 2.8 simulated by logcheck; tethered quad")
    for name, val in _params_table(res):
        log.add_one("PARM", 0.0, Name=name, Value=val)
    est, tg = res.est, res.targets
    thr_max = res.info["airframe"]["f_max_n"] * 4.0
    # ATT
    ia = _decimate(res, att_hz)
    ta = res.t[ia]
    log.add("ATT", ta, TimeMS=np.rint(ta * 1000),
            DesRoll=np.degrees(tg["roll"][ia]), Roll=np.degrees(est["phi"][ia]),
            DesPitch=-np.degrees(tg["pitch"][ia]), Pitch=-np.degrees(est["theta"][ia]),
            DesYaw=_wrap360(-np.degrees(tg["yaw"][ia])), Yaw=_wrap360(-np.degrees(est["psi"][ia])),
            ErrRP=0.02, ErrYaw=0.03)
    # IMU
    sf = _specific_force_frd(res)
    X = res.X
    gy = (X[:, 9:12] + res.sensors["gyro"]) * np.array([1.0, -1.0, -1.0])
    ac = sf + res.sensors["acc"] * np.array([1.0, -1.0, -1.0])
    ii = ia if res.mission.imu_log_hz >= att_hz else _decimate(res, res.mission.imu_log_hz)
    ti = res.t[ii]
    log.add("IMU", ti, TimeMS=np.rint(ti * 1000), GyrX=gy[ii, 0], GyrY=gy[ii, 1], GyrZ=gy[ii, 2],
            AccX=ac[ii, 0], AccY=ac[ii, 1], AccZ=ac[ii, 2])
    # CTUN, NTUN, BARO at 10 Hz
    ic = _decimate(res, 10.0)
    tc = res.t[ic]
    baro = X[:, 2] + res.sensors["baro_white"] + res.sensors["baro_drift"]
    modes = _mode_at(res, tc)
    flying = res.thrust_frac[ic] > 0.05
    thr_in = np.where(modes == MODE_NUM["AUTO"], 0, np.where(flying, 500, 0))
    tilt = np.maximum(np.cos(X[ic, 3]) * np.cos(X[ic, 4]), 0.5)
    thr_out = 1000.0 * res.U[ic, 0] / thr_max
    log.add("CTUN", tc, TimeMS=np.rint(tc * 1000), ThrIn=thr_in, AngBst=thr_out * (1 - tilt),
            ThrOut=thr_out, DAlt=tg["z"][ic], Alt=est["z"][ic], BarAlt=baro[ic], DSAlt=0.0, SAlt=0.0,
            DCRt=100.0 * tg["vz"][ic], CRt=100.0 * est["vz"][ic])
    log.add("NTUN", tc, TimeMS=np.rint(tc * 1000),
            DPosX=100.0 * tg["x"][ic], DPosY=-100.0 * tg["y"][ic],
            PosX=100.0 * est["x"][ic], PosY=-100.0 * est["y"][ic],
            DVelX=100.0 * tg["vx"][ic], DVelY=-100.0 * tg["vy"][ic],
            VelX=100.0 * est["vx"][ic], VelY=-100.0 * est["vy"][ic],
            DAccX=100.0 * tg["ax"][ic], DAccY=-100.0 * tg["ay"][ic])
    alt_amsl = HOME_AMSL_M + baro[ic]
    press = 101325.0 * (1.0 - 2.25577e-5 * alt_amsl) ** 5.25588
    baro_rate = np.gradient(baro[ic], tc) if tc.size > 1 else np.zeros_like(tc)
    log.add("BARO", tc, TimeMS=np.rint(tc * 1000), Alt=baro[ic], Press=press, Temp=26.5, CRt=baro_rate)
    # GPS at 5 Hz
    ig = _decimate(res, 5.0)
    tgp = res.t[ig]
    Xg, _, vg = _ned(res, ig)
    hx, hy = res.info["home_xy"]
    north = Xg[:, 0] - hx + res.sensors["gps_pos"][ig, 0]
    east = -(Xg[:, 1] - hy) + res.sensors["gps_pos"][ig, 1]
    alt = Xg[:, 2] + res.sensors["gps_alt"][ig]
    vn = vg[:, 0] + res.sensors["gps_vel"][ig, 0]
    ve = -vg[:, 1] + res.sensors["gps_vel"][ig, 1]
    vd = -vg[:, 2] + res.sensors["gps_vel"][ig, 2]
    lat, lon = _latlon(north, east)
    week, ms = _gps_week_ms(_boot_unix(res) + tgp)
    log.add("GPS", tgp, Status=3, TimeMS=ms, Week=week, NSats=10, HDop=1.3, Lat=lat, Lng=lon,
            RelAlt=alt, Alt=HOME_AMSL_M + alt, Spd=np.hypot(vn, ve),
            GCrs=_wrap360(np.degrees(np.arctan2(ve, vn))), VZ=vd, T=np.rint(tgp * 1000))
    # MODE, EV, CMD
    thr_crs = round(1000.0 * res.info["hover_throttle"])
    for t, name in res.modes:
        log.add_one("MODE", t, Mode=MODE_NUM[name], ThrCrs=thr_crs)
    for t, name in res.events:
        log.add_one("EV", t, Id=EV_ID[name])
    ncmd = len(res.mission.hover) + 3  # home (item 0), TAKEOFF, one WAYPOINT per leg, LAND
    lat0, lon0 = _latlon(np.array([res.mission.position_m[0]]), np.array([res.mission.position_m[1]]))
    for j, (t, cid, p1, alt_c) in enumerate(res.cmds):
        log.add_one("CMD", t, TimeMS=round(t * 1000), CTot=ncmd, CNum=j + 1, CId=cid, Prm1=p1, Prm2=0.0,
                    Prm3=0.0, Prm4=0.0, Lat=float(lat0[0]) if cid != 22 else 0.0,
                    Lng=float(lon0[0]) if cid != 22 else 0.0, Alt=alt_c)
    return log


def _landed_state_at(res: SimResult, times):
    """MAV_LANDED_STATE as the autopilot would report it (from its own commands and land detector).

    1 ON_GROUND until NOT_LANDED, 3 TAKEOFF until the takeoff command completes,
    2 IN_AIR, 4 LANDING from the LAND command to LAND_COMPLETE, then 1 again.
    """
    out = np.ones(len(times), dtype=int)
    for f in res.truth["flights"]:
        spans = ((f["takeoff_cmd_s"], f["takeoff_cmd_end_s"], 3), (f["takeoff_cmd_end_s"], f["land_cmd_s"], 2),
                 (f["land_cmd_s"], f["land_complete_s"], 4))
        for a, b, code in spans:
            out[(times >= a) & (times < b)] = code
    return out


def to_tlog(res: SimResult, att_hz: float = 10.0, pos_hz: float = 10.0):
    """Render ``res`` as a :class:`~logcheck.logs.tlog_writer.TlogWriter`.

    Streams: HEARTBEAT 1 Hz (and at every arming or mode change), ATTITUDE and
    GLOBAL_POSITION_INT / LOCAL_POSITION_NED at 10 Hz (SR0_EXTRA1 /
    SR0_POSITION), VFR_HUD 4 Hz, EXTENDED_SYS_STATE 1 Hz and on change.
    """
    from logcheck.logs.tlog_writer import TlogWriter

    w = TlogWriter(_boot_unix(res))
    mav = w.mavlink
    est = res.est
    ia = _decimate(res, att_hz)
    X = res.X
    gyro = X[:, 9:12] + res.sensors["gyro"]
    for j in ia:
        w.add(res.t[j], mav.MAVLink_attitude_message(
            int(round(res.t[j] * 1000)), float(est["phi"][j]), float(-est["theta"][j]),
            float(math.remainder(-est["psi"][j], 2 * math.pi)),
            float(gyro[j, 0]), float(-gyro[j, 1]), float(-gyro[j, 2])))
    ip = _decimate(res, pos_hz)
    north, east, up = est["x"][ip], -est["y"][ip], est["z"][ip]
    vn, ve, vu = est["vx"][ip], -est["vy"][ip], est["vz"][ip]
    lat, lon = _latlon(north, east)
    hdg = _wrap360(-np.degrees(est["psi"][ip]))
    for k, j in enumerate(ip):
        tb = int(round(res.t[j] * 1000))
        w.add(res.t[j], mav.MAVLink_global_position_int_message(
            tb, int(round(lat[k] * 1e7)), int(round(lon[k] * 1e7)), int(round((HOME_AMSL_M + up[k]) * 1000)),
            int(round(up[k] * 1000)), int(round(vn[k] * 100)), int(round(ve[k] * 100)), int(round(-vu[k] * 100)),
            int(round(hdg[k] * 100)) % 36000))
        w.add(res.t[j], mav.MAVLink_local_position_ned_message(
            tb, float(north[k]), float(east[k]), float(-up[k]), float(vn[k]), float(ve[k]), float(-vu[k])))
    iv = _decimate(res, 4.0)
    thr = np.clip(np.rint(100.0 * res.thrust_frac[iv]), 0, 100)
    for k, j in enumerate(iv):
        gs = math.hypot(est["vx"][j], est["vy"][j])
        w.add(res.t[j], mav.MAVLink_vfr_hud_message(
            float(gs), float(gs), int(round(_wrap360(-math.degrees(est["psi"][j])))) % 360, int(thr[k]),
            float(HOME_AMSL_M + est["z"][j]), float(est["vz"][j])))
    # heartbeats and state messages last: at equal receive times they follow the
    # timestamped messages, so readers that carry time_boot_ms forward date them right
    # HEARTBEAT times: 1 Hz + transitions
    ih = _decimate(res, 1.0)
    th = list(res.t[ih])
    th += [t for t, _ in res.events if _ in ("ARMED", "DISARMED")] + [t for t, _ in res.modes]
    th = np.array(sorted(set(round(x, 6) for x in th)))
    jh = np.clip(np.rint(th / res.dt).astype(int), 0, res.t.size - 1)
    modes = _mode_at(res, th)
    for t, j, mode in zip(th, jh, modes):
        armed = bool(res.armed[j])
        base = 1 | 16 | (128 if armed else 0) | (8 if mode in (3, 5, 9) else 0)
        w.add(float(t), mav.MAVLink_heartbeat_message(2, 3, base, int(mode), 4 if armed else 3, 3))
    w.add(0.5, mav.MAVLink_statustext_message(6, FIRMWARE.encode()))
    ie = _decimate(res, 1.0)
    te = res.t[ie]
    change_t = []
    for f in res.truth["flights"]:
        change_t += [f["takeoff_cmd_s"], f["takeoff_cmd_end_s"], f["land_cmd_s"], f["land_complete_s"]]
    te_all = np.array(sorted(set([round(x, 6) for x in te] + [round(x, 6) for x in change_t if x < res.t[-1]])))
    ls = _landed_state_at(res, te_all)
    for t, s in zip(te_all, ls):
        w.add(float(t), mav.MAVLink_extended_sys_state_message(0, int(s)))
    return w


def truth_document(res: SimResult, log_path: str | None = None) -> dict:
    """The ``.truth.json`` sidecar: mission, cable, parameters, seed and true phase boundaries."""
    from logcheck._versions import versions

    p = res.params
    return {
        "kind": "logcheck-simulation-truth",
        # the stem, not the file name: FILE.bin and FILE.tlog of one simulation share FILE.truth.json
        "log": None if log_path is None else Path(log_path).stem,
        "seed": res.info["seed"],
        "density_g_cm3": p.density_g_cm3,
        "variant": res.info["variant"],
        "rate_hz": res.info["rate_hz"],
        "cable": {
            "density_kg_m3": p.cable.density_kg_m3, "cross_section_m2": p.cable.cross_section_m2,
            "length_m": p.cable.length_m, "anchor_m": list(p.cable.anchor_m),
            "weight_per_m_n": p.cable_weight_per_m,
        },
        "mission": res.mission.to_dict(),
        "parameters": p.to_dict(),
        "frames": "time_s since boot; x north, y east, z up (Flight convention)",
        "boot_unix_s": _boot_unix(res),
        "firmware": FIRMWARE,
        "flights": res.truth["flights"],
        "log_end_s": res.truth["log_end_s"],
        "definitions": res.truth["definitions"],
        "events": [{"time_s": round(t, 6), "event": e, "id": EV_ID[e]} for t, e in res.events],
        "modes": [{"time_s": round(t, 6), "mode": mname, "mode_num": MODE_NUM[mname]} for t, mname in res.modes],
        "warnings": res.info["warnings"],
        "versions": versions(),
    }


def render(res: SimResult, fmt: str) -> bytes:
    """Log bytes for ``fmt`` in {"bin", "tlog"}."""
    if fmt == "bin":
        return to_dataflash(res).to_bytes()
    if fmt == "tlog":
        return to_tlog(res).to_bytes()
    raise ParameterError(f"format: unknown log format {fmt!r} (use .bin or .tlog)")


def log_format_for(path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in (".bin", ".tlog"):
        raise ParameterError(f"{path}: output must end in .bin or .tlog")
    return suffix[1:]


def truth_path_for(path) -> Path:
    p = Path(path)
    return p.with_name(p.stem + ".truth.json")


def write_simulation(res: SimResult, path) -> tuple[Path, Path]:
    """Write the log (format from the suffix) and its ``.truth.json`` sidecar, each atomically."""
    from logcheck._atomic import atomic_write_bytes, atomic_write_text
    from logcheck._jsonutil import dumps

    fmt = log_format_for(path)
    data = render(res, fmt)
    tp = truth_path_for(path)
    doc = truth_document(res, path)
    atomic_write_bytes(path, data)
    atomic_write_text(tp, dumps(doc) + "\n")
    return Path(path), tp


# --------------------------------------------------------------------------- sample logs
SAMPLE_DENSITIES = (0.92, 1.38, 1.84)
SAMPLE_SEEDS = (1, 2)
SAMPLE_MISSION = "sample"


def sample_name(density: float, seed: int, fmt: str) -> str:
    return f"sim_d{int(round(density * 100)):03d}_s{seed}.{fmt}"


def regenerate_samples(out_dir, densities=SAMPLE_DENSITIES, seeds=SAMPLE_SEEDS, formats=("bin", "tlog"),
                       mission_name: str = SAMPLE_MISSION) -> list[Path]:
    """Simulate and write every sample log (default preset, built-in ``sample`` mission)."""
    from .params import load_params

    out = []
    params = load_params()
    mission = load_mission(name=mission_name)
    for d in densities:
        for s in seeds:
            res = simulate(params, mission, density_g_cm3=d, seed=s)
            for fmt in formats:
                p = Path(out_dir) / sample_name(d, s, fmt)
                write_simulation(res, p)
                out.append(p)
    return out


def excursions(res: SimResult) -> dict:
    """True horizontal displacement from the commanded position per phase of the first flight.

    Returns ``{phase: {"rms_m", "max_m", "n"}}`` for ``takeoff`` and every
    ``hover`` (merged), from the true state at the controller rate.
    """
    hx, hy = res.info["home_xy"]
    px = hx + res.mission.position_m[0]
    py = hy - res.mission.position_m[1]
    d = np.hypot(res.X[:, 0] - px, res.X[:, 1] - py)
    out = {}
    for name in ("takeoff", "hover"):
        sel = np.zeros(res.t.size, dtype=bool)
        for ph in res.truth["flights"][0]["phases"]:
            if ph["phase"] == name:
                sel |= (res.t >= ph["start_s"]) & (res.t < ph["end_s"])
        dd = d[sel]
        out[name] = {"rms_m": float(np.sqrt(np.mean(dd ** 2))), "max_m": float(dd.max()), "n": int(sel.sum())}
    return out


def excursion_study(densities=SAMPLE_DENSITIES, seeds=tuple(range(1, 9)), mission_name: str = SAMPLE_MISSION,
                    params=None) -> dict:
    """Fly the same mission and seeds at each density; horizontal excursions per phase (see :func:`excursions`).

    Returns ``{"rows": [...], "summary": {density: {phase: {metric: (mean, sd)}}},
    "paired": {density: {phase: {metric: (mean diff vs the first density, sd)}}}}``.
    Same seed = same noise and gusts, so differences are paired.
    """
    from .params import load_params

    params = params or load_params()
    mission = load_mission(name=mission_name)
    rows = []
    for d in densities:
        for s in seeds:
            res = simulate(params, mission, density_g_cm3=d, seed=s)
            ex = excursions(res)
            hov = [ph for ph in res.truth["flights"][0]["phases"] if ph["phase"] == "hover"][0]
            sel = (res.t >= hov["start_s"]) & (res.t < hov["end_s"])
            rows.append({"density_g_cm3": d, "seed": s, **{f"{ph}_{k}": v[k] for ph, v in ex.items()
                                                            for k in ("rms_m", "max_m")},
                         "hover_thrust_n": float(res.U[sel, 0].mean()),
                         "hover_tilt_rms_deg": float(np.degrees(np.sqrt(np.mean(res.X[sel, 3] ** 2
                                                                                 + res.X[sel, 4] ** 2))))})
    keys = [k for k in rows[0] if k not in ("density_g_cm3", "seed")]
    summary, paired = {}, {}
    base = [r for r in rows if r["density_g_cm3"] == densities[0]]
    for d in densities:
        rs = [r for r in rows if r["density_g_cm3"] == d]
        summary[d] = {k: (float(np.mean([r[k] for r in rs])), float(np.std([r[k] for r in rs], ddof=1)))
                      for k in keys}
        diffs = {k: np.array([r[k] - b[k] for r, b in zip(rs, base)]) for k in keys}
        paired[d] = {k: (float(v.mean()), float(v.std(ddof=1)), float(np.mean(v > 0))) for k, v in diffs.items()}
    return {"rows": rows, "summary": summary, "paired": paired, "seeds": list(seeds),
            "mission": mission_name, "params": params.name}


def _main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m logcheck.model.simulate")
    ap.add_argument("--regenerate-samples", nargs="?", const="sample_logs", metavar="DIR",
                    help="rewrite the sample logs (default directory: sample_logs)")
    ap.add_argument("--excursions", action="store_true",
                    help="print the density study of docs/simulator.md (horizontal excursions per phase)")
    args = ap.parse_args(argv)
    if args.excursions:
        st = excursion_study()
        keys = list(next(iter(st["summary"].values())))
        print(f"mission {st['mission']}, preset {st['params']}, seeds {st['seeds']}")
        print("density  " + "  ".join(f"{k:>22s}" for k in keys))
        for d, row in st["summary"].items():
            print(f"{d:7.2f}  " + "  ".join(f"{m:12.4f} +- {s:7.4f}" for m, s in row.values()))
        print("paired difference against the first density (mean, sd, fraction of seeds > 0):")
        for d, row in st["paired"].items():
            print(f"{d:7.2f}  " + "  ".join(f"{m:+9.4f} {s:6.4f} {f:4.2f}" for m, s, f in row.values()))
        return 0
    if args.regenerate_samples:
        for p in regenerate_samples(args.regenerate_samples):
            print(f"{p} ({p.stat().st_size} bytes)")
        return 0
    ap.print_help()
    return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_main())
