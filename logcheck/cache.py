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
* every entry carries the SHA-256 of its content (``content_sha256``, over
  the canonical JSON of ``kind`` and ``result``), checked on every load, and
  callers name the kind of entry they expect (``"analysis"``: the
  ``results.json`` layout; ``"model"``: one model prediction), whose layout is
  checked too (:func:`check_entry`);
* an entry that cannot be parsed, belongs to another key, fails its checksum
  or has the wrong layout is a miss (removed and counted in ``corrupt``, then
  recomputed by the caller), never an error and never a served result;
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
from .errors import LogcheckError
from ._hashing import file_sha256
from ._jsonutil import dumps, to_jsonable

__all__ = ["CACHE_SCHEMA", "ResultCache", "cache_key", "check_entry", "code_fingerprint", "code_versions", "content_sha256",
           "default_cache_dir", "file_sha256"]

CACHE_SCHEMA = "logcheck.cache/2"
#: Layouts of earlier versions: such entries are plain misses (replaced), not corruption.
_OLD_SCHEMAS = ("logcheck.cache/1",)
#: Entries larger than this are not read (a cached results dict is a few MB at most).
MAX_ENTRY_BYTES = 256 * 1024**2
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


def code_versions() -> dict[str, str | None]:
    """The recorded library versions (:func:`logcheck._versions.versions`) plus ``"code"``, the
    :func:`code_fingerprint`: what the keys of derived entries (estimates, figures) depend on."""
    from ._versions import versions

    return {**versions(), "code": code_fingerprint()}


def cache_key(sha256: str, options: dict[str, Any], version: str, analyzer: str = "logcheck.analysis.analyze_log") -> str:
    """Cache key for one (file, options, version, analyzer) combination.

    ``options`` must be the dict that determines the numbers
    (``AnalysisOptions.to_dict()``); it is serialised canonically (sorted keys,
    strict JSON) so equal options give equal keys regardless of dict order.
    """
    payload = {"file_sha256": sha256, "options": to_jsonable(options), "logcheck": version, "analyzer": analyzer}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=True)


def content_sha256(kind: str | None, result: Any) -> str:
    """SHA-256 of the canonical JSON of ``{"kind", "result"}`` (the checksum stored in every entry)."""
    return hashlib.sha256(_canonical({"kind": kind, "result": result}).encode("ascii")).hexdigest()


def _is_num(v: Any) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))


def _check_analysis(r: dict) -> str | None:
    # the exact schema version is part of the code fingerprint in the key; here only its family
    if not str(r.get("schema", "")).startswith("logcheck.analysis/"):
        return f"schema {r.get('schema')!r} is not a logcheck.analysis schema"
    for k in ("input", "summary", "options"):
        if not isinstance(r.get(k), dict):
            return f"{k!r} is not an object"
    flights = r.get("flights")
    if not isinstance(flights, list):
        return "'flights' is not a list"
    for fl in flights:
        if not isinstance(fl, dict) or not isinstance(fl.get("phases"), list):
            return "a flight is not an object with a 'phases' list"
        for ph in fl["phases"]:
            if not isinstance(ph, dict) or not isinstance(ph.get("phase"), str):
                return "a phase is not an object with a 'phase' name"
            chans = ph.get("channels")
            if chans is None:
                continue
            if not isinstance(chans, dict):
                return "a phase's 'channels' is not an object"
            for c in chans.values():
                if not isinstance(c, dict) or not _is_num(c.get("lambda_max")):
                    return "a channel has no numeric 'lambda_max'"
    return None


def _check_model(r: dict) -> str | None:
    pc = r.get("per_channel")
    if not isinstance(pc, dict) or not pc:
        return "'per_channel' is not a non-empty object"
    if not all(isinstance(k, str) and _is_num(v) for k, v in pc.items()):
        return "'per_channel' holds a non-numeric value"
    if not isinstance(r.get("warnings", []), list):
        return "'warnings' is not a list"
    return None


def _check_figure(r: dict) -> str | None:
    import base64
    import binascii

    if not isinstance(r.get("png_b64"), str):
        return "'png_b64' is not a string"
    size = (r.get("width_in"), r.get("height_in"))
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < 1e3 for v in size):
        return "the figure size is not two positive numbers"
    try:
        head = base64.b64decode(r["png_b64"][:24], validate=True)
    except (binascii.Error, ValueError):
        return "'png_b64' is not base64"
    if not head.startswith(b"\x89PNG\r\n\x1a\n"):
        return "'png_b64' is not a PNG image"
    return None


def _check_estimate(r: dict) -> str | None:
    if r.get("seconds") is None or not _is_num(r["seconds"]):
        return "'seconds' is not a number"
    if ("reason" in r) == ("estimate" in r):
        return "neither (or both of) 'estimate' and 'reason'"
    if "reason" in r:
        return None if isinstance(r["reason"], str) else "'reason' is not a string"
    est = r["estimate"]
    if not isinstance(est, dict) or "lambda_max" not in est or not _is_num(est["lambda_max"]):
        return "'estimate' is not an object with a numeric 'lambda_max'"
    for k in ("times", "divergence", "pairs", "surrogate_lambdas"):
        if not isinstance(est.get(k), list) or not all(_is_num(v) for v in est[k]):
            return f"the estimate's {k!r} is not a list of numbers"
    return None


_CHECKS = {"analysis": _check_analysis, "model": _check_model, "figure": _check_figure, "estimate": _check_estimate}


