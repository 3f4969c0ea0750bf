"""The analysis itself: :func:`analyze_log` and :func:`analyze_flight`, from a log to an :class:`AnalysisResult`."""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from .._hashing import file_sha256
from ..errors import input_error
from ..series import HOLD_FRACTION, HOLD_REGULARITY
from ..series import PREPROCESSING_WHY as _PREPROCESSING_WHY
from ..vocabulary import ANALYSED_PHASES, CHANNEL_UNITS as _UNITS, CHANNELS
from .cable import resolve_cable_density
from .channel import _table_column, prepare_channel
from .local import _assemble_local, _cell_summary, _local_parameters, _local_stage
from .options import AnalysisOptions, ProgressFn, _coerce_options
from .result import (MAX_CURVE_POINTS, MAX_LOG_MESSAGES, MAX_LOG_PARAMETERS, MAX_MESSAGE_CHARS,
                     MAX_TIMELINE_POINTS, MODEL_ZERO, SCHEMA,
                     AnalysisResult, ChannelComparison, ChannelResult, FlightResult, ModelPrediction, PhaseResult,
                     Summary, _decimate, _finite_float, _jsonable, _trim_history)
from .tasks import SPECTRUM_BOOT, _run_all, _tick, run_spectrum_task, task_seed


def _displacement(flight, start_s: float, end_s: float, origin_s: float, limit: int) -> dict:
    """x/y (m) from the position at ``origin_s`` over ``[start_s, end_s]``, decimated to ``limit`` points."""
    import numpy as np

    t, x = _table_column(flight, "position", "x_m")
    _, y = _table_column(flight, "position", "y_m")
    if t.size == 0 or not (np.isfinite(x) & np.isfinite(y)).any():
        return {"t_s": [], "x_m": [], "y_m": [], "origin_s": origin_s, "reason": "no horizontal position in this log"}
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(t)
    t, x, y = t[ok], x[ok], y[ok]
    i0 = int(np.searchsorted(t, origin_s))
    i0 = min(i0, t.size - 1)
    x0, y0 = x[i0], y[i0]
    sel = (t >= start_s) & (t <= end_s)
    t, x, y = t[sel], x[sel] - x0, y[sel] - y0
    if t.size == 0:
        return {"t_s": [], "x_m": [], "y_m": [], "origin_s": origin_s, "reason": "no position samples in this span"}
    keep = _decimate(t.size, limit)
    stats = {
        "x_range_m": float(np.ptp(x)), "y_range_m": float(np.ptp(y)),
        "x_rms_m": float(np.sqrt(np.mean((x - x.mean()) ** 2))), "y_rms_m": float(np.sqrt(np.mean((y - y.mean()) ** 2))),
        "max_horizontal_m": float(np.max(np.hypot(x, y))),
    }
    return {"t_s": t[keep].tolist(), "x_m": x[keep].tolist(), "y_m": y[keep].tolist(), "origin_s": float(origin_s),
            **stats}


def _log_messages(flight) -> list[dict]:
    """MSG / STATUSTEXT texts (bounded)."""
    import numpy as np

    out = []
    msgs = getattr(flight, "messages", {}) or {}
    for typ, col in (("MSG", "Message"), ("STATUSTEXT", "text")):
        df = msgs.get(typ)
        if df is None or not hasattr(df, "columns") or col not in df.columns:
            continue
        t = np.asarray(df.index, dtype=float)
        for ti, v in zip(t[:MAX_LOG_MESSAGES], df[col].tolist()[:MAX_LOG_MESSAGES]):
            s = v.decode("utf-8", "replace") if isinstance(v, (bytes, bytearray)) else str(v)
            s = s.replace("\x00", "").strip()[:MAX_MESSAGE_CHARS]
            out.append({"time_s": _finite_float(ti), "type": typ, "text": s})
    out.sort(key=lambda m: (m["time_s"] is None, m["time_s"] or 0.0))
    return out[:MAX_LOG_MESSAGES]


