"""Manual phase overrides: a user's own mission timeline in TOML, validated, instead of the automatic one."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Mapping

from ..errors import LogcheckError, ParameterError
from .params import SegmentParams, _read_toml
from .types import ENDINGS, PHASE_KINDS, FlightSegment, Phase, Segmentation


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
    from ..logs.events import autopilot_evidence
    from .auto import _phase_stats
    from .evidence import _assign_episodes, _log_timeline, _phase_modes
    from .inputs import _gather

    warnings: list[str] = []
    try:
        inp = _gather(flight, SegmentParams()) if flight is not None else None
    except LogcheckError as exc:
        inp = None
        warnings.append(f"{exc}; phase altitudes are unknown")
    ev = inp.evidence if inp is not None else (autopilot_evidence(flight) if flight is not None else None)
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
        for ph in phases:
            ph.evidence = ["start: manual override", "end: manual override"]
            ph.modes = _phase_modes(ev, ph.start_s, ph.end_s)
        modes = [(m.mode, m.start_s, m.end_s) for m in ev.modes_between(fo.start_s, fo.end_s)] if ev else []
        flights.append(FlightSegment(i, fo.start_s, fo.end_s, fo.ended, phases, modes))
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
    _assign_episodes(flights, ev, SegmentParams())
    modes, marks = _log_timeline(ev)
    return Segmentation(flights, {"override": ov.path}, "override", warnings, ground,
                        inp.z_source if inp is not None else None, modes, marks)


