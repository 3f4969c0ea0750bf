"""``logcheck export LOG -o DIR``: the tidy tables (and chosen raw message tables) as CSV or Parquet."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._checks import check_input_file, check_output_dir
from .app import app, emit_warnings, pick_alias, print_json, quiet_option, with_schema


def _safe_name(name: str) -> str:
    """A file-name-safe form of a message type name (log data: never trusted)."""
    out = "".join(c if (c.isalnum() or c in "_-") else "_" for c in name)[:64]
    return out or "unnamed"


def _raw_frame(flight, name: str):
    """The raw table of ``name`` with units in its column names (``Alt[m]``), time_s as first column."""
    import numpy as np
    import pandas as pd

    df = flight.messages[name]
    units = flight.meta.get("units", {}).get(name, {})
    cols = {"time_s": np.asarray(df.index, dtype=np.float64)}
    for c in df.columns:
        u = units.get(c, "")
        label = f"{c}[{u}]" if u else c
        v = df[c]
        if v.dtype == object:
            v = v.map(lambda x: x if isinstance(x, str) else (" ".join(map(str, x)) if hasattr(x, "__iter__") else str(x)))
        cols[label] = v.to_numpy()
    return pd.DataFrame(cols)


def _csv_safe(df):
    """``df`` with every text cell and column name made safe (log strings are untrusted).

    Control characters are shown escaped (``\\x1b``) and cells a spreadsheet
    would evaluate (``=HYPERLINK(...)``) get a leading ``'``: the rule of the
    report's CSVs (:mod:`logcheck._textsafe`).
    """
    from logcheck._textsafe import safe_cell

    import pandas as pd

    out = df.copy(deep=False)
    for c in out.columns:
        if out[c].dtype == object or pd.api.types.is_string_dtype(out[c].dtype):
            out[c] = out[c].map(lambda x: safe_cell(x) if isinstance(x, str) else x)
    out.columns = [safe_cell(str(c)) for c in out.columns]
    return out


def _write(df, path: Path, fmt: str) -> Path:
    if fmt == "csv":
        _csv_safe(df).to_csv(path.with_suffix(".csv"), index=False, float_format="%.9g")
        return path.with_suffix(".csv")
    try:
        df.to_parquet(path.with_suffix(".parquet"), index=False)
    except ImportError as exc:
        from logcheck.errors import LogcheckError

        raise LogcheckError(f"--format parquet: needs pyarrow, the parquet extra: pip install 'logcheck[parquet]' "
                            f"({' '.join(str(exc).split())[:120]})") from None
    return path.with_suffix(".parquet")


def export_flight(flight, out_dir: Path, fmt: str = "csv", types: list[str] | None = None, force: bool = False) -> list[Path]:
    """Write ``position, attitude, modes, events`` (+ raw ``types``) into ``out_dir`` atomically.

    Returns the written paths.  ``types=["all"]`` exports every raw message type.
    """
    import numpy as np

    from logcheck._atomic import atomic_output_dir
    from logcheck.errors import LogcheckError

    if fmt not in ("csv", "parquet"):
        raise LogcheckError(f"--format: must be csv or parquet, not {fmt!r}")
    wanted: list[str] = []
    for t in types or []:
        wanted.extend(x.strip() for x in t.split(",") if x.strip())
    if any(w.lower() == "all" for w in wanted):
        wanted = sorted(flight.messages)
    missing = [w for w in wanted if w not in flight.messages]
    if missing:
        have = ", ".join(sorted(flight.messages)[:40])
        raise LogcheckError(f"{flight.path}: no message type {', '.join(map(repr, missing))} in this log (it has: {have})")
    import pandas as pd

    def with_time(df, cols):
        out = {"time_s": np.asarray(df.index, dtype=np.float64)}
        for c in cols:
            out[c] = df[c].to_numpy() if c in df else np.full(len(df), np.nan)
        return pd.DataFrame(out)

    written = []
    with atomic_output_dir(out_dir, force=force) as tmp:
        names = []
        names.append(_write(with_time(flight.position, ["x_m", "y_m", "z_m"]), tmp / "position", fmt))
        names.append(_write(with_time(flight.attitude, ["roll_rad", "pitch_rad", "yaw_rad"]), tmp / "attitude", fmt))
        modes = flight.modes[["time_s", "mode", "mode_num"]].copy()
        names.append(_write(modes, tmp / "modes", fmt))
        events = flight.events[["time_s", "event", "id"]].copy()
        names.append(_write(events, tmp / "events", fmt))
        used = set()
        for w in wanted:
            base = _safe_name(w)
            while base.lower() in used or base.lower() in ("position", "attitude", "modes", "events"):
                base += "_"
            used.add(base.lower())
            names.append(_write(_raw_frame(flight, w), tmp / base, fmt))
        written = [out_dir / p.name for p in names]
    return written


@app.command("export")
def export_cmd(
    ctx: typer.Context,
    log: Path = typer.Argument(..., help="Log file (DataFlash .bin/.log or MAVLink .tlog)."),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="Output directory (created; must be empty unless --force).  [required]"),
    out: Optional[Path] = typer.Option(None, "--out", hidden=True, help="Old spelling of --output."),
    fmt: str = typer.Option("csv", "--format", help="csv or parquet."),
    types: Optional[List[str]] = typer.Option(None, "--types", help="Raw message types to export too (repeat or comma-separate; 'all' for every type)."),
    force: bool = typer.Option(False, "--force", help="Replace a non-empty output directory."),
    json_out: bool = typer.Option(False, "--json", help="Print the written files and the warnings as one JSON object."),
    quiet: bool = quiet_option(),
) -> None:
    """Export position.csv, attitude.csv, modes.csv, events.csv and raw message tables.

    Prints the written files, one a line (none with --quiet).
    """
    from logcheck import read_log

    out = pick_alias(output, out, "--output", "--out")
    if out is None:
        ctx.fail("Missing option '-o' / '--output'.")
    check_input_file(log, "log")
    check_output_dir(out, force)
    flight = read_log(log)
    paths = export_flight(flight, out, fmt=fmt, types=types, force=force)
    from logcheck._textsafe import escape_control

    if json_out:
        print_json(with_schema("export", {"log": str(log), "output": str(out), "format": fmt,
                                          "files": [str(p) for p in paths], "warnings": list(flight.warnings)}))
    elif not quiet:
        for p in paths:
            typer.echo(escape_control(str(p)))
    emit_warnings([escape_control(w) for w in flight.warnings], quiet=quiet)
