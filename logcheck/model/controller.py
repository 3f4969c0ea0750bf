"""A cascaded multicopter flight controller of the kind ArduCopter runs.

The cascade, outer to inner (as in ArduCopter 3.2's ``AC_PosControl`` and
``AC_AttitudeControl``, re-expressed in SI units):

* **position -> velocity**: P on the horizontal and vertical position error
  (``pos_xy_p``, ``pos_z_p``), plus the trajectory's velocity feed-forward,
  limited to ``vel_xy_max`` / ``climb_max`` / ``descent_max``;
* **velocity -> acceleration**: PID on the horizontal velocity error
  (``vel_xy_p/i/d``, integrator limited to ``vel_xy_imax`` m/s^2), P on the
  vertical velocity error (``vel_z_p``);
* **vertical acceleration -> thrust**: feed-forward ``m (g + a_target)`` plus
  a PI loop on the acceleration error measured by the IMU (``accel_z_p/i``);
  the integrator is what learns an unknown steady load such as the cable's
  weight, as ArduCopter's throttle integrator would; angle boost divides the
  thrust by ``cos(roll) cos(pitch)``;
* **acceleration -> lean angles**: ``pitch = atan(a_fwd / g)``,
  ``roll = atan(-a_left cos(pitch) / g)`` in the heading frame, limited to
  ``angle_max``;
* **angle -> rate**: P on the Euler-angle error (``ang_rp_p``, ``ang_yaw_p``),
  converted to body rates and limited to ``rate_rp_max`` / ``rate_yaw_max``;
* **rate -> torque**: PID on the body-rate error (``rate_rp_p/i/d``,
  ``rate_yaw_p/i``), output as angular acceleration times inertia.

Frames are the model's: ground frame x, y, z with z up, ZYX Euler angles
(phi, theta, psi), body rates (p, q, r), thrust along body +z.  The output
``U = [U1 U2 U3 U4]`` (total thrust N; roll, pitch, yaw torque N m) is then
passed through :func:`mix_and_saturate`, which converts it to four rotor
thrusts, clips them to ``[f_idle, f_max]`` (yaw authority is given up first,
then roll/pitch are scaled down, as ArduCopter's motor mixer prioritises
them) and converts back.

The default gains were chosen for the default F450 preset (1.37 kg, inertias
~0.01-0.02 kg m^2): they give a rate-loop bandwidth of ~25 rad/s, an angle loop
of 6 rad/s and a position loop of 1 rad/s.  They were checked in closed loop by
``tests/test_simulate.py``: in still air without noise the hover converges to
within 5 mm of the target with thrust = weight + cable weight (to 1e-4), and
with wind and noise the hover RMS position error stays below 1.5 m and the
lean below 15 deg, in both model variants.  They are not ArduCopter's numeric
parameter values, whose units are PWM/centidegree-scaled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass
class ControllerGains:
    """Gains and limits of the cascade (SI units; angles in radians)."""

    pos_xy_p: float = 1.0        #: 1/s, position error -> velocity target
    vel_xy_p: float = 1.6        #: 1/s, velocity error -> acceleration
    vel_xy_i: float = 0.5        #: 1/s^2
    vel_xy_d: float = 0.05       #: -, on the measured velocity derivative
    vel_xy_imax: float = 3.0     #: m/s^2
    vel_xy_max: float = 5.0      #: m/s
    accel_xy_max: float = 5.0    #: m/s^2
    pos_z_p: float = 1.0         #: 1/s
    vel_z_p: float = 4.0         #: 1/s
    accel_z_p: float = 0.5       #: -
    accel_z_i: float = 1.5       #: 1/s
    accel_z_imax: float = 12.0   #: m/s^2, integrator limit (load learned as acceleration)
    climb_max: float = 2.5       #: m/s
    descent_max: float = 1.5     #: m/s
    angle_max: float = math.radians(30.0)   #: rad, lean-angle limit
    ang_rp_p: float = 6.0        #: 1/s
    ang_yaw_p: float = 3.0       #: 1/s
    rate_rp_max: float = math.radians(180.0)   #: rad/s
    rate_yaw_max: float = math.radians(60.0)   #: rad/s
    rate_rp_p: float = 25.0      #: 1/s, rate error -> angular acceleration
    rate_rp_i: float = 10.0      #: 1/s^2
    rate_rp_d: float = 0.3       #: -
    rate_rp_imax: float = 10.0   #: rad/s^2
    rate_yaw_p: float = 8.0      #: 1/s
    rate_yaw_i: float = 1.0      #: 1/s^2
    rate_yaw_imax: float = 2.0   #: rad/s^2
    accel_filter_hz: float = 20.0   #: low-pass on the measured vertical acceleration
    dterm_filter_hz: float = 20.0   #: low-pass on the rate derivative

    @classmethod
    def from_dict(cls, table: dict, where: str = "controller") -> "ControllerGains":
        """Build from a TOML table; unknown keys or negative values raise ``ParameterError``."""
        from logcheck.errors import ParameterError

        known = {f.name for f in fields(cls)}
        out = cls()
        for key, value in table.items():
            if key not in known:
                raise ParameterError(f"{where}.{key}: unknown controller gain (known: {', '.join(sorted(known))})")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ParameterError(f"{where}.{key}: must be a finite number >= 0, got {value!r}")
            setattr(out, key, float(value))
        return out

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class Airframe:
    """What the controller and mixer need to know about the aircraft.

    The inputs follow the paper's Eq. (10): ``U1 = F1 + F2 + F3 + F4``,
    ``U2 = F2 - F4``, ``U3 = F1 - F3`` (N), ``U4 = K (F1 - F2 + F3 - F4)`` (N m).
    The roll/pitch torque the dynamics apply is ``torque_arm_m * U2`` /
    ``torque_arm_m * U3``: the arm length L in the consistent variant, 1 in the
    paper's printed Eq. (23), which has no L.
    """

    mass_kg: float
    g: float
    ixx: float
    iyy: float
    izz: float
    torque_arm_m: float
    yaw_k: float
    f_max_n: float    #: maximum thrust of one rotor
    f_idle_n: float = 0.0   #: thrust with the motors armed at minimum (spin-armed)

    @property
    def thrust_max_n(self) -> float:
        return 4.0 * self.f_max_n


def airframe_from_params(params, variant: str = "consistent") -> Airframe:
    """The controller's view of a :class:`~logcheck.model.params.ModelParams` (idle thrust 3% of maximum)."""
    fmax = params.rotor.max_thrust_per_rotor_n
    return Airframe(
        mass_kg=params.uav.mass_kg, g=params.environment.g_m_s2,
        ixx=params.uav.ixx_kg_m2, iyy=params.uav.iyy_kg_m2, izz=params.uav.izz_kg_m2,
        torque_arm_m=params.uav.arm_length_m if variant == "consistent" else 1.0, yaw_k=params.rotor.k_m,
        f_max_n=fmax, f_idle_n=0.03 * fmax,
    )


