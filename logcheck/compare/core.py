"""Groups of logs per cable -> per-flight exponents -> statistics against a baseline cable.

The entry point is :func:`compare_groups`, which returns the typed
:class:`~logcheck.compare.result.ComparisonResult`; :func:`summarize` does the
statistics on result dicts that are already available (what ``compare_groups``
does after the analyses), so it can be used on ``results.json`` files produced
elsewhere.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from .._jsonutil import to_jsonable
from ..cache import ResultCache, cache_key
from ..errors import LogcheckError
from .group_cache import get_group, get_shared, put_group, put_shared, shared_keys
from .inputs import Group
from .result import (COMPARE_SCHEMA, CellCounts, ChannelStats, ComparisonResult, ComparisonSettings, FailedLog,
                     FlightRecord, GroupSummary, LogStatus, OverallChange, PhaseStats, RunInfo, RunLog, VsBaseline)
from .runner import DEFAULT_ANALYZER, Task, TaskOutcome, analyzer_name, options_dict, run_tasks
from . import stats as S

__all__ = ["COMPARE_SCHEMA", "ComparisonResult", "compare_groups", "model_predictions", "summarize"]

_MAX_TRACE = 2000  # points kept per takeoff displacement trace (the analysis gives <= 500)

TEST_DESCRIPTION = (
    "Per-channel changes: two-sided Mann-Whitney U test of the group's per-flight exponents against the "
    "baseline's (exact for small samples without ties), Holm-adjusted over the six channels of each "
    "group x phase; significant when the adjusted p < alpha. Overall stability change (sum of |% change| "
    "over channels, Tang et al. 2024): label-permutation test of that statistic (exact when possible, "
    "otherwise seeded Monte Carlo). Means carry percentile bootstrap CIs over flights (seeded)."
)


def _with_option(options: Any, **kw) -> Any:
    """``options`` (an ``AnalysisOptions``, a dict or None) with the given fields replaced."""
    if dataclasses.is_dataclass(options) and not isinstance(options, type):
        return dataclasses.replace(options, **kw)
    return dict(options or {}, **kw)


def _with_density(options: Any, density: float | None) -> Any:
    return options if density is None else _with_option(options, cable_density_g_cm3=density)


def _preprocessing(options: Any) -> dict:
    """The channel preprocessing the options ask for (the defaults for a plain dict)."""
    from ..series import DEFAULT_PREPROCESSING

    return options.channel_preprocessing() if hasattr(options, "channel_preprocessing") else dict(DEFAULT_PREPROCESSING)


def _opt(options: Any, name: str, default=None):
    if options is None:
        return default
    if isinstance(options, dict):
        return options.get(name, default)
    return getattr(options, name, default)


def compare_groups(
    groups: Sequence[Group],
    baseline: str | None = None,
    options: Any = None,
    *,
    analyzer: str | Callable = DEFAULT_ANALYZER,
    cache: ResultCache | bool | None = True,
    jobs: int | None = None,
    scheduler: Any = None,
    progress: Callable[[int, int, str], None] | None = None,
    seed: int = 0,
    n_boot: int = 2000,
    n_perm: int = 2000,
    alpha: float = 0.05,
    ci_level: float = 0.95,
    model: bool = True,
    model_method: str | None = None,
    share_parameters: bool = True,
    quantity: str = "lambda_s",
) -> ComparisonResult:
    """Analyse every log of every group (cached, in parallel) and compare the groups with the baseline.

    Parameters
    ----------
    groups : sequence of Group
        At least two cables; labels unique.
    baseline : str, optional
        Label of the reference cable; default the first group.
    options : AnalysisOptions or dict, optional
        Base analysis options; each group's density replaces
        ``cable_density_g_cm3`` when known.  Default ``AnalysisOptions(model=False)``:
        the comparison predicts with the model once per cable, not once per log.
    analyzer : "module:function" or callable
        Default :func:`logcheck.analysis.analyze_log`.
    cache : ResultCache, True (default location) or False/None (no caching)
    jobs, scheduler, progress
        See :func:`logcheck.compare.runner.run_tasks`.
    seed, n_boot, n_perm, alpha, ci_level
        Statistics settings (see :mod:`logcheck.compare.stats`).
    model : bool
        Add the tethered model's prediction per group (needs known densities).
    model_method : str, optional
        ``phase_spectrum`` method; default the analysis options' ``model_method``
        or ``"spectrum"``.
    share_parameters : bool
        Choose the local-stability parameters once per (phase type, channel) from the
        pooled segments of every log of every group and analyse every log with them
        (:func:`logcheck.stability.shared_estimator_config`), unless the options already
        fix them.  A cable difference is then not a difference of parameter choices.
        The shared choice is part of every log's cache key: adding a log re-analyses all.
    quantity : str
        The per-flight exponent compared (:data:`logcheck.compare.stats.QUANTITIES`).

    Returns
    -------
    ComparisonResult
        Typed (:mod:`logcheck.compare.result`); ``to_dict()`` is the ``comparison.json`` content.
    """
    t0 = time.perf_counter()
    groups = list(groups)
    _check_groups(groups, baseline)
    options, cache = _defaults(options, analyzer, cache)
    kept: dict = {}
    keys = pooled_cached = None
    if share_parameters and analyzer == DEFAULT_ANALYZER and _opt(options, "estimator_config") is None:
        options, kept, keys, pooled_cached = _shared_parameters_cached(groups, options, cache, seed)
    tasks = [Task(e.path, g.label, _with_density(options, g.density_g_cm3)) for g in groups for e in g.entries]
    outcomes = run_tasks(tasks, analyzer=analyzer, cache=cache, jobs=jobs, scheduler=scheduler, progress=progress)
    run = _run_info(outcomes, analyzer, cache, jobs, scheduler, time.perf_counter() - t0)
    res = _summary(
        groups, outcomes, baseline=baseline, options=options, seed=seed, n_boot=n_boot, n_perm=n_perm,
        alpha=alpha, ci_level=ci_level, model=model, model_method=model_method, cache=cache, quantity=quantity,
        jobs=1 if scheduler is not None else (jobs or os.cpu_count()),
    )
    res.group_pooled = pooled_cached if pooled_cached is not None else _pooled_and_cached(
        groups, kept, options, seed, jobs if scheduler is None else 1, cache, keys)
    res.spectrum = to_jsonable(group_spectra(groups, outcomes)) if _opt(options, "spectrum") else {
        "requested": False, "reason": "not requested (compare --spectrum)", "groups": {}}
    res.run = run
    res.warnings.extend(o.extra["warning"] for o in outcomes if o.extra.get("warning"))
    res.outcomes = outcomes
    return res


def _defaults(options: Any, analyzer, cache) -> tuple[Any, ResultCache | None]:
    """The analysis options and the cache that ``compare_groups``' defaults mean."""
    if options is None and analyzer == DEFAULT_ANALYZER:
        from ..analysis import AnalysisOptions  # the analysis engine's defaults

        # the comparison makes its own model predictions per cable, once, instead of once per log
        options = AnalysisOptions(model=False)
    if cache is True:
        cache = ResultCache()
    elif cache is False:
        cache = None
    return options, cache


