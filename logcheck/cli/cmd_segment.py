"""``logcheck segment LOG``: find every flight and its takeoff, hover, landing phases."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._checks import check_input_file, check_output_file, segment_set_options
from .app import app, emit_warnings, print_json, quiet_option, with_schema


@app.command("segment")
def segment_cmd(
    log: Path = typer.Argument(..., help="ArduPilot log (.bin, .log or .tlog; format detected from the content)."),
    json_out: bool = typer.Option(
        False, "--json", help="Print the segmentation as JSON (per phase: evidence, episode, modes; per flight: modes)."
    ),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write altitude/displacement with the phases shaded, the flight modes and the "
                                         "autopilot's events (.png/.svg/.pdf)."),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML file whose segment table (or top level) sets thresholds."),
    phases: Optional[Path] = typer.Option(None, "--phases", help="Manual phase override (TOML); replaces the automatic result."),
    set_: Optional[List[str]] = typer.Option(
        None, "--set", help="Override one threshold, e.g. --set liftoff_height_m=1.2 (repeatable; see docs/phases.md)."
    ),
    quiet: bool = quiet_option(),
) -> None:
    """Find every flight in LOG and label takeoff, hover, landing, maneuver and ground phases."""
    from logcheck import read_log
    from logcheck.phases import SegmentParams, format_table, load_override, plot_segmentation, segment

    check_input_file(log, "log")
    for p in (config, phases):
        check_input_file(p, "TOML file")
    check_output_file(plot, option="--plot")
    params = SegmentParams.from_toml(config) if config is not None else SegmentParams()
    changes = segment_set_options(set_ or [])
    if changes:
        params = params.replace(where="--set segment", **changes)
    override = load_override(phases) if phases is not None else None
    flight = read_log(log)
    seg = segment(flight, params, override=override)
    emit_warnings(list(getattr(flight, "warnings", []) or []) + list(seg.warnings), quiet=quiet)
    if plot is not None:
        plot_segmentation(flight, seg, plot)
    if json_out:
        print_json(with_schema("segment", seg.to_dict()))
    else:
        typer.echo(format_table(seg, log.name))
