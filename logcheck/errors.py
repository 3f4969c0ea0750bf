"""Error types shared by the library and the CLI.

``LogcheckError`` and its subclasses mean *bad input or usage*: the CLI prints
their message as one line and exits with status 2.  Anything else that escapes
is an internal error (status 1; ``--debug`` shows the traceback).
"""

from __future__ import annotations

import os


class LogcheckError(Exception):
    """Bad input or usage.  The message is one line and names the culprit."""


class LogFormatError(LogcheckError):
    """A file is not a log logcheck can read, or nothing could be recovered."""


class ParameterError(LogcheckError):
    """A parameter, preset, mission or TOML key is unknown or non-physical."""


def input_error(path: str | os.PathLike, problem: str, cls: type[LogcheckError] = LogcheckError) -> LogcheckError:
    """Build an error whose message is ``<path>: <problem>`` on one line."""
    text = f"{os.fspath(path)}: {problem}"
    return cls(" ".join(text.split()))
