"""``logcheck analyze LOG``: the whole validation of one log, written as a report directory.

Outputs (``-o DIR``, default ``reports/<log stem>/``): ``index.html`` (self-contained),
``report.pdf``, ``results.json`` and the CSV tables ``exponents.csv``,
``flight_vs_model.csv``, ``phases.csv`` (the CSVs come with ``json``).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from ._checks import MAX_SEED, bounded_float, check_input_file, check_output_dir
from .app import ProgressDisplay, app, emit_warnings, print_json


_STAGES = {"read": "reading log", "segment": "segmenting", "estimate": "estimating exponents",
           "report": "writing report"}


@app.command("analyze")
def analyze_cmd(
    log: Path = typer.Argument(..., help="Flight log (DataFlash .bin/.log or MAVLink .tlog)."),
    cable_density: Optional[float] = typer.Option(None, "--cable-density", help="Cable density in g/cm^3.",
                                                  callback=bounded_float("--cable-density", 0.0, 30.0)),
    cable: Optional[Path] = typer.Option(
        None, "--cable", help="Cable TOML: density_g_cm3 at top level or in its cable table."),
    params: Optional[Path] = typer.Option(None, "--params", help="Model parameter TOML (default: the built-in preset)."),
    preset: Optional[str] = typer.Option(None, "--preset", help="Model parameter preset name."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Report directory (default reports/<log stem>)."),
    formats: str = typer.Option("html,pdf,json", "--format", help="Comma-separated: html, pdf, json (json adds CSVs)."),
    phases: Optional[Path] = typer.Option(None, "--phases", help="TOML with manual phase boundaries."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, max=64,
                             help="Worker processes (0 = all cores; results do not depend on it)."),
    seed: int = typer.Option(0, "--seed", min=0, max=MAX_SEED, help="Base random seed."),
    surrogates: int = typer.Option(19, "--surrogates", min=0, max=999, help="Surrogates per estimate."),
    boot: int = typer.Option(200, "--boot", min=0, max=10000, help="Bootstrap resamples per estimate."),
    no_model: bool = typer.Option(False, "--no-model", help="Skip the model prediction."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display, no warnings."),
    force: bool = typer.Option(False, "--force", help="Replace an existing non-empty report directory."),
    json_out: bool = typer.Option(False, "--json", help="Also print results.json to stdout."),
) -> None:
    """Analyse one flight log: phases, per-channel Lyapunov exponents, model prediction, HTML/PDF/JSON report."""
    from logcheck.analysis import AnalysisOptions, analyze_log, write_report
    from logcheck.report import parse_formats

    fmts = parse_formats(formats)
    for p in (cable, params, phases):
        check_input_file(p, "TOML file")
    check_input_file(log, "log")
    outdir = output if output is not None else Path("reports") / log.stem
    check_output_dir(outdir, force)  # before the (long) analysis, not after it
    opts = AnalysisOptions(
        cable_density_g_cm3=cable_density, cable_path=str(cable) if cable else None,
        params_preset=preset, params_path=str(params) if params else None,
        phases_override=str(phases) if phases else None, seed=seed, n_surrogates=surrogates, n_boot=boot,
        model=not no_model, jobs=jobs,
    )
    show = not quiet and sys.stderr.isatty()
    with ProgressDisplay(show, _STAGES) as display:
        prog = display.update
        res = analyze_log(log, opts, progress=prog)
        paths = write_report(res, outdir, fmts, force=force, progress=prog)
    emit_warnings(res.warnings, quiet=quiet)
    if json_out:
        print_json(res.to_dict())
    elif not quiet:
        main = next((p for p in paths if p.name == "index.html"), paths[0] if paths else outdir)
        typer.echo(f"report written to {outdir}/ ({', '.join(p.name for p in paths)}); open {main}")
