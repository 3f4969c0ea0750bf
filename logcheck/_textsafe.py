"""Making untrusted strings (from logs, file names) safe to print and to put in CSV cells.

Light module (no third-party imports): the CLI and the report writers share it.

``escape_control(text) -> str``
    Every control character (C0 ``\\x00``-``\\x1f``, DEL ``\\x7f``, C1
    ``\\x80``-``\\x9f``) and every bidirectional override (U+202A-U+202E,
    U+2066-U+2069) is written as a visible escape (``\\x1b``, ``\\u202e``), so
    a log whose text carries ``ESC ] 0 ; ... BEL`` cannot retitle the terminal
    and no ANSI sequence is obeyed.  A backslash is kept as is; printable text
    (any script) is unchanged.
``guard_formula(text) -> str``
    A cell that a spreadsheet would read as a formula (it starts with ``=``,
    ``+``, ``-`` or ``@`` and is not a number) is prefixed with ``'``.
``safe_cell(text) -> str``
    Both: what goes into a CSV cell written from log data.
"""

from __future__ import annotations

import re

__all__ = ["escape_control", "guard_formula", "safe_cell", "brief", "FORMULA_STARTS"]

#: First characters that make a spreadsheet evaluate a cell.
FORMULA_STARTS = ("=", "+", "-", "@")

_UNSAFE = re.compile("[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


def _esc(m: re.Match) -> str:
    c = ord(m.group(0))
    return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"


def escape_control(text) -> str:
    """``text`` (made a ``str``) with control and bidi-override characters shown as escapes."""
    s = text if isinstance(text, str) else str(text)
    return _UNSAFE.sub(_esc, s)


def guard_formula(text: str) -> str:
    """``text`` with a leading ``'`` when a spreadsheet would take it for a formula."""
    if text[:1] in FORMULA_STARTS:
        try:
            float(text)
        except ValueError:
            return "'" + text
    return text


def safe_cell(text) -> str:
    """A CSV cell from untrusted text: control characters escaped, formulas guarded."""
    return guard_formula(escape_control(text))


def brief(values, k: int = 6, fmt: str = ".3g") -> str:
    """At most ``k`` numbers of ``values`` for a repr (``None`` / NaN as ``nan``), with how many more."""
    try:
        vals = list(values)
    except TypeError:
        return repr(values)
    out = []
    for v in vals[:k]:
        try:
            out.append(format(float(v), fmt))
        except (TypeError, ValueError):
            out.append("nan")
    more = f", ... ({len(vals)} in all)" if len(vals) > k else ""
    return "[" + ", ".join(out) + more + "]"
