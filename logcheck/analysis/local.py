"""The pooled local-stability part of an analysis: choosing the estimators, and assembling their cells
into ``results.json`` (``pooled``, ``flights[i].pooled`` and the per-phase entries)."""

from __future__ import annotations


from ..vocabulary import ALL_CHANNELS, ANALYSED_PHASES, CHANNEL_UNITS as _UNITS, CHANNELS
from .options import AnalysisOptions
from .tasks import task_seed


def _local_stage(flight, seg_flights, opts: AnalysisOptions, prep: dict):
    """Local-stability tasks of a log: ``(tasks, plan, choices)`` (see :mod:`logcheck.stability`)."""
    from ..logs.channels import log_channels
    from ..stability import (choose_estimators, collect_segments, local_tasks, parse_estimator_config,
                            read_estimator_config)

    channels = log_channels(flight)
    segsets = collect_segments(channels, seg_flights)
    if isinstance(opts.estimator_config, dict):  # inline (compare passes the choices shared by all groups)
        config = parse_estimator_config(opts.estimator_config, "estimator_config")
    else:
        config = read_estimator_config(opts.estimator_config) if opts.estimator_config else None
    choices = choose_estimators(segsets, prep, config, opts.min_samples)
    tasks, plan = local_tasks(segsets, choices, prep, seed_for=lambda k: task_seed(opts.seed, k),
                              n_boot=opts.n_boot, n_surrogates=opts.local_surrogates,
                              workers=1 if opts.jobs > 1 else -1)
    for key, entry in plan.items():
        data = channels.get(key[1])
        entry.native_rate_hz = None if data is None else data.rate_hz
        entry.has_data = data is not None and len(data.t) > 1
    return tasks, plan, choices


def _no_local_reason(entry, phase: str, ch: str) -> str:
    if not entry.has_data:
        return f"the log has no {ch} data"
    if entry.n_segments == 0:
        return f"no usable {ch} samples in any {phase} phase"
    notes = "; ".join(entry.notes)
    return f"no {ch} series could be prepared for the {phase} phases" + (f" ({notes})" if notes else "")


def _local_cell(entry, results: dict, key: str | None, phase: str, ch: str) -> dict:
    """One cell (``entry``: the :class:`~logcheck.stability.CellPlan`; ``key``: its task, None for none)."""
    from ..stability import cell

    if key is None:
        reason = _no_local_reason(entry, phase, ch)
        choice = entry.choice
        est = {"lambda_s": None, "lambda_s_ci": None, "lambda_l": None, "lambda_l_ci": None, "lambda_max": None,
               "reason": reason, "reason_s": reason, "reason_l": reason,
               "horizon_s_s": None if choice is None else list(choice.horizon_s),
               "horizon_l_s": None if choice is None else list(choice.horizon_l),
               "n_segments": entry.n_segments, "n_segments_used": 0, "n_reference_points": 0,
               "rate_hz": None if choice is None else 1.0 / choice.dt, "surrogate_p": None, "n_surrogates": 0}
    else:
        est = results.get(key) or {"lambda_s": None, "reason": "the estimator gave no value and no reason"}
    out = cell(entry, est, _UNITS[ch])
    out["native_rate_hz"] = entry.native_rate_hz
    return out


#: Local-stability fields renamed when merged into a per-phase channel entry, whose own
#: ``surrogate_p``, ``reason`` and ``lambda_max`` belong to the linear-region estimate of that phase.
_LOCAL_RENAME = {"surrogate_p": "lambda_s_p", "q_value": "lambda_s_q", "significant": "lambda_s_significant",
                 "fdr": "lambda_s_fdr", "n_surrogates": "lambda_s_n_surrogates", "surrogate_p_iaaft": "lambda_s_p_iaaft",
                 "surrogate_p_ar": "lambda_s_p_ar", "divergence_curve": "local_divergence_curve"}


_LOCAL_SKIP = {"lambda_max", "reason", "lambda_max_fit_s", "unit"}


def _merge_local(cell, loc: dict) -> None:
    """Put the phase's local-stability cell ``loc`` into its :class:`~logcheck.analysis.result.ChannelResult`."""
    local = dict(cell.local or {})
    for k, v in loc.items():
        if k not in _LOCAL_SKIP:
            local[_LOCAL_RENAME.get(k, k)] = v
    cell.local = local


