"""Report section: the Lyapunov spectrum measured from the logged state against the closed-loop model's.

Built from the ``spectrum`` entry of an analysis ``results.json`` (written by
``logcheck analyze --spectrum``; see :func:`logcheck.analysis._spectrum_out`),
so a cached ``results.json`` renders the same section.  ``figures`` is any
object whose attributes are the figure functions of :mod:`logcheck.report.figures`
(the analysis report passes its lazy, parallel-rendered stand-in).
"""

from __future__ import annotations

from typing import Any

from . import fmt_num as _num

__all__ = ["spectrum_section", "compare_spectrum_section", "READING"]

#: Exponents shown per phase: the log's state has 12, the model's closed loop 23.
SHOWN = 12

READING = (
    "How to read this section. Both spectra are sets of Lyapunov exponents of a closed loop, sorted from the "
    "largest: the measured one is estimated in the logged rigid-body state (x, y, z, velocities, attitude, "
    "rates) by local linear maps fitted on nearest neighbours and accumulated by QR (Eckmann & Ruelle 1985; "
    "Sano & Sawada 1985), every occurrence of the phase pooled, with a bootstrap interval; the model's is the "
    "tethered-UAV model flown by the ArduCopter-like controller of the simulator, noise and gusts off, computed "
    "by Benettin/QR on the equations for the log's cable density. A stable closed loop has every exponent below "
    "zero; the leading exponent is the slowest decay rate. The model has 23 states (the logged 12 plus controller "
    "integrators and filters the log does not record), so compare the leading exponents, not the whole list. "
    "For the hover a third set predicts what the measurement itself should give: the same equations "
    "linearised with the mission's gusts, turbulence and estimator errors, drawn as logs of the measured "
    "length and put through the same estimator (mean and the 95% range of those model logs). The measurement "
    "agrees with the model when each of its five leading exponents lies within 2.58 standard deviations of "
    "that prediction. This is the like-for-like comparison of flight and model; the per-channel exponents "
    "elsewhere in the report follow the paper's per-channel convention and are not the same quantity."
)


def spectrum_section(r, d: dict, figures: Any) -> None:
    """Append the spectrum section to report ``r`` (nothing when it was not requested)."""
    sp = d.get("spectrum") or {}
    if not sp.get("requested"):
        return
    r.heading("Lyapunov spectrum: flight against the closed-loop model")
    r.paragraph(READING, style="note")
    phases = sp.get("phases") or {}
    if not phases:
        r.paragraph(f"No spectrum: {sp.get('reason') or 'no analysed phase'}.", style="warning")
        return
    rows = []
    for ph, e in phases.items():
        meas = list(e.get("exponents") or [])
        lo, hi = list(e.get("ci_low") or []), list(e.get("ci_high") or [])
        mdl = list(e.get("model_closed_loop") or [])
        why = e.get("reason") or "; ".join(str(w) for w in (e.get("warnings") or [])[:3])
        if not meas and not mdl:
            r.paragraph(f"{ph.capitalize()}: no spectrum ({why or 'no reason given'}).", style="warning")
            continue
        n = min(SHOWN, max(len(meas), min(len(mdl), SHOWN)))
        cats = [f"\u03bb{i + 1}" for i in range(n)]

        def pad(v):
            return [v[i] if i < len(v) else None for i in range(n)]

        series = []
        if meas:
            series.append({"label": "measured from the log (95% CI)", "values": pad(meas), "lo": pad(lo),
                           "hi": pad(hi)})
        if mdl:
            series.append({"label": "closed-loop model", "values": pad(mdl), "marker": "s"})
        ml = e.get("model_logged") or {}
        if ml:
            series.append({"label": "model as this log would show it (95% of model logs)",
                           "values": pad(ml.get("draws_mean") or []), "lo": pad(ml.get("draws_low") or []),
                           "hi": pad(ml.get("draws_high") or []), "marker": "D"})
        fig = figures.exponent_errorbars(cats, series, title=f"{ph}: Lyapunov spectrum, flight and closed-loop model")
        dens = e.get("density_g_cm3")
        empty = "" if meas else f" No measured spectrum: {why}."
        r.figure(fig, f"{ph.capitalize()}: the {n} leading exponents (1/s), sorted, of the logged state "
                      f"({', '.join(e.get('states') or [])}) and of the closed-loop model for "
                      f"{_num(dens)} g/cm\u00b3." + empty, dpi=100)
        pm, ps = list(ml.get("draws_mean") or []), list(ml.get("draws_sd") or [])
        for i in range(n):
            m = meas[i] if i < len(meas) else None
            k = mdl[i] if i < len(mdl) else None
            rows.append([ph, f"\u03bb{i + 1}", _num(m),
                         "\u2014" if i >= len(lo) or lo[i] is None else f"[{_num(lo[i])}, {_num(hi[i])}]",
                         _num(k), "\u2014" if m is None or k is None else _num(m - k),
                         f"{_num(pm[i])} \u00b1 {_num(ps[i])}" if i < len(pm) and i < len(ps) else "\u2014"])
        if ml:
            zs = ", ".join(f"{z:+.1f}" for z in (ml.get("z") or [])[:ml.get("n_compared", 5)])
            verdict = "agrees with" if ml.get("agrees") else "does not agree with"
            r.paragraph(f"{ph.capitalize()}: the measured spectrum {verdict} the model as this log would show it "
                        f"(z of the {ml.get('n_compared', 5)} leading exponents: {zs}; bound "
                        f"{_num(ml.get('z_bound'))}); {ml.get('n_draws')} model logs, disturbances: "
                        f"{ml.get('disturbances')}.", style="small")
        meas_d = e.get("measured") or {}
        if meas_d:
            r.paragraph(f"{ph.capitalize()}: {e.get('n_segments', 0)} segment(s), "
                        f"{e.get('n_reference_points', 0)} reference points, {meas_d.get('neighbours')} neighbours "
                        f"per local map, evolution step {meas_d.get('step')} samples; sum of the measured "
                        f"exponents {_num(meas_d.get('sum'))} 1/s.", style="small")
    if rows:
        r.table(["phase", "exponent", "measured (1/s)", "95% CI", "closed-loop model (1/s)", "measured \u2212 model",
                 "model as logged (mean \u00b1 sd)"],
                rows, caption="Lyapunov spectra per phase, sorted (leading exponents)",
                note="Every field, the model's convergence history and the linear identification of the closed "
                     "loop are in results.json (spectrum.phases).",
                align=["l", "l", "r", "r", "r", "r", "r"])


