"""The closed-loop simulator: missions, controller, physics checks, logs, truth, CLI, sample logs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from logcheck.errors import ParameterError
from logcheck.model.controller import Airframe, mix_and_saturate
from logcheck.model.params import load_params
from logcheck.sim.mission import load_mission, mission_from_dict
from logcheck.sim.render import EV_ID, render, to_dataflash, write_simulation
from logcheck.sim.run import simulate
from logcheck.sim.samples import regenerate_samples, sample_name

from pathlib import Path

SAMPLE_LOGS = Path(__file__).resolve().parents[1] / "sample_logs"

QUIET = {"wind": {"mean_m_s": 0.0, "gust_sigma_m_s": 0.0, "vertical_sigma_m_s": 0.0, "torque_sigma_n_m": 0.0},
         "noise": {"scale": 0.0}}
SHORT = {"name": "short", "ground_before_s": 2.0, "arm_to_takeoff_s": 1.0, "takeoff_altitude_m": 6.0,
         "hover_s": 12.0, "climb_rate_m_s": 1.0, "descent_rate_m_s": 0.6, "ground_after_s": 2.0}


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.fixture(scope="module")
def short_noisy(params):
    return simulate(params, mission_from_dict(SHORT), density_g_cm3=1.38, seed=5)


# ------------------------------------------------------------------ missions
@pytest.mark.parametrize("doc, key", [
    ({"climb_rate": 1.0}, "climb_rate"),
    ({"climb_rate_m_s": -1.0}, "climb_rate_m_s"),
    ({"hover": [{"altitude_m": 10, "duration_s": 5, "speed": 1}]}, "hover[0].speed"),
    ({"hover": [{"altitude_m": -3, "duration_s": 5}]}, "hover[0].altitude_m"),
    ({"wind": {"gusts": 1.0}}, "wind.gusts"),
    ({"noise": {"gps_pos_m": -0.1}}, "noise.gps_pos_m"),
    ({"controller": {"rate_rp_q": 1.0}}, "controller.rate_rp_q"),
    ({"mode": "acro"}, "mode"),
    ({"flights": 0}, "flights"),
    ({"takeoff_altitude_m": float("nan")}, "takeoff_altitude_m"),
    ({"descent_rate_m_s": "fast"}, "descent_rate_m_s"),
    ({"imu_log_hz": 80.0}, "imu_log_hz"),
    ({"imu_log_hz": 0.0}, "imu_log_hz"),
])
def test_bad_mission_keys_name_the_key(doc, key):
    with pytest.raises(ParameterError) as ei:
        mission_from_dict(doc, source="m.toml")
    msg = str(ei.value)
    assert key in msg and msg.startswith("m.toml") and "\n" not in msg


def test_mission_size_is_bounded():
    with pytest.raises(ParameterError, match="more than the 3600 s"):
        mission_from_dict({"flights": 20, "hover_s": 600.0}, source="big.toml")
    with pytest.raises(ParameterError, match="at most 50 legs"):
        mission_from_dict({"hover": [{"altitude_m": 5, "duration_s": 1}] * 51})


def test_builtin_missions_load():
    for name in ("hover", "sample", "multi_altitude"):
        m = load_mission(name=name)
        assert m.hover and m.max_altitude_m > 0
    assert [leg.altitude_m for leg in load_mission(name="multi_altitude").hover] == [8.0, 15.0]
    with pytest.raises(ParameterError, match="unknown built-in mission"):
        load_mission(name="nope")


def test_altitude_beyond_cable_refused_before_simulating(params):
    m = mission_from_dict({**SHORT, "takeoff_altitude_m": params.cable.length_m + 5.0})
    with pytest.raises(ParameterError, match=r"beyond the cable length of 60 m") as ei:
        simulate(params, m, density_g_cm3=0.92)
    assert "65 m" in str(ei.value)


def test_not_enough_thrust_refused_with_numbers(params):
    # eps = rho s g; at 30 g/cm^3 a 10 m vertical cable weighs 20.8 N, weight 13.4 N, thrust max 32 N
    m = mission_from_dict({**SHORT, "takeoff_altitude_m": 10.0})
    with pytest.raises(ParameterError) as ei:
        simulate(params, m, density_g_cm3=30.0)
    msg = str(ei.value)
    assert "32.00 N" in msg and "weight 13.39 N" in msg and "cable 20.81 N" in msg


def test_heavy_cable_near_thrust_limit_warns_and_flies(params):
    """15 g/cm^3 at 13 m: the cable weighs 13.5 N, 84% of maximum thrust with the aircraft; the
    integrator carries it (no feed-forward of the cable)."""
    m = mission_from_dict({**SHORT, **QUIET, "takeoff_altitude_m": 13.0, "hover_s": 8.0})
    res = simulate(params, m, density_g_cm3=15.0, seed=0)
    assert any("84% of maximum thrust" in w for w in res.info["warnings"])
    hov = [ph for ph in res.truth["flights"][0]["phases"] if ph["phase"] == "hover"][0]
    sel = (res.t > hov["start_s"] + 3.0) & (res.t < hov["end_s"])
    assert np.abs(res.X[sel, 2] - 13.0).max() < 0.05
    assert res.thrust_frac[sel].mean() == pytest.approx(0.84, abs=0.01)


# ------------------------------------------------------------------ mixer
def test_mixer_round_trips_and_saturates():
    af = Airframe(mass_kg=1.4, g=9.81, ixx=0.01, iyy=0.01, izz=0.02, torque_arm_m=0.225, yaw_k=0.016,
                  f_max_n=8.0, f_idle_n=0.2)
    U = (14.0, 0.5, -0.3, 0.01)
    Ua, F, sat = mix_and_saturate(U, af)
    assert not sat and np.allclose(Ua, U, atol=1e-12)
    assert np.isclose(sum(F), 14.0)
    rng = np.random.default_rng(0)
    for _ in range(500):
        U = (rng.uniform(-5, 40), rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-1, 1))
        Ua, F, sat = mix_and_saturate(U, af)
        assert all(af.f_idle_n - 1e-12 <= f <= af.f_max_n + 1e-12 for f in F)
        # roll and pitch keep their sign (scaled, never flipped)
        assert Ua[1] * U[1] >= -1e-12 and Ua[2] * U[2] >= -1e-12


# ------------------------------------------------------------------ physics with known answers
def test_noise_free_hover_carries_weight_plus_cable(params):
    """At rest in still air the thrust equals m g + eps h (vertical cable: the hanging arc's weight)."""
    m = mission_from_dict({**SHORT, **QUIET})
    for d in (0.92, 1.84):
        res = simulate(params, m, density_g_cm3=d, seed=0)
        hov = [ph for ph in res.truth["flights"][0]["phases"] if ph["phase"] == "hover"][0]
        sel = (res.t > hov["start_s"] + 5.0) & (res.t < hov["end_s"])
        z = res.X[sel, 2]
        expected = res.params.weight_n + res.params.cable_weight_per_m * z.mean()
        assert res.U[sel, 0].mean() == pytest.approx(expected, rel=1e-4)
        assert np.abs(z - 6.0).max() < 0.005  # the integrators have learned the cable load
        assert np.abs(res.X[sel, 0:2]).max() < 1e-6  # vertical cable, no wind: no horizontal drift


def test_noisy_flight_tracks_the_mission(short_noisy):
    res = short_noisy
    fl = res.truth["flights"][0]
    names = [ph["phase"] for ph in fl["phases"]]
    assert names == ["ground", "takeoff", "hover", "landing", "ground"]
    for a, b in zip(fl["phases"], fl["phases"][1:]):
        assert a["end_s"] == pytest.approx(b["start_s"]) and a["start_s"] < a["end_s"]
    assert fl["armed_s"] < fl["takeoff_cmd_s"] < fl["liftoff_s"] < fl["takeoff_cmd_s"] + 1.0
    hov = fl["phases"][2]
    sel = (res.t >= hov["start_s"]) & (res.t < hov["end_s"])
    X = res.X
    assert np.sqrt(np.mean((X[sel, 2] - 6.0) ** 2)) < 0.3
    r = np.hypot(X[sel, 0] - res.info["home_xy"][0], X[sel, 1] - res.info["home_xy"][1])
    assert 0.01 < np.sqrt(np.mean(r ** 2)) < 1.5  # wind and GPS errors move it, the loop holds it
    assert np.degrees(np.abs(X[:, 3:5]).max()) < 15.0
    # on the ground after touchdown, until the end of the log
    after = res.t >= fl["touchdown_s"]
    assert np.all(X[after, 2] == 0.0)
    # events in ArduCopter's order, land detector 0.2 s / 1 s after touchdown
    names = [e for _, e in res.events]
    assert names == ["ARMED", "NOT_LANDED", "LAND_COMPLETE_MAYBE", "LAND_COMPLETE", "DISARMED"]
    t_lc = [t for t, e in res.events if e == "LAND_COMPLETE"][0]
    assert t_lc - fl["touchdown_s"] == pytest.approx(1.0, abs=0.011)
    assert [mname for _, mname in res.modes] == ["STABILIZE", "AUTO"]
    assert [c[1] for c in res.cmds] == [22, 16, 21]
    assert res.cmds[1][0] == pytest.approx(fl["takeoff_cmd_end_s"]) and res.cmds[1][2] == 12.0


def test_integration_rate_converged(params):
    """Halving the step (two RK4 substeps) changes the noise-free trajectory by well under a centimetre."""
    m = mission_from_dict({**SHORT, **QUIET, "hover_s": 4.0})
    a = simulate(params, m, density_g_cm3=1.38, seed=0)
    b = simulate(params, m, density_g_cm3=1.38, seed=0, substeps=2)
    n = min(a.t.size, b.t.size)
    assert np.abs(a.X[:n, 2] - b.X[:n, 2]).max() < 5e-3


def test_paper_variant_flies(params):
    """Eq. (23) as printed (no arm length, printed cable sign) is flown by the same controller."""
    res = simulate(params, mission_from_dict({**SHORT, "hover_s": 5.0}), density_g_cm3=1.38, seed=1,
                   variant="paper")
    assert res.info["airframe"]["torque_arm_m"] == 1.0
    hov = [ph for ph in res.truth["flights"][0]["phases"] if ph["phase"] == "hover"][0]
    sel = (res.t >= hov["start_s"]) & (res.t < hov["end_s"])
    assert np.abs(res.X[sel, 2] - 6.0).max() < 0.5
    assert np.degrees(np.abs(res.X[:, 3:5]).max()) < 15.0


def test_multi_flight_loiter_mission(params):
    doc = {k: v for k, v in SHORT.items() if k not in ("hover_s", "takeoff_altitude_m")}
    doc.update({"mode": "loiter", "flights": 2,
                "hover": [{"altitude_m": 3.0, "duration_s": 3.0}, {"altitude_m": 5.0, "duration_s": 3.0},
                          {"altitude_m": 5.0, "duration_s": 1.0}]})
    res = simulate(params, mission_from_dict(doc), density_g_cm3=0.92, seed=2)
    fls = res.truth["flights"]
    assert len(fls) == 2 and fls[0]["disarmed_s"] < fls[1]["armed_s"] < fls[1]["liftoff_s"]
    for f in fls:
        names = [ph["phase"] for ph in f["phases"]]
        assert names == ["ground", "takeoff", "hover", "maneuver", "hover", "landing", "ground"]
        man = f["phases"][3]
        sel = (res.t >= man["start_s"]) & (res.t < man["end_s"])
        assert res.X[sel, 2].min() > 2.8 and res.X[sel, 2].max() < 5.0  # climbing from 3 m to 5 m
        assert f["phases"][4]["end_s"] - f["phases"][4]["start_s"] > 3.5  # the two 5 m holds merged
    assert [mname for _, mname in res.modes] == ["LOITER", "LAND", "LOITER", "LAND"]
    assert [e for _, e in res.events].count("ARMED") == 2
    assert res.cmds == []


# ------------------------------------------------------------------ determinism and logs
def test_same_arguments_same_bytes(params, short_noisy):
    again = simulate(params, mission_from_dict(SHORT), density_g_cm3=1.38, seed=5)
    for fmt in ("bin", "tlog"):
        assert render(again, fmt) == render(short_noisy, fmt)
    other = simulate(params, mission_from_dict(SHORT), density_g_cm3=1.38, seed=6)
    assert render(other, "bin") != render(short_noisy, "bin")


def test_log_contents_read_back(short_noisy, tmp_path):
    """What the simulator wrote, logcheck's reader and pymavlink read back: same values, same events."""
    from pymavlink import mavutil

    from logcheck import read_log

    res = short_noisy
    path = tmp_path / "f.bin"
    write_simulation(res, path)
    fl = read_log(path)
    assert fl.firmware == "ArduCopter V3.2.1 (logcheck-sim)"
    assert fl.params["TETHER_DENS"] == pytest.approx(1.38)
    ev = list(fl.events["event"])
    assert ev == ["ARMED", "NOT_LANDED", "LAND_COMPLETE_MAYBE", "LAND_COMPLETE", "DISARMED"]
    want_t = [t for t, _ in res.events]
    np.testing.assert_allclose(fl.events["time_s"].to_numpy(), want_t, atol=0.021)
    att = fl.messages["ATT"]
    idx = np.arange(0, res.t.size, 2)
    np.testing.assert_allclose(att["Roll"].to_numpy(), np.round(np.degrees(res.est["phi"][idx]), 2), atol=0.0051)
    np.testing.assert_allclose(att["Pitch"].to_numpy(), np.round(-np.degrees(res.est["theta"][idx]), 2), atol=0.0051)
    # pymavlink, message by message for CTUN
    m = mavutil.mavlink_connection(str(path))
    ic = np.arange(0, res.t.size, 10)
    k = 0
    while True:
        msg = m.recv_match(type="CTUN")
        if msg is None:
            break
        j = ic[k]
        assert msg.TimeMS == round(res.t[j] * 1000)
        assert msg.Alt == pytest.approx(res.est["z"][j], abs=1e-5)
        assert msg.CRt == round(100 * res.est["vz"][j])
        k += 1
    assert k == ic.size
    # the tlog: HEARTBEAT armed flag and custom_mode as the simulator had them
    tp = tmp_path / "f.tlog"
    write_simulation(res, tp)
    m = mavutil.mavlink_connection(str(tp))
    boot = json.loads(tp.with_name("f.truth.json").read_text())["boot_unix_s"]
    n_hb = 0
    while True:
        msg = m.recv_match(type="HEARTBEAT")
        if msg is None:
            break
        t = msg._timestamp - boot
        j = min(int(round(t / res.dt)), res.t.size - 1)
        assert bool(msg.base_mode & 128) == bool(res.armed[j])
        n_hb += 1
    assert n_hb >= int(res.t[-1])
    # GLOBAL_POSITION_INT / LOCAL_POSITION_NED carry the estimate the controller flew on
    m = mavutil.mavlink_connection(str(tp))
    n_pos = 0
    while True:
        msg = m.recv_match(type=["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"])
        if msg is None:
            break
        j = int(round(msg.time_boot_ms / 10.0))
        if msg.get_type() == "GLOBAL_POSITION_INT":
            assert msg.relative_alt == round(1000 * res.est["z"][j])
            assert msg.vz == round(-100 * res.est["vz"][j])
        else:
            assert msg.x == pytest.approx(res.est["x"][j], abs=1e-5)
            assert msg.y == pytest.approx(-res.est["y"][j], abs=1e-5)
            assert msg.z == pytest.approx(-res.est["z"][j], abs=1e-5)
        n_pos += 1
    assert n_pos == 2 * len(range(0, res.t.size, 10))


def test_truth_sidecar(short_noisy, tmp_path):
    path = tmp_path / "x.tlog"
    log_path, truth_path = write_simulation(short_noisy, path)
    assert truth_path.name == "x.truth.json"
    doc = json.loads(truth_path.read_text())
    assert doc["seed"] == 5 and doc["density_g_cm3"] == pytest.approx(1.38)
    assert doc["cable"]["weight_per_m_n"] == pytest.approx(1380 * 7.07e-6 * 9.81, rel=1e-9)
    assert doc["mission"]["name"] == "short"
    assert doc["parameters"]["name"] == "f450-tethered"
    assert [p["phase"] for p in doc["flights"][0]["phases"]] == ["ground", "takeoff", "hover", "landing", "ground"]
    assert {e["id"] for e in doc["events"]} <= set(EV_ID.values())


def test_segmentation_recovers_truth_within_1s(tmp_path):
    """Every take-off, hover and landing boundary of the sample logs is found by segment() within 1 s."""
    phases = pytest.importorskip("logcheck.phases")
    from logcheck import read_log

    truths = sorted(SAMPLE_LOGS.glob("sim_*_s1.truth.json"))  # one seed per density keeps it short
    if not truths:  # no committed samples: simulate one
        res = simulate(load_params(), load_mission(name="sample"), density_g_cm3=1.84, seed=3)
        write_simulation(res, tmp_path / "s.bin")
        write_simulation(res, tmp_path / "s.tlog")
        truths = [tmp_path / "s.truth.json"]
    for tp in truths:
        truth = json.loads(tp.read_text())["flights"][0]
        want = [(ph["phase"], ph["start_s"], ph["end_s"]) for ph in truth["phases"] if ph["phase"] != "ground"]
        for fmt in ("bin", "tlog"):
            p = tp.with_name(tp.name.replace(".truth.json", f".{fmt}"))
            seg = phases.segment(read_log(p))
            assert len(seg.flights) == 1, p.name
            got = [(ph.phase, ph.start_s, ph.end_s) for ph in seg.flights[0].phases if ph.phase != "ground"]
            assert [g[0] for g in got] == [w[0] for w in want], p.name
            for (name, a, b), (_, ga, gb) in zip(want, got):
                assert abs(ga - a) <= 1.0 and abs(gb - b) <= 1.0, (p.name, name, a, b, ga, gb)


def test_committed_sample_regenerates_identically(tmp_path):
    name = sample_name(0.92, 1, "bin")
    committed = SAMPLE_LOGS / name
    if not committed.is_file():
        pytest.skip(f"{committed} not generated yet (python -m logcheck.cli.cmd_simulate --regenerate-samples)")
    out = regenerate_samples(tmp_path, densities=(0.92,), seeds=(1,), formats=("bin", "tlog"))
    for p in out:
        assert p.read_bytes() == (SAMPLE_LOGS / p.name).read_bytes(), p.name
        assert p.stat().st_size < 1_000_000


# ------------------------------------------------------------------ CLI
def test_cli_simulate_writes_log_and_truth(tmp_path, capsys):
    from logcheck.cli import main

    mfile = tmp_path / "m.toml"
    mfile.write_text('name = "cli"\nground_before_s = 1.0\narm_to_takeoff_s = 1.0\ntakeoff_altitude_m = 3.0\n'
                     'hover_s = 2.0\nground_after_s = 1.0\n')
    out = tmp_path / "o.bin"
    assert main(["simulate", "--density", "0.92", "--mission", str(mfile), "--seed", "4", "-o", str(out)]) == 0
    assert out.is_file() and (tmp_path / "o.truth.json").is_file()
    first = out.read_bytes()
    # an existing log (it might be a real flight) is not overwritten without --force
    assert main(["simulate", "--density", "0.92", "--mission", str(mfile), "--seed", "5", "-o", str(out)]) == 2
    assert out.read_bytes() == first and "--force" in capsys.readouterr().err
    assert main(["simulate", "--density", "0.92", "--mission", str(mfile), "--seed", "4", "-o", str(out),
                 "--force"]) == 0
    assert out.read_bytes() == first
    assert "flight 0: ground" in capsys.readouterr().out


@pytest.mark.parametrize("args, text", [
    (["--density", "0.92", "-o", "x.csv"], "must end in .bin or .tlog"),
    (["--density", "-1", "-o", "x.bin"], "cable.density"),
    (["--density", "0.92", "--preset", "nope", "-o", "x.bin"], "unknown preset"),
])
def test_cli_bad_input_exit_2(tmp_path, capsys, args, text):
    from logcheck.cli import main

    args = [a if a != "x.bin" and a != "x.csv" else str(tmp_path / a) for a in args]
    assert main(["simulate", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0]
    assert not list(tmp_path.iterdir())


def test_cli_params_file_short_cable_refused(tmp_path, capsys):
    """--params with a preset base and an 8 m cable: the default 10 m hover is refused, nothing written."""
    from logcheck.cli import main

    pfile = tmp_path / "p.toml"
    pfile.write_text('base = "f450-tethered"\n[cable]\nlength_m = 8.0\n')
    out = tmp_path / "o.bin"
    assert main(["simulate", "--density", "0.92", "--params", str(pfile), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "beyond the cable length of 8 m" in err[0] and "10 m" in err[0]
    assert not out.exists()


def test_cli_bad_mission_key(tmp_path, capsys):
    from logcheck.cli import main

    mfile = tmp_path / "m.toml"
    mfile.write_text("hover_time = 3\n")
    assert main(["simulate", "--density", "0.92", "--mission", str(mfile), "-o", str(tmp_path / "o.bin")]) == 2
    err = capsys.readouterr().err
    assert "hover_time: unknown mission key" in err and str(mfile) in err


def test_imu_log_rate_follows_the_mission(short_noisy):
    """``imu_log_hz`` thins the IMU records only; every other message keeps its count."""
    import dataclasses

    slow = dataclasses.replace(short_noisy, mission=dataclasses.replace(short_noisy.mission, imu_log_hz=10.0))
    full = {name: rec.size for name, _, rec in to_dataflash(short_noisy)._blocks}
    thin = {name: rec.size for name, _, rec in to_dataflash(slow)._blocks}
    dur = short_noisy.t[-1]
    assert thin["IMU"] == pytest.approx(10 * dur, abs=2) and full["IMU"] == pytest.approx(50 * dur, abs=2)
    assert {k: v for k, v in thin.items() if k != "IMU"} == {k: v for k, v in full.items() if k != "IMU"}
    assert short_noisy.mission.imu_log_hz == 50.0  # the default keeps APM 2.8's IMU rate
    assert load_mission(name="sample").imu_log_hz == 10.0


def test_dataflash_rates(short_noisy):
    log = to_dataflash(short_noisy)
    counts = {name: rec.size for name, _, rec in log._blocks if name in ("ATT", "IMU", "CTUN", "GPS")}
    dur = short_noisy.t[-1]
    assert counts["ATT"] == pytest.approx(50 * dur, abs=2)
    assert counts["IMU"] == counts["ATT"]
    assert counts["CTUN"] == pytest.approx(10 * dur, abs=2)
    assert counts["GPS"] == pytest.approx(5 * dur, abs=2)
    assert math.isclose(short_noisy.dt, 0.01)
