"""The analysis report: every section of ``logcheck analyze``'s HTML/PDF, assembled from a ``results.json`` dict.

Built from the results dict alone, so a cached ``results.json`` re-renders the same report;
figures are drawn in worker processes (:mod:`logcheck.report.deferred`).

Size: about 600 lines of code, one function per section of one report; the shared machinery (figures
drawn later, in a pool) is in :mod:`logcheck.report.deferred`, the spectrum section in
:mod:`logcheck.report.spectrum_section`.
"""

from __future__ import annotations

import contextlib
import json
import math
from typing import Any

from ..analysis.options import ProgressFn
from ..analysis.result import AnalysisResult, _finite_float
from ..analysis.tasks import _tick
from ..series import HOLD_FRACTION
from ..vocabulary import ALL_CHANNELS, ANALYSED_PHASES, CHANNELS
from .deferred import (LAZY_FIGURES as _LAZY_FIGURES, FigSpec as _FigSpec, PendingFigure as _PendingFigure,
                       figure_pool, render_pending as _render_pending)


def build_report(result: AnalysisResult | dict, jobs: int | None = None):
    """The report (:class:`logcheck.report.Report`) of one analysis, built from its results dict alone.

    ``jobs`` processes render the figures (default: all cores; 1 = in this
    process).  The PNG bytes do not depend on it.
    """
    d = result.to_dict() if isinstance(result, AnalysisResult) else result
    return _build_report(d, jobs=jobs)


def write_report(result: AnalysisResult | dict, outdir, formats=("html", "pdf", "json"), force: bool = False,
                 progress: ProgressFn | None = None, jobs: int | None = None):
    """Write ``index.html``, ``report.pdf``, ``results.json`` and the CSV tables into ``outdir`` atomically.

    CSV tables (``exponents.csv``, ``flight_vs_model.csv``, ``phases.csv``) are
    written together with ``results.json`` (format ``"json"``): they hold the same numbers.
    ``jobs`` processes render the figures (default: all cores); the files do not depend on it.
    """
    from .._jsonutil import dumps
    from . import write_report_dir
    from .tables import analysis_csv_files

    d = result.to_dict() if isinstance(result, AnalysisResult) else result
    _tick(progress, "report", 0, 1)
    with contextlib.ExitStack() as stack:
        report = None
        if "html" in formats or "pdf" in formats:
            jobs, pool = figure_pool(stack, jobs)
            report = _build_report(d, jobs=jobs, pool=pool)
        # the JSON and CSV text while the figures are drawn in the pool (0.3 s for the 10-minute log)
        extra: dict[str, bytes | str] = {}
        if "json" in formats:
            extra["results.json"] = dumps(d) + "\n"
            extra.update(analysis_csv_files(d))
        paths = write_report_dir(outdir, report, formats, extra, force=force)
    _tick(progress, "report", 1, 1)
    return paths


from ..vocabulary import CHANNEL_LABELS as _CHANNEL_LABELS  # noqa: E402


def _fmt_s(v) -> str:
    """A time or duration in seconds with two decimals (1159.8 s must not read as "1160")."""
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return f"{float(v):.2f}"
    return _fmt(v)


def _fmt(v, digits=3):
    from . import fmt_num

    return fmt_num(v, digits)


def _ci(ch: dict) -> str:
    lo, hi = ch.get("ci_low"), ch.get("ci_high")
    if lo is None or hi is None:
        return "\u2014"
    return f"[{_fmt(lo)}, {_fmt(hi)}]"


def surrogate_fails(ch: dict) -> bool:
    """True when an estimate exists but the surrogate test did not reject (or was not run).

    Uses the estimator's ``surrogate_significant`` flag (exact rank test at 0.05)
    when present, else ``surrogate_p > 0.05``.
    """
    if ch.get("lambda_max") is None:
        return False
    sig = ch.get("surrogate_significant")
    if sig is not None:
        return not bool(sig)
    p = ch.get("surrogate_p")
    return p is None or p > 0.05 + 1e-12


def _sens(ch: dict) -> str:
    v = (ch.get("sensitivity") or {}).get("max_rel_change")
    if ch.get("lambda_max") is None or v is None:
        return "\u2014"
    return f"{100 * float(v):.0f}%"


def _lambda_cell(ch: dict):
    from . import Cell

    lam = ch.get("lambda_max")
    if lam is None:
        return Cell("no estimate", mark="na", title=ch.get("reason"))
    if surrogate_fails(ch):
        p = ch.get("surrogate_p")
        return Cell(f"{_fmt(lam)} \u2020", mark="fail",
                    title="surrogate test not passed" + ("" if p is None else f" (p = {p:.3g})"))
    return Cell(_fmt(lam))


_LOCAL_READING = (
    "Local dynamic stability. λ_S is the slope of the mean log divergence of nearest neighbours over a fixed, "
    "declared short horizon (0 to one characteristic time T of the channel, its mean period), λ_L the slope over "
    "a later window (2T to 5T); all segments of a phase type in the log (every hover piece, every takeoff) are "
    "embedded separately and searched together, with the same parameters, as the gait-stability literature does for "
    "short, noisy, closed-loop series (Dingwell & Cusumano 2000; Bruijn et al. 2013). λ_S is positive even for "
    "noise, so it is shown beside the same quantity on surrogates (IAAFT and AR-residual) and the excess over the "
    "larger of the two; a cell is significant only when both nulls are rejected and the Benjamini-Hochberg "
    "q-value over the report's pooled cells is at most 0.05. Larger λ_S means faster local divergence (less "
    "locally stable motion); compare it across flights and cables only under the same parameters (the estimator "
    "configuration in results.json). λ_max is the automatic linear-region fit, meaningful for chaotic series and "
    "usually absent for controlled flight."
)


