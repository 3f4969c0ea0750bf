"""Parameter sets for the tethered-UAV model: TOML files, named presets, validation.

A parameter file has the sections ``[uav] [rotor] [cable] [environment]
[phase.takeoff] [phase.hover] [phase.landing] [lyapunov]``, all in SI units
(the key names carry the unit).  A file may start from a preset with a
top-level ``base = "<preset>"`` and then give only the keys it changes;
without ``base`` every key is required.  Unknown keys, missing keys, wrong
types and non-physical values raise :class:`logcheck.errors.ParameterError`
with a message that names the key (``cable.density_kg_m3: must be > 0, got -1``).

Presets (``logcheck/model/presets/*.toml``, see :func:`list_presets`):

``f450-tethered`` (default)
    A physically consistent F450 with a light polymer-jacketed tether.
``tang2024-table1``
    Table 1 of Tang et al. 2024 verbatim (s = 0.002 m^2, densities
    920 / 1380 / 1840 kg/m^3): its cable weighs 18 N/m, more than the aircraft
    per metre; :attr:`ModelParams.warnings` lists this and Table 1's other
    inconsistencies.
``tang2024-as-computed``
    Table 1 with the cable weight per metre that the paper's arithmetic implies
    (0.92 x 0.002 x 9.8 = 0.018 N/m at 0.92 g/cm^3, i.e. s = 2 mm^2).

Size: about 350 lines of code: one dataclass per parameter table with its bounds and the loader; the
tables are checked together, so they stay in one module.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from logcheck.errors import ParameterError


__all__ = [
    "ModelParams", "UAVParams", "RotorParams", "CableParams", "EnvironmentParams",
    "PhaseParams", "LyapunovParams", "load_params", "list_presets", "PRESET_DIR", "DEFAULT_PRESET",
    "PHASES",
]

PRESET_DIR = Path(__file__).resolve().parent / "presets"
DEFAULT_PRESET = "f450-tethered"
from ..vocabulary import ANALYSED_PHASES as PHASES  # noqa: E402  (the model's phases are the analysed ones)

# key -> (kind, constraint); kind in {"float", "int", "str", "vec2", "vec3", "floatlist"}
# constraint in {"pos" (> 0), "nonneg" (>= 0), "any", "unit" (0 < x <= 1)}
_SCHEMA: dict[str, dict[str, tuple[str, str]]] = {
    "uav": {
        "mass_kg": ("float", "pos"),
        "arm_length_m": ("float", "pos"),
        "ixx_kg_m2": ("float", "pos"),
        "iyy_kg_m2": ("float", "pos"),
        "izz_kg_m2": ("float", "pos"),
    },
    "rotor": {
        "thrust_coefficient_n_s2": ("float", "pos"),
        "torque_coefficient_n_m_s2": ("float", "pos"),
        "radius_m": ("float", "pos"),
        "max_thrust_per_rotor_n": ("float", "pos"),
    },
    "cable": {
        "density_kg_m3": ("float", "nonneg"),
        "cross_section_m2": ("float", "nonneg"),
        "length_m": ("float", "pos"),
        "anchor_m": ("vec3", "any"),
    },
    "environment": {
        "g_m_s2": ("float", "pos"),
        "air_density_kg_m3": ("float", "pos"),
    },
    "phase": {
        "vertical_speed_m_s": ("float", "any"),
        "start_position_m": ("vec3", "any"),
        "speed_gain_1_s": ("float", "nonneg"),
    },
    "lyapunov": {
        "t_end_s": ("float", "pos"),
        "dt_reorth_s": ("float", "pos"),
        "t_transient_s": ("float", "nonneg"),
        "rtol": ("float", "pos"),
        "atol": ("float", "pos"),
        "method": ("str", "any"),
        "densities_g_cm3": ("floatlist", "pos"),
    },
}

_METHODS = ("RK45", "DOP853", "RK23", "Radau", "BDF", "LSODA")


@dataclass(frozen=True)
class UAVParams:
    """Rigid airframe: mass (kg), arm length L (m, centre to rotor), principal inertias (kg m^2)."""

    mass_kg: float
    arm_length_m: float
    ixx_kg_m2: float
    iyy_kg_m2: float
    izz_kg_m2: float


@dataclass(frozen=True)
class RotorParams:
    """Rotor coefficients.

    ``thrust_coefficient_n_s2`` and ``torque_coefficient_n_m_s2`` are *lumped*
    coefficients, ``F_i = C_T Omega_i^2`` (N) and ``M_i = C_Q Omega_i^2`` (N m)
    with Omega in rad/s: the only reading under which Table 1's
    C_T = 1.0792e-5 gives a plausible hover speed (about 557 rad/s).
    ``K = C_Q / C_T`` (m) is the yaw-moment factor of U4.
    ``max_thrust_per_rotor_n`` bounds U1 (used for the lift check).
    """

    thrust_coefficient_n_s2: float
    torque_coefficient_n_m_s2: float
    radius_m: float
    max_thrust_per_rotor_n: float

    @property
    def k_m(self) -> float:
        """``K = C_Q / C_T`` (m)."""
        return self.torque_coefficient_n_m_s2 / self.thrust_coefficient_n_s2


@dataclass(frozen=True)
class CableParams:
    """Tether: material density (kg/m^3), cross-section (m^2), length available (m), anchor (ground frame, m)."""

    density_kg_m3: float
    cross_section_m2: float
    length_m: float
    anchor_m: tuple[float, float, float]


@dataclass(frozen=True)
class EnvironmentParams:
    """Gravity (m/s^2) and air density (kg/m^3)."""

    g_m_s2: float
    air_density_kg_m3: float


@dataclass(frozen=True)
class PhaseParams:
    """A flight phase as a model input (a stated assumption; the paper gives none).

    The aircraft starts at ``start_position_m`` (ground frame, z up, m) level and
    at rest except for the vertical speed ``vertical_speed_m_s`` (m/s; > 0 climbs,
    0 hovers, < 0 descends).  The collective thrust is the feed-forward that
    balances weight and the cable's vertical force on the *reference* path
    ``start + (0, 0, v t)``, plus a proportional loop on the body vertical
    speed with gain ``speed_gain_1_s`` (1/s).  U2 = U3 = U4 = 0 (the paper's
    model has no attitude controller).
    """

    name: str
    vertical_speed_m_s: float
    start_position_m: tuple[float, float, float]
    speed_gain_1_s: float


@dataclass(frozen=True)
class LyapunovParams:
    """Spectrum settings: horizon and re-orthonormalisation interval (s), transient (s), tolerances, method, densities (g/cm^3)."""

    t_end_s: float
    dt_reorth_s: float
    t_transient_s: float
    rtol: float
    atol: float
    method: str
    densities_g_cm3: tuple[float, ...]


@dataclass(frozen=True)
class ModelParams:
    """A complete, validated parameter set (SI units).

    Use :func:`load_params` to build one; :meth:`to_dict` is recorded in every
    model output.
    """

    name: str
    source: str
    description: str
    uav: UAVParams
    rotor: RotorParams
    cable: CableParams
    environment: EnvironmentParams
    phases: dict[str, PhaseParams]
    lyapunov: LyapunovParams
    warnings: tuple[str, ...] = field(default=())

    # -- derived quantities -------------------------------------------------
    @property
    def cable_weight_per_m(self) -> float:
        """``eps = rho * s * g`` (N/m)."""
        return self.cable.density_kg_m3 * self.cable.cross_section_m2 * self.environment.g_m_s2

    @property
    def density_g_cm3(self) -> float:
        """Cable material density in g/cm^3."""
        return self.cable.density_kg_m3 / 1000.0

    @property
    def weight_n(self) -> float:
        """Aircraft weight ``m g`` (N)."""
        return self.uav.mass_kg * self.environment.g_m_s2

    @property
    def max_thrust_n(self) -> float:
        """Maximum collective thrust, 4 rotors (N)."""
        return 4.0 * self.rotor.max_thrust_per_rotor_n

    def phase(self, name: str) -> PhaseParams:
        """The parameters of phase ``name`` (``takeoff``, ``hover`` or ``landing``)."""
        try:
            return self.phases[name]
        except KeyError:
            raise ParameterError(f"phase.{name}: unknown phase (known: {', '.join(sorted(self.phases))})") from None

    def with_density(self, g_cm3: float) -> "ModelParams":
        """A copy with the cable density set to ``g_cm3`` (g/cm^3)."""
        try:
            val = float(g_cm3)
        except (TypeError, ValueError):
            raise ParameterError(f"cable.density: expected a number in g/cm^3, got {g_cm3!r}") from None
        if not math.isfinite(val) or val < 0:
            raise ParameterError(f"cable.density: must be a finite number >= 0 g/cm^3, got {g_cm3!r}")
        cable = dataclasses.replace(self.cable, density_kg_m3=val * 1000.0)
        return dataclasses.replace(self, cable=cable)

    def replace(self, **sections) -> "ModelParams":
        """``dataclasses.replace`` on the top level (sections are dataclasses)."""
        return dataclasses.replace(self, **sections)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-able) in the TOML layout, plus derived values."""
        d = {
            "name": self.name,
            "source": self.source,
            "description": self.description,
            "uav": dataclasses.asdict(self.uav),
            "rotor": dataclasses.asdict(self.rotor),
            "cable": {**dataclasses.asdict(self.cable), "anchor_m": list(self.cable.anchor_m)},
            "environment": dataclasses.asdict(self.environment),
            "phase": {
                k: {"vertical_speed_m_s": p.vertical_speed_m_s, "start_position_m": list(p.start_position_m),
                    "speed_gain_1_s": p.speed_gain_1_s}
                for k, p in self.phases.items()
            },
            "lyapunov": {**dataclasses.asdict(self.lyapunov), "densities_g_cm3": list(self.lyapunov.densities_g_cm3)},
            "derived": {
                "cable_weight_per_m_n": self.cable_weight_per_m,
                "density_g_cm3": self.density_g_cm3,
                "k_m": self.rotor.k_m,
                "weight_n": self.weight_n,
                "max_thrust_n": self.max_thrust_n,
            },
            "warnings": list(self.warnings),
        }
        return d


