"""``logcheck compare``: compare cable types over groups of flights (statistics, model, report)."""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import List, Optional

import typer

from ._checks import MAX_SEED, check_input_file, check_output_dir
from .app import (ProgressDisplay, app, emit_warnings, jobs_option, pick_alias, print_json, quiet_option,
                  resolve_jobs, with_schema)


def _default_outdir(labels: list[str]) -> Path:
    safe = [re.sub(r"[^A-Za-z0-9._]+", "_", lab).strip("._") or "group" for lab in labels]
    name = "compare-" + "-".join(safe)
    return Path("reports") / name[:120]


@app.command("compare")
def compare_cmd(
    manifest: Optional[Path] = typer.Argument(None, help="Manifest (.csv or .toml): one row per log with path, cable, "
                                                         "density_g_cm3 [, length_m, cross_section_m2, notes]."),
    group: List[str] = typer.Option([], "--group", "-g", metavar="LABEL=GLOB",
                                    help="Add the logs matching GLOB to group LABEL (repeatable; same label adds)."),
    density: List[str] = typer.Option([], "--density", metavar="LABEL=G_PER_CM3",
                                      help="Cable density of a --group (default: numeric label, else truth sidecars)."),
    baseline: Optional[str] = typer.Option(None, "--baseline", "-b", help="Reference cable label (default: first group)."),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="Output directory "
                                                                       "(default reports/compare-<labels>/)."),
    force: bool = typer.Option(False, "--force", help="Replace a non-empty output directory."),
    quiet: bool = quiet_option(),
    jobs: int = jobs_option(0, "Parallel analyses"),
    no_cache: bool = typer.Option(False, "--no-cache", help="Neither read nor write the per-log result cache."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                            help="Run the analyses on a Dask distributed scheduler (tcp://host:8786)."),
    formats: str = typer.Option("html,pdf,json", "--format", help="Report formats: html,pdf,json (CSV always)."),
    preset: Optional[str] = typer.Option(None, "--preset", help="Model parameter preset for the analyses."),
    params: Optional[Path] = typer.Option(None, "--params", help="Model parameter TOML for the analyses."),
    seed: int = typer.Option(0, "--seed", min=0, max=MAX_SEED, help="Seed of the analyses and of the comparison's bootstrap/permutations."),
    boot: Optional[int] = typer.Option(None, "--boot", min=100, max=100000, show_default=False,
                                       help="Bootstrap resamples for CIs (default 2000)."),
    n_boot: Optional[int] = typer.Option(None, "--n-boot", min=100, max=100000, hidden=True,
                                         help="Old spelling of --boot."),
    n_perm: int = typer.Option(2000, "--n-perm", min=100, max=100000, help="Relabellings of the permutation test."),
    alpha: float = typer.Option(0.05, "--alpha", min=1e-6, max=0.5, help="Significance level."),
    no_model: bool = typer.Option(False, "--no-model", help="Skip the model prediction."),
    spectrum: bool = typer.Option(False, "--spectrum", help="Also measure each log's Lyapunov spectrum and set it, "
                                  "per cable, beside the closed-loop model's (5-15 s per phase and log)."),
    json_out: bool = typer.Option(False, "--json", help="Also print the comparison JSON on stdout."),
    analyzer: Optional[str] = typer.Option(None, "--analyzer", hidden=True,
                                           help="module:function used instead of analyze_log (testing)."),
) -> None:
    """Compare cable types: per-flight exponents per cable, % change vs a baseline, tests, model, report."""
    from logcheck.cache import ResultCache
    from logcheck.compare import compare_groups
    from logcheck.compare.runner import DEFAULT_ANALYZER
    from logcheck.errors import LogcheckError
    from logcheck.report import parse_formats
    from logcheck.report.compare_report import write_comparison_report

    fmts = parse_formats(formats)
    boot = pick_alias(boot, n_boot, "--boot", "--n-boot")
    boot = 2000 if boot is None else boot
    if manifest is not None and group:
        raise LogcheckError("compare: give either a manifest or --group options, not both")
    check_input_file(manifest, "manifest")
    check_input_file(params, "TOML file")
    if output is not None:
        check_output_dir(output, force)  # before reading a single log
    groups, baseline = _groups(manifest, group, density, baseline)
    labels = [g.label for g in groups]
    outdir = output if output is not None else _default_outdir(labels)
    check_output_dir(outdir, force)  # before any analysis
    name = analyzer or DEFAULT_ANALYZER
    options = _analysis_options(name == DEFAULT_ANALYZER, seed, spectrum, preset, params)
    cache = ResultCache(enabled=not no_cache)
    with ProgressDisplay(not quiet and sys.stderr.isatty(), {"analyse": "analysing"}, transient=True) as display:

        def bar(done: int, total: int, name: str) -> None:
            display.update("analyse", done, total, name)

        res = compare_groups(groups, baseline, options, analyzer=name, cache=cache, jobs=resolve_jobs(jobs),
                             scheduler=scheduler, progress=bar, seed=seed, n_boot=boot, n_perm=n_perm,
                             alpha=alpha, model=not no_model)
    data = res.to_dict()
    _report_problems(data, groups, quiet)
    written = write_comparison_report(outdir, data, fmts, force=force, jobs=resolve_jobs(jobs), cache=cache)
    if json_out:
        print_json(with_schema("compare", data))  # already "logcheck.compare/<n>"
    elif not quiet:
        run = data["run"]
        typer.echo(f"compared {len(groups)} cables ({', '.join(labels)}) against {data['baseline']}: "
                   f"{run['analysed']} analysed, {run['cached']} from cache, {run['failed']} failed")
        for g in data["groups"]:
            typer.echo(_group_line(g, data))
        typer.echo(f"report: {outdir}/ ({', '.join(p.name for p in written)})")


