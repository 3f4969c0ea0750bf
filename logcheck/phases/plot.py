"""Plain-text table and plot of a segmentation (what ``logcheck segment`` prints and draws)."""

from __future__ import annotations

import math
import os
from pathlib import Path

from ..errors import LogcheckError, ParameterError, input_error
from .params import SegmentParams
from .types import Segmentation


from ..vocabulary import PHASE_COLORS as PHASE_COLOURS  # noqa: E402  (one colour per phase everywhere)


def format_table(seg: Segmentation, name: str = "log") -> str:
    """A readable plain-text table of ``seg`` (what ``logcheck segment`` prints)."""
    lines = []
    src = "manual override" if seg.source == "override" else "automatic"
    n = len(seg.flights)
    alt = f", altitude from {seg.altitude_source}" if seg.altitude_source else ""
    if n == 0:
        lines.append(f"{name}: no flight found: the vehicle never left the ground ({src}{alt})")
        return "\n".join(lines)
    lines.append(f"{name}: {n} flight{'s' if n != 1 else ''} ({src}{alt})")
    head = f"  {'phase':<9} {'start_s':>9} {'end_s':>9} {'dur_s':>7} {'alt_min_m':>9} {'alt_max_m':>9} {'climb_m_s':>9}"
    for f in seg.flights:
        lines.append("")
        lines.append(f"flight {f.index}: {f.start_s:.1f}-{f.end_s:.1f} s ({f.duration_s:.1f} s), ended {f.ended}")
        lines.append(head)
        for p in f.phases:
            lines.append(
                f"  {p.phase:<9} {p.start_s:>9.1f} {p.end_s:>9.1f} {p.duration_s:>7.1f} "
                f"{_fmt(p.alt_min_m):>9} {_fmt(p.alt_max_m):>9} {_fmt(p.mean_climb_m_s, 2):>9}"
            )
    return "\n".join(lines)


def _fmt(x, nd: int = 1) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{nd}f}"


#: colours of the flight-mode timeline (other modes cycle through _OTHER_MODE_COLOURS)
MODE_COLOURS = {
    "STABILIZE": "#d9d9d9", "ALT_HOLD": "#fdd49e", "LOITER": "#9ecae1", "POSHOLD": "#6baed6",
    "AUTO": "#a1d99b", "GUIDED": "#c7e9c0", "LAND": "#fc9272", "RTL": "#fcbba1", "CIRCLE": "#dadaeb",
    "ACRO": "#fee391", "DRIFT": "#e5f5e0", "BRAKE": "#c6dbef",
}
_OTHER_MODE_COLOURS = ("#f2f0f7", "#fee6ce", "#e5f5f9", "#fde0dd")
#: line style of each event mark on the plot
EVENT_STYLES = {
    "ARMED": ("#238b45", "-"), "DISARMED": ("#238b45", ":"), "TAKEOFF": ("#2171b5", "-"),
    "NAV_TAKEOFF item": ("#2171b5", "--"), "LAND_COMPLETE": ("#cb181d", "-"), "LAND mode": ("#cb181d", "--"),
    "NAV_LAND item": ("#cb181d", "-."), "CRASH": ("#000000", "-"),
}


def _mode_colour(mode: str, cache: dict) -> str:
    if mode in MODE_COLOURS:
        return MODE_COLOURS[mode]
    return cache.setdefault(mode, _OTHER_MODE_COLOURS[len(cache) % len(_OTHER_MODE_COLOURS)])


def _draw_modes(ax, seg: Segmentation, t_range) -> None:
    """The flight-mode timeline as coloured bars with their names."""
    cache: dict = {}
    lo, hi = t_range
    for mode, a, b in seg.modes:
        a, b = max(a, lo), min(b, hi)
        if b <= a:
            continue
        ax.broken_barh([(a, b - a)], (0, 1), facecolors=_mode_colour(mode, cache), edgecolor="white", lw=0.5)
        if (b - a) > 0.03 * (hi - lo):
            ax.text(0.5 * (a + b), 0.5, mode, ha="center", va="center", fontsize=6.5, clip_on=True)
    ax.set_yticks([])
    ax.set_ylabel("mode", fontsize=8)
    if not seg.modes:
        ax.text(0.5, 0.5, "no flight modes in this log", transform=ax.transAxes, ha="center", va="center", fontsize=7)


