"""Model spectra: Liouville invariant, closed-form finite-time exponents, the paper's method, feasibility."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from logcheck.errors import ParameterError
from logcheck.lyapunov.spectrum import lyapunov_spectrum
from logcheck.model import PhaseSystem, format_table, load_params, phase_spectrum, spectrum_table
from logcheck.model.spectra import CHANNELS, table_rows


def _vertical_hover_params(preset="f450-tethered", h=10.0, gain=0.8):
    # anchor straight below the aircraft: a vertical cable, and an equilibrium at hover
    return load_params(preset, overrides={
        "cable.anchor_m": [0.0, 0.0, 0.0],
        "phase.hover.start_position_m": [0.0, 0.0, h],
        "phase.hover.speed_gain_1_s": gain,
    })


def _zw_growth(T, omega2, k):
    """|(z, w)(T)| for z'' + k z' + omega2 z = 0 from (z, w) = (1, 0): closed form with complex roots."""
    disc = np.sqrt(complex(k * k / 4.0 - omega2))
    r1, r2 = -k / 2.0 + disc, -k / 2.0 - disc
    z = (r2 * np.exp(r1 * T) - r1 * np.exp(r2 * T)) / (r2 - r1)
    w = r1 * r2 * (np.exp(r1 * T) - np.exp(r2 * T)) / (r2 - r1)
    return math.hypot(z.real, w.real)


@pytest.mark.parametrize("variant", ["consistent", "paper"])
def test_closed_form_finite_time_exponents_at_a_vertical_hover(variant):
    """Derivation (docs/model.md, "Closed-form check").

    At the vertical-cable hover equilibrium the closed-loop Jacobian A is constant, so the
    Gram-Schmidt exponents after time T are those of QR(expm(A T)).  The channels decouple:
    x, y, psi columns never grow (0); the (z, w) block is z'' + k z' + omega2 z = 0 with
    omega2 = +eps/m (cable weight, physical) or -eps/m (the printed +T sin(beta)), giving
    lambda_z = ln|(z, w)(T)| / T and lambda_w = -k - lambda_z; roll and pitch each drive a
    double integrator with gain g_eff = U1_ff / m, giving ln(1 + g_eff^2 T^2) / (2T) for the
    attitude columns and its negative for the u, v columns; the rates' columns stay at 0.
    """
    h, k, T = 10.0, 0.8, 20.0
    params = _vertical_hover_params(h=h, gain=k)
    eps, m = params.cable_weight_per_m, params.uav.mass_kg
    sign = 1.0 if variant == "consistent" else -1.0
    omega2 = sign * eps / m
    g_eff = (params.weight_n + sign * eps * h) / m
    lz = math.log(_zw_growth(T, omega2, k)) / T
    la = math.log(1.0 + (g_eff * T) ** 2) / (2.0 * T)
    res = phase_spectrum(params, "hover", method="spectrum", variant=variant, t_end=T, dt_reorth=1.0,
                         rtol=1e-10, atol=1e-12)
    pc = res.per_channel
    assert pc["x"] == pytest.approx(0.0, abs=1e-9) and pc["y"] == pytest.approx(0.0, abs=1e-9)
    assert pc["yaw"] == pytest.approx(0.0, abs=1e-9)
    assert pc["z"] == pytest.approx(lz, rel=1e-6)
    assert pc["roll"] == pytest.approx(la, rel=1e-6)
    assert pc["pitch"] == pytest.approx(la, rel=1e-6)
    u = res.exponents_unsorted
    np.testing.assert_allclose(u[6:8], [-la, -la], rtol=1e-6)          # u, v columns
    assert u[8] == pytest.approx(-k - lz, rel=1e-6)                      # w column
    np.testing.assert_allclose(u[9:12], 0.0, atol=1e-9)                  # p, q, r columns
    expected = sorted([0, 0, lz, la, la, 0, -la, -la, -k - lz, 0, 0, 0], reverse=True)
    np.testing.assert_allclose(res.spectrum, expected, atol=1e-6)
    assert res.trace_mean == pytest.approx(-k, rel=1e-12)
    assert res.status == "ok"