def mix_and_saturate(U, af: Airframe):
    """Convert ``U`` to rotor thrusts, clip them to ``[f_idle, f_max]``, and return ``(U_applied, F, saturated)``.

    Yaw is given up first, then roll/pitch are scaled down together until the
    rotors fit around the collective (ArduCopter's mixer prioritises attitude
    the same way); a collective outside ``[4 f_idle, 4 f_max]`` is clipped.
    ``saturated`` is true when anything had to give.  Checked in
    ``tests/test_simulate.py``: unsaturated inputs round-trip exactly, and every
    output rotor thrust lies in ``[f_idle, f_max]``.
    """
    U1, U2, U3, U4 = U
    lo, hi = af.f_idle_n, af.f_max_n
    base = U1 / 4.0
    a2 = U2 / 2.0
    a3 = U3 / 2.0
    y = U4 / (4.0 * af.yaw_k)
    sat = False
    if base > hi or base < lo:
        base = min(max(base, lo), hi)
        sat = True
    head = min(hi - base, base - lo)
    rp = max(abs(a2), abs(a3))
    if rp > head:
        s = head / rp if rp > 0 else 0.0
        a2 *= s
        a3 *= s
        rp = head
        sat = True
    ymax = max(head - rp, 0.0)
    if abs(y) > ymax:
        y = math.copysign(ymax, y)
        sat = True
    F = (base + a3 + y, base + a2 - y, base - a3 + y, base - a2 - y)
    Ua = (F[0] + F[1] + F[2] + F[3], F[1] - F[3], F[0] - F[2], af.yaw_k * (F[0] - F[1] + F[2] - F[3]))
    return Ua, F, sat


