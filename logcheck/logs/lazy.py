"""The read-only mapping behind ``RawLog.tables`` of the readers that decode columns on first use.

Both binary readers (:mod:`logcheck.logs.dataflash_bin`, :mod:`logcheck.logs.tlog_tables`) keep,
per message type, where its records are and build a type's table object the first time it is
asked for; this base class holds that cache and the mapping protocol, so the readers only say
which types exist (``_kinds``) and how a table is made (``_make_table``).
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["LazyTables"]


class LazyTables(Mapping):
    """Mapping of message-type name -> table, each table made once, on first access.

    Subclasses set ``self._kinds`` (a mapping whose keys are the type names, in the order the
    tables should be listed) and implement ``_make_table(name)``.
    """

    _kinds: Mapping

    def __init__(self) -> None:
        self._tables: dict = {}

    def _make_table(self, name: str):
        raise NotImplementedError

    def __getitem__(self, name: str):
        got = self._tables.get(name)
        if got is None:
            if name not in self._kinds:
                raise KeyError(name)
            got = self._tables[name] = self._make_table(name)
        return got

    def __iter__(self):
        return iter(self._kinds)

    def __len__(self) -> int:
        return len(self._kinds)

    def __contains__(self, name) -> bool:
        return name in self._kinds
