"""Batch comparison of cable types over groups of flights (``logcheck compare``).

>>> from logcheck.compare import read_manifest, compare_groups
>>> groups, baseline = read_manifest("flights.csv")            # doctest: +SKIP
>>> res = compare_groups(groups, baseline, jobs=2)              # doctest: +SKIP
>>> res.stats["PVC"]["takeoff"].overall.overall_change_pct    # doctest: +SKIP
>>> res.to_dict()["stats"]["PVC"]["takeoff"]["overall"]         # doctest: +SKIP

Modules: :mod:`.inputs` (manifest and ``--group`` parsing), :mod:`.runner`
(cache, processes, Dask), :mod:`.stats` (the statistical primitives),
:mod:`.group_stats` (the per group x phase statistics), :mod:`.model` (the
model's predictions and spectra per cable), :mod:`.group_cache` (cache entries
of the cross-log work), :mod:`.core` (putting it together), :mod:`.result` and
:mod:`.result_stats` (the typed result: the ``comparison.json`` schema).
"""

from __future__ import annotations

from .core import compare_groups, summarize
from .model import model_predictions
from .result import (COMPARE_SCHEMA, CellCounts, ChannelStats, ComparisonResult, ComparisonSettings, FailedLog,
                     FlightRecord, GroupSummary, LogStatus, OverallChange, PhaseStats, RunInfo, RunLog, VsBaseline)
from .inputs import Group, LogEntry, groups_from_specs, read_manifest, truth_density
from .runner import DEFAULT_ANALYZER, Task, TaskOutcome, run_tasks

__all__ = [
    "COMPARE_SCHEMA", "CellCounts", "ChannelStats", "ComparisonResult", "ComparisonSettings", "DEFAULT_ANALYZER",
    "FailedLog", "FlightRecord", "Group", "GroupSummary", "LogEntry", "LogStatus", "OverallChange", "PhaseStats",
    "RunInfo", "RunLog", "Task", "TaskOutcome", "VsBaseline", "compare_groups", "groups_from_specs",
    "model_predictions", "read_manifest", "run_tasks", "summarize", "truth_density",
]
