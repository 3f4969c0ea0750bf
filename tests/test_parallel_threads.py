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
