"""Worker processes that end when their parent ends.

Every process pool in logcheck is made by :func:`process_pool` (a
:class:`ParentBoundPool`, a :class:`concurrent.futures.ProcessPoolExecutor`
with a guarded worker start-up).  Each worker, before it runs anything:

* asks the Linux kernel to send it ``SIGKILL`` when its parent dies
  (``prctl(PR_SET_PDEATHSIG)``), so a ``kill -9`` of the ``logcheck`` process
  leaves no orphan behind;
* starts a daemon thread that checks ``os.getppid()`` four times a second and
  ends the worker once it has been re-parented (every other POSIX system, and
  the pools created outside the main thread, where the kernel's parent-death
  signal would follow the creating *thread*);
* ignores ``SIGINT``: a Ctrl-C in the terminal reaches the whole foreground
  process group, and only the parent handles it; leaving the ``with`` block
  through an exception (``KeyboardInterrupt`` included) terminates the workers
  at once instead of waiting for their running tasks;
* runs its BLAS and OpenMP libraries with one thread (:func:`one_native_thread`):
  the pool is the parallelism;
* raises glibc's mmap and trim thresholds (:func:`logcheck._malloc.roomy_worker`),
  so that its temporaries reuse the heap instead of faulting in fresh pages;
* freezes what it inherited (``gc.freeze()``): the modules and objects forked from
  the parent are never traversed by the cyclic collector again (nor their pages
  copied for it), while the objects the worker makes are still collected.  In
  ``logcheck analyze --jobs 2`` on the 10-minute benchmark log the four workers'
  collections took 0.045 s instead of 0.40 s, and the run 0.14-0.24 s less wall time
  (four alternating pairs, 2026-12-18; results identical).

Usage (the drop-in for ``ProcessPoolExecutor``; ``initializer``,
``initargs`` and ``mp_context`` are passed on)::

    from logcheck._parallel import process_pool

    with process_pool(jobs) as pool:
        futs = [pool.submit(task, x) for x in items]
        ...

For the command line, :func:`cli_guards` additionally guards every
process the ``logcheck`` command forks (pools made by any code) and makes
Ctrl-C stop the children before ``KeyboardInterrupt`` unwinds.
"""

from __future__ import annotations

import contextlib
import gc
import os
import signal
import sys
import threading
import time
from typing import Any, Callable

from ._malloc import roomy_worker

__all__ = ["ParentBoundPool", "guard_worker", "cli_guards", "one_native_thread", "process_pool", "stop_children"]

#: How often (s) a worker checks that its parent is still there.
PARENT_POLL_S = 0.25
_PR_SET_PDEATHSIG = 1

_guarded_pid = 0  # the process that already runs a guard (a forked child inherits the value, not the guard)


def _set_pdeathsig(sig: int = signal.SIGKILL) -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        return False


def _parent_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _watch(ppid: int, parent_pid: int) -> None:
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != ppid or not _parent_alive(parent_pid):
            os._exit(1)


def guard_worker(parent_pid: int | None = None, pdeathsig: bool = True) -> None:
    """Make the calling (worker) process end when its parent ends, and ignore Ctrl-C.

    ``parent_pid`` is the process that owns the pool (default: the current
    parent); with another start method (forkserver) the direct parent may be
    a server process, so both are watched.  ``pdeathsig`` asks the kernel for
    ``SIGKILL`` on the parent's death (only correct when the worker was
    forked by the parent's main thread).  Idempotent.
    """
    global _guarded_pid
    if _guarded_pid == os.getpid():
        return
    _guarded_pid = os.getpid()
    ppid = os.getppid()
    parent_pid = ppid if parent_pid is None else int(parent_pid)
    with contextlib.suppress(ValueError, OSError):  # not the main thread of the worker: leave SIGINT alone
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if pdeathsig:
        _set_pdeathsig()
    # the parent may have died before the signal was armed
    if os.getppid() != ppid or not _parent_alive(parent_pid):
        os._exit(1)
    threading.Thread(target=_watch, args=(ppid, parent_pid), name="logcheck-parent-watch", daemon=True).start()


#: Thread-count variables of the BLAS / OpenMP runtimes numpy and scipy may load.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def one_native_thread() -> None:
    """Run this process's BLAS and OpenMP libraries with one thread each.

    For pool workers: two workers on two cores whose BLAS calls (the neighbour
    search's matrix products, the model's QR steps) each started a second
    thread used 4 s more CPU, and 1.5-2 s more wall time, in the analysis of
    the 10-minute benchmark log (``benchmarks/bench_analyze.py``; 25 against
    29 s of CPU).  A forked worker inherits runtimes already loaded, whose
    thread count the environment no longer sets, so the loaded ones are
    limited through ``threadpoolctl``; the variables cover those loaded later.
    Results do not depend on it: the products whose rounding depends on the
    thread count only pre-select (:mod:`logcheck.lyapunov.nnblock`), and the
    sums that are reported use ``numpy.einsum``.
    """
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency; only the variables then
        return
    threadpool_limits(limits=1)


def _worker_start(parent_pid: int, pdeathsig: bool, initializer: Callable | None, initargs: tuple) -> None:
    guard_worker(parent_pid, pdeathsig)
    one_native_thread()
    roomy_worker()
    gc.freeze()
    if initializer is not None:
        initializer(*initargs)


_POOL_CLASS = None