def _ci_pair(v) -> str:
    if not v or v[0] is None or v[1] is None:
        return "\u2014"
    return f"[{_fmt(v[0])}, {_fmt(v[1])}]"


def _local_section(r, d: dict) -> None:
    """The pooled local-stability results of the log: how to read them, a figure per phase and a table."""
    from . import Cell

    F = _LAZY_FIGURES
    pooled = d.get("pooled") or {}
    r.heading("Local stability (pooled over the log)")
    cells = (d.get("summary") or {}).get("cells") or {}
    if not pooled:
        r.paragraph("No takeoff, hover or landing phase: nothing to estimate.", style="warning")
        return
    r.paragraph(_LOCAL_READING, style="note")
    r.paragraph(f"{cells.get('with_lambda_s', 0)} of {cells.get('total', 0)} cells have λ_S "
                f"({cells.get('with_ci', 0)} with an interval); {cells.get('significant', 0)} significant after FDR "
                f"control; {cells.get('refused', 0)} refused for too little data; {cells.get('no_data', 0)} without "
                "data in the log.")
    for ph in ANALYSED_PHASES:
        chans = pooled.get(ph)
        if not chans:
            continue
        names = [c for c in ALL_CHANNELS if c in chans]
        vals = [chans[c].get("lambda_s") for c in names]
        if any(v is not None for v in vals):
            series = [{"label": "λ_S flight (95% CI)", "values": vals,
                       "lo": [(chans[c].get("lambda_s_ci") or [None, None])[0] for c in names],
                       "hi": [(chans[c].get("lambda_s_ci") or [None, None])[1] for c in names],
                       "hollow": [not chans[c].get("significant") for c in names]},
                      {"label": "λ_S IAAFT surrogates (mean)", "values": [chans[c].get("lambda_s_surrogate")
                                                                              for c in names], "marker": "s"},
                      {"label": "λ_S AR-residual surrogates (mean)",
                       "values": [chans[c].get("lambda_s_surrogate_ar") for c in names], "marker": "^"}]
            fig = F.exponent_errorbars([_CHANNEL_LABELS.get(c, c) for c in names], series,
                                       title=f"{ph}: short-horizon exponent λ_S per channel")
            r.figure(fig, f"{ph.capitalize()}, all segments of the log pooled: λ_S (1/s) with its 95% interval "
                          "(hollow: not significant after FDR control) beside the surrogates' mean λ_S.", dpi=100)
        else:
            r.paragraph(f"{ph.capitalize()}: no channel has enough data for λ_S (reasons in the table).",
                        style="warning")
    rows = []
    for ph in ANALYSED_PHASES:
        for c in ALL_CHANNELS:
            e = (pooled.get(ph) or {}).get(c)
            if e is None:
                continue
            hs = e.get("horizon_s_s") or [None, None]
            est = e.get("estimator") or {}
            lam = e.get("lambda_s")
            text = "\u2014" if lam is None else f"{_fmt(lam)} {_ci_pair(e.get('lambda_s_ci'))}"
            rows.append([
                ph, _CHANNEL_LABELS.get(c, c),
                Cell(text, mark=None if e.get("significant") or lam is None else "fail"),
                f"{_fmt(e.get('lambda_s_surrogate'))} / {_fmt(e.get('lambda_s_surrogate_ar'))}",
                _fmt(e.get("lambda_s_excess")), _fmt(e.get("surrogate_p")), _fmt(e.get("q_value")),
                _fmt(e.get("lambda_l")),
                f"{_fmt(hs[1], 3)}" if hs[1] is not None else "\u2014",
                "\u2014" if not est else f"{est.get('m')}/{est.get('lag')}",
                f"{e.get('n_segments') or 0} / {e.get('n_reference_points') or 0}",
                _fmt(e.get("rate_hz"), 3), e.get("source") or "\u2014",
                Cell(e.get("reason_s") or "", mark="na" if lam is None else None),
            ])
    r.table(["phase", "channel", "\u03bb_S (1/s) [95% CI]", "surrogates IAAFT / AR", "excess", "p", "q",
             "\u03bb_L (1/s)", "T (s)", "m/lag", "segments / ref. points", "rate (Hz)", "source", "reason"], rows,
            caption="Pooled local-stability exponents per phase type and channel",
            note="surrogates: mean \u03bb_S of the IAAFT and AR-residual surrogates; excess: \u03bb_S minus the larger. "
                 "p: the larger of the two rank p-values; q: Benjamini-Hochberg over these cells. \u2020 / red: not "
                 "significant. T: the short horizon (one characteristic time). \u03bb_L intervals, \u03bb_max and "
                 "every other field are in results.json. Grey: no estimate; the reason says how much data there "
                 "is and how much is needed.",
            align=["l", "l"] + ["r"] * 10 + ["l", "l"])


def _warnings_first(warnings) -> list[str]:
    """An estimate's warnings with the finite-time one first: the table shows three, and that one says
    the number may not be the exponent at all (on the catalogue's unseen flows such estimates erred by a
    median 94 %, the others by 22 %)."""
    ws = [str(w) for w in (warnings or [])]
    return sorted(ws, key=lambda w: not w.startswith("finite-time rate"))


