"""Flight and phase segmentation: every flight in a log, and its takeoff, hover and landing.

A log holds zero or more *flights* (liftoff to touchdown).  Each flight is cut
into contiguous *phases*:

``takeoff``
    from liftoff to the end of the initial climb, at the operating altitude:
    the first non-climbing stretch near the top of the climb (step 7).
    Changes of climb rate, short pauses and wobbles on the way up do not split
    it, as a change of descent rate does not split a landing;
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
   drop-out in flight, at most ``max_interp_gap_s``) is interpolated instead,
   with a warning.  A chunk whose grid would exceed ``MAX_GRID_SAMPLES`` is
   refused (a damaged timestamp never sizes an array).  Each chunk is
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
   touchdown height, but never before the previous flight's end (flights
   never overlap); touchdown moves forward while it descends faster than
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
   climb from a hold).  The initial climb has certainly ended at the first
   hover, descent (``min_level_s``, losing more than ``takeoff_top_band_m``),
   level flight of ``takeoff_level_s`` or the flight's end; the takeoff ends
   at the first non-climbing stretch of at least ``min_level_s`` within
   ``takeoff_top_band_m`` of the highest altitude reached before then (at
   the top, for a climb straight into a descent); a NAV_TAKEOFF item's
   completion is weighed against it (``takeoff_hint_snap_s``).  When the
   flight's hold threshold is below
   ``min(half the take-off climb rate, hold_climb_max_m_s)`` (a long quiet
   hover lowers it) the end moves back to where the climb rate fell through
   that rate, so the tail of the deceleration is not counted as climb.  The
   landing starts at the end of the last non-descending stretch of at least
   ``min_level_s`` (moved back to the descent onset), or at the last LAND-mode
   entry / MAVLink ``LANDING`` state / ``NAV_LAND`` mission item if no
   sustained climb follows it; such a hint up to ``land_hint_snap_s``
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
   Inside a hover mission item (NAV_LOITER_TIME / LOITER_UNLIM / DELAY)
   fragments are joined across the item when the vehicle keeps its altitude
   and comes back to its spot.  A stretch that climbs or sinks by more than
   ``hover_alt_band_m`` at over 0.7 x the hold threshold is not a hover.
   Samples are labelled (landing over takeoff over hover over maneuver) and
   merged into contiguous phases; hovers cut below ``min_hover_s`` by the
   takeoff or landing revert to maneuver.

8. **Evidence, modes, episodes.**  Each phase records what set its two
   boundaries (``Phase.evidence``: the altitude rule, and the autopilot's
   events, mission items and mode changes that agree with it, or that were
   not used because the altitude disagrees) and the modes flown in it.
   Consecutive hovers separated only by maneuvers of at most
   ``episode_gap_s``, within ``episode_alt_band_m`` of each other and in one
   flight mode share ``Phase.episode``.  The autopilot's records are decoded
   by :func:`logcheck.logs.events.autopilot_evidence`.

Boundaries are grid samples, i.e. resolved to ``1 / resample_hz``.

Validation: synthetic profiles with known joints (ramps, holds, transits,
two-rate and stepped LAND descents, crashes, flights cut off in the air, gaps,
flapping events, glitches, drifting baro, converging estimators; every
boundary within 1 s, ``tests/test_phases.py``); a simulated 240 s hover in gusty
wind (one hover, every boundary within 1 s) and a synthetic hover with gust
spikes of 1.9 m/s and 0.3 m/s climb-rate sags (one hover), next to brief
transits and altitude steps that stay maneuvers; the simulator's sample logs
against their ``.truth.json`` (worst boundary error 0.91 s over 12 logs,
``tests/test_phases_real.py``); random mission-like profiles (climbs of one
to three rates, hovers, transits, steps; every boundary within 1 s,
``tests/test_phases_property.py``) and random arbitrary profiles (flights and
phases tile time, one takeoff and at most one landing per flight); and the
real logs of ``../shared/real_logs`` (five flights in the five-flight tlog,
each takeoff reaching at least 70 % of the initial climb's top with at most
1.5 m more climb in the next 10 s, the same for the 3.1.3 LOITER log and the
five AUTO missions; no hover moving faster than ``hover_speed_max_m_s``;
none in the disarmed log, the crashes not ``landed``, the brown-out's
second flight ending in the air).

References
----------
A. Savitzky and M. J. E. Golay, "Smoothing and differentiation of data by
simplified least squares procedures", Anal. Chem. 36 (1964) 1627-1639.
"""

from __future__ import annotations

import os
from typing import Any, Mapping

from ..errors import ParameterError
from .override import Override, _apply_override, load_override, override_from_dict
from .params import SegmentParams
from .types import Segmentation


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
    from .auto import _auto

    return _auto(flight, p)


