"""The catenary tether of Tang et al. 2024, Section 2.2, with an explicit ground anchor.

Geometry and reading
--------------------
The cable is inextensible, perfectly flexible and carries its own weight
``eps = rho * s * g`` (N/m) uniformly along its arc length (the paper's
assumptions (1)-(3)).  Following the paper's boundary condition ("the angle
between the cable and the X axis is 0 at the boundary"), the vertex of the
catenary sits at the ground anchor: the cable leaves the anchor horizontally,
as it does when a ground winch pays out just the cable that hangs.  In the
vertical plane through the anchor and the aircraft, with horizontal distance
``d`` and height ``h`` of the aircraft above the anchor::

    z(x) = a * (cosh(x / a) - 1),   a = H / eps,    h = a * (cosh(d / a) - 1)

where ``H`` (N) is the horizontal tension component, constant along the cable.
At the aircraft the cable makes the angle ``beta`` with the horizontal,
``tan(beta) = sinh(d / a)``; the vertical component of the tension is the weight
of the hanging arc, ``V = eps * S`` with ``S = a * sinh(d / a) = sqrt(h^2 + 2 a h)``,
and the tension magnitude is ``T = H + eps * h`` (the paper's Eq. (19)).

The force of the cable *on the aircraft* points from the aircraft down the
cable: horizontally towards the anchor with magnitude ``H`` and downwards with
magnitude ``V``.

Limits
------
* vertical cable (``d -> 0`` with ``h > 0``): ``a -> 0``, ``H -> 0``, ``V -> eps*h``.
  The horizontal stiffness ``H / d ~ eps / ln(2 h / a)`` tends to zero only
  logarithmically; at exactly ``d = 0`` the limit value 0 is used.
* slack cable (``h <= 0``: the aircraft at or below the anchor height): the
  cable lies on the ground and exerts no force (``status = "slack"``).
* weightless cable (``eps = 0``): no force.

The arc length ``S`` is the cable the winch must have paid out; :func:`catenary`
reports it so callers can compare it with the cable length available.

Validation: tests check ``h = a (cosh(d/a) - 1)`` to 1e-12 relative over
``h/d`` in [1e-6, 1e8], ``T = H + eps h`` and ``T^2 = H^2 + V^2``, the
vertical limit, the arc length against a numerical quadrature of
``sqrt(1 + z'(x)^2)``, the horizontal balance ``H = T cos(beta)`` and the
analytic gradient against central finite differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CatenaryState", "solve_span_parameter", "catenary", "cable_force_and_gradient"]

_LN2 = math.log(2.0)


def _log_g(s: float) -> float:
    """ln((cosh s - 1)/s) for s > 0, without overflow or cancellation."""
    # cosh s - 1 = 2 sinh^2(s/2);  ln sinh y = y + ln(-expm1(-2y)) - ln 2
    y = 0.5 * s
    ln_sinh = y + math.log(-math.expm1(-2.0 * y)) - _LN2
    return _LN2 + 2.0 * ln_sinh - math.log(s)


def solve_span_parameter(d: float, h: float, s_guess: float | None = None) -> float:
    """Solve ``h = (d/s) * (cosh(s) - 1)`` for ``s = d / a`` (dimensionless).

    Parameters
    ----------
    d : float
        Horizontal distance from the anchor to the aircraft (m), > 0.
    h : float
        Height of the aircraft above the anchor (m), > 0.
    s_guess : float, optional
        A starting value (e.g. the previous solution along a trajectory).

    Returns
    -------
    float
        ``s = d / a`` with ``a = H / eps`` the catenary parameter (m).

    Notes
    -----
    ``g(s) = (cosh s - 1)/s`` increases monotonically from 0 to infinity, so the
    root is unique.  Newton's method on ``ln g(s) = ln(h/d)`` (a concave,
    increasing function) from an asymptotic initial guess converges in a few
    steps over the whole range ``h/d`` in [1e-12, 1e12]; a bisection safeguard
    keeps every iterate inside the current bracket.
    """
    r = h / d
    target = math.log(r)
    # initial guess: g(s) ~ s/2 for small s, ~ e^s / (2 s) for large s
    if s_guess is not None and s_guess > 0.0 and math.isfinite(s_guess):
        s = s_guess
    elif r < 0.5:
        s = 2.0 * r
    else:
        L = math.log(2.0 * r)
        s = L + math.log(L + 1.0)
        s = max(s, 1e-3)
    lo, hi = 0.0, math.inf
    for _ in range(100):
        y = 0.5 * s
        em = math.expm1(-s)          # e^{-s} - 1
        # ln((cosh s - 1)/s) = ln(2 sinh^2(s/2) / s) = s + 2 ln(1 - e^{-s}) - ln 2 - ln s
        f = s + 2.0 * math.log(-em) - _LN2 - math.log(s) - target
        if f == 0.0:
            break
        if f > 0.0:
            hi = s
        else:
            lo = s
        if y < 1e-4:
            df = 1.0 / (2.0 * y) + y / 3.0 - y ** 3 / 45.0  # coth(y) - 1/s, small-y series
        else:
            df = (2.0 + em) / (-em) - 1.0 / s   # coth(s/2) = (1 + e^{-s}) / (1 - e^{-s})
        step = f / df
        s_new = s - step
        if not (lo < s_new < hi):
            s_new = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * s + 1.0
        elif abs(step) <= 1e-9 * s:
            # quadratic convergence: the next error is ~ step^2, below rounding
            s = s_new
            break
        s = s_new
    return s


@dataclass(frozen=True)
class CatenaryState:
    """The cable's state at one aircraft position.

    Attributes
    ----------
    status : str
        ``"taut"`` (a hanging catenary), ``"vertical"`` (d = 0), ``"slack"``
        (aircraft at or below the anchor: the cable lies on the ground) or
        ``"weightless"`` (eps = 0).
    horizontal_n : float
        ``H``, horizontal tension component (N).
    vertical_n : float
        ``V``, vertical component at the aircraft = weight of the hanging arc (N).
    tension_n : float
        ``T`` at the aircraft (N); equals ``H + eps h``.
    beta_rad : float
        Angle of the cable with the horizontal at the aircraft (rad).
    beta1_rad : float
        Azimuth of the aircraft seen from the anchor, measured from the ground
        Y axis towards X, so that the paper's ``T cos(beta) sin(beta1)`` and
        ``T cos(beta) cos(beta1)`` are the X and Y components of the tension
        along the anchor-to-aircraft direction (rad).
    arc_length_m : float
        Length of the hanging cable from the anchor to the aircraft (m).
    a_m : float
        Catenary parameter ``H / eps`` (m).
    d_m, h_m : float
        Horizontal distance and height of the aircraft relative to the anchor (m).
    """

    status: str
    horizontal_n: float
    vertical_n: float
    tension_n: float
    beta_rad: float
    beta1_rad: float
    arc_length_m: float
    a_m: float
    d_m: float
    h_m: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _geometry(dx: float, dy: float, h: float, eps: float, s_guess: float | None = None):
    """Return (status, d, a, a_d, a_h, s) where a_d = da/dd and a_h = da/dh."""
    d = math.hypot(dx, dy)
    if eps <= 0.0:
        return "weightless", d, 0.0, 0.0, 0.0, None
    if h <= 0.0:
        return "slack", d, 0.0, 0.0, 0.0, None
    if d <= 1e-12 * h:
        return "vertical", d, 0.0, 0.0, 0.0, None
    s = solve_span_parameter(d, h, s_guess)
    a = d / s
    # implicit differentiation of F(a, d, h) = a (cosh(d/a) - 1) - h = 0
    #   F_a = cosh s - 1 - s sinh s  (< 0),  F_d = sinh s,  F_h = -1
    if s < 20.0:
        ch1 = 2.0 * math.sinh(0.5 * s) ** 2
        sh = math.sinh(s)
        Fa = ch1 - s * sh
        a_d = -sh / Fa
        a_h = 1.0 / Fa
    else:  # scale numerator and denominator by 2 e^{-s}
        e1 = math.exp(-s)
        e2 = e1 * e1
        den = 1.0 + e2 - 2.0 * e1 - s * (1.0 - e2)
        a_d = -(1.0 - e2) / den
        a_h = 2.0 * e1 / den
    return "taut", d, a, a_d, a_h, s


def catenary(dx: float, dy: float, h: float, eps: float) -> CatenaryState:
    """Solve the anchored catenary for an aircraft at ``(dx, dy, h)`` from the anchor.

    Parameters
    ----------
    dx, dy : float
        Ground-frame horizontal offsets of the aircraft from the anchor (m).
    h : float
        Height of the aircraft above the anchor (m).
    eps : float
        Cable weight per unit length (N/m), ``rho * s * g``.

    Returns
    -------
    CatenaryState
    """
    status, d, a, _, _, _ = _geometry(dx, dy, h, eps)
    beta1 = math.atan2(dx, dy) if d > 0 else 0.0
    if status in ("slack", "weightless"):
        return CatenaryState(status, 0.0, 0.0, 0.0, 0.0, beta1, max(d, 0.0) if status == "slack" else math.hypot(d, max(h, 0.0)), a, d, h)
    if status == "vertical":
        return CatenaryState(status, 0.0, eps * h, eps * h, math.pi / 2, beta1, h, 0.0, d, h)
    S = math.sqrt(h * h + 2.0 * a * h)
    H = eps * a
    V = eps * S
    return CatenaryState(status, H, V, H + eps * h, math.atan2(V, H), beta1, S, a, d, h)


def force_scalar(dx: float, dy: float, h: float, eps: float, gradient: bool, s_guess: float | None = None):
    """Scalar core of :func:`cable_force_and_gradient` (plain floats, for the ODE hot path).

    Returns ``(Fx, Fy, Fz, G, status, s)`` with ``G`` a row-major 9-tuple
    ``dF_i/d rel_j`` (or None) and ``s`` the span parameter (a warm start for the next call).
    """
    status, d, a, a_d, a_h, s = _geometry(dx, dy, h, eps, s_guess)
    if status in ("slack", "weightless"):
        return 0.0, 0.0, 0.0, ((0.0,) * 9 if gradient else None), status, s
    if status == "vertical":
        G = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -eps) if gradient else None
        return 0.0, 0.0, -eps * h, G, status, s
    ex, ey = dx / d, dy / d
    S = math.sqrt(h * h + 2.0 * a * h)
    Fx = -eps * a * ex
    Fy = -eps * a * ey
    Fz = -eps * S
    if not gradient:
        return Fx, Fy, Fz, None, status, s
    ad = a / d
    # horizontal: F_h = -eps * a(d, h) * e,  e = (dx, dy)/d
    g00 = -eps * (a_d * ex * ex + ad * (1.0 - ex * ex))
    g01 = -eps * (a_d - ad) * ex * ey
    g11 = -eps * (a_d * ey * ey + ad * (1.0 - ey * ey))
    g02 = -eps * a_h * ex
    g12 = -eps * a_h * ey
    # vertical: V = eps * sqrt(h^2 + 2 a h)
    dS_dd = h * a_d / S
    g20 = -eps * dS_dd * ex
    g21 = -eps * dS_dd * ey
    g22 = -eps * (h + a + h * a_h) / S
    return Fx, Fy, Fz, (g00, g01, g02, g01, g11, g12, g20, g21, g22), status, s


def cable_force_and_gradient(rel: np.ndarray | tuple, eps: float, gradient: bool = True):
    """Force of the cable on the aircraft (ground frame) and its gradient.

    Parameters
    ----------
    rel : array_like, shape (3,)
        Aircraft position minus anchor position, ground frame, z up (m).
    eps : float
        Cable weight per unit length (N/m).
    gradient : bool
        Also return the 3x3 Jacobian ``dF/d(rel)``.

    Returns
    -------
    F : ndarray, shape (3,)
        ``(-H dx/d, -H dy/d, -V)`` (N): towards the anchor and down.
    G : ndarray, shape (3, 3) or None
        ``G[i, j] = dF_i / d rel_j`` (N/m).  At ``d = 0`` the horizontal rows and
        columns take their limit value 0.
    status : str
        As :attr:`CatenaryState.status`.
    """
    Fx, Fy, Fz, G, status, _ = force_scalar(float(rel[0]), float(rel[1]), float(rel[2]), eps, gradient)
    F = np.array([Fx, Fy, Fz])
    return F, (np.array(G).reshape(3, 3) if G is not None else None), status
