"""The JSON-object dataclass base of :mod:`logcheck.compare.result`: field order is key order.

A field with ``metadata={"omit_if_none": True}`` (:func:`absent`) is left out of the JSON when it is
None; one with ``metadata={"json": False}`` is never part of it; ``_nested`` names the fields that
hold records (a record class, ``("list", spec)`` or ``("dict", spec)``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import field
from typing import Any, ClassVar

from ..errors import LogcheckError


def absent(**kw):
    """A field that the JSON leaves out when it is None (it does not apply to this object)."""
    return field(default=None, metadata={"omit_if_none": True}, **kw)


def _convert(spec, value, how: str):
    """``value`` loaded (``how="from_dict"``) or dumped (``"to_dict"``) along ``spec``.

    ``spec`` is a record class, ``("list", spec)``, ``("dict", spec)`` or None (a plain value).
    """
    if spec is None or value is None:
        return value
    if isinstance(spec, tuple):
        kind, inner = spec
        if kind == "list":
            return [_convert(inner, v, how) for v in value]
        return {k: _convert(inner, v, how) for k, v in value.items()}
    return value.to_dict() if how == "to_dict" else spec.from_dict(value)


class Record:
    """A dataclass that is one JSON object: fields in key order, ``_nested`` naming the fields that hold records."""

    _nested: ClassVar[dict[str, Any]] = {}

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (free-form leaves are the object's own dicts, not copies)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.metadata.get("json") is False or (v is None and f.metadata.get("omit_if_none")):
                continue
            out[f.name] = _convert(self._nested.get(f.name), v, "to_dict")
        return out

    @classmethod
    def from_dict(cls, d: dict):
        """The typed object of a loaded JSON object; ``LogcheckError`` when a key is missing or unknown."""
        name = cls.__name__
        if not isinstance(d, dict):
            raise LogcheckError(f"comparison.json: a {name} must be an object, not {type(d).__name__}")
        fields = [f for f in dataclasses.fields(cls) if f.metadata.get("json") is not False]
        known = {f.name for f in fields}
        extra = [k for k in d if k not in known]
        if extra:
            raise LogcheckError(f"comparison.json: unknown key {str(extra[0])[:80]!r} in a {name} "
                                "(written by another logcheck version?)")
        missing = [f.name for f in fields if f.name not in d
                   and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        if missing:
            raise LogcheckError(f"comparison.json: a {name} lacks {missing[0]!r}")
        return cls(**{k: _convert(cls._nested.get(k), v, "from_dict") for k, v in d.items()})
