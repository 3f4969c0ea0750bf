"""The tidy flight model: one :class:`Flight` per log, pandas tables in SI units.

Conventions (every table follows them):

* index: ``time_s``, float seconds since autopilot boot, as the log records it
  (``TimeUS``/``TimeMS``/``time_boot_ms``; GPS-derived for ArduCopter 3.0.x
  text logs), monotonic non-decreasing within a table;
* local tangent frame: ``x_m`` north, ``y_m`` east, ``z_m`` up = height above
  home, metres;
* angles in radians, rates in rad/s, speeds in m/s;
* column names carry their unit suffix (``_m``, ``_rad``, ``_rad_s``, ``_m_s``);
* damaged data is flagged, not served: timestamps off the time base of their
  neighbours and of their type are dropped by the readers (so every index
  spans at most the log's real time), samples beyond physical bounds or not
  finite are NaN, non-finite parameters are left out of ``params``; each is
  counted in ``warnings``.

This module owns the *contract* and nothing else: it knows no message type
and imports nothing of the reading side.  The readers in :mod:`logcheck.logs`
produce raw per-message tables, and :func:`logcheck.logs.read_flight` turns
them into a ``Flight``.
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._textsafe import escape_control

#: The tidy tables, in the order the summary lists them.
_TABLES = ("position", "attitude", "rates", "velocity", "altitude", "throttle", "modes", "events", "armed",
          "landed_state", "errors")

#: Longest value shown in the summary (characters); longer text is cut with an ellipsis.
_SUMMARY_WIDTH = 80


def _short(value, keep_end: bool = False) -> str:
    """``value`` as one printable line of at most ``_SUMMARY_WIDTH`` characters.

    Parameters
    ----------
    value : object
        Anything; log strings are untrusted, so control characters are shown as escapes.
    keep_end : bool
        Cut the start instead of the end (for paths, whose end names the file).

    Returns
    -------
    str
    """
    text = escape_control("-" if value is None else value)
    if len(text) <= _SUMMARY_WIDTH:
        return text
    return "..." + text[3 - _SUMMARY_WIDTH:] if keep_end else text[:_SUMMARY_WIDTH - 3] + "..."


def _table_size(table) -> str:
    """``"<rows> rows x <columns> columns"`` of a DataFrame, ``"-"`` for a missing table."""
    shape = getattr(table, "shape", None)
    if shape is None or len(shape) != 2:
        return "-"
    return f"{shape[0]} rows x {shape[1]} columns"


class LogSpan:
    """``start_s``, ``end_s``, ``duration_s`` of a log from its ``meta`` (for :class:`Flight` and the reader's
    summaries)."""

    meta: dict

    @property
    def start_s(self) -> float | None:
        """First timestamp in the log (seconds since boot), or None."""
        return self.meta.get("start_s")

    @property
    def end_s(self) -> float | None:
        """Last timestamp in the log (seconds since boot), or None."""
        return self.meta.get("end_s")

    @property
    def duration_s(self) -> float | None:
        """``end_s - start_s``, or None."""
        if self.start_s is None or self.end_s is None:
            return None
        return self.end_s - self.start_s


@dataclass(repr=False)
class Flight(LogSpan):
    """Everything logcheck knows about one log, in tidy tables.

    Attributes
    ----------
    path : Path
        The log file (never modified).
    format : str
        ``"dataflash-bin"``, ``"dataflash-text"`` or ``"tlog"``.
    position : pandas.DataFrame
        Columns ``x_m, y_m, z_m`` (north, east, up above home).  ``x_m``/``y_m``
        are NaN when the log has no horizontal position (no GPS fix); ``z_m`` is
        the best altitude source the log has.
    position_source : str or None
        Where position came from, e.g. ``"GPS (x,y) + CTUN.Alt (z)"``.
    attitude : pandas.DataFrame
        Columns ``roll_rad, pitch_rad, yaw_rad`` (yaw unwrapped is *not* applied;
        it is in (-pi, pi]).
    rates : pandas.DataFrame
        Body rates ``p_rad_s, q_rad_s, r_rad_s`` (may be empty).
    velocity : pandas.DataFrame
        ``vn_m_s, ve_m_s, vu_m_s`` (north, east, up; may be empty).
    altitude : pandas.DataFrame
        Every altitude source the log has, one column per source, metres above
        home/ground, e.g. ``ctun_alt_m``, ``baro_alt_m``, ``gps_rel_alt_m``.
    throttle : pandas.DataFrame
        ``throttle`` in 0..1 (CTUN.ThrOut/1000, VFR_HUD.throttle/100, ...; may be empty).
    modes : pandas.DataFrame
        Columns ``time_s, mode, mode_num`` (mode names per vehicle type), file order.
    events : pandas.DataFrame
        Columns ``time_s, event, id``; ``event`` is one of ARMED, DISARMED,
        AUTO_ARMED, TAKEOFF, LAND_COMPLETE_MAYBE, LAND_COMPLETE, NOT_LANDED,
        SET_HOME, ... or ``EV_<id>``.  For tlogs, ARMED/DISARMED come from
        HEARTBEAT base_mode transitions.
    armed : pandas.DataFrame
        Armed state changes: columns ``time_s, armed`` (bool), first row the initial state if known.
    landed_state : pandas.DataFrame
        MAVLink EXTENDED_SYS_STATE landed_state changes (``time_s, landed_state``
        as a name); empty when the log has none.
    messages : Mapping[str, pandas.DataFrame]
        Raw per-message-type tables (DataFlash type name or MAVLink message name),
        index ``time_s``, format-character scaling applied, field names as logged.
        A read-only mapping whose frames are built on first access (a log has
        up to two hundred types; a command uses a few).
    message_counts : dict[str, int]
        Exactly how many messages of each type are in the file.
    params : dict[str, float]
        Autopilot parameters (last value wins).
    firmware, vehicle, frame : str or None
        Firmware string (``"ArduCopter V3.2.1 (...)"``), vehicle type (``"copter"``...), frame description.
    warnings : list[str]
        One line each: recovered corruption, skipped bytes/messages, assumptions.
    meta : dict
        Anything else worth recording (board, GPS start time, bytes skipped,
        ``home`` and ``home_time_s``, the source of every table, ``units`` per raw
        message type and column...).
    errors : pandas.DataFrame or None
        DataFlash ERR records: columns ``time_s, subsys, ecode`` (empty for tlogs).
    """

    path: Path
    format: str
    position: Any
    position_source: str | None
    attitude: Any
    rates: Any
    velocity: Any
    altitude: Any
    throttle: Any
    modes: Any
    events: Any
    armed: Any
    landed_state: Any
    messages: dict[str, Any] = field(default_factory=dict)
    message_counts: dict[str, int] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)
    firmware: str | None = None
    vehicle: str | None = None
    frame: str | None = None
    warnings: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
    errors: Any = None


    def _summary(self) -> list[tuple[str, str]]:
        """The flight in a few lines: ``(field, value)`` pairs, values short and printable.

        Returns
        -------
        list of tuple of str
            Path, format, vehicle, firmware, frame, duration, each tidy table's
            size, the raw message types, parameters and the number of warnings.
            Text from the log has its control characters escaped and is cut to
            80 characters, so the whole summary stays around a kilobyte.
        """
        duration = self.duration_s
        rows = [
            ("path", _short(self.path, keep_end=True)),
            ("format", _short(self.format)),
            ("vehicle", _short(self.vehicle)),
            ("firmware", _short(self.firmware)),
            ("frame", _short(self.frame)),
            ("duration", "-" if duration is None else f"{duration:.1f} s"),
        ]
        rows += [(name, _table_size(getattr(self, name, None))) for name in _TABLES]
        n_messages = sum(int(v) for v in self.message_counts.values())
        rows += [
            ("messages", f"{len(self.message_counts)} types, {n_messages} messages"),
            ("params", str(len(self.params))),
            ("warnings", str(len(self.warnings))),
        ]
        return rows

    def __repr__(self) -> str:
        rows = self._summary()
        width = max(len(k) for k, _ in rows)
        lines = [f"  {k:<{width}}  {v}" for k, v in rows]
        return f"<Flight {_short(Path(str(self.path)).name)}>\n" + "\n".join(lines)

    def _repr_html_(self) -> str:
        """The summary as a small HTML table (Jupyter); every value is HTML-escaped."""
        name = html.escape(_short(Path(str(self.path)).name))
        cells = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in self._summary())
        return f"<table><caption>Flight {name}</caption>{cells}</table>"