#: The notes under the first exponent table of a report; later tables point back to it (a real log has a
#: table for every few-second hover piece, and the same paragraph under each).
_EXPONENT_TABLE_NOTE = (
    "sens.: largest relative change of \u03bb when the fit window is shifted, narrowed or widened by 25% "
    "or m changes by \u00b11. "
    "\u2020 and red: the surrogate test did not reject (exact one-sided rank test: significant when "
    "p = (1 + c)/(n + 1) \u2264 0.05, c = surrogates at or above the data): the divergence rate is not distinguishable from "
    "that of linear stochastic surrogates with the same spectrum. Grey: no estimate; the reason is given. "
    "\u03bb_S: the short-horizon exponent of this phase alone (see 'Local stability'). A note "
    "'finite-time rate': the fit window is short beside the series' slowest time scale, so \u03bb "
    "may be a local divergence rate rather than the exponent (docs/lyapunov.md).")


def _exponent_table(report, flight: dict, phase: dict, first_caption: str | None = None) -> str:
    """One phase's exponent table; returns its caption.  With ``first_caption`` (the report's first such
    table) the columns' notes are not repeated but referred to."""
    from . import Cell

    rows = []
    for ch in CHANNELS:
        c = (phase.get("channels") or {}).get(ch, {})
        fs, fe = (c.get("fit_range") or [None, None]) if isinstance(c.get("fit_range"), (list, tuple)) else (None, None)
        p = c.get("surrogate_p")
        rows.append([
            _CHANNEL_LABELS[ch], c.get("preprocessing", ""), _fmt(c.get("n"), 6) if c.get("n") is not None else "\u2014",
            _fmt(c.get("dt")), _lambda_cell(c), _ci(c),
            Cell(_fmt(p), mark="fail" if surrogate_fails(c) else None),
            Cell(_fmt(c.get("lambda_s")), mark=None if c.get("lambda_s_significant") or c.get("lambda_s") is None
                 else "fail"),
            _fmt(c.get("r_squared")),
            "\u2014" if c.get("embedding_dimension") is None else f"{c.get('embedding_dimension')} / {c.get('lag')}",
            "\u2014" if (fs is None or c.get("lambda_max") is None) else f"{_fmt(fs)}\u2013{_fmt(fe)}",
            _sens(c),
            Cell(c.get("reason") or "; ".join(str(w) for w in _warnings_first(c.get("warnings"))[:3]),
                 mark="na" if c.get("reason") else None),
        ])
    caption = (f"Flight {flight['index']}, {phase['phase']} "
               f"({_fmt_s(phase['start_s'])}\u2013{_fmt_s(phase['end_s'])} s): largest Lyapunov exponent per channel")
    report.table(
        ["channel", "preprocessing", "n", "dt (s)", "\u03bb (1/s)", "interval", "surrogate p", "\u03bb_S (1/s)", "R\u00b2",
         "m / lag",
         "fit (s)", "sens.", "reason / note"],
        rows,
        caption=caption,
        note=_EXPONENT_TABLE_NOTE if first_caption is None else
        f"Columns, marks and notes as under the first of these tables ({first_caption.split(':')[0]}).",
        align=["l", "l", "r", "r", "r", "r", "r", "r", "r", "c", "r", "r", "l"],
    )
    return caption


def _short_phase_cell(c: dict):
    """A phase-alone lambda_S cell of the table of phases without lambda_max: red when not significant, the
    reason as its tooltip when there is no value."""
    from . import Cell

    lam = c.get("lambda_s")
    if lam is None:
        return Cell("\u2014", mark="na", title=c.get("reason_s"))
    return Cell(_fmt(lam), mark=None if c.get("lambda_s_significant") else "fail")


def _divergence_figure(report, flight: dict, phase: dict) -> None:
    F = _LAZY_FIGURES

    curves = []
    for ch in CHANNELS:
        c = (phase.get("channels") or {}).get(ch, {})
        dc = c.get("divergence_curve") or {}
        fr = c.get("fit_range") if isinstance(c.get("fit_range"), (list, tuple)) else None
        fs = c.get("fit_start") if fr is None else fr[0]
        fe = c.get("fit_end") if fr is None else fr[1]
        # fit_start/fit_end may be in samples; the curve's time axis is in seconds.
        has = c.get("lambda_max") is not None
        # The fitted band is drawn only where an exponent was accepted.
        curves.append({"label": _CHANNEL_LABELS[ch] + ("" if has else " (no estimate)"), "times": dc.get("t_s"),
                       "divergence": dc.get("mean_log_distance"),
                       "fit_start": _finite_float(fs) if has else None, "fit_end": _finite_float(fe) if has else None,
                       "lambda_max": c.get("lambda_max"), "note": c.get("reason")})
    fig = F.divergence_grid(curves, title=f"Flight {flight['index']} {phase['phase']}: mean log divergence")
    report.figure(fig, f"Flight {flight['index']}, {phase['phase']}: Rosenstein divergence curves (mean log distance "
                       "between initially nearest neighbours against time). The shaded band is the fitted region; the "
                       "red line has the slope \u03bb_max.", dpi=100)