# ---------------------------------------------------------------------------
def list_presets() -> list[str]:
    """Names of the bundled presets (the TOML file stems), sorted."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def _read_toml(path: Path, label: str) -> dict:
    from logcheck._toml import read_toml

    return read_toml(path, label=label)


def _preset_raw(name: str, _seen: tuple[str, ...] = ()) -> dict:
    if not isinstance(name, str) or name not in list_presets():
        raise ParameterError(f"preset {name!r}: unknown preset (known: {', '.join(list_presets())})")
    raw = _read_toml(PRESET_DIR / f"{name}.toml", f"preset {name}")
    return _resolve_base(raw, f"preset {name}", _seen + (name,))


def _deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _resolve_base(raw: dict, label: str, seen: tuple[str, ...] = ()) -> dict:
    base = raw.get("base")
    if base is None:
        return raw
    if not isinstance(base, str):
        raise ParameterError(f"{label}: base: expected a preset name, got {base!r}")
    if base in seen:
        raise ParameterError(f"{label}: base: preset {base!r} inherits from itself")
    if base not in list_presets():
        raise ParameterError(f"{label}: base: unknown preset {base!r} (known: {', '.join(list_presets())})")
    merged = _deep_merge(_preset_raw(base, seen), {k: v for k, v in raw.items() if k != "base"})
    merged.pop("base", None)
    return merged


def _check_value(key: str, kind: str, cons: str, v: Any):
    def num(x, k=key):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ParameterError(f"{k}: expected a number, got {x!r}")
        x = float(x)
        if not math.isfinite(x):
            raise ParameterError(f"{k}: must be finite, got {x!r}")
        if cons == "pos" and not x > 0:
            raise ParameterError(f"{k}: must be > 0, got {x:g}")
        if cons == "nonneg" and not x >= 0:
            raise ParameterError(f"{k}: must be >= 0, got {x:g}")
        return x

    if kind == "float":
        return num(v)
    if kind == "str":
        if not isinstance(v, str):
            raise ParameterError(f"{key}: expected a string, got {v!r}")
        return v
    if kind in ("vec2", "vec3"):
        n = 2 if kind == "vec2" else 3
        if not isinstance(v, list) or len(v) != n:
            raise ParameterError(f"{key}: expected a list of {n} numbers, got {v!r}")
        return tuple(num(x, f"{key}[{i}]") for i, x in enumerate(v))
    if kind == "floatlist":
        if not isinstance(v, list) or not v:
            raise ParameterError(f"{key}: expected a non-empty list of numbers, got {v!r}")
        if len(v) > 64:
            raise ParameterError(f"{key}: at most 64 values, got {len(v)}")
        return tuple(num(x, f"{key}[{i}]") for i, x in enumerate(v))
    raise AssertionError(kind)  # pragma: no cover


def _section(raw: dict, name: str, schema_name: str, label: str) -> dict:
    sec = raw.get(name) if "." not in name else raw.get("phase", {}).get(name.split(".", 1)[1])
    if sec is None:
        raise ParameterError(f"{name}: missing section [{name}] in {label}")
    if not isinstance(sec, dict):
        raise ParameterError(f"{name}: expected a table [{name}], got {sec!r}")
    schema = _SCHEMA[schema_name]
    out = {}
    for k in sec:
        if k not in schema:
            close = [s for s in schema if s.split("_")[0] == str(k).split("_")[0]]
            hint = f" (did you mean {close[0]}?)" if close else f" (known: {', '.join(schema)})"
            raise ParameterError(f"{name}.{k}: unknown key{hint}")
    for k, (kind, cons) in schema.items():
        if k not in sec:
            raise ParameterError(f"{name}.{k}: missing key")
        out[k] = _check_value(f"{name}.{k}", kind, cons, sec[k])
    return out


def _apply_overrides(raw: dict, overrides: dict | None) -> dict:
    if not overrides:
        return raw
    raw = copy.deepcopy(raw)
    for dotted, value in overrides.items():
        parts = str(dotted).split(".")
        if len(parts) < 2:
            raise ParameterError(f"{dotted}: override keys are 'section.key' (e.g. cable.length_m)")
        node = raw
        for p in parts[:-1]:
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            if not isinstance(nxt, dict):
                raise ParameterError(f"{dotted}: {p} is not a section")
            node = nxt
        if isinstance(value, tuple):
            value = list(value)
        node[parts[-1]] = value
    return raw


def _build(raw: dict, label: str, source: str) -> ModelParams:
    known_top = {"name", "description", "uav", "rotor", "cable", "environment", "phase", "lyapunov"}
    for k in raw:
        if k not in known_top:
            raise ParameterError(f"{k}: unknown top-level key or section in {label} (known: {', '.join(sorted(known_top))})")
    name = raw.get("name", source)
    desc = raw.get("description", "")
    if not isinstance(name, str):
        raise ParameterError(f"name: expected a string, got {name!r}")
    if not isinstance(desc, str):
        raise ParameterError(f"description: expected a string, got {desc!r}")
    uav = UAVParams(**_section(raw, "uav", "uav", label))
    rotor = RotorParams(**_section(raw, "rotor", "rotor", label))
    cable = CableParams(**_section(raw, "cable", "cable", label))
    env = EnvironmentParams(**_section(raw, "environment", "environment", label))
    ph = raw.get("phase")
    if not isinstance(ph, dict):
        raise ParameterError(f"phase: missing sections [phase.takeoff], [phase.hover], [phase.landing] in {label}")
    for k in ph:
        if k not in PHASES:
            raise ParameterError(f"phase.{k}: unknown phase (known: {', '.join(PHASES)})")
    phases = {p: PhaseParams(name=p, **_section(raw, f"phase.{p}", "phase", label)) for p in PHASES}
    lyap = LyapunovParams(**_section(raw, "lyapunov", "lyapunov", label))
    if lyap.method not in _METHODS:
        raise ParameterError(f"lyapunov.method: unknown integrator {lyap.method!r} (known: {', '.join(_METHODS)})")
    if lyap.dt_reorth_s > lyap.t_end_s:
        raise ParameterError(f"lyapunov.dt_reorth_s: must not exceed lyapunov.t_end_s ({lyap.dt_reorth_s:g} > {lyap.t_end_s:g})")
    if lyap.t_transient_s >= lyap.t_end_s:
        raise ParameterError(f"lyapunov.t_transient_s: must be < lyapunov.t_end_s ({lyap.t_transient_s:g} >= {lyap.t_end_s:g})")
    if lyap.t_end_s / lyap.dt_reorth_s > 1e6:
        raise ParameterError("lyapunov.dt_reorth_s: more than 1e6 re-orthonormalisations requested")
    params = ModelParams(name=name, source=source, description=desc, uav=uav, rotor=rotor, cable=cable,
                         environment=env, phases=phases, lyapunov=lyap)
    _check_physical(params)
    return dataclasses.replace(params, warnings=tuple(_consistency_warnings(params)))


def _check_physical(p: ModelParams) -> None:
    """Raise ParameterError for parameter sets no analysis can use."""
    if p.max_thrust_n <= p.weight_n:
        raise ParameterError(
            f"rotor.max_thrust_per_rotor_n: 4 x {p.rotor.max_thrust_per_rotor_n:g} N cannot lift the aircraft's own "
            f"weight ({p.weight_n:.3g} N)")
    for name, ph in p.phases.items():
        z0 = ph.start_position_m[2]
        z_end = z0 + ph.vertical_speed_m_s * p.lyapunov.t_end_s
        az = p.cable.anchor_m[2]
        if z0 <= az or z_end <= az:
            raise ParameterError(
                f"phase.{name}.start_position_m: the reference path runs from z = {z0:g} m to {z_end:g} m over "
                f"lyapunov.t_end_s = {p.lyapunov.t_end_s:g} s and must stay above the anchor (z = {az:g} m)")
        if z_end <= 0.0 or z0 <= 0.0:
            raise ParameterError(f"phase.{name}.start_position_m: the reference path reaches the ground (z <= 0)")


def _consistency_warnings(p: ModelParams) -> list[str]:
    w = []
    if p.rotor.k_m > 0.1:
        w.append(f"rotor: K = C_Q/C_T = {p.rotor.k_m:.3g} m is implausible for a propeller (typically 0.01-0.03 m)")
    eps = p.cable_weight_per_m
    if eps > 0 and eps * 1.0 > p.weight_n:
        w.append(f"cable: weight per metre {eps:.3g} N/m exceeds the aircraft's weight ({p.weight_n:.3g} N): "
                 "one metre of cable outweighs the aircraft")
    if p.cable.density_kg_m3 < 10:
        w.append(f"cable.density_kg_m3 = {p.cable.density_kg_m3:g} is a gas density (air is 1.29 kg/m^3), not a cable's")
    if abs(p.uav.ixx_kg_m2 - p.uav.iyy_kg_m2) > 0.05 * max(p.uav.ixx_kg_m2, p.uav.iyy_kg_m2):
        w.append("uav: ixx and iyy differ by more than 5% for a frame assumed symmetric")
    r_mass = p.uav.mass_kg * p.uav.arm_length_m ** 2
    if p.uav.ixx_kg_m2 > r_mass:
        w.append(f"uav: ixx = {p.uav.ixx_kg_m2:g} kg m^2 exceeds m L^2 = {r_mass:.3g} kg m^2 "
                 "(all the mass at the rotor tips): inertias look about 20x too large")
    hover_omega = math.sqrt(p.weight_n / 4.0 / p.rotor.thrust_coefficient_n_s2)
    if not (100.0 < hover_omega < 3000.0):
        w.append(f"rotor: hover speed sqrt(mg / 4 C_T) = {hover_omega:.3g} rad/s is implausible")
    return w


def load_params(preset: str | None = None, path: str | os.PathLike | None = None,
                overrides: dict[str, Any] | None = None) -> ModelParams:
    """Load and validate a parameter set.

    Parameters
    ----------
    preset : str, optional
        A bundled preset name (see :func:`list_presets`).  Default
        ``f450-tethered`` when neither ``preset`` nor ``path`` is given.
    path : path-like, optional
        A TOML file.  It may name a preset in a top-level ``base = "..."`` key and
        override only some keys.  Mutually exclusive with ``preset``.
    overrides : dict, optional
        ``{"section.key": value}`` applied after loading (e.g.
        ``{"cable.length_m": 30, "phase.hover.vertical_speed_m_s": 0.0}``).

    Returns
    -------
    ModelParams

    Raises
    ------
    ParameterError
        Unknown preset, unreadable file, unknown / missing / mistyped key, or a
        non-physical value; the message names the key.
    """
    if preset is not None and path is not None:
        raise ParameterError("--preset/--params: give a preset or a parameter file, not both")
    if path is not None:
        label = os.fspath(path)
        raw = _read_toml(Path(path), label)
        raw = _resolve_base(raw, label)
        source = label
    else:
        name = preset or DEFAULT_PRESET
        raw = _preset_raw(name)
        label = f"preset {name}"
        source = f"preset:{name}"
    raw = _apply_overrides(raw, overrides)
    try:
        return _build(raw, label, source)
    except ParameterError as exc:
        if path is not None and not str(exc).startswith(label):
            raise ParameterError(f"{label}: {exc}") from None
        raise