def _pooled_and_cached(groups: Sequence[Group], kept: dict, options: Any, seed: int, jobs: int | None,
                       cache: ResultCache | None, keys) -> dict:
    """``group_pooled`` (strict JSON), each group's cells also put into the group cache."""
    pooled = to_jsonable(_group_pooled(groups, kept, options, seed, jobs))
    for g in groups if keys is not None else ():
        put_group(cache, keys, g.label, pooled.get(g.label, {}))
    return pooled


def _run_info(outcomes: Sequence[TaskOutcome], analyzer, cache, jobs, scheduler, elapsed: float) -> RunInfo:
    """The ``run`` entry: how the analyses ran (workers, cache, per-log status and seconds)."""
    return RunInfo(
        jobs=jobs,
        scheduler=None if scheduler is None else (scheduler if isinstance(scheduler, str) else type(scheduler).__name__),
        analyser=analyzer_name(analyzer),
        code_fingerprint=_fingerprint(),
        analysed=sum(o.status == "analysed" for o in outcomes),
        cached=sum(o.status == "cached" for o in outcomes),
        failed=sum(o.status == "failed" for o in outcomes),
        analysis_seconds=sum(o.seconds for o in outcomes),
        elapsed_s=elapsed,
        # counters only: the cache's folder is a local path that does not belong in a shareable report
        cache=to_jsonable({k: v for k, v in cache.stats().items() if k != "directory"}) if cache is not None
        else {"enabled": False},
        logs=[RunLog(path=str(o.task.path), group=o.task.group, status=o.status, seconds=o.seconds) for o in outcomes],
    )


def group_spectra(groups: Sequence[Group], outcomes: Sequence[TaskOutcome]) -> dict:
    """Per cable group and phase: the measured state-space spectra of its logs and the closed-loop model's.

    Each log's analysis (``analyze --spectrum``) measured its spectrum and computed the
    closed-loop model for its cable; here they are set side by side: per exponent the mean,
    minimum and maximum over the group's logs, each log's values and CI, and the model's
    spectrum (the same for every log of a group with one density; the first is kept and a
    differing one is flagged).
    """
    out: dict[str, Any] = {}
    for g in groups:
        phases: dict[str, dict] = {}
        for o in outcomes:
            if o.task.group != g.label or o.result is None:
                continue
            for ph, e in (((o.result.get("spectrum") or {}).get("phases")) or {}).items():
                rec = phases.setdefault(ph, {"logs": [], "model_closed_loop": None, "model_density_g_cm3": None,
                                             "notes": [], "model_logged": []})
                ex = [float(v) for v in (e.get("exponents") or [])]
                rec["logs"].append({"name": o.task.path.name, "exponents": ex,
                                    "ci_low": e.get("ci_low") or [], "ci_high": e.get("ci_high") or [],
                                    "n_reference_points": e.get("n_reference_points"),
                                    "reason": e.get("reason") or (None if ex else "; ".join(e.get("warnings") or []))})
                ml = e.get("model_logged")
                if ml:
                    rec["model_logged"].append({"name": o.task.path.name, "draws_mean": ml.get("draws_mean") or [],
                                                "limit": ml.get("exponents") or [], "z": ml.get("z") or [],
                                                "agrees": bool(ml.get("agrees"))})
                mdl = e.get("model_closed_loop")
                if mdl and rec["model_closed_loop"] is None:
                    rec["model_closed_loop"], rec["model_density_g_cm3"] = list(mdl), e.get("density_g_cm3")
                elif mdl and e.get("density_g_cm3") != rec["model_density_g_cm3"]:
                    rec["notes"].append(f"{o.task.path.name}: its model used {e.get('density_g_cm3')} g/cm^3")
        for rec in phases.values():
            sets = [lg["exponents"] for lg in rec["logs"] if lg["exponents"]]
            n = min((len(v) for v in sets), default=0)
            cols = [[v[i] for v in sets] for i in range(n)]
            rec["n_logs"] = len(sets)
            rec["mean"] = [sum(c) / len(c) for c in cols]
            rec["min"] = [min(c) for c in cols]
            rec["max"] = [max(c) for c in cols]
            _summarise_predictions(rec)
        out[g.label] = {"density_g_cm3": g.density_g_cm3, "phases": phases}
    return {"requested": True, "groups": out,
            "definition": "measured: each log's Lyapunov spectrum of the logged rigid-body state (analyze --spectrum), "
                          "sorted; mean/min/max over the group's logs per exponent; model_closed_loop: the tethered "
                          "model flown by the ArduCopter-like controller for the group's cable; model_logged (hover): "
                          "the same model linearised with the mission's disturbances, its prediction of each log's "
                          "measured spectrum (logcheck.sim.linear)"}


