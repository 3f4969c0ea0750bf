"""Tethered-quadrotor dynamics of Tang et al. 2024, Section 2 (Eqs. (22)-(23)), in two variants.

State and inputs
----------------
``X = [x y z phi theta psi u v w p q r]``: ground-frame position (m, z up),
ZYX Euler angles (rad; ``R = Rz(psi) Ry(theta) Rx(phi)`` maps body to ground),
body-frame linear velocity (m/s) and body angular rates (rad/s).
``U = [U1 U2 U3 U4]`` as the paper defines them (Eq. (10)): ``U1 = sum F_i``
(N), ``U2 = F2 - F4`` (N), ``U3 = F1 - F3`` (N), ``U4 = K (F1 - F2 + F3 - F4)``
(N m) with ``K = C_Q / C_T`` (m).

Kinematics (Eq. (22), both variants)::

    [x' y' z'] = R [u v w]
    phi'   = p + (q sin(phi) + r cos(phi)) tan(theta)
    theta' = q cos(phi) - r sin(phi)
    psi'   = (q sin(phi) + r cos(phi)) / cos(theta)

``variant="consistent"`` (Newton-Euler in the body frame, the default)::

    [u' v' w'] = ( [0, 0, U1] + R^T ([0, 0, -m g] + F_c) ) / m  -  omega x [u v w]
    I omega'   = [L U2, L U3, U4]  -  omega x (I omega)

with ``F_c`` the catenary force on the aircraft (ground frame, towards the
anchor and down; :mod:`logcheck.model.cable`).

``variant="paper"`` (Eq. (23) as printed, after restoring the signs the
flattened text lost)::

    u' = [U1 (c phi s theta c psi + s phi s psi) - Tx] / m - q w + r v
    v' = [U1 (c phi s theta s psi - s phi c psi) - Ty] / m + p w - r u
    w' = [U1 c phi c theta + T sin(beta)] / m - g - p v + q u
    p' = [U2 - Iy q r + Iz q r] / Ix
    q' = [U3 - Iz p r + Ix p r] / Iy
    r' = [U4 - Ix p q + Iy p q] / Iz

i.e. thrust projected as in the ground frame but added to body-frame
accelerations, gravity along body w, no arm length in the moments, the
gyroscopic terms with the sign opposite to Euler's equations, and the cable's
vertical force ``+T sin(beta)`` pushing the aircraft *up*.  ``(Tx, Ty)`` is the
horizontal tension along the anchor-to-aircraft direction, so ``-Tx, -Ty``
pull towards the anchor (restoring).

Switches (keyword arguments; ``None`` keeps the variant's default):

``vertical_cable_sign``  ``"physical"`` (cable weight pulls down) or ``"printed"`` (``+T sin(beta)``).
``horizontal_cable_sign`` ``"physical"`` (towards the anchor) or ``"reversed"`` (away: destabilising).
``gyroscopic``           ``"physical"`` (Euler) or ``"printed"`` (Eq. (23)'s sign).
``arm_in_torque``        multiply U2, U3 by the arm length L (True) or not (Eq. (23)).
``cable``                False removes the cable force altogether.

Validation: the analytic :meth:`TetheredUAV.jacobian` is tested against central
finite differences of :meth:`TetheredUAV.rhs` at random states for every
variant and switch; the linearised vertical channel is tested against its
closed-form solution (``tests/test_model_dynamics.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from logcheck.errors import ParameterError

from .cable import cable_force_and_gradient, catenary, force_scalar
from .params import ModelParams

__all__ = ["TetheredUAV", "STATE_NAMES", "INPUT_NAMES", "rotor_forces_from_inputs", "inputs_from_rotor_forces",
           "CableForce"]

STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
INPUT_NAMES = ("U1", "U2", "U3", "U4")

_VARIANT_DEFAULTS = {
    "consistent": dict(vertical_cable_sign="physical", horizontal_cable_sign="physical", gyroscopic="physical",
                       arm_in_torque=True, cable=True),
    "paper": dict(vertical_cable_sign="printed", horizontal_cable_sign="physical", gyroscopic="printed",
                  arm_in_torque=False, cable=True),
}


# row-major positions of the Jacobian entries filled in TetheredUAV._eval (the others are structurally zero)
_JAC_PATTERN = (
    [(0, c) for c in (3, 4, 5, 6, 7, 8)] + [(1, c) for c in (3, 4, 5, 6, 7, 8)] + [(2, c) for c in (3, 4, 5, 6, 7, 8)]
    + [(3, c) for c in (3, 4, 9, 10, 11)] + [(4, c) for c in (3, 10, 11)] + [(5, c) for c in (3, 4, 10, 11)]
    + [(6, c) for c in (0, 1, 2, 3, 4, 5, 7, 8, 10, 11)] + [(7, c) for c in (0, 1, 2, 3, 4, 5, 6, 8, 9, 11)]
    + [(8, c) for c in (0, 1, 2, 3, 4, 5, 6, 7, 9, 10)]
    + [(9, 10), (9, 11), (10, 9), (10, 11), (11, 9), (11, 10)]
)
_JAC_INDEX = np.array([12 * i + j for i, j in _JAC_PATTERN])


def rotor_forces_from_inputs(U, k_m: float) -> np.ndarray:
    """Rotor thrusts ``F1..F4`` (N) from ``U1..U4`` (Eq. (10) inverted; ``k_m = C_Q/C_T`` in m)."""
    U1, U2, U3, U4 = (float(u) for u in U)
    y = U4 / (4.0 * k_m)
    return np.array([U1 / 4 + U3 / 2 + y, U1 / 4 + U2 / 2 - y, U1 / 4 - U3 / 2 + y, U1 / 4 - U2 / 2 - y])


def inputs_from_rotor_forces(F, k_m: float) -> np.ndarray:
    """``U1..U4`` from rotor thrusts ``F1..F4`` (N), Eq. (10)."""
    F1, F2, F3, F4 = (float(f) for f in F)
    return np.array([F1 + F2 + F3 + F4, F2 - F4, F1 - F3, k_m * (F1 - F2 + F3 - F4)])


@dataclass(frozen=True)
class CableForce:
    """The cable's action on the aircraft at one state.

    ``ground_n`` / ``body_n``: the physical force (N) in the ground and body
    frames; ``applied_ground_n``: the force the selected variant applies
    (differs from ``ground_n`` when a printed or reversed sign is selected);
    ``tension_n``, ``horizontal_n``, ``vertical_n`` (N), ``beta_rad``,
    ``beta1_rad``, ``arc_length_m``: see :class:`logcheck.model.cable.CatenaryState`;
    ``status``: ``taut``, ``vertical``, ``slack`` or ``weightless``.
    """

    ground_n: np.ndarray
    body_n: np.ndarray
    applied_ground_n: np.ndarray
    tension_n: float
    horizontal_n: float
    vertical_n: float
    beta_rad: float
    beta1_rad: float
    arc_length_m: float
    status: str

    def to_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}


def _rot(phi: float, theta: float, psi: float):
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return cf, sf, ct, st, cp, sp


class TetheredUAV:
    """The tethered quadrotor as an ODE ``X' = f(t, X, U)``.

    Parameters
    ----------
    params : ModelParams
        From :func:`logcheck.model.load_params`.
    variant : {"consistent", "paper"}
        See the module docstring.
    **switches
        ``vertical_cable_sign``, ``horizontal_cable_sign``, ``gyroscopic``,
        ``arm_in_torque``, ``cable`` (see the module docstring).

    Notes
    -----
    The ground is the plane z = 0; the cable is anchored at
    ``params.cable.anchor_m``.  :meth:`check_state` reports ground contact and
    divergence; integrators should stop there instead of continuing.
    """

    def __init__(self, params: ModelParams, variant: str = "consistent", **switches):
        if variant not in _VARIANT_DEFAULTS:
            raise ParameterError(f"variant: unknown model variant {variant!r} (known: consistent, paper)")
        opts = dict(_VARIANT_DEFAULTS[variant])
        for k, v in switches.items():
            if k not in opts:
                raise ParameterError(f"{k}: unknown model switch (known: {', '.join(opts)})")
            if v is not None:
                opts[k] = v
        if opts["vertical_cable_sign"] not in ("physical", "printed"):
            raise ParameterError(f"vertical_cable_sign: expected 'physical' or 'printed', got {opts['vertical_cable_sign']!r}")
        if opts["horizontal_cable_sign"] not in ("physical", "reversed"):
            raise ParameterError(f"horizontal_cable_sign: expected 'physical' or 'reversed', got {opts['horizontal_cable_sign']!r}")
        if opts["gyroscopic"] not in ("physical", "printed"):
            raise ParameterError(f"gyroscopic: expected 'physical' or 'printed', got {opts['gyroscopic']!r}")
        self.params = params
        self.variant = variant
        self.switches = opts
        u = params.uav
        self.m = u.mass_kg
        self.g = params.environment.g_m_s2
        self.L = u.arm_length_m
        self.Ix, self.Iy, self.Iz = u.ixx_kg_m2, u.iyy_kg_m2, u.izz_kg_m2
        self.K = params.rotor.k_m
        self.eps = params.cable_weight_per_m if opts["cable"] else 0.0
        self.anchor = np.asarray(params.cable.anchor_m, dtype=float)
        self._sh = 1.0 if opts["horizontal_cable_sign"] == "physical" else -1.0
        self._sv = 1.0 if opts["vertical_cable_sign"] == "physical" else -1.0
        Ix, Iy, Iz = self.Ix, self.Iy, self.Iz
        sgn = 1.0 if opts["gyroscopic"] == "physical" else -1.0
        self._c1, self._c2, self._c3 = sgn * (Iy - Iz), sgn * (Iz - Ix), sgn * (Ix - Iy)
        self._lf = self.L if opts["arm_in_torque"] else 1.0
        self._consistent = variant == "consistent"

    # ------------------------------------------------------------------
    def describe(self) -> dict:
        """Variant and switches (recorded in outputs)."""
        return {"variant": self.variant, **self.switches}

    def _cable(self, X, gradient: bool):
        """Applied cable force (with the variant's signs) as floats and its 9-tuple gradient."""
        a = self.anchor
        # no warm start: the right-hand side is a pure function of (X, U), bit for bit
        Fx, Fy, Fz, G, status, _ = force_scalar(X[0] - a[0], X[1] - a[1], X[2] - a[2], self.eps, gradient)
        sh, sv = self._sh, self._sv
        if G is not None and (sh != 1.0 or sv != 1.0):
            G = (sh * G[0], sh * G[1], sh * G[2], sh * G[3], sh * G[4], sh * G[5], sv * G[6], sv * G[7], sv * G[8])
        return sh * Fx, sh * Fy, sv * Fz, G, status

    def _eval(self, X, U, jac: bool):
        """Right-hand side (and Jacobian) with scalar arithmetic: the ODE hot path."""
        Xl = X.tolist() if isinstance(X, np.ndarray) else [float(c) for c in X]
        x_, y_, z_, phi, theta, psi, u, v, w, p, q, r = Xl
        U1, U2, U3, U4 = U.tolist() if isinstance(U, np.ndarray) else [float(c) for c in U]
        m, g = self.m, self.g
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        tt = st / ct
        # R = Rz(psi) Ry(theta) Rx(phi), body -> ground
        R00 = ct * cp; R01 = sf * st * cp - cf * sp; R02 = cf * st * cp + sf * sp  # noqa: E702
        R10 = ct * sp; R11 = sf * st * sp + cf * cp; R12 = cf * st * sp - sf * cp  # noqa: E702
        R20 = -st; R21 = sf * ct; R22 = cf * ct  # noqa: E702
        xd = R00 * u + R01 * v + R02 * w
        yd = R10 * u + R11 * v + R12 * w
        zd = R20 * u + R21 * v + R22 * w
        qs_rc = q * sf + r * cf
        phid = p + qs_rc * tt
        thd = q * cf - r * sf
        psid = qs_rc / ct
        Fx, Fy, Fz, G, _ = self._cable(Xl, jac)
        # v x omega  (= -omega x v)
        cx = v * r - w * q
        cy = w * p - u * r
        cz = u * q - v * p
        if self._consistent:
            Gx, Gy, Gz = Fx, Fy, Fz - m * g
            ax = (R00 * Gx + R10 * Gy + R20 * Gz) / m
            ay = (R01 * Gx + R11 * Gy + R21 * Gz) / m
            az = (R02 * Gx + R12 * Gy + R22 * Gz + U1) / m
        else:
            ax = (U1 * R02 + Fx) / m
            ay = (U1 * R12 + Fy) / m
            az = (U1 * R22 + Fz) / m - g
        lf = self._lf
        c1, c2, c3 = self._c1, self._c2, self._c3
        Ix, Iy, Iz = self.Ix, self.Iy, self.Iz
        f = np.array([xd, yd, zd, phid, thd, psid, ax + cx, ay + cy, az + cz,
                      (lf * U2 + c1 * q * r) / Ix, (lf * U3 + c2 * p * r) / Iy, (U4 + c3 * p * q) / Iz])
        if not jac:
            return f, None
        rot = (cf, sf, ct, st, tt, R00, R01, R02, R10, R11, R12, R20, R21, R22)
        return f, self._jacobian(rot, Xl, U1, xd, yd, qs_rc, G, Fx, Fy, Fz)

    def _jacobian(self, rot, Xl, U1, xd, yd, qs_rc, G, Fx, Fy, Fz):
        """``d X' / d X`` (12, 12) from the intermediate values of :meth:`_eval` at the same state.

        ``rot`` holds ``cos``/``sin`` of roll and pitch, ``tan(theta)`` and the
        rows of the rotation matrix; ``xd, yd`` are the ground-frame velocity,
        ``qs_rc = q sin(phi) + r cos(phi)``, ``G`` the cable force's gradient
        (``None``: no cable force) and ``Fx, Fy, Fz`` the cable force.
        """
        cf, sf, ct, st, tt, R00, R01, R02, R10, R11, R12, R20, R21, R22 = rot
        u, v, w, p, q, r = Xl[6:]
        m = self.m
        c1, c2, c3 = self._c1, self._c2, self._c3
        Ix, Iy, Iz = self.Ix, self.Iy, self.Iz
        # derivatives of R: dR/dphi = [0, R[:,2], -R[:,1]];  dR/dtheta = R S(0, cf, -sf);  dR/dpsi = S(e3) R
        # position rows
        j03 = R02 * v - R01 * w; j13 = R12 * v - R11 * w; j23 = R22 * v - R21 * w  # noqa: E702
        j04 = (-sf * R01 - cf * R02) * u + R00 * (sf * v + cf * w)
        j14 = (-sf * R11 - cf * R12) * u + R10 * (sf * v + cf * w)
        j24 = (-sf * R21 - cf * R22) * u + R20 * (sf * v + cf * w)
        j05 = -yd; j15 = xd; j25 = 0.0  # noqa: E702
        # Euler-rate rows
        c2t = ct * ct
        j33 = (q * cf - r * sf) * tt
        j34 = qs_rc / c2t
        j43 = -q * sf - r * cf
        j53 = (q * cf - r * sf) / ct
        j54 = qs_rc * st / c2t
        if G is None:
            G = (0.0,) * 9
        g00, g01, g02, g10, g11, g12, g20, g21, g22 = G
        if self._consistent:
            Gx, Gy, Gz = Fx, Fy, Fz - m * self.g
            # d(R^T G)/dpos = R^T dG/dpos
            k60 = (R00 * g00 + R10 * g10 + R20 * g20) / m
            k61 = (R00 * g01 + R10 * g11 + R20 * g21) / m
            k62 = (R00 * g02 + R10 * g12 + R20 * g22) / m
            k70 = (R01 * g00 + R11 * g10 + R21 * g20) / m
            k71 = (R01 * g01 + R11 * g11 + R21 * g21) / m
            k72 = (R01 * g02 + R11 * g12 + R21 * g22) / m
            k80 = (R02 * g00 + R12 * g10 + R22 * g20) / m
            k81 = (R02 * g01 + R12 * g11 + R22 * g21) / m
            k82 = (R02 * g02 + R12 * g12 + R22 * g22) / m
            c0G = R00 * Gx + R10 * Gy + R20 * Gz  # R[:,0] . G
            c1G = R01 * Gx + R11 * Gy + R21 * Gz
            c2G = R02 * Gx + R12 * Gy + R22 * Gz
            a63 = 0.0; a73 = c2G / m; a83 = -c1G / m  # noqa: E702
            a64 = (-sf * c1G - cf * c2G) / m; a74 = sf * c0G / m; a84 = cf * c0G / m  # noqa: E702
            # dR/dpsi^T G = R^T (Gy, -Gx, 0)
            a65 = (R00 * Gy - R10 * Gx) / m
            a75 = (R01 * Gy - R11 * Gx) / m
            a85 = (R02 * Gy - R12 * Gx) / m
        else:
            k60, k61, k62 = g00 / m, g01 / m, g02 / m
            k70, k71, k72 = g10 / m, g11 / m, g12 / m
            k80, k81, k82 = g20 / m, g21 / m, g22 / m
            um = U1 / m
            a63 = -R01 * um; a73 = -R11 * um; a83 = -R21 * um  # noqa: E702
            a64 = cf * R00 * um; a74 = cf * R10 * um; a84 = cf * R20 * um  # noqa: E702
            a65 = -R12 * um; a75 = R02 * um; a85 = 0.0  # noqa: E702
        vals = [
            j03, j04, j05, R00, R01, R02,
            j13, j14, j15, R10, R11, R12,
            j23, j24, j25, R20, R21, R22,
            j33, j34, 1.0, sf * tt, cf * tt,
            j43, cf, -sf,
            j53, j54, sf / ct, cf / ct,
            k60, k61, k62, a63, a64, a65, r, -q, -w, v,
            k70, k71, k72, a73, a74, a75, -r, p, w, -u,
            k80, k81, k82, a83, a84, a85, q, -p, -v, u,
            c1 * r / Ix, c1 * q / Ix,
            c2 * r / Iy, c2 * p / Iy,
            c3 * q / Iz, c3 * p / Iz,
        ]
        J = np.zeros(144)
        J[_JAC_INDEX] = vals
        return J.reshape(12, 12)

    # ------------------------------------------------------------------
    def rhs(self, t: float, X, U) -> np.ndarray:
        """``X'`` (12,) at state ``X`` under inputs ``U`` (see the module docstring)."""
        return self._eval(X, U, False)[0]

    def jacobian(self, t: float, X, U) -> np.ndarray:
        """Analytic ``d X' / d X`` (12, 12) at fixed ``U``."""
        return self._eval(X, U, True)[1]

    def rhs_and_jacobian(self, t: float, X, U):
        """``(rhs, jacobian)`` sharing one evaluation of the trigonometry and the catenary."""
        return self._eval(X, U, True)

    def input_matrix(self, t: float, X, U=None) -> np.ndarray:
        """``d X' / d U`` (12, 4)."""
        X = np.asarray(X, dtype=float)
        B = np.zeros((12, 4))
        if self._consistent:
            B[8, 0] = 1.0 / self.m
        else:
            cf, sf, ct, st, cp, sp = _rot(X[3], X[4], X[5])
            B[6:9, 0] = np.array([cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct]) / self.m
        B[9, 1] = self._lf / self.Ix
        B[10, 2] = self._lf / self.Iy
        B[11, 3] = 1.0 / self.Iz
        return B

    # ------------------------------------------------------------------
    def cable_force(self, X) -> CableForce:
        """The cable's force on the aircraft at state ``X`` in ground and body frames."""
        X = np.asarray(X, dtype=float)
        rel = X[0:3] - self.anchor
        st = catenary(rel[0], rel[1], rel[2], self.eps)
        F, _, _ = cable_force_and_gradient(rel, self.eps, gradient=False)
        cf, sf, ct, stt, cp, sp = _rot(X[3], X[4], X[5])
        R = (np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]])
             @ np.array([[ct, 0.0, stt], [0.0, 1.0, 0.0], [-stt, 0.0, ct]])
             @ np.array([[1.0, 0.0, 0.0], [0.0, cf, -sf], [0.0, sf, cf]]))
        applied = F * np.array([self._sh, self._sh, self._sv])
        return CableForce(ground_n=F, body_n=R.T @ F, applied_ground_n=applied, tension_n=st.tension_n,
                          horizontal_n=st.horizontal_n, vertical_n=st.vertical_n, beta_rad=st.beta_rad,
                          beta1_rad=st.beta1_rad, arc_length_m=st.arc_length_m, status=st.status)

    def hover_thrust(self, position) -> float:
        """Feed-forward ``U1`` (N) that cancels weight and the variant's vertical cable force at ``position``, level attitude."""
        pos = np.asarray(position, dtype=float)[:3]
        _, _, Fz, _, _ = self._cable(pos, False)
        return self.m * self.g - Fz

    def hover_input(self, position) -> np.ndarray:
        """``U = [hover_thrust(position), 0, 0, 0]``."""
        return np.array([self.hover_thrust(position), 0.0, 0.0, 0.0])

    def required_thrust(self, position) -> float:
        """Thrust (N) needed to carry the aircraft and the *physical* weight of the hanging cable at ``position``."""
        pos = np.asarray(position, dtype=float)[:3]
        rel = pos - self.anchor
        st = catenary(rel[0], rel[1], rel[2], self.eps)
        return self.m * self.g + st.vertical_n

    def lift_margin(self, position) -> float:
        """Maximum collective thrust minus :meth:`required_thrust` (N); negative: the aircraft cannot lift its cable."""
        return self.params.max_thrust_n - self.required_thrust(position)

    def check_state(self, X) -> str | None:
        """``None`` if ``X`` is a usable state, else ``"ground_contact"`` or ``"divergence: ..."``.

        Ground contact: z <= 0.  Divergence: a non-finite entry, |theta| within
        0.05 rad of 90 deg (the Euler-angle singularity), |phi| > pi/2 (inverted),
        speeds above 200 m/s, rates above 100 rad/s, or positions beyond 1e4 m.
        """
        X = np.asarray(X, dtype=float)
        if not np.all(np.isfinite(X)):
            return "divergence: non-finite state"
        if X[2] <= 0.0:
            return "ground_contact"
        if abs(X[4]) > math.pi / 2 - 0.05:
            return "divergence: pitch reached the Euler-angle singularity"
        if abs(X[3]) > math.pi / 2:
            return "divergence: the aircraft rolled past 90 deg"
        if np.max(np.abs(X[6:9])) > 200.0:
            return "divergence: speed above 200 m/s"
        if np.max(np.abs(X[9:12])) > 100.0:
            return "divergence: body rate above 100 rad/s"
        if np.max(np.abs(X[0:3])) > 1e4:
            return "divergence: position beyond 10 km"
        return None
