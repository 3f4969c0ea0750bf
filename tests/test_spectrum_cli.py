"""Contracts of ``logcheck lyapunov --columns --spectrum`` and ``logcheck spectrum LOG``, and the simulator check."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from logcheck.cli import main

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


@pytest.fixture(scope="module")
def henon_csv(tmp_path_factory):
    from conftest import henon_xy

    p = tmp_path_factory.mktemp("csv") / "henon.csv"
    np.savetxt(p, henon_xy(3000), delimiter=",", header="x,y", comments="")
    return p


def test_lyapunov_spectrum_json_contract(henon_csv, capsys):
    code = main(["lyapunov", str(henon_csv), "--columns", "x,y", "--dt", "1", "--spectrum", "--json", "--quiet"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("exponents", "ci_low", "ci_high", "n", "neighbours", "step", "sum"):
        assert key in d
    e = np.array(d["exponents"])
    assert e.shape == (2,) and e[0] > e[1]
    assert d["n"] == 3000 and d["sum"] == pytest.approx(e.sum())
    assert e[0] == pytest.approx(0.419, abs=0.03)
    assert all(lo <= x <= hi for lo, x, hi in zip(d["ci_low"], e, d["ci_high"]))
    # --dt sets the time unit: per 0.5 s the exponents double
    main(["lyapunov", str(henon_csv), "--columns", "x,y", "--dt", "0.5", "--spectrum", "--json", "--quiet"])
    d2 = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(d2["exponents"], 2 * e, rtol=1e-12)


def test_lyapunov_spectrum_errors(henon_csv, capsys):
    assert main(["lyapunov", str(henon_csv), "--columns", "x,nope", "--dt", "1", "--spectrum"]) == 2
    assert "nope" in capsys.readouterr().err
    assert main(["lyapunov", str(henon_csv), "--columns", "x,y", "--dt", "1"]) == 2
    assert main(["lyapunov", str(henon_csv), "--columns", "x,x", "--dt", "1", "--spectrum"]) == 2
    assert main(["lyapunov", str(henon_csv), "--dt", "1"]) == 2


@pytest.fixture(scope="module")
def sample_hover():
    """``logcheck spectrum`` on a sample log's hover (truth sidecar: 0.92 g/cm^3)."""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["spectrum", str(SAMPLES / "sim_d092_s1.bin"), "--phase", "hover", "--json", "--quiet",
                     "--boot", "200"])
    assert code == 0
    return json.loads(buf.getvalue())


@pytest.mark.slow
def test_spectrum_log_json_contract(sample_hover):
    d = sample_hover
    assert set(d) >= {"phases"}
    (p,) = d["phases"]
    for key in ("phase", "states", "exponents", "ci_low", "ci_high", "n_segments", "n_reference_points",
                "model_closed_loop", "density_g_cm3"):
        assert key in p
    assert p["phase"] == "hover" and p["density_g_cm3"] == 0.92
    assert p["states"] == ["x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r"]
    e = np.array(p["exponents"])
    assert e.shape == (12,) and np.all(np.diff(e) <= 0)
    assert p["n_segments"] == 1 and p["n_reference_points"] > 1000
    m = np.array(p["model_closed_loop"])
    assert m.shape == (23,) and np.all(np.diff(m) <= 0)


def test_simulated_hover_against_closed_loop_model(sample_hover):
    """The simulator check (docs/lyapunov.md, "The simulator check"), part 1: the loop's own spectrum.

    Both say the hover is stable: every measured exponent and its CI is negative, as is every model exponent.
    They do not agree exponent by exponent, and cannot: the model's five slowest modes (-0.12 .. -0.40 1/s) are
    integrator modes in controller states the log does not record, and the measured exponents carry the
    disturbances' correlation times (part 2 predicts them).  Measured on this log: -0.62, -0.70, -0.77, -0.92
    against the model's 6th-9th: -0.81, -0.82, -0.83, -0.86.
    """
    p = sample_hover["phases"][0]
    e, hi = np.array(p["exponents"]), np.array(p["ci_high"])
    m = np.array(p["model_closed_loop"])
    assert np.all(hi < 0) and np.all(m < 0)
    # the slowest model mode is slower than anything the log resolves (it is a hidden integrator mode)
    assert m[0] > hi[0]
    # the measured leading four lie within 0.25 1/s of the model's leading modes that excite the logged state
    np.testing.assert_allclose(e[:4], m[5:9], atol=0.25)
    # the fastest model modes (filters, rate loop, -100 .. -190 1/s) are far beyond what 10 Hz samples can show
    assert e[-1] > -20 and m[-1] < -100


def _check_prediction(phase: dict) -> None:
    ml = phase["model_logged"]
    e = np.array(phase["exponents"])
    mu, sd, z = (np.array(ml[k]) for k in ("draws_mean", "draws_sd", "z"))
    np.testing.assert_allclose(z, (e - mu) / sd, rtol=1e-9)
    assert ml["n_compared"] == 5 and ml["n_draws"] == 40 and "truth sidecar" in ml["disturbances"]
    assert ml["agrees"] and np.all(np.abs(z[:5]) < ml["z_bound"])
    # the loop inside the prediction is the closed-loop model: its slowest poles are the model's exponents
    np.testing.assert_allclose(ml["loop_rates"][:5], phase["model_closed_loop"][:5], atol=0.005)


