"""``logcheck analyze LOG``: the whole validation of one log, written as a report directory.

Outputs (``-o DIR``, default :func:`default_report_dir`: ``reports/<log stem>/`` for a
``.bin``, ``reports/<log stem>-<suffix>/`` otherwise): ``index.html`` (self-contained),
``report.pdf``, ``results.json`` and the CSV tables ``exponents.csv``,
``flight_vs_model.csv``, ``phases.csv`` (the CSVs come with ``json``).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from ._checks import MAX_SEED, bounded_float, check_input_file, check_output_dir, segment_set_options
from .app import ProgressDisplay, app, emit_warnings, jobs_option, print_json, quiet_option, with_schema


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
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Report directory (default reports/<log stem>/ for a .bin, reports/<log stem>-<suffix>/ "
                                                 "for other logs, e.g. reports/x-tlog/)."),
    formats: str = typer.Option("html,pdf,json", "--format", help="Comma-separated: html, pdf, json (json adds CSVs)."),
    phases: Optional[Path] = typer.Option(None, "--phases", help="TOML with manual phase boundaries."),
    jobs: int = jobs_option(0),
    seed: int = typer.Option(0, "--seed", min=0, max=MAX_SEED, help="Base random seed."),
    surrogates: int = typer.Option(19, "--surrogates", min=0, max=999, help="Surrogates per estimate."),
    boot: int = typer.Option(200, "--boot", min=0, max=10000, help="Bootstrap resamples per estimate."),
    no_model: bool = typer.Option(False, "--no-model", help="Skip the model prediction."),
    spectrum: bool = typer.Option(False, "--spectrum", help="Also measure the Lyapunov spectrum of the logged state "
                                  "per phase and set it against the closed-loop model's (5-15 s per phase)."),
    quiet: bool = quiet_option(),
    force: bool = typer.Option(False, "--force", help="Replace an existing non-empty report directory."),
    json_out: bool = typer.Option(False, "--json", help="Also print results.json to stdout (its summary.cells "
                                  "is the terminal summary)."),
    estimator_config: Optional[Path] = typer.Option(
        None, "--estimator-config", help="TOML (or an earlier results.json) fixing the local-stability parameters "
        "per phase and channel; results.json records the ones used."),
    min_samples: int = typer.Option(10, "--min-samples", min=1, max=10_000_000,
                                    help="Fewest pooled reference points for a local-stability estimate."),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML whose segment table sets segmentation thresholds."),
    set_: Optional[List[str]] = typer.Option(
        None, "--set", help="Override one segmentation threshold, e.g. --set min_hover_s=5 (repeatable)."),
) -> None:
    """Analyse one flight log: phases, per-channel Lyapunov exponents, model prediction, HTML/PDF/JSON report."""
    from logcheck.analysis import AnalysisOptions, analyze_log
    from logcheck.report.analysis_report import write_report
    from logcheck.report import parse_formats
    from logcheck.report.deferred import preloading_progress

    fmts = parse_formats(formats)
    for p in (cable, params, phases, config):
        check_input_file(p, "TOML file")
    check_input_file(estimator_config, "estimator configuration")
    seg_params = segment_options(config, set_)
    check_input_file(log, "log")
    outdir = output if output is not None else default_report_dir(log)
    check_output_dir(outdir, force)  # before the (long) analysis, not after it
    opts = AnalysisOptions(
        cable_density_g_cm3=cable_density, cable_path=str(cable) if cable else None,
        params_preset=preset, params_path=str(params) if params else None,
        phases_override=str(phases) if phases else None, seed=seed, n_surrogates=surrogates, n_boot=boot,
        model=not no_model, spectrum=spectrum, jobs=jobs, min_samples=min_samples,
        estimator_config=str(estimator_config) if estimator_config else None, segment=seg_params,
    )
    show = not quiet and sys.stderr.isatty()
    with ProgressDisplay(show, _STAGES) as display:
        prog = display.update
        figures = bool({"html", "pdf"} & set(fmts))
        res = analyze_log(log, opts, progress=preloading_progress(prog, jobs) if figures else prog)
        paths = write_report(res, outdir, fmts, force=force, progress=prog)
    emit_warnings(res.warnings, quiet=quiet)
    if json_out:
        print_json(with_schema("analyze", res.to_dict()))  # keeps its own "logcheck.analysis/<n>"
    elif not quiet:
        typer.echo(cell_summary_text(res.to_dict()))
        main = next((p for p in paths if p.name == "index.html"), paths[0] if paths else outdir)
        typer.echo(f"report written to {outdir}/ ({', '.join(p.name for p in paths)}); open {main}")


def default_report_dir(log: Path) -> Path:
    """The report directory of ``log`` when no ``-o`` is given.

    ``reports/<stem>/`` for a ``.bin`` (DataFlash, the usual case) and
    ``reports/<stem>-<suffix>/`` for any other suffix, so ``x.bin``, ``x.tlog``
    and ``x.log`` (often the same flight in two formats) get three directories:
    ``reports/x/``, ``reports/x-tlog/``, ``reports/x-log/``.  A name without a
    suffix gets ``reports/<name>-nosuffix/`` (it would otherwise meet ``<name>.bin``).
    """
    name = Path(log).name
    stem, dot, suffix = name.rpartition(".")
    if not dot or not stem:  # "x" or ".hidden": no suffix
        return Path("reports") / f"{name}-nosuffix"
    if suffix == "bin":
        return Path("reports") / stem
    return Path("reports") / f"{stem}-{suffix}"


def segment_options(config: Optional[Path], set_: Optional[List[str]]) -> Optional[dict]:
    """Segmentation thresholds from ``--config`` and ``--set`` (None when neither is given)."""
    if config is None and not set_:
        return None
    from dataclasses import asdict

    from logcheck.phases import SegmentParams

    params = SegmentParams.from_toml(config) if config is not None else SegmentParams()
    changes = segment_set_options(set_ or [])
    if changes:
        params = params.replace(where="--set segment", **changes)
    return asdict(params)


def _g(v) -> str:
    return "n/a" if v is None else f"{v:.3g}"


def cell_summary_text(d: dict) -> str:
    """A few lines: phases analysed, cells with a number / significant / refused, the top reasons."""
    s = d.get("summary") or {}
    c = s.get("cells") or {}
    phases = sorted({p["phase"] for f in d.get("flights", []) for p in f.get("phases", [])
                     if p.get("phase") in ("takeoff", "hover", "landing")})
    n_ph = sum(1 for f in d.get("flights", []) for p in f.get("phases", []) if p.get("phase") in phases)
    lines = [f"{s.get('n_flights', 0)} flight(s); {n_ph} phase(s) analysed ({', '.join(phases) or 'none'})"]
    if c:
        lines.append(f"pooled cells: {c.get('with_lambda_s', 0)} of {c.get('total', 0)} with lambda_S "
                     f"({c.get('with_ci', 0)} with a CI, {c.get('significant', 0)} significant after FDR), "
                     f"{c.get('refused', 0)} refused, {c.get('no_data', 0)} without data")
        for r in c.get("top_reasons") or []:
            lines.append(f"  refused x{r['cells']}: {r['reason']}")
    sp = d.get("spectrum") or {}
    for ph, e in (sp.get("phases") or {}).items():
        ex, mdl = e.get("exponents") or [], e.get("model_closed_loop") or []
        if ex:
            lo, hi = (e.get("ci_low") or [None])[0], (e.get("ci_high") or [None])[0]
            lines.append(f"spectrum, {ph}: measured lambda_1 = {_g(ex[0])} 1/s [{_g(lo)}, {_g(hi)}]"
                         + (f", closed-loop model lambda_1 = {_g(mdl[0])} 1/s" if mdl else ""))
        else:
            lines.append(f"spectrum, {ph}: no measured spectrum ({e.get('reason') or '; '.join(e.get('warnings') or [])})")
    return "\n".join(lines)
