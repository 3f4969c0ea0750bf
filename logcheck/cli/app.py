"""The Typer application object shared by every command module.

Command modules (``logcheck/cli/cmd_*.py``) import :data:`app` and register
their command on it.  They must not import numpy, pandas, scipy or
matplotlib at module level: the CLI's start-up path stays light, and the
library does the work inside the command function.

Shared vocabulary: every command spells a concept the same way, and the
option factories below keep it so.

========================  =============================================
concept                   spelling
========================  =============================================
output file/directory     ``-o/--output``
bootstrap resamples       ``--boot``
worker processes          ``-j/--jobs`` (0 = all cores, :func:`resolve_jobs`)
terse run                 ``-q/--quiet`` (:data:`QUIET_HELP`)
machine-readable result   ``--json``; every JSON object carries ``schema``
                          (:func:`with_schema`)
random seed               ``--seed``
========================  =============================================
"""

from __future__ import annotations

import typer

app = typer.Typer(
    name="logcheck",
    help="Stability analysis of ArduPilot multicopter flight logs (Tang et al. 2024 method).",
    add_completion=True,  # --install-completion / --show-completion (Typer's, via shellingham: light)
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain Click help: Typer's rich help formatter alone costs ~0.2 s of imports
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


#: what ``-q/--quiet`` hides, the same for every command: the progress display,
#: warnings and the "wrote ..." summary; the result a command exists to print
#: (a table, a JSON object) and errors are still printed.
QUIET_HELP = "No progress display, warnings or summary lines (results, --json output and errors still print)."

#: the epilog of every command's help (``--debug`` is taken off the command line before parsing)
DEBUG_EPILOG = "Add --debug anywhere on the command line to see the traceback of an error."


def quiet_option():
    """The ``-q/--quiet`` option of every command."""
    return typer.Option(False, "--quiet", "-q", help=QUIET_HELP)


def jobs_option(default: int = 0, what: str = "Worker processes"):
    """The ``-j/--jobs`` option: 0 means all cores (see :func:`resolve_jobs`)."""
    shown = "all cores" if default == 0 else str(default)
    return typer.Option(default, "--jobs", "-j", min=0, max=64, show_default=False,
                        help=f"{what} (0 = all cores; default {shown}; results do not depend on it).")


def resolve_jobs(jobs: int | None) -> int:
    """``--jobs`` as a worker count: 0 (or None) is every core of this machine."""
    if not jobs:
        import os

        return os.cpu_count() or 1
    return int(jobs)


def with_schema(command: str, obj: dict, version: int = 1) -> dict:
    """``obj`` with a leading ``"schema": "logcheck.<command>/<version>"`` key (an existing one is kept)."""
    if "schema" in obj:
        return obj
    return {"schema": f"logcheck.{command}/{version}", **obj}


def pick_alias(new, old, new_name: str, old_name: str):
    """The value of an option that also has a hidden old spelling; both given and different is a usage error."""
    if old is None:
        return new
    if new is not None and new != old:
        raise typer.BadParameter(f"{old_name} is the old spelling of {new_name}: give one of them",
                                 param_hint=f"'{new_name}'")
    return old


def _show_version(value: bool) -> None:
    if value:
        from logcheck import __version__

        typer.echo(f"logcheck {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", is_eager=True, callback=_show_version,
                                 help="Print 'logcheck <version>' and exit."),
    debug: bool = typer.Option(False, "--debug", help="Show the traceback of an error (also accepted after the command)."),
) -> None:
    """Stability analysis of ArduPilot multicopter flight logs.

    Add --debug anywhere to see a traceback on errors; 'logcheck version'
    lists the versions of the libraries used too.
    """


class ProgressDisplay:
    """Rich progress bars on stderr, one per stage; does nothing when disabled.

    Use as a context manager and call ``update(stage, done, total, detail="")``.
    ``labels`` maps stage keys to the text shown; ``detail`` (escaped, it may come
    from a file name) is shown after the bar.
    """

    def __init__(self, enabled: bool, labels: dict[str, str] | None = None, transient: bool = False):
        self.enabled = enabled
        self._labels = labels or {}
        self._transient = transient
        self._p = None
        self._tasks: dict[str, int] = {}

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._p = Progress(TextColumn("{task.fields[label]:<22}"), BarColumn(), MofNCompleteColumn(),
                               TimeElapsedColumn(), TextColumn("{task.description}"),
                               console=Console(stderr=True), transient=self._transient)
            self._p.start()
        return self

    def update(self, stage: str, done: int, total: int, detail: str = "") -> None:
        if self._p is None:
            return
        from rich.markup import escape

        total = max(int(total), 1)
        if stage not in self._tasks:
            self._tasks[stage] = self._p.add_task("", total=total, label=self._labels.get(stage, stage))
        self._p.update(self._tasks[stage], completed=done, total=total, description=escape(str(detail)[:40]))

    def __exit__(self, *exc):
        if self._p is not None:
            self._p.stop()
        return False
