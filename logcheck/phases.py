"""Flight and phase segmentation: every flight in a log, and its takeoff, hover and landing.

A log holds zero or more *flights* (liftoff to touchdown).  Each flight is cut
into contiguous *phases*:

``takeoff``
    from liftoff until the climb first ends (the first sustained stretch that is
    not a climb: a hold, a level transit or the start of a descent);
``hover``
    holding altitude *and* horizontal position: a small climb rate (see
    step 7) and a horizontal speed, averaged over ``hover_speed_window_s``,
    of at most ``hover_speed_max_m_s``, sustained for at least
    ``min_hover_s``; brief gust-driven excursions that stay inside the hold
    region do not split it (step 7).  Flying along at constant altitude is a
    transit (``maneuver``), not a hover;
``landing``
    the final descent that ends in a touchdown, from the end of the last
    sustained non-descending stretch (hold, transit or climb).  A change of
    descent rate on the way down (LAND mode slowing near the ground) does not
    split it, because both parts are descents.  Only flights that end
    ``landed`` get a landing: the fall of a crash is a ``maneuver``;
``maneuver``
    any other airborne time (later climbs and descents, transits, circles);
``ground``
    armed or disarmed on the ground, between and around flights
    (:attr:`Segmentation.ground`).

Method
------
1. **Altitude and position.**  The height is ``Flight.position.z_m`` (the
   reader's best altitude source), else the first usable column of
   ``Flight.altitude``; with neither, :class:`~logcheck.errors.LogcheckError`.
   A running median over ``despike_samples`` samples removes short glitches
   (APM 2 baro spikes).  Horizontal speed comes from ``position.x_m/y_m``
   (GPS, NTUN or EKF), else from ``velocity.vn_m_s/ve_m_s``; with neither,
   hover is judged from the climb rate alone and a warning says so.
2. **Chunks.**  The altitude samples are split where logging stops for more
   than ``gap_split_s`` (a tlog with minutes of silence while disarmed), so a
   gap never merges two flights; a gap inside one armed stretch (a telemetry
   drop-out in flight) is interpolated instead, with a warning.  Each chunk is
   resampled on a uniform grid of ``resample_hz`` and smoothed with a
   Savitzky-Golay filter (window ``smooth_window_s``, order
   ``smooth_polyorder``), which gives the climb rate and horizontal speed as
   derivatives of the local polynomial fits.
3. **Where a flight can be.**  Only while armed (ARMED/DISARMED events or
   HEARTBEAT), when the log says; with no armed information, the whole chunk.
   The ground reference of an armed stretch is the median height over the
   ``ground_ref_window_s`` before the throttle first leaves idle (or, without
   a throttle, over the first still second after arming), which skips an
   inertial altitude still converging after arming.
4. **Airborne.**  A Schmitt trigger on the height above the ground reference:
   airborne above ``liftoff_height_m``, on the ground again below
   ``touchdown_height_m``.  Hints override it: an idle throttle
   (``<= throttle_ground_max``) means ground; LAND_COMPLETE or MAVLink
   ``ON_GROUND`` mean ground where the vehicle is nearly still and below
   ``hint_max_height_m``.  Hints are debounced: toggles faster than
   ``min_ground_s`` are bridged and shorter states dropped, so the hundred
   LAND_COMPLETE/NOT_LANDED toggles after a hard landing count as one landing.
   An apparent ground spell flown at ``throttle_air_frac`` of the flight's
   median throttle or more is low flight over a drifting altitude.  Ground
   spells shorter than ``min_ground_s`` (bounces) are bridged and airborne
   spells shorter than ``min_flight_s`` dropped.
5. **Boundaries.**  Liftoff moves back from the threshold crossing while the
   vehicle climbs faster than ``climb_start_m_s`` or is still above half the
   touchdown height; touchdown moves forward while it descends faster than
   that.  A flight ended by a hint or a disarm while the altitude still reads
   high (drift) ends where the last descent stopped (searched back up to
   ``touchdown_search_s``).
6. **How it ended.**  ``crashed`` when, near the end, the mean descent rate
   over ``crash_window_s`` exceeds ``crash_descent_m_s``, the tilt exceeds
   ``crash_tilt_deg``, or the autopilot logged a crash-check error (ERR
   subsystem 12); else ``log_end`` when the data end while airborne; else
   ``landed`` (a disarm inside a data gap that follows an airborne chunk is
   a landing that was not seen, with a warning).
7. **Phases.**  A *hold* is ``|climb| <= threshold`` where the threshold is
   ``hold_noise_factor`` x the flight's median ``|climb|`` clipped to
   ``[hold_climb_min_m_s, hold_climb_max_m_s]`` (quiet sensors tell a slow
   climb from a hold).  Takeoff ends at the first non-climbing stretch of at
   least ``min_level_s``; when the flight's hold threshold is below
   ``min(half the take-off climb rate, hold_climb_max_m_s)`` (a long quiet
   hover lowers it) the end moves back to where the climb rate fell through
   that rate, so the tail of the deceleration is not counted as climb.  The
   landing starts at the end of the last non-descending stretch of at least
   ``min_level_s`` (moved back to the descent onset), or at the last LAND-mode
   entry / MAVLink ``LANDING`` state / DataFlash CMD ``NAV_LAND`` (CId 21) if
   no sustained climb follows it; such a hint up to ``land_hint_snap_s``
   *after* the altitude-based onset moves the start forward to it when the
   vehicle stayed within ``hover_alt_band_m`` of its hold altitude until then
   (a gust sag just before the LAND command is hover).
   **Hovers** are holds whose horizontal speed, as a centred running mean
   over ``hover_speed_window_s``, is ``<= hover_speed_max_m_s`` (a gust's
   speed spike averages out, a transit does not); interruptions shorter than
   ``merge_gap_s`` are bridged.  Hover fragments separated by at most
   ``hover_merge_gap_s`` are then one hover when the excursion, and the start
   of the next fragment, stay inside the *hold region*: within
   ``hover_alt_band_m`` of the hold altitude and ``hover_radius_m`` of the
   hold point, both medians over the last ``hover_ref_s`` of the hover so far.
   Gusts push the instantaneous climb rate over a quiet flight's hold
   threshold and the speed over the hover limit for a second or so without
   moving the aircraft off its spot; a transit to another place or a step to
   another altitude leaves the region and stays a maneuver, however short.
   Samples are labelled (landing over takeoff over hover over maneuver) and
   merged into contiguous phases; hovers cut below ``min_hover_s`` by the
   takeoff or landing revert to maneuver.

Boundaries are grid samples, i.e. resolved to ``1 / resample_hz``.

Validation: synthetic profiles with known joints (ramps, holds, transits,
two-rate and stepped LAND descents, crashes, flights cut off in the air, gaps,
flapping events, glitches, drifting baro, converging estimators; every
boundary within 1 s, ``tests/test_phases.py``); a simulated 240 s hover in gusty
wind (one hover, every boundary within 1 s) and a synthetic hover with gust
spikes of 1.9 m/s and 0.3 m/s climb-rate sags (one hover), next to brief
transits and altitude steps that stay maneuvers; the simulator's sample logs
against their ``.truth.json`` (worst boundary error 0.91 s over 12 logs,
``tests/test_phases_real.py``); and the real logs of ``../shared/real_logs``
(five flights in the five-flight tlog, none in the disarmed one, the crashes
not ``landed``, the brown-out's second flight ending in the air).

References
----------
A. Savitzky and M. J. E. Golay, "Smoothing and differentiation of data by
simplified least squares procedures", Anal. Chem. 36 (1964) 1627-1639.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from .errors import LogcheckError, ParameterError, input_error

__all__ = [
    "PHASE_KINDS",
    "ENDINGS",
    "SegmentParams",
    "Phase",
    "FlightSegment",
    "Segmentation",
    "Override",
    "OverrideFlight",
    "segment",
    "load_override",
    "override_from_dict",
]

PHASE_KINDS = ("takeoff", "hover", "landing", "maneuver", "ground")
ENDINGS = ("landed", "crashed", "log_end")


# --------------------------------------------------------------------------- parameters


def _p(default, doc: str, unit: str = ""):
    return field(default=default, metadata={"doc": doc, "unit": unit})


@dataclass(frozen=True)
class SegmentParams:
    """Thresholds of the segmentation, with defaults for small multicopters (F450 class).

    Every field is documented in ``docs/phases.md``; ``SegmentParams.describe()``
    lists them with units.  Load from TOML with :meth:`from_toml` (a
    ``[segment]`` table, or top-level keys), or override with :meth:`replace`.
    Unknown keys raise :class:`~logcheck.errors.ParameterError` naming the key.
    """

    resample_hz: float = _p(10.0, "uniform grid rate for smoothing; boundaries are resolved to 1/resample_hz", "Hz")
    smooth_window_s: float = _p(1.5, "Savitzky-Golay window length for height, climb rate and horizontal speed", "s")
    smooth_polyorder: int = _p(2, "Savitzky-Golay polynomial order", "")
    gap_split_s: float = _p(5.0, "a gap in the altitude data longer than this splits the log into chunks", "s")
    liftoff_height_m: float = _p(0.5, "height above the ground reference that makes the vehicle airborne", "m")
    touchdown_height_m: float = _p(0.25, "height below which the vehicle is on the ground again (hysteresis)", "m")
    ground_ref_window_s: float = _p(3.0, "the ground reference is the median height over this long before the throttle leaves idle (or after arming)", "s")
    climb_start_m_s: float = _p(0.1, "climb (descent) rate that marks the true liftoff (touchdown) instant", "m/s")
    hold_climb_max_m_s: float = _p(0.3, "largest |climb rate| of a hold (hover or level transit)", "m/s")
    hold_climb_min_m_s: float = _p(
        0.1, "smallest hold threshold: per flight the threshold is hold_noise_factor x median |climb rate|, "
        "clipped to [hold_climb_min_m_s, hold_climb_max_m_s]", "m/s"
    )
    hold_noise_factor: float = _p(
        3.0, "hold threshold in units of the flight's median |climb rate| (quiet sensors: slow climbs are not holds)", ""
    )
    hover_speed_max_m_s: float = _p(0.8, "largest horizontal speed of a hover; faster level flight is a transit", "m/s")
    min_hover_s: float = _p(3.0, "shortest hover", "s")
    hover_speed_window_s: float = _p(
        2.0, "horizontal speed is judged as its running mean over this window (centred), so a gust's brief "
        "speed spike does not end a hover while a sustained transit still does (0 = instantaneous speed)", "s"
    )
    hover_merge_gap_s: float = _p(
        3.0, "hover fragments separated by an excursion at most this long are one hover, if the excursion "
        "stays inside the hold region (hover_radius_m, hover_alt_band_m)", "s"
    )
    hover_radius_m: float = _p(
        1.0, "hold region, horizontally: distance from the hold point (median position over the last "
        "hover_ref_s of the hover so far) that a merged excursion and the next fragment must stay within", "m"
    )
    hover_alt_band_m: float = _p(
        0.5, "hold region, vertically: distance from the hold altitude that a merged excursion and the next "
        "fragment must stay within", "m"
    )
    hover_ref_s: float = _p(5.0, "the hold point and altitude are medians over this long at the end of the hover so far", "s")
    land_hint_snap_s: float = _p(
        3.0, "a LAND command / LAND mode / MAVLink LANDING at most this long after the altitude-based landing "
        "onset starts the landing instead, if the vehicle is still inside the hold band until then "
        "(a gust sag just before the command is hover)", "s"
    )
    min_level_s: float = _p(1.5, "shortest non-climbing (non-descending) stretch that ends a takeoff (starts a landing)", "s")
    merge_gap_s: float = _p(0.5, "interruptions shorter than this inside a hold, climb or descent are bridged", "s")
    min_flight_s: float = _p(3.0, "shortest flight; shorter airborne spells are altitude noise", "s")
    touchdown_search_s: float = _p(
        30.0, "how far back from a land-complete/idle hint or a disarm the end of the last descent is searched", "s"
    )
    min_ground_s: float = _p(2.0, "shortest ground spell (shorter: a bounce) and shortest land-complete hint", "s")
    hint_max_height_m: float = _p(3.0, "land-complete / MAVLink ON_GROUND hints may override the altitude only below this height", "m")
    throttle_ground_max: float = _p(0.1, "throttle (0..1) at or below which the vehicle is on the ground (idle)", "")
    throttle_air_frac: float = _p(
        0.7,
        "an apparent ground spell whose median throttle is at least this fraction of the flight's median throttle "
        "is low flight over a drifting altitude, not a landing",
        "",
    )
    despike_samples: int = _p(5, "running-median length applied to the raw altitude (removes short glitches; 1 = off)", "samples")
    use_hints: bool = _p(
        True,
        "use land-complete events, MAVLink landed state, LAND mode and throttle as hints "
        "(the armed state always bounds flights)",
        "",
    )
    crash_descent_m_s: float = _p(
        4.0, "mean descent rate over crash_window_s, near the end of a flight, that makes it a crash", "m/s"
    )
    crash_tilt_deg: float = _p(60.0, "tilt (from vertical) near the end of a flight that makes it a crash", "deg")
    crash_window_s: float = _p(2.0, "how long before/after the end of a flight the crash criteria are checked", "s")

    # ---- construction

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def describe(cls) -> list[tuple[str, Any, str, str]]:
        """``[(name, default, unit, doc), ...]`` for every threshold."""
        return [(f.name, f.default, f.metadata.get("unit", ""), f.metadata.get("doc", "")) for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, where: str = "segment") -> "SegmentParams":
        """Build from a mapping; unknown keys or bad values raise ParameterError."""
        return cls().replace(where=where, **dict(data or {}))

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> "SegmentParams":
        """Read ``[segment]`` (or, if absent, the top-level scalar keys) of a TOML file."""
        data = _read_toml(path)
        if "segment" in data:
            table = data["segment"]
            if not isinstance(table, dict):
                raise input_error(path, "[segment] must be a table", ParameterError)
        else:
            table = {k: v for k, v in data.items() if not isinstance(v, dict)}
        return cls.from_dict(table, where=f"{os.fspath(path)}: segment")

    def replace(self, where: str = "segment", **changes) -> "SegmentParams":
        """A copy with ``changes`` applied (values coerced and validated)."""
        names = {f.name: f for f in dataclasses.fields(self)}
        coerced = {}
        for key, value in changes.items():
            if key not in names:
                raise ParameterError(f"{where}.{key}: unknown segmentation parameter (known: {', '.join(names)})")
            coerced[key] = _coerce(value, type(names[key].default), f"{where}.{key}")
        out = dataclasses.replace(self, **coerced)
        out._validate(where)
        return out

    @classmethod
    def coerce(cls, params: "SegmentParams | Mapping[str, Any] | None") -> "SegmentParams":
        if params is None:
            return cls()
        if isinstance(params, SegmentParams):
            return params
        if isinstance(params, Mapping):
            return cls.from_dict(params)
        raise ParameterError(f"segment: params must be SegmentParams, a dict or None, not {type(params).__name__}")

    def _validate(self, where: str) -> None:
        positive = [
            "resample_hz", "smooth_window_s", "gap_split_s", "liftoff_height_m", "touchdown_height_m",
            "ground_ref_window_s", "hold_climb_max_m_s", "hold_climb_min_m_s", "hold_noise_factor", "hover_speed_max_m_s", "min_hover_s", "min_level_s",
            "min_flight_s", "min_ground_s", "crash_descent_m_s", "crash_tilt_deg", "crash_window_s",
            "hint_max_height_m", "touchdown_search_s", "hover_radius_m", "hover_alt_band_m", "hover_ref_s",
        ]
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{where}.{name}: must be a finite number > 0 (got {v!r})")
        for name in ("climb_start_m_s", "merge_gap_s", "throttle_ground_max", "throttle_air_frac",
                     "hover_speed_window_s", "hover_merge_gap_s", "land_hint_snap_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"{where}.{name}: must be a finite number >= 0 (got {v!r})")
        if self.hold_climb_min_m_s > self.hold_climb_max_m_s:
            raise ParameterError(
                f"{where}.hold_climb_min_m_s: must not exceed hold_climb_max_m_s ({self.hold_climb_max_m_s})"
            )
        if self.touchdown_height_m >= self.liftoff_height_m:
            raise ParameterError(f"{where}.touchdown_height_m: must be below liftoff_height_m ({self.liftoff_height_m})")
        if not 1 <= self.despike_samples <= 51:
            raise ParameterError(f"{where}.despike_samples: must be 1..51 (got {self.despike_samples})")
        if not 0 <= self.smooth_polyorder <= 5:
            raise ParameterError(f"{where}.smooth_polyorder: must be 0..5 (got {self.smooth_polyorder})")
        if self.resample_hz > 1000:
            raise ParameterError(f"{where}.resample_hz: at most 1000 Hz (got {self.resample_hz})")
        if self.crash_tilt_deg > 180:
            raise ParameterError(f"{where}.crash_tilt_deg: at most 180 (got {self.crash_tilt_deg})")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _coerce(value, typ, where: str):
    if typ is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in {"true", "1", "yes", "on", "false", "0", "no", "off"}:
            return value.strip().lower() in {"true", "1", "yes", "on"}
        raise ParameterError(f"{where}: expected true or false (got {value!r})")
    if isinstance(value, bool):
        raise ParameterError(f"{where}: expected a number (got {value!r})")
    try:
        num = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}: expected a number (got {value!r})") from None
    if typ is int:
        if not num.is_integer():
            raise ParameterError(f"{where}: expected an integer (got {value!r})")
        return int(num)
    return num


def _read_toml(path) -> dict:
    from ._toml import read_toml

    return read_toml(path)


# --------------------------------------------------------------------------- results


@dataclass
class Phase:
    """One contiguous phase.  Times in seconds since boot; altitudes as the log's height above home."""

    phase: str
    start_s: float
    end_s: float
    duration_s: float
    alt_min_m: float
    alt_max_m: float
    mean_climb_m_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "phase": self.phase,
            "start_s": _r(self.start_s),
            "end_s": _r(self.end_s),
            "duration_s": _r(self.duration_s),
            "alt_min_m": _r(self.alt_min_m),
            "alt_max_m": _r(self.alt_max_m),
            "mean_climb_m_s": _r(self.mean_climb_m_s),
        }