def _model_table_rows(d: dict):
    from . import Cell

    rows = []
    for f in d.get("flights", []):
        for p in f.get("phases", []):
            comp = p.get("comparison")
            if not comp:
                continue
            for ch in CHANNELS:
                c = comp.get(ch, {})
                flam = c.get("flight")
                if flam is None:
                    continue  # nothing to compare; the exponent table gives the reason
                fails = surrogate_fails((p.get("channels") or {}).get(ch, {}))
                fl_cell = Cell("no estimate", mark="na", title=c.get("reason")) if flam is None else Cell(
                    _fmt(flam) + (" \u2020" if fails else ""), mark="fail" if fails else None)
                inci = c.get("model_in_ci")
                rows.append([str(f["index"]), p["phase"], _CHANNEL_LABELS[ch], fl_cell,
                             _ci({"ci_low": c.get("ci_low"), "ci_high": c.get("ci_high")}),
                             _fmt(c.get("model")) if c.get("model") is not None else Cell("\u2014", mark="na"),
                             _fmt(c.get("difference")), _fmt(c.get("ratio")),
                             "\u2014" if inci is None else ("yes" if inci else "no"),
                             "\u2014" if c.get("same_sign") is None else ("yes" if c["same_sign"] else "no")])
    return rows


_READING = (
    "How to read this report. \u03bb_max is the slope of the mean log distance between initially nearest neighbours in "
    "a delay embedding of one logged channel (Rosenstein et al. 1993), in 1/s. On a closed-loop aircraft it is a "
    "finite-time local divergence rate of the controlled motion around its reference, not proof of chaos: the "
    "autopilot keeps every channel bounded. A value is only worth discussing when its interval excludes "
    "zero and the surrogate test rejects (p < 0.05), i.e. the divergence differs from that of linear Gaussian "
    "surrogates with the same power spectrum. Compare flights only at the same phase, sampling rate, embedding and "
    "fit window. The model's exponents come from the equations of Tang et al. (2024) integrated with the stated "
    "parameters; their absolute values describe the open-loop model, so agreement in ordering and trend across cable "
    "densities matters more than equality of numbers."
)


def _build_report(d: dict, jobs: int | None = 1, pool=None):
    """Assemble the analysis report from a results dict (so a cached results.json can be re-rendered).

    With ``pool`` the figures are left drawing in it (see :func:`_render_pending`)."""
    from . import Report

    F = _LAZY_FIGURES

    class _DeferredReport(Report):
        def figure(self, fig, caption, alt=None, dpi=110):
            if isinstance(fig, _FigSpec):
                return self.add(_PendingFigure(fig, caption, alt, int(dpi)))
            return super().figure(fig, caption, alt, dpi)

    inp = d.get("input", {}) or {}
    s = d.get("summary", {}) or {}
    cable = s.get("cable", {}) or {}
    flights = d.get("flights", []) or []
    name = inp.get("name") or "log"
    r = _DeferredReport(
        title=f"logcheck stability analysis: {name}",
        subtitle=(f"{s.get('vehicle') or 'unknown vehicle'}, {s.get('firmware') or 'firmware not in log'}; "
                  f"cable density {_fmt(cable.get('density_g_cm3'))} g/cm\u00b3 ({cable.get('source', '?')}); "
                  f"{d.get('generator', 'logcheck')}"),
        meta={"generator": d.get("generator", "logcheck"),
              "footer": f"Generated by {d.get('generator', 'logcheck')} from {name} (SHA-256 {inp.get('sha256')}). "
                        "Every number shown is in results.json."},
    )

    _summary_section(r, d)
    _timeline_section(r, d, F)
    _local_section(r, d)
    from .spectrum_section import spectrum_section

    spectrum_section(r, d, F)

    tables: dict = {}
    for f in flights:
        _flight_section(r, d, f, F, tables)
    _model_section(r, d, F)
    _flight_vs_model_section(r, d)
    _log_contents_section(r, d)
    # -- methods
    _methods(r, d)
    _render_pending(r, jobs, pool)
    return Report(title=r.title, subtitle=r.subtitle, blocks=r.blocks, meta=r.meta)


def _summary_section(r, d: dict) -> None:
    """The summary: the file, the aircraft, the cable, the settings, the warnings."""
    s = d.get("summary", {}) or {}
    cable = s.get("cable", {}) or {}
    opts = d.get("options", {}) or {}
    flights = d.get("flights", []) or []
    inp = d.get("input", {}) or {}
    name = inp.get("name") or "log"
    r.heading("Summary")
    dur = s.get("duration_s")
    r.kv([
        ("log file", name), ("format", s.get("format") or inp.get("format")), ("size", f"{inp.get('size_bytes')} bytes"),
        ("SHA-256", inp.get("sha256")), ("vehicle", s.get("vehicle") or "unknown"),
        ("firmware", s.get("firmware") or "not in log"), ("frame", s.get("frame") or "not in log"),
        ("duration", "unknown" if dur is None else f"{dur:.1f} s"),
        ("position source", s.get("position_source") or "none"),
        ("flights", str(s.get("n_flights", len(flights)))),
        ("cable density", f"{_fmt(cable.get('density_g_cm3'))} g/cm\u00b3 (source: {cable.get('source')}, "
                          f"{cable.get('detail', '')})"),
        ("model parameters", str((d.get("model") or {}).get("preset") or "default preset")),
        ("estimator settings", f"{opts.get('n_surrogates')} surrogates, {opts.get('n_boot')} bootstrap resamples, "
                               f"seed {opts.get('seed')}"),
    ])
    warns = s.get("warnings") or []
    if warns:
        r.paragraph(f"Warnings ({len(warns)}):", style="normal")
        r.bullets(warns[:100], style="warning")
        if len(warns) > 100:
            r.paragraph(f"... and {len(warns) - 100} more (all in results.json).", style="small")
    r.paragraph(_READING, style="note")


