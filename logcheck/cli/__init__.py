"""Command-line entry point: ``logcheck COMMAND ...``.

Exit codes: 0 success, 2 bad input or usage (one line on stderr naming the
file and the problem), 1 internal error (one line; ``--debug`` anywhere on
the command line shows the traceback).
"""

from __future__ import annotations

import os
import sys

from .app import app


def _register() -> None:
    """Import the command modules (one per command; each registers itself on ``app``)."""
    from . import (cmd_analyze, cmd_compare, cmd_export, cmd_info, cmd_lyapunov, cmd_model,  # noqa: F401
                   cmd_segment, cmd_simulate, cmd_spectrum, cmd_version)
    from .app import DEBUG_EPILOG

    for info in app.registered_commands:  # every command's help names --debug
        if not info.epilog:
            info.epilog = DEBUG_EPILOG


def _click_exception_types() -> tuple[tuple, tuple, tuple]:
    """(usage errors, other Click errors, aborts) of the Click that Typer uses (vendored or not) and of click."""
    mods = []
    try:
        from typer._click import exceptions as vendored  # Typer >= 0.20 vendors Click

        mods.append(vendored)
    except ImportError:  # pragma: no cover - older Typer
        pass
    # plain click only when something loaded it (or Typer is older and uses it): importing it costs start-up time
    if not mods or "click" in sys.modules:
        try:
            from click import exceptions as plain

            mods.append(plain)
        except ImportError:  # pragma: no cover
            pass
    aborts = [getattr(m, "Abort", None) for m in mods]
    try:
        from typer.exceptions import Abort as typer_abort

        aborts.append(typer_abort)
    except ImportError:  # pragma: no cover
        pass
    return (tuple(m.UsageError for m in mods), tuple(m.ClickException for m in mods),
            tuple(a for a in aborts if isinstance(a, type)))


def _usage_line(exc) -> str:
    """One line for a Click usage error: ``<command>: <problem> (see '<command> --help')``."""
    ctx = getattr(exc, "ctx", None)
    where = ctx.command_path if ctx is not None and ctx.command_path else "logcheck"
    msg = " ".join(str(exc.format_message()).split()) or "bad usage"
    cmd = where.split(" ", 1)[1] if " " in where else ""
    return f"{cmd + ': ' if cmd else ''}{msg} (see '{where} --help')"


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit code (also the console-script entry point).

    Every error is one line on stderr: usage errors (an unknown option, a
    bad number, a missing argument), bad input (:class:`LogcheckError`) and
    an output path the system refuses (an :class:`OSError` naming a file)
    exit 2; Ctrl-C ends the run, its worker processes included, with 130
    (outputs are atomic, so nothing is half-written); anything else is an
    internal error, 1.
    """
    from logcheck._parallel import cli_guards
    from logcheck.errors import LogcheckError

    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    args = [a for a in args if a != "--debug"]
    _register()
    usage_errors, click_errors, aborts = _click_exception_types()

    def show_traceback() -> None:
        if debug:
            import traceback

            traceback.print_exc()

    try:
        with cli_guards():
            rv = app(args=args, prog_name="logcheck", standalone_mode=False)
        code = rv if isinstance(rv, int) else 0
        if code == 130:  # Typer turns KeyboardInterrupt into Exit(130)
            print("logcheck: interrupted", file=sys.stderr)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except usage_errors as exc:
        show_traceback()
        if type(exc).__name__ == "NoArgsIsHelpError":  # its message is the help (plain Click leaves printing to us)
            try:
                print(exc.format_message())
            except BrokenPipeError:  # e.g. piped into head
                pass
        else:
            print(f"logcheck: error: {_usage_line(exc)}", file=sys.stderr)
        code = 2
    except click_errors as exc:  # e.g. a file option Click itself could not open
        show_traceback()
        print(f"logcheck: error: {' '.join(str(exc.format_message()).split())}", file=sys.stderr)
        code = 2
    except LogcheckError as exc:
        show_traceback()
        print(f"logcheck: error: {' '.join(str(exc).split())}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, *aborts):
        print("logcheck: interrupted", file=sys.stderr)
        code = 130
    except OSError as exc:
        show_traceback()
        if exc.filename is None:
            msg = " ".join(f"{type(exc).__name__}: {exc}".split())
            print(f"logcheck: internal error: {msg} (run with --debug for a traceback)", file=sys.stderr)
            code = 1
        else:
            # the system refused a path the user gave (or one derived from it)
            print(f"logcheck: error: {exc.filename}: {(exc.strerror or type(exc).__name__).lower()}", file=sys.stderr)
            code = 2
    except Exception as exc:  # internal error
        show_traceback()
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        print(f"logcheck: internal error: {msg} (run with --debug for a traceback)", file=sys.stderr)
        code = 1
    sys.stdout.flush()
    return code


def run() -> None:  # pragma: no cover - thin wrapper for ``python -m logcheck``
    code = main()
    if code == 130:
        # A Ctrl-C that interrupted an import can leave CPython's "unhandled KeyboardInterrupt" mark set
        # although it was handled here, and the interpreter would then end itself by SIGINT instead of
        # the documented 130; the run is over (children ended, outputs atomic), so leave directly.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(code)