def _groups(manifest, group, density, baseline):
    """The groups (from the manifest or the ``--group`` options) and the baseline label (``None``: the first)."""
    from logcheck.compare import groups_from_specs, read_manifest
    from logcheck.errors import LogcheckError

    if manifest is not None:
        if density:
            raise LogcheckError("--density: densities of a manifest come from its density_g_cm3 column")
        groups, manifest_baseline = read_manifest(manifest)
        return groups, baseline or manifest_baseline
    if group:
        return groups_from_specs(group, density), baseline
    raise LogcheckError("compare: give a manifest or at least two --group LABEL=GLOB options")


def _analysis_options(default_analyzer: bool, seed, spectrum, preset, params):
    """The per-log analysis options: ``AnalysisOptions`` for the default analyzer, else a plain dict."""
    if not default_analyzer:
        return {"seed": seed, "params_preset": preset, "params_path": None if params is None else str(params)}
    from logcheck.analysis import AnalysisOptions

    # model=False: compare predicts once per cable, not once per log
    kwargs = {"seed": seed, "model": False, "spectrum": spectrum}
    if preset is not None:
        kwargs["params_preset"] = preset
    if params is not None:
        kwargs["params_path"] = str(params)
    return AnalysisOptions(**kwargs)


def _report_problems(data: dict, groups, quiet: bool) -> None:
    """Warn about skipped logs and the comparison's warnings; refuse when no log could be analysed."""
    from logcheck.errors import LogcheckError

    failed = data["failed"]
    emit_warnings([f"skipped: {f['error']}" if f["path"] in f["error"] else f"{f['path']}: skipped: {f['error']}"
                   for f in failed], quiet)
    emit_warnings(data.get("warnings"), quiet)
    emit_warnings((data.get("model") or {}).get("warnings"), quiet)
    emit_warnings(data["run"]["cache"].get("write_errors"), quiet)
    if failed and len(failed) == sum(len(g.entries) for g in groups):
        raise LogcheckError(f"compare: none of the {len(failed)} logs could be analysed (first: {failed[0]['error']})")


def _group_line(g: dict, data: dict) -> str:
    """One group's summary line: flights, cells, and (not the baseline) the overall change per phase."""
    c = g.get("cells") or {}
    line = (f"  {g['label']}: {g['n_flights']} flight(s), {c.get('with_lambda_s', 0)} of {c.get('cells', 0)} "
            f"per-flight cells with lambda_S ({c.get('significant', 0)} significant), "
            f"{c.get('refused', 0)} refused")
    if g["label"] == data["baseline"]:
        return line + " (baseline)"
    parts = []
    for ph in data["phases"]:
        ov = data["stats"][g["label"]][ph].get("overall") or {}
        v = ov.get("signed_sum_pct")
        p = ov.get("p_value")
        parts.append(f"{ph} {'n/a' if v is None else f'{v:+.1f}%'}" + ("" if p is None else f" (p={p:.3g})"))
    return line + "; overall change (signed sum) " + ", ".join(parts)