def _timeline_section(r, d: dict, F) -> None:
    """The phase timeline and the table of segmented phases."""
    flights = d.get("flights", []) or []
    r.heading("Phase timeline")
    tl = d.get("timeline", {}) or {}
    phases_tl = [(p["phase"], p["start_s"], p["end_s"]) for p in tl.get("phases", [])]
    fig = F.phase_timeline(tl.get("t_s", []), tl.get("alt_m", []), phases_tl,
                           flights=[(f["index"], f["start_s"], f["end_s"]) for f in flights],
                           title="Altitude above home with the detected phases",
                           modes=tl.get("modes") or (), events=tl.get("events") or ())
    r.figure(fig, "Altitude above home against time since boot; shading marks the segmented phases, dashed lines the "
                  "start of each flight.")
    if flights:
        rows = []
        for f in flights:
            for p in f.get("phases", []):
                ds = p.get("displacement_stats") or {}
                rows.append([str(f["index"]), p["phase"], _fmt_s(p["start_s"]), _fmt_s(p["end_s"]),
                             _fmt_s(p["duration_s"]), _fmt(p.get("alt_min_m")), _fmt(p.get("alt_max_m")),
                             _fmt(p.get("mean_climb_m_s")), _fmt(ds.get("x_rms_m")), _fmt(ds.get("y_rms_m"))])
        r.table(["flight", "phase", "start (s)", "end (s)", "duration (s)", "alt min (m)", "alt max (m)",
                 "climb (m/s)", "x RMS (m)", "y RMS (m)"], rows, caption="Segmented phases",
                note="x/y RMS: spread of the horizontal position about its phase mean (analysed phases only).",
                align=["c", "l"] + ["r"] * 8)
    else:
        r.paragraph("No flight was found in this log (the vehicle never left the ground according to the segmentation), "
                    "so there is nothing to estimate. The summary above still describes the file.", style="warning")


