"""TetheredUAV: analytic Jacobian vs finite differences, equilibria, frames, switches, state checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from logcheck.errors import ParameterError
from logcheck.model import TetheredUAV, load_params
from logcheck.model.dynamics import inputs_from_rotor_forces, rotor_forces_from_inputs

SWITCH_SETS = [
    ("consistent", {}),
    ("consistent", {"horizontal_cable_sign": "reversed"}),
    ("consistent", {"vertical_cable_sign": "printed", "gyroscopic": "printed", "arm_in_torque": False}),
    ("paper", {}),
    ("paper", {"vertical_cable_sign": "physical", "horizontal_cable_sign": "reversed"}),
    ("paper", {"gyroscopic": "physical", "arm_in_torque": True, "cable": False}),
]


@pytest.fixture(scope="module")
def params():
    return load_params("f450-tethered").with_density(1.38)


def _fd_jacobian(uav, X, U, h=1e-6):
    J = np.zeros((12, 12))
    for j in range(12):
        e = np.zeros(12)
        e[j] = h * max(1.0, abs(X[j]))
        J[:, j] = (uav.rhs(0.0, X + e, U) - uav.rhs(0.0, X - e, U)) / (2 * e[j])
    return J


@pytest.mark.parametrize("variant,switches", SWITCH_SETS)
def test_analytic_jacobian_matches_finite_differences(params, variant, switches):
    uav = TetheredUAV(params, variant, **switches)
    rng = np.random.default_rng(42)
    for _ in range(15):
        X = rng.normal(scale=0.6, size=12)
        X[0:3] = [rng.uniform(-8, 8), rng.uniform(-8, 8), rng.uniform(0.5, 30)]
        X[4] = rng.uniform(-1.2, 1.2)
        U = np.array([rng.uniform(5, 25), rng.normal(), rng.normal(), rng.normal(scale=0.1)])
        J = uav.jacobian(0.0, X, U)
        Jn = _fd_jacobian(uav, X, U)
        np.testing.assert_allclose(J, Jn, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(Jn).max()))
        f2, J2 = uav.rhs_and_jacobian(0.0, X, U)
        np.testing.assert_array_equal(f2, uav.rhs(0.0, X, U))
        np.testing.assert_array_equal(J2, J)


@pytest.mark.parametrize("variant,switches", SWITCH_SETS)
def test_input_matrix_matches_finite_differences(params, variant, switches):
    uav = TetheredUAV(params, variant, **switches)
    X = np.array([3.0, -1.0, 12.0, 0.2, -0.3, 0.7, 0.5, -0.2, 0.1, 0.3, -0.1, 0.2])
    U = np.array([14.0, 0.3, -0.2, 0.01])
    B = uav.input_matrix(0.0, X, U)
    Bn = np.zeros((12, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = 1e-6
        Bn[:, j] = (uav.rhs(0.0, X, U + e) - uav.rhs(0.0, X, U - e)) / 2e-6
    np.testing.assert_allclose(B, Bn, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("variant", ["consistent", "paper"])
def test_hover_feedforward_is_an_equilibrium(params, variant):
    uav = TetheredUAV(params, variant)
    X = np.zeros(12)
    X[0:3] = [0.0, 0.0, 15.0]  # anchor at the origin: vertical cable
    U = uav.hover_input(X[:3])
    np.testing.assert_allclose(uav.rhs(0.0, X, U), 0.0, atol=1e-12)
    eps = params.cable_weight_per_m
    expected = params.weight_n + (eps * 15.0 if variant == "consistent" else -eps * 15.0)
    assert U[0] == pytest.approx(expected, rel=1e-12)
    # the lift needed is physical in both variants
    assert uav.required_thrust(X[:3]) == pytest.approx(params.weight_n + eps * 15.0, rel=1e-12)


def test_consistent_variant_rotates_gravity_and_cable_into_the_body_frame(params):
    uav = TetheredUAV(params, "consistent")
    phi, theta, psi = 0.3, -0.2, 1.1
    X = np.zeros(12)
    X[0:6] = [2.0, 1.0, 10.0, phi, theta, psi]
    U = np.array([12.0, 0.0, 0.0, 0.0])
    cf = uav.cable_force(X)
    # body-frame specific force rotated back to the ground frame must be thrust + gravity + cable
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    acc_body = uav.rhs(0.0, X, U)[6:9]  # zero velocities: no Coriolis term
    acc_ground = R @ acc_body
    expected = (R @ np.array([0, 0, U[0]]) + np.array([0, 0, -params.weight_n]) + cf.ground_n) / params.uav.mass_kg
    np.testing.assert_allclose(acc_ground, expected, atol=1e-12)
    np.testing.assert_allclose(cf.body_n, R.T @ cf.ground_n, atol=1e-14)
    # position kinematics: ground velocity = R * body velocity
    X[6:9] = [1.0, -0.5, 0.3]
    np.testing.assert_allclose(uav.rhs(0.0, X, U)[0:3], R @ X[6:9], atol=1e-12)


def test_euler_equations_and_the_printed_gyroscopic_sign(params):
    X = np.zeros(12)
    X[2] = 5.0
    X[9:12] = [0.4, -0.7, 1.3]
    p, q, r = X[9:12]
    U = np.array([13.0, 0.2, -0.1, 0.05])
    Ix, Iy, Iz = params.uav.ixx_kg_m2, params.uav.iyy_kg_m2, params.uav.izz_kg_m2
    L = params.uav.arm_length_m
    phys = TetheredUAV(params, "consistent").rhs(0.0, X, U)[9:12]
    I = np.diag([Ix, Iy, Iz])
    w = X[9:12]
    expected = np.linalg.solve(I, np.array([L * U[1], L * U[2], U[3]]) - np.cross(w, I @ w))
    np.testing.assert_allclose(phys, expected, rtol=1e-12)
    printed = TetheredUAV(params, "paper").rhs(0.0, X, U)[9:12]
    # Eq. (23) as printed: p' = (U2 - Iy q r + Iz q r)/Ix, etc.
    np.testing.assert_allclose(printed, [(U[1] - Iy * q * r + Iz * q * r) / Ix, (U[2] - Iz * p * r + Ix * p * r) / Iy,
                                         (U[3] - Ix * p * q + Iy * p * q) / Iz], rtol=1e-12)


def test_paper_vertical_sign_pushes_up(params):
    X = np.zeros(12)
    X[2] = 10.0
    U = np.array([params.weight_n, 0, 0, 0])
    eps = params.cable_weight_per_m
    m = params.uav.mass_kg
    assert TetheredUAV(params, "paper").rhs(0, X, U)[8] == pytest.approx(+eps * 10.0 / m, rel=1e-12)
    assert TetheredUAV(params, "consistent").rhs(0, X, U)[8] == pytest.approx(-eps * 10.0 / m, rel=1e-12)
    assert TetheredUAV(params, "paper", vertical_cable_sign="physical").rhs(0, X, U)[8] == pytest.approx(-eps * 10 / m)


def test_rotor_mixing_round_trip(params):
    K = params.rotor.k_m
    F = np.array([3.1, 3.6, 2.9, 3.3])
    U = inputs_from_rotor_forces(F, K)
    assert U[0] == pytest.approx(F.sum()) and U[1] == pytest.approx(F[1] - F[3]) and U[2] == pytest.approx(F[0] - F[2])
    np.testing.assert_allclose(rotor_forces_from_inputs(U, K), F, rtol=1e-12)


def test_state_checks(params):
    uav = TetheredUAV(params)
    X = np.zeros(12)
    X[2] = 3.0
    assert uav.check_state(X) is None
    X[2] = -0.01
    assert uav.check_state(X) == "ground_contact"
    X[2] = 3.0
    X[4] = math.pi / 2 - 0.01
    assert uav.check_state(X).startswith("divergence")
    X[4] = 0.0
    X[6] = np.nan
    assert uav.check_state(X).startswith("divergence")
    heavy = load_params("tang2024-table1")
    assert TetheredUAV(heavy).lift_margin([0.0, 0.0, 10.0]) < 0  # 18 N/m of cable


def test_bad_variant_and_switches(params):
    with pytest.raises(ParameterError, match="variant"):
        TetheredUAV(params, "matlab")
    with pytest.raises(ParameterError, match="vertical_cable_sign"):
        TetheredUAV(params, vertical_cable_sign="up")
    with pytest.raises(ParameterError, match="wind"):
        TetheredUAV(params, wind=3)
