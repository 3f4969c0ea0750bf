"""The mission's state machine of the closed-loop simulator: arming, take-off, legs, landing, disarming.

:class:`Sequencer` is stepped once per controller period by
:func:`logcheck.sim.run.simulate`.  It decides whether the motors are armed
and the controller active, gives the position and vertical reference, and
keeps the log's events, mode changes and AUTO commands and the per-flight
ground truth (times of arming, take-off, lift-off, touchdown, ...).

The states of one flight, in order: ``ground`` (disarmed), ``armed`` (motors
at idle), ``fly`` (the planned legs), ``land`` (descending), ``touchdown``
(on the ground, waiting for the land detector), ``landed`` (waiting to
disarm), then ``ground`` again for the next flight or the end of the log.
"""

from __future__ import annotations

import math

from .mission import Mission, vertical_profile

__all__ = ["Sequencer", "LAND_MAYBE_S", "LAND_COMPLETE_S"]

#: ArduCopter 3.2 land detector: "maybe" after 0.2 s, complete after 1 s on the ground at minimum throttle.
LAND_MAYBE_S = 0.2
LAND_COMPLETE_S = 1.0

#: MAVLink command ids of the AUTO mission items written to the log.
_CMD_WAYPOINT, _CMD_LAND, _CMD_TAKEOFF = 16, 21, 22


