"""Plain-text table and plot of a segmentation (what ``logcheck segment`` prints and draws)."""

from __future__ import annotations

import math
import os
from pathlib import Path

from ..errors import LogcheckError, ParameterError, input_error
from .params import SegmentParams
from .types import Segmentation


PHASE_COLOURS = {
    "takeoff": "#4daf4a",
    "hover": "#377eb8",
    "landing": "#e41a1c",
    "maneuver": "#ff7f00",
    "ground": "#bdbdbd",
}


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


def plot_segmentation(flight, seg: Segmentation, path: str | os.PathLike, title: str | None = None) -> Path:
    """Altitude and horizontal displacement against time with the phases shaded; written atomically.

    The image format follows the suffix (``.png``, ``.svg`` or ``.pdf``).
    """
    import io

    import numpy as np
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from .._atomic import atomic_write_bytes
    from .inputs import _gather

    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in {"png", "svg", "pdf"}:
        raise input_error(path, "plot file must end in .png, .svg or .pdf")
    fig = Figure(figsize=(11, 6), constrained_layout=True)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    try:
        used = SegmentParams.from_dict(seg.parameters) if seg.source == "auto" else SegmentParams()
    except ParameterError:
        used = SegmentParams()
    try:
        inp = _gather(flight, used)
    except LogcheckError:
        inp = None
    ax1.set_ylabel("altitude (m)")
    if inp is not None:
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
    ax2.set_ylabel("horizontal displacement (m)")
    ax2.set_xlabel("time since boot (s)")
    for ph in seg.timeline():
        for ax in (ax1, ax2):
            ax.axvspan(ph.start_s, ph.end_s, color=PHASE_COLOURS[ph.phase], alpha=0.25 if ph.phase != "ground" else 0.15, lw=0)
    for f in seg.flights:
        ax1.annotate(f"{f.index}: {f.ended}", xy=(f.start_s, 1.0), xycoords=("data", "axes fraction"),
                     xytext=(2, -10 - 9 * (f.index % 2)), textcoords="offset points", fontsize=7)
    fig.legend(handles=[Patch(color=c, alpha=0.4, label=k) for k, c in PHASE_COLOURS.items()],
               loc="outside lower center", fontsize=8, ncol=5)
    ax1.set_title(title or f"{Path(getattr(flight, 'path', 'log')).name}: {len(seg.flights)} flight(s), {seg.source}")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110)  # a bare Figure renders with Agg; pyplot is never touched
    return atomic_write_bytes(path, buf.getvalue())


