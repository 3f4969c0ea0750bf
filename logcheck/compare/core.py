"""Groups of logs per cable -> per-flight exponents -> statistics against a baseline cable.

The entry point is :func:`compare_groups`, which returns the typed
:class:`~logcheck.compare.result.ComparisonResult`; :func:`summarize` does the
statistics on result dicts that are already available (what ``compare_groups``
does after the analyses), so it can be used on ``results.json`` files produced
elsewhere.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from .._jsonutil import to_jsonable
from ..cache import ResultCache
from ..errors import LogcheckError
from .group_cache import get_group, get_shared, put_group, put_shared, shared_keys
from .inputs import Group, assign_density, shared_sidecar_warnings
from .group_stats import StatSettings, common_overall, displacement_stats, phase_stats
from .model import group_spectra, model_predictions
from .result import (COMPARE_SCHEMA, CellCounts, ComparisonResult, ComparisonSettings, FailedLog, FlightRecord,
                     GroupSummary, LogStatus, RunInfo, RunLog)
from .runner import DEFAULT_ANALYZER, Task, TaskOutcome, analyzer_name, options_dict, run_tasks
from .runner import option_value as _opt
from . import stats as S

__all__ = ["COMPARE_SCHEMA", "ComparisonResult", "compare_groups", "summarize"]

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
    gtasks = _group_tasks(groups, kept, options, seed) if pooled_cached is None else []
    n_jobs = max(1, int(jobs or os.cpu_count() or 1))
    # One pool for the analyses, the groups' pooled cells and the model's predictions (processes or a
    # Dask cluster): the short group and model tasks queue behind the analyses and fill the workers
    # the last analyses leave idle, instead of waiting for them and running on their own.
    from .._parallel import LazyPool
    from ..stability import run_local_task
    from .runner import DaskSubmitter, dask_client

    if scheduler is not None:
        ctx = dask_client(scheduler)
    elif n_jobs > 1 and (len(tasks) + len(gtasks)) > 1:
        ctx = LazyPool(n_jobs)  # no workers are started when every result is cached
    else:
        ctx = contextlib.nullcontext()
    with ctx as opened:
        # the Dask client runs the analyses; the processes' pool or the client's submitter the rest
        client = opened if scheduler is not None else None
        pool = DaskSubmitter(client) if client is not None else opened
        gfuts: dict = {}  # task index -> future (results are taken back in task order)

        def queue_group_tasks(p) -> None:
            for i in sorted(range(len(gtasks)), key=lambda i: -_task_size(gtasks[i])):  # longest first
                gfuts[i] = p.submit(run_local_task, *gtasks[i])

        outcomes = run_tasks(tasks, analyzer=analyzer, cache=cache, jobs=jobs,
                             scheduler=client, progress=progress, pool=pool if client is None else None,
                             after_submit=queue_group_tasks if pool is not None else None)
        run = _run_info(outcomes, analyzer, cache, jobs, scheduler, time.perf_counter() - t0)
        res = _summary(
            groups, outcomes, baseline=baseline, options=options, seed=seed, n_boot=n_boot, n_perm=n_perm,
            alpha=alpha, ci_level=ci_level, model=model, model_method=model_method, cache=cache, quantity=quantity,
            jobs=n_jobs, pool=pool,
        )
        if pooled_cached is not None:
            res.group_pooled = pooled_cached
        else:
            results = dict(gfuts[i].result()[:2] if pool is not None else run_local_task(*t)[:2]
                           for i, t in enumerate(gtasks))
            res.group_pooled = _pooled_and_cached(groups, results, cache, keys)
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


def _task_size(task) -> int:
    """Samples of a pooled local-stability task (its cost grows with them)."""
    return int(sum(len(a) for a in task[1]))


def _pooled_and_cached(groups: Sequence[Group], results: dict, cache: ResultCache | None, keys) -> dict:
    """``group_pooled`` (strict JSON) from the group tasks' results, each group's cells also put into the group cache."""
    pooled = to_jsonable(_group_pooled(results))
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


def _group_tasks(groups: Sequence[Group], kept: dict, options: Any, seed: int) -> list:
    """The local-stability tasks that pool every segment of every flight of a group (shared parameters).

    A group with one flight still gets an interval (segments and blocks are resampled).
    Empty when the parameters were not shared (nothing was pooled across logs).
    """
    from ..analysis import task_seed
    from ..stability import group_tasks

    cfg = _opt(options, "estimator_config")
    if not kept or not isinstance(cfg, dict):
        return []
    return group_tasks({g.label: [e.path for e in g.entries] for g in groups}, kept, cfg, _preprocessing(options),
                       seed_for=lambda k: task_seed(seed, k), n_boot=int(_opt(options, "n_boot", 200) or 200),
                       n_surrogates=_opt(options, "local_surrogates"))


def _group_pooled(results: dict) -> dict:
    """``{label: {phase: {channel: cell}}}`` from the group tasks' ``{key: cell}``, FDR-controlled per group."""
    from ..stability import apply_fdr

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
             quantity: str, pool: Any = None) -> ComparisonResult:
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
    warnings = [w for w in (assign_density(g, read[g.label].densities) for g in groups) if w is not None]
    warnings += shared_sidecar_warnings(groups)  # one simulated flight in two formats would count twice
    matrix = {g.label: read[g.label].matrix for g in groups}
    settings = StatSettings(seed, n_boot, n_perm, alpha, ci_level)
    stats_out = {g.label: {p: phase_stats(matrix[g.label][p], matrix[baseline][p], g.label != baseline,
                                           (seed, gi, pi), settings)
                           for pi, p in enumerate(S.PHASES)}
                 for gi, g in enumerate(groups)}
    common_overall(groups, baseline, stats_out)
    displacement = displacement_stats(groups, baseline, flights_out, seed, n_boot, ci_level, alpha)
    if model:
        model_out = model_predictions(groups, baseline, options, method=model_method, cache=cache, jobs=jobs, pool=pool)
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


def _settings_record(st: StatSettings, options: Any, quantity: str) -> ComparisonSettings:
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