def _log_parameters(flight) -> dict[str, float | None]:
    """The log's parameters (name -> value), sorted, bounded (:data:`MAX_LOG_PARAMETERS` names of at most 32
    characters); a value that is not a finite number is None."""
    params = getattr(flight, "params", None) or {}
    out: dict[str, float | None] = {}
    for k in sorted(str(k) for k in params)[:MAX_LOG_PARAMETERS]:
        out[k[:32]] = _finite_float(params.get(k))
    return out


def _compare_channel(fl: ChannelResult, model_value) -> ChannelComparison:
    lam, lo, hi = fl.lambda_max, fl.ci_low, fl.ci_high
    mv = _finite_float(model_value)
    out = ChannelComparison(flight=lam, ci_low=lo, ci_high=hi, surrogate_p=fl.surrogate_p, model=mv)
    if lam is None or mv is None:
        out.reason = fl.reason if lam is None else "no model value for this channel"
        return out
    out.difference = lam - mv
    if lo is not None and hi is not None:
        out.model_in_ci = bool(lo <= mv <= hi)
    if abs(mv) < MODEL_ZERO:
        # Numerically zero (the paper's lambda(theta), lambda(psi) ~ 1e-8): a ratio or a sign means nothing.
        out.note = f"model value numerically zero (|lambda| < {MODEL_ZERO:g} 1/s)"
    else:
        out.ratio = lam / mv
        out.same_sign = bool((lam > 0) == (mv > 0))
    return out


def _spectrum_out(opts: AnalysisOptions, tasks, results: dict, density) -> dict:
    """The ``spectrum`` entry of results.json: per phase, measured against closed-loop model."""
    if not opts.spectrum:
        return {"requested": False, "reason": "not requested (analyze --spectrum)", "phases": {}}
    phases = {}
    for _, args in tasks:
        key = args[0]
        phases[key.split("/", 1)[1]] = results.get(key) or {"reason": "the spectrum task gave no result"}
    out = {"requested": True, "density_g_cm3": density, "phases": phases,
           "definition": "measured: Lyapunov spectrum of the logged rigid-body state (local linear maps on nearest "
                         "neighbours, QR; every occurrence of the phase pooled); model_closed_loop: spectrum of the "
                         "tethered model flown by the ArduCopter-like controller (Benettin/QR), sorted"}
    if not phases:
        out["reason"] = "no takeoff, hover or landing phase"
    return out


def analyze_log(path, options: AnalysisOptions | dict | None = None, progress: ProgressFn | None = None,
                cache=None) -> AnalysisResult:
    """Analyse the log at ``path`` (see the module docstring); bad input raises :class:`LogcheckError`.

    ``cache`` (a :class:`~logcheck.cache.ResultCache`) keeps the per-phase estimates
    one series at a time (:mod:`~logcheck.analysis.estimate_cache`); the results do not
    depend on it.
    """
    from .. import read_log

    opts = _coerce_options(options)
    path = Path(path)
    if not path.is_file():
        raise input_error(path, "no such file")
    t0 = time.perf_counter()
    _tick(progress, "read", 0, 1)
    flight = read_log(path)
    _tick(progress, "read", 1, 1)
    info = {"path": str(path), "name": path.name, "sha256": file_sha256(path), "size_bytes": path.stat().st_size,
            "format": getattr(flight, "format", None)}
    return analyze_flight(flight, opts, progress=progress, input_info=info, _t_read=time.perf_counter() - t0,
                          cache=cache)