def _draw_events(axes, seg: Segmentation) -> list:
    """Vertical marks of arm/disarm, takeoff, land and crash events; returns legend handles."""
    from matplotlib.lines import Line2D

    used = {}
    for t, name in seg.events:
        colour, style = EVENT_STYLES.get(name, ("#636363", "-"))
        for ax in axes:
            ax.axvline(t, color=colour, ls=style, lw=0.9, alpha=0.85)
        used.setdefault(name, Line2D([], [], color=colour, ls=style, lw=1.2, label=name))
    return list(used.values())


def _draw_series(ax1, ax2, inp) -> None:
    import numpy as np

    if inp is None:
        return
    ax1.plot(inp.t_raw, inp.z_raw, color="black", lw=0.8)
    ax1.text(0.005, 0.02, f"altitude: {inp.z_source}"[:120], transform=ax1.transAxes, fontsize=7, va="bottom")
    if inp.xy is not None:
        tx, xx, yy = inp.xy
        ok = np.isfinite(xx) & np.isfinite(yy)
        if ok.any():
            x0, y0 = xx[ok][0], yy[ok][0]
            ax2.plot(tx, np.hypot(xx - x0, yy - y0), color="black", lw=0.8)
    else:
        ax2.text(0.5, 0.5, "no horizontal position in this log", transform=ax2.transAxes, ha="center", va="center")


def plot_segmentation(flight, seg: Segmentation, path: str | os.PathLike, title: str | None = None) -> Path:
    """Altitude and horizontal displacement with the phases shaded, the flight modes and the events; atomic.

    The image format follows the suffix (``.png``, ``.svg`` or ``.pdf``).  The
    legend (phases and event marks) sits below the axes, outside the data.
    """
    import io

    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from .._atomic import atomic_write_bytes
    from .inputs import _gather

    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in {"png", "svg", "pdf"}:
        raise input_error(path, "plot file must end in .png, .svg or .pdf")
    fig = Figure(figsize=(11, 7), constrained_layout=True)
    ax0, ax1, ax2 = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [0.35, 2.0, 1.4]})
    try:
        used = SegmentParams.from_dict(seg.parameters) if seg.source == "auto" else SegmentParams()
    except ParameterError:
        used = SegmentParams()
    try:
        inp = _gather(flight, used)
    except LogcheckError:
        inp = None
    _draw_series(ax1, ax2, inp)
    ax1.set_ylabel("altitude (m)")
    ax2.set_ylabel("horizontal displacement (m)")
    ax2.set_xlabel("time since boot (s)")
    for ph in seg.timeline():
        for ax in (ax1, ax2):
            ax.axvspan(ph.start_s, ph.end_s, color=PHASE_COLOURS[ph.phase], alpha=0.25 if ph.phase != "ground" else 0.15, lw=0)
    span = [p.start_s for p in seg.timeline()] + [p.end_s for p in seg.timeline()]
    if inp is not None and inp.t_raw.size:
        span += [float(inp.t_raw[0]), float(inp.t_raw[-1])]
    t_range = (min(span), max(span)) if span else (0.0, 1.0)
    _draw_modes(ax0, seg, t_range)
    marks = _draw_events((ax1, ax2), seg)
    for f in seg.flights:
        ax1.annotate(f"{f.index}: {f.ended}", xy=(f.start_s, 1.0), xycoords=("data", "axes fraction"),
                     xytext=(2, -10 - 9 * (f.index % 2)), textcoords="offset points", fontsize=7)
    handles = [Patch(color=c, alpha=0.4, label=k) for k, c in PHASE_COLOURS.items()] + marks
    fig.legend(handles=handles, loc="outside lower center", fontsize=8, ncol=min(len(handles), 7))
    ax0.set_title(title or f"{Path(getattr(flight, 'path', 'log')).name}: {len(seg.flights)} flight(s), {seg.source}")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    ax0.set_xlim(*t_range)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110)  # a bare Figure renders with Agg; pyplot is never touched
    return atomic_write_bytes(path, buf.getvalue())
