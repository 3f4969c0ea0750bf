"""Result types of the segmentation: :class:`Phase`, :class:`FlightSegment`, :class:`Segmentation`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import ParameterError

PHASE_KINDS = ("takeoff", "hover", "landing", "maneuver", "ground")
ENDINGS = ("landed", "crashed", "log_end")


@dataclass
class Phase:
    """One contiguous phase.  Times in seconds since boot; altitudes as the log's height above home.

    ``evidence`` lists what set the phase's boundaries, one string each, starting
    ``"start: "`` or ``"end: "`` (e.g. ``"start: LAND mode at 163.7 s"``,
    ``"end: climb rate (altitude)"``).  ``episode`` is the position-hold
    episode of a hover (hovers of one episode, separated by short
    repositioning, share it; None for other phases).  ``modes`` are the flight
    modes flown during the phase, in order.
    """

    phase: str
    start_s: float
    end_s: float
    duration_s: float
    alt_min_m: float
    alt_max_m: float
    mean_climb_m_s: float
    evidence: list[str] = field(default_factory=list)
    episode: int | None = None
    modes: list[str] = field(default_factory=list)

    @property
    def kind(self) -> str:
        """The phase kind (same as :attr:`phase`)."""
        return self.phase

    def to_dict(self) -> dict[str, Any]:
        return {
            "phase": self.phase,
            "start_s": _r(self.start_s),
            "end_s": _r(self.end_s),
            "duration_s": _r(self.duration_s),
            "alt_min_m": _r(self.alt_min_m),
            "alt_max_m": _r(self.alt_max_m),
            "mean_climb_m_s": _r(self.mean_climb_m_s),
            "evidence": list(self.evidence),
            "episode": self.episode,
            "modes": list(self.modes),
        }


@dataclass(repr=False)
class FlightSegment:
    """One flight, liftoff to touchdown (or crash, or the end of the log).

    ``phases`` tile ``[start_s, end_s]`` without gaps or overlaps.  ``modes``:
    the flight modes flown, as ``(mode, start_s, end_s)`` clipped to the flight.
    """

    index: int
    start_s: float
    end_s: float
    ended: str
    phases: list[Phase] = field(default_factory=list)
    modes: list[tuple[str, float, float]] = field(default_factory=list)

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
            "modes": [{"mode": m, "start_s": _r(a), "end_s": _r(b)} for m, a, b in self.modes],
            "phases": [p.to_dict() for p in self.phases],
        }

    def __repr__(self) -> str:
        names = ", ".join(p.phase for p in self.phases)
        return f"<FlightSegment {self.index}: {self.start_s:.1f}-{self.end_s:.1f} s, ended {self.ended}; {names}>"


@dataclass(repr=False)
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
    modes : list of (mode, start_s, end_s)
        The flight-mode timeline of the whole log (for drawing).
    events : list of (time_s, name)
        Arm/disarm, takeoff, land-complete, crash and mission-item marks (for drawing).
    """

    flights: list[FlightSegment]
    parameters: dict[str, Any]
    source: str = "auto"
    warnings: list[str] = field(default_factory=list)
    ground: list[Phase] = field(default_factory=list)
    altitude_source: str | None = None
    modes: list[tuple[str, float, float]] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)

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
            "modes": [{"mode": m, "start_s": _r(a), "end_s": _r(b)} for m, a, b in self.modes],
            "events": [{"time_s": _r(t), "event": n} for t, n in self.events],
            "warnings": list(self.warnings),
        }

    def __repr__(self) -> str:
        fl = "; ".join(f"{f.index}: {f.start_s:.1f}-{f.end_s:.1f} s ({len(f.phases)} phases)" for f in self.flights[:8])
        more = f"; ... ({len(self.flights)} flights)" if len(self.flights) > 8 else ""
        return (f"<Segmentation ({self.source}) {len(self.flights)} flight(s){': ' + fl if fl else ''}{more}; "
                f"{len(self.ground)} ground spell(s), {len(self.warnings)} warning(s)>")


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


@dataclass
class _Chunk:
    grid: Any
    z: Any  # interpolated raw height
    zs: Any  # smoothed height
    vz: Any  # smoothed climb rate
    vh: Any  # horizontal speed (NaN when unknown)
    x: Any
    y: Any
