"""Checks the commands run on their options and paths before any work.

Each raises :class:`~logcheck.errors.LogcheckError` (exit 2, one line naming
the option or file) or, for option callbacks, a Click usage error (also one
line, exit 2).  Light: no numpy here.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path
from typing import Callable, Optional

from logcheck._atomic import preflight_output_dir, preflight_output_file
from logcheck.errors import input_error

__all__ = ["MAX_SEED", "bounded_float", "check_input_file", "check_output_dir", "check_output_file",
           "segment_set_options", "split_assignment"]

#: Largest accepted ``--seed`` (numpy seeds are non-negative; 2**63 - 1 keeps them in int64).
MAX_SEED = 2**63 - 1


def check_input_file(path: Optional[Path], what: str = "file") -> None:
    """Refuse a missing input, a directory and anything that is not a regular file (FIFO, device, socket)."""
    if path is None:
        return
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise input_error(path, "no such file") from None
    except NotADirectoryError:
        raise input_error(path, "no such file (a part of the path is not a directory)") from None
    except PermissionError:
        raise input_error(path, "permission denied") from None
    except OSError as exc:
        raise input_error(path, f"cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise input_error(path, f"is a directory, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise input_error(path, f"is not a regular file (a device, pipe or socket), not a {what}")
    if not os.access(path, os.R_OK):
        raise input_error(path, "permission denied")


def check_output_dir(path: Path, force: bool, option: str | None = None) -> Path:
    """:func:`logcheck._atomic.preflight_output_dir` (run it before the work, not after)."""
    return preflight_output_dir(path, force=force, option=option)


def check_output_file(path: Optional[Path], force: bool = True, option: str | None = None) -> None:
    """:func:`logcheck._atomic.preflight_output_file`; ``force=False`` refuses an existing file."""
    if path is not None:
        preflight_output_file(path, force=force, option=option)


def bounded_float(option: str, low: float, high: float, *, low_open: bool = False, unit: str = "") -> Callable:
    """A Typer ``callback`` refusing NaN, infinities and values outside ``[low, high]`` (``(low, high]``).

    Works for single values, lists (repeatable options) and None (not given).
    """

    def check(value):
        if value is None:
            return value
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            ok = math.isfinite(v) and (v > low if low_open else v >= low) and v <= high
            if not ok:
                import typer

                lo = "(" if low_open else "["
                raise typer.BadParameter(f"{v:g} is outside {lo}{low:g}, {high:g}]{' ' + unit if unit else ''}",
                                         param_hint=f"'{option}'")
        return value

    return check


#: Longest ``KEY=VALUE`` option value accepted.
MAX_ASSIGNMENT_CHARS = 500


def split_assignment(text: str, option: str, shape: str = "KEY=VALUE") -> tuple[str, str]:
    """``KEY=VALUE`` (an option's value such as ``--set``, ``--group``) as ``(key, value)``, both stripped.

    The one parser of the CLI's assignments; a one-line error naming the option when
    there is no ``=``, no key or more than :data:`MAX_ASSIGNMENT_CHARS` characters.
    """
    from logcheck.errors import ParameterError

    if "=" not in text or len(text) > MAX_ASSIGNMENT_CHARS:
        raise ParameterError(f"{option} {text[:60]!r}: expected {shape}")
    key, value = (part.strip() for part in text.split("=", 1))
    if not key:
        raise ParameterError(f"{option} {text[:60]!r}: expected {shape} (the part before '=' is empty)")
    return key, value


def segment_set_options(items) -> dict[str, str]:
    """``--set key=value`` items of ``segment`` / ``analyze`` as a dict of segmentation parameters.

    Keys may be written with ``-`` or ``_`` and with a ``segment.`` prefix; the values
    are checked by :meth:`logcheck.phases.SegmentParams.from_dict`.
    """
    out: dict[str, str] = {}
    for item in items or ():
        k, v = split_assignment(item, "--set", "key=value")
        k = k.replace("-", "_")
        out[k[len("segment."):] if k.startswith("segment.") else k] = v
    return out
