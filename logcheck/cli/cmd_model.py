"""``logcheck model``: the tethered-UAV model's Lyapunov spectra per phase and cable density (Tang et al. 2024, Tables 2-4)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._checks import bounded_float, check_input_file, check_output_file, split_assignment
from .app import app, emit_warnings, jobs_option, print_json, quiet_option, resolve_jobs


#: most densities one run computes (each is a full spectrum per phase)
MAX_DENSITIES = 20


@app.command("model")
def model_cmd(
    preset: Optional[str] = typer.Option(None, "--preset", help="Parameter preset (default f450-tethered; see --list-presets)."),
    params_path: Optional[Path] = typer.Option(None, "--params", help="Parameter TOML file (may set base = \"<preset>\")."),
    phase: str = typer.Option("all", "--phase", help="takeoff, hover, landing or all."),
    density: Optional[List[float]] = typer.Option(None, "--density", help="Cable density in g/cm^3 (repeatable; the first is the baseline). Default: the parameter set's list.",
                                                  callback=bounded_float("--density", float("-inf"), 30.0)),  # sign: load_params
    method: str = typer.Option("spectrum", "--method", help="spectrum (full sorted Benettin/QR spectrum) or paper (the paper's procedure)."),
    variant: str = typer.Option("consistent", "--variant", help="Model variant: consistent (Newton-Euler) or paper (Eq. (23) as printed)."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the convergence of the exponents (the paper's Figs. 8-10) to this PNG/PDF/SVG file."),
    jobs: int = jobs_option(1, "Worker processes, one per phase and density"),
    t_end: Optional[float] = typer.Option(None, "--t-end", help="Override the averaging time in s."),
    switch: Optional[List[str]] = typer.Option(None, "--switch", help="Model switch KEY=VALUE (repeatable): vertical_cable_sign=physical|printed, horizontal_cable_sign=physical|reversed, gyroscopic=physical|printed, arm_in_torque=true|false, cable=true|false."),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="Parameter override SECTION.KEY=VALUE in TOML syntax (repeatable), e.g. phase.hover.speed_gain_1_s=0 or cable.anchor_m=[1,0,0]."),
    list_presets_flag: bool = typer.Option(False, "--list-presets", help="List the bundled presets and exit."),
    quiet: bool = quiet_option(),
    closed_loop: bool = typer.Option(False, "--closed-loop", help="Also the closed loop's spectrum (airframe + ArduCopter-like cascade, 23 states, Benettin/QR; 10-30 s per phase and density)."),
) -> None:
    """Lyapunov spectra of the tethered-UAV model for each phase and cable density.

    The default output is the layout of the paper's Tables 2-4: per channel the
    exponent of the unsorted Gram-Schmidt column of that state (the paper's
    Eq. (25) reading), its percentage change from the first density, and the
    paper's "overall stability" sum.
    """
    from logcheck.model import format_table, list_presets, load_params, spectrum_table

    if list_presets_flag:
        for name in list_presets():
            p = load_params(name)
            typer.echo(f"{name:24s} {p.description}")
        return
    phases = _check_options(phase, method, variant, t_end, plot, params_path, density, set_, switch)
    overrides = {k: v for k, v in (_parse_assignment(s, "--set") for s in (set_ or []))}
    switches = {k: v for k, v in (_parse_assignment(s, "--switch") for s in (switch or []))}
    params = load_params(preset=preset, path=params_path, overrides=overrides or None)
    dens = list(density) if density else list(params.lyapunov.densities_g_cm3)
    for d in dens:
        params.with_density(d)  # validates
    kwargs = {"variant": variant, "switches": switches or None}
    if t_end is not None:
        kwargs["t_end"] = t_end
    results = spectrum_table(params, phases, dens, method, jobs=resolve_jobs(jobs), **kwargs)
    cl = []
    if closed_loop:
        from logcheck.model.closed_loop import closed_loop_spectrum

        cl = [closed_loop_spectrum(params, r.phase, r.density_g_cm3, variant=variant, t_end=t_end) for r in results]
    warnings = list(params.warnings)
    for r in list(results) + list(cl):
        warnings.extend(w for w in r.warnings if w not in warnings)
    emit_warnings(warnings, quiet)
    if plot is not None:
        _plot(results, plot, params.name, method, variant)
    if json_out:
        print_json(_json_document(params, results, cl, method))
    else:
        title = (f"logcheck model: {params.name} ({params.source}), variant {variant}, method {method}, "
                 f"T = {results[0].parameters['spectrum_settings']['t_end']:g} s")
        typer.echo(format_table(results, title=title))
        if cl:
            typer.echo(_closed_loop_text(results, cl))


def _check_options(phase, method, variant, t_end, plot, params_path, density, set_, switch) -> list[str]:
    """Refuse bad option values before any work; the phases asked for."""
    from logcheck.errors import LogcheckError, ParameterError
    from logcheck.model.params import PHASES

    if phase == "all":
        phases = list(PHASES)
    elif phase in PHASES:
        phases = [phase]
    else:
        raise ParameterError(f"--phase: unknown phase {phase!r} (known: takeoff, hover, landing, all)")
    if method not in ("spectrum", "paper"):
        raise ParameterError(f"--method: unknown method {method!r} (known: spectrum, paper)")
    if variant not in ("consistent", "paper"):
        raise ParameterError(f"--variant: unknown variant {variant!r} (known: consistent, paper)")
    if t_end is not None and not (0 < t_end <= 1e5):
        raise ParameterError(f"--t-end: must be in (0, 1e5] s, got {t_end:g}")
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise LogcheckError(f"{plot}: --plot needs a .png, .pdf or .svg file name")
    check_output_file(plot, option="--plot")
    check_input_file(params_path, "TOML file")
    if density and len(density) > MAX_DENSITIES:
        raise ParameterError(f"--density: at most {MAX_DENSITIES} densities, got {len(density)}")
    if len(set_ or []) + len(switch or []) > 200:
        raise ParameterError("--set/--switch: at most 200 overrides")
    return phases


def _json_document(params, results, cl, method: str) -> dict:
    """The ``--json`` output (schema ``logcheck.model/1``): parameters, then one row per phase and density."""
    from logcheck._versions import versions

    first = results[0].parameters
    out = {
        "schema": "logcheck.model/1",
        "preset": params.name if params.source.startswith("preset:") else None,
        "parameters": {
            **params.to_dict(),
            "model": first["model"],
            "phase_input": first["phase_input"]["thrust"],
            "spectrum_method": method,
            "spectrum_settings": first["spectrum_settings"],
            "per_channel_definition": results[0].to_dict(parameters=False)["per_channel_definition"],
        },
        "results": [
            {k: v for k, v in r.to_dict(parameters=False).items()
             if k in ("phase", "density_g_cm3", "spectrum", "trace_mean", "per_channel", "status",
                      "exponents_unsorted", "t_final")}
            for r in results
        ],
    }
    for row, c in zip(out["results"], cl):
        row["closed_loop"] = {k: v for k, v in c.to_dict().items()
                              if k in ("spectrum", "states", "sum", "trace_mean", "eigen_real_parts", "status",
                                       "operating_point", "definition")}
    out["parameters"]["versions"] = versions()
    return out


def _closed_loop_text(results, cl) -> str:
    """Sorted open-loop spectrum beside the closed loop's, per phase and density."""
    lines = ["", "Sorted spectra (1/s): open loop (the paper's model: 12 states, fixed thrust law, no attitude "
             "control) beside the closed loop (airframe + ArduCopter-like cascade: 23 states)"]
    for r, c in zip(results, cl):
        lines.append("")
        lines.append(f"{r.phase}, ρ = {r.density_g_cm3:g} g/cm³" + ("" if c.status == "ok" else f"  (closed loop: {c.status})"))
        lines.append(f"  {'#':>3}  {'open loop':>12}  {'closed loop':>12}")
        for i in range(max(len(r.spectrum), len(c.spectrum))):
            o = f"{r.spectrum[i]:12.5g}" if i < len(r.spectrum) else " " * 12
            k = f"{c.spectrum[i]:12.5g}" if i < len(c.spectrum) else " " * 12
            lines.append(f"  {i + 1:>3}  {o}  {k}")
        lines.append(f"  sum  {float(sum(r.spectrum)):12.5g}  {c.sum:12.5g}")
    lines.append("")
    lines.append("closed-loop states: " + ", ".join(cl[0].states))
    return "\n".join(lines)


