"""Small builders of the pandas tables a :class:`~logcheck.flight.Flight` holds.

The tidy layer works on the readers' plain numpy columns and only turns them
into DataFrames at the end; this module is that last step.  It indexes every
table by ``time_s``, makes empty tables with the right columns, picks a column
out of a :class:`~logcheck.logs.RawLog` when it is there, and serves
``Flight.messages`` as a mapping that builds each message type's frame the
first time it is asked for.  pandas is imported on first use only.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from . import RawLog
from .lazy import LazyMapping


def _pd():
    import pandas as pd

    return pd


def _frame(columns: dict[str, np.ndarray], index: np.ndarray):
    """A table indexed by ``time_s`` that holds the given arrays themselves, not copies of them.

    The tidy steps make fresh arrays for every table and never touch them
    afterwards, so the frame can take them over: copying them into one block
    held the arrays and their copy at once (about a tenth of the file size on
    a 119 MB log).
    """
    pd = _pd()
    idx = pd.Index(np.asarray(index, dtype=np.float64), name="time_s", copy=False)
    return pd.DataFrame({k: np.asarray(v) for k, v in columns.items()}, index=idx, copy=False)


def _empty(columns: list[str]):
    return _frame({c: np.zeros(0) for c in columns}, np.zeros(0))


def _col(raw: RawLog, name: str, col: str) -> np.ndarray | None:
    t = raw.tables.get(name)
    if t is None or col not in t or len(t[col]) == 0:
        return None
    return t[col]


def _message_frame(table: dict[str, np.ndarray]):
    pd = _pd()
    cols = {}
    for c, v in table.items():
        if c == "time_s":
            continue
        v = np.asarray(v)
        if v.ndim > 1:
            obj = np.empty(len(v), dtype=object)
            obj[:] = list(v)
            v = obj
        cols[c] = v
    return pd.DataFrame(cols, index=pd.Index(np.asarray(table["time_s"], np.float64), name="time_s"))


class _MessageFrames(LazyMapping):
    """``Flight.messages``: the raw table of each message type as a DataFrame, built on first access."""

    def __init__(self, tables):
        self._tables = tables
        super().__init__(tables)

    def _load(self, name: str):
        return _message_frame(self._tables[name])


def _messages_frames(raw: RawLog) -> Mapping:
    return _MessageFrames(raw.tables)


def _table(series, columns: list[str]):
    """The frame of a ``(t, *values, label)`` tuple with ``columns`` as names, or an empty one for None.

    Parameters
    ----------
    series : tuple or None
        Times first, then one array per name in ``columns``, then the source label.
    columns : list of str
        Column names, in the order of the value arrays.

    Returns
    -------
    pandas.DataFrame
    """
    if not series:
        return _empty(columns)
    return _frame(dict(zip(columns, series[1:-1])), series[0])