@dataclass
class FlightSegment:
    """One flight, liftoff to touchdown (or crash, or the end of the log).

    ``phases`` tile ``[start_s, end_s]`` without gaps or overlaps.
    """

    index: int
    start_s: float
    end_s: float
    ended: str
    phases: list[Phase] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def phases_of(self, kind: str) -> list[Phase]:
        _check_kind(kind)
        return [p for p in self.phases if p.phase == kind]

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "start_s": _r(self.start_s),
            "end_s": _r(self.end_s),
            "ended": self.ended,
            "phases": [p.to_dict() for p in self.phases],
        }


@dataclass
class Segmentation:
    """The result of :func:`segment`.

    Attributes
    ----------
    flights : list of FlightSegment
    parameters : dict
        The thresholds used (``SegmentParams.to_dict()``), or for an override
        ``{"override": path}``.
    source : str
        ``"auto"`` or ``"override"``.
    warnings : list of str
        One line each (missing sources, drifting altitude, data gaps...).
    ground : list of Phase
        Ground spells (armed or disarmed) before, between and after flights.
    altitude_source : str or None
        Which altitude was used.
    """

    flights: list[FlightSegment]
    parameters: dict[str, Any]
    source: str = "auto"
    warnings: list[str] = field(default_factory=list)
    ground: list[Phase] = field(default_factory=list)
    altitude_source: str | None = None

    def phases_of(self, kind: str) -> list[tuple[FlightSegment, Phase]]:
        """Every phase of ``kind`` as ``(flight, phase)`` pairs, in time order.

        For ``"ground"`` the flight is the one that follows the ground spell
        (or precedes it, after the last flight), or None in a log with no flight.
        """
        _check_kind(kind)
        if kind == "ground":
            out = []
            for g in self.ground:
                owner = next((f for f in self.flights if f.start_s >= g.end_s - 1e-9), None)
                if owner is None and self.flights:
                    owner = self.flights[-1]
                out.append((owner, g))
            return out
        return [(f, p) for f in self.flights for p in f.phases if p.phase == kind]

    def timeline(self) -> list[Phase]:
        """Ground spells and flight phases together, in time order."""
        items = list(self.ground) + [p for f in self.flights for p in f.phases]
        return sorted(items, key=lambda p: (p.start_s, p.end_s))

    def to_dict(self) -> dict[str, Any]:
        """The ``logcheck segment --json`` layout."""
        return {
            "flights": [f.to_dict() for f in self.flights],
            "parameters": dict(self.parameters),
            "source": self.source,
            "altitude_source": self.altitude_source,
            "ground": [g.to_dict() for g in self.ground],
            "warnings": list(self.warnings),
        }


