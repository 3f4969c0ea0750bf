"""glibc allocator settings for the duration of one analysis (worker processes of a Dask cluster).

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

__all__ = ["roomy_heap"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_DEFAULT_MMAP = _DEFAULT_TRIM = 128 * 1024  # glibc's defaults
#: Thresholds while an analysis runs (32 MiB is glibc's largest mmap threshold on 64-bit).
_RUN_TRIM = 256 * 1024 * 1024
_RUN_MMAP = 32 * 1024 * 1024


def _libc():
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") else None
    except (OSError, AttributeError):
        return None


def _env_int(name: str, default: int) -> int:
    try:
        return int(os.environ[name])
    except (KeyError, ValueError):
        return default


@contextlib.contextmanager
def roomy_heap():
    """Raise glibc's trim and mmap thresholds for the ``with`` block when the environment had set them."""
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ and "MALLOC_MMAP_THRESHOLD_" not in os.environ:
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