def _flight_section(r, d: dict, f: dict, F, tables: dict) -> None:
    """One flight: its displacements, then per analysed phase its exponents.  ``tables`` carries the
    caption of the report's first exponent table from flight to flight (its notes are not repeated)."""
    opts = d.get("options", {}) or {}
    r.heading(f"Flight {f['index']}", new_page=True)
    r.paragraph(f"From {_fmt_s(f['start_s'])} s to {_fmt_s(f['end_s'])} s "
                f"({_fmt_s(f.get('duration_s'))} s), ended: {f.get('ended') or 'unknown'}. Displacements are "
                f"in metres from the takeoff point (position at {_fmt_s(f.get('origin_s'))} s).")
    phase_spans = [(p["phase"], p["start_s"], p["end_s"]) for p in f.get("phases", [])]
    disp = f.get("displacement") or {}
    fig = F.displacement(disp.get("t_s", []), disp.get("x_m", []), disp.get("y_m", []),
                         f"Flight {f['index']}: x and y displacement from the takeoff point", phases=phase_spans)
    r.figure(fig, "x (north) and y (east) displacement over the whole flight (cf. Tang et al. 2024, Figs. 13-14)."
             + (f" {disp['reason']}." if disp.get("reason") else ""))
    fig = F.plan_view(disp.get("t_s", []), disp.get("x_m", []), disp.get("y_m", []),
                      f"Flight {f['index']}: track seen from above", phases=phase_spans)
    r.figure(fig, "The flight's horizontal track from above (east across, north up, equal scales), coloured by "
                  "phase, from the takeoff point; triangle: start, square: touchdown or the end of the log.", dpi=100)
    td = f.get("takeoff_displacement") or {}
    if td.get("t_s"):
        fig = F.displacement(td.get("t_s", []), td.get("x_m", []), td.get("y_m", []),
                             f"Flight {f['index']}: x and y displacement during takeoff",
                             phases=[p for p in phase_spans if p[0] == "takeoff"])
        r.figure(fig, "x and y displacement during the takeoff phase, from the takeoff point (cf. Fig. 15). "
                      f"Range x {_fmt(td.get('x_range_m'))} m, y {_fmt(td.get('y_range_m'))} m; largest horizontal "
                      f"distance {_fmt(td.get('max_horizontal_m'))} m.")
    else:
        r.paragraph(f"Takeoff displacement: {td.get('reason', 'not available')}.", style="small")

    analysed = [p for p in f.get("phases", []) if p.get("channels")]
    if not analysed:
        r.paragraph("This flight has no takeoff, hover or landing phase to analyse.", style="warning")
    def has_estimate(p):
        return any(c.get("lambda_max") is not None or c.get("lambda_s") is not None for c in p["channels"].values())

    def has_lambda_max(p):
        return any((p["channels"].get(c) or {}).get("lambda_max") is not None for c in CHANNELS)

    empty = [p for p in analysed if not has_estimate(p)]
    if empty:
        rows = []
        for p in empty:
            rows.append([p["phase"], _fmt_s(p["start_s"]), _fmt_s(p["duration_s"]),
                         "; ".join(_channel_group_reasons(p["channels"], opts.get("min_samples")))])
        r.heading(f"Flight {f['index']}: phases without any estimate", level=3)
        r.table(["phase", "start (s)", "duration (s)", "why no exponent"], rows,
                caption="Phases where no channel could be estimated", align=["l", "r", "r", "l"],
                note="Every channel of these phases is listed with its reason in results.json and exponents.csv.")
    # Phases with a short-horizon exponent but no linear-region one (on real logs every phase of a few
    # seconds): one row each, their lambda_S per channel and why lambda_max is missing, instead of a table
    # of refusals and two empty figures per phase.
    short = [p for p in analysed if has_estimate(p) and not has_lambda_max(p)]
    if short:
        rows = []
        for p in short:
            chans = p["channels"]
            rows.append([p["phase"], _fmt_s(p["start_s"]), _fmt_s(p["duration_s"])]
                        + [_short_phase_cell(chans.get(c) or {}) for c in CHANNELS]
                        + ["; ".join(_channel_group_reasons(chans, opts.get("linear_region_min_samples")))])
        r.heading(f"Flight {f['index']}: phases without a linear-region exponent", level=3)
        r.table(["phase", "start (s)", "duration (s)"] + [_CHANNEL_LABELS[c] for c in CHANNELS] + ["why no \u03bb_max"],
                rows, caption=f"Flight {f['index']}: \u03bb_S (1/s) of each phase alone, for the phases where no "
                              "channel has a linear-region exponent \u03bb_max",
                align=["l", "r", "r"] + ["r"] * len(CHANNELS) + ["l"],
                note="\u03bb_S: the short-horizon exponent of the phase alone (see 'Local stability' for the "
                     "pooled values); red: not significant in its surrogate tests; \u2014: none for the phase alone "
                     "(too little data: the reason is in results.json, and the cell's tooltip in the HTML report). "
                     "Every channel's reason and parameters are in results.json and exponents.csv; the model's values "
                     "for these phases are under 'Model prediction'.")
    for p in analysed:
        if not has_lambda_max(p):  # in one of the two tables above
            continue
        r.heading(f"Flight {f['index']}: {p['phase']}", level=3)
        caption = _exponent_table(r, f, p, tables.get("first"))
        tables.setdefault("first", caption)
        chans = p.get("channels", {})
        comp = p.get("comparison")
        cats = [_CHANNEL_LABELS[c] for c in CHANNELS]
        series = [{"label": "flight (interval)", "values": [chans[c].get("lambda_max") for c in CHANNELS],
                   "lo": [chans[c].get("ci_low") for c in CHANNELS], "hi": [chans[c].get("ci_high") for c in CHANNELS],
                   "hollow": [surrogate_fails(chans[c]) for c in CHANNELS]}]
        if comp:
            series.append({"label": "model", "values": [comp[c].get("model") for c in CHANNELS], "marker": "s"})
        if any(v is not None for v in series[0]["values"]) or comp:
            fig = F.exponent_errorbars(cats, series, title=f"Flight {f['index']} {p['phase']}: \u03bb_max per channel")
            r.figure(fig, "Largest exponent per channel with its interval (the 95% bootstrap interval widened by the "
                          "method's own uncertainty; hollow: not significant "
                          "in the surrogate test)" + (", and the model's value for the same phase and cable." if comp else "."),
                     dpi=100)
        _divergence_figure(r, f, p)


def _model_section(r, d: dict, F) -> None:
    """The model's spectra per phase (convergence figures) and its per-channel table."""
    opts = d.get("options", {}) or {}
    model = d.get("model") or {}
    mph = model.get("phases") or {}
    r.heading("Model prediction", new_page=True)
    if not mph:
        r.paragraph("The model prediction was not computed (" + (
            "disabled" if not opts.get("model", True) else "no cable density or no analysed phase") + ").",
            style="warning")
    else:
        r.paragraph(f"Lyapunov spectrum of the tethered-UAV model (Tang et al. 2024) for cable density "
                    f"{_fmt(model.get('density_g_cm3'))} g/cm\u00b3, parameter set "
                    f"{model.get('preset') or 'default'}, method {model.get('method')}.")
        for ph in ANALYSED_PHASES:
            ms = mph.get(ph)
            if not ms:
                continue
            if ms.get("reason"):
                r.paragraph(f"Model, {ph}: no spectrum: {ms['reason']}", style="warning")
                continue
            ht, h = ms.get("history_t"), ms.get("history")
            labels = _model_labels(ms)
            if ht is not None and h is not None:
                hl = [labels[i] for i in range(min(len(labels), 12)) if labels[i] in CHANNELS] or None
                fig = F.spectrum_convergence(ht, h, labels, title=f"Model, {ph}: exponent convergence", highlight=hl)
                r.figure(fig, f"Running exponent estimates of the model during {ph} against integration time "
                              "(cf. Tang et al. 2024, Figs. 8-10); the six state channels compared with the flight are "
                              "drawn in colour.", dpi=100)
        rows = []
        for ch in CHANNELS:
            rows.append([_CHANNEL_LABELS[ch]] + [_fmt(((mph.get(ph) or {}).get("per_channel") or {}).get(ch))
                                                 for ph in ANALYSED_PHASES])
        r.table(["channel"] + [f"{ph} (1/s)" for ph in ANALYSED_PHASES], rows,
                caption="Model exponents per channel and phase", align=["l", "r", "r", "r"])


