"""One flight log -> per flight, phase and channel Lyapunov exponents, the model's prediction, and a report.

Pipeline (:func:`analyze_log`)
------------------------------
1. :func:`logcheck.read_log` reads the log into a :class:`~logcheck.flight.Flight`.
2. :func:`logcheck.phases.segment` (or a manual override file) splits it into
   flights and phases (takeoff, hover, landing, maneuver, ground).
3. For each flight and each takeoff / hover / landing phase, each channel
   ``x, y, z`` (position, m, north/east/up) and ``roll, pitch, yaw`` (rad) is
   cut to the phase, cleared of NaNs and sample-and-hold repeats, resampled to
   a uniform grid at its *native* rate (:func:`logcheck.lyapunov.resample_uniform`)
   and preprocessed as :data:`DEFAULT_PREPROCESSING` says (yaw is unwrapped
   first).  The choices are justified in ``docs/analysis.md``.
4. :func:`logcheck.lyapunov.estimate_lle` gives the largest exponent (Rosenstein),
   its block-bootstrap CI and a surrogate p-value; when no estimate is possible
   the channel gets ``lambda_max = None`` and a ``reason``.
5. :func:`logcheck.model.phase_spectrum` gives the tethered-UAV model's spectrum
   for the same cable density, phase and parameter set; the flight is compared
   with it channel by channel.

The (phase, channel) estimates and the three model spectra are independent
tasks; ``jobs > 1`` runs them in a process pool.  Each task's random seed is
derived from the base seed and the task's key (:func:`task_seed`), so the
numbers do not depend on ``jobs`` or on scheduling order.

Public API
----------
``AnalysisOptions``            everything that changes the numbers (``to_dict()``/``from_dict()``)
``analyze_log(path, options=None, progress=None) -> AnalysisResult``
``analyze_flight(flight, options=None, progress=None, input_info=None) -> AnalysisResult``
``AnalysisResult``             ``to_dict()`` is the ``results.json`` content (strict JSON), ``from_dict()`` reads it
``FlightResult``, ``PhaseResult``, ``ChannelResult``, ``ModelPrediction``, ``ChannelComparison``, ``Summary``
                               its parts (:mod:`.result`)
``logcheck.report.analysis_report.build_report(result)``  the report, from an ``AnalysisResult`` or its dict
``logcheck.report.analysis_report.write_report(result, outdir, formats=("html","pdf","json"), force=False)``
``exponent_rows(result)`` / ``model_rows(result)``   CSV tables (see :mod:`logcheck.report.tables`)
``CHANNELS``, ``ANALYSED_PHASES``, ``DEFAULT_PREPROCESSING``, ``PREPROCESSING_METHODS``

``progress``, when given, is called as ``progress(stage, done, total)`` with
``stage`` in ``"read", "segment", "estimate", "report"``.


Package layout (each module one step; imports only from modules listed before it):

* :mod:`.options` -- :class:`AnalysisOptions` (everything that changes the numbers);
* :mod:`.result` -- :class:`AnalysisResult` (``to_dict()`` is ``results.json``) and its bounds;
* :mod:`.channel` -- one channel of one phase for the per-phase linear-region estimate;
* :mod:`.cable` -- where the cable density comes from;
* :mod:`.tasks` -- the task functions run by worker processes and their scheduler;
* :mod:`.local` -- choosing and assembling the pooled local-stability cells;
* :mod:`.run` -- :func:`analyze_log` / :func:`analyze_flight`.

The report of an analysis is assembled in :mod:`logcheck.report.analysis_report`
(``build_report``, ``write_report``), above this package.
"""

from __future__ import annotations

from ..series import DEFAULT_PREPROCESSING, PREPROCESSING_METHODS, preprocess
from ..vocabulary import ALL_CHANNELS, ANALYSED_PHASES, CHANNELS, EXTRA_CHANNELS
from .cable import resolve_cable_density
from .channel import channel_series, prepare_channel
from .options import LINEAR_REGION_MIN_SAMPLES, AnalysisOptions, ProgressFn, resolve_jobs
from .result import (SCHEMA, AnalysisResult, ChannelComparison, ChannelResult, FlightResult, ModelPrediction,
                     PhaseResult, Summary)
from .run import analyze_flight, analyze_log
from .tasks import run_lle_task, run_model_task, run_spectrum_task, run_surrogate_chunk, task_seed

__all__ = [
    "ALL_CHANNELS",
    "CHANNELS",
    "EXTRA_CHANNELS",
    "ANALYSED_PHASES",
    "DEFAULT_PREPROCESSING",
    "PREPROCESSING_METHODS",
    "LINEAR_REGION_MIN_SAMPLES",
    "SCHEMA",
    "AnalysisOptions",
    "AnalysisResult",
    "ChannelComparison",
    "ChannelResult",
    "FlightResult",
    "ModelPrediction",
    "PhaseResult",
    "Summary",
    "ProgressFn",
    "analyze_log",
    "analyze_flight",
    "task_seed",
    "preprocess",
    "channel_series",
    "prepare_channel",
    "resolve_cable_density",
    "resolve_jobs",
    "run_lle_task",
    "run_model_task",
    "run_spectrum_task",
    "run_surrogate_chunk",
]
