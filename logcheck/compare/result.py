"""The typed result of ``logcheck compare``: :class:`ComparisonResult` and its pieces.

These classes are the ``comparison.json`` schema (``logcheck.compare/1``): each one is
one JSON object, its dataclass fields are the object's keys in the file's order, and the
field docs below say what each key holds.  ``to_dict()`` gives exactly that layout (key
order included, strict JSON values) and ``from_dict()`` rebuilds the typed object from a
loaded file (``ComparisonResult.from_dict(json.load(f))``); a field documented as
*absent when None* is left out of the JSON instead of being written as ``null``.

Free-form leaves stay plain ``dict``s, described where they are made: the analysis
options, the cache counters, the model predictions (:func:`logcheck.compare.model.model_predictions`),
the measured spectra (:func:`logcheck.compare.model.group_spectra`), the pooled cells of
each group (``group_pooled``) and the takeoff displacement statistics.

Units: exponents and their means, CIs and differences in 1/s; percentage changes in %;
displacements in m; times in s; cable densities in g/cm^3.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Optional

from ..errors import LogcheckError
from ._record import Record as _Record
from ._record import absent as _absent
from .result_stats import ChannelStats, FlightRecord, OverallChange, PhaseStats, VsBaseline

__all__ = [
    "COMPARE_SCHEMA", "CellCounts", "ChannelStats", "ComparisonResult", "ComparisonSettings", "FailedLog",
    "FlightRecord", "GroupSummary", "LogStatus", "OverallChange", "PhaseStats", "RunInfo", "RunLog", "VsBaseline",
]

COMPARE_SCHEMA = "logcheck.compare/1"


# ------------------------------------------------------------------------------------------------ settings
@dataclass
class ComparisonSettings(_Record):
    """The statistics' settings (``settings``) and, as text, what the statistics mean.

    Attributes
    ----------
    seed, n_boot, n_perm : int
        Seed of every generator; bootstrap resamples of the CIs; relabellings of the permutation test.
    alpha, ci_level : float
        Significance level; confidence level of the bootstrap CIs.
    test, pct_change : str
        How the tests and the percentage change are defined.
    pct_floor_1_s : float
        A percentage change is undefined when |baseline mean| is at most this (1/s).
    overall : str
        How the overall stability change (``stats[..].overall``) is defined.
    quantity : str
        The per-flight exponent compared (``lambda_s`` or ``lambda_max``).
    estimator_config : str
        Whether the estimator parameters were shared by every log and group or chosen per log.
    per_flight : str
        How a flight's exponent per phase and channel is made from its segments.
    analysis_options : dict or None
        The per-log analysis options (``AnalysisOptions.to_dict()``; free-form).
    """

    seed: int
    n_boot: int
    n_perm: int
    alpha: float
    ci_level: float
    test: str
    pct_change: str
    pct_floor_1_s: float
    overall: str
    quantity: str
    estimator_config: str
    per_flight: str
    analysis_options: Optional[dict[str, Any]]


# ------------------------------------------------------------------------------------------------ groups
@dataclass
class CellCounts(_Record):
    """Per-flight pooled local-stability cells: all, with a lambda_S, significant ones, refused ones (counts)."""

    cells: int
    with_lambda_s: int
    significant: int
    refused: int


@dataclass
class LogStatus(_Record):
    """One log of a group (``groups[i].log_status[j]``).

    Attributes
    ----------
    path, name : str
        The log's path as given and its file name.
    status : str
        ``"ok"`` or ``"failed"``.
    sha256, error : str or None
        The file's SHA-256; the error of a failed analysis.
    n_flights : int
        Flights found in the log.
    cells : CellCounts, absent when None
        Its cell counts (not for a failed log).
    analysis_warnings : list of str, absent when None
        The analysis' warnings, at most 50 of 300 characters (not for a failed log).
    note : str, absent when None
        Why a log without a flight gives nothing.
    """

    path: str
    name: str
    status: str
    sha256: Optional[str]
    error: Optional[str]
    n_flights: int
    cells: Optional[CellCounts] = _absent()
    analysis_warnings: Optional[list[str]] = _absent()
    note: Optional[str] = _absent()

    _nested: ClassVar[dict[str, Any]] = {"cells": CellCounts}


@dataclass
class GroupSummary(_Record):
    """One cable group (``groups[i]``): its description, logs, flights and cell counts.

    Attributes
    ----------
    label : str
        The cable label (user-given).
    density_g_cm3 : float or None
        Cable density (g/cm^3); None when unknown.
    density_source : str or None
        Where the density came from (manifest, label, truth sidecar, analysis).
    length_m, cross_section_m2 : float or None
        Cable length (m) and cross-section (m^2) when the manifest gives them.
    logs, notes : list of str
        The group's log paths; the manifest's notes.
    baseline : bool
        This group is the baseline.
    n_logs, n_logs_ok, n_flights : int
        Logs, logs analysed without failure, flights found.
    flights : list of str
        Flight ids (``<log name>#<flight>``).
    log_status : list of LogStatus
        One per log, in the group's order.
    cells : CellCounts
        Summed over the group's logs.
    """

    label: str
    density_g_cm3: Optional[float]
    density_source: Optional[str]
    length_m: Optional[float]
    cross_section_m2: Optional[float]
    logs: list[str]
    notes: list[str]
    baseline: bool
    n_logs: int
    n_logs_ok: int
    n_flights: int
    flights: list[str]
    log_status: list[LogStatus] = field(repr=False)
    cells: CellCounts

    _nested: ClassVar[dict[str, Any]] = {"log_status": ("list", LogStatus), "cells": CellCounts}


@dataclass
class FailedLog(_Record):
    """A log whose analysis failed (``failed[i]``): its group label, path, file name and error message."""

    group: str
    path: str
    name: str
    error: str


# ------------------------------------------------------------------------------------------------ run
@dataclass
class RunLog(_Record):
    """One analysis task of the run (``run.logs[i]``): log path, group, ``analysed``/``cached``/``failed``, seconds."""

    path: str
    group: str
    status: str
    seconds: float


@dataclass
class RunInfo(_Record):
    """How the comparison ran (``run``; run-specific, not part of the result's numbers).

    Attributes
    ----------
    jobs : int or None
        Requested worker processes.
    scheduler : str or None
        Dask scheduler address or class name.
    analyser : str
        ``module:function`` of the per-log analysis.
    code_fingerprint : str
        First 16 hex digits of :func:`logcheck.cache.code_fingerprint`.
    analysed, cached, failed : int
        Logs analysed, taken from the cache, failed.
    analysis_seconds, elapsed_s : float
        Summed analysis time of the logs (s); wall time of the comparison's analyses (s).
    cache : dict
        The result cache's counters (free-form; ``{"enabled": False}`` without a cache).
    logs : list of RunLog
        One per analysis task.
    """

    jobs: Optional[int]
    scheduler: Optional[str]
    analyser: str
    code_fingerprint: str
    analysed: int
    cached: int
    failed: int
    analysis_seconds: float
    elapsed_s: float
    cache: dict[str, Any]
    logs: list[RunLog] = field(repr=False)

    _nested: ClassVar[dict[str, Any]] = {"logs": ("list", RunLog)}


# ------------------------------------------------------------------------------------------------ the result
@dataclass(repr=False)
class ComparisonResult(_Record):
    """A finished comparison; ``to_dict()`` is the ``comparison.json`` content (strict JSON).

    Attributes
    ----------
    schema : str
        ``logcheck.compare/1``.
    versions : dict of str to str or None
        Versions of logcheck, Python and the main libraries (run-specific).
    baseline : str
        The baseline cable's label.
    phases, channels : list of str
        The phases and channels compared, in order.
    settings : ComparisonSettings
    groups : list of GroupSummary
        One per cable, in the given order.
    failed : list of FailedLog
    stats : dict of str to dict of str to PhaseStats
        ``stats[label][phase]``: the per-flight exponents' statistics.
    displacement : dict
        ``displacement[label][key]`` with key ``takeoff_max_abs_x_m`` / ``takeoff_max_abs_y_m``:
        ``n``, ``mean``, ``ci_low``, ``ci_high`` (m) and, not for the baseline, ``pct_change``,
        ``arrow``, ``p_value``, ``note``, ``significant`` (free-form).
    model : dict
        The tethered model's predictions (:func:`logcheck.compare.model.model_predictions`; free-form).
    flights : list of FlightRecord
    warnings : list of str
    group_pooled : dict, absent when None
        ``{label: {phase: {channel: cell}}}``: every segment of a group pooled (free-form cells;
        empty when the parameters were not shared).  Absent from :func:`summarize`'s dict.
    spectrum : dict, absent when None
        The measured and modelled spectra per group (:func:`logcheck.compare.model.group_spectra`; free-form).
    run : RunInfo, absent when None
        How the comparison ran (run-specific).
    outcomes : list of TaskOutcome
        The per-log analysis outcomes (in memory only: not part of the JSON).
    """

    schema: str
    versions: dict[str, Optional[str]]
    baseline: str
    phases: list[str]
    channels: list[str]
    settings: ComparisonSettings
    groups: list[GroupSummary]
    failed: list[FailedLog]
    stats: dict[str, dict[str, PhaseStats]]
    displacement: dict[str, dict[str, dict[str, Any]]]
    model: dict[str, Any]
    flights: list[FlightRecord]
    warnings: list[str]
    group_pooled: Optional[dict[str, Any]] = _absent()
    spectrum: Optional[dict[str, Any]] = _absent()
    run: Optional[RunInfo] = _absent()
    outcomes: list = field(default_factory=list, compare=False, metadata={"json": False})

    _nested: ClassVar[dict[str, Any]] = {
        "settings": ComparisonSettings, "groups": ("list", GroupSummary), "failed": ("list", FailedLog),
        "stats": ("dict", ("dict", PhaseStats)), "flights": ("list", FlightRecord), "run": RunInfo,
    }

    @classmethod
    def from_dict(cls, d: dict) -> "ComparisonResult":
        """The typed result of a loaded ``comparison.json``; ``LogcheckError`` on another schema."""
        schema = d.get("schema") if isinstance(d, dict) else None
        if schema != COMPARE_SCHEMA:
            raise LogcheckError(f"comparison.json: schema {str(schema)[:80]!r} is not {COMPARE_SCHEMA}")
        return super().from_dict(d)

    def group(self, label: str) -> GroupSummary:
        """The group labelled ``label`` (``KeyError`` when there is none)."""
        for g in self.groups:
            if g.label == label:
                return g
        raise KeyError(label)

    def __repr__(self) -> str:
        from .._textsafe import escape_control

        body = "\n".join(f"  {k:16s}{escape_control(v)[:150]}" for k, v in _summary_lines(self))
        return f"<ComparisonResult {self.schema}>\n{body}"

    def _repr_html_(self) -> str:
        """A notebook summary: the key facts and, per group and phase, the overall change and its p-value."""
        return _html_summary(self)

    def overall(self, label: str, phase: str) -> Optional[OverallChange]:
        """The overall change of group ``label`` in ``phase`` against the baseline (None for the baseline)."""
        rec = (self.stats.get(label) or {}).get(phase)
        return None if rec is None else rec.overall


_MAX_REPR_GROUPS = 6


def _density(g: GroupSummary) -> str:
    return "density unknown" if g.density_g_cm3 is None else f"{g.density_g_cm3:g} g/cm^3"


def _p(v: Optional[float]) -> str:
    return "n/a" if v is None else "<0.001" if v < 0.001 else f"{v:.3f}"


def _headline(ov: Optional[OverallChange]) -> str:
    """The report's headline of one group x phase: overall change (Σ|%|), direction and permutation p."""
    if ov is None or ov.overall_change_pct is None:
        return "no estimate"
    return f"{ov.overall_change_pct:.2f}% ({ov.direction or 'n/a'}), p = {_p(ov.p_value)}"


def _summary_lines(res: ComparisonResult) -> list[tuple[str, str]]:
    """``(key, text)`` lines of the repr: the comparison's facts and, for the first groups, the overall change."""
    shown = res.groups[:_MAX_REPR_GROUPS]
    more = len(res.groups) - len(shown)
    groups = "; ".join(f"{g.label} ({_density(g)}, {g.n_logs_ok}/{g.n_logs} logs, {g.n_flights} flights)"
                       for g in shown) + (f"; +{more} more" if more > 0 else "")
    lines = [("baseline", res.baseline), ("groups", groups), ("phases", ", ".join(res.phases)),
             ("channels", ", ".join(res.channels)), ("quantity", res.settings.quantity),
             ("failed logs", str(len(res.failed))), ("warnings", str(len(res.warnings)))]
    others = [g.label for g in res.groups if g.label != res.baseline]
    for i, lab in enumerate(others[:3]):
        parts = []
        for ph in res.phases:
            ov = res.overall(lab, ph)
            v = None if ov is None else ov.overall_change_pct
            parts.append(f"{ph} " + ("n/a" if v is None else f"{v:.1f}% (p {_p(ov.p_value)})"))
        lines.append(("overall change" if i == 0 else "", f"{lab}: " + ", ".join(parts)))
    if len(others) > 3:
        lines.append(("", f"+{len(others) - 3} more groups"))
    return lines


def _html_summary(res: ComparisonResult) -> str:
    """The notebook summary: the repr's facts and a table of the groups with the headline per phase.

    Every value is escaped (labels and file-derived text, and numbers too: a loaded file's may be anything).
    """
    from html import escape as _escape

    def escape(v) -> str:
        return _escape(str(v))

    facts = [("schema", res.schema)] + [kv for kv in _summary_lines(res) if kv[0] not in ("overall change", "")]
    rows = "".join(f"<tr><th style='text-align:left'>{escape(k)}</th><td>{escape(v[:300])}</td></tr>"
                   for k, v in facts if k != "groups")
    head = "".join(f"<th>{escape(ph)}</th>" for ph in res.phases)
    body = ""
    for g in res.groups:
        cells = "".join("<td>baseline</td>" if g.label == res.baseline
                        else f"<td>{escape(_headline(res.overall(g.label, ph)))}</td>" for ph in res.phases)
        body += (f"<tr><th style='text-align:left'>{escape(g.label)}</th><td>{escape(_density(g))}</td>"
                 f"<td style='text-align:right'>{escape(g.n_logs_ok)}/{escape(g.n_logs)}</td>"
                 f"<td style='text-align:right'>{escape(g.n_flights)}</td>{cells}</tr>")
    table = (f"<p>overall stability change against {escape(res.baseline)} (sum of |% change| of the per-flight "
             f"{escape(res.settings.quantity)} over the channels; permutation-test p)</p>"
             f"<table><tr><th>group</th><th>density</th><th>logs ok</th><th>flights</th>{head}</tr>{body}</table>")
    return f"<div><strong>ComparisonResult</strong><table>{rows}</table>{table}</div>"
