"""``logcheck simulate``: fly the tethered model under an ArduCopter-like controller and write a real log."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ._checks import check_input_file, check_output_file
from .app import app, emit_warnings, print_json, quiet_option


@app.command("simulate")
def simulate_cmd(
    density: float = typer.Option(..., "--density", help="Cable material density, g/cm^3 (e.g. 0.92, 1.38, 1.84)."),
    output: Path = typer.Option(..., "-o", "--output", help="Log to write: FILE.bin (DataFlash) or FILE.tlog (MAVLink)."),
    preset: Optional[str] = typer.Option(None, "--preset", help="Model parameter preset (default f450-tethered)."),
    params: Optional[Path] = typer.Option(None, "--params", help="Model parameter TOML file (instead of --preset)."),
    mission: Optional[Path] = typer.Option(None, "--mission", help="Mission TOML (default: the built-in 'hover')."),
    mission_name: Optional[str] = typer.Option(None, "--builtin-mission", help="A built-in mission by name (hover, sample, multi_altitude)."),
    seed: int = typer.Option(0, "--seed", help="Seed for sensor noise and gusts (same seed, same bytes)."),
    variant: str = typer.Option("consistent", "--variant", help="Dynamics variant: consistent or paper."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary (paths, phases) instead of text."),
    quiet: bool = quiet_option(),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing output file (it may be a real flight log)."),
) -> None:
    """Simulate a tethered flight and write FILE.bin|FILE.tlog plus FILE.truth.json (true phase boundaries).

    The same arguments always give byte-identical files.  An existing
    FILE is never overwritten without --force (it may be a real flight log);
    the truth sidecar, logcheck's own file, is replaced.
    """
    from logcheck.errors import ParameterError
    from logcheck.model.params import load_params
    from logcheck.sim.mission import load_mission
    from logcheck.sim.render import log_format_for, write_simulation
    from logcheck.sim.run import simulate

    log_format_for(output)  # refuse a bad suffix before simulating
    check_output_file(output, force=force, option="-o")
    for f in (params, mission):
        check_input_file(f, "TOML file")
    if mission is not None and mission_name is not None:
        raise ParameterError("--mission/--builtin-mission: give one or the other")
    if variant not in ("consistent", "paper"):
        raise ParameterError(f"--variant: unknown model variant {variant!r} (known: consistent, paper)")
    p = load_params(preset=preset, path=params)
    m = load_mission(path=mission, name=mission_name)
    res = simulate(p, m, density_g_cm3=density, seed=seed, variant=variant)
    log_path, truth_path = write_simulation(res, output)
    emit_warnings(list(p.warnings) + list(res.info["warnings"]), quiet=quiet or as_json)
    if as_json:
        print_json({"schema": "logcheck.simulate/1", "log": str(log_path), "truth": str(truth_path), "seed": seed, "density_g_cm3": density,
                    "flights": res.truth["flights"]})
        return
    if quiet:
        return
    typer.echo(f"wrote {log_path} ({log_path.stat().st_size} bytes) and {truth_path}")
    for f in res.truth["flights"]:
        parts = ", ".join(f"{ph['phase']} {ph['start_s']:.2f}-{ph['end_s']:.2f} s" for ph in f["phases"])
        typer.echo(f"flight {f['index']}: {parts}")


def samples_main(argv=None) -> int:
    """Maintainer entry point: ``python -m logcheck.cli.cmd_simulate --regenerate-samples [DIR] | --excursions``."""
    import argparse

    from logcheck.sim.samples import excursion_study, regenerate_samples

    ap = argparse.ArgumentParser(prog="python -m logcheck.cli.cmd_simulate")
    ap.add_argument("--regenerate-samples", nargs="?", const="sample_logs", metavar="DIR",
                    help="rewrite the sample logs (default directory: sample_logs)")
    ap.add_argument("--excursions", action="store_true",
                    help="print the density study of docs/simulator.md (horizontal excursions per phase)")
    args = ap.parse_args(argv)
    if args.excursions:
        st = excursion_study()
        keys = list(next(iter(st["summary"].values())))
        print(f"mission {st['mission']}, preset {st['params']}, seeds {st['seeds']}")
        print("density  " + "  ".join(f"{k:>22s}" for k in keys))
        for d, row in st["summary"].items():
            print(f"{d:7.2f}  " + "  ".join(f"{m:12.4f} +- {s:7.4f}" for m, s in row.values()))
        print("paired difference against the first density (mean, sd, fraction of seeds > 0):")
        for d, row in st["paired"].items():
            print(f"{d:7.2f}  " + "  ".join(f"{m:+9.4f} {s:6.4f} {f:4.2f}" for m, s, f in row.values()))
        return 0
    if args.regenerate_samples:
        for p in regenerate_samples(args.regenerate_samples):
            print(f"{p} ({p.stat().st_size} bytes)")
        return 0
    ap.print_help()
    return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(samples_main())