def _summarise_predictions(rec: dict) -> None:
    """The model's predictions of the measured spectra (hover), summarised over a group's logs.

    ``model_logged`` stays the per-log list; ``model_logged_mean`` is the mean over the logs of the
    predicted measured exponents (each log's own length and estimator settings), ``model_logged_limit``
    the first log's limit on an endless log, ``n_agree`` how many logs agree with their prediction.
    """
    preds = rec.get("model_logged") or []
    if not preds:
        rec.pop("model_logged", None)
        return
    n = min(len(p["draws_mean"]) for p in preds)
    rec["model_logged_mean"] = [sum(p["draws_mean"][i] for p in preds) / len(preds) for i in range(n)]
    rec["model_logged_limit"] = list(preds[0]["limit"])
    rec["n_agree"] = sum(1 for p in preds if p["agrees"])
    rec["n_predicted"] = len(preds)


def _shared_parameters_cached(groups: Sequence[Group], options: Any, cache, seed: int):
    """``(options, kept, keys, pooled)``: the shared choice and, when every group's pooled cells are cached,
    those cells (then no log is read here and ``kept`` is empty; see :mod:`logcheck.compare.group_cache`)."""
    from .. import __version__

    keys = shared_keys(groups, _preprocessing(options), _opt(options, "segment"), _opt(options, "min_samples"),
                       n_boot=_opt(options, "n_boot", 200), local_surrogates=_opt(options, "local_surrogates"),
                       seed=seed, version=f"{__version__}+{_fingerprint()}") if cache is not None else None
    cfg = get_shared(cache, keys)
    pooled = {g.label: get_group(cache, keys, g.label) for g in groups} if cfg is not None else {}
    if cfg is not None and all(v is not None for v in pooled.values()):
        return _with_option(options, estimator_config=cfg), {}, keys, {k: v for k, v in pooled.items() if v}
    options, kept = _with_shared_parameters(groups, options)
    put_shared(cache, keys, _opt(options, "estimator_config"))
    return options, kept, keys, None


def _with_shared_parameters(groups: Sequence[Group], options: Any) -> Any:
    """``options`` with ``estimator_config`` set to the choice shared by all groups."""
    from ..stability import shared_estimator_config

    cfg, kept = shared_estimator_config([e.path for g in groups for e in g.entries], _preprocessing(options),
                                        _opt(options, "segment"), _opt(options, "min_samples"), keep_segments=True)
    return _with_option(options, estimator_config=cfg), kept


def _group_pooled(groups: Sequence[Group], kept: dict, options: Any, seed: int, jobs: int | None) -> dict:
    """``{label: {phase: {channel: cell}}}``: every segment of every flight of a group pooled (shared parameters).

    A group with one flight still gets an interval (segments and blocks are resampled).
    Empty when the parameters were not shared (nothing was pooled across logs).
    """
    from ..analysis import task_seed
    from ..stability import apply_fdr, group_tasks, run_local_task

    cfg = _opt(options, "estimator_config")
    if not kept or not isinstance(cfg, dict):
        return {}
    prep = _preprocessing(options)
    tasks = group_tasks({g.label: [e.path for e in g.entries] for g in groups}, kept, cfg, prep,
                        seed_for=lambda k: task_seed(seed, k), n_boot=int(_opt(options, "n_boot", 200) or 200),
                        n_surrogates=_opt(options, "local_surrogates"))
    results: dict[str, dict] = {}
    if (jobs or 1) > 1 and len(tasks) > 1:
        from .._parallel import process_pool

        with process_pool(min(int(jobs), len(tasks))) as pool:
            for key, out, _ in pool.map(run_local_task, *zip(*tasks)):
                results[key] = out
    else:
        for t in tasks:
            key, out, _ = run_local_task(*t)
            results[key] = out
    out: dict[str, dict] = {}
    for key, cell in results.items():
        _, label, phase, ch = key.split("/", 3)
        cell.pop("divergence_curve", None)
        cell["parameters_shared"] = True
        out.setdefault(label, {}).setdefault(phase, {})[ch] = cell
    for label, phases in out.items():
        apply_fdr({(p, c): v for p, d in phases.items() for c, v in d.items()})
    return out


def _cell_counts(res: dict) -> dict:
    """Per-flight pooled local-stability cells of one analysis: with lambda_S, significant, refused."""
    n = with_s = sig = refused = 0
    for fl in res.get("flights") or []:
        for chans in ((fl.get("pooled") or {}) if isinstance(fl, dict) else {}).values():
            for c in (chans or {}).values():
                if not isinstance(c, dict):
                    continue
                n += 1
                if c.get("lambda_s") is not None:
                    with_s += 1
                    sig += bool(c.get("significant"))
                elif c.get("n_segments"):
                    refused += 1
    return {"cells": n, "with_lambda_s": with_s, "significant": sig, "refused": refused}


