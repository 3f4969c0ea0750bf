"""Report figures: matplotlib ``Figure`` objects built without pyplot.

Every function returns a :class:`matplotlib.figure.Figure` with an Agg canvas
attached (no global pyplot state, safe in worker processes and threads);
wrap it in a report with :meth:`logcheck.report.FigureBlock.from_figure` or
:meth:`logcheck.report.Report.figure`.  Text that may come from a log (mode
names, file names, labels) passes through :func:`plain` so that ``$`` cannot
switch on mathtext and break rendering.

Public API
----------
``new_figure(width_in=8.0, height_in=3.0) -> Figure``
``figure_png(fig, dpi=110) -> bytes``
    RGB PNG at ``dpi * PNG_SCALE`` pixels per inch (shown at ``dpi``).
``plain(text, limit=120) -> str``
    Make a string safe for matplotlib text (escapes ``$``, clips length).
``PHASE_COLORS``
    ``{"takeoff": ..., "hover": ..., "landing": ..., "maneuver": ..., "ground": ...}``.
``phase_timeline(t_s, alt_m, phases, flights=(), title=None) -> Figure``
    Altitude against time with each phase shaded; ``phases`` is an iterable of
    ``(phase_name, start_s, end_s)``; ``flights`` of ``(index, start_s, end_s)``.
``displacement(t_s, x_m, y_m, title, phases=()) -> Figure``
    x and y displacement (m) against time in two stacked panels, with the phases
    shaded (the paper's Figs. 13-15).
``divergence_grid(curves, title=None, ncols=3) -> Figure``
    One panel per curve; each curve is a dict with ``label``, ``times`` (s),
    ``divergence`` (mean log distance), ``fit_start``/``fit_end`` (s, may be
    None), ``lambda_max`` (1/s, may be None) and optional ``note`` (shown when
    there is no curve, e.g. the reason for no estimate).
``spectrum_convergence(history_t, history, labels, title=None, highlight=None) -> Figure``
    Running Lyapunov-exponent estimates against integration time (the paper's
    Figs. 8-10); ``history`` has shape ``(n_times, n_exponents)``; several
    overlaid runs can be drawn with ``spectrum_convergence_multi``.
``spectrum_convergence_multi(runs, labels, title=None) -> Figure``
    ``runs`` is a list of ``(run_label, history_t, history)``; one panel per
    exponent label, one line per run (e.g. one per cable density).
``exponent_errorbars(categories, series, title=None, ylabel=...) -> Figure``
    Grouped point estimates with confidence intervals: ``categories`` are the
    x-axis groups (e.g. channels); ``series`` is a list of dicts with
    ``label``, ``values``, ``lo``, ``hi`` (lists aligned with ``categories``,
    None where missing) and optional ``marker``/``hollow`` (list of bools: drawn
    hollow, e.g. surrogate test failed).
"""

from __future__ import annotations

import io
import math
from typing import Iterable, Sequence

import numpy as np

__all__ = [
    "new_figure",
    "figure_png",
    "plain",
    "PHASE_COLORS",
    "phase_timeline",
    "displacement",
    "divergence_grid",
    "spectrum_convergence",
    "spectrum_convergence_multi",
    "exponent_errorbars",
    "plan_view",
]

from ..vocabulary import PHASE_COLORS  # noqa: E402  (re-exported)
from ..vocabulary import SERIES_COLORS as _SERIES_COLORS  # noqa: E402


def clip(text, limit: int = 120) -> str:
    """``text`` on one line (whitespace runs become one space), cut to ``limit`` characters with an ellipsis."""
    s = "" if text is None else " ".join(str(text).split())
    return s[: limit - 1] + "\u2026" if len(s) > limit else s


def plain(text, limit: int = 120) -> str:
    """Return ``text`` as a string that matplotlib draws literally (``$`` escaped, length bounded)."""
    # Outside mathtext only "\$" is special (it becomes "$"); escaping every "$"
    # means an even number of dollars can never open math mode.
    return clip(text, limit).replace("$", r"\$")


