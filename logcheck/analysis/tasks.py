"""The work of an analysis as tasks for worker processes, and the scheduler that runs them.

Every task function is top-level (picklable) and returns ``(key, result, seconds)``;
:func:`_run_all` runs them serially or over a process pool, longest first, with the
surrogate tests of long series spread over the pool in chunks.
"""

from __future__ import annotations

import hashlib
import time

from ..errors import LogcheckError
from .result import _jsonable


def task_seed(base_seed: int, key: str) -> int:
    """A 32-bit seed from the base seed and a task key; identical in every process."""
    h = hashlib.sha256(f"{int(base_seed)}:{key}".encode()).digest()
    return int.from_bytes(h[:4], "little")


def run_lle_task(key: str, x, dt: float, kwargs: dict, defer: bool = False):
    """Estimate one exponent; top-level so that it runs in a worker process.

    Returns ``(key, out, seconds)`` with ``out`` the
    :class:`~logcheck.lyapunov.LyapunovEstimate`, or a string (the reason) when the
    estimator refused the input by raising.  With
    ``defer`` the surrogate test is left for :func:`run_surrogate_chunk`: the
    return value is then ``(key, estimate, seconds, plan)`` when there is a test
    to run (finish with :func:`_finish_deferred`), else as without ``defer``
    plus ``None``.
    """
    from ..lyapunov import estimate_lle

    t0 = time.perf_counter()
    try:
        est = estimate_lle(x, dt, defer_surrogates=defer, **kwargs)
        plan = est.surrogate_plan
        if defer and plan is not None:
            est.surrogate_plan = None
            return key, est, time.perf_counter() - t0, plan
        out = est
    except (LogcheckError, ValueError) as exc:
        out = f"no estimate: {' '.join(str(exc).split())}"
    sec = time.perf_counter() - t0
    return (key, out, sec, None) if defer else (key, out, sec)


def run_surrogate_chunk(key: str, chunk: int, plan, indices) -> tuple[str, int, list, float]:
    """Exponents of the surrogates ``indices`` of one deferred estimate; top-level for worker processes."""
    from ..lyapunov.estimate import surrogate_exponents

    t0 = time.perf_counter()
    lams = surrogate_exponents(plan, indices)
    return key, chunk, lams, time.perf_counter() - t0


def _finish_deferred(est, plan, lams):
    from ..lyapunov.estimate import finish_surrogate_test

    finish_surrogate_test(est, lams, plan)
    return est


#: Series at least this long have their surrogates spread over the worker pool
#: (in chunks of about ``SURROGATE_CHUNK`` surrogates) when ``jobs > 1``.
SPLIT_MIN_SAMPLES = 2000


SURROGATE_CHUNK = 4


#: Bootstrap resamples of the measured state-space spectrum in ``analyze --spectrum``.
SPECTRUM_BOOT = 200


#: Surrogate chunks of one estimate queued at a time while other work waits (more are queued as
#: the test goes on; a worker that would otherwise idle gets a further chunk ahead of need).
#: Two in flight computed 16 surrogates where the sequential test of the 10-minute benchmark
#: log's hover roll needed 10: the chunks queued ahead of the stop are wasted work when other
#: tasks wait for the workers.
CHUNKS_IN_FLIGHT = 1


def run_model_task(key: str, preset, path, phase: str, density: float, method: str) -> tuple[str, dict, float]:
    """The model's spectrum for one phase; top-level for worker processes.

    A parameter set under which the model cannot fly the phase (e.g. the rotors
    cannot lift the cable) gives ``{"reason": ...}`` instead of a spectrum.
    """
    from ..model import load_params, phase_spectrum

    t0 = time.perf_counter()
    params = load_params(preset=preset, path=path)
    try:
        ms = phase_spectrum(params, phase, density, method=method)
    except LogcheckError as exc:
        return key, {"reason": " ".join(str(exc).split())}, time.perf_counter() - t0
    out = ms.to_dict(history=True, parameters=False)
    return key, _jsonable(out), time.perf_counter() - t0