def _fingerprint() -> str:
    from ..cache import code_fingerprint

    return code_fingerprint()[:16]


def _check_groups(groups: Sequence[Group], baseline: str | None) -> None:
    labels = [g.label for g in groups]
    if len(set(labels)) != len(labels):
        dup = sorted({x for x in labels if labels.count(x) > 1})
        raise LogcheckError(f"groups: duplicate label(s) {', '.join(dup)}")
    if len(groups) < 2:
        raise LogcheckError("groups: a comparison needs at least two cable groups "
                            f"(got {len(groups)}: {', '.join(labels) or 'none'})")
    for g in groups:
        if not g.entries:
            raise LogcheckError(f"group {g.label}: no logs")
    if baseline is not None and baseline not in labels:
        raise LogcheckError(f"--baseline {baseline}: no group labelled so (groups: {', '.join(labels)})")


def _trace(disp: dict | None) -> dict | None:
    """A bounded, numeric copy of a takeoff displacement trace (or None)."""
    if not isinstance(disp, dict):
        return None
    out = {}
    for k in ("t_s", "x_m", "y_m"):
        v = disp.get(k)
        if not isinstance(v, list):
            return None
        vals = []
        for x in v[:_MAX_TRACE]:
            vals.append(float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None)
        out[k] = vals
    n = min(len(out["t_s"]), len(out["x_m"]), len(out["y_m"]))
    return {k: v[:n] for k, v in out.items()} if n else None


def _max_abs(vals: list | None) -> float | None:
    if not vals:
        return None
    fin = [abs(v) for v in vals if v is not None]
    return max(fin) if fin else None


def summarize(
    groups: Sequence[Group],
    outcomes: Sequence[TaskOutcome],
    baseline: str | None = None,
    options: Any = None,
    *,
    seed: int = 0,
    n_boot: int = 2000,
    n_perm: int = 2000,
    alpha: float = 0.05,
    ci_level: float = 0.95,
    model: bool = True,
    model_method: str | None = None,
    cache: ResultCache | None = None,
    jobs: int | None = 1,
    quantity: str = "lambda_s",
) -> dict:
    """The comparison dict (``comparison.json`` layout, without ``group_pooled``, ``spectrum`` and ``run``).

    Deterministic for given inputs and ``seed`` (one ``numpy`` Generator per
    group x phase x channel, seeded from ``seed`` and the position).
    ``ComparisonResult.from_dict`` gives its typed form.
    """
    return _summary(groups, outcomes, baseline, options, seed=seed, n_boot=n_boot, n_perm=n_perm, alpha=alpha,
                    ci_level=ci_level, model=model, model_method=model_method, cache=cache, jobs=jobs,
                    quantity=quantity).to_dict()


def _summary(groups: Sequence[Group], outcomes: Sequence[TaskOutcome], baseline: str | None, options: Any, *,
             seed: int, n_boot: int, n_perm: int, alpha: float, ci_level: float, model: bool,
             model_method: str | None, cache: ResultCache | None, jobs: int | None,
             quantity: str) -> ComparisonResult:
    """:func:`summarize` as a typed result (``group_pooled``, ``spectrum`` and ``run`` left None)."""
    from .._versions import versions

    groups = [dataclasses.replace(g) for g in groups]  # densities may be filled in below: not the caller's objects
    _check_groups(groups, baseline)
    labels = [g.label for g in groups]
    baseline = baseline if baseline is not None else labels[0]
    by_group: dict[str, list[TaskOutcome]] = {lab: [] for lab in labels}
    for o in outcomes:
        by_group.setdefault(o.task.group, []).append(o)
    read = {g.label: _read_group(g, by_group[g.label], quantity) for g in groups}
    failed = [f for g in groups for f in read[g.label].failed]
    flights_out = [f for g in groups for f in read[g.label].flights]
    warnings = [w for w in (_assign_density(g, read[g.label].densities) for g in groups) if w is not None]
    warnings += _shared_sidecar_warnings(groups)  # one simulated flight in two formats would count twice
    matrix = {g.label: read[g.label].matrix for g in groups}
    settings = _StatSettings(seed, n_boot, n_perm, alpha, ci_level)
    stats_out = {g.label: {p: _phase_stats(matrix[g.label][p], matrix[baseline][p], g.label != baseline,
                                           (seed, gi, pi), settings)
                           for pi, p in enumerate(S.PHASES)}
                 for gi, g in enumerate(groups)}
    _common_overall(groups, baseline, stats_out)
    displacement = _displacement_stats(groups, baseline, flights_out, seed, n_boot, ci_level, alpha)
    if model:
        model_out = model_predictions(groups, baseline, options, method=model_method, cache=cache, jobs=jobs)
    else:
        model_out = {"available": False, "reason": "disabled (--no-model)"}
    return ComparisonResult(
        schema=COMPARE_SCHEMA,
        versions=to_jsonable(versions()),
        baseline=baseline,
        phases=list(S.PHASES),
        channels=list(S.CHANNELS),
        settings=_settings_record(settings, options, quantity),
        groups=[_group_record(g, baseline, read[g.label]) for g in groups],
        failed=failed,
        stats=stats_out,
        displacement=to_jsonable(displacement),
        model=to_jsonable(model_out),
        flights=flights_out,
        warnings=warnings,
    )


