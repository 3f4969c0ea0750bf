"""The closed-loop simulation: the tethered airframe flown through a mission by the cascade controller.

:func:`simulate` steps :class:`~logcheck.model.dynamics.TetheredUAV` (the
cable attached to its ground anchor) with fixed-step classical RK4,
``substeps`` steps per controller period (default one step at ``rate_hz`` =
100 Hz, ArduCopter 3.2's main-loop rate on an APM 2.x).  Once per period the
mission's state machine decides arming and the reference, the controller of
:mod:`logcheck.model.controller` acts on the *estimated* state (truth plus
seeded Gauss-Markov and white sensor errors), and its mixed inputs are held
over the period, as an ESC update is.  Wind drag (mean wind plus gusts) and a
random turbulence torque are evaluated at the start of each step and held.
The aircraft rests on the ground (z = 0, level, at rest) until its thrust
exceeds its weight and touches down when z would become negative; a state
that stops being finite, or tilts past 1.5 rad, ends the run with an error.

Frames: the model's ground frame is x north, y west, z up (body axes
forward-left-up); the log writers of :mod:`logcheck.sim.render` convert to
ArduPilot's NED / FRD.
"""

from __future__ import annotations

import math

import numpy as np

from logcheck.errors import ParameterError
from logcheck.model.controller import CascadeController, airframe_from_params, mix_and_saturate

from .mission import Mission, check_feasible, load_mission, vertical_profile
from .result import SimResult, _truth

__all__ = ["simulate", "feasibility", "home_xy"]

#: ArduCopter 3.2 land detector: "maybe" after 0.2 s, complete after 1 s on the ground at minimum throttle.
LAND_MAYBE_S = 0.2
LAND_COMPLETE_S = 1.0


def _cable_force(params, pos):
    from logcheck.model.cable import cable_force_and_gradient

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


def _gauss_markov(rng, n, dt, sigma, tau, dims=1):
    """Stationary first-order Gauss-Markov sequences, shape (n, dims): std ``sigma``, correlation time ``tau``."""
    from scipy.signal import lfilter

    if sigma == 0.0:
        return np.zeros((n, dims))
    a = math.exp(-dt / tau)
    xi = rng.standard_normal((n, dims))
    xi[0] *= 1.0 / math.sqrt(1.0 - a * a)  # start in the stationary distribution
    return sigma * math.sqrt(1.0 - a * a) * lfilter([1.0], [1.0, -a], xi, axis=0)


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
    from logcheck.model.dynamics import TetheredUAV
    from logcheck.model.params import load_params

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
                T, f = vertical_profile(z, leg.altitude_m, rate, mission.vertical_accel_m_s2)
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