class Sequencer:
    """The mission's state machine, stepped once per controller period.

    Parameters
    ----------
    mission : Mission
        The mission flown.
    px, py : float
        Hover position in the model's ground frame (m).
    heading : float
        Yaw reference in the model's convention (rad, ``psi = -yaw``).

    Attributes
    ----------
    state : str
        Current state (see the module docstring).
    armed, active : bool
        Motors armed; controller active (flying or landing).
    ft : dict or None
        Ground truth of the current flight, ``None`` before the first arming.
    events, modes, cmds : list of tuple
        Log events ``(t, name)``, mode changes ``(t, mode)`` and AUTO
        commands ``(t, id, param1, altitude)``.
    flights_truth : list of dict
        Ground truth of every completed flight.
    t_end_log : float or None
        Time the log ends, known once the last flight has disarmed.
    t_next : float
        No transition is due before this time: the simulator calls
        :meth:`advance` only from then on.
    """

    def __init__(self, mission: Mission, px: float, py: float, heading: float):
        self.mission = mission
        self.px, self.py, self.heading = px, py, heading
        self.auto = mission.mode == "auto"
        self.state = "ground"
        self.t_state = 0.0
        self.next_arm = mission.ground_before_s
        self.flight_idx = 0
        self.plan = []          # list of (t0, t1, kind, f, leg)
        self.cur = None
        self.armed = False
        self.active = False
        self.ft = None
        self.t_end_log = None
        self.events, self.cmds, self.flights_truth = [], [], []
        self.modes = [(0.0, "STABILIZE" if self.auto else "LOITER")]
        self.t_next = self._due()

    def advance(self, t: float) -> bool:
        """Take the transition due at time ``t``, if any; return True once the log has ended."""
        state = self.state
        if state == "ground" and self.flight_idx < self.mission.flights and t >= self.next_arm:
            self._arm(t)
        elif state == "armed" and t >= self.t_state + self.mission.arm_to_takeoff_s:
            self._take_off(t)
        elif state == "fly" and t >= self.plan[-1][1]:
            self._start_landing(t)
        elif state == "touchdown":
            self._detect_landing(t)
        elif state == "landed" and t >= self.t_state + self.mission.disarm_delay_s:
            self._disarm(t)
        self.t_next = self._due()
        return self.t_end_log is not None and t >= self.t_end_log

    def _due(self) -> float:
        """The earliest time the current state's transition (or the end of the log) can be due."""
        state, mission = self.state, self.mission
        if state == "ground":
            if self.flight_idx < mission.flights:
                return self.next_arm
            return self.t_end_log
        if state == "armed":
            return self.t_state + mission.arm_to_takeoff_s
        if state == "fly":
            return self.plan[-1][1]
        if state == "touchdown":
            return self.ft["touchdown_s"] + (LAND_COMPLETE_S if "maybe" in self.ft else LAND_MAYBE_S)
        if state == "landed":
            return self.t_state + mission.disarm_delay_s
        return math.inf  # "land": ended by the ground contact

    def _arm(self, t):
        self.armed = True
        self.events.append((t, "ARMED"))
        self.ft = {"index": self.flight_idx, "start_s": self.t_state, "armed_s": t, "phases": [], "legs": []}
        self.state, self.t_state = "armed", t

    def _take_off(self, t):
        mission = self.mission
        if self.auto:
            self.modes.append((t, "AUTO"))
        self.events.append((t, "NOT_LANDED"))
        self.plan = self._plan_legs(t)
        self.ft["takeoff_cmd_s"] = t
        self.ft["plan"] = [(a, b, kind, k) for a, b, kind, _, k in self.plan]
        self.cur = 0
        if self.auto:
            self.cmds.append((t, _CMD_TAKEOFF, 0.0, mission.hover[0].altitude_m))
        self.active = True
        self.state, self.t_state = "fly", t

    def _plan_legs(self, t0):
        """Timeline from ``t0``: a vertical move to each hover leg's altitude, then its hold."""
        mission = self.mission
        plan = []
        z = 0.0
        for k, leg in enumerate(mission.hover):
            rate = mission.climb_rate_m_s if leg.altitude_m >= z else mission.descent_rate_m_s
            T, f = vertical_profile(z, leg.altitude_m, rate, mission.vertical_accel_m_s2)
            plan.append((t0, t0 + T, "move", f, k))
            plan.append((t0 + T, t0 + T + leg.duration_s, "hold", None, k))
            t0 += T + leg.duration_s
            z = leg.altitude_m
        return plan

    def _start_landing(self, t):
        self.state, self.t_state = "land", t
        if self.auto:
            self.cmds.append((t, _CMD_LAND, 0.0, 0.0))
        else:
            self.modes.append((t, "LAND"))
        self.ft["land_cmd_s"] = t

    def _detect_landing(self, t):
        ft = self.ft
        if "maybe" not in ft and t >= ft["touchdown_s"] + LAND_MAYBE_S:
            ft["maybe"] = t
            self.events.append((t, "LAND_COMPLETE_MAYBE"))
        if t >= ft["touchdown_s"] + LAND_COMPLETE_S:
            self.events.append((t, "LAND_COMPLETE"))
            ft["land_complete_s"] = t
            self.active = False
            self.state, self.t_state = "landed", t

    def _disarm(self, t):
        mission = self.mission
        self.armed = False
        self.events.append((t, "DISARMED"))
        self.ft["disarmed_s"] = t
        self.flights_truth.append(self.ft)
        self.flight_idx += 1
        self.state, self.t_state = "ground", t
        self.next_arm = t + mission.ground_after_s
        more = self.flight_idx < mission.flights
        if mission.mode == "loiter" and more:
            self.modes.append((self.next_arm - 0.5 * mission.ground_after_s, "LOITER"))
        elif mission.mode == "auto" and more:
            self.modes.append((self.next_arm - 0.5 * mission.ground_after_s, "STABILIZE"))
        if not more:
            self.t_end_log = t + mission.ground_after_s

    def reference(self, t: float) -> dict:
        """The controller's reference at time ``t``: position, velocity, yaw; ``z = None`` while landing."""
        ref = {"x": self.px, "y": self.py, "vx": 0.0, "vy": 0.0, "psi": self.heading, "z": 0.0, "vz": 0.0}
        state = self.state
        if state == "fly":
            plan = self.plan
            while self.cur < len(plan) - 1 and t >= plan[self.cur][1]:
                self._next_leg(t)
            t0, t1, kind, f, k = plan[self.cur]
            if kind == "move":
                ref["z"], ref["vz"] = f(t - t0)
            else:
                ref["z"] = self.mission.hover[k].altitude_m
        elif state in ("land", "touchdown", "landed"):
            mission = self.mission
            ramp = min((t - self.ft["land_cmd_s"]) * mission.vertical_accel_m_s2, mission.descent_rate_m_s)
            ref["z"] = None
            ref["vz"] = -ramp
        return ref

    def _next_leg(self, t):
        """Move on to the plan's next entry at ``t``; log AUTO's WAYPOINT item if a leg begins."""
        self.cur += 1
        kind, k = self.plan[self.cur][2], self.plan[self.cur][4]
        # AUTO: TAKEOFF, then one WAYPOINT (Prm1 = hold time) per hover leg, started when
        # the take-off completes (leg 0) or when the move to the leg begins
        if self.auto and (kind == "move" or k == 0):
            leg = self.mission.hover[k]
            self.cmds.append((t, _CMD_WAYPOINT, leg.duration_s, leg.altitude_m))

    def lift_off(self, t: float) -> None:
        """The aircraft left the ground at ``t`` (the first time per flight is its lift-off)."""
        if self.ft is not None and "liftoff_s" not in self.ft:
            self.ft["liftoff_s"] = t

    def ground_contact(self, t: float, t_contact: float) -> None:
        """The aircraft hit the ground during the step from ``t``, at ``t_contact``."""
        if self.state == "land" and self.ft is not None:
            self.ft["touchdown_s"] = t_contact
            self.state, self.t_state = "touchdown", t
            self.t_next = self._due()
        elif self.ft is not None:
            self.ft.setdefault("ground_contacts_s", []).append(t_contact)
