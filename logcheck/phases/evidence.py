"""Phases of one flight from its labels, with what set each boundary, the modes flown, and hover episodes."""

from __future__ import annotations

from .auto import _phase_stats
from .labels import _Hints, _label_flight, _label_runs
from .params import SegmentParams
from .types import FlightSegment, Phase

#: how far (s) an autopilot mark may be from a boundary to be named as agreeing with it
_NEAR_S = 3.0


def _flight_hints(ev, inp, t0: float, t1: float) -> _Hints:
    """The autopilot's evidence that bears on the flight ``[t0, t1]``."""
    from ..logs.events import HOVER_ITEMS

    land = list(zip((float(t) for t in inp.land_mode), inp.land_sources or ["LAND mode"] * len(inp.land_mode)))
    takeoff_ends, hovers = [], []
    if ev is not None:
        for it in ev.items_between(t0 - 30.0, t1):
            if it.name == "NAV_TAKEOFF" and it.start_s <= t1 and it.end_s < t1:
                takeoff_ends.append((it.end_s, "NAV_TAKEOFF item"))
            elif it.name in HOVER_ITEMS:
                hovers.append((max(it.start_s, t0), min(it.end_s, t1), it.name))
    return _Hints(land_starts=land, takeoff_ends=takeoff_ends, hover_spans=hovers)


def _liftoff_note(ev, t0: float) -> str:
    note = "liftoff (height above the ground reference)"
    near = [(t, s) for t, s in (ev.takeoff_starts if ev is not None else []) if abs(t - t0) <= 2 * _NEAR_S]
    if near:
        t, s = min(near, key=lambda r: abs(r[0] - t0))
        note += f"; {s} at {t:.1f} s"
    return note


def _end_note(fl: tuple, t1: float, ev) -> str:
    _, _, end_kind, ended, reasons, _, t_disarm, _ = fl
    if ended == "crashed":
        return "crash (" + ", ".join(reasons) + ")"
    note = {"touchdown": "touchdown (altitude)", "data_end": "end of the data while airborne"}.get(
        end_kind, f"disarm at {t_disarm:.1f} s" if t_disarm is not None else "disarm")
    if ev is not None and ended == "landed":
        near = [t for t, landed in ev.land_detector if landed and abs(t - t1) <= 2 * _NEAR_S]
        if near:
            note += f"; land detector at {min(near, key=lambda t: abs(t - t1)):.1f} s"
    return note


def _boundary_note(a: str, b: str, lab) -> str:
    if a == "takeoff":
        return lab.takeoff_note
    if b == "landing":
        return lab.landing_note
    if b == "hover":
        return "hover begins: altitude and position held"
    return "hover ends: left the hold (climb rate or horizontal speed)"


def _mode_note(ev, t: float) -> str:
    if ev is None:
        return ""
    ch = [m for m in ev.modes if abs(m.start_s - t) <= _NEAR_S and m.start_s > ev.modes[0].start_s]
    if not ch:
        return ""
    m = min(ch, key=lambda m: abs(m.start_s - t))
    return f"; mode {m.mode} at {m.start_s:.1f} s"


def _phase_modes(ev, t0: float, t1: float) -> list[str]:
    out: list[str] = []
    for m in (ev.modes_between(t0, t1) if ev is not None else []):
        if not out or out[-1] != m.mode:
            out.append(m.mode)
    return out


def _annotate(phases: list[Phase], notes: list[str], ev, hints: _Hints) -> None:
    """Fill ``evidence`` and ``modes`` of each phase; ``notes[i]`` set boundary ``i``."""
    for i, ph in enumerate(phases):
        ph.evidence = [f"start: {notes[i]}", f"end: {notes[i + 1]}"]
        for t0, t1, name in hints.hover_spans:
            if ph.phase == "hover" and t0 < ph.end_s and t1 > ph.start_s:
                ph.evidence.append(f"item: {name} {t0:.1f}-{t1:.1f} s")
        ph.modes = _phase_modes(ev, ph.start_s, ph.end_s)


def _build_flight(idx: int, fl: tuple, inp, ch, p: SegmentParams) -> FlightSegment:
    """One :class:`FlightSegment` from the flight tuple of :func:`auto._stretch_flights`."""
    i_lift, i_end, _, ended = fl[:4]
    grid = ch.grid
    t0, t1 = float(grid[i_lift]), float(grid[i_end])
    ev = inp.evidence
    hints = _flight_hints(ev, inp, t0, t1)
    lab = _label_flight(ch, i_lift, i_end, ended, p, hints)
    labels = lab.labels
    phases: list[Phase] = []
    for rs, re_ in _label_runs(labels):
        t_a = grid[i_lift + rs]
        t_b = grid[min(i_lift + re_, i_end)]
        if t_b > t_a:
            phases.append(_phase_stats(labels[rs], t_a, t_b, inp, ch))
    if phases:
        phases[-1].end_s = t1
        phases[-1].duration_s = t1 - phases[-1].start_s
    notes = [_liftoff_note(ev, t0)]
    for a, b in zip(phases, phases[1:]):
        note = _boundary_note(a.phase, b.phase, lab)
        extra = _mode_note(ev, b.start_s)
        if extra and extra.split(" at ")[-1] not in note:  # not when the note already names that entry
            note += extra
        notes.append(note)
    notes.append(_end_note(fl, t1, ev))
    _annotate(phases, notes, ev, hints)
    modes = [(m.mode, m.start_s, m.end_s) for m in ev.modes_between(t0, t1)] if ev is not None else []
    return FlightSegment(idx, t0, t1, ended, phases, modes)


def _assign_episodes(flights: list[FlightSegment], ev, p: SegmentParams) -> None:
    """Give every hover an ``episode`` id; hovers of one position-hold episode share it.

    Two consecutive hovers of a flight are one episode when only maneuvers
    (short repositioning) separate them, for at most ``episode_gap_s``, their
    altitudes are within ``episode_alt_band_m`` and the flight mode did not
    change from the start of the first to the end of the second.
    """
    episode = -1
    for fl in flights:
        prev = None
        for ph in fl.phases:
            if ph.phase != "hover":
                if ph.phase != "maneuver":
                    prev = None
                continue
            same = prev is not None and ph.start_s - prev.end_s <= p.episode_gap_s
            if same:
                z_prev = 0.5 * (prev.alt_min_m + prev.alt_max_m)
                z_this = 0.5 * (ph.alt_min_m + ph.alt_max_m)
                same = abs(z_this - z_prev) <= p.episode_alt_band_m
            if same and ev is not None:
                same = len(ev.modes_between(prev.start_s, ph.end_s)) <= 1
            if not same:
                episode += 1
            ph.episode = episode
            prev = ph


def _log_timeline(ev) -> tuple[list[tuple[str, float, float]], list[tuple[float, str]]]:
    """The whole log's mode spells and event marks (for drawing)."""
    if ev is None:
        return [], []
    return [(m.mode, m.start_s, m.end_s) for m in ev.modes], ev.marks()