@dataclass
class _GroupRead:
    """What one group's analysis outcomes give, in the order of its logs.

    ``logs`` is the per-log status list, ``failed`` the failed logs,
    ``flights`` one record per flight, ``ids`` the flight ids (all in ``comparison.json`` form),
    ``matrix`` per phase the ``(n_flights, n_channels)`` exponents (NaN where
    missing) and ``densities`` the ``(density, source)`` pairs the analyses used.
    """

    logs: list[LogStatus]
    failed: list[FailedLog]
    flights: list[FlightRecord]
    ids: list[str]
    matrix: dict
    densities: set


def _read_group(g: Group, outcomes: Sequence[TaskOutcome], quantity: str) -> _GroupRead:
    """Per-log status, per-flight records and the exponent matrices of one group."""
    import numpy as np

    rows: dict[str, list[list[float]]] = {p: [] for p in S.PHASES}
    out = _GroupRead(logs=[], failed=[], flights=[], ids=[], matrix={}, densities=set())
    for o in outcomes:
        entry = LogStatus(path=str(o.task.path), name=o.task.path.name,
                          status="failed" if o.status == "failed" else "ok",
                          sha256=o.sha256, error=o.error, n_flights=0)
        if o.status == "failed" or o.result is None:
            out.failed.append(FailedLog(group=g.label, path=str(o.task.path), name=o.task.path.name,
                                        error=o.error or "no result"))
            out.logs.append(entry)
            continue
        res = o.result
        cable = ((res.get("summary") or {}).get("cable") or {}) if isinstance(res.get("summary"), dict) else {}
        if isinstance(cable.get("density_g_cm3"), (int, float)):
            out.densities.add((float(cable["density_g_cm3"]), str(cable.get("source"))))
        fv = S.flight_values(res, quantity=quantity)
        entry.cells = CellCounts(**_cell_counts(res))
        entry.n_flights = len(fv)
        entry.analysis_warnings = [str(w)[:300] for w in ((res.get("summary") or {}).get("warnings") or [])][:50]
        if not fv:
            entry.note = "no flight found in this log"
        out.logs.append(entry)
        for rec in fv:
            fid = f"{o.task.path.name}#{rec['flight']}"
            out.ids.append(fid)
            for p in S.PHASES:
                rows[p].append([np.nan if rec["values"][p][c] is None else rec["values"][p][c] for c in S.CHANNELS])
            out.flights.append(_flight_record(g, o, rec, fid))
    out.matrix = {p: (np.array(rows[p], dtype=float).reshape(-1, len(S.CHANNELS))) for p in S.PHASES}
    return out


def _flight_record(g: Group, o: TaskOutcome, rec: dict, fid: str) -> FlightRecord:
    """The ``flights`` entry of one flight: its exponents and the largest takeoff displacements."""
    tr = _trace(rec["takeoff_displacement"])
    return FlightRecord(
        group=g.label, log=o.task.path.name, path=str(o.task.path), flight=to_jsonable(rec["flight"]),
        id=fid, start_s=to_jsonable(rec["start_s"]), phases_present=rec["phases_present"],
        exponents=to_jsonable(rec["values"]), reasons=to_jsonable(rec["reasons"]),
        takeoff_max_abs_x_m=_max_abs(tr["x_m"]) if tr else None,
        takeoff_max_abs_y_m=_max_abs(tr["y_m"]) if tr else None,
        takeoff_displacement=tr,
    )


def _assign_density(g: Group, densities: set) -> str | None:
    """Give ``g`` the cable density its analyses agree on, when it has none; a warning when they disagree."""
    if g.density_g_cm3 is None and len(densities) == 1:
        d, src = densities.pop()
        g.density_g_cm3, g.density_source = d, f"analysis ({src})"
    elif g.density_g_cm3 is None and len(densities) > 1:
        return (f"group {g.label}: its logs were analysed with different cable densities "
                f"({', '.join(sorted(f'{d:g}' for d, _ in densities))}); no model prediction")
    return None


def _shared_sidecar_warnings(groups: Sequence[Group]) -> list[str]:
    """Warn about logs of a group that share a truth sidecar (the .bin and .tlog of one simulated flight)."""
    from ..truth import sidecar_path

    warnings = []
    for g in groups:
        seen: dict[str, str] = {}
        for e in g.entries:
            sc = sidecar_path(e.path)
            if sc is None:
                continue
            key = str(sc.resolve())
            if key in seen:
                warnings.append(f"group {g.label}: {seen[key]} and {e.path.name} share the truth sidecar "
                                f"{sc.name} (one simulated flight in two formats?): its flights count twice")
            else:
                seen[key] = e.path.name
    return warnings


@dataclass(frozen=True)
class _StatSettings:
    """The statistics' settings: seed, bootstrap and permutation draws, significance level, CI level."""

    seed: int
    n_boot: int
    n_perm: int
    alpha: float
    ci_level: float