@pytest.mark.parametrize("method", ["spectrum", "paper"])
def test_sum_of_exponents_equals_the_trace_mean(method):
    params = load_params("f450-tethered")
    res = phase_spectrum(params, "takeoff", 1.38, method, t_end=30.0)
    assert res.spectrum.shape == (12,)
    assert np.all(np.diff(res.spectrum) <= 0)
    # same run, Liouville's formula; the paper's loose ode45 tolerances cost accuracy
    tol = 1e-7 if method == "spectrum" else 1e-3
    assert res.spectrum.sum() == pytest.approx(res.trace_mean, abs=tol * max(1.0, abs(res.trace_mean)))
    assert set(res.per_channel) == set(CHANNELS)
    s = res.parameters["spectrum_settings"]
    if method == "paper":
        assert (s["method"], s["rtol"], s["atol"], s["dt_reorth"], s["t_transient"]) == ("RK45", 1e-3, 1e-6, 0.5, 0.0)
    d = res.to_dict(history=True)
    json.dumps(d, allow_nan=False)
    assert d["parameters"]["parameter_set"]["cable"]["density_kg_m3"] == pytest.approx(1380.0)


def test_analytic_and_finite_difference_jacobians_give_the_same_spectrum():
    params = load_params("f450-tethered")
    a = phase_spectrum(params, "landing", 0.92, t_end=15.0)
    f = phase_spectrum(params, "landing", 0.92, t_end=15.0, jacobian="fd")
    np.testing.assert_allclose(f.spectrum, a.spectrum, atol=1e-5)


def test_closed_loop_jacobian_matches_finite_differences():
    params = load_params("tang2024-as-computed")
    for variant in ("consistent", "paper"):
        sysm = PhaseSystem(params, "takeoff", variant)
        X = sysm.x0 + np.array([0.3, -0.2, 0.5, 0.05, -0.04, 0.2, 0.1, 0.2, -0.1, 0.02, 0.03, -0.01])
        _, J = sysm.fun_and_jac(3.0, X)
        Jn = np.zeros((12, 12))
        for j in range(12):
            e = np.zeros(12)
            e[j] = 1e-6
            Jn[:, j] = (sysm.fun(3.0, X + e) - sysm.fun(3.0, X - e)) / 2e-6
        np.testing.assert_allclose(J, Jn, rtol=1e-6, atol=1e-8)


def test_an_aircraft_that_cannot_lift_its_cable_is_reported():
    params = load_params("tang2024-table1")  # 18 N/m of cable
    with pytest.raises(ParameterError, match=r"cable.density_kg_m3: the aircraft cannot lift its cable"):
        phase_spectrum(params, "hover")
    light = load_params("f450-tethered")
    with pytest.raises(ParameterError, match="cannot lift"):
        phase_spectrum(light, "takeoff", 25.0)  # 25 g/cm^3: 1.7 N/m, 56 N at 32 m
    with pytest.raises(ParameterError, match="cable.length_m"):
        phase_spectrum(load_params(overrides={"cable.length_m": 20.0}), "takeoff")
    # the landing path is valid for the preset's 100 s but not for 150 s
    with pytest.raises(ParameterError, match="phase.landing.start_position_m"):
        phase_spectrum(light, "landing", t_end=150.0)


def _falling(params, z0=1.0, w0=-2.0):
    sysm = PhaseSystem(params, "landing")
    x0 = sysm.x0.copy()
    x0[2] = z0
    x0[8] = w0
    sysm.gain = 0.0  # nothing stops the fall
    return sysm, x0


def test_ground_contact_is_detected_and_reported():
    params = load_params("f450-tethered", overrides={"cable.anchor_m": [2.0, 0.0, 0.0]})  # vertical cable
    sysm, x0 = _falling(params)
    res = lyapunov_spectrum(sysm.fun, x0, 20.0, jac=sysm.jac, fun_and_jac=sysm.fun_and_jac, dt_reorth=0.25,
                            check=sysm.check)
    assert res.stopped is not None and res.stopped.startswith("ground_contact")
    assert 0.25 <= res.t_final <= 0.75  # z = 1 - 2 t reaches 0 at t = 0.5
    assert np.all(np.isfinite(res.exponents))


