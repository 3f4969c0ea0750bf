"""Missions for the closed-loop simulator, as data (TOML).

A mission file is a flat TOML document plus optional tables::

    name = "hover-10m"
    mode = "auto"              # "auto" (MODE AUTO + CMD TAKEOFF/WAYPOINT/LAND)
                               # or "loiter" (LOITER, then MODE LAND)
    flights = 1                # the arm ... disarm sequence is repeated this many times
    ground_before_s = 8.0      # boot (log start) -> ARMED
    arm_to_takeoff_s = 3.0     # ARMED -> takeoff command (motors at idle meanwhile)
    takeoff_altitude_m = 10.0  # shorthand for one [[hover]] leg ...
    hover_s = 60.0             # ... with this duration
    climb_rate_m_s = 1.0
    descent_rate_m_s = 0.5
    vertical_accel_m_s2 = 1.0  # acceleration of the vertical reference ramps
    disarm_delay_s = 2.0       # LAND_COMPLETE -> DISARMED
    ground_after_s = 4.0       # DISARMED -> next flight's ARMED, or log end
    imu_log_hz = 50.0          # DataFlash IMU logging rate (1..50 Hz; ATT stays at 50 Hz); a lower
                               # rate keeps long logs small (the analysis does not use IMU)
    heading_deg = 0.0
    position_m = [0.0, 0.0]    # hover position north, east of home (m)
    home_m = [0.0, 0.0]        # take-off point in the model's ground frame (x north, y west; the
                               # cable anchor is the parameter set's cable.anchor_m); default: above
                               # the anchor (see logcheck.sim.run.home_xy)

    [[hover]]                  # several altitudes instead of takeoff_altitude_m / hover_s
    altitude_m = 10.0
    duration_s = 40.0

    [wind]        # see WindConfig
    [noise]       # see NoiseConfig
    [controller]  # see logcheck.model.controller.ControllerGains

Unknown keys and non-physical values raise :class:`~logcheck.errors.ParameterError`
naming the key.  :func:`check_feasible` refuses, before any simulation, a
mission the aircraft cannot fly with its cable.  :func:`vertical_profile` is
the trapezoidal altitude reference the simulator commands between legs.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path

from logcheck.errors import ParameterError

from logcheck.model.controller import ControllerGains

#: The built-in missions ship as package data beside the model's presets.
MISSIONS_DIR = Path(__file__).resolve().parent.parent / "model" / "missions"
#: Bounds on what one mission may make the simulator allocate (100 Hz state, noise and log buffers).
MAX_LOG_S = 3600.0
MAX_LEGS = 50


@dataclass
class WindConfig:
    """Mean wind plus gusts (first-order Gauss-Markov per axis, a Dryden-like low-order model).

    The gust velocity per axis is ``w' = -w/tau + sigma sqrt(2/tau) xi`` (xi white),
    whose stationary standard deviation is ``sigma`` and correlation time ``tau``;
    this is the first-order approximation of the Dryden spectrum with
    ``tau = L/V``.  Wind acts on the aircraft as quadratic drag
    ``F = 0.5 rho CdA |v_rel| v_rel`` with ``v_rel = wind - ground velocity``;
    a small random torque (same process, ``torque_sigma_n_m``) stands for
    turbulence acting on the rotors.  The cable's own drag is not modelled.
    """

    mean_m_s: float = 1.5
    from_deg: float = 270.0
    gust_sigma_m_s: float = 0.7
    gust_tau_s: float = 2.0
    vertical_sigma_m_s: float = 0.2
    drag_area_m2: float = 0.05
    air_density_kg_m3: float = 1.225
    torque_sigma_n_m: float = 0.004
    torque_tau_s: float = 0.3


@dataclass
class NoiseConfig:
    """Sensor and estimator error levels (standard deviations; ``scale`` multiplies all).

    Defaults are typical of an APM 2.8 with a u-blox NEO-6/7 GPS and an MS5611
    barometer: GPS horizontal position error ~0.5 m correlated over tens of
    seconds, GPS velocity 0.1 m/s, barometer 0.1 m white plus 0.3 m slow drift,
    gyro 0.01 rad/s and accelerometer 0.3 m/s^2 per sample (vibration), and an
    inertial-navigation / attitude estimate whose errors are smaller and
    correlated (DCM attitude ~0.2 deg).
    """

    scale: float = 1.0
    gps_pos_m: float = 0.5
    gps_pos_tau_s: float = 20.0
    gps_alt_m: float = 1.0
    gps_vel_m_s: float = 0.1
    baro_alt_m: float = 0.1
    baro_drift_m: float = 0.3
    baro_drift_tau_s: float = 30.0
    gyro_rad_s: float = 0.01
    accel_m_s2: float = 0.3
    att_est_rad: float = 0.0035
    att_est_tau_s: float = 2.0
    inav_pos_m: float = 0.25
    inav_pos_tau_s: float = 10.0
    inav_alt_m: float = 0.1
    inav_alt_tau_s: float = 5.0
    inav_vel_m_s: float = 0.05
    inav_vel_tau_s: float = 1.0


@dataclass
class HoverLeg:
    altitude_m: float
    duration_s: float


@dataclass
class Mission:
    """A validated mission (see the module docstring for the TOML keys)."""

    name: str = "default"
    mode: str = "auto"
    flights: int = 1
    ground_before_s: float = 8.0
    arm_to_takeoff_s: float = 3.0
    hover: list[HoverLeg] = field(default_factory=lambda: [HoverLeg(10.0, 60.0)])
    climb_rate_m_s: float = 1.0
    descent_rate_m_s: float = 0.5
    vertical_accel_m_s2: float = 1.0
    disarm_delay_s: float = 2.0
    ground_after_s: float = 4.0
    imu_log_hz: float = 50.0
    heading_deg: float = 0.0
    position_m: tuple[float, float] = (0.0, 0.0)
    home_m: tuple[float, float] | None = None
    wind: WindConfig = field(default_factory=WindConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    controller: ControllerGains = field(default_factory=ControllerGains)
    source: str | None = None

    @property
    def max_altitude_m(self) -> float:
        return max(leg.altitude_m for leg in self.hover)

    def planned_duration_s(self) -> float:
        """Rough length of the whole log (s), used to size noise buffers."""
        per = self.ground_before_s + self.arm_to_takeoff_s
        z = 0.0
        for leg in self.hover:
            rate = self.climb_rate_m_s if leg.altitude_m >= z else self.descent_rate_m_s
            per += abs(leg.altitude_m - z) / rate + rate / self.vertical_accel_m_s2 + leg.duration_s
            z = leg.altitude_m
        per += z / self.descent_rate_m_s + 3.0 + self.disarm_delay_s + 1.0
        return self.flights * per + self.ground_after_s

    def to_dict(self) -> dict:
        return {
            "name": self.name, "mode": self.mode, "flights": self.flights,
            "ground_before_s": self.ground_before_s, "arm_to_takeoff_s": self.arm_to_takeoff_s,
            "hover": [{"altitude_m": h.altitude_m, "duration_s": h.duration_s} for h in self.hover],
            "climb_rate_m_s": self.climb_rate_m_s, "descent_rate_m_s": self.descent_rate_m_s,
            "vertical_accel_m_s2": self.vertical_accel_m_s2, "disarm_delay_s": self.disarm_delay_s,
            "ground_after_s": self.ground_after_s, "imu_log_hz": self.imu_log_hz, "heading_deg": self.heading_deg,
            "position_m": list(self.position_m),
            "home_m": None if self.home_m is None else list(self.home_m),
            "wind": {f.name: getattr(self.wind, f.name) for f in fields(self.wind)},
            "noise": {f.name: getattr(self.noise, f.name) for f in fields(self.noise)},
            "controller": self.controller.to_dict(),
            "source": self.source,
        }


# key -> (minimum, strictly greater?) for the flat mission keys
_POSITIVE = {
    "climb_rate_m_s": (0.05, False), "descent_rate_m_s": (0.05, False), "vertical_accel_m_s2": (0.05, False),
    "imu_log_hz": (1.0, False),
}
_NONNEG = ("ground_before_s", "arm_to_takeoff_s", "disarm_delay_s", "ground_after_s")
_LIMITS = {  # sanity upper bounds, so a typo does not simulate for an hour
    "climb_rate_m_s": 10.0, "descent_rate_m_s": 5.0, "vertical_accel_m_s2": 10.0, "imu_log_hz": 50.0,
    "ground_before_s": 600.0, "arm_to_takeoff_s": 120.0, "disarm_delay_s": 60.0, "ground_after_s": 600.0,
}


def _num(where: str, value, lo=None, hi=None, strict=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{where}: must be a finite number, got {value!r}")
    v = float(value)
    if lo is not None and (v <= lo if strict else v < lo):
        raise ParameterError(f"{where}: must be {'>' if strict else '>='} {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise ParameterError(f"{where}: must be <= {hi:g}, got {v:g}")
    return v


def _dataclass_from(cls, table, where: str):
    if not isinstance(table, dict):
        raise ParameterError(f"{where}: must be a table")
    obj = cls()
    known = {f.name for f in fields(cls)}
    for key, value in table.items():
        if key not in known:
            raise ParameterError(f"{where}.{key}: unknown key (known: {', '.join(sorted(known))})")
        lo = -360.0 if key == "from_deg" else 0.0
        setattr(obj, key, _num(f"{where}.{key}", value, lo=lo))
    if cls is WindConfig:
        for k in ("gust_tau_s", "torque_tau_s", "air_density_kg_m3"):
            _num(f"{where}.{k}", getattr(obj, k), lo=0.0, strict=True)
    if cls is NoiseConfig:
        for f in fields(cls):
            if f.name.endswith("_tau_s"):
                _num(f"{where}.{f.name}", getattr(obj, f.name), lo=0.0, strict=True)
    return obj


def mission_from_dict(doc: dict, source: str = "mission") -> Mission:
    """Validate a parsed mission document and return a :class:`Mission`.

    ``source`` prefixes every error message (normally the file path).
    """
    if not isinstance(doc, dict):
        raise ParameterError(f"{source}: a mission must be a TOML table")
    m = Mission(source=source)
    shorthand = {}
    for key, value in doc.items():
        where = f"{source}: {key}"
        if key in ("takeoff_altitude_m", "hover_s"):
            shorthand[key] = _num(where, value, lo=0.0, strict=True)
        else:
            _set_key(m, key, value, where, source)
    if shorthand:
        if "hover" in doc:
            k = sorted(shorthand)[0]
            raise ParameterError(f"{source}: {k}: give either takeoff_altitude_m/hover_s or [[hover]] legs, not both")
        m.hover = [_shorthand_leg(shorthand, m.hover[0], source)]
    if len(m.hover) > MAX_LEGS:
        raise ParameterError(f"{source}: hover: at most {MAX_LEGS} legs, got {len(m.hover)}")
    total = m.planned_duration_s()
    if total > MAX_LOG_S:
        raise ParameterError(
            f"{source}: flights: the mission would log about {total:.0f} s, more than the {MAX_LOG_S:.0f} s "
            "the simulator accepts (shorten hover durations or fewer flights)")
    return m


def _set_key(m: Mission, key: str, value, where: str, source: str) -> None:
    """Check one key of a mission document (not the take-off shorthand) and set it on ``m``."""
    flat = {f.name for f in fields(Mission)} - {"hover", "wind", "noise", "controller", "source"}
    if key == "hover":
        m.hover = _hover_legs(value, where)
    elif key == "wind":
        m.wind = _dataclass_from(WindConfig, value, f"{source}: wind")
    elif key == "noise":
        m.noise = _dataclass_from(NoiseConfig, value, f"{source}: noise")
    elif key == "controller":
        if not isinstance(value, dict):
            raise ParameterError(f"{where}: must be a table")
        m.controller = ControllerGains.from_dict(value, where=f"{source}: controller")
    elif key == "name":
        if not isinstance(value, str) or not value or len(value) > 64:
            raise ParameterError(f"{where}: must be a non-empty string of at most 64 characters")
        m.name = value
    elif key == "mode":
        if value not in ("auto", "loiter"):
            raise ParameterError(f"{where}: must be \"auto\" or \"loiter\", got {value!r}")
        m.mode = value
    elif key == "flights":
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 20:
            raise ParameterError(f"{where}: must be an integer from 1 to 20, got {value!r}")
        m.flights = value
    elif key == "heading_deg":
        m.heading_deg = _num(where, value, lo=-360.0, hi=360.0)
    elif key == "position_m":
        m.position_m = _xy(value, where, "must be [north, east] in metres")
    elif key == "home_m":
        m.home_m = _xy(value, where, "must be [x, y], the take-off point in the model's ground frame (m)")
    elif key in _POSITIVE:
        lo, _ = _POSITIVE[key]
        setattr(m, key, _num(where, value, lo=lo, hi=_LIMITS[key]))
    elif key in _NONNEG:
        setattr(m, key, _num(where, value, lo=0.0, hi=_LIMITS[key]))
    elif key in flat:  # pragma: no cover - every flat key is handled above
        raise ParameterError(f"{where}: cannot be set")
    else:
        known = sorted(flat | {"takeoff_altitude_m", "hover_s", "hover", "wind", "noise", "controller"})
        raise ParameterError(f"{where}: unknown mission key (known: {', '.join(known)})")


def _hover_legs(value, where: str) -> list[HoverLeg]:
    """The ``[[hover]]`` legs of a mission document, each checked."""
    if not isinstance(value, list) or not value:
        raise ParameterError(f"{where}: must be a non-empty array of tables [[hover]]")
    legs = []
    for i, leg in enumerate(value):
        w = f"{where}[{i}]"
        if not isinstance(leg, dict):
            raise ParameterError(f"{w}: must be a table with altitude_m and duration_s")
        bad = set(leg) - {"altitude_m", "duration_s"}
        if bad:
            raise ParameterError(f"{w}.{sorted(bad)[0]}: unknown key (known: altitude_m, duration_s)")
        if "altitude_m" not in leg or "duration_s" not in leg:
            raise ParameterError(f"{w}: needs altitude_m and duration_s")
        legs.append(HoverLeg(
            _num(f"{w}.altitude_m", leg["altitude_m"], lo=0.5, hi=1000.0),
            _num(f"{w}.duration_s", leg["duration_s"], lo=0.0, hi=3600.0),
        ))
    return legs


def _xy(value, where: str, must: str) -> tuple[float, float]:
    """A horizontal position ``[a, b]`` (m), each coordinate within 1 km."""
    if not isinstance(value, list) or len(value) != 2:
        raise ParameterError(f"{where}: {must}")
    return _num(where, value[0], lo=-1000, hi=1000), _num(where, value[1], lo=-1000, hi=1000)


def _shorthand_leg(shorthand: dict, default: HoverLeg, source: str) -> HoverLeg:
    """The one hover leg of ``takeoff_altitude_m`` / ``hover_s``, the other from ``default`` when not given."""
    alt = shorthand.get("takeoff_altitude_m", default.altitude_m)
    dur = shorthand.get("hover_s", default.duration_s)
    if alt < 0.5 or alt > 1000:
        raise ParameterError(f"{source}: takeoff_altitude_m: must be between 0.5 and 1000 m, got {alt:g}")
    if dur > 3600:
        raise ParameterError(f"{source}: hover_s: must be <= 3600 s, got {dur:g}")
    return HoverLeg(alt, dur)


def _toml_load(path: Path) -> dict:
    from logcheck._toml import read_toml

    return read_toml(path, label=f"{path} (mission)")


def builtin_missions() -> list[str]:
    """Names of the missions shipped in ``logcheck/model/missions/`` (:data:`MISSIONS_DIR`)."""
    return sorted(p.stem for p in MISSIONS_DIR.glob("*.toml"))


def load_mission(path: str | os.PathLike | None = None, name: str | None = None) -> Mission:
    """Load a mission from a TOML file, or a built-in one by ``name`` (default ``"hover"``)."""
    if path is not None:
        p = Path(path)
        return mission_from_dict(_toml_load(p), source=str(p))
    name = name or "hover"
    p = MISSIONS_DIR / f"{name}.toml"
    if not p.is_file():
        raise ParameterError(f"{name}: unknown built-in mission (known: {', '.join(builtin_missions())})")
    return mission_from_dict(_toml_load(p), source=f"builtin:{name}")


def check_feasible(mission: Mission, airframe, cable_load_at, cable_length_m: float | None,
                   anchor_distance_at) -> list[str]:
    """Refuse a mission the aircraft cannot fly with its cable; return warnings.

    Parameters
    ----------
    mission : Mission
    airframe : logcheck.model.controller.Airframe
    cable_load_at : callable
        ``h -> downward cable force (N)`` on the aircraft hovering at the mission
        position at height ``h`` above home.
    cable_length_m : float or None
        Cable length (None: unlimited).
    anchor_distance_at : callable
        ``h -> straight-line distance (m)`` from the anchor to the aircraft.

    Raises
    ------
    ParameterError
        If the rotors' total thrust cannot carry weight plus cable load at the
        highest hover altitude, or a hover altitude needs more cable than there is.
    """
    warnings = []
    src = mission.source or "mission"
    weight = airframe.mass_kg * airframe.g
    for i, leg in enumerate(mission.hover):
        h = leg.altitude_m
        if cable_length_m is not None:
            dist = anchor_distance_at(h)
            if dist > cable_length_m:
                raise ParameterError(
                    f"{src}: hover[{i}].altitude_m: {h:g} m puts the aircraft {dist:.2f} m from the cable anchor, "
                    f"beyond the cable length of {cable_length_m:g} m")
        load = cable_load_at(h)
        need = weight + load
        if need >= airframe.thrust_max_n:
            raise ParameterError(
                f"{src}: hover[{i}].altitude_m: hovering at {h:g} m needs {need:.2f} N "
                f"(weight {weight:.2f} N + cable {load:.2f} N) but the rotors give at most {airframe.thrust_max_n:.2f} N")
        if need > 0.8 * airframe.thrust_max_n:
            warnings.append(
                f"{src}: hover at {h:g} m needs {100 * need / airframe.thrust_max_n:.0f}% of maximum thrust "
                "(little margin for control)")
    return warnings


def vertical_profile(z0, z1, vmax, amax):
    """Vertical reference from z0 to z1: returns (duration, f(t) -> (z, vz)) with |v| <= vmax, |a| <= amax."""
    dz = z1 - z0
    s = 1.0 if dz >= 0 else -1.0
    D = abs(dz)
    if D == 0.0:
        return 0.0, lambda t: (z1, 0.0)
    ta = vmax / amax
    if amax * ta * ta >= D:  # triangular profile
        ta = math.sqrt(D / amax)
        vmax = amax * ta
        tc = 0.0
    else:
        tc = (D - amax * ta * ta) / vmax
    T = 2 * ta + tc

    def f(t):
        if t <= 0:
            return z0, 0.0
        if t < ta:
            return z0 + s * 0.5 * amax * t * t, s * amax * t
        if t < ta + tc:
            return z0 + s * (0.5 * amax * ta * ta + vmax * (t - ta)), s * vmax
        if t < T:
            r = T - t
            return z1 - s * 0.5 * amax * r * r, s * amax * r
        return z1, 0.0

    return T, f