def _phase_stats(X, B, against_baseline: bool, pos: tuple, st: _StatSettings) -> PhaseStats:
    """Statistics of one group x phase: per channel, and (not for the baseline) the overall change.

    ``X`` and ``B`` are the group's and the baseline's ``(n_flights,
    n_channels)`` exponents; ``pos`` = ``(seed, group index, phase index)``
    seeds one generator per channel (and one for the permutation test).
    """
    import numpy as np

    chans, pvals = {}, []
    for ci, c in enumerate(S.CHANNELS):
        rng = np.random.default_rng([*pos, ci])
        chans[c] = rec = _channel_stats(X[:, ci], rng, st)
        if against_baseline:
            rec.vs_baseline = _vs_baseline(X[:, ci], B[:, ci], rec.mean, rng, st)
            pvals.append(rec.vs_baseline.p_value)
    phase_rec = PhaseStats(channels=chans, n_flights=int(X.shape[0]))
    if against_baseline:
        for c, pa in zip(S.CHANNELS, S.holm(pvals)):
            vb = chans[c].vs_baseline
            vb.p_holm = pa
            vb.significant = None if pa is None else bool(pa < st.alpha)
        phase_rec.overall = _overall_change(chans, X, B, np.random.default_rng([*pos, 99]), st)
    return phase_rec


def _channel_stats(col, rng, st: _StatSettings) -> ChannelStats:
    """Count, mean with its bootstrap CI, median, std and values of one channel's per-flight exponents."""
    import numpy as np

    fin = col[np.isfinite(col)]
    n = int(fin.size)
    lo, hi = S.bootstrap_mean_ci(fin, rng, st.n_boot, st.ci_level)
    return ChannelStats(
        n=n, n_missing=int(col.size - n), mean=_finite(float(fin.mean())) if n else None,
        median=_finite(float(np.median(fin))) if n else None,
        std=_finite(float(fin.std(ddof=1))) if n > 1 else None,
        ci_low=_finite(lo), ci_high=_finite(hi),
        values=[None if not math.isfinite(v) else float(v) for v in col],
        note=None if n >= 2 else (
            "no flight with an estimate" if n == 0 else "one flight: no CI and no significance claim"),
    )


def _finite(v: float | None) -> float | None:
    """``v``, or None when it is not finite (as strict JSON has it)."""
    return v if v is None or math.isfinite(v) else None


def _vs_baseline(col, bcol, mean, rng, st: _StatSettings) -> VsBaseline:
    """One channel against the baseline: % change with its bootstrap CI, difference, Mann-Whitney test."""
    import numpy as np

    fin = col[np.isfinite(col)]
    bfin = bcol[np.isfinite(bcol)]
    bmean = float(bfin.mean()) if bfin.size else None
    pct = S.pct_change(mean, bmean, S.PCT_FLOOR)
    plo, phi = S.bootstrap_pct_change_ci(fin, bfin, rng, st.n_boot, st.ci_level)
    mw = S.mann_whitney(fin, bfin)
    note = mw["note"]
    if pct is None and mean is not None and bmean is not None:
        note = f"baseline mean is 0 (|mean| <= {S.PCT_FLOOR:g} 1/s): percentage change undefined"
    return VsBaseline(
        baseline_mean=_finite(bmean), pct_change=_finite(pct), arrow=S.arrow(pct),
        pct_ci_low=_finite(plo), pct_ci_high=_finite(phi),
        difference=_finite(mean - bmean) if mean is not None and bmean is not None else None,
        p_value=mw["p_value"], u=mw["u"], test_method=mw["method"],
        min_attainable_p=mw["min_attainable_p"],
        n_group=mw["n_group"], n_baseline=mw["n_baseline"], note=note,
    )


def _overall_change(chans: dict, X, B, rng, st: _StatSettings) -> OverallChange:
    """The phase's overall change over the channels with a % change, with its permutation test.

    :func:`_common_overall` later restricts it to the channel set shared by every group.
    """
    import numpy as np

    ov = S.overall_permutation_test(X, B, rng, st.n_perm)
    used = [c for c in S.CHANNELS if chans[c].vs_baseline.pct_change is not None]
    total = sum(abs(chans[c].vs_baseline.pct_change) for c in used) if used else None
    signed = sum(chans[c].vs_baseline.pct_change for c in used) if used else None
    return OverallChange(
        overall_change_pct=total,
        signed_sum_pct=signed,
        channels_used=used,
        direction=_direction(signed),
        p_value=ov["p_value"], n_perm=ov["n_perm"], exact=ov["exact"],
        significant=None if ov["p_value"] is None else bool(ov["p_value"] < st.alpha),
        n_group=int(np.isfinite(X).any(axis=1).sum()) if X.size else 0,
        n_baseline=int(np.isfinite(B).any(axis=1).sum()) if B.size else 0,
        note=ov["note"],
    )


def _direction(signed: float | None) -> str | None:
    """What the sign of the signed sum of % changes says (> 0: less stable)."""
    return None if signed is None else ("less stable" if signed > 0 else "more stable" if signed < 0 else "unchanged")


def _settings_record(st: _StatSettings, options: Any, quantity: str) -> ComparisonSettings:
    """The ``settings`` entry of ``comparison.json``: the statistics' settings and what they mean."""
    return ComparisonSettings(
        seed=to_jsonable(st.seed), n_boot=to_jsonable(st.n_boot), n_perm=to_jsonable(st.n_perm),
        alpha=to_jsonable(st.alpha), ci_level=to_jsonable(st.ci_level),
        test=TEST_DESCRIPTION,
        pct_change="100 * (mean_group - mean_baseline) / |mean_baseline| of per-flight exponents "
                   f"(undefined when |mean_baseline| <= {S.PCT_FLOOR:g} 1/s; same rule for the model)",
        pct_floor_1_s=S.PCT_FLOOR,
        overall="over one channel set per phase, the same for every group (channels with a % change in "
                "every group, baseline CI not covering 0): signed_sum_pct = the paper's signed sum of % "
                "changes (Tang et al. 2024, Tables 2-4; > 0: less stable); sum_abs_pct (= "
                "overall_change_pct) = the sum of magnitudes, the size of the change",
        quantity=quantity,
        estimator_config="shared by every log and group (analysis options' estimator_config)"
                         if _opt(options, "estimator_config") is not None else "per log",
        per_flight="a flight's exponent per phase and channel is the duration-weighted mean over its "
                   "segments of that phase; flights without an estimate are missing, not zero",
        analysis_options=options_dict(options) if options is not None else None,
    )


