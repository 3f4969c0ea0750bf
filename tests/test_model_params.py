"""Parameter sets: presets, TOML validation, overrides, derived values."""

from __future__ import annotations

import json

import pytest

from logcheck.errors import ParameterError
from logcheck.model import list_presets, load_params
from logcheck.model.params import PRESET_DIR


def test_presets_exist_and_load():
    names = list_presets()
    assert {"f450-tethered", "tang2024-table1", "tang2024-as-computed"} <= set(names)
    for n in names:
        p = load_params(n)
        assert p.name == n
        json.dumps(p.to_dict(), allow_nan=False)
    assert load_params().name == "f450-tethered"  # the default


def test_tang_presets_reproduce_table1_and_its_arithmetic():
    t1 = load_params("tang2024-table1")
    assert (t1.uav.mass_kg, t1.uav.arm_length_m, t1.uav.ixx_kg_m2, t1.uav.iyy_kg_m2, t1.uav.izz_kg_m2) == (
        1.365, 0.225, 0.2868, 0.3141, 0.147)
    assert (t1.rotor.thrust_coefficient_n_s2, t1.rotor.torque_coefficient_n_m_s2, t1.rotor.radius_m) == (
        1.0792e-5, 1.8992e-5, 0.127)
    assert t1.environment.g_m_s2 == 9.8 and t1.cable.cross_section_m2 == 0.002
    assert t1.lyapunov.densities_g_cm3 == (0.92, 1.38, 1.84)
    assert t1.cable_weight_per_m == pytest.approx(18.032)  # 920 * 0.002 * 9.8
    joined = " ".join(t1.warnings)
    assert "outweighs" in joined and "K = C_Q/C_T" in joined and "ixx and iyy" in joined
    ac = load_params("tang2024-as-computed")
    assert ac.cable_weight_per_m == pytest.approx(0.018032)  # 0.92 * 0.002 * 9.8, "as computed"
    assert ac.uav == t1.uav and ac.rotor == t1.rotor
    f450 = load_params("f450-tethered")
    assert f450.warnings == ()
    assert f450.uav.ixx_kg_m2 == f450.uav.iyy_kg_m2 < f450.uav.mass_kg * f450.uav.arm_length_m ** 2


def test_with_density_and_overrides():
    p = load_params("f450-tethered")
    q = p.with_density(1.84)
    assert q.cable.density_kg_m3 == pytest.approx(1840.0) and p.cable.density_kg_m3 == 920.0
    assert q.cable_weight_per_m == pytest.approx(2 * p.cable_weight_per_m)
    r = load_params(overrides={"cable.length_m": 33.0, "phase.hover.start_position_m": [0, 0, 5]})
    assert r.cable.length_m == 33.0 and r.phase("hover").start_position_m == (0.0, 0.0, 5.0)
    with pytest.raises(ParameterError, match="cable.density"):
        p.with_density(-0.5)
    with pytest.raises(ParameterError, match="cable.density"):
        p.with_density("heavy")


def _write(tmp_path, text):
    path = tmp_path / "p.toml"
    path.write_text(text)
    return path


def test_file_with_base_and_partial_override(tmp_path):
    path = _write(tmp_path, 'base = "f450-tethered"\nname = "mine"\n[cable]\nlength_m = 45.0\n')
    p = load_params(path=path)
    assert p.name == "mine" and p.cable.length_m == 45.0 and p.uav.mass_kg == 1.365
    assert p.source == str(path)


def test_full_file_round_trip(tmp_path):
    text = (PRESET_DIR / "f450-tethered.toml").read_text()
    p = load_params(path=_write(tmp_path, text))
    assert p.to_dict()["uav"] == load_params("f450-tethered").to_dict()["uav"]


@pytest.mark.parametrize("text,key", [
    ('base = "f450-tethered"\n[uav]\nmass_kg = -1.0\n', "uav.mass_kg"),
    ('base = "f450-tethered"\n[uav]\nmass_kg = "heavy"\n', "uav.mass_kg"),
    ('base = "f450-tethered"\n[uav]\nmas_kg = 1.0\n', "uav.mas_kg"),
    ('base = "f450-tethered"\n[cable]\ndensity_kg_m3 = -920.0\n', "cable.density_kg_m3"),
    ('base = "f450-tethered"\n[cable]\nlength_m = 0\n', "cable.length_m"),
    ('base = "f450-tethered"\n[cable]\nanchor_m = [0, 0]\n', "cable.anchor_m"),
    ('base = "f450-tethered"\n[phase.cruise]\nvertical_speed_m_s = 1.0\n', "phase.cruise"),
    ('base = "f450-tethered"\n[lyapunov]\nmethod = "euler"\n', "lyapunov.method"),
    ('base = "f450-tethered"\n[phase.landing]\nstart_position_m = [0, 0, 10]\n', "phase.landing.start_position_m"),
    ('base = "f450-tethered"\n[rotor]\nmax_thrust_per_rotor_n = 3.0\n', "rotor.max_thrust_per_rotor_n"),
    ('base = "f450-tethered"\nwind = 3\n', "wind"),
    ('base = "nope"\n', "nope"),
    ('[uav]\nmass_kg = 1.0\n', "uav.arm_length_m"),
    ('this is = not toml [', "invalid TOML"),
])
def test_bad_files_name_the_key(tmp_path, text, key):
    with pytest.raises(ParameterError) as exc:
        load_params(path=_write(tmp_path, text))
    msg = str(exc.value)
    assert key in msg and "\n" not in msg


def test_unknown_preset_and_missing_file(tmp_path):
    with pytest.raises(ParameterError, match="unknown preset"):
        load_params("f451")
    with pytest.raises(ParameterError, match="absent.toml: no such file"):
        load_params(path=tmp_path / "absent.toml")
    with pytest.raises(ParameterError, match="not both"):
        load_params("f450-tethered", path=tmp_path / "x.toml")