def check_entry(kind: str | None, result: Any) -> str | None:
    """Why ``result`` is not a valid cached result of ``kind`` (None: it is).

    ``kind`` is ``"analysis"`` (the ``results.json`` layout of
    :mod:`logcheck.analysis`: schema name, ``input``/``summary``/``options``
    objects, ``flights`` -> ``phases`` -> ``channels`` with numeric
    ``lambda_max``), ``"model"`` (a model prediction: non-empty numeric
    ``per_channel``), ``"figure"`` (a rendered report figure: base64 PNG and
    its size in inches), ``"estimate"`` (one per-phase exponent of an analysis,
    :mod:`logcheck.analysis.estimate_cache`: the estimate with its curves, or
    the refusal, and the seconds it took) or None (any dict).
    """
    if not isinstance(result, dict):
        return "the result is not an object"
    if kind is None:
        return None
    check = _CHECKS.get(kind)
    if check is None:
        raise ValueError(f"unknown cache entry kind {kind!r} (known: {', '.join(_CHECKS)})")
    return check(result)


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
        self.corrupt_reasons: list[str] = []
        self.write_errors: list[str] = []

    def _entry_path(self, key: str) -> Path:
        if len(key) != 64 or any(c not in "0123456789abcdef" for c in key):
            raise ValueError(f"not a cache key: {key!r}")
        return self.root / "results" / key[:2] / f"{key}.json"

    def get(self, key: str, kind: str | None = None) -> dict | None:
        """The cached result dict for ``key``, or None (missing, disabled or corrupt).

        ``kind`` (``"analysis"``, ``"model"`` or None) is the kind of entry the
        caller expects; an entry of another kind, with a wrong checksum or a
        layout :func:`check_entry` rejects is corrupt: removed, counted, None.
        """
        if not self.enabled:
            self.misses += 1
            return None
        path = self._entry_path(key)
        try:
            if path.stat().st_size > MAX_ENTRY_BYTES:
                return self._corrupt(path, "larger than the entry size limit")
            text = path.read_text(encoding="utf-8")
        except (FileNotFoundError, NotADirectoryError):
            self.misses += 1
            return None
        except (OSError, UnicodeDecodeError):
            return self._corrupt(path, "unreadable")
        try:
            entry = json.loads(text)
        except (ValueError, RecursionError):
            return self._corrupt(path, "not JSON")
        if isinstance(entry, dict) and entry.get("cache_schema") in _OLD_SCHEMAS:
            self.misses += 1
            with contextlib.suppress(OSError):
                path.unlink()
            return None
        if (
            not isinstance(entry, dict)
            or entry.get("cache_schema") != CACHE_SCHEMA
            or entry.get("key") != key
            or not isinstance(entry.get("result"), dict)
        ):
            return self._corrupt(path, "not a cache entry of this key")
        result = entry["result"]
        if entry.get("kind") != kind:
            return self._corrupt(path, f"kind {entry.get('kind')!r}, expected {kind!r}")
        try:
            digest = content_sha256(kind, result)
        except (ValueError, TypeError, RecursionError):
            return self._corrupt(path, "content cannot be checksummed")
        if entry.get("content_sha256") != digest:
            return self._corrupt(path, "checksum mismatch")
        problem = check_entry(kind, result)
        if problem is not None:
            return self._corrupt(path, problem)
        self.hits += 1
        return result

    def _corrupt(self, path: Path, why: str = "") -> None:
        self.corrupt += 1
        if len(self.corrupt_reasons) < 20:
            self.corrupt_reasons.append(f"{path.name}: {why}" if why else path.name)
        self.misses += 1
        with contextlib.suppress(OSError):
            path.unlink()
        return None

    def put(self, key: str, result: dict, meta: dict | None = None, kind: str | None = None) -> Path | None:
        """Store ``result`` under ``key`` atomically; returns the entry path (None if disabled, invalid or unwritable).

        ``kind`` is checked with :func:`check_entry` first: a result that
        would be rejected on load is not stored.  A cache that cannot be
        written (read-only disk, full disk) is not an error for the caller:
        the failure is recorded in :attr:`write_errors`.
        """
        if not self.enabled:
            return None
        path = self._entry_path(key)
        # the stored form is exactly what a later load parses back (NaN -> null etc.)
        stored = json.loads(dumps(result, indent=None))
        problem = check_entry(kind, stored)
        if problem is not None:
            self.write_errors.append(f"{path}: not cached, the result is not a valid {kind} entry ({problem})")
            return None
        entry = {"cache_schema": CACHE_SCHEMA, "key": key, "kind": kind, "content_sha256": content_sha256(kind, stored),
                 "meta": meta or {}, "result": stored}
        try:
            return atomic_write_text(path, dumps(entry, indent=None))
        except (OSError, LogcheckError) as exc:
            why = getattr(exc, "strerror", None) or exc
            self.write_errors.append(f"{path}: cannot write cache entry ({why})")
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
        """Counters for reports: ``hits``, ``misses``, ``corrupt`` (+ ``corrupt_reasons``), ``enabled``, ``directory``."""
        return {"enabled": self.enabled, "directory": str(self.root), "hits": self.hits,
                "misses": self.misses, "corrupt": self.corrupt, "corrupt_reasons": list(self.corrupt_reasons),
                "write_errors": list(self.write_errors)}
