"""JSON output that is strict (no NaN/Infinity) and understands numpy and pandas scalars."""

from __future__ import annotations

import json
import math
from pathlib import Path


def to_jsonable(obj):
    """Recursively convert ``obj`` into plain JSON types; NaN and +-inf become ``None``."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "to_dict") and not isinstance(obj, type):
        try:
            return to_jsonable(obj.to_dict())
        except TypeError:
            pass
    # numpy scalars and arrays, without importing numpy here
    if hasattr(obj, "tolist"):
        return to_jsonable(obj.tolist())
    if hasattr(obj, "item"):
        return to_jsonable(obj.item())
    if hasattr(obj, "isoformat"):
        return obj.isoformat()
    return str(obj)


def dumps(obj, indent: int | None = 2) -> str:
    """Serialise ``obj`` to strict JSON text."""
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False, ensure_ascii=False)
