"""Run the per-log analyses of a comparison: cache look-up, then local processes or a Dask cluster.

Each task is ``analyze(path, options) -> results dict``.  The parent process
hashes every file (SHA-256), looks the result up in the
:class:`~logcheck.cache.ResultCache`, and sends only the misses to

* the calling process (``jobs=1``),
* a process pool with ``jobs`` workers (:func:`logcheck._parallel.process_pool`:
  the workers end when this process ends), or
* a Dask distributed scheduler (``scheduler="tcp://host:8786"`` or a
  ``distributed.Client``): the same task function is submitted with
  ``client.map``.  Workers must see the log files under the same paths
  (shared file system); results come back as plain dicts.

A task that raises is reported as failed with a one-line error and does not
stop the others.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .._jsonutil import to_jsonable
from ..cache import ResultCache, cache_key, file_sha256

__all__ = ["DEFAULT_ANALYZER", "Task", "TaskOutcome", "run_tasks", "options_dict"]

DEFAULT_ANALYZER = "logcheck.analysis:analyze_log"
#: How long to wait for a Dask scheduler before giving up (a Dask duration string).
DASK_CONNECT_TIMEOUT = "15s"


@dataclass
class Task:
    """One log to analyse with given options (``options``: AnalysisOptions or a plain dict)."""

    path: Path
    group: str
    options: Any


@dataclass
class TaskOutcome:
    """What happened to one task: ``status`` is ``"analysed"``, ``"cached"`` or ``"failed"``."""

    task: Task
    status: str
    result: dict | None = None
    error: str | None = None
    sha256: str | None = None
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)


def options_dict(options: Any) -> dict:
    """The dict that identifies analysis options (``to_dict()`` if available)."""
    if options is None:
        return {}
    if hasattr(options, "to_dict"):
        return to_jsonable(options.to_dict())
    return to_jsonable(dict(options))


def analyzer_name(analyzer: str | Callable) -> str:
    """A stable name for an analyzer (part of the cache key)."""
    if isinstance(analyzer, str):
        return analyzer
    return f"{getattr(analyzer, '__module__', '?')}:{getattr(analyzer, '__qualname__', repr(analyzer))}"


def option_value(options: Any, name: str, default=None):
    """One analysis option from an ``AnalysisOptions``, a dict or None."""
    if options is None:
        return default
    if isinstance(options, dict):
        return options.get(name, default)
    return getattr(options, name, default)


def _resolve(analyzer: str | Callable) -> Callable:
    if callable(analyzer):
        return analyzer
    if analyzer == DEFAULT_ANALYZER:  # our own analysis: a plain import, not a lookup by name
        from ..analysis import analyze_log

        return analyze_log
    # a user's analyzer given as "module:function" (``compare --analyzer``)
    mod, _, name = analyzer.partition(":")
    return getattr(importlib.import_module(mod), name)


def execute_task(analyzer: str | Callable, path: str, options: Any, cache_dir: str | None = None) -> tuple[str, Any, float]:
    """Run one analysis; returns ``("ok", results_dict, seconds)`` or ``("error", message, seconds)``.

    Top-level and exception-safe so it can run in a worker process or on a Dask worker.
    ``cache_dir``: the result cache's folder, where logcheck's own analysis keeps its
    per-phase estimates (:mod:`logcheck.analysis.estimate_cache`; another analyzer is
    called with ``(path, options)`` only).
    """
    from .._malloc import roomy_heap

    t0 = time.perf_counter()
    try:
        fn = _resolve(analyzer)
        kw = {}
        if cache_dir is not None and analyzer == DEFAULT_ANALYZER:
            kw["cache"] = ResultCache(cache_dir)
        with roomy_heap():  # a Dask worker's allocator settings make numpy's temporaries 40 % slower
            res = fn(path, options, **kw)
        if hasattr(res, "to_dict"):
            res = res.to_dict()
        if not isinstance(res, dict):
            raise TypeError(f"analyzer returned {type(res).__name__}, not a results dict")
        return "ok", to_jsonable(res), time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001 - any failure of one log is reported, not fatal
        from ..errors import LogcheckError

        if isinstance(exc, LogcheckError):
            msg = str(exc)
        else:
            msg = f"{type(exc).__name__}: {exc}"
        return "error", " ".join(msg.split())[:500], time.perf_counter() - t0


def run_tasks(
    tasks: list[Task],
    analyzer: str | Callable = DEFAULT_ANALYZER,
    cache: ResultCache | None = None,
    jobs: int | None = None,
    scheduler: Any = None,
    progress: Callable[[int, int, str], None] | None = None,
    version: str | None = None,
    pool: Any = None,
    after_submit: Callable[[Any], None] | None = None,
) -> list[TaskOutcome]:
    """Analyse every task, using the cache, in parallel; outcomes in task order.

    Parameters
    ----------
    tasks : list of Task
    analyzer : "module:function" or callable
        ``analyzer(path, options)`` returning an ``AnalysisResult`` or a
        results dict.  Callables must be picklable (module-level) for
        ``jobs > 1`` and for Dask.
    cache : ResultCache, optional
        None disables caching.
    jobs : int, optional
        Worker processes; default ``os.cpu_count()``.  1 runs in this process.
    scheduler : str or distributed.Client, optional
        Dask scheduler address (or a client); overrides ``jobs``.
    progress : callable, optional
        ``progress(done, total, name)`` after each finished task.
    version : str, optional
        Version for the cache key (default: this package's version plus
        :func:`logcheck.cache.code_fingerprint`).
    pool : process pool, optional
        A pool (:func:`logcheck._parallel.process_pool`) to run the analyses in instead of
        a pool of their own (``jobs`` and ``scheduler`` are then not used); the caller
        owns it.
    after_submit : callable, optional
        With ``pool`` or ``scheduler``: ``after_submit(p)`` is called once the analyses are
        submitted (before waiting for them), with the pool or a :class:`DaskSubmitter` on the
        scheduler's client, so that the caller can queue other work behind them (give a
        Client as ``scheduler`` to collect that work after this returns).
    """
    if version is None:
        from .. import __version__
        from ..cache import code_fingerprint

        version = f"{__version__}+{code_fingerprint()[:16]}"
    jobs = int(jobs) if jobs else (os.cpu_count() or 1)
    jobs = max(1, jobs)
    aname = analyzer_name(analyzer)
    # every analyzer returns the results.json layout; cached entries are checked against it when read back
    kind = "analysis"
    outcomes: list[TaskOutcome | None] = [None] * len(tasks)
    keys: list[str | None] = [None] * len(tasks)
    total = len(tasks)
    done = 0

    def tick(i: int) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, tasks[i].path.name)

    # logcheck's own analysis keeps its per-phase estimates in the same cache (adding a log
    # changes every log's options through the shared choice, not those estimates)
    cache_dir = str(cache.root) if cache is not None and cache.enabled else None
    pending: list[int] = []
    for i, t in enumerate(tasks):
        try:
            sha = file_sha256(t.path)
        except OSError as exc:
            outcomes[i] = TaskOutcome(t, "failed", error=f"{t.path}: cannot read ({exc.strerror or exc})")
            tick(i)
            continue
        key = cache_key(sha, options_dict(t.options), version, aname)
        keys[i] = key
        hit = cache.get(key, kind=kind) if cache is not None else None
        if hit is not None:
            outcomes[i] = TaskOutcome(t, "cached", result=hit, sha256=sha)
            tick(i)
        else:
            outcomes[i] = TaskOutcome(t, "pending", sha256=sha)
            pending.append(i)

    def finish(i: int, status: str, payload: Any, seconds: float) -> None:
        o = outcomes[i]
        o.seconds = seconds
        if status == "ok":
            o.status, o.result = "analysed", payload
            seen = (payload.get("input") or {}).get("sha256") if isinstance(payload.get("input"), dict) else None
            if seen is not None and seen != o.sha256:
                # the file changed between hashing and analysis: the result is not that of the hashed bytes
                o.extra["warning"] = f"{tasks[i].path}: file changed during the analysis; result not cached"
            elif cache is not None and keys[i] is not None:
                cache.put(keys[i], payload, meta={"path": str(tasks[i].path), "sha256": o.sha256, "analyzer": aname},
                          kind=kind)
        else:
            o.status, o.error = "failed", payload
        tick(i)

    if pool is not None:
        _run_processes(0, analyzer, tasks, pending, finish, pool=pool, after_submit=after_submit,
                       cache_dir=cache_dir)
    elif scheduler is not None:
        if pending or after_submit is not None:
            _run_dask(scheduler, analyzer, tasks, pending, finish, after_submit=after_submit, cache_dir=cache_dir)
    elif pending:
        if jobs == 1 or len(pending) == 1:
            for i in pending:
                finish(i, *execute_task(analyzer, str(tasks[i].path), tasks[i].options, cache_dir))
        else:
            _run_processes(min(jobs, len(pending)), analyzer, tasks, pending, finish, cache_dir=cache_dir)
    return outcomes  # type: ignore[return-value]


def _run_processes(workers: int, analyzer, tasks, pending, finish, pool=None, after_submit=None,
                   cache_dir: str | None = None) -> None:
    """The analyses ``pending`` in a pool of ``workers`` processes, or in ``pool`` (then ``after_submit(pool)``)."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    from .._parallel import process_pool

    with (contextlib.nullcontext(pool) if pool is not None else process_pool(workers)) as pool:
        futs = {pool.submit(execute_task, analyzer, str(tasks[i].path), tasks[i].options, cache_dir): i
                for i in pending}
        if after_submit is not None:
            after_submit(pool)
        for fut in as_completed(futs):
            i = futs[fut]
            try:
                status, payload, secs = fut.result()
            except BrokenProcessPool as exc:  # a worker died (e.g. out of memory)
                status, payload, secs = "error", f"worker process died ({exc})", 0.0
            finish(i, status, payload, secs)