def _flight_vs_model_section(r, d: dict) -> None:
    """The per-channel flight exponents against the model's."""
    flights = d.get("flights", []) or []
    r.heading("Flight against model")
    mrows = _model_table_rows(d)
    has_model = any(p.get("comparison") for f in flights for p in f.get("phases", []))
    if mrows:
        r.table(["flight", "phase", "channel", "flight \u03bb (1/s)", "interval", "model \u03bb (1/s)",
                 "flight \u2212 model", "ratio", "model in CI", "same sign"], mrows,
                caption="Measured against predicted exponents (channels with a flight estimate)",
                note="\u2020 / red: not significant in the surrogate test. 'model in CI': the model's value lies "
                     "inside the flight's interval (the 95% bootstrap interval widened by the method's own "
                     "uncertainty: fit window, dimension, noise treatment, bias). Ratio and sign are not given where the model's "
                     "exponent is numerically zero (|\u03bb| < 1e-6 1/s). Channels without a flight estimate are "
                     "left out (the exponent tables give the reasons; all rows are in flight_vs_model.csv).",
                align=["c", "l", "l", "r", "r", "r", "r", "r", "c", "c"])
    elif has_model:
        r.paragraph("No channel of any analysed phase has a linear-region exponent \u03bb_max, so there is nothing to "
                    "compare with the model (the exponent tables give the reasons). The pooled \u03bb_S above are not "
                    "set against the model either: they are divergence rates over a short declared horizon, "
                    "positive even for noise, while the model's are asymptotic exponents.", style="warning")
    else:
        r.paragraph("No comparison is available (no model prediction or no analysed phase).", style="small")


def _log_contents_section(r, d: dict) -> None:
    """The log's text messages and message counts."""
    from . import Details

    r.heading("Log contents")
    msgs = d.get("log_messages") or []
    counts = d.get("message_counts") or {}
    if msgs:
        det = Details(f"Text messages in the log ({len(msgs)} shown)")
        from . import Table

        det.blocks.append(Table(["time (s)", "type", "text"],
                                [[_fmt_s(m.get("time_s")), m.get("type", ""), m.get("text", "")] for m in msgs],
                                align=["r", "l", "l"]))
        r.add(det)
    else:
        r.paragraph("The log has no text messages.", style="small")
    params = d.get("log_parameters") or {}
    if params:
        from . import Table

        det = Details(f"Log parameters ({len(params)}; your browser's find searches them)")
        det.blocks.append(Table(["parameter", "value"], [[k, _param_value(v)] for k, v in params.items()],
                                align=["l", "r"]))
        r.add(det)
    else:
        r.paragraph("The log records no parameters.", style="small")
    if counts:
        top = sorted(counts.items(), key=lambda kv: (-int(kv[1] or 0), kv[0]))[:40]
        det = Details(f"Message types ({len(counts)}; most frequent first)")
        from . import Table

        det.blocks.append(Table(["type", "count"], [[k, str(v)] for k, v in top], align=["l", "r"],
                                note=None if len(counts) <= 40 else f"{len(counts) - 40} rarer types in results.json."))
        r.add(det)


def _channel_group_reasons(channels: dict, min_samples=None) -> list[str]:
    """Reasons with the channels that share them, short form (e.g. ``"x, y: the log has no ..."``)."""
    groups: dict[str, list[str]] = {}
    short_n: list[int] = []
    short_rate: set[str] = set()
    short_ch: list[str] = []
    for ch in CHANNELS:
        c = channels.get(ch) or {}
        reason = c.get("reason") or "no estimate"
        if reason.startswith("phase too short") and c.get("n") is not None:
            short_ch.append(ch)
            short_n.append(int(c["n"]))
            if c.get("dt"):
                short_rate.add(f"{1.0 / c['dt']:.3g} Hz")
            continue
        key = reason.replace(f" for {ch}", "")
        groups.setdefault(key, []).append(ch)
    out = []
    if short_ch:
        lo, hi = min(short_n), max(short_n)
        n = f"{lo}" if lo == hi else f"{lo}\u2013{hi}"
        need = f"; at least {min_samples} needed" if min_samples else ""
        out.append(f"{', '.join(short_ch)}: too short ({n} samples at {'/'.join(sorted(short_rate)) or '?'}{need})")
    out.extend(f"{', '.join(chs)}: {k}" for k, chs in groups.items())
    return out


def _model_labels(ms: dict) -> list[str]:
    labels = ms.get("labels") or ms.get("state_labels")
    if isinstance(labels, list) and labels:
        return [str(x) for x in labels]
    return ["x", "y", "z", "roll", "pitch", "yaw", "u", "v", "w", "p", "q", "r"]


