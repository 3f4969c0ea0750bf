"""``logcheck spectrum LOG``: the Lyapunov spectrum measured in the logged state space, beside the closed-loop model's.

Also holds :func:`csv_spectrum`, the ``logcheck lyapunov CSV --columns a,b,c --spectrum`` branch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .app import app, emit_warnings, print_json, quiet_option, with_schema

#: refuse CSV files larger than this (bytes)
MAX_CSV_BYTES = 2 * 1024**3
MAX_COLUMNS = 24


def csv_spectrum(series: Path, columns: Optional[str], column: Optional[str], time_column: Optional[str],
                 dt: Optional[float], spectrum: bool, json_out: bool, boot: int, seed: int, quiet: bool) -> None:
    """Spectrum of the state in ``columns`` of a CSV file (see ``docs/lyapunov.md``, "State-space spectrum")."""
    import numpy as np
    import pandas as pd

    from logcheck.errors import LogcheckError, input_error
    from logcheck.lyapunov.statespace import statespace_spectrum

    if not spectrum:
        raise input_error(series, "--columns needs --spectrum (for one series use --column)")
    if column is not None:
        raise input_error(series, "give --columns a,b,c with --spectrum, not --column")
    if not columns:
        raise input_error(series, "--spectrum needs --columns a,b,c")
    names = [c.strip() for c in columns.split(",")]
    if any(not c for c in names) or len(set(names)) != len(names):
        raise input_error(series, f"--columns {columns[:80]!r}: empty or repeated column name")
    if len(names) > MAX_COLUMNS:
        raise input_error(series, f"--columns: {len(names)} columns; at most {MAX_COLUMNS}")
    if (time_column is None) == (dt is None):
        raise input_error(series, "give exactly one of --time-column NAME or --dt SECONDS")
    if not series.is_file():
        raise input_error(series, "no such file")
    if series.stat().st_size > MAX_CSV_BYTES:
        raise input_error(series, f"file is larger than the {MAX_CSV_BYTES} byte limit")
    wanted = names + ([time_column] if time_column else [])
    try:
        header = pd.read_csv(series, nrows=0)
        cols = [str(c) for c in header.columns]
        for name in wanted:
            if name not in cols:
                shown = ", ".join(repr(c) for c in cols[:20]) + (" ..." if len(cols) > 20 else "")
                raise input_error(series, f"no column {name!r} (columns: {shown})")
        df = pd.read_csv(series, usecols=wanted)
    except LogcheckError:
        raise
    except Exception as exc:  # pandas raises many types
        raise input_error(series, f"cannot read as CSV ({type(exc).__name__}: {exc})") from None
    X = np.column_stack([pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
                         for c in names])
    warnings = []
    if time_column:
        t = pd.to_numeric(df[time_column], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        ok = np.isfinite(t) & np.all(np.isfinite(X), axis=1)
        if (~ok).sum():
            warnings.append(f"{int((~ok).sum())} rows with a missing or non-numeric value dropped")
        t, X = t[ok], X[ok]
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise input_error(series, f"--time-column {time_column!r} must increase strictly")
        step = float(np.median(np.diff(t)))
        grid = t[0] + step * np.arange(int(np.floor((t[-1] - t[0]) / step)) + 1)
        X = np.column_stack([np.interp(grid, t, X[:, j]) for j in range(X.shape[1])])
        dt = step
        warnings.append(f"resampled onto a uniform grid at the median interval {step:.6g}")
    try:
        res = statespace_spectrum(X, float(dt), names=names, n_boot=boot, seed=seed)
    except LogcheckError as exc:
        raise input_error(series, str(exc)) from None
    emit_warnings(warnings + res.warnings, quiet)
    if json_out:
        d = res.to_dict()
        d["input"] = {"path": str(series), "columns": names, "rows": int(len(df))}
        print_json(with_schema("lyapunov-spectrum", d))  # another shape than plain lyapunov's
        return
    typer.echo(f"Lyapunov spectrum of ({', '.join(names)}), 1/time unit, {int(res.ci_level * 100)}% CI ({res.ci_method})")
    for name, lam, lo, hi in zip(range(1, len(names) + 1), res.exponents, res.ci_low, res.ci_high):
        typer.echo(f"  lambda_{name:<3d} {lam:12.5g}   [{lo:.5g}, {hi:.5g}]")
    typer.echo(f"  sum        {res.sum:12.5g}")
    typer.echo(f"neighbours {res.neighbours}, step {res.step} samples ({res.step_time:.4g}), Theiler window "
               f"{res.theiler} samples, n {res.n}, {res.n_reference_points} local maps")


@app.command("spectrum")
def spectrum_cmd(
    log: Path = typer.Argument(..., help="Log file (.bin, .log, .tlog)."),
    phase: str = typer.Option("all", "--phase", help="takeoff, hover, landing or all."),
    states: Optional[str] = typer.Option(None, "--states", help="Comma-separated states (default x,y,z,vx,vy,vz,roll,pitch,yaw,p,q,r)."),
    cable_density: Optional[float] = typer.Option(None, "--cable-density", help="Cable density in g/cm^3 for the model (default: the truth sidecar, else the preset's)."),
    preset: Optional[str] = typer.Option(None, "--preset", help="Model parameter preset (default f450-tethered)."),
    no_model: bool = typer.Option(False, "--no-model", help="Skip the closed-loop model spectrum (10-30 s per phase)."),
    boot: int = typer.Option(500, "--boot", min=0, max=10_000, help="Bootstrap resamples of the CI."),
    model_draws: int = typer.Option(40, "--model-draws", min=0, max=1000,
                                    help="Hover: model logs drawn to predict the measured spectrum (0: none; 1 is refused)."),
    seed: int = typer.Option(0, "--seed", min=0, max=2**32 - 1, help="Random seed."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    quiet: bool = quiet_option(),
) -> None:
    """Lyapunov spectrum of the flight in its logged state, per phase, beside the closed-loop model's."""
    import math

    from logcheck.errors import input_error
    from logcheck.spectrum_log import ALL_STATES, PHASE_CHOICES, log_spectrum

    if not log.is_file():
        raise input_error(log, "no such file")
    if phase == "all":
        phases = list(PHASE_CHOICES)
    elif phase in PHASE_CHOICES:
        phases = [phase]
    else:
        raise input_error(log, f"--phase: unknown phase {phase!r} (known: takeoff, hover, landing, all)")
    st = list(ALL_STATES) if states is None else [s.strip() for s in states.split(",")]
    if cable_density is not None and not (math.isfinite(cable_density) and 0 < cable_density <= 30):
        raise input_error(log, f"--cable-density must be in (0, 30] g/cm^3, got {cable_density:g}")
    res = log_spectrum(log, phases=phases, states=st, cable_density_g_cm3=cable_density, preset=preset,
                       model=not no_model, n_boot=boot, seed=seed, model_draws=model_draws)
    warns = list(res.warnings) + [f"{p.phase}: {w}" for p in res.phases for w in p.warnings]
    emit_warnings(warns, quiet)
    if json_out:
        print_json(with_schema("spectrum", res.to_dict()))
        return
    typer.echo(f"{log.name}: cable {res.density_g_cm3:g} g/cm^3 ({res.density_source}); exponents in 1/s, sorted")
    for p in res.phases:
        d = p.to_dict()
        typer.echo("")
        typer.echo(f"{p.phase}: {d['n_segments']} segment(s), {d['n_reference_points']} local maps; "
                   f"states {', '.join(p.states)}")
        model = d["model_closed_loop"] or []
        typer.echo(f"  {'#':>3}  {'measured':>10}  {'95% CI':>21}  {'closed-loop model':>17}")
        n = max(len(d["exponents"]), min(len(model), len(d["exponents"]) or len(model)))
        for i in range(n):
            meas = d["exponents"][i] if i < len(d["exponents"]) else None
            ci = (f"[{d['ci_low'][i]:8.3f}, {d['ci_high'][i]:8.3f}]" if meas is not None else "")
            mv = f"{model[i]:17.4f}" if i < len(model) else ""
            typer.echo(f"  {i + 1:>3}  {meas if meas is None else f'{meas:10.4f}'!s:>10}  {ci:>21}  {mv}")
        if p.sysid is not None:
            typer.echo(f"  VAR({p.sysid.order}) slowest pole: decay {p.sysid.slowest_decay_rate_1_s:.4f} 1/s, "
                       f"damping {p.sysid.slowest_damping:.3f}")
        ml = d.get("model_logged")
        if ml:
            k = ml["n_compared"]
            pairs = ", ".join(f"{e:.3f} vs {m:.3f}±{sd:.3f}" for e, m, sd in
                              zip(d["exponents"][:k], ml["draws_mean"][:k], ml["draws_sd"][:k]))
            typer.echo(f"  model as this log would show it ({ml['n_draws']} model logs of this length, "
                       f"disturbances: {ml['disturbances']}):")
            typer.echo(f"    leading {k}, measured vs predicted: {pairs}")
            typer.echo(f"    {'agrees' if ml['agrees'] else 'does NOT agree'} (every |z| < {ml['z_bound']:.2f}; "
                       f"z = {', '.join(f'{z:+.1f}' for z in ml['z'][:k])})")
        if len(model) > len(d["exponents"]) and d["exponents"]:
            typer.echo(f"  (the model's closed loop has {len(model)} states, the log {len(d['exponents'])}: "
                       "compare the leading exponents)")