def analyze_flight(flight, options: AnalysisOptions | dict | None = None, progress: ProgressFn | None = None,
                   input_info: dict | None = None, _t_read: float | None = None, cache=None) -> AnalysisResult:
    """Analyse an already-read :class:`~logcheck.flight.Flight` (see :func:`analyze_log`).

    The steps, each a function of this module: segment the log; find the model
    parameters and the cable; make the per-phase tasks (:func:`_flight_entries`)
    and the model and spectrum tasks; run them with the pooled local-stability
    tasks (:func:`~logcheck.analysis.tasks._run_all`); merge the results into
    the flight entries (:func:`_merge_estimates`); assemble ``results.json``.
    With ``cache``, per-phase estimates found there are not run again, and the
    others are stored (:class:`~logcheck.analysis.estimate_cache.EstimateCache`).
    """
    from ..stability import config_dict

    opts = _coerce_options(options)
    timings: dict[str, float] = {}
    if _t_read is not None:
        timings["read"] = _t_read
    warnings: list[str] = [str(w) for w in (getattr(flight, "warnings", None) or [])]
    log_path = Path(input_info["path"]) if input_info and input_info.get("path") else Path(str(flight.path))

    seg, seg_flights = _segment(flight, opts, progress, timings, warnings)
    model_info, cable = _model_and_cable(opts, log_path, warnings)
    density = cable.get("density_g_cm3")

    prep = opts.channel_preprocessing()
    lle_kwargs = {"lag": opts.lag, "m": opts.embedding_dimension, "theiler": opts.theiler,
                  "n_surrogates": opts.n_surrogates, "n_boot": opts.n_boot, "min_n": opts.linear_region_min_samples,
                  # One KD-tree thread per task when tasks run in parallel processes.
                  "workers": 1 if opts.jobs > 1 else -1}
    flights_out, lle_tasks, task_cells, model_phases = _flight_entries(flight, seg_flights, opts, prep, lle_kwargs)
    if not seg_flights:
        warnings.append("no flight found in this log (never airborne): no exponents to estimate")
    model_tasks = _model_tasks(opts, density, model_phases, warnings)
    spectrum_tasks = _spectrum_tasks(opts, flight, seg, log_path, density, model_phases)

    # Local stability: chosen while the workers already run the per-phase estimates (see _run_all).
    stage: dict[str, Any] = {}

    def local_stage():
        stage["tasks"], stage["plan"], stage["choices"] = _local_stage(flight, seg_flights, opts, prep)
        return stage["tasks"]

    t0 = time.perf_counter()
    estimates = None
    if cache is not None:
        from .estimate_cache import EstimateCache

        estimates = EstimateCache(cache)
        lle_tasks, known = estimates.split(lle_tasks)
    total = len(lle_tasks) + len(model_tasks) + len(spectrum_tasks)
    results, task_times = _run_all(lle_tasks, model_tasks, opts.jobs, progress, total, local_stage,
                                   other_tasks=spectrum_tasks)
    if estimates is not None:
        estimates.store(results, task_times)
        for key, (out, _) in known.items():
            results[key], task_times[key] = out, 0.0
        timings["estimates_cached"] = estimates.hits
    plan, choices = stage["plan"], stage["choices"]
    timings["estimate"] = time.perf_counter() - t0
    timings["tasks_cpu_s"] = {k: v for k, v in sorted(task_times.items())}

    model_out = _model_results(model_tasks, results, warnings)
    _merge_estimates(flights_out, task_cells, results, model_out, density)
    pooled_out = _assemble_local(flights_out, plan, results)
    return _results_document(
        flight, opts, input_info, seg, seg_flights, warnings, cable, model_info, density, prep, lle_kwargs,
        flights_out, pooled_out, _spectrum_out(opts, spectrum_tasks, results, density), config_dict(choices),
        model_out, timings)


def _segment(flight, opts: AnalysisOptions, progress, timings: dict, warnings: list):
    """The segmentation of ``flight`` (``opts.segment`` thresholds, an override file): ``(seg, flights)``."""
    from ..phases import load_override, segment

    t0 = time.perf_counter()
    _tick(progress, "segment", 0, 1)
    override = load_override(opts.phases_override) if opts.phases_override else None
    seg = segment(flight, opts.segment or None, override=override)
    timings["segment"] = time.perf_counter() - t0
    _tick(progress, "segment", 1, 1)
    warnings.extend(str(w) for w in seg.warnings)
    return seg, list(seg.flights)


