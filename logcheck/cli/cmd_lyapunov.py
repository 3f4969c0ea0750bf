"""``logcheck lyapunov SERIES.csv``: largest Lyapunov exponent of one exported series."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ._checks import MAX_SEED, bounded_float, check_input_file, check_output_file
from .app import app, emit_warnings, print_json, quiet_option, with_schema

#: refuse CSV files larger than this (bytes) instead of trying to load them
MAX_CSV_BYTES = 2 * 1024**3


def _load_series(path: Path, column: str, time_column: Optional[str], dt: Optional[float]):
    """Read the CSV and return (x, dt, input_info, warnings); raises LogcheckError on bad input."""
    import numpy as np
    import pandas as pd

    from logcheck.errors import input_error

    if (time_column is None) == (dt is None):
        raise input_error(path, "give exactly one of --time-column NAME or --dt SECONDS")
    if dt is not None and not (np.isfinite(dt) and dt > 0):
        raise input_error(path, f"--dt must be a positive number (got {dt})")
    if not path.is_file():
        raise input_error(path, "no such file")
    size = path.stat().st_size
    if size > MAX_CSV_BYTES:
        raise input_error(path, f"file is {size} bytes, larger than the {MAX_CSV_BYTES} byte limit")
    wanted = [column] + ([time_column] if time_column else [])
    try:
        header = pd.read_csv(path, nrows=0)
    except Exception as exc:  # pandas raises many types (ParserError, UnicodeDecodeError, EmptyDataError)
        raise input_error(path, f"cannot read as CSV ({type(exc).__name__}: {exc})") from None
    cols = [str(c) for c in header.columns]
    for name in wanted:
        if name not in cols:
            shown = ", ".join(repr(c) for c in cols[:20]) + (" ..." if len(cols) > 20 else "")
            raise input_error(path, f"no column {name!r} (columns: {shown})")
    try:
        df = pd.read_csv(path, usecols=wanted)
    except Exception as exc:
        raise input_error(path, f"cannot read as CSV ({type(exc).__name__}: {exc})") from None
    warnings: list[str] = []

    def numeric(name):
        v = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
        bad = int((~np.isfinite(v)).sum())
        if bad == v.size and v.size:
            raise input_error(path, f"column {name!r} has no numeric values")
        return v, bad

    x, bad_x = numeric(column)
    info = {"path": str(path), "column": column, "rows": int(x.size)}
    if time_column:
        t, bad_t = numeric(time_column)
        from logcheck.lyapunov import resample_uniform

        ok = np.isfinite(x) & np.isfinite(t)
        if (~ok).sum():
            warnings.append(f"{int((~ok).sum())} rows with a missing or non-numeric value dropped")
        if ok.sum() < 2:
            raise input_error(path, "fewer than 2 rows with numeric time and value")
        try:
            _, x, rs = resample_uniform(t[ok], x[ok])
        except ValueError as exc:
            raise input_error(path, str(exc)) from None
        warnings.extend(rs.pop("warnings"))
        dt = rs["dt"]
        info.update({"time_column": time_column, "resampling": rs})
    else:
        ok = np.isfinite(x)
        if (~ok).sum():
            # dropping rows of a uniformly sampled series would break the time base
            raise input_error(path, f"column {column!r} has {int((~ok).sum())} missing or non-numeric values; "
                              "give --time-column to resample, or clean the series")
        info.update({"dt_given": dt})
    return x, float(dt), info, warnings


def _plot(est, path: Path, title: str) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from logcheck._atomic import atomic_write_bytes

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    t = np.asarray(est.times)
    y = np.asarray(est.divergence)
    ax.plot(t, y, color="0.2", lw=1.2, label="mean ln divergence")
    if est.fit_start is not None and est.ok:
        a, b = est.fit_start, est.fit_end
        ax.axvspan(t[a], t[b], color="tab:blue", alpha=0.12, label="fit window")
        kk = np.arange(a, b + 1)
        icpt = float(np.mean(y[a : b + 1]) - est.lambda_per_sample * np.mean(kk))
        ax.plot(t[a : b + 1], icpt + est.lambda_per_sample * kk, color="tab:red", lw=2,
                label=f"slope {est.lambda_max:.4g} /unit time")
    ax.set_xlabel("time (units of the time column)")
    ax.set_ylabel("mean ln distance")
    ax.set_title(title[:120])
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fmt = path.suffix.lstrip(".").lower() or "png"
    if fmt not in {"png", "svg", "pdf"}:
        fmt = "png"
    fig.savefig(buf, format=fmt)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


@app.command("lyapunov")
def lyapunov_cmd(
    series: Path = typer.Argument(..., help="CSV file with a header row."),
    column: Optional[str] = typer.Option(None, "--column", "-c", help="Column holding the series."),
    columns: Optional[str] = typer.Option(None, "--columns", help="Comma-separated state columns for --spectrum (a,b,c)."),
    spectrum: bool = typer.Option(False, "--spectrum", help="Lyapunov spectrum of the multivariate state in --columns (local linear maps + QR; no embedding)."),
    time_column: Optional[str] = typer.Option(None, "--time-column", "-t", help="Time column (resampled onto a uniform grid at its median rate)."),
    dt: Optional[float] = typer.Option(None, "--dt", help="Sampling interval (use 1 for per-sample exponents).",
                                     callback=bounded_float("--dt", 1e-12, 1e12)),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the divergence curve with its fit window (PNG/SVG/PDF)."),
    lag: Optional[int] = typer.Option(None, "--lag", min=1, max=100_000, help="Delay in samples (default: first AMI minimum)."),
    m: Optional[int] = typer.Option(None, "--m", min=1, max=50, help="Embedding dimension (default: Cao)."),
    theiler: Optional[int] = typer.Option(None, "--theiler", min=0, max=10_000_000, help="Theiler window in samples (default: mean period)."),
    fit_start: Optional[float] = typer.Option(None, "--fit-start", help="Fit window start (time units; with --fit-end).",
                                            callback=bounded_float("--fit-start", 0.0, 1e12)),
    fit_end: Optional[float] = typer.Option(None, "--fit-end", help="Fit window end (time units).",
                                          callback=bounded_float("--fit-end", 0.0, 1e12, low_open=True)),
    surrogates: int = typer.Option(19, "--surrogates", min=0, max=999, help="IAAFT surrogates for the noise test."),
    boot: int = typer.Option(200, "--boot", min=0, max=10_000, help="Block-bootstrap replicates."),
    seed: int = typer.Option(0, "--seed", min=0, max=MAX_SEED, help="Random seed."),
    curves: bool = typer.Option(False, "--curves", help="Include the divergence curve in the JSON."),
    wolf: bool = typer.Option(False, "--wolf", help="Also Wolf's fixed-evolution-time estimate (median of 9 "
                              "settings) at the same lag, m, Theiler window and noise treatment, with its own "
                              "surrogate test (--surrogates of them)."),
    quiet: bool = quiet_option(),
) -> None:
    """Largest Lyapunov exponent (Rosenstein) with bootstrap CI and surrogate test; --spectrum: the whole spectrum of a state."""
    from logcheck.errors import input_error
    from logcheck.lyapunov import estimate_lle

    if spectrum or columns is not None:
        from .cmd_spectrum import csv_spectrum

        csv_spectrum(series, columns, column, time_column, dt, spectrum, json_out, boot, seed, quiet)
        return
    if column is None:
        raise input_error(series, "give --column NAME (or --columns a,b,c --spectrum)")

    if (fit_start is None) != (fit_end is None):
        raise input_error(series, "give both --fit-start and --fit-end, or neither")
    if fit_start is not None and not fit_start < fit_end:
        raise input_error(series, f"--fit-start {fit_start:g} must be below --fit-end {fit_end:g}")
    check_input_file(series, "CSV file")
    if plot is not None and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise input_error(plot, "--plot needs a .png, .svg or .pdf file name")
    check_output_file(plot, option="--plot")
    x, dt_v, info, warns = _load_series(series, column, time_column, dt)
    fit_range = (fit_start, fit_end) if fit_start is not None else None
    try:
        est = estimate_lle(x, dt_v, lag=lag, m=m, theiler=theiler, fit_range=fit_range,
                           n_surrogates=surrogates, n_boot=boot, seed=seed)
    except ValueError as exc:
        raise input_error(series, str(exc)) from None
    # a refusal (too short, constant, no linear region, ...) is a result, printed with its reason
    # (lambda_max null in the JSON) and exit 0; exit 2 is for bad input only (file, column, options)
    emit_warnings(warns + list(est.warnings), quiet=quiet)
    w_est = None
    if wolf:
        from logcheck.lyapunov.wolf import wolf_estimate

        w_est = wolf_estimate(x, dt_v, est=est, n_surrogates=surrogates, seed=seed)
    if plot is not None:
        _plot(est, plot, f"{series.name}: {column}")
    if json_out:
        d = est.to_dict(curves=curves)
        d["input"] = info
        if w_est is not None:
            d["wolf"] = w_est.to_dict()
        print_json(with_schema("lyapunov", d))
        return
    if not est.ok:
        typer.echo(f"no estimate: {est.reason}")
    else:
        typer.echo(f"lambda_max   {est.lambda_max:.6g} per time unit  (interval {est.ci_low:.4g} .. {est.ci_high:.4g}, bootstrap stderr {est.stderr:.3g})")
        typer.echo(f"per sample   {est.lambda_per_sample:.6g}")
        sig = "significant" if est.surrogate_significant else "NOT significant"
        if est.surrogate_significant is not None:
            typer.echo(f"surrogates   p = {est.surrogate_p:.3g} ({sig} at 0.05, {len(est.surrogate_lambdas)} IAAFT)")
        typer.echo(f"fit window   {est.fit_range[0]:.4g} .. {est.fit_range[1]:.4g} time units, R^2 {est.r_squared:.4f}")
    typer.echo(f"embedding    lag {est.lag}, m {est.embedding_dimension}, Theiler window {est.theiler_window} samples; n {est.n}, dt {dt_v:.6g}")
    if w_est is not None:
        if w_est.ok:
            typer.echo(f"wolf         {w_est.lambda_max:.6g} per time unit  (interval {w_est.ci_low:.4g} .. "
                       f"{w_est.ci_high:.4g}, median of {len(w_est.run_exponents)} settings)")
            if w_est.surrogate_significant is not None:
                sig = "significant" if w_est.surrogate_significant else "NOT significant"
                typer.echo(f"wolf test    p = {w_est.surrogate_p:.3g} ({sig} at 0.05, {len(w_est.surrogate_lambdas)} IAAFT, "
                           "the data below its surrogates)")
        else:
            typer.echo(f"wolf         no estimate: {w_est.reason}")
