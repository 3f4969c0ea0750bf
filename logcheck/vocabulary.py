"""The shared vocabulary of every stage: channel and phase names, their units and labels.

Imports nothing of logcheck's, so that every stage may use it.
"""

from __future__ import annotations

__all__ = ["CHANNELS", "EXTRA_CHANNELS", "ALL_CHANNELS", "ANALYSED_PHASES", "CHANNEL_UNITS", "CHANNEL_LABELS"]

#: The paper's six channels, analysed in every phase, in report order.
CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")
#: Further channels of the logged state: velocities (north, east, up) and body rates.
EXTRA_CHANNELS = ("vx", "vy", "vz", "p", "q", "r")
ALL_CHANNELS = CHANNELS + EXTRA_CHANNELS
#: Phases that get exponents (the paper's three stages).
ANALYSED_PHASES = ("takeoff", "hover", "landing")

CHANNEL_UNITS = {"x": "m", "y": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad",
                 "vx": "m/s", "vy": "m/s", "vz": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s"}
CHANNEL_LABELS = {"x": "x (north)", "y": "y (east)", "z": "z (up)", "roll": "roll", "pitch": "pitch", "yaw": "yaw",
                  "vx": "v north", "vy": "v east", "vz": "v up", "p": "roll rate p", "q": "pitch rate q",
                  "r": "yaw rate r"}