def _model_and_cable(opts: AnalysisOptions, log_path: Path, warnings: list) -> tuple[dict, dict]:
    """``(model_info, cable)``: the model parameter set (when needed) and where the density comes from."""
    params = None
    model_info: dict[str, Any] = {"preset": opts.params_preset, "path": opts.params_path, "method": opts.model_method}
    if opts.model or opts.cable_density_g_cm3 is None:
        from ..model import load_params

        params = load_params(preset=opts.params_preset, path=opts.params_path)
        model_info["parameters"] = _jsonable(params.to_dict() if hasattr(params, "to_dict") else asdict(params))
        model_info["preset"] = getattr(params, "name", None) or getattr(params, "preset", None) or opts.params_preset
    problems: list[str] = []
    cable = resolve_cable_density(opts, log_path, params, problems=problems)
    if cable.get("source") in ("cli", "toml"):
        # A simulated log knows its own cable: say so when the user's value differs.
        truth = resolve_cable_density(AnalysisOptions(use_truth_sidecar=True), log_path, None, problems=problems)
        tv = truth.get("density_g_cm3") if truth.get("source") == "truth" else None
        if tv is not None and abs(tv - cable["density_g_cm3"]) > 1e-9:
            warnings.append(f"{truth['detail']} says the cable density is {tv:g} g/cm^3, but "
                            f"{cable['density_g_cm3']:g} g/cm^3 ({cable['source']}) is used")
    warnings.extend(problems)
    if cable.get("warning"):
        warnings.append(cable["warning"])
    return model_info, cable


def _flight_entries(flight, seg_flights, opts: AnalysisOptions, prep: dict, lle_kwargs: dict):
    """The flights' results before estimation, the per-phase tasks and the analysed phase names.

    Returns ``(flights_out, lle_tasks, task_cells, model_phases)``; ``task_cells`` maps each
    task's key to the :class:`ChannelResult` that :func:`_merge_estimates` fills in.
    """
    flights_out: list[FlightResult] = []
    lle_tasks: list[tuple[str, Any, float, dict]] = []
    task_cells: dict[str, ChannelResult] = {}
    model_phases: set[str] = set()
    for sf in seg_flights:
        f_start, f_end = float(sf.start_s), float(sf.end_s)
        takeoff = next((p for p in sf.phases if p.phase == "takeoff"), None)
        origin = float(takeoff.start_s) if takeoff is not None else f_start
        fout = FlightResult(
            index=int(sf.index), start_s=f_start, end_s=f_end, duration_s=f_end - f_start, ended=sf.ended,
            origin_s=origin,
            displacement=_displacement(flight, f_start, f_end, origin, MAX_CURVE_POINTS * 2),
            takeoff_displacement=(
                _displacement(flight, origin, float(takeoff.end_s), origin, MAX_CURVE_POINTS)
                if takeoff is not None else {"t_s": [], "x_m": [], "y_m": [], "reason": "no takeoff phase in this flight"}))
        for pj, ph in enumerate(sf.phases):
            pout = _phase_entry(flight, ph, pj, fout.index, origin, opts, prep, lle_kwargs, lle_tasks, task_cells)
            if pout.analysed:
                model_phases.add(pout.phase)
            fout.phases.append(pout)
        flights_out.append(fout)
    return flights_out, lle_tasks, task_cells, model_phases