def new_figure(width_in: float = 8.0, height_in: float = 3.0, layout=None):
    """A fresh Figure with an Agg canvas (no pyplot).

    ``layout`` is passed to :class:`~matplotlib.figure.Figure`; the default
    ``None`` uses fixed margins (set by each plotting function), which is about
    four times faster to render than ``"constrained"`` for panel grids.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _margins(fig, left=0.75, right=0.2, bottom=0.5, top=0.35, hspace=None, wspace=None):
    """Fixed margins given in inches (so they do not scale with the figure size)."""
    w, h = fig.get_size_inches()
    kw = dict(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h)
    if hspace is not None:
        kw["hspace"] = hspace
    if wspace is not None:
        kw["wspace"] = wspace
    fig.subplots_adjust(**kw)


#: Pixels per display pixel of the report's PNG figures: a figure shown ``width_in * dpi`` CSS
#: pixels wide holds twice as many (sharp on high-density screens, 200-220 dpi in the PDF).
PNG_SCALE = 2
#: zlib level of the report's PNGs.  Measured on the 20 figures of a real 14-minute tlog's report
#: (Pillow 13): level 3 encodes them in 0.58 s against 1.00 s at Pillow's default 6, for 1.92 MB
#: against 1.66 MB (+16 %); levels 1-3 cost the same time, 4-6 nearly twice as much.
PNG_COMPRESS_LEVEL = 3


def figure_png(fig, dpi: int = 110) -> bytes:
    """Render ``fig`` to an opaque RGB PNG at ``dpi * PNG_SCALE`` (no metadata, so output is reproducible).

    The figure's background is opaque, so the alpha channel is dropped: a third smaller PNG,
    and no soft mask to write for every figure embedded in the PDF.
    """
    from PIL import Image

    fig.set_dpi(dpi * PNG_SCALE)
    canvas = fig.canvas
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgba[..., :3])).save(buf, format="png", compress_level=PNG_COMPRESS_LEVEL)
    return buf.getvalue()


def _finite(a) -> np.ndarray:
    return np.asarray(a, dtype=float) if a is not None else np.array([], dtype=float)


def empty_note(ax, reason: str, width: int = 40) -> None:
    """Say in an axes why it has nothing to show (every empty panel of a report does)."""
    import textwrap

    ax.text(0.5, 0.5, "\n".join(textwrap.wrap(plain(reason, 200), width)), transform=ax.transAxes,
            ha="center", va="center", fontsize=7.5, color="#5b6573")
    ax.set_xticks([])
    ax.set_yticks([])


def _shade_phases(ax, phases: Iterable, label: bool = True) -> None:
    seen = set()
    for name, s, e in phases:
        if s is None or e is None:
            continue
        color = PHASE_COLORS.get(str(name), "#dddddd")
        lab = None
        if label and name not in seen:
            lab = plain(name)
            seen.add(name)
        ax.axvspan(float(s), float(e), color=color, alpha=0.28, lw=0, label=lab)


#: Line styles of the events the timeline knows; every other event type gets the next of ``_OTHER_EVENT_STYLES``
#: in order of appearance (two sharing one, e.g. a mission's NAV_TAKEOFF item and the LAND mode of a helicopter
#: log, could not be told apart).
_EVENT_STYLES = {"ARMED": ("#238b45", "-"), "DISARMED": ("#238b45", ":"), "TAKEOFF": ("#2171b5", "-"),
                 "LAND_COMPLETE": ("#cb181d", "-"), "CRASH": ("#000000", "-")}
_OTHER_EVENT_STYLES = [("#6a51a3", "--"), ("#e6550d", "-."), ("#636363", ":"), ("#8c6d31", "--"),
                       ("#d6616b", "-."), ("#3182bd", ":")]


def phase_timeline(t_s, alt_m, phases, flights=(), title=None, modes=(), events=()):
    """Altitude (m) against time (s) with the phases shaded.

    ``modes``: flight-mode spells ``(mode, start_s, end_s)`` (or dicts with those
    keys), drawn as a strip above the axes; ``events``: ``(time_s, name)`` (or
    dicts ``time_s``/``event``) drawn as vertical lines (``Segmentation.modes``
    and ``Segmentation.events``).  The legend sits below the axes, outside the data.
    """
    fig = new_figure(8.0, 3.4 if (modes or events) else 3.0)
    ax = fig.add_subplot(1, 1, 1)
    t = _finite(t_s)
    z = _finite(alt_m)
    _shade_phases(ax, list(phases))
    if t.size:
        ax.plot(t, z, color="#1d2430", lw=1.0, label="altitude")
    flights = list(flights)
    xs = [float(s) for _, s, _ in flights] + ([float(t.min()), float(t.max())] if t.size else [])
    span = max(xs) - min(xs) if flights else 0.0
    last_at_level: dict[int, float] = {}
    for idx, s, e in flights:
        ax.axvline(float(s), color="#555", lw=0.8, ls="--")
        # a label is about 9 % of the axes wide: one closer than that to the last label of its row goes a row
        # down (three rows at most)
        level = 0
        while level < 2 and float(s) - last_at_level.get(level, -math.inf) < 0.09 * span:
            level += 1
        last_at_level[level] = float(s)
        ax.text(float(s), 1.0 - 0.08 * level, plain(f" flight {idx}"), transform=ax.get_xaxis_transform(), va="top",
                fontsize=8)
    ev_styles = dict(_EVENT_STYLES)
    n_other = 0
    seen_ev = set()
    for item in events or ():
        tm, name = (item.get("time_s"), item.get("event")) if isinstance(item, dict) else item
        if tm is None:
            continue
        if str(name) not in ev_styles:
            ev_styles[str(name)] = _OTHER_EVENT_STYLES[n_other % len(_OTHER_EVENT_STYLES)]
            n_other += 1
        colour, style = ev_styles[str(name)]
        ax.axvline(float(tm), color=colour, ls=style, lw=0.9, alpha=0.85,
                   label=None if name in seen_ev else plain(name, 40))
        seen_ev.add(name)
    ax.set_xlabel("time since boot (s)")
    ax.set_ylabel("altitude above home (m)")
    if modes:
        strip = ax.inset_axes([0.0, 1.01, 1.0, 0.09], sharex=ax)
        palette = ["#dadaeb", "#c6dbef", "#fdd0a2", "#c7e9c0", "#fcbba1", "#e5e5e5"]
        colours: dict = {}
        for item in modes:
            m, a, b = (item.get("mode"), item.get("start_s"), item.get("end_s")) if isinstance(item, dict) else item
            if a is None or b is None or not float(b) > float(a):
                continue
            c = colours.setdefault(m, palette[len(colours) % len(palette)])
            strip.broken_barh([(float(a), float(b) - float(a))], (0, 1), facecolors=c, edgecolor="white", lw=0.5)
            lo, hi = ax.get_xlim()
            if float(b) - float(a) > 0.06 * max(hi - lo, 1e-9):  # name the spells wide enough for it
                strip.text(0.5 * (float(a) + float(b)), 0.5, plain(m, 20), ha="center", va="center", fontsize=6,
                           clip_on=True)
        strip.set_yticks([])
        strip.tick_params(labelbottom=False, bottom=False)
        strip.set_ylabel("mode", fontsize=6.5, rotation=0, ha="right", va="center")
    if title:
        ax.set_title(plain(title), fontsize=10, pad=16 if modes else 6)
    if t.size == 0:
        ax.text(0.5, 0.5, "no altitude data in this log", transform=ax.transAxes, ha="center", va="center")
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncols=min(len(handles), 6),
                  framealpha=0.85)
    ax.grid(alpha=0.3)
    rows = (len(handles) + 5) // 6 if handles else 0
    _margins(fig, bottom=0.55 + 0.2 * rows, top=0.65 if modes else 0.35)
    return fig


def displacement(t_s, x_m, y_m, title, phases=()):
    """x and y displacement (m, from the takeoff point) against time, phases shaded."""
    fig = new_figure(8.0, 4.2)
    axes = fig.subplots(2, 1, sharex=True)
    t = _finite(t_s)
    for ax, v, name in zip(axes, (_finite(x_m), _finite(y_m)), ("x (north)", "y (east)")):
        _shade_phases(ax, list(phases), label=(ax is axes[0]))
        if t.size and np.isfinite(v).any():
            ax.plot(t, v, color="#2357a5", lw=1.0)
            ax.axhline(0.0, color="#888", lw=0.6)
        else:
            ax.text(0.5, 0.5, "no horizontal position in this log", transform=ax.transAxes, ha="center", va="center")
        ax.set_ylabel(f"{name} (m)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time since boot (s)")
    axes[0].set_title(plain(title), fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        axes[0].legend(fontsize=7.5, loc="upper right", ncols=min(len(handles), 5), framealpha=0.85)
    _margins(fig, hspace=0.12)
    return fig


def plan_view(t_s, x_m, y_m, title, phases=()):
    """The flight's track seen from above: east (y) across, north (x) up, coloured by phase, equal scales.

    ``phases`` are ``(name, start_s, end_s)``; the first sample is marked as the start,
    the last as the touchdown.  Static: no map tiles, nothing fetched.
    """
    fig = new_figure(5.6, 5.0)
    ax = fig.add_subplot(1, 1, 1)
    t, xn, ye = _finite(t_s), _finite(x_m), _finite(y_m)
    ok = np.isfinite(t) & np.isfinite(xn) & np.isfinite(ye) if t.size == xn.size == ye.size else np.zeros(0, bool)
    if ok.sum() < 2:
        ax.text(0.5, 0.5, "no horizontal position in this flight", transform=ax.transAxes, ha="center", va="center")
        ax.set_axis_off()
        return fig
    t, xn, ye = t[ok], xn[ok], ye[ok]
    ax.plot(ye, xn, color="#b0b7c3", lw=0.8, zorder=1)
    seen = set()
    for name, a, b in phases:
        sel = (t >= float(a)) & (t <= float(b))
        if sel.sum() >= 2:
            ax.plot(ye[sel], xn[sel], color=PHASE_COLORS.get(str(name), "#888888"), lw=1.6, zorder=2,
                    label=plain(str(name)) if name not in seen else None)
            seen.add(name)
    ax.plot(ye[0], xn[0], marker="^", color="#1d2430", ms=8, ls="none", zorder=3, label="start")
    ax.plot(ye[-1], xn[-1], marker="s", color="#c0392b", ms=7, ls="none", zorder=3, label="touchdown / log end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("y, east of the takeoff point (m)")
    ax.set_ylabel("x, north of the takeoff point (m)")
    ax.grid(alpha=0.3)
    ax.set_title(plain(title), fontsize=10)
    ax.legend(fontsize=7.5, loc="lower left", bbox_to_anchor=(0.0, 1.06), ncols=4, frameon=False, borderaxespad=0.2)
    _margins(fig, top=0.75)
    return fig


def divergence_grid(curves: Sequence[dict], title=None, ncols: int = 3):
    """Mean log divergence against time, one panel per curve, fitted region shaded."""
    n = max(len(curves), 1)
    ncols = max(1, min(ncols, n))
    nrows = math.ceil(n / ncols)
    fig = new_figure(8.0, 2.25 * nrows + (0.3 if title else 0))
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, c in zip(axes, curves):
        t = _finite(c.get("times"))
        d = _finite(c.get("divergence"))
        ok = np.isfinite(t) & np.isfinite(d) if t.size == d.size else np.zeros(0, bool)
        ax.set_title(plain(c.get("label", "")), fontsize=9)
        if ok.sum() >= 2:
            ax.plot(t[ok], d[ok], color="#1d2430", lw=1.0, marker=".", ms=2)
            fs, fe, lam = c.get("fit_start"), c.get("fit_end"), c.get("lambda_max")
            if fs is not None and fe is not None and math.isfinite(fs) and math.isfinite(fe) and fe > fs:
                ax.axvspan(fs, fe, color="#f4a259", alpha=0.3, lw=0)
                sel = ok & (t >= fs) & (t <= fe)
                if lam is not None and math.isfinite(lam) and sel.sum() >= 2:
                    # Draw the slope lambda through the mean of the fitted points.
                    tm, dm = t[sel].mean(), d[sel].mean()
                    tt = np.array([fs, fe])
                    ax.plot(tt, dm + lam * (tt - tm), color="#c0392b", lw=1.6, label=plain(f"slope {lam:.3g} /s"))
                    ax.legend(fontsize=7, loc="lower right")
        else:
            empty_note(ax, c.get("note") or "no divergence curve", 34)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes[len(curves):]:
        ax.set_visible(False)
    if nrows and len(curves):
        for ax in axes[(nrows - 1) * ncols: len(curves)]:
            ax.set_xlabel("time (s)", fontsize=8)
        for ax in axes[0: len(curves): ncols]:
            ax.set_ylabel("<ln distance>", fontsize=8)
    if title:
        fig.suptitle(plain(title), fontsize=10, y=1 - 0.08 / fig.get_size_inches()[1])
    _margins(fig, left=0.65, bottom=0.45, top=0.55 if title else 0.3, hspace=0.55, wspace=0.28)
    return fig


def spectrum_convergence(history_t, history, labels, title=None, highlight=None):
    """Running exponent estimates against time (one line per exponent)."""
    fig = new_figure(8.0, 3.4)
    ax = fig.add_subplot(1, 1, 1)
    t = _finite(history_t)
    h = np.asarray(history, dtype=float) if history is not None else np.zeros((0, 0))
    if h.ndim == 1:
        h = h[:, None]
    if t.size and h.size and h.shape[0] == t.size:
        for k in range(h.shape[1]):
            lab = labels[k] if k < len(labels) else f"lambda_{k + 1}"
            strong = highlight is None or lab in highlight
            ax.plot(t, h[:, k], lw=1.3 if strong else 0.7, alpha=1.0 if strong else 0.45,
                    color=_SERIES_COLORS[k % len(_SERIES_COLORS)] if strong else "#999999",
                    label=plain(lab) if strong else None)
        ax.axhline(0.0, color="#444", lw=0.6)
        ax.legend(fontsize=7.5, ncols=3, loc="upper right", framealpha=0.85)
    else:
        ax.text(0.5, 0.5, "no convergence history", transform=ax.transAxes, ha="center", va="center")
    ax.set_xlabel("integration time (s)")
    ax.set_ylabel("exponent estimate (1/s)")
    if title:
        ax.set_title(plain(title), fontsize=10)
    ax.grid(alpha=0.3)
    _margins(fig)
    return fig


def spectrum_convergence_multi(runs, labels, title=None, ncols: int = 3):
    """One panel per exponent label; one line per run ``(run_label, history_t, history)``."""
    n = max(len(labels), 1)
    ncols = max(1, min(ncols, n))
    nrows = math.ceil(n / ncols)
    fig = new_figure(8.0, 2.2 * nrows + (0.3 if title else 0))
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for k, ax in enumerate(axes):
        if k >= len(labels):
            ax.set_visible(False)
            continue
        drawn = 0
        for r, (run_label, ht, h) in enumerate(runs):
            t = _finite(ht)
            hh = np.asarray(h, dtype=float)
            if hh.ndim == 2 and hh.shape[0] == t.size and k < hh.shape[1]:
                ax.plot(t, hh[:, k], lw=1.0, color=_SERIES_COLORS[r % len(_SERIES_COLORS)],
                        label=plain(run_label) if k == 0 else None)
                drawn += 1
        if not drawn:
            empty_note(ax, "no run has a convergence history for this exponent (see the table for the "
                           "reason each cable gives)" if runs else "no model run to show", 32)
        ax.set_title(plain(labels[k]), fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    if runs:
        axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(plain(title), fontsize=10, y=1 - 0.08 / fig.get_size_inches()[1])
    _margins(fig, left=0.65, bottom=0.4, top=0.55 if title else 0.3, hspace=0.55, wspace=0.28)
    return fig


def exponent_errorbars(categories, series, title=None, ylabel="exponent (1/s)", empty_reason=None):
    """Grouped estimates with CIs; hollow markers where ``hollow`` is true.

    A category without any value is marked as such in its slot; a figure without any value
    shows ``empty_reason``."""
    fig = new_figure(8.0, 3.2)
    ax = fig.add_subplot(1, 1, 1)
    cats = [plain(c) for c in categories]
    x = np.arange(len(cats), dtype=float)
    ns = max(len(series), 1)
    width = 0.7 / ns
    shown = np.zeros(len(cats), dtype=bool)  # categories with a value in some series
    for i, s in enumerate(series):
        off = (i - (ns - 1) / 2) * width
        vals = np.array([np.nan if v is None else float(v) for v in s.get("values", [])], dtype=float)
        if vals.size != len(cats):
            continue
        shown |= np.isfinite(vals)
        lo = np.array([np.nan if v is None else float(v) for v in (s.get("lo") or [None] * len(cats))], dtype=float)
        hi = np.array([np.nan if v is None else float(v) for v in (s.get("hi") or [None] * len(cats))], dtype=float)
        hollow = list(s.get("hollow") or [False] * len(cats))
        color = s.get("color") or _SERIES_COLORS[i % len(_SERIES_COLORS)]
        marker = s.get("marker", "o")
        ok = np.isfinite(vals)
        has_ci = ok & np.isfinite(lo) & np.isfinite(hi)
        if has_ci.any():
            err = np.vstack([np.clip(vals - lo, 0, None), np.clip(hi - vals, 0, None)])[:, has_ci]
            ax.errorbar(x[has_ci] + off, vals[has_ci], yerr=err, fmt="none", ecolor=color, elinewidth=1.2, capsize=3)
        filled = ok & ~np.array(hollow, dtype=bool)
        empty = ok & np.array(hollow, dtype=bool)
        ax.plot(x[filled] + off, vals[filled], ls="none", marker=marker, color=color, label=plain(s.get("label", "")))
        if empty.any():
            ax.plot(x[empty] + off, vals[empty], ls="none", marker=marker, mfc="white", color=color,
                    label=plain(f"{s.get('label', '')} (not significant)"))
    if not shown.any():
        empty_note(ax, empty_reason or "no value to show", 60)
    else:
        for k in np.flatnonzero(~shown):  # a category without any value says so in its own slot
            ax.text(x[k], 0.02, "no value\n(see table)", transform=ax.get_xaxis_transform(), ha="center",
                    va="bottom", fontsize=6.5, color="#5b6573")
    crowded = sum(len(c) for c in cats) > 70  # long category names would run into each other
    ax.set_xticks(x, cats, rotation=30 if crowded else 0, ha="right" if crowded else "center")
    ax.axhline(0.0, color="#444", lw=0.6)
    ax.set_ylabel(ylabel)
    if title:
        fig.suptitle(plain(title), fontsize=10, y=1 - 0.06 / fig.get_size_inches()[1])
    ax.grid(alpha=0.3, axis="y")
    wide = sum(len(lab) for lab in ax.get_legend_handles_labels()[1]) > 90  # 4 columns would overflow
    if series:
        # Above the axes, so it never hides a point.
        ax.legend(fontsize=7.5, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=2 if wide else 4, frameon=False,
                  borderaxespad=0.2)
    _margins(fig, bottom=0.75 if crowded else 0.4, top=(0.65 if title else 0.4) + (0.25 if series and wide else 0.0))
    return fig