#: Leading exponents shown per cable in the comparison.
COMPARE_SHOWN = 3


def compare_spectrum_section(r, data: dict, figures: Any) -> None:
    """Append, for a comparison, the measured spectrum per cable group beside the closed-loop model's."""
    sp = data.get("spectrum") or {}
    if not sp.get("requested"):
        return
    r.heading("Lyapunov spectrum per cable: measured and closed-loop model", anchor="spectrum")
    r.paragraph(READING, style="note")
    groups = sp.get("groups") or {}
    labels = list(groups)
    phases = [ph for ph in ("takeoff", "hover", "landing")
              if any(ph in (groups[g].get("phases") or {}) for g in labels)]
    if not phases:
        r.paragraph("No log of any group has a measured spectrum.", style="warning")
        return
    rows = []
    for ph in phases:
        recs = [(groups[g].get("phases") or {}).get(ph) or {} for g in labels]
        series = [{"label": "measured \u03bb1 (mean; bar: range over the logs)",
                   "values": [(rc.get("mean") or [None])[0] for rc in recs],
                   "lo": [(rc.get("min") or [None])[0] for rc in recs],
                   "hi": [(rc.get("max") or [None])[0] for rc in recs]},
                  {"label": "closed-loop model \u03bb1", "marker": "s",
                   "values": [(rc.get("model_closed_loop") or [None])[0] for rc in recs]}]
        if any(rc.get("model_logged_mean") for rc in recs):
            series.append({"label": "model as the logs would show it \u03bb1", "marker": "D",
                           "values": [(rc.get("model_logged_mean") or [None])[0] for rc in recs]})
        fig = figures.exponent_errorbars(labels, series, title=f"{ph}: leading exponent per cable")
        r.figure(fig, caption=f"{ph.capitalize()}: the leading Lyapunov exponent (1/s) of the logged state per cable "
                              "group beside the closed-loop model's for that cable.")
        for g, rc in zip(labels, recs):
            mean, mdl = rc.get("mean") or [], rc.get("model_closed_loop") or []
            cells = [ph, g, _num(groups[g].get("density_g_cm3")), str(rc.get("n_logs", 0))]
            for i in range(COMPARE_SHOWN):
                m = mean[i] if i < len(mean) else None
                rng = "" if m is None or (rc.get("n_logs") or 0) < 2 else \
                    f" [{_num(rc['min'][i])}, {_num(rc['max'][i])}]"
                cells.append(_num(m) + rng)
                cells.append(_num(mdl[i] if i < len(mdl) else None))
            rows.append(cells)
    _compare_prediction_table(r, groups, labels, phases)
    cols = ["phase", "cable", "density (g/cm\u00b3)", "logs"]
    for i in range(COMPARE_SHOWN):
        cols += [f"\u03bb{i + 1} measured", f"\u03bb{i + 1} model"]
    r.table(cols, rows, caption="Leading Lyapunov exponents (1/s) per cable: measured (mean over logs, [range]) "
                                "and closed-loop model",
            note="Each log's full spectrum with its CI is in comparison.json (spectrum.groups).",
            align=["l", "l", "r", "r"] + ["r"] * (2 * COMPARE_SHOWN))


def _compare_prediction_table(r, groups: dict, labels: list, phases: list) -> None:
    """Per cable, the model's prediction of the measured hover spectrum and how many logs agree with it."""
    rows = []
    for ph in phases:
        for g in labels:
            rc = (groups[g].get("phases") or {}).get(ph) or {}
            pm, lim = rc.get("model_logged_mean") or [], rc.get("model_logged_limit") or []
            if not pm:
                continue
            mean = rc.get("mean") or []
            cells = [ph, g]
            for i in range(COMPARE_SHOWN):
                cells += [_num(mean[i] if i < len(mean) else None), _num(pm[i] if i < len(pm) else None),
                          _num(lim[i] if i < len(lim) else None)]
            cells.append(f"{rc.get('n_agree', 0)} of {rc.get('n_predicted', 0)}")
            rows.append(cells)
    if not rows:
        return
    cols = ["phase", "cable"]
    for i in range(COMPARE_SHOWN):
        cols += [f"\u03bb{i + 1} measured", f"\u03bb{i + 1} predicted", f"\u03bb{i + 1} limit"]
    cols.append("logs agreeing")
    r.table(cols, rows, caption="The model as the logs would show it (hover): measured (mean over logs), predicted "
                                "for logs of these lengths, and the limit for an endless log (1/s)",
            note="A log agrees when each of its five leading exponents lies within 2.58 sd of its prediction "
                 "(docs/lyapunov.md, 'The simulator check').",
            align=["l", "l"] + ["r"] * (3 * COMPARE_SHOWN + 1))
