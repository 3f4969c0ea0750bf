"""The analysis result, typed: :class:`AnalysisResult` holds :class:`FlightResult` s, which hold
:class:`PhaseResult` s, which hold one :class:`ChannelResult` per channel (and the model's
:class:`ModelPrediction` with a :class:`ChannelComparison` per channel).

Every class's ``to_dict()`` is its part of ``results.json`` (schema :data:`SCHEMA`, the keys in
the order of the fields) and ``from_dict()`` reads it back: ``AnalysisResult.from_dict(d).to_dict()
== d`` for every results.json logcheck writes (tested on the committed report and on the real
logs).  The bounds on what a result keeps are here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import LogcheckError


SCHEMA = "logcheck.analysis/2"


#: Points kept in the JSON for displacement and timeline curves.
MAX_CURVE_POINTS = 500


MAX_TIMELINE_POINTS = 1500


#: Model exponents smaller than this (1/s) in magnitude are treated as zero in the comparison.
MODEL_ZERO = 1e-6


#: Bound on log messages shown in the report.
MAX_LOG_MESSAGES = 300


MAX_MESSAGE_CHARS = 300
#: Bound on the log parameters kept in results.json (ArduCopter 4.x has about 1,200).
MAX_LOG_PARAMETERS = 5000


#: The per-phase channel fields that belong to the channel itself (the estimate's values of these
#: are copied into them); the estimate's other fields follow them in ``results.json``.
_CHANNEL_CORE = ("lambda_max", "ci_low", "ci_high", "surrogate_p", "reason", "n", "dt")


@dataclass(repr=False)
class ChannelResult:
    """One channel in one phase: the per-phase linear-region estimate and the phase's own local-stability cell.

    Attributes
    ----------
    unit : str
        The channel's unit (``m`` or ``rad``; velocities ``m/s``, body rates ``rad/s``).
    lambda_max, ci_low, ci_high : float or None
        Largest exponent of the phase's series and its interval (1/s); None with ``reason``.
    surrogate_p : float or None
        Surrogate p-value of ``lambda_max``.
    reason : str or None
        Why there is no ``lambda_max`` (None when there is one).
    preprocessing : str or None
        How the phase's series was prepared (``demean``, ``detrend``, ``diff``); None for a
        channel the per-phase estimate does not cover (it then has only ``local``).
    n_raw, hold_removed : int or None
        Samples in the phase, and sample-and-hold repeats removed.
    dt : float or None
        Sampling interval of the series (s).
    n : int or None
        Samples the estimate used.
    seed : int or None
        The estimate's seed (:func:`~logcheck.analysis.tasks.task_seed`); None when no estimate ran.
    estimate : LyapunovEstimate or None
        The estimator's whole result (its other fields and divergence curve go into ``results.json``).
    local : dict or None
        The phase's pooled local-stability cell (``lambda_s``, ``lambda_s_ci``, ...), with the
        fields that would clash renamed (``lambda_s_p``, ``lambda_s_q``, ``local_divergence_curve``;
        ``docs/analysis.md``).
    """

    unit: str
    lambda_max: float | None = None
    ci_low: float | None = None
    ci_high: float | None = None
    surrogate_p: float | None = None
    reason: str | None = None
    preprocessing: str | None = None
    n_raw: int | None = None
    hold_removed: int | None = None
    dt: float | None = None
    n: int | None = None
    seed: int | None = None
    estimate: Any = None
    local: dict[str, Any] | None = None

    def set_estimate(self, est) -> None:
        """Take in the estimator's result (a :class:`~logcheck.lyapunov.LyapunovEstimate`)."""
        self.estimate = est
        d = est.to_dict(curves=False, versions=False)
        self.lambda_max, self.ci_low, self.ci_high = d["lambda_max"], d["ci_low"], d["ci_high"]
        self.surrogate_p, self.reason, self.n = d["surrogate_p"], d["reason"], d["n"]
        if d["dt"] is not None:
            self.dt = d["dt"]

    def __repr__(self) -> str:
        val = "no value" if self.lambda_max is None else f"{self.lambda_max:.4g} 1/s"
        ls = (self.local or {}).get("lambda_s")
        loc = "" if ls is None else f", lambda_S {ls:.4g} 1/s"
        why = f" ({self.reason[:80]})" if self.lambda_max is None and self.reason else ""
        return f"<ChannelResult lambda_max {val}{why}{loc}>"

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"lambda_max": self.lambda_max, "ci_low": self.ci_low, "ci_high": self.ci_high,
                             "surrogate_p": self.surrogate_p}
        if self.preprocessing is not None:
            d.update(reason=self.reason, preprocessing=self.preprocessing, n_raw=self.n_raw,
                     hold_removed=self.hold_removed, dt=self.dt, n=self.n, unit=self.unit)
            if self.seed is not None:
                d["seed"] = self.seed
        else:
            d.update(unit=self.unit, reason=self.reason)
        est = self.estimate
        if est is not None:
            for k, v in est.to_dict(curves=False, versions=False).items():
                if k not in _CHANNEL_CORE:
                    d[k] = v
            d["divergence_curve"] = {"t_s": [float(a) for a in est.times],
                                     "mean_log_distance": [float(a) for a in est.divergence]}
        d.update(self.local or {})
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ChannelResult":
        from dataclasses import fields

        from ..lyapunov.result import LyapunovEstimate

        est = None
        if "lambda_per_sample" in d:  # the estimator's fields are present
            curve = d.get("divergence_curve") or {}
            est = LyapunovEstimate.from_dict(d, times=curve.get("t_s"), divergence=curve.get("mean_log_distance"))
        own = {"unit", "preprocessing", "n_raw", "hold_removed", "seed", "divergence_curve", *_CHANNEL_CORE}
        if est is not None:
            own |= {f.name for f in fields(LyapunovEstimate)}
        local = {k: v for k, v in d.items() if k not in own}
        return cls(unit=d.get("unit"), lambda_max=d.get("lambda_max"), ci_low=d.get("ci_low"), ci_high=d.get("ci_high"),
                   surrogate_p=d.get("surrogate_p"), reason=d.get("reason"), preprocessing=d.get("preprocessing"),
                   n_raw=d.get("n_raw"), hold_removed=d.get("hold_removed"), dt=d.get("dt"), n=d.get("n"),
                   seed=d.get("seed"), estimate=est, local=local or None)