def _group_record(g: Group, baseline: str, read: _GroupRead) -> GroupSummary:
    """The ``groups`` entry of one group: its description, logs, flights and cell counts."""
    cells = [e.cells for e in read.logs if e.cells is not None]
    return GroupSummary(**to_jsonable(g.to_dict()), baseline=g.label == baseline, n_logs=len(g.entries),
                        n_logs_ok=sum(1 for e in read.logs if e.status != "failed"),
                        n_flights=len(read.ids), flights=read.ids, log_status=read.logs,
                        cells=CellCounts(**{k: sum(getattr(c, k) for c in cells)
                                            for k in ("cells", "with_lambda_s", "significant", "refused")}))


def _common_overall(groups, baseline, stats_out) -> None:
    """Overall change of every group over ONE channel set per phase (defined for every group), in place.

    Channels whose baseline mean is not distinguishable from zero are flagged and left out, so that a
    near-zero baseline cannot turn into a 1,000 % change.
    """
    others = [g.label for g in groups if g.label != baseline]
    for p in S.PHASES:
        base = stats_out[baseline][p].channels
        flagged = [c for c in S.CHANNELS
                   if base[c].ci_low is not None and base[c].ci_low <= 0 <= base[c].ci_high]
        common = [c for c in S.CHANNELS if c not in flagged
                  and all(stats_out[g][p].channels[c].vs_baseline.pct_change is not None for g in others)]
        for g in others:
            chans = stats_out[g][p].channels
            for c in flagged:
                chans[c].vs_baseline.baseline_ci_covers_zero = True
            ov = stats_out[g][p].overall
            if ov is None:
                continue
            pcts = [chans[c].vs_baseline.pct_change for c in common]
            ov.channels_used = common
            ov.channels_flagged_near_zero_baseline = flagged
            ov.signed_sum_pct = sum(pcts) if pcts else None
            ov.sum_abs_pct = sum(abs(v) for v in pcts) if pcts else None
            ov.overall_change_pct = ov.sum_abs_pct
            ov.direction = _direction(ov.signed_sum_pct)


def _displacement_stats(groups, baseline, flights, seed, n_boot, ci_level, alpha) -> dict:
    """Group statistics of the largest |x| and |y| displacement during takeoff (the paper's Fig. 15)."""
    import numpy as np

    def col(label: str, k: str):
        return np.array([getattr(f, k) for f in flights if f.group == label and getattr(f, k) is not None],
                        dtype=float)

    base = {k: col(baseline, k) for k in ("takeoff_max_abs_x_m", "takeoff_max_abs_y_m")}
    out: dict[str, Any] = {}
    for gi, g in enumerate(groups):
        rec = {}
        for ki, k in enumerate(("takeoff_max_abs_x_m", "takeoff_max_abs_y_m")):
            vals = col(g.label, k)
            rng = np.random.default_rng([seed, gi, 7, ki])
            mean = float(vals.mean()) if vals.size else None
            lo, hi = S.bootstrap_mean_ci(vals, rng, n_boot, ci_level)
            r = {"n": int(vals.size), "mean": mean, "ci_low": lo, "ci_high": hi}
            if g.label != baseline:
                bmean = float(base[k].mean()) if base[k].size else None
                pct = S.pct_change(mean, bmean, S.PCT_FLOOR)
                mw = S.mann_whitney(vals, base[k])
                r.update(pct_change=pct, arrow=S.arrow(pct), p_value=mw["p_value"], note=mw["note"],
                         significant=None if mw["p_value"] is None else bool(mw["p_value"] < alpha))
            rec[k] = r
        out[g.label] = rec
    return out


def _model_overrides(g: Group) -> dict:
    """Cable properties of a group that override the model parameter set (``load_params(overrides=...)``)."""
    ov = {}
    if g.length_m is not None:
        ov["cable.length_m"] = g.length_m
    if g.cross_section_m2 is not None:
        ov["cable.cross_section_m2"] = g.cross_section_m2
    return ov


def model_task(preset, path, overrides: dict, phase: str, density: float, method: str) -> tuple[str, Any]:
    """One model prediction: ``phase_spectrum(load_params(preset, path, overrides), phase, density, method).per_channel``.

    Top-level so it can run in a worker process; returns ``("ok", per_channel)`` or ``("error", message)``.
    """
    try:
        from .. import model as M

        params = M.load_params(preset=preset, path=path, overrides=overrides or None)
        spec = M.phase_spectrum(params, phase, density, method=method)
        out = {"per_channel": to_jsonable(dict(spec.per_channel)), "status": getattr(spec, "status", None),
               "warnings": [str(w)[:300] for w in (getattr(spec, "warnings", None) or [])][:10]}
        out.update(_history(spec))
        return "ok", out
    except Exception as exc:  # noqa: BLE001 - reported as a warning, the comparison goes on
        return "error", " ".join(f"{type(exc).__name__}: {exc}".split())[:300]


#: Rows of a model's convergence history kept per cable and phase (for the Figs. 8-10 panels).
MAX_HISTORY_ROWS = 300