def _phase_entry(flight, ph, pj: int, f_index: int, origin: float, opts: AnalysisOptions, prep: dict,
                 lle_kwargs: dict, lle_tasks: list, task_cells: dict) -> PhaseResult:
    """One phase's result; an analysed phase gets its channels and adds their tasks to ``lle_tasks``."""
    name = str(ph.phase)
    ps, pe = float(ph.start_s), float(ph.end_s)
    pout = PhaseResult(phase=name, index=pj, start_s=ps, end_s=pe, duration_s=pe - ps,
                       alt_min_m=_finite_float(ph.alt_min_m), alt_max_m=_finite_float(ph.alt_max_m),
                       mean_climb_m_s=_finite_float(ph.mean_climb_m_s))
    if name not in ANALYSED_PHASES:
        return pout
    disp = _displacement(flight, ps, pe, origin, 0)
    pout.displacement_stats = {k: v for k, v in disp.items() if k.endswith("_m") and not isinstance(v, list)}
    pout.channels = {}
    for ch in CHANNELS:
        pre = prepare_channel(flight, ch, ps, pe, prep[ch], opts.linear_region_min_samples)
        cell = ChannelResult(unit=_UNITS[ch], reason=pre["reason"], preprocessing=pre["preprocessing"],
                             n_raw=pre["n_raw"], hold_removed=pre["hold_removed"], dt=pre["dt"], n=pre.get("n"))
        pout.channels[ch] = cell
        if pre["x"] is not None:
            key = f"f{f_index}/p{pj}/{name}/{ch}"
            kw = dict(lle_kwargs, seed=task_seed(opts.seed, key))
            cell.seed = kw["seed"]
            task_cells[key] = cell
            lle_tasks.append((key, pre["x"], pre["dt"], kw))
    return pout


def _model_tasks(opts: AnalysisOptions, density, model_phases: set, warnings: list) -> list:
    if opts.model and density is not None:
        return [(f"model/{name}", opts.params_preset, opts.params_path, name, density, opts.model_method)
                for name in ANALYSED_PHASES if name in model_phases]
    if opts.model:
        warnings.append("no cable density known: the model prediction is skipped")
    return []


def _spectrum_tasks(opts: AnalysisOptions, flight, seg, log_path: Path, density, model_phases: set) -> list:
    if not opts.spectrum:
        return []
    import pickle

    present = [n for n in ANALYSED_PHASES if n in model_phases]
    state = pickle.dumps((flight, seg), protocol=pickle.HIGHEST_PROTOCOL) if present else b""
    return [(run_spectrum_task, (f"spectrum/{name}", str(log_path), state, name, density, opts.params_preset,
                                 int(opts.seed), SPECTRUM_BOOT)) for name in present]


def _model_results(model_tasks: list, results: dict, warnings: list) -> dict[str, dict]:
    """The model's spectrum per phase, its refusals and warnings added to ``warnings``."""
    model_out: dict[str, dict] = {}
    for key, *_ in model_tasks:
        name = key.split("/", 1)[1]
        model_out[name] = results.get(key, {})
        if model_out[name].get("reason"):
            warnings.append(f"model, {name}: no spectrum ({model_out[name]['reason']})")
        for w in model_out[name].get("warnings") or []:
            if w not in warnings:
                warnings.append(f"model: {w}" if not str(w).startswith("model") else str(w))
    return model_out


def _merge_estimates(flights_out: list[FlightResult], task_cells: dict[str, ChannelResult], results: dict,
                     model_out: dict, density) -> None:
    """Fill each per-phase channel with its estimate, and each phase with the model's prediction."""
    for key, cell in task_cells.items():
        est = results.get(key)
        if isinstance(est, str):  # the estimator raised: its message is the reason
            cell.lambda_max, cell.reason = None, est
        elif est is not None:
            cell.set_estimate(est)
        if cell.lambda_max is None and not cell.reason:
            cell.reason = "the estimator gave no value and no reason"
    for fout in flights_out:
        for pout in fout.phases:
            ms = model_out.get(pout.phase)
            if pout.analysed and ms and not ms.get("reason"):
                per = ms.get("per_channel") or {}
                pout.model = ModelPrediction(density_g_cm3=density, per_channel=per, spectrum=ms.get("spectrum"))
                pout.comparison = {ch: _compare_channel(pout.channels[ch], per.get(ch)) for ch in CHANNELS}