def _pool_class():
    """:class:`ParentBoundPool`, defined on first use (``concurrent.futures.process`` and
    :mod:`multiprocessing` are not imported by the CLI's start-up path)."""
    global _POOL_CLASS
    if _POOL_CLASS is not None:
        return _POOL_CLASS
    from concurrent.futures import ProcessPoolExecutor

    class ParentBoundPool(ProcessPoolExecutor):
        """A :class:`~concurrent.futures.ProcessPoolExecutor` whose workers end with their parent.

        Submit from the thread that created the pool (workers are forked by the
        submitting thread).  Leaving the ``with`` block on an exception
        terminates the workers instead of waiting for running tasks.
        """

        def __init__(self, max_workers: int | None = None, mp_context=None, initializer: Callable | None = None,
                     initargs: tuple = ()):
            pdeathsig = threading.current_thread() is threading.main_thread()
            super().__init__(max_workers=max_workers, mp_context=mp_context, initializer=_worker_start,
                             initargs=(os.getpid(), pdeathsig, initializer, tuple(initargs)))

        def terminate(self) -> None:
            """Cancel pending tasks and end the workers now (SIGTERM, then SIGKILL after 2 s).

            On return every task's future is settled: cancelled, or failed with the pool's
            ``BrokenProcessPool`` (the executor's manager thread marks the running ones once it
            sees their workers gone; it is given 2 s for that, where the tasks could take hours).
            """
            procs = list((getattr(self, "_processes", None) or {}).values())
            # taken before shutdown(), which drops the executor's reference to its manager thread
            manager = getattr(self, "_executor_manager_thread", None)
            with contextlib.suppress(Exception):
                self.shutdown(wait=False, cancel_futures=True)
            _end(procs)
            if manager is not None and manager is not threading.current_thread():
                manager.join(2.0)

        def __exit__(self, exc_type, exc, tb):
            if exc_type is not None:
                self.terminate()
                return False
            return super().__exit__(exc_type, exc, tb)

    ParentBoundPool.__module__ = __name__
    _POOL_CLASS = ParentBoundPool
    return ParentBoundPool


def __getattr__(name: str):
    if name == "ParentBoundPool":
        return _pool_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def process_pool(max_workers: int | None = None, *, initializer: Callable | None = None, initargs: tuple = (),
                 mp_context: Any = None):
    """A :class:`ParentBoundPool` with ``max_workers`` workers (the one pool constructor of logcheck)."""
    return _pool_class()(max_workers=max_workers, mp_context=mp_context, initializer=initializer,
                         initargs=initargs)


class LazyPool:
    """A :func:`process_pool` made on the first ``submit`` or ``map`` (none when nothing is submitted).

    A context manager like the pool itself: leaving the block waits for the
    tasks, or terminates the workers on an exception.
    """

    def __init__(self, max_workers: int, **kw):
        self._args = (max_workers, kw)
        self._pool = None

    def _get(self):
        if self._pool is None:
            n, kw = self._args
            self._pool = process_pool(n, **kw)
        return self._pool

    def submit(self, fn, *args, **kwargs):
        """As ``Executor.submit``."""
        return self._get().submit(fn, *args, **kwargs)

    def map(self, fn, *iterables):
        """As ``Executor.map``."""
        return self._get().map(fn, *iterables)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if self._pool is not None:
            return self._pool.__exit__(exc_type, exc, tb)
        return False


def _end(procs) -> None:
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    deadline = time.monotonic() + 2.0
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(1.0)


def stop_children() -> int:
    """Terminate every live :mod:`multiprocessing` child of this process; returns how many there were."""
    import multiprocessing

    procs = multiprocessing.active_children()
    _end(procs)
    return len(procs)


_hooked = False
_active = 0  # > 0 while a CLI run is in progress in this process
_fork_from_main = True


def _before_fork() -> None:
    global _fork_from_main
    _fork_from_main = threading.current_thread() is threading.main_thread()


def _after_fork_in_child() -> None:
    if _active:
        guard_worker(None, pdeathsig=_fork_from_main)


_sigint_owner = 0  # the process whose Ctrl-C handler this is


def _on_sigint(signum, frame) -> None:
    if os.getpid() != _sigint_owner:
        # a child forked in the instant of a Ctrl-C, before its guard set SIGINT to be ignored, has inherited
        # this handler (Python's own at-fork hooks, e.g. random's reseeding, run before the guard): the parent
        # handles the Ctrl-C, the child must not raise
        return
    stop_children()
    raise KeyboardInterrupt


@contextlib.contextmanager
def cli_guards():
    """For the ``logcheck`` command: guard every child forked meanwhile and make Ctrl-C stop the children first.

    Used by :func:`logcheck.cli.main` around one command (library code does
    not use it: it sets a process-wide fork hook and the ``SIGINT``
    handler, both undone on exit, so an in-process caller such as a test
    keeps its own handler).
    """
    global _hooked, _active, _sigint_owner
    if not _hooked and hasattr(os, "register_at_fork"):
        os.register_at_fork(before=_before_fork, after_in_child=_after_fork_in_child)
        _hooked = True
    old = None
    if threading.current_thread() is threading.main_thread():
        with contextlib.suppress(ValueError, OSError):
            old = signal.signal(signal.SIGINT, _on_sigint)
            _sigint_owner = os.getpid()
    _active += 1
    try:
        yield
    finally:
        _active -= 1
        if old is not None:
            with contextlib.suppress(ValueError, OSError, TypeError):
                signal.signal(signal.SIGINT, old)
