"""The allocator settings of one analysis under Dask's worker environment (``logcheck._malloc``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from logcheck._malloc import _libc

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import resource, sys
import numpy as np
from logcheck._malloc import roomy_heap

def churn():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(200):  # a new 2 MB temporary each time, as the divergence and neighbour loops make them
        a = np.ones(256 * 1024)
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

churn()
plain = churn()
with roomy_heap():
    churn()
    roomy = churn()
after = churn()
print(plain, roomy, after)
"""


def _faults(env_extra: dict) -> tuple[int, int, int]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    env.update(PYTHONPATH=str(ROOT), **env_extra)
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    plain, roomy, after = (int(v) for v in out.stdout.split())
    return plain, roomy, after


@pytest.mark.skipif(_libc() is None, reason="no glibc mallopt/malloc_trim on this system")
def test_dask_worker_environment_no_longer_maps_every_temporary_during_an_analysis():
    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536: every 2 MB temporary is then mapped afresh (512 page faults)
    plain, roomy, after = _faults({"MALLOC_TRIM_THRESHOLD_": "65536"})
    assert plain > 200 * 400
    assert roomy < plain / 20  # inside roomy_heap the heap keeps and reuses the memory
    assert after > 200 * 400  # and afterwards the environment's settings are back


@pytest.mark.skipif(_libc() is None, reason="no glibc mallopt/malloc_trim on this system")
def test_without_those_variables_nothing_changes():
    plain, roomy, after = _faults({})
    # glibc's own dynamic threshold already reuses the memory; roomy_heap leaves it alone
    assert plain < 200 * 50 and roomy < 200 * 50 and after < 200 * 50


POOL_CHILD = r"""
import ctypes
import numpy as np
from logcheck._parallel import process_pool

class Info(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                "fsmblks", "uordblks", "fordblks", "keepcost")]

def mapped_chunks_of_a_1mib_array():
    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = Info
    before = libc.mallinfo2().hblks
    a = np.ones(1 << 17)
    during = libc.mallinfo2().hblks
    del a
    return during - before

with process_pool(1) as pool:
    print(pool.submit(mapped_chunks_of_a_1mib_array).result())
"""


def _has_mallinfo2() -> bool:
    libc = _libc()
    return libc is not None and hasattr(libc, "mallinfo2")


def _mapped_in_worker(env_extra: dict) -> int:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    env.update(PYTHONPATH=str(ROOT), **env_extra)
    out = subprocess.run([sys.executable, "-c", POOL_CHILD], env=env, capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1])


@pytest.mark.skipif(not _has_mallinfo2(), reason="no glibc mallopt/mallinfo2 on this system")
def test_pool_workers_take_their_temporaries_from_the_heap():
    # glibc's default: an array above 128 KiB is a fresh mapping of its own
    assert _mapped_in_worker({"MALLOC_MMAP_THRESHOLD_": "131072"}) == 1  # (the environment's choice stands)
    # logcheck's pool workers raise the threshold at start-up: the 1 MiB array comes from the heap
    assert _mapped_in_worker({}) == 0