def _timeline(flight, seg, seg_flights) -> dict:
    """Altitude, phases, flight modes and the autopilot's events, bounded, for the report's timeline."""
    import numpy as np

    seg_dict = seg.to_dict()
    tz, z = _table_column(flight, "position", "z_m")
    okz = np.isfinite(tz) & np.isfinite(z)
    keep = _decimate(int(okz.sum()), MAX_TIMELINE_POINTS)
    return {"t_s": tz[okz][keep].tolist(), "alt_m": z[okz][keep].tolist(),
            "phases": sorted([{"flight": int(sf.index), "phase": str(p.phase),
                               "start_s": float(p.start_s), "end_s": float(p.end_s)}
                              for sf in seg_flights for p in sf.phases]
                             + [{"flight": None, "phase": "ground", "start_s": float(g.start_s),
                                 "end_s": float(g.end_s)} for g in seg.ground],
                             key=lambda q: q["start_s"]),
            "modes": _jsonable(seg_dict.get("modes") or [])[:MAX_TIMELINE_POINTS],
            "events": _jsonable(seg_dict.get("events") or [])[:MAX_TIMELINE_POINTS]}


def _results_document(flight, opts: AnalysisOptions, input_info, seg, seg_flights, warnings, cable, model_info,
                      density, prep, lle_kwargs, flights_out, pooled_out, spectrum, estimator_config,
                      model_out, timings) -> AnalysisResult:
    """The typed result; its ``to_dict()`` is ``results.json`` (schema :data:`SCHEMA`; layout in ``docs/analysis.md``)."""
    from .. import __version__
    from .._versions import versions

    summary = Summary(
        vehicle=getattr(flight, "vehicle", None), firmware=getattr(flight, "firmware", None),
        frame=getattr(flight, "frame", None), format=getattr(flight, "format", None),
        duration_s=_jsonable(getattr(flight, "duration_s", None)), n_flights=len(seg_flights),
        position_source=getattr(flight, "position_source", None),
        cable=_jsonable(cable), warnings=warnings, cells=_cell_summary(pooled_out))
    lyap_params = dict({k: v for k, v in lle_kwargs.items() if k != "workers"}, seed=opts.seed,
                       seed_derivation="sha256(f'{seed}:{task key}')[:4] little-endian",
                       hold_fraction=HOLD_FRACTION, hold_regularity=HOLD_REGULARITY,
                       resampling="uniform at the native rate (median sampling interval within the phase)")
    return AnalysisResult(
        schema=SCHEMA,
        generator=f"logcheck {__version__}",
        versions=versions(),
        input=_jsonable(input_info or {"path": str(flight.path), "name": Path(str(flight.path)).name,
                                       "sha256": None, "size_bytes": None, "format": getattr(flight, "format", None)}),
        summary=summary,
        options=_jsonable(opts.to_dict()),
        parameters=_jsonable({
            "segmentation": seg.parameters or {},
            "lyapunov": lyap_params,
            "preprocessing": {ch: (f"unwrap+{m}" if ch == "yaw" else m) for ch, m in prep.items()},
            "preprocessing_why": dict(_PREPROCESSING_WHY),
            "local_stability": _local_parameters(opts),
            "model": model_info,
        }),
        flights=flights_out,
        pooled=_jsonable(pooled_out),
        spectrum=_jsonable(spectrum),
        estimator_config=_jsonable(estimator_config),
        model=_jsonable(dict(model_info, density_g_cm3=density,
                             phases={k: _trim_history(v) for k, v in model_out.items()})),
        timeline=_jsonable(_timeline(flight, seg, seg_flights)),
        log_messages=_jsonable(_log_messages(flight)),
        log_parameters=_jsonable(_log_parameters(flight)),
        message_counts=_jsonable(dict(sorted((getattr(flight, "message_counts", {}) or {}).items()))),
        timings=timings,
    )
