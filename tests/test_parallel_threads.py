"""Pool workers run their BLAS library on one thread (the pool is the parallelism)."""

from __future__ import annotations

import numpy as np
import pytest

threadpoolctl = pytest.importorskip("threadpoolctl")

from logcheck._parallel import process_pool  # noqa: E402


def _blas_threads() -> list[int]:
    np.dot(np.ones(4), np.ones(4))  # the BLAS is loaded (numpy loads it on import)
    return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]


def test_pool_workers_run_blas_on_one_thread():
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        parent = _blas_threads()
        if not parent:
            pytest.skip("numpy was built without a BLAS that threadpoolctl can see")
        if max(parent) < 2:
            pytest.skip("one core: the parent's BLAS runs one thread already, so a worker's would too")
        with process_pool(2) as pool:
            workers = [f.result() for f in [pool.submit(_blas_threads) for _ in range(4)]]
    assert all(w and max(w) == 1 for w in workers), workers


def _freeze_state():
    import gc
    import weakref

    class Node:
        pass

    a, b = Node(), Node()
    a.other, b.other = b, a  # a reference cycle made in the worker
    alive = weakref.ref(a)
    del a, b
    gc.collect()
    return gc.get_freeze_count(), alive() is None


def test_pool_workers_freeze_what_they_inherit_and_still_collect_their_own_cycles():
    from logcheck._parallel import process_pool

    with process_pool(1) as pool:
        frozen, collected = pool.submit(_freeze_state).result()
    assert frozen > 1000  # the modules and objects forked from this process are never traversed again
    assert collected  # the collector still runs on what the worker makes