@dataclass
class ChannelComparison:
    """A phase's measured exponent of one channel against the model's (1/s)."""

    flight: float | None
    ci_low: float | None
    ci_high: float | None
    surrogate_p: float | None
    model: float | None
    difference: float | None = None
    ratio: float | None = None
    #: The model value lies in the measured interval (None when either is missing).
    model_in_ci: bool | None = None
    same_sign: bool | None = None
    #: Why nothing is compared (no estimate, no model value).
    reason: str | None = None
    #: e.g. the model value is numerically zero, so no ratio or sign.
    note: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The fields in order; ``reason`` and ``note`` only when they say something."""
        return {k: v for k, v in ((k, getattr(self, k)) for k in self.__dataclass_fields__)
                if v is not None or k not in ("reason", "note")}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ChannelComparison":
        return cls(**{k: d.get(k) for k in cls.__dataclass_fields__})


@dataclass
class ModelPrediction:
    """The model's exponents for one phase at the log's cable density (1/s per channel)."""

    density_g_cm3: float | None
    per_channel: dict[str, float]
    spectrum: list[float] | None

    def to_dict(self) -> dict[str, Any]:
        return {"density_g_cm3": self.density_g_cm3, "per_channel": self.per_channel, "spectrum": self.spectrum}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ModelPrediction":
        return cls(d.get("density_g_cm3"), d.get("per_channel") or {}, d.get("spectrum"))


@dataclass(repr=False)
class PhaseResult:
    """One phase of one flight (times in s since boot, altitudes in m above home).

    ``channels``, ``displacement_stats`` are present for the analysed phases (takeoff,
    hover, landing) only; ``model`` and ``comparison`` when the model was computed.
    """

    phase: str
    index: int
    start_s: float
    end_s: float
    duration_s: float
    alt_min_m: float | None = None
    alt_max_m: float | None = None
    mean_climb_m_s: float | None = None
    #: Horizontal displacement in the phase (m): ranges, RMS and largest distance from the takeoff point.
    displacement_stats: dict[str, float] | None = None
    channels: dict[str, ChannelResult] | None = None
    model: ModelPrediction | None = None
    comparison: dict[str, ChannelComparison] | None = None

    @property
    def analysed(self) -> bool:
        """True for a phase whose channels were estimated."""
        return self.channels is not None

    def __repr__(self) -> str:
        n = sum(c.lambda_max is not None for c in (self.channels or {}).values())
        what = f", {n}/{len(self.channels)} channels with lambda_max" if self.channels is not None else ""
        return f"<PhaseResult {self.phase} #{self.index} {self.start_s:.1f}-{self.end_s:.1f} s{what}>"

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"phase": self.phase, "index": self.index, "start_s": self.start_s, "end_s": self.end_s,
                             "duration_s": self.duration_s, "alt_min_m": self.alt_min_m, "alt_max_m": self.alt_max_m,
                             "mean_climb_m_s": self.mean_climb_m_s}
        if self.channels is not None:
            d["displacement_stats"] = self.displacement_stats
            d["channels"] = {ch: c.to_dict() for ch, c in self.channels.items()}
        if self.model is not None:
            d["model"] = self.model.to_dict()
        if self.comparison is not None:
            d["comparison"] = {ch: c.to_dict() for ch, c in self.comparison.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "PhaseResult":
        chans = d.get("channels")
        comp = d.get("comparison")
        return cls(phase=d["phase"], index=d["index"], start_s=d["start_s"], end_s=d["end_s"],
                   duration_s=d["duration_s"], alt_min_m=d.get("alt_min_m"), alt_max_m=d.get("alt_max_m"),
                   mean_climb_m_s=d.get("mean_climb_m_s"), displacement_stats=d.get("displacement_stats"),
                   channels=None if chans is None else {ch: ChannelResult.from_dict(c) for ch, c in chans.items()},
                   model=None if d.get("model") is None else ModelPrediction.from_dict(d["model"]),
                   comparison=None if comp is None else {ch: ChannelComparison.from_dict(c) for ch, c in comp.items()})


@dataclass(repr=False)
class FlightResult:
    """One flight, liftoff to touchdown (s since boot), its phases and its pooled cells.

    ``displacement`` / ``takeoff_displacement``: the horizontal track from the takeoff
    point (``t_s``, ``x_m``, ``y_m`` decimated; ranges and RMS in m; a ``reason`` when
    there is none).  ``pooled``: ``{phase: {channel: cell}}`` over this flight's phases
    (None for a flight without an analysed phase).
    """

    index: int
    start_s: float
    end_s: float
    duration_s: float
    ended: str
    origin_s: float
    displacement: dict[str, Any]
    takeoff_displacement: dict[str, Any]
    phases: list[PhaseResult] = field(default_factory=list)
    pooled: dict[str, dict[str, dict]] | None = None

    def __repr__(self) -> str:
        names = ", ".join(p.phase for p in self.phases)
        return f"<FlightResult {self.index}: {self.start_s:.1f}-{self.end_s:.1f} s, ended {self.ended}; {names}>"

    def to_dict(self) -> dict[str, Any]:
        d = {"index": self.index, "start_s": self.start_s, "end_s": self.end_s, "duration_s": self.duration_s,
             "ended": self.ended, "origin_s": self.origin_s, "displacement": self.displacement,
             "takeoff_displacement": self.takeoff_displacement, "phases": [p.to_dict() for p in self.phases]}
        if self.pooled is not None:
            d["pooled"] = self.pooled
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "FlightResult":
        return cls(index=d["index"], start_s=d["start_s"], end_s=d["end_s"], duration_s=d["duration_s"],
                   ended=d["ended"], origin_s=d["origin_s"], displacement=d["displacement"],
                   takeoff_displacement=d["takeoff_displacement"],
                   phases=[PhaseResult.from_dict(p) for p in d.get("phases") or []], pooled=d.get("pooled"))


@dataclass
class Summary:
    """The log at a glance: what it is, how many flights, the cable, every warning, the cell counts."""

    vehicle: str | None
    firmware: str | None
    frame: str | None
    format: str | None
    duration_s: float | None
    n_flights: int
    position_source: str | None
    #: ``density_g_cm3``, its ``source`` (cli, toml, truth, default) and ``detail``.
    cable: dict[str, Any]
    warnings: list[str]
    #: Counts of the log's pooled cells (:func:`~logcheck.analysis.local._cell_summary`).
    cells: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Summary":
        return cls(**{k: d.get(k) for k in cls.__dataclass_fields__})


@dataclass(repr=False)
class AnalysisResult:
    """The analysis of one log; :meth:`to_dict` is ``results.json`` (schema ``logcheck.analysis/2``).

    Attributes
    ----------
    schema, generator : str
        ``logcheck.analysis/2`` and ``logcheck <version>``.
    versions : dict
        Versions of Python and of every library that enters the numbers.
    input : dict
        The log: ``path``, ``name``, ``sha256``, ``size_bytes``, ``format``.
    summary : Summary
    options : dict
        :meth:`AnalysisOptions.to_dict` (input files by SHA-256).
    parameters : dict
        Every parameter used: ``segmentation``, ``lyapunov``, ``preprocessing`` (with
        ``preprocessing_why``), ``local_stability``, ``model``.
    flights : list of FlightResult
    pooled : dict
        ``{phase: {channel: cell}}``: the log's pooled local-stability cells (λ_S, λ_L, ...;
        the cell's fields are listed in ``docs/analysis.md``).
    spectrum : dict
        The measured against the closed-loop model's spectrum (``analyze --spectrum``).
    estimator_config : dict
        ``{phase: {channel: EstimatorChoice.to_dict()}}`` as used.
    model : dict
        The model's parameter set and its spectrum per phase (with convergence history).
    timeline : dict
        Altitude, phases, modes and events over the log, bounded.
    log_messages : list of dict
        The log's text messages (``time_s``, ``type``, ``text``), bounded.
    log_parameters : dict
        The log's parameters, bounded.
    message_counts : dict
        Messages per type.
    timings : dict
        Wall-clock seconds per stage (``read``, ``segment``, ``estimate``) and per task
        (``tasks_cpu_s``); not in ``results.json``, so that it is reproducible.
    """

    schema: str
    generator: str
    versions: dict[str, Any]
    input: dict[str, Any]
    summary: Summary
    options: dict[str, Any]
    parameters: dict[str, Any]
    flights: list[FlightResult]
    pooled: dict[str, dict[str, dict]]
    spectrum: dict[str, Any]
    estimator_config: dict[str, Any]
    model: dict[str, Any]
    timeline: dict[str, Any]
    log_messages: list[dict[str, Any]]
    log_parameters: dict[str, float | None]
    message_counts: dict[str, int]
    timings: dict[str, Any] = field(default_factory=dict, compare=False, metadata={"json": False})

    @property
    def warnings(self) -> list[str]:
        return list(self.summary.warnings or [])

    def to_dict(self) -> dict[str, Any]:
        from .._jsonutil import to_jsonable

        return to_jsonable({k: getattr(self, k) for k in _top_keys()})

    @classmethod
    def from_dict(cls, d: dict) -> "AnalysisResult":
        """The typed result of a ``results.json`` document (``from_dict(d).to_dict() == d``)."""
        if not isinstance(d, dict) or d.get("schema") != SCHEMA:
            got = d.get("schema") if isinstance(d, dict) else type(d).__name__
            raise LogcheckError(f"results: schema {got!r} is not {SCHEMA}")
        top = _top_keys()
        missing = [k for k in top if k not in d]
        if missing:
            raise LogcheckError(f"results: no {', '.join(missing)}")
        kw = {k: d[k] for k in top}
        try:
            kw["summary"] = Summary.from_dict(d["summary"] or {})
            kw["flights"] = [FlightResult.from_dict(f) for f in d["flights"] or []]
        except (KeyError, TypeError, AttributeError) as exc:  # a damaged or hand-edited document
            raise LogcheckError(f"results: not a {SCHEMA} document ({type(exc).__name__}: {str(exc)[:80]})") from None
        return cls(**kw)

    def _summary_lines(self) -> list[tuple[str, str]]:
        s = self.summary
        c = s.cells or {}
        cable = s.cable or {}
        phases = sorted({p.phase for f in self.flights for p in f.phases if p.channels})
        dens = cable.get("density_g_cm3")
        return [
            ("log", str((self.input or {}).get("name") or "?")),
            ("flights", str(s.n_flights or 0)),
            ("analysed phases", ", ".join(phases) or "none"),
            ("pooled cells", f"{c.get('with_lambda_s', 0)} of {c.get('total', 0)} with lambda_S, "
                             f"{c.get('significant', 0)} significant after FDR, {c.get('refused', 0)} refused"),
            ("cable", "unknown" if dens is None else f"{dens:g} g/cm^3 ({cable.get('source')})"),
            ("warnings", str(len(s.warnings or []))),
            ("schema", str(self.schema)),
        ]

    def __repr__(self) -> str:
        from .._textsafe import escape_control

        body = "\n".join(f"  {k:16s}{escape_control(v)[:160]}" for k, v in self._summary_lines())
        return f"<AnalysisResult>\n{body}"

    def _repr_html_(self) -> str:
        """A notebook summary: the key facts and the pooled lambda_S per phase and channel (log text escaped)."""
        import html

        from ..vocabulary import ALL_CHANNELS

        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th><td>{html.escape(v[:300])}</td></tr>"
                       for k, v in self._summary_lines())
        pooled = self.pooled or {}
        chans = [c for c in ALL_CHANNELS if any(c in (pooled.get(ph) or {}) for ph in pooled)]
        grid = ""
        if pooled and chans:
            head = "".join(f"<th>{html.escape(c)}</th>" for c in chans)
            body = ""
            for ph, cells in pooled.items():
                tds = []
                for c in chans:
                    v = (cells.get(c) or {}).get("lambda_s")
                    sig = (cells.get(c) or {}).get("significant")
                    txt = "&mdash;" if v is None else f"{v:.3g}" + ("*" if sig else "")
                    tds.append(f"<td style='text-align:right'>{txt}</td>")
                body += f"<tr><th style='text-align:left'>{html.escape(str(ph))}</th>{''.join(tds)}</tr>"
            grid = (f"<p>pooled &lambda;<sub>S</sub> (1/s; * significant after FDR)</p>"
                    f"<table><tr><th></th>{head}</tr>{body}</table>")
        return f"<div><strong>AnalysisResult</strong><table>{rows}</table>{grid}</div>"

    def phase(self, flight: int, phase: str, occurrence: int = 0) -> PhaseResult | None:
        """The ``occurrence``-th phase called ``phase`` in flight ``flight`` (or None)."""
        found = [p for f in self.flights if f.index == flight for p in f.phases if p.phase == phase]
        return found[occurrence] if occurrence < len(found) else None


def _top_keys() -> list[str]:
    """The top-level keys of ``results.json``, in order: the fields of :class:`AnalysisResult` that are written."""
    from dataclasses import fields

    return [f.name for f in fields(AnalysisResult) if f.metadata.get("json", True)]


def _decimate(n: int, limit: int):
    import numpy as np

    if n <= limit:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, limit).round().astype(int))


def _finite_float(v) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _jsonable(obj):
    from .._jsonutil import to_jsonable

    return to_jsonable(obj)


def _trim_history(ms: dict, limit: int = 400) -> dict:
    """Model spectrum with its convergence history decimated to ``limit`` rows."""
    import numpy as np

    out = dict(ms)
    ht, h = ms.get("history_t"), ms.get("history")
    if ht is not None and h is not None and len(ht) > limit:
        keep = _decimate(len(ht), limit)
        out["history_t"] = np.asarray(ht, float)[keep].tolist()
        out["history"] = np.asarray(h, float)[keep].tolist()
    return out
