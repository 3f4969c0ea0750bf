"""Command-line entry point: ``logcheck COMMAND ...``.

Exit codes: 0 success, 2 bad input or usage (one line on stderr naming the
file and the problem), 1 internal error (one line; ``--debug`` anywhere on
the command line shows the traceback).
"""

from __future__ import annotations

import importlib
import sys

from .app import app

# One module per command; each registers itself on ``app`` when imported.
_COMMAND_MODULES = (
    "cmd_analyze",
    "cmd_compare",
    "cmd_export",
    "cmd_info",
    "cmd_lyapunov",
    "cmd_model",
    "cmd_segment",
    "cmd_simulate",
    "cmd_version",
)


def _register() -> None:
    for name in _COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}")


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit code (also the console-script entry point)."""
    from logcheck.errors import LogcheckError

    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    args = [a for a in args if a != "--debug"]
    _register()
    try:
        # Standalone mode: Typer prints usage errors itself and exits 2.
        app(args=args, prog_name="logcheck")
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except LogcheckError as exc:
        if debug:
            import traceback

            traceback.print_exc()
        print(f"logcheck: error: {' '.join(str(exc).split())}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print("logcheck: interrupted", file=sys.stderr)
        code = 130
    except Exception as exc:  # internal error
        if debug:
            import traceback

            traceback.print_exc()
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        print(f"logcheck: internal error: {msg} (run with --debug for a traceback)", file=sys.stderr)
        code = 1
    sys.stdout.flush()
    return code


def run() -> None:  # pragma: no cover - thin wrapper for ``python -m logcheck``
    sys.exit(main())