def _r(x, nd: int = 3):
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        return None
    return round(x, nd)


def _check_kind(kind: str) -> None:
    if kind not in PHASE_KINDS:
        raise ParameterError(f"phase: unknown phase kind {kind!r} (known: {', '.join(PHASE_KINDS)})")


# --------------------------------------------------------------------------- signal helpers


def _runs(mask):
    """Start/end (exclusive) indices of the True runs of a boolean array."""
    import numpy as np

    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return np.zeros((0, 2), dtype=int)
    d = np.diff(np.concatenate(([0], m.view(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return np.column_stack((starts, ends))


def _clean(mask, close_n: int, min_n: int, keep_end: bool = False):
    """Bridge False gaps shorter than ``close_n`` samples, then drop True runs shorter than ``min_n``.

    With ``keep_end`` a True run that reaches the end of the array is kept
    however short (it was cut by the end of the data, not a blip).
    """
    import numpy as np

    m = np.asarray(mask, dtype=bool).copy()
    n = m.size
    if close_n > 0:
        for s, e in _runs(~m):
            if s > 0 and e < n and (e - s) < close_n:
                m[s:e] = True
    if min_n > 1:
        for s, e in _runs(m):
            if (e - s) < min_n and not (keep_end and e == n):
                m[s:e] = False
    return m


def _running_mean(x, n: int):
    """Centred running mean over ``n`` samples (odd-ised), ignoring NaN; ``n <= 1`` returns ``x``.

    Near the ends the window shrinks to the samples available.  Samples with no
    finite value in their window stay NaN.
    """
    import numpy as np

    x = np.asarray(x, dtype=float)
    if n <= 1 or x.size == 0:
        return x
    half = n // 2
    ok = np.isfinite(x)
    c = np.concatenate(([0.0], np.cumsum(np.where(ok, x, 0.0))))
    k = np.concatenate(([0], np.cumsum(ok)))
    i = np.arange(x.size)
    lo = np.clip(i - half, 0, x.size)
    hi = np.clip(i + half + 1, 0, x.size)
    cnt = k[hi] - k[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (c[hi] - c[lo]) / cnt
    out[cnt == 0] = np.nan
    return out


def _merge_hold_fragments(still, z, x, y, p: "SegmentParams"):
    """Join hold fragments separated by brief excursions that stay inside the hold region.

    For consecutive True runs of ``still`` separated by at most
    ``hover_merge_gap_s``, the hold point is the median altitude and horizontal
    position over the last ``hover_ref_s`` of the earlier run (the hover so far,
    so a slow drift over a long hover is followed).  The gap is bridged when
    every sample of the gap, and of the first ``hover_ref_s`` of the later run,
    is within ``hover_alt_band_m`` of the hold altitude and within
    ``hover_radius_m`` of the hold point (the horizontal test is skipped where
    the position is unknown).  A climb to another altitude or a transit to
    another place leaves the region and is not bridged.
    """
    import numpy as np

    m = np.asarray(still, dtype=bool).copy()
    hz = p.resample_hz
    gap_n = int(round(p.hover_merge_gap_s * hz))
    ref_n = max(1, int(round(p.hover_ref_s * hz)))
    runs = [(int(a), int(b)) for a, b in _runs(m)]
    if gap_n <= 0 or len(runs) < 2:
        return m
    a_cur, b_cur = runs[0]
    for a, b in runs[1:]:
        if a - b_cur <= gap_n:
            r0 = max(a_cur, b_cur - ref_n)
            z0 = float(np.median(z[r0:b_cur]))
            seg = slice(b_cur, min(b, a + ref_n))
            ok = bool(np.all(np.abs(z[seg] - z0) <= p.hover_alt_band_m))
            xr, yr = x[r0:b_cur], y[r0:b_cur]
            fin = np.isfinite(xr) & np.isfinite(yr)
            if ok and fin.any():
                x0, y0 = float(np.median(xr[fin])), float(np.median(yr[fin]))
                d = np.hypot(x[seg] - x0, y[seg] - y0)
                ok = bool(np.all(~np.isfinite(d) | (d <= p.hover_radius_m)))
            if ok:
                m[b_cur:a] = True
                b_cur = b
                continue
        a_cur, b_cur = a, b
    return m


def _hysteresis(x, lo: float, hi: float):
    """Schmitt trigger: True once ``x > hi``, False again once ``x < lo``; starts False."""
    import numpy as np

    x = np.asarray(x, dtype=float)
    state = np.full(x.size, -1, dtype=np.int8)
    state[x > hi] = 1
    state[x < lo] = 0
    idx = np.where(state >= 0, np.arange(x.size), -1)
    idx = np.maximum.accumulate(idx) if x.size else idx
    out = np.zeros(x.size, dtype=bool)
    known = idx >= 0
    out[known] = state[idx[known]] == 1
    return out


def _savgol_matrix(half: int, order: int):
    """Least-squares polynomial coefficients from a window of ``2*half+1`` samples.

    Row ``k`` of the result applied to the window gives the coefficient of
    ``x**k`` of the fitted polynomial, ``x`` in samples from the window centre
    (Savitzky and Golay 1964).
    """
    import numpy as np

    x = np.arange(-half, half + 1, dtype=float)
    return np.linalg.pinv(np.vander(x, order + 1, increasing=True))


def _poly_eval(coef, x):
    """Value and first derivative of ``sum coef[k] x**k``."""
    import numpy as np

    k = np.arange(coef.size)
    xp = x[:, None] ** k[None, :]
    val = xp @ coef
    dxp = np.zeros_like(xp)
    dxp[:, 1:] = k[None, 1:] * x[:, None] ** (k[None, 1:] - 1)
    return val, dxp @ coef


def _savgol(y, n_window: int, order: int, dt: float):
    """Savitzky-Golay value and first derivative (per unit time) of a uniformly sampled series.

    Interior samples use the centred window; the first and last half-window
    use the polynomial fitted to the first / last full window, which is what
    ``scipy.signal.savgol_filter(..., mode="interp")`` does (checked to 1e-9 in
    ``tests/test_phases.py``).  Implemented with numpy so the CLI does not pay
    for importing ``scipy.signal``.  Short series fall back to ``numpy.gradient``.
    """
    import numpy as np
    from numpy.lib.stride_tricks import sliding_window_view

    y = np.asarray(y, dtype=float)
    n = y.size
    if n == 0:
        return y.copy(), y.copy()
    if n == 1:
        return y.copy(), np.zeros(1)
    w = min(n_window, n if n % 2 == 1 else n - 1)
    if w % 2 == 0:
        w -= 1
    if w <= order:
        return y.copy(), np.gradient(y, dt)
    half = w // 2
    P = _savgol_matrix(half, order)
    win = sliding_window_view(y, w)
    ys = np.empty(n)
    dy = np.empty(n)
    ys[half : n - half] = win @ P[0]
    dy[half : n - half] = (win @ P[1]) / dt if order >= 1 else 0.0
    if half:
        head = P @ y[:w]
        v, d = _poly_eval(head, np.arange(-half, 0, dtype=float))
        ys[:half], dy[:half] = v, d / dt
        tail = P @ y[n - w :]
        v, d = _poly_eval(tail, np.arange(1, half + 1, dtype=float))
        ys[n - half :], dy[n - half :] = v, d / dt
    return ys, dy


def _table_times(df):
    """Times of a table: its ``time_s`` column if present, else its index."""
    import numpy as np

    if df is None:
        return np.zeros(0)
    if "time_s" in getattr(df, "columns", ()):
        return np.asarray(df["time_s"], dtype=float)
    return np.asarray(df.index, dtype=float)


def _column(df, name):
    """``(t, v)`` finite float samples of one column, sorted by time, duplicate times averaged."""
    import numpy as np

    if df is None or not hasattr(df, "columns") or name not in df.columns or len(df) == 0:
        return np.zeros(0), np.zeros(0)
    t = _table_times(df)
    try:
        v = np.asarray(df[name].to_numpy(dtype=float, na_value=np.nan), dtype=float)
    except (TypeError, ValueError):
        return np.zeros(0), np.zeros(0)
    ok = np.isfinite(t) & np.isfinite(v)
    t, v = t[ok], v[ok]
    if t.size == 0:
        return t, v
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    if np.any(np.diff(t) == 0):
        tu, inv = np.unique(t, return_inverse=True)
        v = np.bincount(inv, weights=v) / np.bincount(inv)
        t = tu
    return t, v


def _interp_masked(grid, t, v, max_gap_s: float):
    """Interpolate ``v(t)`` on ``grid``; NaN farther than ``max_gap_s`` from any sample."""
    import numpy as np

    if t.size == 0:
        return np.full(grid.size, np.nan)
    out = np.interp(grid, t, v)
    j = np.searchsorted(t, grid)
    left = np.abs(grid - t[np.clip(j - 1, 0, t.size - 1)])
    right = np.abs(t[np.clip(j, 0, t.size - 1)] - grid)
    out[np.minimum(left, right) > max_gap_s] = np.nan
    return out


def _despike(z, size: int):
    """Running median over ``size`` samples (edges padded with the end values).

    Removes glitches of up to ``size // 2`` samples and keeps monotonic ramps
    and steps exactly (unlike a mean), so climb and descent boundaries do not
    move.
    """
    import numpy as np
    from numpy.lib.stride_tricks import sliding_window_view

    if size <= 1 or z.size < size:
        return z
    half = size // 2
    padded = np.pad(z, (half, size - 1 - half), mode="edge")
    return np.median(sliding_window_view(padded, size), axis=1)


def _state_table(df, value_col):
    """``(times, values)`` of a state-change table in file order."""
    import numpy as np

    if df is None or not hasattr(df, "columns") or value_col not in df.columns or len(df) == 0:
        return np.zeros(0), []
    t = _table_times(df)
    vals = list(df[value_col])
    keep = [i for i in range(len(vals)) if math.isfinite(t[i])]
    return t[keep], [vals[i] for i in keep]


def _step_on_grid(grid, times, states, initial):
    """Piecewise-constant state on ``grid``: value of the last change at or before each grid time."""
    import numpy as np

    out = np.full(grid.size, initial, dtype=float)
    if len(times) == 0:
        return out
    order = np.argsort(times, kind="stable")
    t = np.asarray(times, dtype=float)[order]
    s = np.asarray(states, dtype=float)[order]
    j = np.searchsorted(t, grid, side="right") - 1
    have = j >= 0
    out[have] = s[j[have]]
    return out


# --------------------------------------------------------------------------- inputs


@dataclass
class _Inputs:
    t_raw: Any
    z_raw: Any
    z_source: str
    xy: tuple | None  # (t, x, y) position samples
    vxy: tuple | None  # (t, vn, ve) velocity samples
    tilt: tuple | None  # (t, tilt_rad)
    throttle: tuple | None
    armed: tuple | None  # (times, bools)
    land_hint: tuple | None  # (times, bools): True = landed
    land_mode: Any  # times at which LAND mode was entered
    crash_times: Any
    warnings: list


def _gather(flight, params: SegmentParams) -> _Inputs:
    import numpy as np

    path = getattr(flight, "path", "log")
    warnings: list[str] = []
    # ---- altitude
    t_raw = z_raw = None
    source = None
    pos = getattr(flight, "position", None)
    t, z = _column(pos, "z_m")
    if t.size >= 2:
        t_raw, z_raw = t, z
        source = getattr(flight, "position_source", None) or "position.z_m"
        source = f"position.z_m ({source})" if source != "position.z_m" else source
    else:
        alt = getattr(flight, "altitude", None)
        for col in list(getattr(alt, "columns", ())):
            t, z = _column(alt, col)
            if t.size >= 2:
                t_raw, z_raw, source = t, z, f"altitude.{col}"
                break
    if t_raw is None:
        raise input_error(path, "no altitude source (position.z_m and every altitude column are empty): cannot segment")
    z_raw = _despike(z_raw, params.despike_samples)
    # ---- horizontal
    xy = None
    tx, x = _column(pos, "x_m")
    ty, y = _column(pos, "y_m")
    if tx.size >= 2 and ty.size == tx.size and np.array_equal(tx, ty):
        xy = (tx, x, y)
    vel = getattr(flight, "velocity", None)
    vxy = None
    tn, vn = _column(vel, "vn_m_s")
    te, ve = _column(vel, "ve_m_s")
    if tn.size >= 2 and te.size == tn.size and np.array_equal(tn, te):
        vxy = (tn, vn, ve)
    if xy is None and vxy is None:
        warnings.append("no horizontal position or velocity: hover is judged from the climb rate alone")
    # ---- attitude
    tilt = None
    att = getattr(flight, "attitude", None)
    tr, roll = _column(att, "roll_rad")
    tp, pitch = _column(att, "pitch_rad")
    if tr.size >= 1 and tp.size == tr.size and np.array_equal(tr, tp):
        tilt = (tr, np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))
    # ---- throttle
    thr = None
    tt, th = _column(getattr(flight, "throttle", None), "throttle")
    if tt.size >= 1:
        thr = (tt, th)
    # ---- armed state
    armed = None
    ta, va = _state_table(getattr(flight, "armed", None), "armed")
    if len(ta):
        armed = (ta, [bool(v) for v in va])
    # ---- land-complete hint: events and MAVLink landed state
    hint_t: list[float] = []
    hint_v: list[bool] = []
    te_, ev = _state_table(getattr(flight, "events", None), "event")
    crash_times = []
    for tm, name in zip(te_, ev):
        name = str(name).upper()
        if name == "LAND_COMPLETE":
            hint_t.append(tm)
            hint_v.append(True)
        elif name in ("NOT_LANDED", "TAKEOFF"):
            hint_t.append(tm)
            hint_v.append(False)
        elif "CRASH" in name:
            crash_times.append(tm)
    tl, vl = _state_table(getattr(flight, "landed_state", None), "landed_state")
    for tm, name in zip(tl, vl):
        name = str(name).upper()
        if "ON_GROUND" in name or name == "1":
            hint_t.append(tm)
            hint_v.append(True)
        elif any(k in name for k in ("IN_AIR", "TAKEOFF", "LANDING")) or name in ("2", "3", "4"):
            hint_t.append(tm)
            hint_v.append(False)
    land_hint = (np.asarray(hint_t, dtype=float), hint_v) if hint_t else None
    tm_, mv = _state_table(getattr(flight, "modes", None), "mode")
    land_mode = [tm for tm, m in zip(tm_, mv) if str(m).strip().upper() == "LAND"]
    # MAVLink landed_state LANDING marks the start of a landing just like LAND mode
    land_mode += [tm for tm, m in zip(tl, vl) if "LANDING" in str(m).upper() or str(m) == "4"]
    # a DataFlash CMD record of MAV_CMD_NAV_LAND (CId 21) is logged when an AUTO mission starts its
    # LAND item: the same hint as LAND mode (only entries inside a flight are used)
    msgs = getattr(flight, "messages", None) or {}
    cmd = msgs.get("CMD") if isinstance(msgs, Mapping) else None
    if cmd is not None and hasattr(cmd, "columns") and "CId" in cmd.columns and len(cmd):
        tcmd = _table_times(cmd)
        cid = np.asarray(cmd["CId"].to_numpy(dtype=float, na_value=np.nan))
        sel = (cid == 21) & np.isfinite(tcmd)
        land_mode += tcmd[sel].tolist()
    land_mode = np.asarray(sorted(land_mode), dtype=float)
    # ---- ERR crash check (subsystem 12, code != 0 = occurred): Flight.errors
    # (time_s, subsys, ecode), else the raw ERR table (Subsys, ECode)
    err = getattr(flight, "errors", None)
    cols = ("subsys", "ecode")
    if err is None or not hasattr(err, "columns") or "subsys" not in err.columns:
        msgs = getattr(flight, "messages", None) or {}
        err = msgs.get("ERR") if isinstance(msgs, Mapping) else None
        cols = ("Subsys", "ECode")
    if err is not None and hasattr(err, "columns") and cols[0] in err.columns and len(err):
        terr = _table_times(err)
        sub = np.asarray(err[cols[0]].to_numpy(dtype=float, na_value=np.nan))
        code = (np.asarray(err[cols[1]].to_numpy(dtype=float, na_value=np.nan)) if cols[1] in err.columns
                else np.ones(sub.size))
        sel = (sub == 12) & (code != 0) & np.isfinite(terr)
        crash_times.extend(terr[sel].tolist())
    return _Inputs(t_raw, z_raw, source, xy, vxy, tilt, thr, armed, land_hint, land_mode,
                   np.asarray(crash_times, dtype=float), warnings)


# --------------------------------------------------------------------------- the automatic segmentation


@dataclass
class _Chunk:
    grid: Any
    z: Any  # interpolated raw height
    zs: Any  # smoothed height
    vz: Any  # smoothed climb rate
    vh: Any  # horizontal speed (NaN when unknown)
    x: Any
    y: Any


def _make_chunk(inp: _Inputs, t0: float, t1: float, p: SegmentParams) -> _Chunk:
    import numpy as np

    dt = 1.0 / p.resample_hz
    n = int(math.floor((t1 - t0) / dt + 1e-9)) + 1
    grid = t0 + dt * np.arange(n)
    sel = (inp.t_raw >= t0) & (inp.t_raw <= t1)
    z = np.interp(grid, inp.t_raw[sel], inp.z_raw[sel])
    nw = max(int(round(p.smooth_window_s * p.resample_hz)) | 1, p.smooth_polyorder + 2 | 1)
    zs, vz = _savgol(z, nw, p.smooth_polyorder, dt)
    vh = np.full(n, np.nan)
    x = np.full(n, np.nan)
    y = np.full(n, np.nan)
    max_gap = max(2.0, p.smooth_window_s)
    if inp.xy is not None:
        tx, xx, yy = inp.xy
        x = _interp_masked(grid, tx, xx, max_gap)
        y = _interp_masked(grid, tx, yy, max_gap)
        ok = np.isfinite(x) & np.isfinite(y)
        for s, e in _runs(ok):
            _, dx = _savgol(x[s:e], nw, p.smooth_polyorder, dt)
            _, dy = _savgol(y[s:e], nw, p.smooth_polyorder, dt)
            vh[s:e] = np.hypot(dx, dy)
    if inp.vxy is not None:
        tv, vn, ve = inp.vxy
        n_i = _interp_masked(grid, tv, vn, max_gap)
        e_i = _interp_masked(grid, tv, ve, max_gap)
        spd = np.hypot(n_i, e_i)
        fill = ~np.isfinite(vh) & np.isfinite(spd)
        if fill.any():
            spd_s, _ = _savgol(np.where(np.isfinite(spd), spd, 0.0), nw, p.smooth_polyorder, dt)
            vh[fill] = np.abs(spd_s[fill])
    return _Chunk(grid, z, zs, vz, vh, x, y)


def _chunks(t_raw, gap_s: float) -> list[tuple[float, float]]:
    import numpy as np

    if t_raw.size == 0:
        return []
    gaps = np.flatnonzero(np.diff(t_raw) > gap_s)
    starts = np.concatenate(([0], gaps + 1))
    ends = np.concatenate((gaps, [t_raw.size - 1]))
    return [(float(t_raw[s]), float(t_raw[e])) for s, e in zip(starts, ends) if e > s]


def _merge_armed_gaps(bounds, inp: _Inputs):
    """Join chunks whose gap lies inside one armed stretch (a telemetry drop-out in flight)."""
    if inp.armed is None or len(bounds) < 2:
        return bounds, []
    times, states = inp.armed
    order = sorted(range(len(times)), key=lambda i: times[i])
    times = [float(times[i]) for i in order]
    states = [bool(states[i]) for i in order]

    def armed_at(tm):
        cur = None
        for t_, s_ in zip(times, states):
            if t_ <= tm:
                cur = s_
            else:
                break
        if cur is None:
            cur = not states[0]
        return cur

    out = [bounds[0]]
    bridged = []
    for c0, c1 in bounds[1:]:
        p0, p1 = out[-1]
        change_inside = any(p1 < t_ <= c0 for t_ in times)
        if armed_at(p1) and not change_inside:
            out[-1] = (p0, c1)
            bridged.append((p1, c0))
        else:
            out.append((c0, c1))
    return out, bridged


def _armed_intervals(inp: _Inputs, t0: float, t1: float, tol: float = 0.0) -> list[tuple[float, float, bool]]:
    """Armed stretches inside ``[t0, t1]`` as ``(start, end, disarm_time)``.

    ``disarm_time`` is the time of the disarm that ends the stretch when it
    comes no later than ``t1 + tol`` (a disarm inside the following data gap
    counts), else None.
    """
    if inp.armed is None:
        return [(t0, t1, None)]
    times, states = inp.armed
    order = sorted(range(len(times)), key=lambda i: times[i])
    times = [float(times[i]) for i in order]
    states = [states[i] for i in order]
    # Before the first recorded change the state is the opposite of it
    # (an ARMED event means it was disarmed before), unless it is at the start.
    cur = (not states[0]) if times[0] > t0 + 1.0 else states[0]
    out = []
    start = t0 if cur else None
    for tm, st in zip(times, states):
        if st == cur:
            continue
        if st:  # arming
            start = max(tm, t0)
        else:  # disarming
            if start is not None and tm > t0:
                end = min(tm, t1)
                if end > start:
                    out.append((start, end, tm if tm <= t1 + tol else None))
            start = None
        cur = st
    if cur and start is not None and start < t1:
        out.append((start, t1, None))
    out = [(a, b, d) for a, b, d in out if b > a]
    return out


def _hint_masks(grid, inp: _Inputs, p: SegmentParams):
    """Debounced ground hints on the grid: ``(land_complete, throttle_idle, throttle)``.

    ``land_complete``: LAND_COMPLETE / MAVLink ON_GROUND, with toggles faster
    than ``min_ground_s`` bridged (a flapping detector counts as landed) and
    states shorter than that dropped.  ``throttle_idle``: throttle at or below
    ``throttle_ground_max`` for at least ``min_ground_s``.  ``throttle`` is the
    throttle on the grid (NaN where unknown).
    """
    import numpy as np

    land = np.zeros(grid.size, dtype=bool)
    idle = np.zeros(grid.size, dtype=bool)
    thg = np.full(grid.size, np.nan)
    if not p.use_hints:
        return land, idle, thg
    min_n = max(1, int(round(p.min_ground_s * p.resample_hz)))
    if inp.land_hint is not None:
        ht, hv = inp.land_hint
        st = _step_on_grid(grid, ht, [1.0 if v else 0.0 for v in hv], 0.0) > 0.5
        land = _clean(st, min_n, min_n, keep_end=True)
    if inp.throttle is not None:
        tt, th = inp.throttle
        thg = _interp_masked(grid, tt, th, 2.0)
        low = np.isfinite(thg) & (thg <= p.throttle_ground_max)
        idle = _clean(low, 0, min_n, keep_end=True)
    return land, idle, thg


def _ground_reference(zs, vz, idle, thr, ref_n: int, p: SegmentParams) -> float:
    """Height of the ground at the start of an armed stretch.

    The median smoothed height over ``ground_ref_window_s`` just before the
    throttle first leaves idle (spool-up for the first takeoff) when the log
    has a throttle; otherwise over the first still stretch
    (``|climb| <= hold_climb_max_m_s`` for one second) after arming, which skips
    an estimator that is still converging; otherwise the first window.
    """
    import numpy as np

    n = zs.size
    if np.isfinite(thr).any():
        above = np.flatnonzero(np.isfinite(thr) & (thr > p.throttle_ground_max) & ~idle)
        k = int(above[0]) if above.size else n
        if k >= 3:
            return float(np.median(zs[max(0, k - ref_n) : k]))
    still = _clean(np.abs(vz) <= p.hold_climb_max_m_s, 0, max(2, int(round(p.resample_hz))))
    r = _runs(still)
    if len(r) and r[0, 0] < max(ref_n, n // 4):
        a = int(r[0, 0])
        return float(np.median(zs[a : min(int(r[0, 1]), a + ref_n)]))
    return float(np.median(zs[: min(ref_n, n)]))


def _crash_evidence(inp: _Inputs, ch: _Chunk, i_end: int, t_start: float, p: SegmentParams) -> list[str]:
    import numpy as np

    t_end = ch.grid[i_end]
    w = p.crash_window_s
    reasons = []
    # the fastest mean descent over any crash_window_s-long stretch from 2 windows
    # before the end to 1 window after it (the fall into the impact, or a fall
    # after a mid-air disarm); a mean, so that a baro glitch does not count
    n_w = max(1, int(round(w * p.resample_hz)))
    z = ch.zs
    a = max(0, i_end - 2 * n_w)
    b = min(z.size - 1, i_end + n_w)
    if b - a > n_w:
        drop = (z[a : b + 1 - n_w] - z[a + n_w : b + 1]) / w
        rate = float(np.max(drop))
        if rate > p.crash_descent_m_s:
            reasons.append(f"descent at {rate:.1f} m/s")
    if inp.tilt is not None:
        tt, tilt = inp.tilt
        s2 = (tt >= t_end - w) & (tt <= t_end + w)
        if s2.any():
            tmax = float(np.degrees(np.max(tilt[s2])))
            if tmax > p.crash_tilt_deg:
                reasons.append(f"tilt {tmax:.0f} deg")
    ct = inp.crash_times
    if ct.size and np.any((ct >= t_start) & (ct <= t_end + w)):
        reasons.append("crash check error logged")
    return reasons


def _phase_stats(kind, t0, t1, inp: _Inputs, ch: _Chunk | None):
    import numpy as np

    sel = (inp.t_raw >= t0) & (inp.t_raw <= t1) if inp is not None else None
    if inp is not None and sel.any():
        zmin = float(np.min(inp.z_raw[sel]))
        zmax = float(np.max(inp.z_raw[sel]))
    elif inp is not None and inp.t_raw.size:
        zz = np.interp([t0, t1], inp.t_raw, inp.z_raw)
        zmin, zmax = float(np.min(zz)), float(np.max(zz))
    else:
        zmin = zmax = math.nan
    climb = math.nan
    dur = float(t1 - t0)
    if dur > 0:
        if ch is not None:
            za, zb = np.interp([t0, t1], ch.grid, ch.zs)
        elif inp is not None and inp.t_raw.size:
            za, zb = np.interp([t0, t1], inp.t_raw, inp.z_raw)
        else:
            za = zb = math.nan
        climb = float((zb - za) / dur)
    return Phase(kind, float(t0), float(t1), dur, zmin, zmax, climb)


def _hold_threshold(vz, p: SegmentParams) -> float:
    """Per-flight |climb rate| threshold of a hold: ``hold_noise_factor`` x median |climb|, clipped."""
    import numpy as np

    med = float(np.median(np.abs(vz))) if vz.size else 0.0
    return float(np.clip(p.hold_noise_factor * med, p.hold_climb_min_m_s, p.hold_climb_max_m_s))


def _label_flight(ch: _Chunk, i0: int, i1: int, ended: str, p: SegmentParams, land_mode=()):
    """Per-sample labels for grid samples ``i0..i1`` (inclusive end).

    ``land_mode``: times LAND mode was entered; the last entry inside the
    flight starts the landing if no sustained climb follows it (a LAND-mode
    descent that pauses, or is slower than ``hold_climb_max_m_s``, is still
    one landing).
    """
    import numpy as np

    hz = p.resample_hz
    n = i1 - i0 + 1
    vz = ch.vz[i0 : i1 + 1]
    vh = ch.vh[i0 : i1 + 1]
    close_n = int(round(p.merge_gap_s * hz))
    lvl_n = max(1, int(round(p.min_level_s * hz)))
    hov_n = max(1, int(round(p.min_hover_s * hz)))
    labels = np.full(n, "maneuver", dtype=object)
    # holding altitude: |climb| below a threshold scaled to this flight's
    # sensor noise (the median |climb| is dominated by the holds)
    thr = _hold_threshold(vz, p)
    level = np.abs(vz) <= thr
    # holding position: the running mean of the horizontal speed (a gust's spike averages out,
    # a transit does not), then fragments re-joined across brief excursions inside the hold region
    vh_m = _running_mean(vh, int(round(p.hover_speed_window_s * hz)))
    still = level & (~np.isfinite(vh_m) | (vh_m <= p.hover_speed_max_m_s))
    still = _clean(still, close_n, 0)
    zs = ch.zs[i0 : i1 + 1]
    xs = ch.x[i0 : i1 + 1]
    ys = ch.y[i0 : i1 + 1]
    still = _merge_hold_fragments(still, zs, xs, ys, p)
    hover = _clean(still, 0, hov_n)
    labels[hover] = "hover"
    # takeoff: until the first sustained stretch that is not a climb
    noclimb = _clean(vz <= thr, close_n, lvl_n)
    noclimb[0] = False
    r = _runs(noclimb)
    k_to = k_to0 = int(r[0, 0]) if len(r) else n - 1
    # with a low, noise-scaled hold threshold (a long quiet hover) the crossing lags the end of a
    # fast climb by the tail of its deceleration: move back to where the climb rate fell through
    # min(half the take-off's climb rate, hold_climb_max_m_s), the threshold a noisier flight
    # would have used.  Slow climbs (half their rate below the threshold) are left alone.
    if 0 < k_to < n - 1:
        up = vz[:k_to][vz[:k_to] > thr]
        ref_rate = min(0.5 * float(np.median(up)), p.hold_climb_max_m_s) if up.size else 0.0
        if ref_rate > thr:
            while k_to > 1 and vz[k_to - 1] < ref_rate:
                k_to -= 1
    # landing: the final descent, after the last sustained non-descending stretch
    k_la = n - 1
    snapped_from = None
    if ended == "landed":
        nodesc = _clean(vz >= -thr, close_n, lvl_n)
        r2 = [(int(a), int(b)) for a, b in _runs(nodesc)]
        k_la = r2[-1][1] if r2 else 0
        if r2 and r2[-1][1] == n:
            # a non-descending stretch that runs into the touchdown: its end is the
            # slow part of the descent (or the slow-down before touchdown), which
            # belongs to the landing; the hold, if any, is what comes before it
            a = r2[-1][0]
            k = n - 1
            while k > a and vz[k - 1] < -p.climb_start_m_s:
                k -= 1
            k_la = k if k - a >= lvl_n else (r2[-2][1] if len(r2) > 1 else 0)
        if k_la - k_to < lvl_n:
            # climb straight into the final descent: split at the top
            k_la = k_to = k_to + int(np.argmax(ch.zs[i0 + k_to : i0 + max(k_la, k_to) + 1]))
        # back to where the descent began (the threshold crossing lags the onset)
        while k_la > k_to and vz[k_la - 1] < -p.climb_start_m_s:
            k_la -= 1
        entries = [t for t in land_mode if ch.grid[i0] < t < ch.grid[i1]] if p.use_hints else []
        if entries:
            k_mode = int(np.searchsorted(ch.grid[i0 : i1 + 1], entries[-1]))
            climb = _clean(vz > p.hold_climb_max_m_s, close_n, lvl_n)
            if k_to <= k_mode < k_la and not climb[k_mode:].any():
                k_la = k_mode
            elif (k_la < k_mode <= k_la + int(round(p.land_hint_snap_s * hz)) and k_mode < n - 1
                  and not climb[k_mode:].any()):
                # the altitude-based onset is a little before the command: if the vehicle stayed in
                # the hold band until the command, that early descent was hover wobble (a gust sag)
                ref = zs[max(k_to, k_la - int(round(p.hover_ref_s * hz))) : k_la]
                if ref.size and np.all(np.abs(zs[k_la:k_mode] - np.median(ref)) <= p.hover_alt_band_m):
                    snapped_from, z_hold, k_la = k_la, float(np.median(ref)), k_mode
    if snapped_from is not None:
        # the maneuver between a hover and the snapped landing start: hover, if it is short
        # (at most hover_merge_gap_s + land_hint_snap_s) and stayed in the hold band
        lim = int(round((p.land_hint_snap_s + p.hover_merge_gap_s) * hz))
        j = k_la
        while j > k_to and labels[j - 1] == "maneuver" and k_la - j < lim:
            j -= 1
        if (j > 0 and labels[j - 1] == "hover"
                and np.all(np.abs(zs[j:k_la] - z_hold) <= p.hover_alt_band_m)):
            labels[j:k_la] = "hover"
    if k_to < k_to0 and labels[k_to0] == "hover":
        labels[k_to:k_to0] = "hover"  # the hover that ends the climb starts where the climb ended
    labels[:k_to] = "takeoff"
    if k_la < n - 1:
        labels[k_la:] = "landing"
    # hovers trimmed below the minimum by takeoff/landing become maneuvers
    for s, e in _runs(labels == "hover"):
        if (e - s) < hov_n:
            labels[s:e] = "maneuver"
    return labels


def _auto(flight, p: SegmentParams) -> Segmentation:
    import numpy as np

    inp = _gather(flight, p)
    warnings = list(inp.warnings)
    if p.use_hints and inp.armed is None:
        warnings.append("no armed/disarmed information: flights searched in the whole log")
    chunk_bounds = _chunks(inp.t_raw, p.gap_split_s)
    chunk_bounds, bridged = _merge_armed_gaps(chunk_bounds, inp)
    for a, b in bridged:
        warnings.append(f"no altitude data for {b - a:.0f} s ({a:.1f}-{b:.1f} s) while armed: interpolated across the gap")
    flights: list[FlightSegment] = []
    ground: list[Phase] = []
    min_flight_n = max(1, int(round(p.min_flight_s * p.resample_hz)))
    min_ground_n = max(1, int(round(p.min_ground_s * p.resample_hz)))
    ref_n = max(1, int(round(p.ground_ref_window_s * p.resample_hz)))
    for ci, (c0, c1) in enumerate(chunk_bounds):
        if ci > 0:
            gap = c0 - chunk_bounds[ci - 1][1]
            warnings.append(f"no altitude data for {gap:.0f} s ({chunk_bounds[ci - 1][1]:.1f}-{c0:.1f} s): flights not merged across it")
        ch = _make_chunk(inp, c0, c1, p)
        grid = ch.grid
        land_hint, idle_hint, thr_grid = _hint_masks(grid, inp, p)
        busy_until = c0  # ground phases: end of the last flight in this chunk
        tol = (chunk_bounds[ci + 1][0] - c1) if ci + 1 < len(chunk_bounds) else p.min_ground_s
        for a0, a1, t_disarm in _armed_intervals(inp, c0, c1, tol=max(tol, p.min_ground_s)):
            by_disarm = t_disarm is not None
            ia = int(np.searchsorted(grid, a0 - 1e-9))
            ib = int(np.searchsorted(grid, a1 + 1e-9)) - 1
            if ib - ia < 2:
                continue
            zs = ch.zs[ia : ib + 1]
            vz = ch.vz[ia : ib + 1]
            idle = idle_hint[ia : ib + 1]
            thr_g = thr_grid[ia : ib + 1]
            g = _ground_reference(zs, vz, idle, thr_g, ref_n, p)
            h = zs - g
            air = _hysteresis(h, p.touchdown_height_m, p.liftoff_height_m)
            # land-complete only where the vehicle is nearly still and low;
            # idle throttle always (in the air it would be a fall: see crash checks)
            still_ground = land_hint[ia : ib + 1] & (np.abs(vz) <= p.hold_climb_max_m_s) & (h < p.hint_max_height_m)
            air &= ~(still_ground | idle)
            if np.isfinite(thr_g[air]).any():
                # an apparent touchdown with the motors at flying throttle is
                # low flight over a drifting altitude: keep the flight going
                flying_thr = float(np.nanmedian(thr_g[air]))
                for s_, e_ in _runs(~air):
                    if s_ > 0 and e_ < air.size:
                        seg_thr = thr_g[s_:e_]
                        if (np.isfinite(seg_thr).any() and flying_thr > p.throttle_ground_max
                                and np.nanmedian(seg_thr) >= p.throttle_air_frac * flying_thr):
                            air[s_:e_] = True
            air = _clean(air, min_ground_n, min_flight_n)
            runs = _runs(air)
            for ri, (s, e) in enumerate(runs):
                lo_bound = int(runs[ri - 1][1]) if ri > 0 else 0
                hi_bound = int(runs[ri + 1][0]) if ri + 1 < len(runs) else air.size
                # liftoff: back to where the climb began
                # (while climbing, or still clearly above the ground level)
                j = int(s)
                while j > lo_bound and not idle[j - 1] and (
                    vz[j - 1] > p.climb_start_m_s or h[j - 1] > 0.5 * p.touchdown_height_m
                ):
                    j -= 1
                # touchdown: forward to where the descent stops
                end_kind = "touchdown"
                if e >= air.size:
                    end_kind = "disarm" if by_disarm else "data_end"
                    k = air.size - 1
                else:
                    k = int(e)
                    while k < hi_bound - 1 and vz[k] < -p.climb_start_m_s:
                        k += 1
                if end_kind != "data_end" and h[k] > p.touchdown_height_m:
                    # ended by a hint or a disarm while the altitude still reads
                    # high (drift): the touchdown is where the last descent stopped
                    k_min = max(int(s) + 1, k - int(round(p.touchdown_search_s * p.resample_hz)))
                    kk = k
                    while kk > k_min and vz[kk - 1] >= -p.climb_start_m_s:
                        kk -= 1
                    if kk > k_min:
                        k = kk
                i_lift, i_end = ia + j, ia + k
                if i_end - i_lift < 2:
                    continue
                reasons = _crash_evidence(inp, ch, i_end, grid[i_lift], p)
                if reasons:
                    ended = "crashed"
                elif end_kind == "data_end":
                    ended = "log_end"
                else:
                    ended = "landed"
                idx = len(flights)
                if reasons:
                    warnings.append(f"flight {idx}: crash at {grid[i_end]:.1f} s ({', '.join(reasons)})")
                t_last = float(grid[ib])
                if end_kind == "disarm" and t_disarm > t_last + 1.0:
                    warnings.append(
                        f"flight {idx}: the altitude data stop at {t_last:.1f} s while airborne and the vehicle "
                        f"disarmed at {t_disarm:.1f} s: touchdown not seen, landing assumed"
                    )
                elif end_kind == "disarm" and h[min(k, h.size - 1)] > p.touchdown_height_m and not reasons:
                    warnings.append(
                        f"flight {idx}: disarmed at {t_disarm:.1f} s while the altitude still read "
                        f"{h[min(k, h.size - 1)]:.1f} m above the take-off level (altitude drift assumed)"
                    )
                labels = _label_flight(ch, i_lift, i_end, ended, p, inp.land_mode)
                phases = []
                for rs, re_ in _label_runs(labels):
                    t_a = grid[i_lift + rs]
                    t_b = grid[min(i_lift + re_, i_end)]
                    if t_b > t_a:
                        phases.append(_phase_stats(labels[rs], t_a, t_b, inp, ch))
                if phases:
                    phases[-1].end_s = float(grid[i_end])
                    phases[-1].duration_s = phases[-1].end_s - phases[-1].start_s
                if grid[i_lift] > busy_until:
                    ground.append(_phase_stats("ground", busy_until, grid[i_lift], inp, ch))
                busy_until = float(grid[i_end])
                flights.append(FlightSegment(idx, float(grid[i_lift]), float(grid[i_end]), ended, phases))
        if c1 > busy_until:
            ground.append(_phase_stats("ground", busy_until, c1, inp, ch))
    params = p.to_dict()
    return Segmentation(flights, params, "auto", warnings, ground, inp.z_source)


def _label_runs(labels):
    """``(start, end_exclusive)`` of runs of equal labels (end = next run's start)."""
    out = []
    n = len(labels)
    s = 0
    for i in range(1, n + 1):
        if i == n or labels[i] != labels[s]:
            out.append((s, i if i < n else n - 1))
            s = i
    return out


# --------------------------------------------------------------------------- override


@dataclass
class OverrideFlight:
    start_s: float
    end_s: float
    ended: str
    phases: list[tuple[str, float, float]]


@dataclass
class Override:
    """Phase boundaries given by the user (see ``docs/phases.md`` for the TOML format)."""

    flights: list[OverrideFlight]
    path: str | None = None


def load_override(path: str | os.PathLike) -> Override:
    """Read and validate a manual phase override from a TOML file."""
    data = _read_toml(path)
    return override_from_dict(data, where=os.fspath(path))


def override_from_dict(data: Mapping[str, Any], where: str = "override") -> Override:
    """Validate a parsed override (``{"flight": [{"ended", "phases": [...]}, ...]}``)."""
    if not isinstance(data, Mapping):
        raise ParameterError(f"{where}: an override must be a table")
    unknown = set(data) - {"flight", "flights", "log"}
    if unknown:
        raise ParameterError(f"{where}: unknown key {sorted(unknown)[0]!r} (expected [[flight]] tables)")
    raw = data.get("flight", data.get("flights", []))
    if not isinstance(raw, list):
        raise ParameterError(f"{where}.flight: must be an array of tables ([[flight]])")
    flights: list[OverrideFlight] = []
    prev_end = -math.inf
    for fi, fl in enumerate(raw):
        fw = f"{where}: flight[{fi}]"
        if not isinstance(fl, Mapping):
            raise ParameterError(f"{fw}: must be a table")
        bad = set(fl) - {"start_s", "end_s", "ended", "phase", "phases"}
        if bad:
            raise ParameterError(f"{fw}.{sorted(bad)[0]}: unknown key")
        ended = fl.get("ended", "landed")
        if ended not in ENDINGS:
            raise ParameterError(f"{fw}.ended: must be one of {', '.join(ENDINGS)} (got {ended!r})")
        rphases = fl.get("phase", fl.get("phases", []))
        if not isinstance(rphases, list):
            raise ParameterError(f"{fw}.phase: must be an array of tables")
        phases: list[tuple[str, float, float]] = []
        for pi, ph in enumerate(rphases):
            pw = f"{fw}.phase[{pi}]"
            if not isinstance(ph, Mapping):
                raise ParameterError(f"{pw}: must be a table")
            bad = set(ph) - {"phase", "start_s", "end_s"}
            if bad:
                raise ParameterError(f"{pw}.{sorted(bad)[0]}: unknown key")
            kind = ph.get("phase")
            if kind not in PHASE_KINDS or kind == "ground":
                raise ParameterError(
                    f"{pw}.phase: must be one of takeoff, hover, landing, maneuver (got {kind!r})"
                )
            a = _num(ph.get("start_s"), f"{pw}.start_s")
            b = _num(ph.get("end_s"), f"{pw}.end_s")
            if not b > a:
                raise ParameterError(f"{pw}: end_s ({b}) must be after start_s ({a})")
            if phases and a < phases[-1][2] - 1e-9:
                raise ParameterError(f"{pw}: starts at {a} s, before the previous phase ends ({phases[-1][2]} s): phases must be ordered and not overlap")
            phases.append((kind, a, b))
        start = _num(fl["start_s"], f"{fw}.start_s") if "start_s" in fl else (phases[0][1] if phases else None)
        end = _num(fl["end_s"], f"{fw}.end_s") if "end_s" in fl else (phases[-1][2] if phases else None)
        if start is None or end is None:
            raise ParameterError(f"{fw}: needs start_s and end_s, or at least one phase")
        if not end > start:
            raise ParameterError(f"{fw}: end_s ({end}) must be after start_s ({start})")
        if phases and (phases[0][1] < start - 1e-9 or phases[-1][2] > end + 1e-9):
            raise ParameterError(f"{fw}: phases must lie within the flight ({start}-{end} s)")
        if start < prev_end - 1e-9:
            raise ParameterError(f"{fw}: starts at {start} s, before the previous flight ends ({prev_end} s)")
        prev_end = end
        flights.append(OverrideFlight(start, end, ended, phases))
    return Override(flights, where)


def _num(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(f"{where}: expected a number of seconds (got {v!r})")
    v = float(v)
    if not math.isfinite(v):
        raise ParameterError(f"{where}: must be finite")
    return v


def _apply_override(flight, ov: Override) -> Segmentation:
    warnings: list[str] = []
    try:
        inp = _gather(flight, SegmentParams()) if flight is not None else None
    except LogcheckError as exc:
        inp = None
        warnings.append(f"{exc}; phase altitudes are unknown")
    flights = []
    for i, fo in enumerate(ov.flights):
        phases: list[Phase] = []
        cursor = fo.start_s
        for kind, a, b in fo.phases:
            if a > cursor + 1e-9:
                phases.append(_phase_stats("maneuver", cursor, a, inp, None))
            phases.append(_phase_stats(kind, a, b, inp, None))
            cursor = b
        if fo.end_s > cursor + 1e-9:
            phases.append(_phase_stats("maneuver", cursor, fo.end_s, inp, None))
        flights.append(FlightSegment(i, fo.start_s, fo.end_s, fo.ended, phases))
    ground = []
    if inp is not None and inp.t_raw.size:
        t0, t1 = float(inp.t_raw[0]), float(inp.t_raw[-1])
        cursor = t0
        for f in flights:
            if f.start_s > cursor:
                ground.append(_phase_stats("ground", cursor, f.start_s, inp, None))
            cursor = max(cursor, f.end_s)
        if t1 > cursor:
            ground.append(_phase_stats("ground", cursor, t1, inp, None))
        for f in flights:
            if f.start_s < t0 - 1.0 or f.end_s > t1 + 1.0:
                warnings.append(f"override flight {f.index} ({f.start_s}-{f.end_s} s) extends beyond the log ({t0:.1f}-{t1:.1f} s)")
    return Segmentation(flights, {"override": ov.path}, "override", warnings, ground,
                        inp.z_source if inp is not None else None)


# --------------------------------------------------------------------------- entry point


def segment(flight, params: SegmentParams | Mapping[str, Any] | None = None, override=None) -> Segmentation:
    """Find every flight in ``flight`` and label its phases.

    Parameters
    ----------
    flight : logcheck.flight.Flight
        The tidy log (see :mod:`logcheck.flight`).
    params : SegmentParams, dict or None
        Thresholds; a dict is validated (unknown keys raise ParameterError).
    override : Override, path, dict or None
        A manual timeline (:func:`load_override`); when given, it is returned
        (validated, with altitude statistics from ``flight``) instead of the
        automatic result, with ``source == "override"``.

    Returns
    -------
    Segmentation

    Raises
    ------
    LogcheckError
        The flight has no altitude source at all.
    ParameterError
        Unknown or invalid parameters, or an invalid override.
    """
    p = SegmentParams.coerce(params)
    if override is not None:
        if isinstance(override, (str, os.PathLike)):
            override = load_override(override)
        elif isinstance(override, Mapping):
            override = override_from_dict(override)
        elif not isinstance(override, Override):
            raise ParameterError(f"override: expected a path, a dict or an Override, not {type(override).__name__}")
        return _apply_override(flight, override)
    return _auto(flight, p)


def parse_set_options(items: Iterable[str]) -> dict[str, str]:
    """Turn CLI ``--set key=value`` items into a dict (values validated later)."""
    out: dict[str, str] = {}
    for item in items or ():
        if "=" not in item:
            raise ParameterError(f"--set {item}: expected key=value")
        k, v = item.split("=", 1)
        k = k.strip().replace("-", "_")
        if k.startswith("segment."):
            k = k[len("segment."):]
        out[k] = v.strip()
    return out


# --------------------------------------------------------------------------- reporting helpers

PHASE_COLOURS = {
    "takeoff": "#4daf4a",
    "hover": "#377eb8",
    "landing": "#e41a1c",
    "maneuver": "#ff7f00",
    "ground": "#bdbdbd",
}


def format_table(seg: Segmentation, name: str = "log") -> str:
    """A readable plain-text table of ``seg`` (what ``logcheck segment`` prints)."""
    lines = []
    src = "manual override" if seg.source == "override" else "automatic"
    n = len(seg.flights)
    alt = f", altitude from {seg.altitude_source}" if seg.altitude_source else ""
    if n == 0:
        lines.append(f"{name}: no flight found: the vehicle never left the ground ({src}{alt})")
        return "\n".join(lines)
    lines.append(f"{name}: {n} flight{'s' if n != 1 else ''} ({src}{alt})")
    head = f"  {'phase':<9} {'start_s':>9} {'end_s':>9} {'dur_s':>7} {'alt_min_m':>9} {'alt_max_m':>9} {'climb_m_s':>9}"
    for f in seg.flights:
        lines.append("")
        lines.append(f"flight {f.index}: {f.start_s:.1f}-{f.end_s:.1f} s ({f.duration_s:.1f} s), ended {f.ended}")
        lines.append(head)
        for p in f.phases:
            lines.append(
                f"  {p.phase:<9} {p.start_s:>9.1f} {p.end_s:>9.1f} {p.duration_s:>7.1f} "
                f"{_fmt(p.alt_min_m):>9} {_fmt(p.alt_max_m):>9} {_fmt(p.mean_climb_m_s, 2):>9}"
            )
    return "\n".join(lines)


def _fmt(x, nd: int = 1) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{nd}f}"


def plot_segmentation(flight, seg: Segmentation, path: str | os.PathLike, title: str | None = None) -> Path:
    """Altitude and horizontal displacement against time with the phases shaded; written atomically.

    The image format follows the suffix (``.png``, ``.svg`` or ``.pdf``).
    """
    import io

    import numpy as np
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from ._atomic import atomic_write_bytes

    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in {"png", "svg", "pdf"}:
        raise input_error(path, "plot file must end in .png, .svg or .pdf")
    fig = Figure(figsize=(11, 6), constrained_layout=True)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    try:
        used = SegmentParams.from_dict(seg.parameters) if seg.source == "auto" else SegmentParams()
    except ParameterError:
        used = SegmentParams()
    try:
        inp = _gather(flight, used)
    except LogcheckError:
        inp = None
    ax1.set_ylabel("altitude (m)")
    if inp is not None:
        ax1.plot(inp.t_raw, inp.z_raw, color="black", lw=0.8)
        ax1.text(0.005, 0.02, f"altitude: {inp.z_source}"[:120], transform=ax1.transAxes, fontsize=7, va="bottom")
        if inp.xy is not None:
            tx, xx, yy = inp.xy
            ok = np.isfinite(xx) & np.isfinite(yy)
            if ok.any():
                x0, y0 = xx[ok][0], yy[ok][0]
                ax2.plot(tx, np.hypot(xx - x0, yy - y0), color="black", lw=0.8)
        else:
            ax2.text(0.5, 0.5, "no horizontal position in this log", transform=ax2.transAxes, ha="center", va="center")
    ax2.set_ylabel("horizontal displacement (m)")
    ax2.set_xlabel("time since boot (s)")
    for ph in seg.timeline():
        for ax in (ax1, ax2):
            ax.axvspan(ph.start_s, ph.end_s, color=PHASE_COLOURS[ph.phase], alpha=0.25 if ph.phase != "ground" else 0.15, lw=0)
    for f in seg.flights:
        ax1.annotate(f"{f.index}: {f.ended}", xy=(f.start_s, 1.0), xycoords=("data", "axes fraction"),
                     xytext=(2, -10 - 9 * (f.index % 2)), textcoords="offset points", fontsize=7)
    fig.legend(handles=[Patch(color=c, alpha=0.4, label=k) for k, c in PHASE_COLOURS.items()],
               loc="outside lower center", fontsize=8, ncol=5)
    ax1.set_title(title or f"{Path(getattr(flight, 'path', 'log')).name}: {len(seg.flights)} flight(s), {seg.source}")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110)  # a bare Figure renders with Agg; pyplot is never touched
    return atomic_write_bytes(path, buf.getvalue())
