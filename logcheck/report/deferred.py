"""Figures drawn after the layout: specs, pending blocks and a process pool (both reports use this).

A report section asks for a figure by calling a stand-in (:data:`LAZY_FIGURES`, or
:class:`FigSpec` for any module-level figure function); the report keeps a
:class:`PendingFigure` and :func:`render_pending` draws them all at the end, in
worker processes when ``jobs > 1``, or leaves them drawing in an open pool
(:class:`FigureFuture`: read when first needed, so the PDF can be laid out
meanwhile).  Every figure is independent and deterministic, so the PNGs do not
depend on the number of workers.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from . import FigureBlock

__all__ = ["FigSpec", "LAZY_FIGURES", "PendingFigure", "FigureFuture", "render_pending", "resolve_jobs",
           "preload_matplotlib", "preloading_progress", "figure_pool"]


class FigSpec:
    """A figure to draw later (picklable): ``func(*args, **kwargs)`` with ``func`` a module-level function,
    by default ``logcheck.report.figures.<name>``."""

    __slots__ = ("name", "args", "kwargs", "func")

    def __init__(self, name, args, kwargs, func=None):
        self.name, self.args, self.kwargs, self.func = name, args, kwargs, func


class LazyFigures:
    """Stands in for :mod:`logcheck.report.figures`: each call returns a :class:`FigSpec`."""

    def __getattr__(self, name):
        def make(*args, **kwargs):
            return FigSpec(name, args, kwargs)

        return make


LAZY_FIGURES = LazyFigures()


@dataclass
class PendingFigure:
    spec: FigSpec
    caption: str
    alt: str | None
    dpi: int


def render_spec(spec: FigSpec, dpi: int):
    """Draw one figure and return ``(png, width_in, height_in)``; top-level for worker processes."""
    from . import figures as F

    fig = (spec.func or getattr(F, spec.name))(*spec.args, **spec.kwargs)
    w, h = fig.get_size_inches()
    return F.figure_png(fig, dpi=dpi), float(w), float(h)


class FigureFuture(FigureBlock):
    """A figure still being drawn in a worker: a :class:`~logcheck.report.FigureBlock` whose
    ``png``, ``width_in`` and ``height_in`` wait for the worker when first read (and then
    store it in ``store``, a :class:`~logcheck.report.figcache.FigureCache`, under ``key``)."""

    def __init__(self, future, caption: str, alt: str, dpi: int, store=None, key=None):
        self._future = future
        self._store, self._key = store, key
        self.caption, self.alt, self.dpi = caption, alt, dpi

    def _result(self):
        out = self._future.result()
        if self._store is not None:
            store, self._store = self._store, None
            store.put(self._key, *out)
        return out

    png = property(lambda self: self._result()[0])
    width_in = property(lambda self: self._result()[1])
    height_in = property(lambda self: self._result()[2])


def pending_figures(r) -> list:
    from . import Details

    pending = []
    for b in r.blocks:
        if isinstance(b, PendingFigure):
            pending.append(b)
        elif isinstance(b, Details):
            pending.extend(x for x in b.blocks if isinstance(x, PendingFigure))
    return pending


def swap_blocks(r, done: dict) -> None:
    from . import Details

    r.blocks = [done.get(id(b), b) for b in r.blocks]
    for b in r.blocks:
        if isinstance(b, Details):
            b.blocks = [done.get(id(x), x) for x in b.blocks]


def _drawn(p: PendingFigure, png: bytes, width_in: float, height_in: float) -> FigureBlock:
    """The figure block of the pending figure ``p`` once drawn."""
    return FigureBlock(png=png, caption=p.caption, alt=p.alt or p.caption, width_in=width_in, height_in=height_in,
                       dpi=p.dpi)


def render_pending(r, jobs: int | None, pool=None, cache=None):
    """Replace the report's pending figures by rendered :class:`~logcheck.report.FigureBlock`s.

    With ``jobs > 1`` (default: all cores) the figures are drawn in worker
    processes; each is independent and deterministic, so the PNGs are the same
    as in one process.  With ``pool`` (an open process pool) the figures are
    submitted to it in document order and the blocks become figures that wait
    for their worker when first read, so that the caller can lay out the PDF
    while the figures are drawn (:func:`write_report`).  With ``cache`` (a
    :class:`~logcheck.report.figcache.FigureCache`) figures drawn before with the
    same spec, code and versions are taken from it, and new ones are stored.
    """
    pending = pending_figures(r)
    keys: dict[int, str | None] = {}  # id(pending figure) -> its cache key
    if cache is not None and cache.enabled and pending:
        done = {}
        for p in pending:
            key = cache.key(p.spec, p.dpi)
            hit = cache.get(key)
            if hit is None:
                keys[id(p)] = key
                continue
            done[id(p)] = _drawn(p, *hit)
        swap_blocks(r, done)
        pending = [p for p in pending if id(p) not in done]
    else:
        cache = None
    if not pending:
        return r
    work = [(p.spec, p.dpi) for p in pending]
    if pool is not None:
        swap_blocks(r, {id(p): FigureFuture(pool.submit(render_spec, *w), p.caption, p.alt or p.caption, p.dpi,
                                            store=cache, key=keys.get(id(p)))
                         for p, w in zip(pending, work)})
        return r
    jobs = resolve_jobs(jobs)
    if jobs > 1 and len(work) >= 4:
        from .._parallel import process_pool

        preload_matplotlib()
        # Largest figures (most panels / points) first; results are put back in order.
        order = sorted(range(len(work)), key=lambda i: -len(repr(work[i][0].args)))
        with process_pool(min(jobs, len(work))) as pool:
            futs = {i: pool.submit(render_spec, *work[i]) for i in order}
            out = [futs[i].result() for i in range(len(work))]
    else:
        out = [render_spec(*w) for w in work]
    if cache is not None:
        for p, o in zip(pending, out):
            cache.put(keys.get(id(p)), *o)
    swap_blocks(r, {id(p): _drawn(p, *o) for p, o in zip(pending, out)})
    return r


def resolve_jobs(jobs: int | None) -> int:
    return (os.cpu_count() or 1) if jobs is None or int(jobs) <= 0 else int(jobs)


def preload_matplotlib() -> None:
    # Workers forked after this inherit matplotlib already imported.
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


def preloading_progress(progress, jobs: int | None):
    """Wrap the progress callback ``progress`` (or None) of an analysis that a report will follow.

    With more than one job the wrapper loads matplotlib into this process when the first
    estimate task has finished: the analysis' worker processes have been forked by then
    (a fork-context pool starts all of its workers with its first task), and the report's
    figure workers, forked later, inherit the module.  The import (0.6-0.7 s) then runs while
    the workers compute instead of before the first figure can start.  Same results; with
    one job the callback is passed on unchanged.
    """
    if resolve_jobs(jobs) <= 1:
        return progress
    state = {"loaded": False}

    def wrapped(stage, done, total, *args, **kwargs):
        if not state["loaded"] and stage == "estimate" and done >= 1:
            state["loaded"] = True
            preload_matplotlib()
        if progress is not None:
            progress(stage, done, total, *args, **kwargs)

    return wrapped


def figure_pool(stack, jobs: int | None):
    """``(jobs, pool)``: the resolved worker count and, when it is over 1, a process pool entered on ``stack``
    (an :class:`contextlib.ExitStack`) with matplotlib loaded first, so that the report's figures are drawn
    in it while its PDF is laid out (the PDF is written first and waits for a figure only when it reaches it)."""
    jobs = resolve_jobs(jobs)
    if jobs <= 1:
        return jobs, None
    from .._parallel import LazyPool

    preload_matplotlib()
    return jobs, stack.enter_context(LazyPool(jobs))  # started by the first figure not taken from a cache