def test_a_flattened_cable_is_reported_as_divergence():
    # 2 m from the anchor, sinking to the anchor's height: the vertex-at-anchor catenary pulls flat
    sysm, x0 = _falling(load_params("f450-tethered"))
    res = lyapunov_spectrum(sysm.fun, x0, 20.0, jac=sysm.jac, fun_and_jac=sysm.fun_and_jac, dt_reorth=0.25,
                            check=sysm.check)
    assert res.stopped is not None
    assert res.stopped.startswith("divergence") or res.stopped.startswith("ground_contact")
    assert res.t_final < 1.0


def test_table_layout_and_overall_stability():
    params = load_params("f450-tethered")
    res = spectrum_table(params, phases=["hover"], densities=[0.92, 1.84], t_end=10.0)
    assert [(r.phase, r.density_g_cm3) for r in res] == [("hover", 0.92), ("hover", 1.84)]
    rows = table_rows(res)[0]
    pcts = [rows["rows"][ch][1]["pct"] for ch in CHANNELS]
    expect = sum(abs(p) for p in pcts if p is not None)
    assert rows["overall_pct"][1] == pytest.approx(expect)
    assert rows["overall_signed_pct"][1] == pytest.approx(sum(p for p in pcts if p is not None))
    for ch in CHANNELS:
        b, v = res[0].per_channel[ch], res[1].per_channel[ch]
        if abs(b) > 1e-6:  # below that the baseline is a numerical zero: no percentage (tested below)
            assert rows["rows"][ch][1]["pct"] == pytest.approx(100 * (v - b) / abs(b))
    text = format_table(res)
    assert "λ(x)" in text and "ρ = 1.84" in text and "overall" in text and "hover" in text


def test_bad_arguments():
    params = load_params()
    with pytest.raises(ParameterError, match="phase"):
        phase_spectrum(params, "cruise")
    with pytest.raises(ParameterError, match="method"):
        phase_spectrum(params, "hover", method="wolf")
    with pytest.raises(ParameterError, match="density"):
        phase_spectrum(params, "hover", -1.0)


def test_feedforward_table_matches_the_direct_evaluation():
    for preset in ("f450-tethered", "tang2024-as-computed"):
        for phase in ("takeoff", "landing"):
            for variant in ("consistent", "paper"):
                sysm = PhaseSystem(load_params(preset), phase, variant)
                for t in np.random.default_rng(7).uniform(0.0, 150.0, 60):
                    assert sysm.feedforward_thrust(t) == pytest.approx(sysm.feedforward_thrust_exact(t), rel=1e-10)


def test_per_channel_values_do_not_depend_on_the_reorthonormalisation_interval():
    # Gram-Schmidt exponents at T are those of QR(Phi(T)): intermediate re-orthonormalisations only condition them
    params = load_params("f450-tethered")
    a = phase_spectrum(params, "takeoff", 1.38, t_end=20.0, dt_reorth=0.5, rtol=1e-10, atol=1e-12)
    b = phase_spectrum(params, "takeoff", 1.38, t_end=20.0, dt_reorth=2.0, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.exponents_unsorted, b.exponents_unsorted, atol=1e-7)
    assert a.history.shape[0] == 40 and b.history.shape[0] == 10


def test_no_percentage_change_against_a_numerically_zero_exponent():
    from logcheck.model.spectra import ZERO_EXPONENT_1_S, format_table
    from logcheck.compare.stats import PCT_FLOOR

    assert PCT_FLOOR == ZERO_EXPONENT_1_S
    params = load_params("f450-tethered")
    res = spectrum_table(params, phases=["hover"], densities=[0.92, 1.84], t_end=10.0)
    rows = table_rows(res)[0]
    for ch in CHANNELS:
        base = res[0].per_channel[ch]
        if abs(base) <= ZERO_EXPONENT_1_S:
            assert rows["rows"][ch][1]["pct"] is None
        else:
            assert rows["rows"][ch][1]["pct"] is not None
    # the yaw column of this open-loop model never leaves zero: its change is not printed as a percentage
    assert abs(res[0].per_channel["yaw"]) <= ZERO_EXPONENT_1_S
    assert "n/a: baseline ~0" in format_table(res)
