"""``logcheck info LOG [--json]``: what a log holds, in one screen or one JSON object."""

from __future__ import annotations

from pathlib import Path

import typer

from ._checks import check_input_file
from logcheck._textsafe import escape_control

from .app import app, emit_warnings, print_json, quiet_option, with_schema


def info_dict(flight) -> dict:
    """The ``info --json`` object for a :class:`~logcheck.flight.Flight` or a :class:`~logcheck.logs.tidy.FlightSummary`.

    Keys: ``path, format, firmware, vehicle, frame, board, duration_s, start_s,
    end_s, gps_start_utc, messages`` (type -> count, every message in the
    file), ``n_messages, position_source, modes`` (``[{time_s, mode}]``),
    ``events`` (``[{time_s, event}]``), ``armed_intervals, n_params,
    warnings``.
    """
    modes = [{"time_s": float(t), "mode": str(m)} for t, m in zip(flight.modes["time_s"], flight.modes["mode"])]
    events = [{"time_s": float(t), "event": str(e)} for t, e in zip(flight.events["time_s"], flight.events["event"])]
    counts = {k: int(v) for k, v in sorted(flight.message_counts.items())}
    return {
        "path": str(flight.path),
        "format": flight.format,
        "firmware": flight.firmware,
        "vehicle": flight.vehicle,
        "frame": flight.frame,
        "board": flight.meta.get("board"),
        "duration_s": flight.duration_s,
        "start_s": flight.start_s,
        "end_s": flight.end_s,
        "clock": flight.meta.get("clock"),
        "gps_start_utc": flight.meta.get("gps_start_utc"),
        "messages": counts,
        "n_messages": int(sum(counts.values())),
        "position_source": flight.position_source,
        "modes": modes,
        "events": events,
        "n_params": len(flight.params),
        "warnings": list(flight.warnings),
    }


def _fmt_s(v) -> str:
    return "-" if v is None else f"{v:.1f} s"


@app.command("info")
def info_cmd(
    log: Path = typer.Argument(..., help="Log file: DataFlash .bin/.log or MAVLink .tlog (format detected from content)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
    quiet: bool = quiet_option(),
) -> None:
    """Show a log's format, firmware, duration, message counts, modes and events."""
    # the summary runs the tidy steps of read_log without building its pandas tables: info starts without pandas
    from logcheck.logs import read_raw
    from logcheck.logs.tidy import summary_from_raw

    check_input_file(log, "log")
    d = info_dict(summary_from_raw(read_raw(log)))
    if json_out:
        print_json(with_schema("info", d))
        emit_warnings([escape_control(w) for w in d["warnings"]], quiet=quiet)
        return
    e = escape_control  # every string below may come from the log (or a hostile file name)
    typer.echo(f"{e(d['path'])}")
    typer.echo(f"  format          {d['format']}")
    typer.echo(f"  firmware        {e(d['firmware'] or '-')}")
    typer.echo(f"  vehicle         {e(d['vehicle'] or '-')}  frame {e(d['frame'] or '-')}  board {e(d['board'] or '-')}")
    typer.echo(f"  time            {_fmt_s(d['start_s'])} .. {_fmt_s(d['end_s'])} "
               f"(duration {_fmt_s(d['duration_s'])}, clock {d['clock']})")
    if d["gps_start_utc"]:
        typer.echo(f"  GPS start (UTC) {d['gps_start_utc']}")
    typer.echo(f"  position        {e(d['position_source'] or '-')}")
    typer.echo(f"  messages        {d['n_messages']} in {len(d['messages'])} types")
    top = sorted(d["messages"].items(), key=lambda kv: (-kv[1], kv[0]))
    for name, n in top:
        typer.echo(f"    {e(name):24s} {n}")
    typer.echo(f"  modes           {len(d['modes'])}")
    for m in d["modes"]:
        typer.echo(f"    {m['time_s']:10.2f} s  {e(m['mode'])}")
    typer.echo(f"  events          {len(d['events'])}")
    for ev in d["events"]:
        typer.echo(f"    {ev['time_s']:10.2f} s  {e(ev['event'])}")
    emit_warnings([escape_control(w) for w in d["warnings"]], quiet=quiet)
