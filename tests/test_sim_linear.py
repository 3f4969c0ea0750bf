"""The simulator's hover linearised with its disturbances (logcheck.sim.linear), checked against the simulator."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from logcheck.errors import ParameterError
from logcheck.model.params import load_params
from logcheck.sim.linear import linear_hover, predict_measured
from logcheck.sim.mission import HoverLeg, load_mission

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
#: the sample mission's hover: 36 m above the anchor, 2 m/s mean wind from the west (model frame y west)
HOVER = dict(position_m=[0.0, 0.0, 36.0], wind_m_s=[0.0, -2.0, 0.0])


@pytest.fixture(scope="module")
def lin():
    return linear_hover(load_params(), load_mission(name="sample"), density_g_cm3=0.92, **HOVER)


@pytest.fixture(scope="module")
def long_hover():
    """A 600 s hover of the sample mission flown by the (nonlinear, discrete) simulator: the logged state at 10 Hz."""
    from logcheck.sim.run import simulate

    mis = load_mission(name="sample")
    res = simulate(load_params(), dataclasses.replace(mis, hover=[HoverLeg(36.0, 600.0)]), density_g_cm3=0.92, seed=3)
    ph = next(p for p in res.truth["flights"][0]["phases"] if p["phase"] == "hover")
    idx = np.flatnonzero((res.t >= ph["start_s"] + 10.0) & (res.t < ph["end_s"]))[::10]
    E, X = res.est, res.X
    gyro = X[:, 9:12] + res.sensors["gyro"]
    return np.column_stack([E["x"][idx], E["y"][idx], E["z"][idx], E["vx"][idx], E["vy"][idx], E["vz"][idx],
                            E["phi"][idx], E["theta"][idx], E["psi"][idx], gyro[idx]])


def test_loop_block_is_the_closed_loop_model(lin):
    """Without its disturbance states the linearised step has the closed-loop ODE's poles (the slow ten to 0.005 1/s;
    measured: 0.003), so the prediction is built on the same loop as `logcheck model --closed-loop`."""
    ode = np.asarray(lin.info["ode_eigen_real_parts"])
    np.testing.assert_allclose(lin.loop_rates()[:10], ode[:10], atol=0.005)
    assert lin.phi.shape == (lin.n_loop + lin.gamma.shape[1],) * 2 and lin.H.shape == (12, lin.phi.shape[0])


@pytest.mark.slow
def test_second_order_statistics_match_the_simulator(lin, long_hover):
    """The logged state's standard deviations and 1 s autocorrelations predicted from the equations match a 600 s
    simulated hover (nonlinear drag, the discrete controller, every noise source).  Measured (seed 3): std within
    4 %, 0.1 s autocorrelation within 0.02, 1 s autocorrelation within 0.07 (pitch; the others 0.05); asserted:
    10 %, 0.03 and 0.1 (the sampling error of 1 s autocorrelations over 600 s is about 0.04)."""
    Y = long_hover - long_hover.mean(axis=0)
    np.testing.assert_allclose(Y.std(axis=0), lin.logged_std(), rtol=0.10)
    for lag, tol in ((1, 0.03), (10, 0.1)):
        R0, Rk = lin.logged_covariances(0.1, (0, lag))
        pred = np.diag(Rk) / np.diag(R0)
        emp = np.einsum("ij,ij->j", Y[lag:], Y[:-lag]) / len(Y) / Y.var(axis=0)
        np.testing.assert_allclose(emp, pred, atol=tol)


def test_logged_spectrum_is_the_limit_of_the_linear_predictor(lin, long_hover):
    """The logged-state spectrum (ln|eig R(1) R(0)^-1| / dt) is the exponent set of the best one-step linear
    predictor; on the 600 s simulated hover the predictor fitted by least squares has its slowest exponent within
    0.1 1/s, and both lie far from the closed-loop model's slowest (-0.125, a hidden integrator mode)."""
    pred = lin.logged_spectrum(0.1, 1)
    Y = long_hover - long_hover.mean(axis=0)
    A = np.linalg.lstsq(Y[:-1], Y[1:], rcond=None)[0].T
    emp = np.sort(np.log(np.abs(np.linalg.eigvals(A))) / 0.1)[::-1]
    assert abs(emp[0] - pred[0]) < 0.1
    assert pred[0] < lin.loop_rates()[0] - 0.3
    assert np.all(np.diff(pred) <= 1e-12)


def test_model_logs_are_reproducible_and_stationary(lin):
    a = lin.sample_logs([300, 200], 0.1, n_draws=2, seed=5)
    b = lin.sample_logs([300, 200], 0.1, n_draws=2, seed=5)
    assert [s.shape for s in a[0]] == [(300, 12), (200, 12)]
    np.testing.assert_array_equal(a[1][0], b[1][0])
    assert not np.array_equal(a[0][0], a[1][0])
    many = np.concatenate([d[0] for d in lin.sample_logs([1], 0.1, n_draws=2000, seed=1)])
    np.testing.assert_allclose(many.std(axis=0), lin.logged_std(), rtol=0.08)
    sub = lin.sample_logs([50], 0.1, n_draws=1, seed=1, states=["z", "yaw"])[0][0]
    assert sub.shape == (50, 2)


def test_bad_arguments(lin):
    with pytest.raises(ParameterError, match="log_dt"):
        lin.logged_spectrum(0.015, 1)
    with pytest.raises(ParameterError, match="n_draws"):
        lin.sample_logs([10], 0.1, n_draws=0)
    with pytest.raises(ParameterError, match="lengths"):
        lin.sample_logs([0], 0.1)


def test_the_prediction_can_fail():
    """Negative control: the d092 sample's measured hover against the model of a loop without estimator noise
    (its slow integrator modes then show in the logged state) does not agree."""
    from logcheck.lyapunov.statespace import statespace_spectrum
    from logcheck.logs import read_flight
    from logcheck.phases import segment
    from logcheck.spectrum_log import _phase_windows, state_segments

    path = SAMPLES / "sim_d092_s1.bin"
    fl = read_flight(path)
    segs, dt, used, _, _ = state_segments(fl, _phase_windows(segment(fl), "hover"))
    meas = statespace_spectrum(segs, dt, names=used, n_boot=0)
    mis = load_mission(name="sample")
    quiet = dataclasses.replace(mis, noise=dataclasses.replace(mis.noise, scale=0.0))
    assert json.loads(path.with_suffix(".truth.json").read_text())["density_g_cm3"] == 0.92
    wrong = predict_measured(linear_hover(load_params(), quiet, density_g_cm3=0.92, **HOVER), meas,
                             [len(s) for s in segs], states=used, n_draws=20)
    assert not wrong.agrees and np.max(np.abs(wrong.z[:5])) > 4