def test_simulated_hover_agrees_with_the_model_as_logged(sample_hover):
    """The simulator check, part 2: the same equations, linearised with the mission's disturbances
    (logcheck.sim.linear), predict the measured spectrum of a 120 s, 10 Hz hover log, the estimator's
    finite-sample bias included (40 model logs of the log's length through the same estimator settings); the
    measured leading five lie within the familywise 95 % band (|z| < 2.58 each).

    Measured z of the leading five on the six sample logs: d092 s1 +0.8 +1.3 +2.2 +2.3 +1.8; s2 -0.5 +0.6 +0.6
    -0.0 +1.5; d138 s1 +0.4 +1.1 +1.0 +2.1 +1.4; s2 -0.1 +0.1 +1.2 -0.2 +1.2; d184 s1 +0.0 +0.8 +0.5 +1.9 +0.3;
    s2 +0.1 -0.2 +0.7 -0.1 +1.7.  The negative control is in tests/test_sim_linear.py.
    """
    _check_prediction(sample_hover["phases"][0])


@pytest.mark.parametrize("name", ["sim_d138_s2", "sim_d184_s1"])
def test_other_cables_agree_with_the_model_as_logged(name):
    from logcheck.spectrum_log import log_spectrum

    r = log_spectrum(SAMPLES / f"{name}.bin", phases=["hover"], sysid=False, n_boot=0, model_t_end=2.0)
    _check_prediction(r.to_dict()["phases"][0])


def test_spectrum_cli_errors(capsys, tmp_path):
    assert main(["spectrum", str(tmp_path / "missing.bin")]) == 2
    assert main(["spectrum", str(SAMPLES / "sim_d092_s1.bin"), "--phase", "cruise"]) == 2
    assert main(["spectrum", str(SAMPLES / "sim_d092_s1.bin"), "--states", "x,bogus", "--no-model"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_cable_shift_measured_like_the_model():
    """0.92 -> 1.84 g/cm^3, same seeds: the measured leading hover exponents move the way the model's
    position/velocity modes do (faster: the cable's weight raises the horizontal loop gain).

    Measured, mean of the leading four: seed 1 -0.75 -> -0.89 (-0.13 1/s), seed 2 -0.83 -> -0.88 (-0.05);
    model's 6th-9th eigenvalues' real parts -0.83 -> -1.01 (-0.18 1/s).  The sign holds in both seeds; the
    size is 0.3-0.8 of the model's.
    """
    from logcheck.model import load_params
    from logcheck.model.closed_loop import ClosedLoopSystem
    from logcheck.spectrum_log import log_spectrum

    model = []
    for d in (0.92, 1.84):
        s = ClosedLoopSystem(load_params().with_density(d), "hover", position_m=[0.0, 0.0, 36.0],
                             wind_m_s=[0.0, 2.0, 0.0])
        ev = np.sort(np.linalg.eigvals(s.jac(0.0, s.equilibrium())).real)[::-1]
        model.append(float(np.mean(ev[5:9])))
    dp = model[1] - model[0]
    assert dp < -0.05
    shifts = []
    for seed in (1, 2):
        meas = []
        for name in (f"sim_d092_s{seed}", f"sim_d184_s{seed}"):
            r = log_spectrum(SAMPLES / f"{name}.bin", phases=["hover"], model=False, sysid=False, n_boot=0)
            meas.append(float(np.mean(r.phases[0].measured.exponents[:4])))
        shifts.append(meas[1] - meas[0])
    assert all(dm < -0.02 for dm in shifts)
    assert 0.25 < np.mean(shifts) / dp < 3.0


def test_climb_and_descent_have_a_near_neutral_exponent():
    """Take-off and landing are not fixed points: the model has an exponent 0 along the path
    (tests/test_closed_loop.py); the measured leading exponent's CI reaches to about 0 as well
    (measured: take-off -0.12 [-0.28, -0.006], landing -0.09 [-0.23, +0.003]) while the next are clearly negative."""
    from logcheck.spectrum_log import log_spectrum

    r = log_spectrum(SAMPLES / "sim_d092_s1.bin", phases=["takeoff", "landing"], model=False, sysid=False,
                     n_boot=300)
    for p in r.phases:
        m = p.measured
        assert m.ci_high[0] > -0.05 and m.exponents[0] > -0.3
        assert m.ci_high[1] < -0.3


def test_real_loiter_hover_is_set_against_the_default_disturbance_model():
    """A real log (ac313, a Pixhawk quad in LOITER, no tether, no truth sidecar): the spectrum is measured, the
    prediction is made under the simulator's default disturbance levels and labelled so, and it does not agree
    (measured lambda_1 +0.11 1/s against a predicted -0.44 +- 0.11; the real aircraft is not the simulated F450)."""
    from conftest import real_log
    from logcheck.spectrum_log import log_spectrum

    r = log_spectrum(real_log("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin"), phases=["hover"],
                     sysid=False, n_boot=100, model_t_end=2.0, model_draws=20)
    (p,) = r.phases
    assert p.measured is not None and p.measured.exponents.size == 12 and p.measured.n_reference_points > 300
    ml = p.model_logged
    assert ml is not None and "default" in ml.disturbances and ml.n_draws == 20
    assert not ml.agrees and ml.z[0] > 2.576  # the measured leading exponent is far slower than predicted
    assert r.density_source == "default" and any("no cable density" in w for w in r.warnings)
