"""Local dynamic stability of a log: pooled segments per (phase type, channel), shared parameters, FDR.

For each analysed phase type (takeoff, hover, landing) and channel (the paper's
six plus velocities and body rates), every occurrence of the phase in the log
is one *segment*.  The estimator's parameters (:class:`EstimatorChoice`:
resampling interval, lag, dimension, Theiler window, horizons) are chosen once
per (phase type, channel) from all segments of the log, or taken from an
estimator configuration (``--estimator-config``; ``compare`` chooses them from
all groups together), and used for every scope:

* ``pooled``: all segments of the log;
* ``flight``: the segments of one flight (only computed separately when the log
  has more than one flight with that phase; otherwise it *is* the log's entry);
* ``phase``: one segment (only computed separately when its flight has more
  than one; otherwise it is the flight's entry).

Significance: each cell's p-value is the larger of its IAAFT and AR-residual
surrogate p-values; the Benjamini-Hochberg procedure controls the false
discovery rate at :data:`FDR_Q` over the cells of one scope of a report (the
log's pooled cells; each flight's cells), and ``significant`` means q <= FDR_Q.

Surrogate counts (deterministic, from the pooled sample count): 99 per null up
to 5,000 samples, 39 up to 20,000, 19 beyond, so p can go down to 0.01 where the
data are small enough for that to be cheap; at most 19 for the per-flight cells,
none for a phase that is one of several of its type in a flight (its own entry
has lambda_S and its interval; significance is judged on the pooled cells).  The two nulls are drawn in
turns, a sequential test (Besag & Clifford 1991) that stops once one null has 3 surrogates at or above the
data's lambda_S (5 of 99: no decision at 0.05 changes).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from .errors import LogcheckError
from .vocabulary import ALL_CHANNELS, ANALYSED_PHASES

__all__ = ["SegmentSet", "collect_segments", "choose_estimators", "surrogate_count", "local_tasks",
           "run_local_task", "benjamini_hochberg", "FDR_Q", "read_estimator_config", "parse_estimator_config",
           "shared_estimator_config", "SURROGATE_STEPS"]

#: False discovery rate controlled over the cells of one scope.
FDR_Q = 0.05
#: (pooled samples up to, surrogates per null) of the log's pooled cells; beyond the last: its count.
SURROGATE_STEPS = ((5_000, 99), (20_000, 39), (None, 19))
#: Surrogates per null at most for the per-flight and per-phase cells (the log's pooled cells are the
#: headline; the sequential test stops earlier where the data are plainly not significant).
SCOPE_SURROGATES = 19
#: Fewest samples per mean period of a channel before it is decimated (see :func:`decimation_factor`).
SAMPLES_PER_PERIOD = 32
#: A phase that is one of several of its type in a flight gets lambda_S and its interval alone, no surrogate
#: test: its significance is judged where its data are pooled (the flight's and the log's cells).
PHASE_SURROGATES = 0


@dataclass
class CellPlan:
    """Which task gives each scope's cell of one (phase type, channel), from :func:`local_tasks`.

    ``pooled`` is the log's task key, ``flights`` ``{flight: key}``, ``phases``
    ``{(flight, phase index): key}`` (None / absent: no task, the cell gets a reason).
    """

    #: The estimator's parameters (None: too little data to choose them) and whether they were given.
    choice: Any = None
    shared: bool = False
    #: Where the channel's samples come from (message.field), and the usable segments.
    sources: list[str] = field(default_factory=list)
    n_segments: int = 0
    notes: list[str] = field(default_factory=list)
    pooled: str | None = None
    flights: dict[int, str] = field(default_factory=dict)
    phases: dict[tuple[int, int], str] = field(default_factory=dict)
    #: Filled by the analysis: the channel's native rate (Hz) and whether the log has its data.
    native_rate_hz: float | None = None
    has_data: bool = False


@dataclass
class SegmentSet:
    """All segments of one (phase type, channel) in a log: the raw phase series and where they sit."""

    phase: str
    channel: str
    items: list = field(default_factory=list)  # (flight index, phase index, PhaseSeries)

    @property
    def usable(self) -> list:
        return [it for it in self.items if it[2].reason is None]

    def sources(self) -> list[str]:
        out: list[str] = []
        for _, _, s in self.usable:
            if s.source and s.source not in out:
                out.append(s.source)
        return out

    def native_dt(self) -> float | None:
        import numpy as np

        dts = [s.dt_native for _, _, s in self.usable if s.dt_native]
        return float(np.median(dts)) if dts else None


def collect_segments(channels: dict, flights, phases=ANALYSED_PHASES, names=ALL_CHANNELS) -> dict:
    """``{(phase, channel): SegmentSet}`` from the log's channels and its segmented flights."""
    from .series import phase_series

    out = {(p, c): SegmentSet(p, c) for p in phases for c in names}
    for fi, sf in enumerate(flights):
        f_index = int(getattr(sf, "index", fi))
        for pj, ph in enumerate(getattr(sf, "phases", []) or []):
            name = str(getattr(ph, "phase"))
            if name not in phases:
                continue
            for c in names:
                data = channels.get(c)
                if data is None:
                    continue
                ps = phase_series(data, float(ph.start_s), float(ph.end_s))
                out[(name, c)].items.append((f_index, pj, ps))
    return out