def _parse_assignment(text: str, option: str):
    """``KEY=VALUE`` with VALUE in TOML syntax (bare words are strings)."""
    from logcheck._toml import toml_module

    toml = toml_module()
    key, raw = split_assignment(text, option)
    try:
        value = toml.loads(f"v = {raw}")["v"]
    except toml.TOMLDecodeError:
        value = raw
    return key, value


def _plot(results, path: Path, name: str, method: str, variant: str) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from logcheck._atomic import atomic_write_bytes
    from logcheck.model.dynamics import STATE_NAMES

    phases = []
    for r in results:
        if r.phase not in phases:
            phases.append(r.phase)
    dens = []
    for r in results:
        if r.density_g_cm3 not in dens:
            dens.append(r.density_g_cm3)
    fig, axes = plt.subplots(len(phases), len(dens), figsize=(4.2 * len(dens), 3.2 * len(phases)), squeeze=False,
                             sharex=True)
    labels = ["x", "y", "z", "φ", "θ", "ψ", "u", "v", "w", "p", "q", "r"]
    for r in results:
        ax = axes[phases.index(r.phase)][dens.index(r.density_g_cm3)]
        for i in range(r.history.shape[1]):
            ax.plot(r.history_t, r.history[:, i], lw=1.2 if i < 6 else 0.7, ls="-" if i < 6 else ":",
                    label=f"λ({labels[i]})" if i < len(STATE_NAMES) else None)
        ax.axhline(0.0, color="0.6", lw=0.5)
        # the first re-orthonormalisations swing widely: scale the axis to the settled part
        if r.history.size:
            late = r.history[r.history_t >= 0.2 * r.history_t[-1]]
            if late.size:
                lo, hi = float(late.min()), float(late.max())
                pad = 0.15 * max(hi - lo, 1e-3)
                ax.set_ylim(lo - pad, hi + pad)
        ax.set_title(f"{r.phase}, ρ = {r.density_g_cm3:g} g/cm³", fontsize=9)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("running exponent (1/s)")
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=6, ncol=2, loc="upper right")
    fig.suptitle(f"{name}: convergence of the Gram-Schmidt columns ({variant} model, {method} method)", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lower().lstrip("."), dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
