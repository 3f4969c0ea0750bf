"""What one simulated flight produced, and the true phase boundaries derived from it.

:class:`SimResult` holds the controller-rate record of a run (true state,
inputs, targets, the estimate the controller saw, sensor noise for the log
writers, events) and its ``truth``: per flight the times of arming, lift-off,
commands, touchdown and the phases a perfect segmenter would find
(:func:`_truth`), the reference the phase detector is scored against.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .mission import Mission

__all__ = ["SimResult"]


@dataclass(repr=False)
class SimResult:
    """Everything a simulation produced, sampled at the controller rate.

    ``t`` (s since boot), ``X`` (n, 12) true state, ``U`` (n, 4) applied inputs,
    ``thrust_frac`` (n,) collective thrust / maximum, ``targets`` and ``est``
    (dicts of (n,) arrays, model frame), ``sensors`` (noise sequences used by
    the log writers), ``events``/``modes``/``cmds`` (time-stamped lists),
    ``truth`` (phase boundaries and the rest of the sidecar), ``info``.
    """

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    thrust_frac: np.ndarray
    armed: np.ndarray
    targets: dict
    est: dict
    sensors: dict
    events: list
    modes: list
    cmds: list
    truth: dict
    info: dict = field(default_factory=dict)
    params: object = None
    mission: Mission | None = None

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def __repr__(self) -> str:
        t = self.t
        span = f"{t[0]:.1f}-{t[-1]:.1f} s" if len(t) else "empty"
        return f"<SimResult {span}, {len(t)} steps, {len(self.events)} events, {len(self.modes)} mode changes>"


def _round_times(obj):
    """Round every ``*_s`` value to the microsecond (step counts times dt carry float noise)."""
    if isinstance(obj, dict):
        return {k: (round(v, 6) if k.endswith("_s") and isinstance(v, float) else _round_times(v))
                for k, v in obj.items()}
    if isinstance(obj, list):
        return [_round_times(v) for v in obj]
    return obj


def _truth(flights, t, X, mission: Mission, t_end_log: float) -> dict:
    """True phase boundaries (s since boot) from the recorded state and the state machine's times."""
    out = []
    for k, ft in enumerate(flights):
        lift = ft["liftoff_s"]
        phases = []
        win_start = ft["start_s"] if k == 0 else flights[k - 1]["disarmed_s"]
        win_end = flights[k + 1]["armed_s"] if k + 1 < len(flights) else t_end_log
        phases.append({"phase": "ground", "start_s": win_start, "end_s": lift})
        prev_end = lift
        z_prev_alt = 0.0
        for a, b, kind, leg_i in ft["plan"]:
            if kind == "move":
                alt = mission.hover[leg_i].altitude_m
                # the true arrival: first time the aircraft is within 2% of the climb (at least 0.1 m,
                # at most 0.25 m) of the new altitude.  The cap: the altitude loop trails a steady climb
                # by about rate / pos_z_p (0.5 m at 0.5 m/s) whatever the height, so 2% of a 36 m climb
                # (0.72 m) would end the take-off while the aircraft still climbs at the full rate.
                tol = min(max(0.1, 0.02 * abs(alt - z_prev_alt)), 0.25)
                j0 = np.searchsorted(t, a)
                j1 = np.searchsorted(t, b + 30.0)
                close = np.nonzero(np.abs(X[j0:j1, 2] - alt) <= tol)[0]
                arrive = float(t[j0 + close[0]]) if close.size else b
                arrive = max(arrive, prev_end)
                name = "takeoff" if leg_i == 0 else "maneuver"
                if arrive > prev_end:  # a leg at the previous altitude has no move
                    phases.append({"phase": name, "start_s": prev_end, "end_s": arrive,
                                   "from_altitude_m": z_prev_alt, "to_altitude_m": alt})
                prev_end = arrive
                z_prev_alt = alt
            elif phases[-1]["phase"] == "hover":  # consecutive holds at one altitude: one hover
                phases[-1]["end_s"] = b
                prev_end = b
            else:
                phases.append({"phase": "hover", "start_s": prev_end, "end_s": b, "altitude_m": z_prev_alt})
                prev_end = b
        phases.append({"phase": "landing", "start_s": ft["land_cmd_s"], "end_s": ft["touchdown_s"]})
        phases.append({"phase": "ground", "start_s": ft["touchdown_s"], "end_s": win_end})
        out.append({
            "index": k, "start_s": win_start, "end_s": win_end,
            "armed_s": ft["armed_s"], "takeoff_cmd_s": ft["takeoff_cmd_s"],
            "takeoff_cmd_end_s": ft["plan"][0][1], "liftoff_s": lift,
            "land_cmd_s": ft["land_cmd_s"], "touchdown_s": ft["touchdown_s"],
            "land_complete_s": ft["land_complete_s"], "disarmed_s": ft["disarmed_s"],
            "phases": phases,
        })
    out = _round_times(out)
    return {"flights": out, "log_end_s": round(t_end_log, 6),
            "definitions": {
                "takeoff": "liftoff (thrust first exceeds weight) -> first time the true altitude is within "
                           "2% of the climb (at least 0.1 m, at most 0.25 m) of the hover altitude",
                "hover": "end of takeoff -> end of the commanded hold (LAND command / LAND mode)",
                "landing": "LAND command -> touchdown (true altitude reaches 0)",
                "ground": "flight window start (log start or previous DISARMED) -> liftoff, and touchdown -> "
                          "next ARMED or log end",
            }}