def uniform_segments(sset: SegmentSet, dt: float, method: str) -> tuple[list, list, list[str]]:
    """The usable segments of ``sset`` resampled to ``dt`` (s) and preprocessed.

    Returns ``(arrays, keys, notes)``: ``keys[i] = (flight, phase index)``; notes
    say which segments could not be resampled and why.
    """
    import numpy as np

    arrays, keys, notes = [], [], []
    for fi, pj, s in sset.usable:
        try:
            y, _ = s.uniform(dt, method)
        except ValueError as exc:
            notes.append(f"flight {fi}, phase {pj}: {exc}")
            continue
        if y.size >= 2 and np.isfinite(y).all() and np.ptp(y) > 0:
            arrays.append(y)
            keys.append((fi, pj))
    return arrays, keys, notes


def choose_estimators(segsets: dict, preprocessing: dict, config: dict | None = None, min_reference_points=None,
                      chosen_from: str = "pooled data of this log") -> dict:
    """``{(phase, channel): (EstimatorChoice or None, shared: bool)}``; a configured choice wins.

    The resampling interval is the segments' median native interval, times
    :func:`decimation_factor` where the channel is sampled far faster than it
    moves (50 Hz attitude with a mean period of 2-3 s): the characteristic
    time, lag, Theiler window and horizons, all in seconds, are then resolved
    by a few dozen samples instead of over a hundred, which changes little in
    the estimate and cuts the neighbour searches several-fold.
    """
    import dataclasses

    from .lyapunov.pooled import MIN_REFERENCE_POINTS, EstimatorChoice, choose_parameters

    floor = MIN_REFERENCE_POINTS if min_reference_points is None else int(min_reference_points)
    out = {}
    for key, sset in segsets.items():
        given = ((config or {}).get(key[0]) or {}).get(key[1])
        if given is not None:
            choice = given if isinstance(given, EstimatorChoice) else EstimatorChoice.from_dict(dict(given))
            if min_reference_points is not None:
                choice = dataclasses.replace(choice, min_reference_points=floor)
            out[key] = (choice, True)
            continue
        dt = sset.native_dt()
        if dt is None:
            out[key] = (None, False)
            continue
        arrays, _, _ = uniform_segments(sset, dt, preprocessing[key[1]])
        factor = decimation_factor(arrays) if arrays else 1
        if factor > 1:
            dt = dt * factor
            arrays, _, _ = uniform_segments(sset, dt, preprocessing[key[1]])
        if not arrays:
            out[key] = (None, False)
            continue
        out[key] = (choose_parameters(arrays, dt, min_reference_points=floor, chosen_from=chosen_from), False)
    return out


