"""The read-only mappings behind ``RawLog.tables`` of the readers that decode on first use.

Both binary readers (:mod:`logcheck.logs.dataflash_bin`, :mod:`logcheck.logs.tlog_tables`) keep,
per message type, where its records are, and make a type's table, and a table's column, the
first time it is asked for.  :class:`LazyMapping` holds that cache and the mapping protocol, so
the readers only say which keys exist and how a value is made (``_load``).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping

__all__ = ["LazyMapping"]


class LazyMapping(Mapping):
    """Mapping whose values are made once, on first access, by ``_load(key)``.

    Parameters
    ----------
    keys : iterable
        The keys in the order they are listed (kept; it may grow, e.g. a dict filled later).
    known : collection, optional
        What ``in`` tests against (default: ``keys``; give a set when ``keys`` is a long list).
    """

    def __init__(self, keys: Iterable, known: Collection | None = None) -> None:
        self._keys = keys
        self._known = keys if known is None else known
        self._got: dict = {}

    def _load(self, key):
        raise NotImplementedError

    def __getitem__(self, key):
        got = self._got.get(key)
        if got is None:
            if key not in self._known:
                raise KeyError(key)
            got = self._got[key] = self._load(key)
        return got

    def __iter__(self):
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __contains__(self, key) -> bool:
        return key in self._known
