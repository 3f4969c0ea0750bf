"""Flight and phase segmentation: every flight in a log, and its takeoff, hover, landing and maneuvers.

The method, its parameters and its validation are described in
:mod:`logcheck.phases.segment` and ``docs/phases.md``.  Modules:
``params`` (thresholds and their ranges), ``types`` (results), ``signals``
(filters), ``inputs`` (what is read from the :class:`~logcheck.flight.Flight`;
the autopilot's own evidence is decoded by :mod:`logcheck.logs.events`),
``auto`` (chunks, armed stretches, flights), ``labels`` (per-sample phases),
``evidence`` (phases with what set their boundaries, modes, hover episodes),
``override`` (manual timelines), ``plot`` (table and figure).
"""

from __future__ import annotations

from .override import Override, OverrideFlight, load_override, override_from_dict
from .params import SegmentParams
from .plot import PHASE_COLOURS, format_table, plot_segmentation
from .segment import segment
from .signals import _despike, _savgol
from .types import ENDINGS, PHASE_KINDS, FlightSegment, Phase, Segmentation

__all__ = [
    "PHASE_KINDS",
    "ENDINGS",
    "SegmentParams",
    "Phase",
    "FlightSegment",
    "Segmentation",
    "Override",
    "OverrideFlight",
    "segment",
    "load_override",
    "override_from_dict",
    "format_table",
    "plot_segmentation",
    "PHASE_COLOURS",
]
