"""The comparison report of ``logcheck compare``: HTML + PDF + JSON + CSV from a comparison dict.

Everything is built from the ``comparison.json`` dict alone (the
:class:`logcheck.compare.ComparisonResult` layout), so a report can be
re-rendered from a saved JSON.  Blocks are the shared
:mod:`logcheck.report` building blocks: every string (cable labels, file
names, error messages from logs) is plain text, escaped by the HTML renderer
and drawn literally in the PDF and in figures.

Output directory (written atomically)::

    index.html        self-contained report
    report.pdf        the same content
    comparison.json   the full comparison (strict JSON)
    comparison.csv    one row per group x phase x channel (+ overall rows)
    flights.csv       one row per flight x phase x channel: the per-flight exponents

Size: about 490 lines of code, one function per section of the comparison report plus its CSV
tables.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any, Sequence

from .._textsafe import safe_cell
from . import Cell, Details, Report, fmt_num, write_report_dir

__all__ = ["build_report", "comparison_csv", "flights_csv", "write_comparison_report",
           "strip_figure", "displacement_figure"]

from ..vocabulary import CHANNEL_SYMBOLS as _SYMBOL  # noqa: E402
from ..vocabulary import SERIES_COLORS as _COLORS  # noqa: E402


def _no_overall_reason(data: dict, label: str, base: str, ph: str) -> str:
    """Why a group x phase has no overall change: no estimate there or in the baseline, no % change on the
    channel set every group shares (the sum runs over one set, so that the groups' sums compare), or only
    near-zero baselines."""
    def chans(g):
        return (data["stats"][g][ph].get("channels") or {}).items()

    ov = data["stats"][label][ph].get("overall") or {}
    if not any((ch or {}).get("mean") is not None for _, ch in chans(label)):
        return "no estimate"
    own = [c for c, ch in chans(label) if ((ch or {}).get("vs_baseline") or {}).get("pct_change") is not None]
    if not own:
        return f"no change to sum (the baseline {base} has no estimate in this phase)"
    if ov.get("channels_flagged_near_zero_baseline") and not set(own) - set(ov["channels_flagged_near_zero_baseline"]):
        return "not summed (every channel's baseline mean is indistinguishable from 0)"
    return (f"not summed ({len(own)} channel{'s' if len(own) != 1 else ''} with a change here, none with one in "
            "every cable: the sum runs over one channel set shared by all)")

def _pct(v, arrow=None) -> str:
    if v is None:
        return "\u2014"
    if arrow == "─":
        return "(─)"
    return f"({arrow or ''} {abs(v):.2f}%)".replace("( ", "(")


def _p(v) -> str:
    if v is None:
        return "\u2014"
    return "<0.001" if v < 0.001 else f"{v:.3f}"


def quantity_label(data: dict) -> str:
    """What the per-flight exponents of a comparison are (``settings.quantity``)."""
    q = (data.get("settings") or {}).get("quantity", "lambda_max")
    return ("short-horizon exponents λ_S (pooled segments, parameters shared by all cables)" if q == "lambda_s"
            else "largest Lyapunov exponents (linear region)")


def _pooled_table(r, data: dict, ph: str) -> None:
    """Every segment of every flight of a cable pooled: lambda_S with its interval, per channel and cable."""
    gp = data.get("group_pooled") or {}
    if not gp:
        return
    rows = []
    chans = [c for c in ("x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "p", "q", "r")
             if any(c in ((gp.get(g["label"]) or {}).get(ph) or {}) for g in _groups(data))]
    for c in chans:
        row = [c]
        for g in _groups(data):
            cell = ((gp.get(g["label"]) or {}).get(ph) or {}).get(c) or {}
            v, ci = cell.get("lambda_s"), cell.get("lambda_s_ci")
            if v is None:
                row.append("\u2014")
            else:
                text = f"{fmt_num(v)} [{fmt_num(ci[0])}, {fmt_num(ci[1])}]" if ci else fmt_num(v)
                row.append(text + (" *" if cell.get("significant") else ""))
        rows.append(row)
    if rows:
        r.table(["channel"] + [g["label"] for g in _groups(data)], rows,
                caption=f"{ph}: \u03bb_S (1/s) of each cable with every segment of every flight pooled, 95% CI",
                note="One estimate per cable from all its segments (parameters shared by all cables); the interval "
                     "resamples segments and blocks, so a cable flown once still gets one. *: significant against "
                     "both surrogate nulls after Benjamini-Hochberg over the cable's cells.",
                align=["l"] + ["r"] * len(_groups(data)))


def _groups(data) -> list[dict]:
    return list(data.get("groups") or [])


def _density(g: dict) -> str:
    d = g.get("density_g_cm3")
    return "unknown" if d is None else f"{d:g} g/cm³"


# ----------------------------------------------------------------------------------------------- figures
def _plain_figure(width_in: float, height_in: float):
    """A Figure with an Agg canvas and no layout engine (fixed margins: several times faster to render)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    return fig


def strip_figure(data: dict, phase: str):
    """Box + strip plot of per-flight exponents for one phase: one panel per channel, one box per cable."""
    import numpy as np

    from .figures import empty_note, plain

    groups = _groups(data)
    chans = data.get("channels") or list(_SYMBOL)
    fig = _plain_figure(8.0, 4.6)
    fig.subplots_adjust(left=0.08, right=0.985, top=0.88, bottom=0.08, hspace=0.42, wspace=0.32)
    axes = fig.subplots(2, 3).ravel()
    rng = np.random.default_rng(0)  # jitter only; fixed so the PNG is reproducible
    for ax, c in zip(axes, chans):
        series, pos = [], []
        for gi, g in enumerate(groups):
            rec = ((data["stats"].get(g["label"]) or {}).get(phase) or {}).get("channels", {}).get(c, {})
            vals = np.array([v for v in rec.get("values", []) if v is not None], dtype=float)
            series.append(vals)
            pos.append(gi)
            if vals.size:
                ax.plot(gi + rng.uniform(-0.12, 0.12, vals.size), vals, ls="none", marker="o", ms=3.5,
                        color=_COLORS[gi % len(_COLORS)], alpha=0.8)
        nonempty = [(p, s) for p, s in zip(pos, series) if s.size]
        if not nonempty:
            notes = [((data["stats"].get(g["label"]) or {}).get(phase) or {}).get("channels", {}).get(c, {}).get("note")
                     for g in groups]
            note = next((n for n in notes if n), None)
            empty_note(ax, f"no flight of any cable has a value for this channel in the {phase} phase"
                           + (f": {note}" if note else ""), 30)
        if nonempty:
            ax.boxplot([s for _, s in nonempty], positions=[p for p, _ in nonempty], widths=0.5,
                       showfliers=False, medianprops={"color": "#222"}, boxprops={"color": "#555"},
                       whiskerprops={"color": "#555"}, capprops={"color": "#555"})
        ax.set_xticks(range(len(groups)), [plain(g["label"], 14) for g in groups], fontsize=7)
        ax.set_xlim(-0.6, len(groups) - 0.4)
        ax.set_title(_SYMBOL.get(c, plain(c)), fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("exponent (1/s)", fontsize=8)
    axes[3].set_ylabel("exponent (1/s)", fontsize=8)
    fig.suptitle(plain(f"Per-flight {quantity_label(data)}, {phase}"), fontsize=10)
    return fig


def displacement_figure(data: dict):
    """x and y displacement from the takeoff point during takeoff, every flight, coloured by cable (Fig. 15)."""
    from .figures import empty_note, plain

    groups = _groups(data)
    color = {g["label"]: _COLORS[i % len(_COLORS)] for i, g in enumerate(groups)}
    style = {g["label"]: ("-", "--", ":", "-.")[i % 4] for i, g in enumerate(groups)}  # overlapping traces stay visible
    fig = _plain_figure(8.0, 4.4)
    fig.subplots_adjust(left=0.09, right=0.985, top=0.9, bottom=0.1, hspace=0.12)
    ax_x, ax_y = fig.subplots(2, 1, sharex=True)
    labelled = set()
    for f in data.get("flights") or []:
        tr = f.get("takeoff_displacement")
        if not tr:
            continue
        lab = f["group"]
        t = [v if v is not None else float("nan") for v in tr["t_s"]]
        t0 = next((v for v in t if not math.isnan(v)), 0.0)
        t = [v - t0 for v in t]
        kw = {"color": color.get(lab, "#444"), "ls": style.get(lab, "-"), "lw": 1.0, "alpha": 0.8}
        if lab not in labelled:
            kw["label"] = plain(f"{lab} ({_density(next(g for g in groups if g['label'] == lab))})", 40)
            labelled.add(lab)
        ax_x.plot(t, [v if v is not None else float("nan") for v in tr["x_m"]], **kw)
        kw.pop("label", None)
        ax_y.plot(t, [v if v is not None else float("nan") for v in tr["y_m"]], **kw)
    ax_x.set_ylabel("x (m, north)", fontsize=8)
    ax_y.set_ylabel("y (m, east)", fontsize=8)
    ax_y.set_xlabel("time since takeoff start (s)", fontsize=8)
    for ax in (ax_x, ax_y):
        ax.grid(alpha=0.3)
        ax.axhline(0, color="#444", lw=0.5)
        ax.tick_params(labelsize=7)
    if labelled:
        ax_x.legend(fontsize=7, loc="best")
    else:
        for ax in (ax_x, ax_y):
            empty_note(ax, "no flight has a takeoff with a horizontal position (the takeoff was not found, "
                           "or the log has no position during it)", 60)
    fig.suptitle("Displacement in x and y during takeoff, per cable (cf. Tang et al. 2024, Fig. 15)", fontsize=10)
    return fig


# ----------------------------------------------------------------------------------------------- tables
def _paper_table(data: dict, phase: str) -> tuple[list[str], list[list[Any]]]:
    """The paper's Tables 2-4 layout: mean exponent per cable with (arrow % change) against the baseline."""
    groups = _groups(data)
    cols = ["Parameter"] + [f"{g['label']} ({_density(g)}), n={g['n_flights']}" for g in groups]
    rows = []
    for c in data.get("channels") or []:
        row: list[Any] = [_SYMBOL.get(c, c)]
        for g in groups:
            rec = data["stats"][g["label"]][phase]["channels"][c]
            txt = fmt_num(rec["mean"], 5)
            vb = rec.get("vs_baseline")
            if vb is None:
                row.append(Cell(txt, title="baseline"))
                continue
            txt = f"{txt} {_pct(vb['pct_change'], vb['arrow'])}" if rec["mean"] is not None else txt
            if vb["significant"] is None:
                row.append(Cell(txt, mark="na", title=vb.get("note") or "no test"))
            elif vb["significant"]:
                row.append(Cell(txt, mark="ok", title=f"significant: Holm-adjusted p = {_p(vb['p_holm'])}"))
            else:
                row.append(Cell(txt, mark="fail", title=f"not significant: Holm-adjusted p = {_p(vb['p_holm'])}"))
        rows.append(row)
    ov_row: list[Any] = ["overall stability change (Σ|%|)"]
    for g in groups:
        ov = data["stats"][g["label"]][phase].get("overall")
        if ov is None:
            ov_row.append("baseline")
            continue
        if ov["overall_change_pct"] is None:
            ov_row.append(Cell("\u2014", mark="na", title=ov.get("note") or ""))
            continue
        txt = f"{ov['overall_change_pct']:.2f}% ({ov['direction'] or 'n/a'}), p = {_p(ov['p_value'])}"
        used = ov.get("channels_used") or []
        if len(used) < len(data.get("channels") or used):
            txt += " over " + ", ".join(_SYMBOL.get(c, c) for c in used)
        mark = "na" if ov["significant"] is None else ("ok" if ov["significant"] else "fail")
        ov_row.append(Cell(txt, mark=mark, title=ov.get("note") or f"permutation test, {ov['n_perm']} relabellings"))
    rows.append(ov_row)
    return cols, rows


def _detail_rows(data: dict, phase: str) -> list[list[Any]]:
    base = data["baseline"]
    model = data.get("model") or {}
    mgroups = model.get("groups") or {}
    rows = []
    for g in _groups(data):
        lab = g["label"]
        for c in data.get("channels") or []:
            rec = data["stats"][lab][phase]["channels"][c]
            vb = rec.get("vs_baseline") or {}
            mrec = (mgroups.get(lab) or {}).get(phase) or {}
            mval = (mrec.get("per_channel") or {}).get(c)
            mpct = (mrec.get("pct_change") or {}).get(c)
            sig = vb.get("significant")
            sig_cell = ("baseline" if lab == base else
                        Cell("no test", mark="na", title=vb.get("note") or "") if sig is None else
                        Cell("yes", mark="ok") if sig else Cell("no", mark="fail"))
            ci = "\u2014" if rec["ci_low"] is None else f"[{fmt_num(rec['ci_low'], 3)}, {fmt_num(rec['ci_high'], 3)}]"
            pc = "\u2014" if lab == base or vb.get("pct_change") is None else _pct(vb["pct_change"], vb.get("arrow"))
            pci = ("\u2014" if lab == base or vb.get("pct_ci_low") is None else
                   f"[{vb['pct_ci_low']:.1f}, {vb['pct_ci_high']:.1f}]")
            n_txt = str(rec["n"]) if lab == base else f"{vb.get('n_group', rec['n'])} vs {vb.get('n_baseline', '?')}"
            rows.append([
                lab, _SYMBOL.get(c, c), n_txt, fmt_num(rec["mean"], 4), ci, pc, pci,
                _p(vb.get("p_value")), _p(vb.get("p_holm")), sig_cell,
                fmt_num(mval, 3), "\u2014" if lab == base or mpct is None else _pct(mpct, _arrow(mpct)),
            ])
    return rows


def _arrow(v):
    from logcheck.compare.stats import arrow

    return arrow(v)


class _DeferredReport(Report):
    """A report whose figures may be specs (:class:`~logcheck.report.deferred.FigSpec`), drawn later."""

    def figure(self, fig, caption, alt=None, dpi=110):
        from .deferred import FigSpec, PendingFigure

        if isinstance(fig, FigSpec):
            return self.add(PendingFigure(fig, caption, alt, int(dpi)))
        return super().figure(fig, caption, alt, dpi)


def _spec(func, *args):
    from .deferred import FigSpec

    return FigSpec(func.__name__, args, {}, func)


def build_report(data: dict, jobs: int | None = 1, pool=None, figure_cache=None) -> Report:
    """Lay out the comparison report (blocks for the HTML and PDF renderers).

    The figures are drawn after the layout: in ``jobs`` processes (default 1), or left drawing in
    ``pool`` (an open process pool), each then read when first needed (see
    :func:`logcheck.report.deferred.render_pending`); the files do not depend on either.
    """
    from .deferred import render_pending

    groups = _groups(data)
    labels = [g["label"] for g in groups]
    base = data["baseline"]
    settings = data.get("settings") or {}
    run = data.get("run") or {}
    r = _DeferredReport(
        title="Cable comparison: " + " vs ".join(labels),
        subtitle=f"Baseline cable: {base}. Largest Lyapunov exponents per flight, phase and channel; "
                 f"changes as in Tang et al. (2024), Tables 2-4.",
        meta={"generator": f"logcheck {(data.get('versions') or {}).get('logcheck', '')} compare"},
    )
    _summary_section(r, data, groups, base, settings, run)
    _cables_section(r, data, groups, base, settings)
    for ph in data["phases"]:
        _phase_section(r, data, groups, base, settings, ph)
    _displacement_section(r, data, groups, base, settings)
    _model_section(r, data, groups, base, settings)
    from .deferred import LAZY_FIGURES
    from .spectrum_section import compare_spectrum_section

    compare_spectrum_section(r, data, LAZY_FIGURES)

    _logs_section(r, data, groups, base, settings)
    _method_section(r, data, groups, base, settings)
    return render_pending(r, jobs, pool, cache=figure_cache)


def _summary_section(r, data: dict, groups: list, base: str, settings: dict, run: dict) -> None:
    """The summary: groups, run counts, test settings, the overall change per cable and why a test may not be possible."""
    r.heading("Summary", anchor="summary")
    r.kv([
        ("groups", ", ".join(f"{g['label']} ({_density(g)}): {g['n_flights']} flights in {g['n_logs_ok']}/{g['n_logs']} logs"
                             for g in groups)),
        ("baseline", base),
        ("logs analysed / from cache / failed",
         f"{run.get('analysed', '?')} / {run.get('cached', '?')} / {run.get('failed', len(data.get('failed') or []))}"),
        ("significance level", f"alpha = {settings.get('alpha')}"),
        ("bootstrap / permutations / seed", f"{settings.get('n_boot')} / {settings.get('n_perm')} / {settings.get('seed')}"),
    ])
    findings = []
    for g in groups:
        if g["label"] == base:
            continue
        parts = []
        for ph in data["phases"]:
            ov = data["stats"][g["label"]][ph].get("overall") or {}
            if ov.get("overall_change_pct") is None:
                parts.append(f"{ph}: {_no_overall_reason(data, g['label'], base, ph)}")
                continue
            sig = ("no test (too few flights)" if ov.get("significant") is None else
                   "significant" if ov["significant"] else "not significant")
            parts.append(f"{ph} {ov['overall_change_pct']:.1f}% ({ov.get('direction')}; p = {_p(ov.get('p_value'))}, {sig})")
        findings.append(f"{g['label']} vs {base}: overall stability change " + "; ".join(parts))
    if findings:
        r.bullets(findings)
    small = [g for g in groups if g["n_flights"] < 2]
    if small:
        r.paragraph(
            "No significance claim for " + ", ".join(f"{g['label']} ({g['n_flights']} flight{'s' if g['n_flights'] != 1 else ''})"
                                                     for g in small)
            + ": a test of a difference needs at least two flights with an estimate in each group; "
              "their means are shown but nothing is called significant.", style="warning")
    from logcheck.compare.stats import min_attainable_p

    alpha = settings.get("alpha", 0.05)
    nb = next((g["n_flights"] for g in groups if g["label"] == base), 0)
    mins = []
    for g in groups:
        if g["label"] == base or g["n_flights"] < 2 or nb < 2:
            continue
        mp = min_attainable_p(g["n_flights"], nb)
        if mp * len(data.get("channels") or [1]) >= alpha:
            mins.append(f"{g['label']} ({g['n_flights']} vs {nb} flights: smallest possible p = {mp:.3g}, "
                        f"x{len(data.get('channels') or [1])} for Holm)")
    if mins:
        r.paragraph("Too few flights for any per-channel difference to be significant at alpha = "
                    f"{alpha:g} after the Holm adjustment: " + "; ".join(mins)
                    + ". The changes are shown, but fly more flights per cable to test them.", style="note")
    if data.get("failed"):
        r.paragraph(f"{len(data['failed'])} log(s) could not be analysed and were skipped (listed below).", style="warning")
    for w in data.get("warnings") or []:
        r.paragraph(w, style="warning")


def _cables_section(r, data: dict, groups: list, base: str, settings: dict) -> None:
    """The cables compared: density (and its source), length, cross-section, logs and flights."""
    r.heading("Cables", anchor="cables")
    r.table(["cable", "density", "density from", "length (m)", "cross-section (m²)", "logs", "analysed", "flights"],
            [[g["label"], _density(g), g.get("density_source") or "", fmt_num(g.get("length_m")),
              fmt_num(g.get("cross_section_m2")), str(g["n_logs"]), str(g["n_logs_ok"]), str(g["n_flights"])]
             for g in groups], align=["l", "r", "l", "r", "r", "r", "r", "r"])


def _phase_section(r, data: dict, groups: list, base: str, settings: dict, ph: str) -> None:
    """One phase: the paper-style table, the per-flight strip plot, the statistics and the pooled cells."""
    r.heading(f"{ph.capitalize()} phase", anchor=f"phase-{ph}", new_page=True)
    if all(data["stats"][g["label"]][ph]["channels"][c]["n"] == 0 for g in groups for c in data["channels"]):
        why: dict[str, int] = {}
        for f in data.get("flights") or []:
            for c, text in ((f.get("reasons") or {}).get(ph) or {}).items():
                key = str(text).split(":")[0][:80]
                why[key] = why.get(key, 0) + 1
        top = sorted(why.items(), key=lambda kv: -kv[1])[:3]
        r.paragraph(f"No flight has an exponent for the {ph} phase"
                    + (": " + "; ".join(f"{k} ({n}x)" for k, n in top) if top else
                       " (no flight has this phase)") + ". See flights.csv for every reason.", style="warning")
    cols, rows = _paper_table(data, ph)
    r.table(cols, rows, caption=f"Mean per-flight {quantity_label(data)} (1/s) during {ph} and % change "
                                f"against {base}",
            note="↑ exponent larger (less stable), ↓ smaller, ─ unchanged at two decimals. Green: significant "
                 "(Holm-adjusted Mann-Whitney p < alpha); red: not significant; grey: no test possible.",
            align=["l"] + ["r"] * len(groups))
    r.figure(_spec(strip_figure, data, ph), caption=f"Per-flight exponents during {ph}, per cable (boxes: quartiles).")
    lvl = int(round(100 * settings.get("ci_level", 0.95)))
    r.table(["cable", "channel", "flights", "mean", f"{lvl}% CI", "% change", f"{lvl}% CI", "p", "p (Holm)",
             "signif.", "model λ", "model %"],
            _detail_rows(data, ph),
            caption=f"{ph}: statistics per cable and channel, with the tethered model's prediction",
            note="n flights: group vs baseline flights with an estimate. Model: logcheck.model.phase_spectrum "
                 "at the cable's density, percentage change against the baseline cable's density.",
            align=["l", "l", "r", "r", "r", "r", "r", "r", "r", "c", "r", "r"])
    _pooled_table(r, data, ph)


def _displacement_section(r, data: dict, groups: list, base: str, settings: dict) -> None:
    """The takeoff displacement per cable (the paper's Fig. 15) and its largest excursions."""
    r.heading("Takeoff displacement", anchor="displacement", new_page=True)
    r.figure(_spec(displacement_figure, data), caption="x and y displacement from the takeoff point during takeoff, "
                                                "one line per flight, coloured by cable (the paper's Fig. 15).")
    disp = data.get("displacement") or {}
    drows = []
    for g in groups:
        d = disp.get(g["label"]) or {}
        row = [g["label"]]
        for k in ("takeoff_max_abs_x_m", "takeoff_max_abs_y_m"):
            v = d.get(k) or {}
            txt = f"{fmt_num(v.get('mean'), 3)} (n={v.get('n', 0)})"
            if g["label"] != base and v.get("pct_change") is not None:
                txt += f" {_pct(v['pct_change'], v.get('arrow'))}, p = {_p(v.get('p_value'))}"
            row.append(txt)
        drows.append(row)
    r.table(["cable", "max |x| during takeoff (m)", "max |y| during takeoff (m)"], drows,
            caption="Largest horizontal excursion during takeoff, mean over flights (Mann-Whitney p against the baseline)",
            align=["l", "r", "r"])


def _model_section(r, data: dict, groups: list, base: str, settings: dict) -> None:
    """The model's exponents per cable and phase, and their convergence (the paper's Figs. 8-10)."""
    model = data.get("model") or {}
    r.heading("Model prediction", anchor="model")
    if model.get("available"):
        r.paragraph(f"Tethered-UAV model (logcheck.model.phase_spectrum, method {model.get('method')!s}, "
                    f"preset {model.get('preset') or 'default'}) at each cable's density; the values are the model's "
                    "own output, the percentages are against the baseline cable's density.")
        mg = model.get("groups") or {}
        mrows = []
        for g in groups:
            phs = mg.get(g["label"]) or {}
            if not phs:
                continue
            for c in data["channels"]:
                cells = [g["label"], _SYMBOL.get(c, c)]
                for ph in data["phases"]:
                    m = phs.get(ph)
                    if not m:
                        cells.append("\u2014")
                        continue
                    v = m["per_channel"].get(c)
                    p = (m.get("pct_change") or {}).get(c)
                    cells.append(fmt_num(v, 3) + ("" if p is None else f" {_pct(p, _arrow(p))}"))
                mrows.append(cells)
            if g["label"] != base:
                mrows.append([g["label"], "overall Σ|%|"] + [
                    "\u2014" if (phs.get(ph) or {}).get("overall_change_pct") is None
                    else f"{phs[ph]['overall_change_pct']:.1f}%" for ph in data["phases"]])
        r.table(["cable", "channel"] + list(data["phases"]), mrows,
                caption="Model exponents (1/s) per phase and channel, (% change) against the baseline cable",
                align=["l", "l"] + ["r"] * len(data["phases"]))
        from .deferred import LAZY_FIGURES as figures

        for ph in data["phases"]:
            runs = [(g["label"], (mg.get(g["label"]) or {}).get(ph, {}).get("history_t"),
                     (mg.get(g["label"]) or {}).get(ph, {}).get("history")) for g in groups]
            runs = [run for run in runs if run[1] is not None and run[2] is not None]
            if runs:
                fig = figures.spectrum_convergence_multi(
                    runs, [_SYMBOL.get(c, c) for c in data["channels"]],
                    title=f"Model, {ph}: convergence of the per-channel exponents, every cable")
                r.figure(fig, caption=f"{ph.capitalize()}: running estimates of the model's per-channel exponents "
                                      "(1/s) against integration time (s), one line per cable (cf. Tang et al. 2024, "
                                      "Figs. 8-10).")
            else:
                r.paragraph(f"{ph.capitalize()}: no convergence history (the model's predictions come from a cache "
                            "written before histories were kept, or the model did not run).", style="small")
    else:
        r.paragraph(f"No model prediction: {model.get('reason') or 'not available'}.", style="note")
    for w in model.get("warnings") or []:
        r.paragraph(w, style="small")


def _logs_section(r, data: dict, groups: list, base: str, settings: dict) -> None:
    """The logs: those that failed, and every log with its status in a collapsed table."""
    r.heading("Logs", anchor="logs")
    if data.get("failed"):
        r.table(["cable", "log", "error"], [[f["group"], f["name"], Cell(f["error"], mark="fail")] for f in data["failed"]],
                caption="Logs that could not be analysed (skipped)", align=["l", "l", "l"])
    log_rows = []
    for g in groups:
        for e in g.get("log_status") or []:
            log_rows.append([g["label"], e["name"], e["status"], str(e.get("n_flights", 0)), e.get("note") or e.get("error") or ""])
    r.add(Details(f"All {len(log_rows)} logs", []))
    r.blocks[-1].blocks.append(_table_block(["cable", "log", "status", "flights", "note"], log_rows))


def _method_section(r, data: dict, groups: list, base: str, settings: dict) -> None:
    """The method: how per-flight values, changes and tests are made; the versions used."""
    r.heading("Method", anchor="method")
    r.bullets([settings.get("per_flight", ""), settings.get("pct_change", ""), settings.get("overall", ""),
               settings.get("test", ""),
               "A group with fewer than two flights with an estimate gets its numbers but no significance claim: "
               "no rank or permutation test is defined with a single observation."])
    vers = data.get("versions") or {}
    r.kv([(k, v) for k, v in vers.items()])


def _table_block(columns, rows):
    from . import Table

    return Table(columns, rows, align=["l"] * len(columns))


# ----------------------------------------------------------------------------------------------- CSV
def _csv(rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for row in rows:
        w.writerow(["" if v is None else (safe_cell(v) if isinstance(v, str) else v) for v in row])
    return buf.getvalue()


def comparison_csv(data: dict) -> str:
    """One row per cable x phase x channel (and one ``overall`` row per cable x phase)."""
    model = (data.get("model") or {}).get("groups") or {}
    head = ["cable", "density_g_cm3", "baseline", "phase", "channel", "n", "n_missing", "mean", "median", "std",
            "ci_low", "ci_high", "n_baseline", "pct_change", "arrow", "pct_ci_low", "pct_ci_high", "p_value",
            "p_holm", "significant", "model_lambda", "model_pct_change", "note"]
    rows: list[list[Any]] = [head]
    for g in _groups(data):
        lab = g["label"]
        for ph in data["phases"]:
            prec = data["stats"][lab][ph]
            m = (model.get(lab) or {}).get(ph) or {}
            for c in data["channels"]:
                rec = prec["channels"][c]
                vb = rec.get("vs_baseline") or {}
                rows.append([lab, g.get("density_g_cm3"), data["baseline"], ph, c, rec["n"], rec["n_missing"],
                             rec["mean"], rec["median"], rec["std"], rec["ci_low"], rec["ci_high"],
                             vb.get("n_baseline"), vb.get("pct_change"), vb.get("arrow"), vb.get("pct_ci_low"),
                             vb.get("pct_ci_high"), vb.get("p_value"), vb.get("p_holm"), vb.get("significant"),
                             (m.get("per_channel") or {}).get(c), (m.get("pct_change") or {}).get(c),
                             vb.get("note") or rec.get("note")])
            ov = prec.get("overall")
            if ov is not None:
                rows.append([lab, g.get("density_g_cm3"), data["baseline"], ph, "overall", ov["n_group"], None,
                             None, None, None, None, None, ov["n_baseline"], ov["overall_change_pct"], None, None,
                             None, ov["p_value"], None, ov["significant"], None, m.get("overall_change_pct"),
                             ov.get("note")])
    return _csv(rows)


def flights_csv(data: dict) -> str:
    """One row per flight x phase x channel with the per-flight exponent (or the reason it is missing)."""
    rows: list[list[Any]] = [["cable", "log", "flight", "phase", "channel", "lambda_max", "reason"]]
    for f in data.get("flights") or []:
        for ph in data["phases"]:
            for c in data["channels"]:
                v = (f.get("exponents") or {}).get(ph, {}).get(c)
                why = ((f.get("reasons") or {}).get(ph) or {}).get(c)
                if v is None and why is None and ph not in (f.get("phases_present") or []):
                    why = "phase not found in this flight"
                rows.append([f["group"], f["log"], f["flight"], ph, c, v, why])
    return _csv(rows)


def write_comparison_report(outdir: str | os.PathLike, data, formats: Sequence[str] = ("html", "pdf", "json"),
                            force: bool = False, jobs: int | None = None, cache=None) -> list[Path]:
    """Write the report files into ``outdir`` atomically; returns the written paths.

    ``data`` is a :class:`~logcheck.compare.result.ComparisonResult` or its ``to_dict()`` (a loaded
    ``comparison.json``).  ``formats`` chooses among ``html``, ``pdf`` and ``json``; the CSV tables are
    always written.  ``jobs`` processes draw the figures (default: all cores); the files do not depend on it.
    ``cache`` (a :class:`~logcheck.cache.ResultCache`) keeps the drawn figures, so that a report of the
    same results is written again without drawing them (:mod:`logcheck.report.figcache`).
    """
    import contextlib

    if hasattr(data, "to_dict") and not isinstance(data, dict):
        data = data.to_dict()

    from logcheck._jsonutil import dumps

    from .deferred import figure_pool

    with contextlib.ExitStack() as stack:
        report = None
        if "html" in formats or "pdf" in formats:
            from .figcache import FigureCache

            jobs, pool = figure_pool(stack, jobs)
            report = build_report(data, jobs=jobs, pool=pool,
                                  figure_cache=FigureCache(cache) if cache is not None else None)
        # the JSON and CSV text while the figures are drawn in the pool
        extra: dict[str, str] = {}
        if "json" in formats:
            extra["comparison.json"] = dumps(data) + "\n"
        extra["comparison.csv"] = comparison_csv(data)
        extra["flights.csv"] = flights_csv(data)
        return write_report_dir(outdir, report, formats, extra_files=extra, force=force)