def _methods(r, d: dict) -> None:
    params = d.get("parameters", {}) or {}
    lyap = params.get("lyapunov", {}) or {}
    opts = d.get("options", {}) or {}
    r.heading("Methods", new_page=True)
    r.paragraph(
        "Reading and segmentation. The log is read into SI units in a local north-east-up frame (x north, y east, "
        "z up, metres from home; roll, pitch, yaw in radians). The flight-phase segmentation splits each flight into "
        "takeoff, hover, landing, maneuver and ground from altitude, climb rate, throttle, arming and the autopilot's "
        "events" + (" (phase boundaries were given manually)." if opts.get("phases_override") else "."))
    r.paragraph(
        "Series. For every takeoff, hover and landing phase each channel is cut to the phase, NaNs and duplicated "
        "timestamps are dropped, sample-and-hold repeats are removed when more than "
        f"{int(HOLD_FRACTION * 100)}% of consecutive samples repeat exactly in runs of one regular length "
        "(upsampled GPS; irregular repeats are quantisation and are kept), and the series is "
        "resampled by linear interpolation to a uniform grid at its native rate (median sampling interval in the "
        "phase). Yaw is unwrapped first. Then the per-channel preprocessing below is applied; the same series feeds the "
        "surrogates, so the test compares like with like.")
    prep = params.get("preprocessing", {}) or {}
    why = params.get("preprocessing_why", {}) or {}
    r.table(["channel", "preprocessing", "why"],
            [[_CHANNEL_LABELS.get(c, c), prep.get(c, ""), why.get(c, "")] for c in CHANNELS],
            caption="Channel preprocessing", align=["l", "l", "l"])
    r.paragraph(
        "Exponent. The largest Lyapunov exponent is estimated with Rosenstein's method: delay embedding (lag from the "
        "first minimum of the average mutual information, dimension from Cao's false-neighbour statistics unless "
        "forced), nearest neighbours outside a Theiler window, the mean log divergence against time, and a straight "
        "line fitted to its linear region. The 95% interval is a moving-block bootstrap over reference points; the "
        f"p-value is a one-sided rank test against {opts.get('n_surrogates')} surrogate series "
        f"({_surrogate_kind(d)}) analysed with the identical pipeline. Each (flight, phase, channel) task has its "
        "own seed derived from "
        "the base seed and the task key, so results do not depend on --jobs.")
    r.paragraph(
        "Model. The tethered-UAV model of Tang et al. (2024) (rigid-body quadrotor with catenary cable tension) is "
        "integrated for the same phase and cable density, and its Lyapunov spectrum is computed; the exponents "
        "attached to x, y, z, roll, pitch and yaw are compared with the measured ones. The flight-against-model table "
        "reports the difference, the ratio, whether the model value lies in the flight's interval and whether the "
        "signs agree.")
    loc = params.get("local_stability") or {}
    if loc:
        r.paragraph(
            "Local stability. " + str(loc.get("method", "")) + ". Parameters (resampling interval, lag, dimension, "
            "Theiler window, horizons) are chosen once per phase type and channel from the pooled data (or read "
            "from --estimator-config) and used for the log, each flight and each phase alike; the ones used are the "
            "estimator_config of results.json. Interval: " + str(loc.get("bootstrap", "")) + ". Surrogates: "
            + str(loc.get("surrogates", "")) + ". False discovery rate: " + str(loc.get("fdr", "")) + ".")
        r.table(["local-stability setting", "value"], [[k, _short(v)] for k, v in loc.items() if k != "method"],
                caption="Local-stability settings", align=["l", "l"])
    auto = ("lag", "m", "theiler")
    r.table(["estimator setting", "value"],
            [[k, "automatic (per series)" if v is None and k in auto else _short(v)] for k, v in lyap.items()],
            caption="Exponent estimation settings", align=["l", "l"])
    seg = sorted((params.get("segmentation") or {}).items())
    if seg:
        r.table(["segmentation parameter", "value"], [[k, _short(v)] for k, v in seg], max_rows=80,
                caption="Phase segmentation parameters", align=["l", "r"])
    mp = (params.get("model") or {}).get("parameters")
    if isinstance(mp, dict) and mp:
        flat = _flatten(mp)
        from . import Details, Table

        det = Details(f"Model parameter set ({len(flat)} values)")
        det.blocks.append(Table(["parameter", "value"], [[k, _short(v)] for k, v in flat[:200]], align=["l", "r"]))
        r.add(det)
    v = d.get("versions") or {}
    r.paragraph("Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()) + ".", style="small")
    r.paragraph("References: Rosenstein, Collins & De Luca (1993) Physica D 65, 117; Theiler et al. (1992) Physica D "
                "58, 77; Schreiber & Schmitz (1996) PRL 77, 635; Dingwell & Cusumano (2000) Chaos 10, 848; Bruijn, "
                "Meijer, Beek & van Di\u00ebn (2013) J. R. Soc. Interface 10, 20120999; Benjamini & Hochberg (1995) "
                "J. R. Stat. Soc. B 57, 289; Tang et al. (2024) Appl. Sci. 14, 4253.",
                style="small")


def _surrogate_kind(d: dict) -> str:
    names = {"iaaft": "IAAFT: same amplitude distribution and nearly the same power spectrum",
             "phase": "phase-randomised: same power spectrum"}
    for f in d.get("flights", []):
        for p in f.get("phases", []):
            for c in (p.get("channels") or {}).values():
                k = (c.get("parameters") or {}).get("surrogate_kind")
                if k:
                    return names.get(k, str(k))
    return "as configured in the estimator"


def _param_value(v) -> str:
    """A log parameter as the log holds it: ArduPilot stores them as float32, so up to 7 significant digits,
    without padding (``0.15``, ``4.5``, ``1``)."""
    if isinstance(v, float) and math.isfinite(v):
        return f"{v:.7g}"
    return str(v)


def _short(v, limit: int = 160) -> str:
    if isinstance(v, float):
        return _fmt(v, 4)
    s = json.dumps(v, ensure_ascii=False) if isinstance(v, (dict, list)) else str(v)
    return s if len(s) <= limit else s[: limit - 1] + "\u2026"


def _flatten(d: dict, prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.extend(_flatten(v, key + "."))
        else:
            out.append((key, v))
    return out