def run_spectrum_task(key: str, path, state: bytes, phase: str, density, preset, seed: int,
                      n_boot: int) -> tuple[str, dict, float]:
    """Measured and closed-loop model spectra of one phase (:func:`logcheck.spectrum_log.log_spectrum`);
    top-level for worker processes.

    ``state`` is the pickled ``(flight, segmentation)``, made in the caller before submission: the
    pool pickles arguments in a background thread, and the flight's caches fill while the main
    process goes on using it.
    """
    import pickle

    from ..spectrum_log import log_spectrum

    t0 = time.perf_counter()
    flight, segmentation = pickle.loads(state)
    try:
        ls = log_spectrum(path, phases=(phase,), cable_density_g_cm3=density, preset=preset, seed=seed,
                          n_boot=n_boot, flight=flight, segmentation=segmentation)
        out = ls.phases[0].to_dict()
        out["warnings"] = list(ls.warnings) + list(out.get("warnings") or [])
    except (LogcheckError, ValueError) as exc:
        out = {"phase": phase, "reason": " ".join(str(exc).split())}
    return key, _jsonable(out), time.perf_counter() - t0


def _tick(progress, stage, done, total) -> None:
    if progress is not None:
        progress(stage, done, total)


def _submit_chunk(pool, futs: dict, key: str, st: dict) -> None:
    """Submit the next surrogate chunk of the deferred estimate ``st``."""
    c = st["next"]
    a, b = st["bounds"][c], st["bounds"][c + 1]
    f = pool.submit(run_surrogate_chunk, key, c, st["plan"], list(range(a, b)))
    futs[f] = "chunk"
    st["futs"].append(f)
    st["next"] = c + 1


def _run_all(lle_tasks, model_tasks, jobs: int, progress, total, local_tasks=(), other_tasks=()):
    """Run every task; ``local_tasks`` may be a callable that makes them (called once the others
    are running, so that the main process chooses the local estimators while the workers work;
    ``total`` then counts the other tasks only).  ``other_tasks`` are ``(function, args)`` whose
    function returns ``(key, result, seconds)``; they are started first (they are the longest)."""
    # the other tasks (the longest) first, then the model's; each as (function, args)
    model_tasks = list(other_tasks) + [(run_model_task, tuple(mt)) for mt in model_tasks]
    splittable = any(len(t[1]) >= SPLIT_MIN_SAMPLES for t in lle_tasks)
    # the local tasks are made while the pool runs the others, when there is a pool and something to run
    deferred = callable(local_tasks) and jobs > 1 and bool(lle_tasks or model_tasks)
    count = _Count(progress, total)
    if callable(local_tasks) and not deferred:
        local_tasks = local_tasks()
        count.total += len(local_tasks)
    if not deferred:
        count.show()
    if jobs <= 1 or (count.total <= 1 and not splittable and not deferred):
        return _run_here(lle_tasks, model_tasks, local_tasks, count)
    return _run_in_pool(lle_tasks, model_tasks, local_tasks, count,
                        jobs if splittable or deferred else min(jobs, count.total), deferred)


class _Count:
    """The estimate stage's progress: tasks done of ``total``, shown through ``progress``."""

    def __init__(self, progress, total: int):
        self.progress, self.done, self.total = progress, 0, total

    def show(self) -> None:
        """Report the current count."""
        _tick(self.progress, "estimate", self.done, self.total)

    def one_done(self) -> None:
        """Count one more task done and report it."""
        self.done += 1
        self.show()


def _run_here(lle_tasks, model_tasks, local_tasks, count: _Count):
    """Run the tasks one after another in this process: model (and other) tasks, estimates, local estimators."""
    from ..stability import run_local_task

    results: dict[str, dict] = {}
    times: dict[str, float] = {}
    for fn, args in model_tasks:
        key, out, sec = fn(*args)
        results[key], times[key] = out, sec
        count.one_done()
    for key, x, dt, kw in lle_tasks:
        key, out, sec = run_lle_task(key, x, dt, kw)
        results[key], times[key] = out, sec
        count.one_done()
    for lt in local_tasks:
        key, out, sec = run_local_task(*lt)
        results[key], times[key] = out, sec
        count.one_done()
    return results, times