def _history(spec) -> dict:
    """The running estimates of the paper's six per-channel exponents (``history_t``, ``history``), decimated."""
    import numpy as np

    ht, h = getattr(spec, "history_t", None), getattr(spec, "history", None)
    if ht is None or h is None:
        return {}
    ht, h = np.asarray(ht, dtype=float), np.asarray(h, dtype=float)
    if h.ndim != 2 or h.shape[0] != ht.size or ht.size == 0:
        return {}
    from ..analysis.result import _decimate

    keep = _decimate(ht.size, MAX_HISTORY_ROWS)
    return {"history_t": to_jsonable(ht[keep].tolist()),
            "history": to_jsonable(h[keep][:, :len(S.CHANNELS)].tolist())}


def model_predictions(groups: Sequence[Group], baseline: str, options: Any = None, *,
                      method: str | None = None, cache: ResultCache | None = None,
                      phases: Sequence[str] = S.PHASES, jobs: int | None = 1) -> dict:
    """The tethered model's per-phase, per-channel exponents for each group's cable.

    For each group with a known density and each phase this is exactly
    ``logcheck.model.phase_spectrum(load_params(preset, path, overrides), phase, density, method=method).per_channel``
    with the parameter set named by the analysis options (``params_preset``,
    ``params_path``) and, as ``overrides``, the group's ``cable.length_m`` /
    ``cable.cross_section_m2`` when the manifest gives them.  Added: the
    percentage change against the baseline cable and the overall (sum of |%|)
    change.  Predictions are cached like analyses; misses run in ``jobs``
    processes.
    """
    preset, ppath = _opt(options, "params_preset"), _opt(options, "params_path")
    try:
        from .. import model as M

        base_params = M.load_params(preset=preset, path=ppath)
    except Exception as exc:  # noqa: BLE001 - the model module may be absent or the preset invalid
        return {"available": False, "reason": " ".join(f"model unavailable: {type(exc).__name__}: {exc}".split())[:300],
                "groups": {}, "warnings": []}
    method = method or _opt(options, "model_method") or "spectrum"
    from .. import __version__
    from ..cache import code_fingerprint

    version = f"{__version__}+{code_fingerprint()[:16]}"

    pdict = to_jsonable(base_params.to_dict()) if hasattr(base_params, "to_dict") else repr(base_params)
    warnings: list[str] = []
    wanted: list[tuple[str, str, dict, float, str]] = []  # (label, phase, overrides, density, key)
    per: dict[str, dict[str, dict]] = {}
    for g in groups:
        if g.density_g_cm3 is None:
            warnings.append(f"group {g.label}: cable density unknown, no model prediction")
            continue
        per[g.label] = {}
        ov = _model_overrides(g)
        for p in phases:
            key = cache_key("0" * 64, {"params": pdict, "overrides": ov, "phase": p, "density": g.density_g_cm3,
                                       "method": method}, version, "logcheck.model:phase_spectrum")
            hit = cache.get(key, kind="model") if cache is not None else None
            if hit is not None:
                per[g.label][p] = hit
            else:
                wanted.append((g.label, p, ov, g.density_g_cm3, key))
    args = [(preset, ppath, ov, p, d, method) for _, p, ov, d, _ in wanted]
    if len(args) > 1 and jobs and jobs > 1:
        from .._parallel import process_pool

        with process_pool(min(jobs, len(args))) as pool:
            outs = list(pool.map(model_task, *zip(*args)))
    else:
        outs = [model_task(*a) for a in args]
    for (lab, p, ov, d, key), (status, payload) in zip(wanted, outs):
        if status != "ok":
            warnings.append(f"model {p} at {d:g} g/cm3 ({lab}): {payload}")
            continue
        per[lab][p] = payload
        if cache is not None:
            cache.put(key, payload, meta={"phase": p, "density": d, "method": method, "overrides": ov}, kind="model")
    for lab, phs in per.items():
        for p, rec in phs.items():
            for w in rec.get("warnings") or []:
                warnings.append(f"model {p} ({lab}): {w}")
    out_groups: dict[str, dict] = {}
    for lab, phs in per.items():
        out_groups[lab] = {}
        for p in phases:
            if p not in phs:
                continue
            rec = {"per_channel": phs[p]["per_channel"], "status": phs[p].get("status")}
            if phs[p].get("history_t") is not None:
                rec["history_t"], rec["history"] = phs[p]["history_t"], phs[p]["history"]
            if lab != baseline and p in per.get(baseline, {}):
                b = per[baseline][p]["per_channel"]
                pct = {c: S.pct_change(rec["per_channel"].get(c), b.get(c), S.PCT_FLOOR) for c in S.CHANNELS}
                rec["pct_change"] = pct
                rec["arrows"] = {c: S.arrow(v) for c, v in pct.items()}
                vals = [abs(v) for v in pct.values() if v is not None]
                rec["overall_change_pct"] = sum(vals) if vals else None
            out_groups[lab][p] = rec
    g_by = {g.label: g for g in groups}
    return {"available": any(out_groups.values()), "method": method, "preset": preset,
            "params_path": None if ppath is None else str(ppath),
            "inputs": {lab: {"density_g_cm3": g_by[lab].density_g_cm3, "overrides": _model_overrides(g_by[lab])}
                       for lab in out_groups},
            "groups": out_groups, "warnings": list(dict.fromkeys(warnings)),
            "reason": None if any(out_groups.values()) else "no group has a known cable density"}
