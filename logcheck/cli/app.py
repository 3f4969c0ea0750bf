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


@app.callback()
def _root() -> None:
    """Stability analysis of ArduPilot multicopter flight logs.

    Add --debug anywhere to see a traceback on errors.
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
