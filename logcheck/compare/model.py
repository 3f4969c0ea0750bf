"""The model's side of a comparison: the tethered model's exponents for each cable group, and the
measured against the modelled spectra per group (``compare --spectrum``).

:func:`model_predictions` runs (or reads from the cache) one
:func:`logcheck.model.phase_spectrum` per group and phase and adds the change against the baseline
cable; :func:`group_spectra` sets each group's measured state-space spectra beside the closed-loop
model's.  Both return the free-form ``model`` / ``spectrum`` entries of ``comparison.json``.
"""

from __future__ import annotations

from typing import Any, Sequence

from .._jsonutil import to_jsonable
from ..cache import ResultCache, cache_key
from .inputs import Group
from .runner import TaskOutcome, option_value as _opt
from . import stats as S

__all__ = ["group_spectra", "model_predictions", "model_task"]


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
                      phases: Sequence[str] = S.PHASES, jobs: int | None = 1, pool: Any = None) -> dict:
    """The tethered model's per-phase, per-channel exponents for each group's cable.

    For each group with a known density and each phase this is exactly
    ``logcheck.model.phase_spectrum(load_params(preset, path, overrides), phase, density, method=method).per_channel``
    with the parameter set named by the analysis options (``params_preset``,
    ``params_path``) and, as ``overrides``, the group's ``cable.length_m`` /
    ``cable.cross_section_m2`` when the manifest gives them.  Added: the
    percentage change against the baseline cable and the overall (sum of |%|)
    change.  Predictions are cached like analyses; misses run in ``jobs``
    processes, or in ``pool`` when one is given (the caller's).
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
    if args and pool is not None:
        outs = list(pool.map(model_task, *zip(*args)))
    elif len(args) > 1 and jobs and jobs > 1:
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
