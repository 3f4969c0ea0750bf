"""The shared vocabulary of every stage: channel and phase names, their units and labels.

Imports nothing of logcheck's, so that every stage may use it.  Colours are here too, so that a
phase or a cable has one colour in every figure.
"""

from __future__ import annotations

__all__ = ["CHANNELS", "EXTRA_CHANNELS", "ALL_CHANNELS", "ANALYSED_PHASES", "CHANNEL_UNITS", "CHANNEL_LABELS",
           "CHANNEL_SYMBOLS", "PHASE_COLORS", "SERIES_COLORS"]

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
#: The paper's symbols of the per-channel exponents (Tables 2-4).
CHANNEL_SYMBOLS = {"x": "λ(x)", "y": "λ(y)", "z": "λ(z)", "roll": "λ(φ)", "pitch": "λ(θ)", "yaw": "λ(ψ)"}

#: One colour per phase, in every figure (report timelines and ``segment --plot`` alike).
PHASE_COLORS = {
    "takeoff": "#f4a259",
    "hover": "#5b8e7d",
    "landing": "#bc4b51",
    "maneuver": "#8cb3d9",
    "ground": "#c8c8c8",
}
#: Colours of successive series (cables, exponents) in a figure.
SERIES_COLORS = ("#2357a5", "#c0392b", "#2e8b57", "#8e44ad", "#d68910", "#17a2b8", "#6c757d", "#e83e8c")