def _assemble_local(flights_out: list, plan: dict, results: dict) -> dict:
    """Place the local-stability results: per log (returned), per flight (``FlightResult.pooled``) and
    per phase (``ChannelResult.local``, see :data:`_LOCAL_RENAME`)."""
    from ..stability import apply_fdr
    from .result import ChannelResult

    present = {p.phase for f in flights_out for p in f.phases if p.phase in ANALYSED_PHASES}
    pooled: dict[str, dict] = {}
    per_phase: dict[int, dict] = {}
    for (phase, ch), entry in plan.items():
        if phase not in present:
            continue
        pooled.setdefault(phase, {})[ch] = _local_cell(entry, results, entry.pooled, phase, ch)
        for fout in flights_out:
            fi = fout.index
            if not any(p.phase == phase for p in fout.phases):
                continue
            if fout.pooled is None:
                fout.pooled = {}
            fout.pooled.setdefault(phase, {})[ch] = _local_cell(entry, results, entry.flights.get(fi), phase, ch)
            for pout in fout.phases:
                if pout.phase == phase and (ch in CHANNELS or entry.has_data):
                    k = entry.phases.get((fi, pout.index))
                    per_phase.setdefault(fi, {})[(pout.index, ch)] = _local_cell(entry, results, k, phase, ch)
    apply_fdr({(p, c): v for p, d in pooled.items() for c, v in d.items()})
    for fout in flights_out:
        apply_fdr({(p, c): v for p, d in (fout.pooled or {}).items() for c, v in d.items()})
        cells = per_phase.get(fout.index, {})
        apply_fdr(cells)
        for pout in fout.phases:
            if not pout.analysed:
                continue
            for ch in ALL_CHANNELS:
                loc = cells.get((pout.index, ch))
                if loc is None:
                    continue
                tgt = pout.channels.get(ch)
                if tgt is None:
                    tgt = pout.channels[ch] = ChannelResult(
                        unit=_UNITS[ch], reason="the per-phase linear-region estimate covers the paper's six channels only")
                _merge_local(tgt, loc)
    return pooled


def _cell_summary(pooled: dict) -> dict:
    """Counts of the log's pooled cells: with a number, with an interval, significant, refused, top reasons."""
    from collections import Counter

    cells = [c for d in pooled.values() for c in d.values()]
    no_data = [c for c in cells if c.get("lambda_s") is None and not c.get("n_segments")]
    why = Counter(str(c.get("reason_s") or c.get("reason") or "no reason given").split(" (")[0][:120]
                  for c in cells if c.get("lambda_s") is None and c.get("n_segments"))
    core = [c for p, d in pooled.items() for ch, c in d.items() if ch in CHANNELS]
    return {
        "scope": "pooled per log, every analysed phase type present x channel",
        "total": len(cells),
        "with_lambda_s": sum(c.get("lambda_s") is not None for c in cells),
        "with_ci": sum(c.get("lambda_s_ci") is not None for c in cells),
        "with_lambda_l": sum(c.get("lambda_l") is not None for c in cells),
        "with_lambda_max": sum(c.get("lambda_max") is not None for c in cells),
        "significant": sum(bool(c.get("significant")) for c in cells),
        "no_data": len(no_data),
        "refused": sum(c.get("lambda_s") is None for c in cells) - len(no_data),
        "core_total": len(core),
        "core_with_lambda_s": sum(c.get("lambda_s") is not None for c in core),
        "top_reasons": [{"reason": r, "cells": n} for r, n in why.most_common(3)],
    }


def _local_parameters(opts: AnalysisOptions) -> dict:
    from ..lyapunov.pooled import LONG_HORIZON_PERIODS, MAX_REFERENCE_POINTS, SURROGATE_REFERENCE_POINTS
    from ..stability import FDR_Q, SURROGATE_STEPS

    return {
        "method": "pooled Rosenstein divergence over all segments of a phase type; lambda_S = OLS slope over "
                  "[0, T], lambda_L over [%g T, %g T], T = mean period of the channel" % LONG_HORIZON_PERIODS,
        "min_reference_points": opts.min_samples,
        "n_boot": opts.n_boot,
        "bootstrap": "units (segments; blocks of reference points within long segments) resampled with "
                     "replacement, neighbours kept; percentile 95 % interval",
        "surrogates": "IAAFT and AR-residual per segment, same parameters; p = larger of the two rank p-values",
        "n_surrogates": opts.local_surrogates if opts.local_surrogates is not None else
        {"by_pooled_samples": [[a, n] for a, n in SURROGATE_STEPS]},
        "max_reference_points": MAX_REFERENCE_POINTS,
        "surrogate_reference_points": SURROGATE_REFERENCE_POINTS,
        "fdr": f"Benjamini-Hochberg at q = {FDR_Q} over the cells of each scope (log, flight, phases of a flight)",
        "seed_derivation": "sha256(f'{seed}:{task key}')[:4] little-endian",
    }
