"""Persistent cache of per-log analysis results.

``logcheck compare`` analyses many logs and is re-run as logs are added; the
expensive part (Lyapunov exponents with surrogates and bootstrap) depends only
on the file's bytes, the analysis options and the logcheck version.  Each
result dict (the ``results.json`` layout of :mod:`logcheck.analysis`) is stored
as one JSON file named by a key derived from exactly those three things:

``key = sha256(canonical JSON of {"file_sha256", "options", "logcheck", "analyzer"})``

where ``logcheck`` is the version plus :func:`code_fingerprint` (a hash of the
analysis code), so results of changed code are never served.

Where the cache lives
---------------------
``$LOGCHECK_CACHE_DIR`` when set, else ``platformdirs.user_cache_dir("logcheck")``
(``~/.cache/logcheck`` on Linux); entries go in its ``results/`` sub-folder,
sharded by the first two hex digits of the key.

Guarantees
----------
* writes are atomic (temporary file + ``os.replace``), so a crash or a
  concurrent writer never leaves a half-written entry under a valid name;
* an entry that cannot be parsed, belongs to another key or has the wrong
  layout is treated as a miss (and removed), never as an error;
* nothing outside the cache directory is touched.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from ._atomic import atomic_write_text
from ._hashing import file_sha256
from ._jsonutil import dumps, to_jsonable

__all__ = ["CACHE_SCHEMA", "ResultCache", "cache_key", "code_fingerprint", "default_cache_dir", "file_sha256"]

CACHE_SCHEMA = "logcheck.cache/1"
ENV_VAR = "LOGCHECK_CACHE_DIR"


def default_cache_dir() -> Path:
    """The cache root: ``$LOGCHECK_CACHE_DIR`` or the user's cache dir for ``logcheck``."""
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    try:
        from platformdirs import user_cache_dir
    except ImportError:  # pragma: no cover - platformdirs is a declared dependency
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        return Path(base) / "logcheck"
    return Path(user_cache_dir("logcheck"))


#: Parts of the package that cannot change an analysis' numbers (left out of :func:`code_fingerprint`).
_NOT_ANALYSIS = ("compare", "report", "cli", "cache.py", "__main__.py")


def code_fingerprint(root: str | os.PathLike | None = None) -> str:
    """SHA-256 over the source of the logcheck modules that produce analysis results.

    Part of the cache key next to the version, so that a changed analysis
    (a development checkout, a patched install) never serves stale results
    under an unchanged version number.  Reads the package's ``.py`` files and
    presets (a few hundred kB: milliseconds).  ``root`` defaults to the
    installed package's folder.
    """
    root = Path(root) if root is not None else Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.suffix not in (".py", ".toml") or not p.is_file():
            continue
        rel = p.relative_to(root).as_posix()
        if rel.split("/")[0] in _NOT_ANALYSIS or "__pycache__" in rel:
            continue
        h.update(rel.encode() + b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def cache_key(sha256: str, options: dict[str, Any], version: str, analyzer: str = "logcheck.analysis.analyze_log") -> str:
    """Cache key for one (file, options, version, analyzer) combination.

    ``options`` must be the dict that determines the numbers
    (``AnalysisOptions.to_dict()``); it is serialised canonically (sorted keys,
    strict JSON) so equal options give equal keys regardless of dict order.
    """
    payload = {"file_sha256": sha256, "options": to_jsonable(options), "logcheck": version, "analyzer": analyzer}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


class ResultCache:
    """A directory of cached result dicts keyed by :func:`cache_key`.

    Parameters
    ----------
    directory : path, optional
        Cache root; default :func:`default_cache_dir`.  Entries live in
        ``<directory>/results/<key[:2]>/<key>.json``.
    enabled : bool
        When false every lookup misses and nothing is written (``--no-cache``).
    """

    def __init__(self, directory: str | os.PathLike | None = None, enabled: bool = True):
        self.root = Path(directory) if directory is not None else default_cache_dir()
        self.enabled = bool(enabled)
        self.hits = 0
        self.misses = 0
        self.corrupt = 0
        self.write_errors: list[str] = []

    def _entry_path(self, key: str) -> Path:
        if len(key) != 64 or any(c not in "0123456789abcdef" for c in key):
            raise ValueError(f"not a cache key: {key!r}")
        return self.root / "results" / key[:2] / f"{key}.json"

    def get(self, key: str) -> dict | None:
        """The cached result dict for ``key``, or None (missing, disabled or corrupt)."""
        if not self.enabled:
            self.misses += 1
            return None
        path = self._entry_path(key)
        try:
            text = path.read_text(encoding="utf-8")
        except (FileNotFoundError, NotADirectoryError):
            self.misses += 1
            return None
        except (OSError, UnicodeDecodeError):
            return self._corrupt(path)
        try:
            entry = json.loads(text)
        except ValueError:
            return self._corrupt(path)
        if (
            not isinstance(entry, dict)
            or entry.get("cache_schema") != CACHE_SCHEMA
            or entry.get("key") != key
            or not isinstance(entry.get("result"), dict)
        ):
            return self._corrupt(path)
        self.hits += 1
        return entry["result"]

    def _corrupt(self, path: Path) -> None:
        self.corrupt += 1
        self.misses += 1
        with contextlib.suppress(OSError):
            path.unlink()
        return None

    def put(self, key: str, result: dict, meta: dict | None = None) -> Path | None:
        """Store ``result`` under ``key`` atomically; returns the entry path (None if disabled or unwritable).

        A cache that cannot be written (read-only disk, full disk) is not an
        error for the caller: the failure is recorded in :attr:`write_errors`.
        """
        if not self.enabled:
            return None
        path = self._entry_path(key)
        entry = {"cache_schema": CACHE_SCHEMA, "key": key, "meta": meta or {}, "result": result}
        try:
            return atomic_write_text(path, dumps(entry, indent=None))
        except OSError as exc:
            self.write_errors.append(f"{path}: cannot write cache entry ({exc.strerror or exc})")
            return None

    def clear(self) -> int:
        """Remove every entry; returns how many were removed."""
        n = 0
        base = self.root / "results"
        if not base.is_dir():
            return 0
        for p in base.glob("*/*.json"):
            with contextlib.suppress(OSError):
                p.unlink()
                n += 1
        return n

    def stats(self) -> dict[str, Any]:
        """Counters for reports: ``hits``, ``misses``, ``corrupt``, ``enabled``, ``directory``."""
        return {"enabled": self.enabled, "directory": str(self.root), "hits": self.hits,
                "misses": self.misses, "corrupt": self.corrupt, "write_errors": list(self.write_errors)}
