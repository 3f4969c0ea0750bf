"""The Typer application object shared by every command module.

Command modules (``logcheck/cli/cmd_*.py``) import :data:`app` and register
their command on it.  They must not import numpy, pandas, scipy or
matplotlib at module level: the CLI's start-up path stays light, and the
library does the work inside the command function.
"""

from __future__ import annotations

import typer

app = typer.Typer(
    name="logcheck",
    help="Stability analysis of ArduPilot multicopter flight logs (Tang et al. 2024 method).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def emit_warnings(warnings, quiet: bool = False) -> None:
    """Print warnings to stderr, one line each, prefixed ``logcheck: warning:``."""
    if quiet:
        return
    for w in warnings or ():
        typer.echo(f"logcheck: warning: {' '.join(str(w).split())}", err=True)


def print_json(obj) -> None:
    """Print ``obj`` as JSON (NaN and infinities become null)."""
    from logcheck._jsonutil import dumps

    typer.echo(dumps(obj))


@app.callback()
def _root() -> None:
    """Stability analysis of ArduPilot multicopter flight logs.

    Add --debug anywhere to see a traceback on errors.
    """
