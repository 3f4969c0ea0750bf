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

from .app import ProgressDisplay, app, emit_warnings, print_json


_STAGES = {"read": "reading log", "segment": "segmenting", "estimate": "estimating exponents",
           "report": "writing report"}


@app.command("analyze")
def analyze_cmd(
    log: Path = typer.Argument(..., help="Flight log (DataFlash .bin/.log or MAVLink .tlog)."),
    cable_density: Optional[float] = typer.Option(None, "--cable-density", help="Cable density in g/cm^3."),
    cable: Optional[Path] = typer.Option(
        None, "--cable", help="Cable TOML: density_g_cm3 at top level or in its cable table."),
    params: Optional[Path] = typer.Option(None, "--params", help="Model parameter TOML (default: the built-in preset)."),
    preset: Optional[str] = typer.Option(None, "--preset", help="Model parameter preset name."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Report directory (default reports/<log stem>)."),
    formats: str = typer.Option("html,pdf,json", "--format", help="Comma-separated: html, pdf, json (json adds CSVs)."),
    phases: Optional[Path] = typer.Option(None, "--phases", help="TOML with manual phase boundaries."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, max=64,
                             help="Worker processes (0 = all cores; results do not depend on it)."),
    seed: int = typer.Option(0, "--seed", help="Base random seed."),
    surrogates: int = typer.Option(19, "--surrogates", min=0, max=999, help="Surrogates per estimate."),
    boot: int = typer.Option(200, "--boot", min=0, max=10000, help="Bootstrap resamples per estimate."),
    no_model: bool = typer.Option(False, "--no-model", help="Skip the model prediction."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display, no warnings."),
    force: bool = typer.Option(False, "--force", help="Replace an existing non-empty report directory."),
    json_out: bool = typer.Option(False, "--json", help="Also print results.json to stdout."),
) -> None:
    """Analyse one flight log: phases, per-channel Lyapunov exponents, model prediction, HTML/PDF/JSON report."""
    from logcheck.analysis import AnalysisOptions, analyze_log, write_report
    from logcheck.errors import input_error
    from logcheck.report import parse_formats

    fmts = parse_formats(formats)
    for p in (cable, params, phases):
        if p is not None and not p.is_file():
            raise input_error(p, "no such file")
    if not log.is_file():
        raise input_error(log, "no such file")
    outdir = output if output is not None else Path("reports") / log.stem
    if outdir.exists() and not outdir.is_dir():
        raise input_error(outdir, "exists and is not a directory")
    if outdir.is_dir() and any(outdir.iterdir()) and not force:
        # Fail before the (long) analysis, not after it.
        raise input_error(outdir, "output directory exists and is not empty (use --force to replace it)")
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