def decimation_factor(arrays) -> int:
    """Integer factor by which segments sampled far faster than their motion are decimated.

    ``floor(T / SAMPLES_PER_PERIOD)`` for a pooled mean period of ``T`` samples
    (1 below that): after decimation a mean period spans 32-64 samples.
    """
    from .lyapunov.pooled import pooled_mean_period

    T = pooled_mean_period(arrays)
    if not math.isfinite(T):
        return 1
    return int(max(1, T // SAMPLES_PER_PERIOD))


def surrogate_count(n_samples: int, requested: int | None = None) -> int:
    """Surrogates per null for ``n_samples`` pooled samples (:data:`SURROGATE_STEPS`), or ``requested``."""
    if requested is not None:
        return int(requested)
    for limit, n in SURROGATE_STEPS:
        if limit is None or n_samples <= limit:
            return n
    return SURROGATE_STEPS[-1][1]


def local_tasks(segsets: dict, choices: dict, preprocessing: dict, *, seed_for, n_boot: int,
                n_surrogates: int | None, workers: int = 1) -> tuple[list, dict]:
    """Tasks for every scope, and the plan saying which entry each scope reads.

    Returns ``(tasks, plan)``: ``tasks`` are ``(key, arrays, choice_dict, kwargs)``
    for :func:`run_local_task`; ``plan[(phase, channel)]`` is a :class:`CellPlan`.
    """
    tasks, plan = [], {}
    for key, sset in segsets.items():
        phase, ch = key
        choice, shared = choices.get(key, (None, False))
        entry = CellPlan(choice=choice, shared=bool(shared), sources=sset.sources(), n_segments=len(sset.usable))
        plan[key] = entry
        if choice is None:
            continue
        arrays, keys, notes = uniform_segments(sset, choice.dt, preprocessing[ch])
        entry.notes = notes
        if not arrays:
            continue
        n_all = sum(a.size for a in arrays)
        kw = dict(n_boot=n_boot, n_surrogates=surrogate_count(n_all, n_surrogates), workers=workers)
        cd = choice.to_dict()
        k_log = f"pooled/{phase}/{ch}"
        tasks.append((k_log, arrays, cd, dict(kw, seed=seed_for(k_log))))
        entry.pooled = k_log
        by_flight: dict[int, list[int]] = {}
        for i, (fi, _) in enumerate(keys):
            by_flight.setdefault(fi, []).append(i)
        for fi, idx in by_flight.items():
            if len(by_flight) == 1:
                k_f = k_log
            else:
                k_f = f"f{fi}/pooled/{phase}/{ch}"
                sub = [arrays[i] for i in idx]
                tasks.append((k_f, sub, cd, dict(kw, n_surrogates=min(SCOPE_SURROGATES, kw["n_surrogates"]),
                                                  seed=seed_for(k_f))))
            entry.flights[fi] = k_f
            for i in idx:
                if len(idx) == 1:
                    entry.phases[keys[i]] = k_f
                else:
                    k_p = f"f{fi}/p{keys[i][1]}/{phase}/{ch}/local"
                    tasks.append((k_p, [arrays[i]], cd, dict(kw, n_surrogates=PHASE_SURROGATES, seed=seed_for(k_p))))
                    entry.phases[keys[i]] = k_p
    return tasks, plan


def run_local_task(key: str, arrays, choice_dict: dict, kwargs: dict):
    """One pooled local-stability estimate; top-level so that it runs in a worker process.

    Returns ``(key, result dict, seconds)``.
    """
    from .lyapunov.pooled import EstimatorChoice, estimate_local_stability

    t0 = time.perf_counter()
    try:
        est = estimate_local_stability(arrays, EstimatorChoice.from_dict(choice_dict), **kwargs)
        out = est.to_dict(curves=True)
    except (LogcheckError, ValueError) as exc:
        out = {"lambda_s": None, "lambda_max": None, "reason": f"no estimate: {' '.join(str(exc).split())}"}
    from ._jsonutil import to_jsonable

    return key, to_jsonable(out), time.perf_counter() - t0


def benjamini_hochberg(pvals: dict) -> dict:
    """Benjamini-Hochberg adjusted p-values (q-values) of ``{key: p}``; None values stay None."""
    keys = [k for k, p in pvals.items() if p is not None and math.isfinite(p)]
    m = len(keys)
    out = {k: None for k in pvals}
    if m == 0:
        return out
    order = sorted(keys, key=lambda k: pvals[k])
    q = [0.0] * m
    running = 1.0
    for rank in range(m, 0, -1):
        k = order[rank - 1]
        running = min(running, pvals[k] * m / rank)
        q[rank - 1] = running
    for rank, k in enumerate(order, start=1):
        out[k] = min(1.0, q[rank - 1])
    return out


def read_estimator_config(path: str) -> dict:
    """``{phase: {channel: EstimatorChoice}}`` from a TOML file or a ``results.json``.

    TOML layout: one table per cell, ``[hover.roll]`` with ``dt``, ``lag``, ``m``,
    ``theiler``, ``period_s``, ``horizon_s = [start, end]``, ``horizon_l``
    (and optionally ``min_reference_points``); a ``results.json`` of an earlier
    run is read from its ``estimator_config`` key, so that run is reproduced.
    """
    import json
    from pathlib import Path

    from .errors import input_error

    p = Path(path)
    try:
        if p.stat().st_size > (16 << 20):
            raise input_error(path, "estimator configuration larger than 16 MiB")
    except OSError as exc:
        raise input_error(path, f"cannot read ({exc.strerror or exc})") from None
    if p.suffix.lower() == ".json":
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise input_error(path, f"not valid JSON ({' '.join(str(exc).split())})") from None
        d = d.get("estimator_config", d) if isinstance(d, dict) else d
    else:
        from ._toml import read_toml

        d = read_toml(path, error=LogcheckError)
    return parse_estimator_config(d, path)


def parse_estimator_config(d, where) -> dict:
    """Validate ``{phase: {channel: {...}}}`` into ``{phase: {channel: EstimatorChoice}}`` (errors name ``where``)."""
    from .errors import input_error
    from .lyapunov.pooled import EstimatorChoice

    if not isinstance(d, dict):
        raise input_error(where, "expected a table of phases")
    out: dict[str, dict] = {}
    for phase, chans in d.items():
        if phase not in ANALYSED_PHASES or not isinstance(chans, dict):
            raise input_error(where, f"[{phase}]: not one of {', '.join(ANALYSED_PHASES)} with channel tables")
        for ch, spec in chans.items():
            if ch not in ALL_CHANNELS or not isinstance(spec, (dict, EstimatorChoice)):
                raise input_error(where, f"[{phase}.{ch}]: unknown channel (known: {', '.join(ALL_CHANNELS)})")
            try:
                out.setdefault(phase, {})[ch] = (spec if isinstance(spec, EstimatorChoice)
                                                 else EstimatorChoice.from_dict(dict(spec)))
            except LogcheckError as exc:
                raise input_error(where, f"[{phase}.{ch}]: {exc}") from None
    return out


def shared_estimator_config(paths, preprocessing: dict, segment_params=None, min_reference_points=None,
                            keep_segments: bool = False):
    """One estimator choice per (phase type, channel) from the pooled segments of every log in ``paths``.

    This is how ``compare`` makes the numbers of all groups comparable: the same
    resampling interval, lag, dimension, Theiler window and horizons for every
    flight and cable.  Logs that cannot be read are skipped (the analysis reports them).
    Returns the ``{phase: {channel: choice dict}}`` layout of ``estimator_config``; with
    ``keep_segments`` also ``{str(path): {(phase, channel): SegmentSet}}`` for group-level pooling.
    """
    from . import read_log
    from .logs.channels import log_channels
    from .phases import segment

    merged: dict = {}
    kept: dict = {}
    for path in paths:
        try:
            flight = read_log(path)
            seg = segment(flight, segment_params or None)
        except (LogcheckError, OSError, ValueError):
            continue
        sets = collect_segments(log_channels(flight), list(seg.flights))
        if keep_segments:
            kept[str(path)] = sets
        for key, sset in sets.items():
            merged.setdefault(key, SegmentSet(*key)).items.extend(sset.items)
    choices = choose_estimators(merged, preprocessing, None, min_reference_points,
                                chosen_from="pooled data of every log of every group")
    return (config_dict(choices), kept) if keep_segments else config_dict(choices)


def group_tasks(group_paths: dict, kept: dict, config: dict, preprocessing: dict, *, seed_for, n_boot: int,
                n_surrogates: int | None = None) -> list:
    """Local-stability tasks pooling every segment of every log of each group (``{label: [paths]}``).

    Task keys are ``group/<label>/<phase>/<channel>``; run them with :func:`run_local_task`.
    """
    choices = parse_estimator_config(config, "estimator_config")
    tasks = []
    for label, paths in group_paths.items():
        for (phase, ch) in [(p, c) for p in ANALYSED_PHASES for c in ALL_CHANNELS]:
            choice = (choices.get(phase) or {}).get(ch)
            if choice is None:
                continue
            sset = SegmentSet(phase, ch)
            for path in paths:
                got = (kept.get(str(path)) or {}).get((phase, ch))
                if got is not None:
                    sset.items.extend(got.items)
            arrays, _, _ = uniform_segments(sset, choice.dt, preprocessing[ch])
            if not arrays:
                continue
            key = f"group/{label}/{phase}/{ch}"
            kw = dict(n_boot=n_boot, n_surrogates=surrogate_count(sum(a.size for a in arrays), n_surrogates),
                      seed=seed_for(key), workers=1)
            tasks.append((key, arrays, choice.to_dict(), kw))
    return tasks


def config_dict(choices: dict) -> dict:
    """``{phase: {channel: choice dict}}`` of the choices used (the ``estimator_config`` of results.json)."""
    out: dict[str, dict] = {}
    for (phase, ch), (choice, _) in sorted(choices.items()):
        if choice is not None:
            out.setdefault(phase, {})[ch] = choice.to_dict()
    return out


def apply_fdr(cells: dict) -> None:
    """Add ``q_value`` and ``significant`` to each cell dict of ``cells`` (``{key: dict}``), in place."""
    q = benjamini_hochberg({k: c.get("surrogate_p") for k, c in cells.items()})
    for k, c in cells.items():
        c["q_value"] = q[k]
        c["significant"] = bool(q[k] is not None and q[k] <= FDR_Q)
        c["fdr"] = f"Benjamini-Hochberg over {sum(v is not None for v in q.values())} cells, q <= {FDR_Q}"


def cell(entry: CellPlan, est: dict | None, ch_unit: str) -> dict[str, Any]:
    """One results.json cell from a plan entry and a task result."""
    est = dict(est or {})
    est.setdefault("lambda_s", None)
    est.setdefault("lambda_max", None)
    if est.get("lambda_s") is None and not est.get("reason_s"):
        est["reason_s"] = est.get("reason")
    est["source"] = ", ".join(entry.sources) or None
    est["parameters_shared"] = bool(entry.shared)
    est["unit"] = ch_unit
    return est
