"""glibc allocator settings: for logcheck's pool workers, and for one analysis in a Dask worker.

:func:`roomy_worker` raises the mmap and trim thresholds once, when a worker of
:func:`logcheck._parallel.process_pool` starts (see there for what it saves).

Dask's nanny starts every worker with ``MALLOC_TRIM_THRESHOLD_=65536`` (distributed's
``distributed.nanny.pre-spawn-environ``) so that freed memory goes back to the system at
once.  Setting that threshold also freezes glibc's mmap threshold at 128 KiB, so every
array above 128 KiB is mapped and unmapped again, and each new temporary pays its page
faults: an analysis of ``sample_logs/sim_d092_s1.bin`` took 17.4 s instead of 12.2 s
under that environment (14.4 s with only the mmap threshold raised, 14.9 s with only the
trim threshold raised, 11.7 s with both).  :func:`roomy_heap` raises both thresholds
while an analysis runs and afterwards puts back the trim threshold the environment asked
for, the fixed 128 KiB mmap threshold, and trims the heap, so the worker still returns its
memory between tasks.  It does nothing unless ``MALLOC_TRIM_THRESHOLD_`` or
``MALLOC_MMAP_THRESHOLD_`` is set, or where there is no glibc ``mallopt``.
"""

from __future__ import annotations

import contextlib
import os

__all__ = ["roomy_heap", "roomy_worker"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_DEFAULT_MMAP = _DEFAULT_TRIM = 128 * 1024  # glibc's defaults
#: Thresholds while an analysis runs (32 MiB is glibc's largest mmap threshold on 64-bit).
_RUN_TRIM = 256 * 1024 * 1024
_RUN_MMAP = 32 * 1024 * 1024
#: A pool worker's trim threshold: twice the largest mmap threshold, the most glibc's own dynamic
#: adjustment reaches, so a worker between tasks keeps at most that much freed memory.
_WORKER_TRIM = 2 * _RUN_MMAP


def _libc():
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") else None
    except (OSError, AttributeError):
        return None


def _env_sets_thresholds() -> bool:
    """Whether the environment sets glibc's trim or mmap threshold (then its choice is what stands)."""
    return "MALLOC_TRIM_THRESHOLD_" in os.environ or "MALLOC_MMAP_THRESHOLD_" in os.environ


def _env_int(name: str, default: int) -> int:
    try:
        return int(os.environ[name])
    except (KeyError, ValueError):
        return default


@contextlib.contextmanager
def roomy_heap():
    """Raise glibc's trim and mmap thresholds for the ``with`` block when the environment had set them."""
    if not _env_sets_thresholds():
        yield
        return
    libc = _libc()
    if libc is None:
        yield
        return
    libc.mallopt(_M_TRIM_THRESHOLD, _RUN_TRIM)
    libc.mallopt(_M_MMAP_THRESHOLD, _RUN_MMAP)
    try:
        yield
    finally:
        libc.mallopt(_M_TRIM_THRESHOLD, _env_int("MALLOC_TRIM_THRESHOLD_", _DEFAULT_TRIM))
        libc.mallopt(_M_MMAP_THRESHOLD, _env_int("MALLOC_MMAP_THRESHOLD_", _DEFAULT_MMAP))
        libc.malloc_trim(0)


def roomy_worker() -> bool:
    """Raise glibc's mmap threshold to 32 MiB and its trim threshold to 64 MiB for the rest of this
    (pool worker) process; returns whether both were set.

    For logcheck's own pool workers, which live for one analysis or one report: glibc's
    defaults start every array above 128 KiB as a fresh mapping (the mmap threshold only
    rises as such arrays are freed) and give back the top of the heap above its trim
    threshold, so the neighbour searches' and surrogates' temporaries keep paying page faults.
    The trim threshold (:data:`_WORKER_TRIM`) is the most glibc's own adjustment reaches, so a
    worker between tasks keeps at most that much freed memory.  ``logcheck analyze --jobs 2`` on
    the 10-minute benchmark log (four alternating pairs of runs, 2026-12-18, then with a 256 MiB
    trim threshold) spent 0.2-0.3 s less system time (0.68-0.78 s against 0.95-1.00 s for the
    whole run) and took 9.33-9.78 s against 9.45-10.09 s; with 64 MiB it ran the same (9.15-9.44 s
    against 9.16-9.51 s in three pairs).  Results identical; the peak resident size of the
    largest process unchanged (236 MB).  The main process keeps glibc's defaults, so reading a
    log keeps its memory bound.  Nothing is done where the environment sets either threshold (its
    choice stands, and :func:`roomy_heap` handles a Dask worker) or where there is no glibc
    ``mallopt``.
    """
    if _env_sets_thresholds():
        return False
    libc = _libc()
    if libc is None:
        return False
    trim_ok = libc.mallopt(_M_TRIM_THRESHOLD, _WORKER_TRIM)
    mmap_ok = libc.mallopt(_M_MMAP_THRESHOLD, _RUN_MMAP)
    return bool(trim_ok and mmap_ok)
