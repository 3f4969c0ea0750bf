"""Cache entries of the comparison's cross-log work: the shared estimator choice and each group's pooled cells.

A cached ``compare`` re-run used to repeat two things the per-log cache does
not cover: reading every log again to choose the shared estimator parameters
(:func:`logcheck.stability.shared_estimator_config`), and pooling each cable
group's segments with surrogate tests (:func:`logcheck.compare.core._group_pooled`),
about 90 % of a cached run.  Both are deterministic functions of the logs'
bytes, the options that enter them and the code, so they are stored in the
same :class:`~logcheck.cache.ResultCache` under keys made of exactly those:

* shared choice: the SHA-256 of every log (in order), the channel
  preprocessing, the segmentation parameters, the reference-point floor;
* one group's pooled cells: the shared choice's key, the group's label and
  its logs' SHA-256 (in order), the bootstrap and surrogate counts and the seed;

each with the logcheck version and code fingerprint (as every cache key).
Adding a log to one group changes the shared key (the choice pools every
log), so everything cross-log is recomputed, as it must be.
"""

from __future__ import annotations

from typing import Any, Sequence

from .._hashing import file_sha256
from .._jsonutil import to_jsonable
from ..cache import cache_key

__all__ = ["SharedKeys", "shared_keys", "get_shared", "put_shared", "get_group", "put_group"]

_ANALYZER = "logcheck.compare:cross-log"


class SharedKeys:
    """The cache keys of one comparison's cross-log entries (see the module docstring)."""

    def __init__(self, shared: str, groups: dict[str, str]):
        self.shared = shared
        self.groups = groups


def compare_code_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the comparison modules that assemble the pooled cells.

    The analysis code is in the general fingerprint of every key; ``compare/`` is not (a change to
    the comparison's report or statistics must not invalidate per-log analyses), but the pooled
    cells are assembled here, so these entries also carry this.
    """
    import hashlib
    from pathlib import Path

    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in ("core.py", "group_cache.py"):
        h.update(name.encode() + b"\0" + (here / name).read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _sha(path) -> str | None:
    try:
        return file_sha256(path)
    except OSError:
        return None


def shared_keys(groups: Sequence[Any], prep: dict, segment: Any, min_samples: Any, *, n_boot: Any,
                local_surrogates: Any, seed: int, version: str) -> SharedKeys | None:
    """Keys for the shared choice and every group's pooled cells; None when a log cannot be read."""
    shas = {}
    for g in groups:
        for e in g.entries:
            shas[str(e.path)] = _sha(e.path)
    if any(v is None for v in shas.values()):
        return None
    every = [shas[str(e.path)] for g in groups for e in g.entries]
    version = f"{version}+{compare_code_fingerprint()}"
    shared = cache_key("0" * 64,
                       {"entry": "shared estimator choice", "files": every, "preprocessing": to_jsonable(prep),
                        "segment": to_jsonable(segment), "min_samples": to_jsonable(min_samples)},
                       version, _ANALYZER)
    per = {}
    for g in groups:
        per[g.label] = cache_key("0" * 64, {"entry": "group pooled cells", "shared": shared, "label": g.label,
                                            "files": [shas[str(e.path)] for e in g.entries],
                                            "n_boot": to_jsonable(n_boot),
                                            "local_surrogates": to_jsonable(local_surrogates), "seed": int(seed)},
                                 version, _ANALYZER)
    return SharedKeys(shared, per)


def get_shared(cache, keys: SharedKeys | None) -> dict | None:
    """The cached shared choice (``{phase: {channel: choice dict}}``) or None."""
    if cache is None or keys is None:
        return None
    hit = cache.get(keys.shared)
    cfg = (hit or {}).get("estimator_config")
    return cfg if isinstance(cfg, dict) else None


def put_shared(cache, keys: SharedKeys | None, cfg: dict) -> None:
    if cache is not None and keys is not None and isinstance(cfg, dict):
        cache.put(keys.shared, {"estimator_config": cfg}, meta={"entry": "shared estimator choice"})


def get_group(cache, keys: SharedKeys | None, label: str) -> dict | None:
    """One group's cached pooled cells (``{phase: {channel: cell}}``) or None."""
    if cache is None or keys is None or label not in keys.groups:
        return None
    hit = cache.get(keys.groups[label])
    cells = (hit or {}).get("cells")
    if not isinstance(cells, dict) or not all(isinstance(v, dict) for v in cells.values()):
        return None
    return cells


def put_group(cache, keys: SharedKeys | None, label: str, cells: dict) -> None:
    if cache is not None and keys is not None and label in keys.groups:
        cache.put(keys.groups[label], {"cells": cells}, meta={"entry": "group pooled cells", "group": label})
