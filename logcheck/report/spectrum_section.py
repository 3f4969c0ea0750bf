"""Report section: the Lyapunov spectrum measured from the logged state against the closed-loop model's.

Built from the ``spectrum`` entry of an analysis ``results.json`` (written by
``logcheck analyze --spectrum``; see :func:`logcheck.analysis._spectrum_out`),
so a cached ``results.json`` renders the same section.  ``figures`` is any
object whose attributes are the figure functions of :mod:`logcheck.report.figures`
(the analysis report passes its lazy, parallel-rendered stand-in).
"""

from __future__ import annotations

from typing import Any

__all__ = ["spectrum_section", "READING"]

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
    "This is the like-for-like comparison of flight and model; the per-channel exponents elsewhere in the "
    "report follow the paper's per-channel convention and are not the same quantity."
)


def _num(v, digits: int = 3) -> str:
    if v is None:
        return "\u2014"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "\u2014"
    if f != f:
        return "\u2014"
    return f"{f:.{digits}g}"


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
        fig = figures.exponent_errorbars(cats, series, title=f"{ph}: Lyapunov spectrum, flight and closed-loop model")
        dens = e.get("density_g_cm3")
        empty = "" if meas else f" No measured spectrum: {why}."
        r.figure(fig, f"{ph.capitalize()}: the {n} leading exponents (1/s), sorted, of the logged state "
                      f"({', '.join(e.get('states') or [])}) and of the closed-loop model for "
                      f"{_num(dens)} g/cm\u00b3." + empty, dpi=100)
        for i in range(n):
            m = meas[i] if i < len(meas) else None
            k = mdl[i] if i < len(mdl) else None
            rows.append([ph, f"\u03bb{i + 1}", _num(m),
                         "\u2014" if i >= len(lo) or lo[i] is None else f"[{_num(lo[i])}, {_num(hi[i])}]",
                         _num(k), "\u2014" if m is None or k is None else _num(m - k)])
        meas_d = e.get("measured") or {}
        if meas_d:
            r.paragraph(f"{ph.capitalize()}: {e.get('n_segments', 0)} segment(s), "
                        f"{e.get('n_reference_points', 0)} reference points, {meas_d.get('neighbours')} neighbours "
                        f"per local map, evolution step {meas_d.get('step')} samples; sum of the measured "
                        f"exponents {_num(meas_d.get('sum'))} 1/s.", style="small")
    if rows:
        r.table(["phase", "exponent", "measured (1/s)", "95% CI", "closed-loop model (1/s)", "measured \u2212 model"],
                rows, caption="Lyapunov spectra per phase, sorted (leading exponents)",
                note="Every field, the model's convergence history and the linear identification of the closed "
                     "loop are in results.json (spectrum.phases).",
                align=["l", "l", "r", "r", "r", "r"])
