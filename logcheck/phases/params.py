"""Segmentation thresholds (:class:`SegmentParams`): defaults, units, allowed ranges, TOML loading."""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

from ..errors import ParameterError, input_error

#: Largest uniform grid (samples) of one stretch of data; longer stretches are refused.
MAX_GRID_SAMPLES = 5_000_000


def _p(default, doc: str, unit: str = "", lo=None, hi=None):
    return field(default=default, metadata={"doc": doc, "unit": unit, "lo": lo, "hi": hi})


@dataclass(frozen=True)
class SegmentParams:
    """Thresholds of the segmentation, with defaults for small multicopters (F450 class).

    Every field is documented in ``docs/phases.md``; ``SegmentParams.describe()``
    lists them with units.  Load from TOML with :meth:`from_toml` (a
    ``[segment]`` table, or top-level keys), or override with :meth:`replace`.
    Unknown keys raise :class:`~logcheck.errors.ParameterError` naming the key.
    """

    resample_hz: float = _p(
        10.0,
        "uniform grid rate for smoothing; boundaries are resolved to 1/resample_hz",
        "Hz", lo=1.0, hi=100.0,
    )
    smooth_window_s: float = _p(
        1.5,
        "Savitzky-Golay window length for height, climb rate and horizontal speed",
        "s", lo=0.2, hi=30.0,
    )
    smooth_polyorder: int = _p(
        2,
        "Savitzky-Golay polynomial order",
        "", lo=0, hi=5,
    )
    gap_split_s: float = _p(
        5.0,
        "a gap in the altitude data longer than this splits the log into chunks",
        "s", lo=0.5, hi=3600.0,
    )
    liftoff_height_m: float = _p(
        0.5,
        "height above the ground reference that makes the vehicle airborne",
        "m", lo=0.05, hi=50.0,
    )
    touchdown_height_m: float = _p(
        0.25,
        "height below which the vehicle is on the ground again (hysteresis)",
        "m", lo=0.01, hi=25.0,
    )
    ground_ref_window_s: float = _p(
        3.0,
        "the ground reference is the median height over this long before the throttle leaves idle (or "
        "after arming)",
        "s", lo=0.1, hi=60.0,
    )
    climb_start_m_s: float = _p(
        0.1,
        "climb (descent) rate that marks the true liftoff (touchdown) instant",
        "m/s", lo=0.0, hi=5.0,
    )
    hold_climb_max_m_s: float = _p(
        0.3,
        "largest |climb rate| of a hold (hover or level transit)",
        "m/s", lo=0.01, hi=5.0,
    )
    hold_climb_min_m_s: float = _p(
        0.1,
        "smallest hold threshold: per flight the threshold is hold_noise_factor x median |climb rate|, "
        "clipped to [hold_climb_min_m_s, hold_climb_max_m_s]",
        "m/s", lo=0.001, hi=5.0,
    )
    hold_noise_factor: float = _p(
        3.0,
        "hold threshold in units of the flight's median |climb rate| (quiet sensors: slow climbs are not "
        "holds)",
        "", lo=0.1, hi=100.0,
    )
    hover_speed_max_m_s: float = _p(
        0.8,
        "largest horizontal speed of a hover; faster level flight is a transit",
        "m/s", lo=0.01, hi=20.0,
    )
    min_hover_s: float = _p(
        3.0,
        "shortest hover",
        "s", lo=0.1, hi=600.0,
    )
    hover_speed_window_s: float = _p(
        2.0,
        "horizontal speed is judged as its running mean over this window (centred), so a gust's brief "
        "speed spike does not end a hover while a sustained transit still does (0 = instantaneous speed)",
        "s", lo=0.0, hi=60.0,
    )
    hover_merge_gap_s: float = _p(
        3.0,
        "hover fragments separated by an excursion at most this long are one hover, if the excursion "
        "stays inside the hold region (hover_radius_m, hover_alt_band_m)",
        "s", lo=0.0, hi=120.0,
    )
    hover_radius_m: float = _p(
        1.0,
        "hold region, horizontally: distance from the hold point (median position over the last "
        "hover_ref_s of the hover so far) that a merged excursion and the next fragment must stay within",
        "m", lo=0.01, hi=1000.0,
    )
    hover_alt_band_m: float = _p(
        0.5,
        "hold region, vertically: distance from the hold altitude that a merged excursion and the next "
        "fragment must stay within",
        "m", lo=0.01, hi=100.0,
    )
    hover_ref_s: float = _p(
        5.0,
        "the hold point and altitude are medians over this long at the end of the hover so far",
        "s", lo=0.1, hi=600.0,
    )
    land_hint_snap_s: float = _p(
        3.0,
        "a LAND command / LAND mode / MAVLink LANDING at most this long after the altitude-based landing "
        "onset starts the landing instead, if the vehicle is still inside the hold band until then (a "
        "gust sag just before the command is hover)",
        "s", lo=0.0, hi=60.0,
    )
    min_level_s: float = _p(
        1.5,
        "shortest non-climbing (non-descending) stretch that ends a takeoff (starts a landing)",
        "s", lo=0.1, hi=60.0,
    )
    merge_gap_s: float = _p(
        0.5,
        "interruptions shorter than this inside a hold, climb or descent are bridged",
        "s", lo=0.0, hi=30.0,
    )
    min_flight_s: float = _p(
        3.0,
        "shortest flight; shorter airborne spells are altitude noise",
        "s", lo=0.1, hi=600.0,
    )
    touchdown_search_s: float = _p(
        30.0,
        "how far back from a land-complete/idle hint or a disarm the end of the last descent is searched",
        "s", lo=0.1, hi=600.0,
    )
    min_ground_s: float = _p(
        2.0,
        "shortest ground spell (shorter: a bounce) and shortest land-complete hint",
        "s", lo=0.1, hi=600.0,
    )
    hint_max_height_m: float = _p(
        3.0,
        "land-complete / MAVLink ON_GROUND hints may override the altitude only below this height",
        "m", lo=0.1, hi=100.0,
    )
    throttle_ground_max: float = _p(
        0.1,
        "throttle (0..1) at or below which the vehicle is on the ground (idle)",
        "", lo=0.0, hi=1.0,
    )
    throttle_air_frac: float = _p(
        0.7,
        "an apparent ground spell whose median throttle is at least this fraction of the flight's median "
        "throttle is low flight over a drifting altitude, not a landing",
        "", lo=0.0, hi=1.0,
    )
    despike_samples: int = _p(
        5,
        "running-median length applied to the raw altitude (removes short glitches; 1 = off)",
        "samples", lo=1, hi=51,
    )
    use_hints: bool = _p(
        True,
        "use land-complete events, MAVLink landed state, LAND mode and throttle as hints (the armed state"
        " always bounds flights)",
        "",
    )
    crash_descent_m_s: float = _p(
        4.0,
        "mean descent rate over crash_window_s, near the end of a flight, that makes it a crash",
        "m/s", lo=0.5, hi=100.0,
    )
    crash_tilt_deg: float = _p(
        60.0,
        "tilt (from vertical) near the end of a flight that makes it a crash",
        "deg", lo=1.0, hi=180.0,
    )
    crash_window_s: float = _p(
        2.0,
        "how long before/after the end of a flight the crash criteria are checked",
        "s", lo=0.1, hi=60.0,
    )
    takeoff_top_band_m: float = _p(
        1.0,
        "the takeoff ends at the first non-climbing stretch within this of the top of the initial climb; "
        "dips smaller than this do not end the climb",
        "m", lo=0.0, hi=1000.0,
    )
    takeoff_level_s: float = _p(
        10.0,
        "level flight this long ends the initial climb (shorter pauses that are not hovers are part of "
        "it)",
        "s", lo=0.1, hi=3600.0,
    )
    takeoff_hint_snap_s: float = _p(
        3.0,
        "the end of a NAV_TAKEOFF item at most this far from the altitude-based end of the climb ends the"
        " takeoff instead",
        "s", lo=0.0, hi=60.0,
    )
    episode_gap_s: float = _p(
        20.0,
        "hovers separated by at most this long (with no takeoff, landing or change of flight mode between"
        " them) belong to one position-hold episode",
        "s", lo=0.0, hi=3600.0,
    )
    episode_alt_band_m: float = _p(
        1.0,
        "hovers of one episode hold altitudes at most this far apart",
        "m", lo=0.0, hi=1000.0,
    )
    max_interp_gap_s: float = _p(
        300.0,
        "longest gap in the altitude data inside one armed stretch that is interpolated; longer gaps "
        "split the log like gap_split_s",
        "s", lo=0.0, hi=86400.0,
    )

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

    @classmethod
    def ranges(cls) -> dict[str, tuple[Any, Any]]:
        """``{name: (lo, hi)}``: the inclusive range every numeric threshold must lie in."""
        return {f.name: (f.metadata["lo"], f.metadata["hi"]) for f in dataclasses.fields(cls)
                if f.metadata.get("lo") is not None}

    def _validate(self, where: str) -> None:
        for f in dataclasses.fields(self):
            lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
            if lo is None:
                continue
            v = getattr(self, f.name)
            if not (math.isfinite(v) and lo <= v <= hi):
                unit = f" {f.metadata['unit']}" if f.metadata.get("unit") else ""
                raise ParameterError(f"{where}.{f.name}: must be a number in [{lo}, {hi}]{unit} (got {v!r})")
        if self.hold_climb_min_m_s > self.hold_climb_max_m_s:
            raise ParameterError(
                f"{where}.hold_climb_min_m_s: must not exceed hold_climb_max_m_s ({self.hold_climb_max_m_s})"
            )
        if self.touchdown_height_m >= self.liftoff_height_m:
            raise ParameterError(f"{where}.touchdown_height_m: must be below liftoff_height_m ({self.liftoff_height_m})")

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
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{where}: expected a number (got {value!r})") from None
    if typ is int:
        if not (math.isfinite(num) and num.is_integer()):
            raise ParameterError(f"{where}: expected an integer (got {value!r})")
        return int(num)
    return num


def _read_toml(path) -> dict:
    from .._toml import read_toml

    return read_toml(path)