@contextlib.contextmanager
def dask_client(scheduler):
    """A ``distributed.Client`` for ``scheduler``: an address is connected to here (and closed after the
    ``with`` block), a Client is used as it is."""
    try:
        from distributed import Client
    except ImportError as exc:
        from ..errors import LogcheckError

        raise LogcheckError("--scheduler: Dask distributed is not installed (pip install 'logcheck[dask]')") from exc
    own = not isinstance(scheduler, Client)
    if own:
        from ..errors import LogcheckError

        try:
            client = Client(scheduler, timeout=DASK_CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise LogcheckError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    else:
        client = scheduler
    try:
        yield client
    finally:
        if own:
            client.close()


class DaskSubmitter:
    """``submit`` and ``map`` of a process pool, on a Dask client (for the work queued behind the analyses)."""

    def __init__(self, client):
        self.client = client

    def submit(self, fn, *args):
        """``client.submit`` (not pure: every call runs); the future has ``result()``."""
        return self.client.submit(fn, *args, pure=False)

    def map(self, fn, *iterables):
        """The results of ``fn`` over ``iterables``, in order."""
        return [f.result() for f in self.client.map(fn, *iterables, pure=False)]


def _run_dask(scheduler, analyzer, tasks, pending, finish, after_submit=None, cache_dir: str | None = None) -> None:
    with dask_client(scheduler) as client:
        from distributed import as_completed

        paths = [str(tasks[i].path) for i in pending]
        opts = [tasks[i].options for i in pending]
        futs = (client.map(execute_task, [analyzer] * len(pending), paths, opts, [cache_dir] * len(pending), pure=False)
                if pending else [])
        if after_submit is not None:
            after_submit(DaskSubmitter(client))
        index = {f.key: i for f, i in zip(futs, pending)}
        for fut in as_completed(futs):
            i = index[fut.key]
            try:
                status, payload, secs = fut.result()
            except Exception as exc:  # noqa: BLE001 - worker lost, etc.
                status, payload, secs = "error", " ".join(f"dask task failed: {type(exc).__name__}: {exc}".split())[:500], 0.0
            finish(i, status, payload, secs)
