"""Reading TOML files (parameters, missions, overrides, cables) with one-line errors.

Python 3.11+ has :mod:`tomllib`; on 3.10 the ``tomli`` backport (a declared
dependency there) provides the same API.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import LogcheckError, ParameterError


def toml_module():
    """The ``tomllib`` module (or ``tomli`` on Python 3.10)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    return tomllib


def read_toml(path: str | os.PathLike, label: str | None = None,
              error: type[LogcheckError] = ParameterError) -> dict:
    """Parse the TOML file ``path``; problems raise ``error("<label>: <problem>")``.

    ``label`` defaults to the path.  Missing files, directories, undecodable
    bytes and syntax errors each get a one-line message.
    """
    toml = toml_module()
    p = Path(path)
    where = label if label is not None else os.fspath(p)

    def fail(problem: str) -> LogcheckError:
        return error(" ".join(f"{where}: {problem}".split()))

    try:
        with open(p, "rb") as fh:
            return toml.load(fh)
    except FileNotFoundError:
        raise fail("no such file") from None
    except IsADirectoryError:
        raise fail("is a directory, not a TOML file") from None
    except UnicodeDecodeError:
        raise fail("not a UTF-8 text file") from None
    except toml.TOMLDecodeError as exc:
        raise fail(f"invalid TOML ({exc})") from None
    except OSError as exc:
        raise fail(f"cannot read ({exc.strerror or exc})") from None