def _clip(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class CascadeController:
    """Stateful cascaded controller, stepped at a fixed rate ``dt``.

    Parameters
    ----------
    airframe : Airframe
    gains : ControllerGains, optional
    dt : float
        Controller period, s (the simulator uses 1/400 s, APM's fast loop rate
        for the attitude controller).

    Call :meth:`update` once per step with the *estimated* state; it returns the
    desired ``U`` and stores the intermediate targets (``self.targets``) that the
    logs record (desired roll/pitch/yaw, desired velocities and accelerations,
    desired altitude and climb rate).
    """

    def __init__(self, airframe: Airframe, gains: ControllerGains | None = None, dt: float = 1.0 / 400.0):
        self.af = airframe
        self.k = gains or ControllerGains()
        self.dt = dt
        self.reset()

    def reset(self) -> None:
        """Zero every integrator and filter (ArduCopter resets them while landed)."""
        self.i_vx = self.i_vy = 0.0
        self.i_az = 0.0
        self.i_p = self.i_q = self.i_r = 0.0
        self.az_f = 0.0
        self.prev_vx = self.prev_vy = None
        self.prev_rate = None
        self.d_p = self.d_q = 0.0
        self.targets = {
            "roll": 0.0, "pitch": 0.0, "yaw": 0.0,
            "vx": 0.0, "vy": 0.0, "ax": 0.0, "ay": 0.0,
            "z": 0.0, "vz": 0.0, "thrust": 0.0,
        }

    def update(self, est, ref, active: bool = True):
        """One controller step.

        Parameters
        ----------
        est : dict
            Estimated state: ``x, y, z`` (m), ``vx, vy, vz`` (m/s, ground frame),
            ``phi, theta, psi`` (rad), ``p, q, r`` (rad/s), ``az`` (m/s^2,
            measured vertical acceleration in the ground frame, gravity removed).
        ref : dict
            Trajectory reference: ``x, y, z`` (m), ``vx, vy, vz`` (m/s
            feed-forward), ``psi`` (rad).  ``z = None`` means vertical-velocity
            control only (``vz`` is then the climb-rate target, as in LAND).
        active : bool
            False while landed or disarmed: integrators are held at zero and the
            thrust output is zero (the mixer then applies idle thrust).

        Returns
        -------
        tuple of float
            ``(U1, U2, U3, U4)`` before saturation.
        """
        k, af, dt = self.k, self.af, self.dt
        if not active:
            self.reset()
            self.targets["yaw"] = ref.get("psi", 0.0)
            return (0.0, 0.0, 0.0, 0.0)
        g = af.g
        # ---- horizontal position -> velocity -> acceleration
        vx_t = ref.get("vx", 0.0) + k.pos_xy_p * (ref["x"] - est["x"])
        vy_t = ref.get("vy", 0.0) + k.pos_xy_p * (ref["y"] - est["y"])
        vn = math.hypot(vx_t, vy_t)
        if vn > k.vel_xy_max:
            vx_t *= k.vel_xy_max / vn
            vy_t *= k.vel_xy_max / vn
        ex, ey = vx_t - est["vx"], vy_t - est["vy"]
        dvx = 0.0 if self.prev_vx is None else (est["vx"] - self.prev_vx) / dt
        dvy = 0.0 if self.prev_vy is None else (est["vy"] - self.prev_vy) / dt
        self.prev_vx, self.prev_vy = est["vx"], est["vy"]
        self.i_vx = _clip(self.i_vx + k.vel_xy_i * ex * dt, -k.vel_xy_imax, k.vel_xy_imax)
        self.i_vy = _clip(self.i_vy + k.vel_xy_i * ey * dt, -k.vel_xy_imax, k.vel_xy_imax)
        ax_t = k.vel_xy_p * ex + self.i_vx - k.vel_xy_d * dvx
        ay_t = k.vel_xy_p * ey + self.i_vy - k.vel_xy_d * dvy
        an = math.hypot(ax_t, ay_t)
        amax = min(k.accel_xy_max, g * math.tan(k.angle_max))
        if an > amax:
            ax_t *= amax / an
            ay_t *= amax / an
        # ---- acceleration -> lean angles (heading frame)
        psi_t = ref.get("psi", 0.0)
        cps, sps = math.cos(est["psi"]), math.sin(est["psi"])
        a_fwd = ax_t * cps + ay_t * sps
        a_left = -ax_t * sps + ay_t * cps
        theta_t = _clip(math.atan2(a_fwd, g), -k.angle_max, k.angle_max)
        phi_t = _clip(math.atan2(-a_left * math.cos(theta_t), g), -k.angle_max, k.angle_max)
        # ---- vertical position -> velocity -> acceleration -> thrust
        if ref.get("z") is None:
            vz_t = ref.get("vz", 0.0)
            z_t = est["z"]
        else:
            z_t = ref["z"]
            vz_t = ref.get("vz", 0.0) + k.pos_z_p * (z_t - est["z"])
        vz_t = _clip(vz_t, -k.descent_max, k.climb_max)
        az_t = k.vel_z_p * (vz_t - est["vz"])
        a_lp = 1.0 - math.exp(-2.0 * math.pi * k.accel_filter_hz * dt)
        self.az_f += a_lp * (est["az"] - self.az_f)
        eaz = az_t - self.az_f
        self.i_az = _clip(self.i_az + k.accel_z_i * eaz * dt, -k.accel_z_imax, k.accel_z_imax)
        tilt = max(math.cos(est["phi"]) * math.cos(est["theta"]), 0.5)
        thrust = af.mass_kg * (g + az_t + k.accel_z_p * eaz + self.i_az) / tilt
        thrust = _clip(thrust, 0.0, af.thrust_max_n)
        # ---- angle -> body-rate targets
        e_phi = phi_t - est["phi"]
        e_theta = theta_t - est["theta"]
        e_psi = _wrap(psi_t - est["psi"])
        dphi = k.ang_rp_p * e_phi
        dtheta = k.ang_rp_p * e_theta
        dpsi = _clip(k.ang_yaw_p * e_psi, -k.rate_yaw_max, k.rate_yaw_max)
        sph, cph = math.sin(est["phi"]), math.cos(est["phi"])
        sth, cth = math.sin(est["theta"]), math.cos(est["theta"])
        p_t = _clip(dphi - dpsi * sth, -k.rate_rp_max, k.rate_rp_max)
        q_t = _clip(dtheta * cph + dpsi * sph * cth, -k.rate_rp_max, k.rate_rp_max)
        r_t = _clip(-dtheta * sph + dpsi * cph * cth, -k.rate_yaw_max, k.rate_yaw_max)
        # ---- rate PID -> torques
        ep, eq, er = p_t - est["p"], q_t - est["q"], r_t - est["r"]
        d_lp = 1.0 - math.exp(-2.0 * math.pi * k.dterm_filter_hz * dt)
        if self.prev_rate is not None:
            self.d_p += d_lp * ((self.prev_rate[0] - est["p"]) / dt - self.d_p)
            self.d_q += d_lp * ((self.prev_rate[1] - est["q"]) / dt - self.d_q)
        self.prev_rate = (est["p"], est["q"], est["r"])
        self.i_p = _clip(self.i_p + k.rate_rp_i * ep * dt, -k.rate_rp_imax, k.rate_rp_imax)
        self.i_q = _clip(self.i_q + k.rate_rp_i * eq * dt, -k.rate_rp_imax, k.rate_rp_imax)
        self.i_r = _clip(self.i_r + k.rate_yaw_i * er * dt, -k.rate_yaw_imax, k.rate_yaw_imax)
        alpha_p = k.rate_rp_p * ep + self.i_p + k.rate_rp_d * self.d_p
        alpha_q = k.rate_rp_p * eq + self.i_q + k.rate_rp_d * self.d_q
        alpha_r = k.rate_yaw_p * er + self.i_r
        t = self.targets
        t["roll"], t["pitch"], t["yaw"] = phi_t, theta_t, psi_t
        t["vx"], t["vy"], t["ax"], t["ay"] = vx_t, vy_t, ax_t, ay_t
        t["z"], t["vz"], t["thrust"] = z_t, vz_t, thrust
        lf = af.torque_arm_m
        return (thrust, af.ixx * alpha_p / lf, af.iyy * alpha_q / lf, af.izz * alpha_r)
