"""Turn a :class:`~logcheck.logs.RawLog` into the tidy :class:`~logcheck.flight.Flight`.

This module puts the pieces together; the message-level work is done by
:mod:`~logcheck.logs.meta` (what the log says about itself),
:mod:`~logcheck.logs.states` (modes, arming, events),
:mod:`~logcheck.logs.kinematics` (the motion channels) and
:mod:`~logcheck.logs.frames` (the tables), each step guarded by
:mod:`~logcheck.logs.guards` so that a damaged log loses a channel, never the
read.  The choices made (all recorded in ``Flight.meta`` /
``position_source``):

* **Home** is where the vehicle was at the first ARMED event (the first
  arming: DataFlash EV 10, or a tlog HEARTBEAT with the armed bit set), or at
  the start of the log when it never arms.  Horizontally, it is the first GPS
  3D-fix position at or after that time (else the first 3D fix of the log);
  for EKF/NTUN/LOCAL_POSITION_NED sources the source's own value at the home
  time.  Vertically, ``z_m = alt - alt(ground)`` where ``alt(ground)`` is the
  median of the altitude source over the 2 s before lift-off (the first
  NOT_LANDED/TAKEOFF event after arming, else the first throttle > 0.2), or
  over the first second after the home time when neither exists; so ``z_m``
  is height above the take-off point even when the logged altitude has a
  boot-time reference or is still converging after arming (CTUN.Alt reads
  -5.3 m at arming and settles at +1.2 m on the ground in the 3.1.3 log).
* **Horizontal position** (x north, y east) from, in order of preference:
  POS (4.x), the EKF (XKF1/NKF1 core 0, EKF1), NTUN PosX/PosY (3.2 inertial
  nav, cm), GPS (3D fix only, flat-earth projection about home) for DataFlash;
  GLOBAL_POSITION_INT (after the first GPS 3D fix; streamed with the z
  source), else LOCAL_POSITION_NED for tlogs.  A log with no GPS
  3D fix at all has no horizontal position (x, y NaN): without GPS the EKF and
  inertial-nav positions are dead reckoning, not measurements.
* **Height** (z) from the best altitude: CTUN.Alt (inertial nav / EKF), else
  CTUN.BarAlt, POS.RelHomeAlt, BARO.Alt, GPS.RelAlt (DataFlash);
  GLOBAL_POSITION_INT.relative_alt, else -LOCAL_POSITION_NED.z, else
  VFR_HUD.alt (tlog).  ``position`` is indexed by the height source's times;
  x and y are interpolated linearly onto them, NaN where the horizontal source
  has a gap of more than 1.5 s or does not cover the time.
* **Attitude** from ATT (DataFlash, degrees -> radians), else AHR2/EKF1/NKF1/XKF1,
  ATTITUDE (tlog).  All three angles are wrapped into (-pi, pi] (ATT.Roll
  reads -181 deg in a crash).
* **Body rates** from the first IMU's gyro (rad/s) for DataFlash, else RATE
  (deg/s -> rad/s); ATTITUDE roll/pitch/yawspeed for tlogs.
* **Modes** named with ArduCopter's table (per vehicle type when the log says
  it is a plane or rover); text logs already carry names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..flight import Flight, LogSpan
from . import RawLog, read_raw
from .frames import _empty, _frame, _messages_frames, _table
from .guards import _LIMITS, _blank_absurd, _blank_samples, _guarded
from .kinematics import (_altitude_table, _altitudes, _attitude, _gps_fix, _home, _position_columns, _rates,
                         _throttle, _velocity, _xy_source, _z_choice)
from .meta import _metadata
from .states import _home_time, _state_frames, _states


@dataclass
class _Steps:
    """What the tidy steps make of a log before any pandas table: plain columns, choices and warnings."""

    params: dict
    firmware: str | None
    vehicle: str | None
    frame: str | None
    meta: dict
    warnings: list
    states: tuple  # modes, events, armed, errors, landed (plain columns, see states._states)
    position: tuple | None  # (t, x, y, z)
    position_source: str | None
    alts: list
    att: tuple | None
    rt: tuple | None
    vel: tuple | None
    th: tuple | None


def _tidy_steps(raw: RawLog) -> _Steps:
    """Every choice and conversion of the tidy layer, on numpy arrays (pandas is not imported here)."""
    warnings = list(raw.warnings)
    params, firmware, vehicle, frame, meta = _metadata(raw, warnings)
    states = _states(raw, vehicle, warnings)
    events = states[1]
    blanked: dict[str, int] = {}  # samples out of physical range, per source label

    home_t, home_rule = _home_time(events, raw.meta.get("start_s"))
    meta["home_time_s"], meta["home_rule"] = home_t, home_rule
    gps = _guarded(lambda: _gps_fix(raw), lambda: None, "GPS position", warnings)
    meta["home"] = _home(gps, home_t)

    alts = _guarded(lambda: _altitudes(raw), list, "altitude", warnings)
    alts = [(c, t, _blank_absurd(v, _LIMITS["altitude"], label, blanked), label) for c, t, v, label in alts]
    zsrc = _z_choice(alts, raw)
    xy = _blank_samples(_guarded(lambda: _xy_source(raw, home_t, gps), lambda: None, "horizontal position", warnings),
                        "position", blanked)
    th = _blank_samples(_guarded(lambda: _throttle(raw), lambda: None, "throttle", warnings), "throttle", blanked)
    position, src, z_meta = _position_columns(zsrc, xy, events, th, home_t)
    del xy, zsrc
    meta.update(z_meta)
    if src is None:
        warnings.append("no position or altitude messages in the log")

    att = _guarded(lambda: _attitude(raw), lambda: None, "attitude", warnings)
    if att is not None:  # _wrap_pi has already made damaged angles NaN; count them
        n_bad = int(sum(np.isnan(a).sum() for a in att[1:4]))
        if n_bad:
            blanked[att[4]] = n_bad
    meta["attitude_source"] = att[4] if att else None
    rt = _blank_samples(_guarded(lambda: _rates(raw), lambda: None, "body rates", warnings), "rates", blanked)
    meta["rates_source"] = rt[4] if rt else None
    vel = _blank_samples(_guarded(lambda: _velocity(raw, gps is not None), lambda: None, "velocity", warnings),
                         "velocity", blanked)
    if blanked:
        warnings.append("samples out of physical range (or not finite) blanked: "
                        + ", ".join(f"{k} {v}" for k, v in sorted(blanked.items())))
        meta["samples_blanked"] = dict(blanked)
    meta["velocity_source"] = vel[4] if vel else None
    meta["throttle_source"] = th[2] if th else None
    return _Steps(params, firmware, vehicle, frame, meta, warnings, states, position, src, alts, att, rt, vel, th)


def flight_from_raw(raw: RawLog) -> Flight:
    """Build the tidy :class:`Flight` from an already-read :class:`RawLog`.

    Parameters
    ----------
    raw : RawLog
        The log as a reader returned it (not modified).

    Returns
    -------
    Flight
        Its ``warnings`` start with the reader's and add every step that
        failed and every count of blanked samples.
    """
    st = _tidy_steps(raw)
    altitude, altitude_sources = _altitude_table(st.alts)
    if altitude_sources:
        st.meta["altitude_sources"] = altitude_sources
    modes, events, armed, errors, landed = _state_frames(*st.states)
    if st.position is None:
        position = _empty(["x_m", "y_m", "z_m"])
    else:
        t, x, y, z = st.position
        position = _frame({"x_m": x, "y_m": y, "z_m": z}, t)
    flight = Flight(
        path=raw.path, format=raw.format, position=position, position_source=st.position_source,
        attitude=_table(st.att, ["roll_rad", "pitch_rad", "yaw_rad"]), rates=_table(st.rt, ["p_rad_s", "q_rad_s", "r_rad_s"]),
        velocity=_table(st.vel, ["vn_m_s", "ve_m_s", "vu_m_s"]), altitude=altitude, throttle=_table(st.th, ["throttle"]),
        modes=modes, events=events, armed=armed, landed_state=landed, messages=_messages_frames(raw),
        message_counts=dict(raw.counts), params=st.params, firmware=st.firmware, vehicle=st.vehicle, frame=st.frame,
        warnings=st.warnings, meta=st.meta,
    )
    flight.errors = errors
    return flight


@dataclass
class FlightSummary(LogSpan):
    """What a log is, without its tables: the :class:`Flight` fields that ``logcheck info`` shows.

    Built by :func:`summary_from_raw` with the same steps as :func:`flight_from_raw`
    (so the same choices and warnings), but no pandas table is made and pandas
    is not imported: ``info`` starts without it.

    Attributes
    ----------
    path, format, firmware, vehicle, frame, position_source, message_counts, params, warnings, meta
        As in :class:`Flight` (``meta`` without ``altitude_sources``, which needs the altitude table).
    modes : dict
        Columns ``time_s`` (float64 array), ``mode`` and ``mode_num`` (lists), file order.
    events : dict
        Columns ``time_s`` (float64 array), ``event`` and ``id`` (lists).
    """

    path: Path
    format: str
    firmware: str | None
    vehicle: str | None
    frame: str | None
    position_source: str | None
    modes: dict
    events: dict
    message_counts: dict[str, int] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    meta: dict = field(default_factory=dict)


def summary_from_raw(raw: RawLog) -> FlightSummary:
    """The :class:`FlightSummary` of an already-read :class:`RawLog` (numpy only, no pandas).

    Parameters
    ----------
    raw : RawLog
        The log as a reader returned it (not modified).

    Returns
    -------
    FlightSummary
    """
    st = _tidy_steps(raw)
    modes, events = st.states[0], st.states[1]
    return FlightSummary(path=raw.path, format=raw.format, firmware=st.firmware, vehicle=st.vehicle, frame=st.frame,
                         position_source=st.position_source, modes=modes, events=events,
                         message_counts=dict(raw.counts), params=st.params, warnings=st.warnings, meta=st.meta)


def build_flight(path: Path, raw: RawLog | None = None) -> Flight:
    """Read ``path`` (format from content) and build its :class:`Flight`.

    Parameters
    ----------
    path : Path
        The log file.
    raw : RawLog, optional
        The file already read by :func:`~logcheck.logs.read_raw`; read now when omitted.

    Returns
    -------
    Flight
    """
    if raw is None:
        raw = read_raw(path)
    return flight_from_raw(raw)