def _run_in_pool(lle_tasks, model_tasks, local_tasks, count: _Count, n_workers: int, deferred: bool):
    """Run the tasks in a pool of ``n_workers`` processes, long series' surrogates as chunks of their own.

    With ``deferred``, ``local_tasks`` is a callable, called here once the
    other tasks are submitted.
    """
    from concurrent.futures import FIRST_COMPLETED, wait

    from .._parallel import process_pool
    from ..stability import run_local_task

    if deferred:
        # The local stage runs here while the workers work: load its compiled neighbour search first, so
        # that the workers inherit it and a Ctrl-C never lands inside that import (an import interrupted
        # there made the interpreter exit by SIGINT after the clean exit 130).
        import scipy.spatial  # noqa: F401

    results: dict[str, dict] = {}
    times: dict[str, float] = {}
    chunks: dict[str, dict] = {}  # deferred estimates waiting for their surrogate chunks
    with process_pool(n_workers) as pool:
        # Longest tasks first (model spectra, then the longest series), so the pool's tail is short.
        # The surrogates of long series run as separate chunks (submitted when the estimate
        # itself is done), so a few long series do not leave workers idle at the end.
        # Results are keyed and each surrogate has its own seed, so the order changes nothing.
        futs = {pool.submit(fn, *args): "model" for fn, args in model_tasks}
        for key, x, dt, kw in sorted(lle_tasks, key=lambda t: -len(t[1])):
            futs[pool.submit(run_lle_task, key, x, dt, kw, len(x) >= SPLIT_MIN_SAMPLES)] = "lle"
        if deferred:
            local_tasks = local_tasks()
            count.total += len(local_tasks)
            count.show()
        for lt in sorted(local_tasks, key=lambda t: -sum(len(a) for a in t[1])):
            futs[pool.submit(run_local_task, *lt)] = "local"
        while futs:
            _fill_idle(pool, futs, chunks, n_workers)
            finished, _ = wait(list(futs), return_when=FIRST_COMPLETED)
            for fut in finished:
                kind = futs.pop(fut)
                res = fut.result()
                if kind in ("model", "local"):
                    key, out, sec = res
                elif kind == "lle":
                    key, out, sec, *rest = res
                    plan = rest[0] if rest else None
                    if plan is not None:
                        _start_chunks(pool, futs, chunks, key, out, plan, sec)
                        continue
                else:
                    done = _chunk_done(pool, futs, chunks, res)
                    if done is None:
                        continue
                    key, out, sec = done
                results[key], times[key] = out, sec
                count.one_done()
    return results, times


def _in_flight(st: dict) -> int:
    """Surrogate chunks of the deferred estimate ``st`` submitted and not finished."""
    return sum(not f.done() for f in st["futs"])


def _fill_idle(pool, futs: dict, chunks: dict, n_workers: int) -> None:
    """Give workers that would otherwise idle a surrogate chunk ahead of need.

    Only when fewer tasks are outstanding than there are workers (nothing else
    waits, so a chunk the sequential test turns out not to need costs no wall
    time); the estimate with the fewest chunks in flight goes first.
    """
    while len(futs) < n_workers:
        open_ = [(_in_flight(st), key) for key, st in chunks.items()
                 if st["next"] < st["n_chunks"]]
        if not open_:
            return
        _, key = min(open_)
        _submit_chunk(pool, futs, key, chunks[key])


def _start_chunks(pool, futs: dict, chunks: dict, key: str, est, plan, sec: float) -> None:
    """An estimate came back with its surrogate test deferred: split the test in chunks, start the first ones."""
    n = int(plan.n)
    bounds = list(range(0, n, SURROGATE_CHUNK)) + [n]
    st = {"est": est, "plan": plan, "lams": {}, "n_chunks": len(bounds) - 1, "sec": sec,
          "futs": [], "bounds": bounds, "next": 0}
    chunks[key] = st
    # CHUNKS_IN_FLIGHT per estimate: the sequential test of a non-significant exponent usually
    # ends after two or three, and a chunk not submitted costs nothing (idle workers get more).
    for _ in range(min(CHUNKS_IN_FLIGHT, st["n_chunks"])):
        _submit_chunk(pool, futs, key, st)


def _chunk_done(pool, futs: dict, chunks: dict, res):
    """Take in one finished surrogate chunk; ``(key, result, seconds)`` once its estimate's test is decided.

    ``None`` while the test needs more chunks (the next one is submitted) or
    when the test was already decided without this chunk.
    """
    key, c, lams, sec = res
    st = chunks.get(key)
    if st is None:  # a chunk still running when its test was already decided
        return None
    st["lams"][c] = lams
    st["sec"] += sec
    prefix = []  # the chunks done so far, in index order, up to the first missing one
    for i in range(st["n_chunks"]):
        if i not in st["lams"]:
            break
        prefix.extend(st["lams"][i])
    complete = len(st["lams"]) == st["n_chunks"]
    if not complete and st["plan"].stop_index(prefix) is None:
        if st["next"] < st["n_chunks"] and _in_flight(st) < CHUNKS_IN_FLIGHT:
            _submit_chunk(pool, futs, key, st)
        return None
    for f in st["futs"]:  # the sequential test is decided: drop the chunks not started
        if f in futs and f.cancel():
            del futs[f]
    out = _finish_deferred(st["est"], st["plan"], prefix)
    del chunks[key]
    return key, out, st["sec"]
