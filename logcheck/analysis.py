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
``AnalysisResult``             ``to_dict()`` is the ``results.json`` content (strict JSON)
``build_report(result) -> logcheck.report.Report``   from an ``AnalysisResult`` or its dict
``write_report(result, outdir, formats=("html","pdf","json"), force=False) -> list[Path]``
``exponent_rows(result)`` / ``model_rows(result)``   CSV tables (see :mod:`logcheck.report.tables`)
``CHANNELS``, ``ANALYSED_PHASES``, ``DEFAULT_PREPROCESSING``, ``PREPROCESSING_METHODS``

``progress``, when given, is called as ``progress(stage, done, total)`` with
``stage`` in ``"read", "segment", "estimate", "report"``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import warnings as _warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

from ._hashing import file_sha256
from .errors import LogcheckError, input_error

__all__ = [
    "CHANNELS",
    "ANALYSED_PHASES",
    "DEFAULT_PREPROCESSING",
    "PREPROCESSING_METHODS",
    "SCHEMA",
    "AnalysisOptions",
    "AnalysisResult",
    "analyze_log",
    "analyze_flight",
    "build_report",
    "write_report",
    "task_seed",
    "preprocess",
    "channel_series",
    "resolve_cable_density",
]

SCHEMA = "logcheck.analysis/2"

from .series import (  # noqa: E402  (re-exported: the per-phase series rules live in one place)
    DEFAULT_PREPROCESSING,
    HOLD_FRACTION,
    HOLD_REGULARITY,
    PREPROCESSING_METHODS,
    PREPROCESSING_WHY as _PREPROCESSING_WHY,
    preprocess,
)
from .series import native_dt as _native_dt  # noqa: E402
from .series import regular_holds as _regular_holds  # noqa: E402
from .vocabulary import ALL_CHANNELS, ANALYSED_PHASES, CHANNEL_UNITS as _UNITS, CHANNELS, EXTRA_CHANNELS  # noqa: E402

#: (Flight table attribute, column) of each channel of the per-phase linear-region estimate.
_SOURCES = {
    "x": ("position", "x_m"),
    "y": ("position", "y_m"),
    "z": ("position", "z_m"),
    "roll": ("attitude", "roll_rad"),
    "pitch": ("attitude", "pitch_rad"),
    "yaw": ("attitude", "yaw_rad"),
}
#: Fewest uniform samples of one phase for the automatic linear-region estimate (lambda_max) of that phase alone.
LINEAR_REGION_MIN_SAMPLES = 500
#: Points kept in the JSON for displacement and timeline curves.
MAX_CURVE_POINTS = 500
MAX_TIMELINE_POINTS = 1500
#: Model exponents smaller than this (1/s) in magnitude are treated as zero in the comparison.
MODEL_ZERO = 1e-6
#: Bound on log messages shown in the report.
MAX_LOG_MESSAGES = 300
MAX_MESSAGE_CHARS = 300

ProgressFn = Callable[[str, int, int], None]


# ----------------------------------------------------------------------------- options


def _file_digest(path: str | None) -> str | None:
    if not path:
        return None
    try:
        return file_sha256(path)
    except OSError:
        return None


@dataclass
class AnalysisOptions:
    """Everything that changes the numbers of an analysis.

    Attributes
    ----------
    cable_density_g_cm3 : float, optional
        Cable density (g/cm^3).  Default: from ``cable_path``, else the log's
        ``*.truth.json`` sidecar, else the model preset's default (with a warning).
    cable_path : str, optional
        TOML file describing the cable (``density_g_cm3`` at top level or in ``[cable]``).
    params_preset, params_path : str, optional
        Model parameter set (:func:`logcheck.model.load_params`).
    phases_override : str, optional
        TOML file with manual phase boundaries (:func:`logcheck.phases.load_override`).
    seed : int
        Base seed; each task derives its own (:func:`task_seed`).
    n_surrogates, n_boot : int
        Surrogates for the rank test (19 gives a one-sided test at alpha = 0.05)
        and bootstrap resamples for the CI.
    lag, embedding_dimension, theiler : int, optional
        Force the embedding; default: chosen per series by the estimator.
    model : bool
        Compute the model's prediction.
    model_method : str
        ``"spectrum"`` (Benettin/QR) or ``"paper"``.
    preprocessing : dict, optional
        Per-channel override of :data:`DEFAULT_PREPROCESSING`.
    use_truth_sidecar : bool
        Read the cable density from ``<log>.truth.json`` when present.
    min_samples : int
        Fewest pooled reference points (pairs of neighbours that both reach the
        short horizon, for the chosen m and horizon) a local-stability estimate
        needs; fewer get a reason saying how many there are.
    linear_region_min_samples : int
        Fewest uniform samples of one phase for its own automatic linear-region
        estimate (``lambda_max`` of the per-phase entry, the estimator's ``min_n``).
    local_surrogates : int, optional
        Surrogates per null (IAAFT and AR-residual) of each local-stability
        estimate; default by pooled size (:data:`logcheck.stability.SURROGATE_STEPS`).
    estimator_config : str or dict, optional
        TOML (or an earlier ``results.json``), or the dict itself (``{phase: {channel:
        choice}}``, as ``compare`` passes it), fixing the local-stability
        parameters per (phase, channel) (:func:`logcheck.stability.read_estimator_config`).
    segment : dict, optional
        Segmentation thresholds (:class:`logcheck.phases.SegmentParams` keys).
    spectrum : bool
        Also measure the Lyapunov spectrum in the logged state space per phase and
        set it against the closed-loop model's spectrum for the log's cable
        (:func:`logcheck.spectrum_log.log_spectrum`; ``results.json`` key
        ``spectrum``).  Off by default: the closed-loop model costs 5-15 s per phase.
    jobs : int
        Worker processes for the per-(phase, channel) tasks (0 or None: all
        cores).  Does not change the numbers, so it is not part of :meth:`to_dict`.
    """

    cable_density_g_cm3: float | None = None
    cable_path: str | None = None
    params_preset: str | None = None
    params_path: str | None = None
    phases_override: str | None = None
    seed: int = 0
    n_surrogates: int = 19
    n_boot: int = 200
    lag: int | None = None
    embedding_dimension: int | None = None
    theiler: int | None = None
    model: bool = True
    model_method: str = "spectrum"
    preprocessing: dict[str, str] | None = None
    use_truth_sidecar: bool = True
    min_samples: int = 10
    linear_region_min_samples: int = LINEAR_REGION_MIN_SAMPLES
    local_surrogates: int | None = None
    estimator_config: str | dict | None = None
    segment: dict[str, Any] | None = None
    spectrum: bool = False
    jobs: int = 1

    def __post_init__(self) -> None:
        if self.cable_density_g_cm3 is not None:
            d = float(self.cable_density_g_cm3)
            if not (math.isfinite(d) and 0.0 < d < 25.0):
                raise LogcheckError(f"--cable-density: {self.cable_density_g_cm3!r} is not a plausible density in g/cm^3")
            self.cable_density_g_cm3 = d
        for name in ("n_surrogates", "n_boot"):
            v = int(getattr(self, name))
            if v < 0 or v > 10_000:
                raise LogcheckError(f"{name}: {v} is out of range (0..10000)")
            setattr(self, name, v)
        for name, lo, hi in (("min_samples", 1, 10_000_000), ("linear_region_min_samples", 2, 10_000_000)):
            v = int(getattr(self, name))
            if not lo <= v <= hi:
                raise LogcheckError(f"{name}: {v} is out of range ({lo}..{hi})")
            setattr(self, name, v)
        if self.local_surrogates is not None:
            v = int(self.local_surrogates)
            if not 0 <= v <= 999:
                raise LogcheckError(f"local_surrogates: {v} is out of range (0..999)")
            self.local_surrogates = v
        self.jobs = resolve_jobs(self.jobs)
        if self.preprocessing:
            bad = {k: v for k, v in self.preprocessing.items()
                   if k not in ALL_CHANNELS or v not in PREPROCESSING_METHODS}
            if bad:
                raise LogcheckError(f"preprocessing: unknown channel or method in {bad} "
                                    f"(channels {', '.join(ALL_CHANNELS)}; methods {', '.join(PREPROCESSING_METHODS)})")

    def channel_preprocessing(self) -> dict[str, str]:
        out = dict(DEFAULT_PREPROCESSING)
        out.update(self.preprocessing or {})
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of everything that changes the numbers (input files by content hash too)."""
        d = asdict(self)
        d.pop("jobs")
        d["preprocessing"] = self.channel_preprocessing()
        d["cable_sha256"] = _file_digest(self.cable_path)
        d["params_sha256"] = _file_digest(self.params_path)
        d["phases_override_sha256"] = _file_digest(self.phases_override)
        d["estimator_config_sha256"] = (None if isinstance(self.estimator_config, dict)
                                        else _file_digest(self.estimator_config))
        return d

    @classmethod
    def from_dict(cls, d: dict | None) -> "AnalysisOptions":
        """Inverse of :meth:`to_dict` (unknown keys are ignored)."""
        d = dict(d or {})
        names = set(cls.__dataclass_fields__)
        kw = {k: v for k, v in d.items() if k in names}
        if isinstance(kw.get("preprocessing"), dict):
            kw["preprocessing"] = {k: v for k, v in kw["preprocessing"].items() if DEFAULT_PREPROCESSING.get(k) != v} or None
        return cls(**kw)


# ----------------------------------------------------------------------------- result


@dataclass
class AnalysisResult:
    """The analysis of one log; :meth:`to_dict` is the ``results.json`` layout (schema ``logcheck.analysis/2``)."""

    data: dict[str, Any] = field(default_factory=dict)
    #: Wall-clock seconds per stage (``read``, ``segment``, ``estimate``) and per task
    #: (``tasks_cpu_s``).  Kept out of :meth:`to_dict` so that ``results.json`` is reproducible.
    timings: dict[str, Any] = field(default_factory=dict)

    @property
    def flights(self) -> list[dict]:
        return self.data.get("flights", [])

    @property
    def summary(self) -> dict:
        return self.data.get("summary", {})

    @property
    def warnings(self) -> list[str]:
        return list(self.data.get("summary", {}).get("warnings", []))

    def to_dict(self) -> dict[str, Any]:
        from ._jsonutil import to_jsonable

        return to_jsonable(self.data)

    @classmethod
    def from_dict(cls, d: dict) -> "AnalysisResult":
        if d.get("schema") != SCHEMA:
            raise LogcheckError(f"results: schema {d.get('schema')!r} is not {SCHEMA}")
        return cls(data=d)

    def phase(self, flight: int, phase: str, occurrence: int = 0) -> dict | None:
        """The ``occurrence``-th phase called ``phase`` in flight ``flight`` (or None)."""
        k = 0
        for f in self.flights:
            if f.get("index") != flight:
                continue
            for p in f.get("phases", []):
                if p.get("phase") == phase:
                    if k == occurrence:
                        return p
                    k += 1
        return None


# ----------------------------------------------------------------------------- helpers


def task_seed(base_seed: int, key: str) -> int:
    """A 32-bit seed from the base seed and a task key; identical in every process."""
    h = hashlib.sha256(f"{int(base_seed)}:{key}".encode()).digest()
    return int.from_bytes(h[:4], "little")


def _decimate(n: int, limit: int):
    import numpy as np

    if n <= limit:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, limit).round().astype(int))


def _finite_float(v) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _table_column(flight, attr: str, col: str):
    """``(t, x)`` numpy arrays of one Flight column (empty when absent)."""
    from .logs.channels import tidy_column

    return tidy_column(flight, attr, col)


def channel_series(flight, channel: str, start_s: float, end_s: float):
    """Raw ``(t, x)`` of ``channel`` within ``[start_s, end_s]``, finite and time-sorted, yaw unwrapped.

    Duplicate timestamps keep their last value.
    """
    import numpy as np

    attr, col = _SOURCES[channel]
    t, x = _table_column(flight, attr, col)
    if channel == "yaw" and x.size:
        ok = np.isfinite(x)
        # Unwrap over the whole log (so a phase starting near +-pi has no jump).
        x = x.copy()
        x[ok] = np.unwrap(x[ok])
    from .logs.channels import clean_samples

    sel = (t >= start_s) & (t <= end_s)
    return clean_samples(t[sel], x[sel])


def _uniform(t, x):
    """Resample to a uniform grid at the native rate (median interval) with the Lyapunov module's resampler."""
    from .lyapunov import resample_uniform

    tu, xu, info = resample_uniform(t, x)
    return tu, xu, float(info["dt"]), info


def prepare_channel(flight, channel: str, start_s: float, end_s: float, method: str,
                    min_samples: int = 500) -> dict:
    """Cut, clean, resample and preprocess one channel for one phase.

    Returns a dict with ``x`` (the series for the estimator, or None), ``dt``,
    ``n_raw``, ``hold_removed``, ``preprocessing`` and ``reason`` (None when ``x`` is usable).
    """
    import numpy as np

    label = method if channel != "yaw" else f"unwrap+{method}"
    info: dict[str, Any] = {"x": None, "dt": None, "n_raw": 0, "hold_removed": 0, "preprocessing": label,
                            "reason": None}
    attr, col = _SOURCES[channel]
    t_all, x_all = _table_column(flight, attr, col)
    if x_all.size == 0 or not np.isfinite(x_all).any():
        what = "horizontal position (no GPS fix or no position source)" if channel in ("x", "y") else f"{col}"
        info["reason"] = f"the log has no {what}"
        return info
    t, x = channel_series(flight, channel, start_s, end_s)
    info["n_raw"] = int(t.size)
    if t.size < 2:
        what = "horizontal position (GPS)" if channel in ("x", "y") else channel
        info["reason"] = f"no {what} samples in this phase"
        return info
    rep = np.r_[False, x[1:] == x[:-1]]
    if t.size > 2 and rep.mean() > HOLD_FRACTION and _regular_holds(rep):
        # Sample-and-hold upsampling: keep the instants where the value changes.
        keep = ~rep
        info["hold_removed"] = int(rep.sum())
        t, x = t[keep], x[keep]
    elif t.size > 2 and rep.mean() > HOLD_FRACTION:
        info["repeats_kept"] = int(rep.sum())  # irregular repeats: quantisation of a slow signal, not a hold
    if t.size < 2 or np.ptp(x) == 0:
        info["reason"] = f"{channel} is constant in this phase (nothing to analyse)"
        return info
    dt_native = _native_dt(t)
    n_uniform = 0 if dt_native is None else int((t[-1] - t[0]) / dt_native + 1e-9) + 1
    if dt_native is None or n_uniform < max(min_samples, 2):
        rate = "" if dt_native is None else f" at the native {1.0 / dt_native:.3g} Hz"
        need = "" if dt_native is None else f", i.e. a phase of at least {max(min_samples, 2) * dt_native:.0f} s"
        info["reason"] = (f"phase too short for {channel}: {n_uniform} samples{rate} "
                          f"(the estimator needs at least {min_samples}{need})")
        info["dt"] = dt_native
        info["n"] = n_uniform
        return info
    _, xu, dt, rinfo = _uniform(t, x)
    info["resample_gaps"] = int(rinfo.get("n_gaps", 0))
    y = preprocess(xu, method)
    info.update(x=y, dt=dt)
    if not np.isfinite(y).all() or np.ptp(y) == 0:
        info.update(x=None, reason=f"{channel} has no variation after {label}")
    return info


# ----------------------------------------------------------------------------- tasks (worker side)


def _est_to_dict(est) -> dict:
    d = dict(est.to_dict(curves=False, versions=False))
    for name in ("lambda_max", "ci_low", "ci_high", "stderr", "lag", "embedding_dimension", "theiler_window",
                 "fit_range", "r_squared", "surrogate_p", "n", "dt", "reason", "fit_start", "fit_end", "warnings",
                 "sensitivity"):
        if hasattr(est, name):
            d[name] = getattr(est, name)
    for name in ("times", "divergence"):
        v = getattr(est, name, None)
        d[name] = None if v is None else [float(a) for a in v]
    return d


def run_lle_task(key: str, x, dt: float, kwargs: dict, defer: bool = False):
    """Estimate one exponent; top-level so that it runs in a worker process.

    Returns ``(key, out, seconds)`` with ``out`` the result dict.  With
    ``defer`` the surrogate test is left for :func:`run_surrogate_chunk`: the
    return value is then ``(key, estimate, seconds, plan)`` when there is a test
    to run (finish with :func:`_finish_deferred`), else as without ``defer``
    plus ``None``.
    """
    from .lyapunov import estimate_lle

    t0 = time.perf_counter()
    try:
        est = estimate_lle(x, dt, defer_surrogates=defer, **kwargs)
        plan = est.surrogate_plan
        if defer and plan is not None:
            est.surrogate_plan = None
            return key, est, time.perf_counter() - t0, plan
        out = _jsonable(_est_to_dict(est))  # NaN -> None: "no value" has one spelling downstream
    except (LogcheckError, ValueError) as exc:
        out = {"lambda_max": None, "reason": f"no estimate: {' '.join(str(exc).split())}"}
    sec = time.perf_counter() - t0
    return (key, out, sec, None) if defer else (key, out, sec)


def run_surrogate_chunk(key: str, chunk: int, plan, indices) -> tuple[str, int, list, float]:
    """Exponents of the surrogates ``indices`` of one deferred estimate; top-level for worker processes."""
    from .lyapunov.estimate import surrogate_exponents

    t0 = time.perf_counter()
    lams = surrogate_exponents(plan, indices)
    return key, chunk, lams, time.perf_counter() - t0


def _finish_deferred(est, plan, lams) -> dict:
    from .lyapunov.estimate import finish_surrogate_test

    finish_surrogate_test(est, lams, plan)
    return _jsonable(_est_to_dict(est))


#: Series at least this long have their surrogates spread over the worker pool
#: (in chunks of about ``SURROGATE_CHUNK`` surrogates) when ``jobs > 1``.
SPLIT_MIN_SAMPLES = 2000
SURROGATE_CHUNK = 5
#: Bootstrap resamples of the measured state-space spectrum in ``analyze --spectrum``.
SPECTRUM_BOOT = 200
#: Surrogate chunks of one estimate queued at a time (more are queued as the test goes on).
CHUNKS_IN_FLIGHT = 2


def run_model_task(key: str, preset, path, phase: str, density: float, method: str) -> tuple[str, dict, float]:
    """The model's spectrum for one phase; top-level for worker processes.

    A parameter set under which the model cannot fly the phase (e.g. the rotors
    cannot lift the cable) gives ``{"reason": ...}`` instead of a spectrum.
    """
    from .model import load_params, phase_spectrum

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

    from .spectrum_log import log_spectrum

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


def _jsonable(obj):
    from ._jsonutil import to_jsonable

    return to_jsonable(obj)


# ----------------------------------------------------------------------------- cable density


def _find_density(obj, depth: int = 0) -> float | None:
    if depth > 4 or not isinstance(obj, dict):
        return None
    for k in ("density_g_cm3", "cable_density_g_cm3"):
        if k in obj:
            v = _finite_float(obj[k])
            if v is not None:
                return v
    if "density_kg_m3" in obj:  # the model's [cable] layout
        v = _finite_float(obj["density_kg_m3"])
        if v is not None:
            return v / 1000.0
    for k in ("cable", "truth", "mission"):
        if isinstance(obj.get(k), dict):
            v = _find_density(obj[k], depth + 1)
            if v is not None:
                return v
    return None


def truth_sidecar(path: Path) -> Path | None:
    """``<log>.truth.json`` or ``<stem>.truth.json`` beside the log, if present."""
    for cand in (path.with_name(path.name + ".truth.json"), path.with_suffix(".truth.json")):
        if cand.is_file():
            return cand
    return None


def _read_toml(path: str) -> dict:
    from ._toml import read_toml

    return read_toml(path, error=LogcheckError)


def _default_density(params) -> float | None:
    for attr in ("cable_density_g_cm3", "density_g_cm3"):
        v = _finite_float(getattr(params, attr, None))
        if v is not None:
            return v
    cable = getattr(params, "cable", None)
    if cable is not None:
        for attr in ("density_g_cm3", "cable_density_g_cm3"):
            v = _finite_float(getattr(cable, attr, None))
            if v is not None:
                return v
    try:
        return _find_density(params.to_dict())
    except Exception:  # noqa: BLE001
        return None


def resolve_cable_density(options: AnalysisOptions, log_path: Path | None, params=None) -> dict:
    """Where the cable density comes from: ``{"density_g_cm3", "source", "detail", "warning"}``.

    Order: ``options.cable_density_g_cm3`` (``"cli"``), ``options.cable_path``
    (``"toml"``), the log's truth sidecar (``"truth"``), the parameter set's
    default (``"default"``, with a warning).
    """
    if options.cable_density_g_cm3 is not None:
        return {"density_g_cm3": options.cable_density_g_cm3, "source": "cli", "detail": "--cable-density"}
    if options.cable_path:
        d = _read_toml(options.cable_path)
        v = _find_density(d)
        if v is None or not (0 < v < 25):
            raise input_error(options.cable_path, "no plausible density_g_cm3 (top level or in [cable])")
        out = {"density_g_cm3": v, "source": "toml", "detail": os.path.basename(options.cable_path)}
        cable = d.get("cable", d)
        for k in ("name", "length_m", "cross_section_m2", "material"):
            if k in cable:
                out[k] = cable[k]
        return out
    if options.use_truth_sidecar and log_path is not None:
        side = truth_sidecar(log_path)
        if side is not None:
            try:
                if side.stat().st_size > (4 << 20):
                    raise ValueError("too large")
                v = _find_density(json.loads(side.read_text(encoding="utf-8")))
            except (OSError, ValueError) as exc:
                v = None
                warn = f"{side.name}: ignored ({exc})"
            else:
                warn = None if v is not None else f"{side.name}: has no cable density"
            if v is not None:
                return {"density_g_cm3": v, "source": "truth", "detail": side.name}
            if warn:
                _warnings.warn(warn)
    v = _default_density(params) if params is not None else None
    return {
        "density_g_cm3": v,
        "source": "default",
        "detail": "model parameter set",
        "warning": ("no cable density given (--cable-density, --cable, or a truth sidecar): "
                    f"using the model parameter set's default {v if v is not None else 'unknown'} g/cm^3"),
    }


# ----------------------------------------------------------------------------- the analysis


def _phase_list(seg_flight) -> list:
    return list(getattr(seg_flight, "phases", []) or [])


def _attr(obj, name, default=None):
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _displacement(flight, start_s: float, end_s: float, origin_s: float, limit: int) -> dict:
    """x/y (m) from the position at ``origin_s`` over ``[start_s, end_s]``, decimated to ``limit`` points."""
    import numpy as np

    t, x = _table_column(flight, "position", "x_m")
    _, y = _table_column(flight, "position", "y_m")
    if t.size == 0 or not (np.isfinite(x) & np.isfinite(y)).any():
        return {"t_s": [], "x_m": [], "y_m": [], "origin_s": origin_s, "reason": "no horizontal position in this log"}
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(t)
    t, x, y = t[ok], x[ok], y[ok]
    i0 = int(np.searchsorted(t, origin_s))
    i0 = min(i0, t.size - 1)
    x0, y0 = x[i0], y[i0]
    sel = (t >= start_s) & (t <= end_s)
    t, x, y = t[sel], x[sel] - x0, y[sel] - y0
    if t.size == 0:
        return {"t_s": [], "x_m": [], "y_m": [], "origin_s": origin_s, "reason": "no position samples in this span"}
    keep = _decimate(t.size, limit)
    stats = {
        "x_range_m": float(np.ptp(x)), "y_range_m": float(np.ptp(y)),
        "x_rms_m": float(np.sqrt(np.mean((x - x.mean()) ** 2))), "y_rms_m": float(np.sqrt(np.mean((y - y.mean()) ** 2))),
        "max_horizontal_m": float(np.max(np.hypot(x, y))),
    }
    return {"t_s": t[keep].tolist(), "x_m": x[keep].tolist(), "y_m": y[keep].tolist(), "origin_s": float(origin_s),
            **stats}


def _log_messages(flight) -> list[dict]:
    """MSG / STATUSTEXT texts (bounded)."""
    import numpy as np

    out = []
    msgs = getattr(flight, "messages", {}) or {}
    for typ, col in (("MSG", "Message"), ("STATUSTEXT", "text")):
        df = msgs.get(typ)
        if df is None or not hasattr(df, "columns") or col not in df.columns:
            continue
        t = np.asarray(df.index, dtype=float)
        for ti, v in zip(t[:MAX_LOG_MESSAGES], df[col].tolist()[:MAX_LOG_MESSAGES]):
            s = v.decode("utf-8", "replace") if isinstance(v, (bytes, bytearray)) else str(v)
            s = s.replace("\x00", "").strip()[:MAX_MESSAGE_CHARS]
            out.append({"time_s": _finite_float(ti), "type": typ, "text": s})
    out.sort(key=lambda m: (m["time_s"] is None, m["time_s"] or 0.0))
    return out[:MAX_LOG_MESSAGES]


def _compare_channel(fl: dict, model_value) -> dict:
    lam, lo, hi = fl.get("lambda_max"), fl.get("ci_low"), fl.get("ci_high")
    mv = _finite_float(model_value)
    out: dict[str, Any] = {"flight": lam, "ci_low": lo, "ci_high": hi, "surrogate_p": fl.get("surrogate_p"),
                           "model": mv, "difference": None, "ratio": None, "model_in_ci": None, "same_sign": None}
    if lam is None or mv is None:
        out["reason"] = fl.get("reason") if lam is None else "no model value for this channel"
        return out
    out["difference"] = lam - mv
    if lo is not None and hi is not None:
        out["model_in_ci"] = bool(lo <= mv <= hi)
    if abs(mv) < MODEL_ZERO:
        # Numerically zero (the paper's lambda(theta), lambda(psi) ~ 1e-8): a ratio or a sign means nothing.
        out["note"] = f"model value numerically zero (|lambda| < {MODEL_ZERO:g} 1/s)"
    else:
        out["ratio"] = lam / mv
        out["same_sign"] = bool((lam > 0) == (mv > 0))
    return out


def _local_stage(flight, seg_flights, opts: AnalysisOptions, prep: dict):
    """Local-stability tasks of a log: ``(tasks, plan, choices)`` (see :mod:`logcheck.stability`)."""
    from .logs.channels import log_channels
    from .stability import (choose_estimators, collect_segments, local_tasks, parse_estimator_config,
                            read_estimator_config)

    channels = log_channels(flight)
    segsets = collect_segments(channels, seg_flights)
    if isinstance(opts.estimator_config, dict):  # inline (compare passes the choices shared by all groups)
        config = parse_estimator_config(opts.estimator_config, "estimator_config")
    else:
        config = read_estimator_config(opts.estimator_config) if opts.estimator_config else None
    choices = choose_estimators(segsets, prep, config, opts.min_samples)
    tasks, plan = local_tasks(segsets, choices, prep, seed_for=lambda k: task_seed(opts.seed, k),
                              n_boot=opts.n_boot, n_surrogates=opts.local_surrogates,
                              workers=1 if opts.jobs > 1 else -1)
    for key, entry in plan.items():
        data = channels.get(key[1])
        entry["native_rate_hz"] = None if data is None else data.rate_hz
        entry["has_data"] = data is not None and len(data.t) > 1
    return tasks, plan, choices


def _spectrum_out(opts: AnalysisOptions, tasks, results: dict, density) -> dict:
    """The ``spectrum`` entry of results.json: per phase, measured against closed-loop model."""
    if not opts.spectrum:
        return {"requested": False, "reason": "not requested (analyze --spectrum)", "phases": {}}
    phases = {}
    for _, args in tasks:
        key = args[0]
        phases[key.split("/", 1)[1]] = results.get(key) or {"reason": "the spectrum task gave no result"}
    out = {"requested": True, "density_g_cm3": density, "phases": phases,
           "definition": "measured: Lyapunov spectrum of the logged rigid-body state (local linear maps on nearest "
                         "neighbours, QR; every occurrence of the phase pooled); model_closed_loop: spectrum of the "
                         "tethered model flown by the ArduCopter-like controller (Benettin/QR), sorted"}
    if not phases:
        out["reason"] = "no takeoff, hover or landing phase"
    return out


def _no_local_reason(entry: dict, phase: str, ch: str) -> str:
    if not entry.get("has_data"):
        return f"the log has no {ch} data"
    if entry["n_segments"] == 0:
        return f"no usable {ch} samples in any {phase} phase"
    notes = "; ".join(entry.get("notes") or [])
    return f"no {ch} series could be prepared for the {phase} phases" + (f" ({notes})" if notes else "")


def _local_cell(entry: dict, results: dict, key: str | None, phase: str, ch: str) -> dict:
    from .stability import cell

    if key is None:
        reason = _no_local_reason(entry, phase, ch)
        choice = entry.get("choice")
        est = {"lambda_s": None, "lambda_s_ci": None, "lambda_l": None, "lambda_l_ci": None, "lambda_max": None,
               "reason": reason, "reason_s": reason, "reason_l": reason,
               "horizon_s_s": None if choice is None else list(choice.horizon_s),
               "horizon_l_s": None if choice is None else list(choice.horizon_l),
               "n_segments": entry["n_segments"], "n_segments_used": 0, "n_reference_points": 0,
               "rate_hz": None if choice is None else 1.0 / choice.dt, "surrogate_p": None, "n_surrogates": 0}
    else:
        est = results.get(key) or {"lambda_s": None, "reason": "the estimator gave no value and no reason"}
    out = cell(entry, est, _UNITS[ch])
    out["native_rate_hz"] = entry.get("native_rate_hz")
    return out


#: Local-stability fields renamed when merged into a per-phase channel entry, whose own
#: ``surrogate_p``, ``reason`` and ``lambda_max`` belong to the linear-region estimate of that phase.
_LOCAL_RENAME = {"surrogate_p": "lambda_s_p", "q_value": "lambda_s_q", "significant": "lambda_s_significant",
                 "fdr": "lambda_s_fdr", "n_surrogates": "lambda_s_n_surrogates", "surrogate_p_iaaft": "lambda_s_p_iaaft",
                 "surrogate_p_ar": "lambda_s_p_ar", "divergence_curve": "local_divergence_curve"}
_LOCAL_SKIP = {"lambda_max", "reason", "lambda_max_fit_s", "unit"}


def _merge_local(entry: dict, loc: dict) -> None:
    for k, v in loc.items():
        if k in _LOCAL_SKIP:
            continue
        entry[_LOCAL_RENAME.get(k, k)] = v


def _assemble_local(flights_out: list[dict], plan: dict, results: dict) -> dict:
    """Place the local-stability results: per log (returned), per flight (``flights[i].pooled``) and
    per phase (merged into ``flights[i].phases[j].channels``, see :data:`_LOCAL_RENAME`)."""
    from .stability import apply_fdr

    present = {p["phase"] for f in flights_out for p in f["phases"] if p["phase"] in ANALYSED_PHASES}
    pooled: dict[str, dict] = {}
    per_phase: dict[int, dict] = {}
    for (phase, ch), entry in plan.items():
        if phase not in present:
            continue
        pooled.setdefault(phase, {})[ch] = _local_cell(entry, results, entry["pooled"], phase, ch)
        for fout in flights_out:
            fi = fout["index"]
            if not any(p["phase"] == phase for p in fout["phases"]):
                continue
            fout.setdefault("pooled", {}).setdefault(phase, {})[ch] = _local_cell(
                entry, results, entry["flights"].get(fi), phase, ch)
            for pout in fout["phases"]:
                if pout["phase"] == phase and (ch in CHANNELS or entry.get("has_data")):
                    k = entry["phases"].get((fi, pout["index"]))
                    per_phase.setdefault(fi, {})[(pout["index"], ch)] = _local_cell(entry, results, k, phase, ch)
    apply_fdr({(p, c): v for p, d in pooled.items() for c, v in d.items()})
    for fout in flights_out:
        apply_fdr({(p, c): v for p, d in (fout.get("pooled") or {}).items() for c, v in d.items()})
        cells = per_phase.get(fout["index"], {})
        apply_fdr(cells)
        for pout in fout["phases"]:
            if "channels" not in pout:
                continue
            for ch in ALL_CHANNELS:
                loc = cells.get((pout["index"], ch))
                if loc is None:
                    continue
                tgt = pout["channels"].setdefault(ch, {
                    "lambda_max": None, "ci_low": None, "ci_high": None, "surrogate_p": None, "unit": _UNITS[ch],
                    "reason": "the per-phase linear-region estimate covers the paper's six channels only"})
                _merge_local(tgt, loc)
    return pooled


def _cell_summary(pooled: dict) -> dict:
    """Counts of the log's pooled cells: with a number, with an interval, significant, refused, top reasons."""
    from collections import Counter

    cells = [c for d in pooled.values() for c in d.values()]
    no_data = [c for c in cells if c.get("lambda_s") is None and not c.get("n_segments")]
    why = Counter(str(c.get("reason_s") or c.get("reason") or "no reason given").split(" (")[0][:120]
                  for c in cells if c.get("lambda_s") is None and c.get("n_segments"))
    core = [c for p, d in pooled.items() for ch, c in d.items() if ch in CHANNELS]
    return {
        "scope": "pooled per log, every analysed phase type present x channel",
        "total": len(cells),
        "with_lambda_s": sum(c.get("lambda_s") is not None for c in cells),
        "with_ci": sum(c.get("lambda_s_ci") is not None for c in cells),
        "with_lambda_l": sum(c.get("lambda_l") is not None for c in cells),
        "with_lambda_max": sum(c.get("lambda_max") is not None for c in cells),
        "significant": sum(bool(c.get("significant")) for c in cells),
        "no_data": len(no_data),
        "refused": sum(c.get("lambda_s") is None for c in cells) - len(no_data),
        "core_total": len(core),
        "core_with_lambda_s": sum(c.get("lambda_s") is not None for c in core),
        "top_reasons": [{"reason": r, "cells": n} for r, n in why.most_common(3)],
    }


def _local_parameters(opts: AnalysisOptions) -> dict:
    from .lyapunov.pooled import LONG_HORIZON_PERIODS, MAX_REFERENCE_POINTS, SURROGATE_REFERENCE_POINTS
    from .stability import FDR_Q, SURROGATE_STEPS

    return {
        "method": "pooled Rosenstein divergence over all segments of a phase type; lambda_S = OLS slope over "
                  "[0, T], lambda_L over [%g T, %g T], T = mean period of the channel" % LONG_HORIZON_PERIODS,
        "min_reference_points": opts.min_samples,
        "n_boot": opts.n_boot,
        "bootstrap": "units (segments; blocks of reference points within long segments) resampled with "
                     "replacement, neighbours kept; percentile 95 % interval",
        "surrogates": "IAAFT and AR-residual per segment, same parameters; p = larger of the two rank p-values",
        "n_surrogates": opts.local_surrogates if opts.local_surrogates is not None else
        {"by_pooled_samples": [[a, n] for a, n in SURROGATE_STEPS]},
        "max_reference_points": MAX_REFERENCE_POINTS,
        "surrogate_reference_points": SURROGATE_REFERENCE_POINTS,
        "fdr": f"Benjamini-Hochberg at q = {FDR_Q} over the cells of each scope (log, flight, phases of a flight)",
        "seed_derivation": "sha256(f'{seed}:{task key}')[:4] little-endian",
    }


def analyze_log(path, options: AnalysisOptions | dict | None = None, progress: ProgressFn | None = None) -> AnalysisResult:
    """Analyse the log at ``path`` (see the module docstring); bad input raises :class:`LogcheckError`."""
    from . import read_log

    opts = _coerce_options(options)
    path = Path(path)
    if not path.is_file():
        raise input_error(path, "no such file")
    t0 = time.perf_counter()
    _tick(progress, "read", 0, 1)
    flight = read_log(path)
    _tick(progress, "read", 1, 1)
    info = {"path": str(path), "name": path.name, "sha256": file_sha256(path), "size_bytes": path.stat().st_size,
            "format": getattr(flight, "format", None)}
    return analyze_flight(flight, opts, progress=progress, input_info=info, _t_read=time.perf_counter() - t0)


def _coerce_options(options) -> AnalysisOptions:
    if options is None:
        return AnalysisOptions()
    if isinstance(options, AnalysisOptions):
        return options
    if isinstance(options, dict):
        return AnalysisOptions.from_dict(options)
    raise TypeError(f"options must be AnalysisOptions or dict, not {type(options).__name__}")


def _tick(progress, stage, done, total) -> None:
    if progress is not None:
        progress(stage, done, total)


def analyze_flight(flight, options: AnalysisOptions | dict | None = None, progress: ProgressFn | None = None,
                   input_info: dict | None = None, _t_read: float | None = None) -> AnalysisResult:
    """Analyse an already-read :class:`~logcheck.flight.Flight` (see :func:`analyze_log`)."""
    import numpy as np

    from . import __version__
    from ._versions import versions
    from .phases import load_override, segment
    from .stability import config_dict

    opts = _coerce_options(options)
    timings: dict[str, float] = {}
    if _t_read is not None:
        timings["read"] = _t_read
    warnings: list[str] = [str(w) for w in (getattr(flight, "warnings", None) or [])]
    log_path = Path(input_info["path"]) if input_info and input_info.get("path") else Path(str(flight.path))

    # -- segmentation -------------------------------------------------------------
    t0 = time.perf_counter()
    _tick(progress, "segment", 0, 1)
    override = load_override(opts.phases_override) if opts.phases_override else None
    seg = segment(flight, opts.segment or None, override=override)
    timings["segment"] = time.perf_counter() - t0
    _tick(progress, "segment", 1, 1)
    seg_params = _attr(seg, "parameters", {}) or {}
    seg_flights = list(_attr(seg, "flights", []) or [])
    for w in (_attr(seg, "warnings", None) or []):
        warnings.append(str(w))

    # -- model parameters and cable -------------------------------------------------
    params = None
    model_info: dict[str, Any] = {"preset": opts.params_preset, "path": opts.params_path, "method": opts.model_method}
    if opts.model or opts.cable_density_g_cm3 is None:
        from .model import load_params

        params = load_params(preset=opts.params_preset, path=opts.params_path)
        model_info["parameters"] = _jsonable(params.to_dict() if hasattr(params, "to_dict") else asdict(params))
        model_info["preset"] = getattr(params, "name", None) or getattr(params, "preset", None) or opts.params_preset
    with _warnings.catch_warnings(record=True) as caught:
        _warnings.simplefilter("always")
        cable = resolve_cable_density(opts, log_path, params)
        if cable.get("source") in ("cli", "toml"):
            # A simulated log knows its own cable: say so when the user's value differs.
            truth = resolve_cable_density(AnalysisOptions(use_truth_sidecar=True), log_path, None)
            tv = truth.get("density_g_cm3") if truth.get("source") == "truth" else None
            if tv is not None and abs(tv - cable["density_g_cm3"]) > 1e-9:
                warnings.append(f"{truth['detail']} says the cable density is {tv:g} g/cm^3, but "
                                f"{cable['density_g_cm3']:g} g/cm^3 ({cable['source']}) is used")
    warnings.extend(str(c.message) for c in caught)
    if cable.get("warning"):
        warnings.append(cable["warning"])
    density = cable.get("density_g_cm3")

    # -- build the tasks --------------------------------------------------------------
    prep = opts.channel_preprocessing()
    lle_kwargs = {"lag": opts.lag, "m": opts.embedding_dimension, "theiler": opts.theiler,
                  "n_surrogates": opts.n_surrogates, "n_boot": opts.n_boot, "min_n": opts.linear_region_min_samples,
                  # One KD-tree thread per task when tasks run in parallel processes.
                  "workers": 1 if opts.jobs > 1 else -1}
    flights_out: list[dict] = []
    lle_tasks: list[tuple[str, Any, float, dict]] = []
    model_phases: set[str] = set()
    for fi, sf in enumerate(seg_flights):
        f_index = int(_attr(sf, "index", fi))
        f_start, f_end = float(_attr(sf, "start_s")), float(_attr(sf, "end_s"))
        phases = _phase_list(sf)
        takeoff = next((p for p in phases if _attr(p, "phase") == "takeoff"), None)
        origin = float(_attr(takeoff, "start_s")) if takeoff is not None else f_start
        fout: dict[str, Any] = {
            "index": f_index, "start_s": f_start, "end_s": f_end, "duration_s": f_end - f_start,
            "ended": _attr(sf, "ended"),
            "origin_s": origin,
            "displacement": _displacement(flight, f_start, f_end, origin, MAX_CURVE_POINTS * 2),
            "takeoff_displacement": (
                _displacement(flight, origin, float(_attr(takeoff, "end_s")), origin, MAX_CURVE_POINTS)
                if takeoff is not None else {"t_s": [], "x_m": [], "y_m": [], "reason": "no takeoff phase in this flight"}),
            "phases": [],
        }
        for pj, ph in enumerate(phases):
            name = str(_attr(ph, "phase"))
            ps, pe = float(_attr(ph, "start_s")), float(_attr(ph, "end_s"))
            pout: dict[str, Any] = {"phase": name, "index": pj, "start_s": ps, "end_s": pe, "duration_s": pe - ps}
            for k in ("alt_min_m", "alt_max_m", "mean_climb_m_s"):
                v = _attr(ph, k)
                if v is not None:
                    pout[k] = _finite_float(v)
            if name in ANALYSED_PHASES:
                disp = _displacement(flight, ps, pe, origin, 0)
                pout["displacement_stats"] = {k: v for k, v in disp.items() if k.endswith("_m") and not isinstance(v, list)}
                channels: dict[str, dict] = {}
                for ch in CHANNELS:
                    pre = prepare_channel(flight, ch, ps, pe, prep[ch], opts.linear_region_min_samples)
                    entry = {"lambda_max": None, "ci_low": None, "ci_high": None, "surrogate_p": None,
                             "reason": pre["reason"], "preprocessing": pre["preprocessing"],
                             "n_raw": pre["n_raw"], "hold_removed": pre["hold_removed"], "dt": pre["dt"],
                             "n": pre.get("n"), "unit": _UNITS[ch]}
                    channels[ch] = entry
                    if pre["x"] is not None:
                        key = f"f{f_index}/p{pj}/{name}/{ch}"
                        kw = dict(lle_kwargs, seed=task_seed(opts.seed, key))
                        entry["seed"] = kw["seed"]
                        entry["_key"] = key
                        lle_tasks.append((key, pre["x"], pre["dt"], kw))
                pout["channels"] = channels
                model_phases.add(name)
            fout["phases"].append(pout)
        flights_out.append(fout)
    if not seg_flights:
        warnings.append("no flight found in this log (never airborne): no exponents to estimate")

    model_tasks = []
    if opts.model and density is not None:
        for name in ANALYSED_PHASES:
            if name in model_phases:
                model_tasks.append((f"model/{name}", opts.params_preset, opts.params_path, name, density, opts.model_method))
    elif opts.model:
        warnings.append("no cable density known: the model prediction is skipped")

    spectrum_tasks = []
    if opts.spectrum:
        import pickle

        present = [n for n in ANALYSED_PHASES if n in model_phases]
        state = pickle.dumps((flight, seg), protocol=pickle.HIGHEST_PROTOCOL) if present else b""
        for name in present:
            spectrum_tasks.append((run_spectrum_task, (f"spectrum/{name}", str(log_path), state, name, density,
                                                       opts.params_preset, int(opts.seed), SPECTRUM_BOOT)))

    # -- local stability: pooled segments, shared parameters -------------------------------
    # Chosen while the workers already run the per-phase estimates (see _run_all).
    stage: dict[str, Any] = {}

    def local_stage():
        stage["tasks"], stage["plan"], stage["choices"] = _local_stage(flight, seg_flights, opts, prep)
        return stage["tasks"]

    # -- run ------------------------------------------------------------------------------
    t0 = time.perf_counter()
    total = len(lle_tasks) + len(model_tasks) + len(spectrum_tasks)
    results, task_times = _run_all(lle_tasks, model_tasks, opts.jobs, progress, total, local_stage,
                                   other_tasks=spectrum_tasks)
    plan, choices = stage["plan"], stage["choices"]
    timings["estimate"] = time.perf_counter() - t0
    timings["tasks_cpu_s"] = {k: v for k, v in sorted(task_times.items())}

    # -- assemble ---------------------------------------------------------------------------
    model_out: dict[str, dict] = {}
    for key, *_ in model_tasks:
        name = key.split("/", 1)[1]
        model_out[name] = results.get(key, {})
        if model_out[name].get("reason"):
            warnings.append(f"model, {name}: no spectrum ({model_out[name]['reason']})")
        for w in model_out[name].get("warnings") or []:
            if w not in warnings:
                warnings.append(f"model: {w}" if not str(w).startswith("model") else str(w))
    for fout in flights_out:
        for pout in fout["phases"]:
            if "channels" not in pout:
                continue
            for ch, entry in pout["channels"].items():
                key = entry.pop("_key", None)
                if key is None:
                    continue
                est = results.get(key, {})
                div_t, div_d = est.pop("times", None), est.pop("divergence", None)
                for k, v in est.items():
                    if k in ("dt",) and v is None:
                        continue
                    entry[k] = v
                if entry.get("lambda_max") is None and not entry.get("reason"):
                    entry["reason"] = "the estimator gave no value and no reason"
                if div_t is not None and div_d is not None:
                    entry["divergence_curve"] = {"t_s": div_t, "mean_log_distance": div_d}
            ms = model_out.get(pout["phase"])
            if ms and not ms.get("reason"):
                per = ms.get("per_channel") or {}
                pout["model"] = {"density_g_cm3": density, "per_channel": per, "spectrum": ms.get("spectrum")}
                pout["comparison"] = {ch: _compare_channel(pout["channels"][ch], per.get(ch)) for ch in CHANNELS}

    pooled_out = _assemble_local(flights_out, plan, results)
    cells = _cell_summary(pooled_out)

    # Timeline (altitude, flight modes, the autopilot's events) for the report.
    seg_dict = seg.to_dict() if hasattr(seg, "to_dict") else {}
    tz, z = _table_column(flight, "position", "z_m")
    okz = np.isfinite(tz) & np.isfinite(z)
    keep = _decimate(int(okz.sum()), MAX_TIMELINE_POINTS)
    timeline = {"t_s": tz[okz][keep].tolist(), "alt_m": z[okz][keep].tolist(),
                "phases": sorted([{"flight": int(_attr(sf, "index", i)), "phase": str(_attr(p, "phase")),
                                   "start_s": float(_attr(p, "start_s")), "end_s": float(_attr(p, "end_s"))}
                                  for i, sf in enumerate(seg_flights) for p in _phase_list(sf)]
                                 + [{"flight": None, "phase": "ground", "start_s": float(_attr(g, "start_s")),
                                     "end_s": float(_attr(g, "end_s"))} for g in (_attr(seg, "ground", []) or [])],
                                 key=lambda q: q["start_s"]),
                "modes": _jsonable(seg_dict.get("modes") or [])[:MAX_TIMELINE_POINTS],
                "events": _jsonable(seg_dict.get("events") or [])[:MAX_TIMELINE_POINTS]}

    duration = getattr(flight, "duration_s", None)
    summary = {
        "vehicle": getattr(flight, "vehicle", None), "firmware": getattr(flight, "firmware", None),
        "frame": getattr(flight, "frame", None), "format": getattr(flight, "format", None),
        "duration_s": duration, "n_flights": len(seg_flights), "position_source": getattr(flight, "position_source", None),
        "cable": cable, "warnings": warnings, "cells": cells,
    }
    lyap_params = dict({k: v for k, v in lle_kwargs.items() if k != "workers"}, seed=opts.seed,
                       seed_derivation="sha256(f'{seed}:{task key}')[:4] little-endian",
                       hold_fraction=HOLD_FRACTION, hold_regularity=HOLD_REGULARITY,
                       resampling="uniform at the native rate (median sampling interval within the phase)")
    data = {
        "schema": SCHEMA,
        "generator": f"logcheck {__version__}",
        "versions": versions(),
        "input": input_info or {"path": str(flight.path), "name": Path(str(flight.path)).name, "sha256": None,
                                "size_bytes": None, "format": getattr(flight, "format", None)},
        "summary": summary,
        "options": opts.to_dict(),
        "parameters": {
            "segmentation": _jsonable(seg_params),
            "lyapunov": lyap_params,
            "preprocessing": {ch: (f"unwrap+{m}" if ch == "yaw" else m) for ch, m in prep.items()},
            "preprocessing_why": dict(_PREPROCESSING_WHY),
            "local_stability": _local_parameters(opts),
            "model": model_info,
        },
        "flights": flights_out,
        "pooled": pooled_out,
        "spectrum": _spectrum_out(opts, spectrum_tasks, results, density),
        "estimator_config": config_dict(choices),
        "model": dict(model_info, density_g_cm3=density,
                      phases={k: _trim_history(v) for k, v in model_out.items()}),
        "timeline": timeline,
        "log_messages": _log_messages(flight),
        "message_counts": dict(sorted((getattr(flight, "message_counts", {}) or {}).items())),
    }
    return AnalysisResult(data=_jsonable(data), timings=timings)


def _trim_history(ms: dict, limit: int = 400) -> dict:
    """Model spectrum with its convergence history decimated to ``limit`` rows."""
    import numpy as np

    out = dict(ms)
    ht, h = ms.get("history_t"), ms.get("history")
    if ht is not None and h is not None and len(ht) > limit:
        keep = _decimate(len(ht), limit)
        out["history_t"] = np.asarray(ht, float)[keep].tolist()
        out["history"] = np.asarray(h, float)[keep].tolist()
    return out


#: Thread-count variables of the BLAS / OpenMP runtimes numpy and scipy may load.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def _worker_init() -> None:
    """Worker start-up: one BLAS/OpenMP thread per worker process (the pool provides the parallelism).

    Effective where the worker imports numpy itself (``spawn``/``forkserver``
    start methods); a forked worker keeps the parent's runtime, whose hot paths
    here use no BLAS (einsum without ``optimize``, cKDTree with one thread).
    """
    for var in _THREAD_VARS:
        os.environ[var] = "1"


def resolve_jobs(jobs: int | None) -> int:
    """``jobs`` as a worker count: None or 0 means all cores."""
    if jobs is None or int(jobs) <= 0:
        return max(1, os.cpu_count() or 1)
    return int(jobs)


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
    from .stability import run_local_task

    results: dict[str, dict] = {}
    times: dict[str, float] = {}
    done = 0
    model_tasks = [(run_model_task, tuple(mt)) for mt in model_tasks] + list(other_tasks)
    splittable = any(len(t[1]) >= SPLIT_MIN_SAMPLES for t in lle_tasks)
    if callable(local_tasks) and (jobs <= 1 or not (lle_tasks or model_tasks)):
        local_tasks = local_tasks()
        total += len(local_tasks)
    if not callable(local_tasks):
        _tick(progress, "estimate", 0, total)
    if jobs <= 1 or (total <= 1 and not splittable and not callable(local_tasks)):
        for fn, args in model_tasks:
            key, out, sec = fn(*args)
            results[key], times[key] = out, sec
            done += 1
            _tick(progress, "estimate", done, total)
        for key, x, dt, kw in lle_tasks:
            key, out, sec = run_lle_task(key, x, dt, kw)
            results[key], times[key] = out, sec
            done += 1
            _tick(progress, "estimate", done, total)
        for lt in local_tasks:
            key, out, sec = run_local_task(*lt)
            results[key], times[key] = out, sec
            done += 1
            _tick(progress, "estimate", done, total)
        return results, times
    from concurrent.futures import FIRST_COMPLETED, wait

    from ._parallel import process_pool

    chunks: dict[str, dict] = {}  # deferred estimates waiting for their surrogate chunks
    with process_pool(jobs if splittable or callable(local_tasks) else min(jobs, total),
                      initializer=_worker_init) as pool:
        # Longest tasks first (model spectra, then the longest series), so the pool's tail is short.
        # The surrogates of long series run as separate chunks (submitted when the estimate
        # itself is done), so a few long series do not leave workers idle at the end.
        # Results are keyed and each surrogate has its own seed, so the order changes nothing.
        futs = {pool.submit(fn, *args): "model" for fn, args in reversed(model_tasks)}
        for key, x, dt, kw in sorted(lle_tasks, key=lambda t: -len(t[1])):
            futs[pool.submit(run_lle_task, key, x, dt, kw, len(x) >= SPLIT_MIN_SAMPLES)] = "lle"
        if callable(local_tasks):
            local_tasks = local_tasks()
            total += len(local_tasks)
            _tick(progress, "estimate", 0, total)
        for lt in sorted(local_tasks, key=lambda t: -sum(len(a) for a in t[1])):
            futs[pool.submit(run_local_task, *lt)] = "local"
        while futs:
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
                        n = int(plan.n)
                        bounds = list(range(0, n, SURROGATE_CHUNK)) + [n]
                        st = {"est": out, "plan": plan, "lams": {}, "n_chunks": len(bounds) - 1, "sec": sec,
                              "futs": [], "bounds": bounds, "next": 0}
                        chunks[key] = st
                        # Two chunks in flight per estimate: the sequential test usually ends after
                        # one or two (a non-significant exponent), and a chunk not submitted costs nothing.
                        for _ in range(min(CHUNKS_IN_FLIGHT, st["n_chunks"])):
                            _submit_chunk(pool, futs, key, st)
                        continue
                else:
                    key, c, lams, sec = res
                    st = chunks.get(key)
                    if st is None:  # a chunk still running when its test was already decided
                        continue
                    st["lams"][c] = lams
                    st["sec"] += sec
                    prefix = []  # the chunks done so far, in index order, up to the first missing one
                    for i in range(st["n_chunks"]):
                        if i not in st["lams"]:
                            break
                        prefix.extend(st["lams"][i])
                    complete = len(st["lams"]) == st["n_chunks"]
                    if not complete and st["plan"].stop_index(prefix) is None:
                        if st["next"] < st["n_chunks"]:
                            _submit_chunk(pool, futs, key, st)
                        continue
                    for f in st["futs"]:  # the sequential test is decided: drop the chunks not started
                        if f in futs and f.cancel():
                            del futs[f]
                    out, sec = _finish_deferred(st["est"], st["plan"], prefix), st["sec"]
                    del chunks[key]
                results[key], times[key] = out, sec
                done += 1
                _tick(progress, "estimate", done, total)
    return results, times


# ----------------------------------------------------------------------------- report


def build_report(result: AnalysisResult | dict, jobs: int | None = None):
    """The report (:class:`logcheck.report.Report`) of one analysis, built from its results dict alone.

    ``jobs`` processes render the figures (default: all cores; 1 = in this
    process).  The PNG bytes do not depend on it.
    """
    d = result.to_dict() if isinstance(result, AnalysisResult) else result
    return _build_report(d, jobs=jobs)


def write_report(result: AnalysisResult | dict, outdir, formats=("html", "pdf", "json"), force: bool = False,
                 progress: ProgressFn | None = None, jobs: int | None = None):
    """Write ``index.html``, ``report.pdf``, ``results.json`` and the CSV tables into ``outdir`` atomically.

    CSV tables (``exponents.csv``, ``flight_vs_model.csv``, ``phases.csv``) are
    written together with ``results.json`` (format ``"json"``): they hold the same numbers.
    ``jobs`` processes render the figures (default: all cores); the files do not depend on it.
    """
    from ._jsonutil import dumps
    from .report import write_report_dir
    from .report.tables import analysis_csv_files

    d = result.to_dict() if isinstance(result, AnalysisResult) else result
    _tick(progress, "report", 0, 1)
    report = build_report(d, jobs=jobs) if ("html" in formats or "pdf" in formats) else None
    extra: dict[str, bytes | str] = {}
    if "json" in formats:
        extra["results.json"] = dumps(d) + "\n"
        extra.update(analysis_csv_files(d))
    paths = write_report_dir(outdir, report, formats, extra, force=force)
    _tick(progress, "report", 1, 1)
    return paths


# ----------------------------------------------------------------------------- report assembly

from .vocabulary import CHANNEL_LABELS as _CHANNEL_LABELS  # noqa: E402


def _fmt(v, digits=3):
    from .report import fmt_num

    return fmt_num(v, digits)


def _ci(ch: dict) -> str:
    lo, hi = ch.get("ci_low"), ch.get("ci_high")
    if lo is None or hi is None:
        return "\u2014"
    return f"[{_fmt(lo)}, {_fmt(hi)}]"


def surrogate_fails(ch: dict) -> bool:
    """True when an estimate exists but the surrogate test did not reject (or was not run).

    Uses the estimator's ``surrogate_significant`` flag (exact rank test at 0.05)
    when present, else ``surrogate_p > 0.05``.
    """
    if ch.get("lambda_max") is None:
        return False
    sig = ch.get("surrogate_significant")
    if sig is not None:
        return not bool(sig)
    p = ch.get("surrogate_p")
    return p is None or p > 0.05 + 1e-12


def _sens(ch: dict) -> str:
    v = (ch.get("sensitivity") or {}).get("max_rel_change")
    if ch.get("lambda_max") is None or v is None:
        return "\u2014"
    return f"{100 * float(v):.0f}%"


def _lambda_cell(ch: dict):
    from .report import Cell

    lam = ch.get("lambda_max")
    if lam is None:
        return Cell("no estimate", mark="na", title=ch.get("reason"))
    if surrogate_fails(ch):
        p = ch.get("surrogate_p")
        return Cell(f"{_fmt(lam)} \u2020", mark="fail",
                    title="surrogate test not passed" + ("" if p is None else f" (p = {p:.3g})"))
    return Cell(_fmt(lam))


_LOCAL_READING = (
    "Local dynamic stability. λ_S is the slope of the mean log divergence of nearest neighbours over a fixed, "
    "declared short horizon (0 to one characteristic time T of the channel, its mean period), λ_L the slope over "
    "a later window (2T to 5T); all segments of a phase type in the log (every hover piece, every takeoff) are "
    "embedded separately and searched together, with the same parameters, as the gait-stability literature does for "
    "short, noisy, closed-loop series (Dingwell & Cusumano 2000; Bruijn et al. 2013). λ_S is positive even for "
    "noise, so it is shown beside the same quantity on surrogates (IAAFT and AR-residual) and the excess over the "
    "larger of the two; a cell is significant only when both nulls are rejected and the Benjamini-Hochberg "
    "q-value over the report's pooled cells is at most 0.05. Larger λ_S means faster local divergence (less "
    "locally stable motion); compare it across flights and cables only under the same parameters (the estimator "
    "configuration in results.json). λ_max is the automatic linear-region fit, meaningful for chaotic series and "
    "usually absent for controlled flight."
)


def _ci_pair(v) -> str:
    if not v or v[0] is None or v[1] is None:
        return "\u2014"
    return f"[{_fmt(v[0])}, {_fmt(v[1])}]"


def _local_section(r, d: dict) -> None:
    """The pooled local-stability results of the log: how to read them, a figure per phase and a table."""
    from .report import Cell

    F = _LAZY_FIGURES
    pooled = d.get("pooled") or {}
    r.heading("Local stability (pooled over the log)")
    cells = (d.get("summary") or {}).get("cells") or {}
    if not pooled:
        r.paragraph("No takeoff, hover or landing phase: nothing to estimate.", style="warning")
        return
    r.paragraph(_LOCAL_READING, style="note")
    r.paragraph(f"{cells.get('with_lambda_s', 0)} of {cells.get('total', 0)} cells have λ_S "
                f"({cells.get('with_ci', 0)} with an interval); {cells.get('significant', 0)} significant after FDR "
                f"control; {cells.get('refused', 0)} refused for too little data; {cells.get('no_data', 0)} without "
                "data in the log.")
    for ph in ANALYSED_PHASES:
        chans = pooled.get(ph)
        if not chans:
            continue
        names = [c for c in ALL_CHANNELS if c in chans]
        vals = [chans[c].get("lambda_s") for c in names]
        if any(v is not None for v in vals):
            series = [{"label": "λ_S flight (95% CI)", "values": vals,
                       "lo": [(chans[c].get("lambda_s_ci") or [None, None])[0] for c in names],
                       "hi": [(chans[c].get("lambda_s_ci") or [None, None])[1] for c in names],
                       "hollow": [not chans[c].get("significant") for c in names]},
                      {"label": "λ_S IAAFT surrogates (mean)", "values": [chans[c].get("lambda_s_surrogate")
                                                                              for c in names], "marker": "s"},
                      {"label": "λ_S AR-residual surrogates (mean)",
                       "values": [chans[c].get("lambda_s_surrogate_ar") for c in names], "marker": "^"}]
            fig = F.exponent_errorbars([_CHANNEL_LABELS.get(c, c) for c in names], series,
                                       title=f"{ph}: short-horizon exponent λ_S per channel")
            r.figure(fig, f"{ph.capitalize()}, all segments of the log pooled: λ_S (1/s) with its 95% interval "
                          "(hollow: not significant after FDR control) beside the surrogates' mean λ_S.", dpi=100)
        else:
            r.paragraph(f"{ph.capitalize()}: no channel has enough data for λ_S (reasons in the table).",
                        style="warning")
    rows = []
    for ph in ANALYSED_PHASES:
        for c in ALL_CHANNELS:
            e = (pooled.get(ph) or {}).get(c)
            if e is None:
                continue
            hs = e.get("horizon_s_s") or [None, None]
            est = e.get("estimator") or {}
            lam = e.get("lambda_s")
            text = "\u2014" if lam is None else f"{_fmt(lam)} {_ci_pair(e.get('lambda_s_ci'))}"
            rows.append([
                ph, _CHANNEL_LABELS.get(c, c),
                Cell(text, mark=None if e.get("significant") or lam is None else "fail"),
                f"{_fmt(e.get('lambda_s_surrogate'))} / {_fmt(e.get('lambda_s_surrogate_ar'))}",
                _fmt(e.get("lambda_s_excess")), _fmt(e.get("surrogate_p")), _fmt(e.get("q_value")),
                _fmt(e.get("lambda_l")),
                f"{_fmt(hs[1], 3)}" if hs[1] is not None else "\u2014",
                "\u2014" if not est else f"{est.get('m')}/{est.get('lag')}",
                f"{e.get('n_segments') or 0} / {e.get('n_reference_points') or 0}",
                _fmt(e.get("rate_hz"), 3), e.get("source") or "\u2014",
                Cell(e.get("reason_s") or "", mark="na" if lam is None else None),
            ])
    r.table(["phase", "channel", "\u03bb_S (1/s) [95% CI]", "surrogates IAAFT / AR", "excess", "p", "q",
             "\u03bb_L (1/s)", "T (s)", "m/lag", "segments / ref. points", "rate (Hz)", "source", "reason"], rows,
            caption="Pooled local-stability exponents per phase type and channel",
            note="surrogates: mean \u03bb_S of the IAAFT and AR-residual surrogates; excess: \u03bb_S minus the larger. "
                 "p: the larger of the two rank p-values; q: Benjamini-Hochberg over these cells. \u2020 / red: not "
                 "significant. T: the short horizon (one characteristic time). \u03bb_L intervals, \u03bb_max and "
                 "every other field are in results.json. Grey: no estimate; the reason says how much data there "
                 "is and how much is needed.",
            align=["l", "l"] + ["r"] * 10 + ["l", "l"])


def _exponent_table(report, flight: dict, phase: dict) -> None:
    from .report import Cell

    rows = []
    for ch in CHANNELS:
        c = (phase.get("channels") or {}).get(ch, {})
        fs, fe = (c.get("fit_range") or [None, None]) if isinstance(c.get("fit_range"), (list, tuple)) else (None, None)
        p = c.get("surrogate_p")
        rows.append([
            _CHANNEL_LABELS[ch], c.get("preprocessing", ""), _fmt(c.get("n"), 6) if c.get("n") is not None else "\u2014",
            _fmt(c.get("dt")), _lambda_cell(c), _ci(c),
            Cell(_fmt(p), mark="fail" if surrogate_fails(c) else None),
            Cell(_fmt(c.get("lambda_s")), mark=None if c.get("lambda_s_significant") or c.get("lambda_s") is None
                 else "fail"),
            _fmt(c.get("r_squared")),
            "\u2014" if c.get("embedding_dimension") is None else f"{c.get('embedding_dimension')} / {c.get('lag')}",
            "\u2014" if (fs is None or c.get("lambda_max") is None) else f"{_fmt(fs)}\u2013{_fmt(fe)}",
            _sens(c),
            Cell(c.get("reason") or "; ".join(str(w) for w in (c.get("warnings") or [])[:3]),
                 mark="na" if c.get("reason") else None),
        ])
    report.table(
        ["channel", "preprocessing", "n", "dt (s)", "\u03bb (1/s)", "95% CI", "surrogate p", "\u03bb_S (1/s)", "R\u00b2",
         "m / lag",
         "fit (s)", "sens.", "reason / note"],
        rows,
        caption=f"Flight {flight['index']}, {phase['phase']} "
                f"({_fmt(phase['start_s'], 4)}\u2013{_fmt(phase['end_s'], 4)} s): "
                "largest Lyapunov exponent per channel",
        note="sens.: largest relative change of \u03bb when the fit window is shifted, narrowed or widened by 25% "
             "or m changes by \u00b11. "
             "\u2020 and red: the surrogate test did not reject (exact one-sided rank test: significant when "
             "p = (1 + c)/(n + 1) \u2264 0.05, c = surrogates at or above the data): the divergence rate is not distinguishable from "
             "that of linear stochastic surrogates with the same spectrum. Grey: no estimate; the reason is given. "
             "\u03bb_S: the short-horizon exponent of this phase alone (see 'Local stability').",
        align=["l", "l", "r", "r", "r", "r", "r", "r", "r", "c", "r", "r", "l"],
    )


def _divergence_figure(report, flight: dict, phase: dict) -> None:
    F = _LAZY_FIGURES

    curves = []
    for ch in CHANNELS:
        c = (phase.get("channels") or {}).get(ch, {})
        dc = c.get("divergence_curve") or {}
        fr = c.get("fit_range") if isinstance(c.get("fit_range"), (list, tuple)) else None
        fs = c.get("fit_start") if fr is None else fr[0]
        fe = c.get("fit_end") if fr is None else fr[1]
        # fit_start/fit_end may be in samples; the curve's time axis is in seconds.
        has = c.get("lambda_max") is not None
        # The fitted band is drawn only where an exponent was accepted.
        curves.append({"label": _CHANNEL_LABELS[ch] + ("" if has else " (no estimate)"), "times": dc.get("t_s"),
                       "divergence": dc.get("mean_log_distance"),
                       "fit_start": _finite_float(fs) if has else None, "fit_end": _finite_float(fe) if has else None,
                       "lambda_max": c.get("lambda_max"), "note": c.get("reason")})
    fig = F.divergence_grid(curves, title=f"Flight {flight['index']} {phase['phase']}: mean log divergence")
    report.figure(fig, f"Flight {flight['index']}, {phase['phase']}: Rosenstein divergence curves (mean log distance "
                       "between initially nearest neighbours against time). The shaded band is the fitted region; the "
                       "red line has the slope \u03bb_max.", dpi=100)


def _model_table_rows(d: dict):
    from .report import Cell

    rows = []
    for f in d.get("flights", []):
        for p in f.get("phases", []):
            comp = p.get("comparison")
            if not comp:
                continue
            for ch in CHANNELS:
                c = comp.get(ch, {})
                flam = c.get("flight")
                if flam is None:
                    continue  # nothing to compare; the exponent table gives the reason
                fails = surrogate_fails((p.get("channels") or {}).get(ch, {}))
                fl_cell = Cell("no estimate", mark="na", title=c.get("reason")) if flam is None else Cell(
                    _fmt(flam) + (" \u2020" if fails else ""), mark="fail" if fails else None)
                inci = c.get("model_in_ci")
                rows.append([str(f["index"]), p["phase"], _CHANNEL_LABELS[ch], fl_cell,
                             _ci({"ci_low": c.get("ci_low"), "ci_high": c.get("ci_high")}),
                             _fmt(c.get("model")) if c.get("model") is not None else Cell("\u2014", mark="na"),
                             _fmt(c.get("difference")), _fmt(c.get("ratio")),
                             "\u2014" if inci is None else ("yes" if inci else "no"),
                             "\u2014" if c.get("same_sign") is None else ("yes" if c["same_sign"] else "no")])
    return rows


_READING = (
    "How to read this report. \u03bb_max is the slope of the mean log distance between initially nearest neighbours in "
    "a delay embedding of one logged channel (Rosenstein et al. 1993), in 1/s. On a closed-loop aircraft it is a "
    "finite-time local divergence rate of the controlled motion around its reference, not proof of chaos: the "
    "autopilot keeps every channel bounded. A value is only worth discussing when its confidence interval excludes "
    "zero and the surrogate test rejects (p < 0.05), i.e. the divergence differs from that of linear Gaussian "
    "surrogates with the same power spectrum. Compare flights only at the same phase, sampling rate, embedding and "
    "fit window. The model's exponents come from the equations of Tang et al. (2024) integrated with the stated "
    "parameters; their absolute values describe the open-loop model, so agreement in ordering and trend across cable "
    "densities matters more than equality of numbers."
)


class _FigSpec:
    """A figure to draw later: ``logcheck.report.figures.<name>(*args, **kwargs)`` (picklable)."""

    __slots__ = ("name", "args", "kwargs")

    def __init__(self, name, args, kwargs):
        self.name, self.args, self.kwargs = name, args, kwargs


class _LazyFigures:
    """Stands in for :mod:`logcheck.report.figures`: each call returns a :class:`_FigSpec`."""

    def __getattr__(self, name):
        def make(*args, **kwargs):
            return _FigSpec(name, args, kwargs)

        return make


_LAZY_FIGURES = _LazyFigures()


@dataclass
class _PendingFigure:
    spec: _FigSpec
    caption: str
    alt: str | None
    dpi: int


def _render_spec(spec: _FigSpec, dpi: int):
    """Draw one figure and return ``(png, width_in, height_in)``; top-level for worker processes."""
    from .report import figures as F

    fig = getattr(F, spec.name)(*spec.args, **spec.kwargs)
    w, h = fig.get_size_inches()
    return F.figure_png(fig, dpi=dpi), float(w), float(h)


def _render_pending(r, jobs: int | None):
    """Replace the report's pending figures by rendered :class:`~logcheck.report.FigureBlock`s.

    With ``jobs > 1`` (default: all cores) the figures are drawn in worker
    processes, in order; each is independent and deterministic, so the PNGs
    are the same as in one process.
    """
    from .report import Details, FigureBlock

    pending = []
    for b in r.blocks:
        if isinstance(b, _PendingFigure):
            pending.append(b)
        elif isinstance(b, Details):
            pending.extend(x for x in b.blocks if isinstance(x, _PendingFigure))
    if not pending:
        return r
    jobs = (os.cpu_count() or 1) if jobs is None or int(jobs) <= 0 else int(jobs)
    work = [(p.spec, p.dpi) for p in pending]
    if jobs > 1 and len(work) >= 4:
        from ._parallel import process_pool

        # Workers forked from here inherit matplotlib already imported.
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401

        # Largest figures (most panels / points) first; results are put back in order.
        order = sorted(range(len(work)), key=lambda i: -len(repr(work[i][0].args)))
        with process_pool(min(jobs, len(work))) as pool:
            futs = {i: pool.submit(_render_spec, *work[i]) for i in order}
            out = [futs[i].result() for i in range(len(work))]
    else:
        out = [_render_spec(*w) for w in work]
    done = {id(p): FigureBlock(png=png, caption=p.caption, alt=p.alt or p.caption, width_in=wi, height_in=hi, dpi=p.dpi)
            for p, (png, wi, hi) in zip(pending, out)}

    def swap(blocks):
        return [done.get(id(b), b) for b in blocks]

    r.blocks = swap(r.blocks)
    for b in r.blocks:
        if isinstance(b, Details):
            b.blocks = swap(b.blocks)
    return r


def _build_report(d: dict, jobs: int | None = 1):
    """Assemble the analysis report from a results dict (so a cached results.json can be re-rendered)."""
    from .report import Details, Report

    F = _LAZY_FIGURES

    class _DeferredReport(Report):
        def figure(self, fig, caption, alt=None, dpi=110):
            if isinstance(fig, _FigSpec):
                return self.add(_PendingFigure(fig, caption, alt, int(dpi)))
            return super().figure(fig, caption, alt, dpi)

    inp = d.get("input", {}) or {}
    s = d.get("summary", {}) or {}
    cable = s.get("cable", {}) or {}
    opts = d.get("options", {}) or {}
    flights = d.get("flights", []) or []
    name = inp.get("name") or "log"
    r = _DeferredReport(
        title=f"logcheck stability analysis: {name}",
        subtitle=(f"{s.get('vehicle') or 'unknown vehicle'}, {s.get('firmware') or 'firmware not in log'}; "
                  f"cable density {_fmt(cable.get('density_g_cm3'))} g/cm\u00b3 ({cable.get('source', '?')}); "
                  f"{d.get('generator', 'logcheck')}"),
        meta={"generator": d.get("generator", "logcheck"),
              "footer": f"Generated by {d.get('generator', 'logcheck')} from {name} (SHA-256 {inp.get('sha256')}). "
                        "Every number shown is in results.json."},
    )

    # -- summary
    r.heading("Summary")
    dur = s.get("duration_s")
    r.kv([
        ("log file", name), ("format", s.get("format") or inp.get("format")), ("size", f"{inp.get('size_bytes')} bytes"),
        ("SHA-256", inp.get("sha256")), ("vehicle", s.get("vehicle") or "unknown"),
        ("firmware", s.get("firmware") or "not in log"), ("frame", s.get("frame") or "not in log"),
        ("duration", "unknown" if dur is None else f"{dur:.1f} s"),
        ("position source", s.get("position_source") or "none"),
        ("flights", str(s.get("n_flights", len(flights)))),
        ("cable density", f"{_fmt(cable.get('density_g_cm3'))} g/cm\u00b3 (source: {cable.get('source')}, "
                          f"{cable.get('detail', '')})"),
        ("model parameters", str((d.get("model") or {}).get("preset") or "default preset")),
        ("estimator settings", f"{opts.get('n_surrogates')} surrogates, {opts.get('n_boot')} bootstrap resamples, "
                               f"seed {opts.get('seed')}"),
    ])
    warns = s.get("warnings") or []
    if warns:
        r.paragraph(f"Warnings ({len(warns)}):", style="normal")
        r.bullets(warns[:100], style="warning")
        if len(warns) > 100:
            r.paragraph(f"... and {len(warns) - 100} more (all in results.json).", style="small")
    r.paragraph(_READING, style="note")

    # -- timeline
    r.heading("Phase timeline")
    tl = d.get("timeline", {}) or {}
    phases_tl = [(p["phase"], p["start_s"], p["end_s"]) for p in tl.get("phases", [])]
    fig = F.phase_timeline(tl.get("t_s", []), tl.get("alt_m", []), phases_tl,
                           flights=[(f["index"], f["start_s"], f["end_s"]) for f in flights],
                           title="Altitude above home with the detected phases",
                           modes=tl.get("modes") or (), events=tl.get("events") or ())
    r.figure(fig, "Altitude above home against time since boot; shading marks the segmented phases, dashed lines the "
                  "start of each flight.")
    if flights:
        rows = []
        for f in flights:
            for p in f.get("phases", []):
                ds = p.get("displacement_stats") or {}
                rows.append([str(f["index"]), p["phase"], _fmt(p["start_s"], 4), _fmt(p["end_s"], 4),
                             _fmt(p["duration_s"], 3), _fmt(p.get("alt_min_m")), _fmt(p.get("alt_max_m")),
                             _fmt(p.get("mean_climb_m_s")), _fmt(ds.get("x_rms_m")), _fmt(ds.get("y_rms_m"))])
        r.table(["flight", "phase", "start (s)", "end (s)", "duration (s)", "alt min (m)", "alt max (m)",
                 "climb (m/s)", "x RMS (m)", "y RMS (m)"], rows, caption="Segmented phases",
                note="x/y RMS: spread of the horizontal position about its phase mean (analysed phases only).",
                align=["c", "l"] + ["r"] * 8)
    else:
        r.paragraph("No flight was found in this log (the vehicle never left the ground according to the segmentation), "
                    "so there is nothing to estimate. The summary above still describes the file.", style="warning")

    _local_section(r, d)
    from .report.spectrum_section import spectrum_section

    spectrum_section(r, d, F)

    # -- per flight
    for f in flights:
        r.heading(f"Flight {f['index']}", new_page=True)
        r.paragraph(f"From {_fmt(f['start_s'], 4)} s to {_fmt(f['end_s'], 4)} s "
                    f"({_fmt(f.get('duration_s'), 3)} s), ended: {f.get('ended') or 'unknown'}. Displacements are "
                    f"in metres from the takeoff point (position at {_fmt(f.get('origin_s'), 4)} s).")
        phase_spans = [(p["phase"], p["start_s"], p["end_s"]) for p in f.get("phases", [])]
        disp = f.get("displacement") or {}
        fig = F.displacement(disp.get("t_s", []), disp.get("x_m", []), disp.get("y_m", []),
                             f"Flight {f['index']}: x and y displacement from the takeoff point", phases=phase_spans)
        r.figure(fig, "x (north) and y (east) displacement over the whole flight (cf. Tang et al. 2024, Figs. 13-14)."
                 + (f" {disp['reason']}." if disp.get("reason") else ""))
        td = f.get("takeoff_displacement") or {}
        if td.get("t_s"):
            fig = F.displacement(td.get("t_s", []), td.get("x_m", []), td.get("y_m", []),
                                 f"Flight {f['index']}: x and y displacement during takeoff",
                                 phases=[p for p in phase_spans if p[0] == "takeoff"])
            r.figure(fig, "x and y displacement during the takeoff phase, from the takeoff point (cf. Fig. 15). "
                          f"Range x {_fmt(td.get('x_range_m'))} m, y {_fmt(td.get('y_range_m'))} m; largest horizontal "
                          f"distance {_fmt(td.get('max_horizontal_m'))} m.")
        else:
            r.paragraph(f"Takeoff displacement: {td.get('reason', 'not available')}.", style="small")

        analysed = [p for p in f.get("phases", []) if p.get("channels")]
        if not analysed:
            r.paragraph("This flight has no takeoff, hover or landing phase to analyse.", style="warning")
        empty = [p for p in analysed if not any(c.get("lambda_max") is not None or c.get("lambda_s") is not None
                                                for c in p["channels"].values())]
        if empty:
            rows = []
            for p in empty:
                rows.append([p["phase"], _fmt(p["start_s"], 4), _fmt(p["duration_s"], 3),
                             "; ".join(_channel_group_reasons(p["channels"], opts.get("min_samples")))])
            r.heading(f"Flight {f['index']}: phases without any estimate", level=3)
            r.table(["phase", "start (s)", "duration (s)", "why no exponent"], rows,
                    caption="Phases where no channel could be estimated", align=["l", "r", "r", "l"],
                    note="Every channel of these phases is listed with its reason in results.json and exponents.csv.")
        for p in analysed:
            if p in empty:
                continue
            r.heading(f"Flight {f['index']}: {p['phase']}", level=3)
            _exponent_table(r, f, p)
            comp = p.get("comparison")
            cats = [_CHANNEL_LABELS[c] for c in CHANNELS]
            chans = p.get("channels", {})
            series = [{"label": "flight (95% CI)", "values": [chans[c].get("lambda_max") for c in CHANNELS],
                       "lo": [chans[c].get("ci_low") for c in CHANNELS], "hi": [chans[c].get("ci_high") for c in CHANNELS],
                       "hollow": [surrogate_fails(chans[c]) for c in CHANNELS]}]
            if comp:
                series.append({"label": "model", "values": [comp[c].get("model") for c in CHANNELS], "marker": "s"})
            if any(v is not None for v in series[0]["values"]) or comp:
                fig = F.exponent_errorbars(cats, series, title=f"Flight {f['index']} {p['phase']}: \u03bb_max per channel")
                r.figure(fig, "Largest exponent per channel with its 95% bootstrap interval (hollow: not significant "
                              "in the surrogate test)" + (", and the model's value for the same phase and cable." if comp else "."),
                         dpi=100)
            _divergence_figure(r, f, p)

    # -- model
    model = d.get("model") or {}
    mph = model.get("phases") or {}
    r.heading("Model prediction", new_page=True)
    if not mph:
        r.paragraph("The model prediction was not computed (" + (
            "disabled" if not opts.get("model", True) else "no cable density or no analysed phase") + ").",
            style="warning")
    else:
        r.paragraph(f"Lyapunov spectrum of the tethered-UAV model (Tang et al. 2024) for cable density "
                    f"{_fmt(model.get('density_g_cm3'))} g/cm\u00b3, parameter set "
                    f"{model.get('preset') or 'default'}, method {model.get('method')}.")
        for ph in ANALYSED_PHASES:
            ms = mph.get(ph)
            if not ms:
                continue
            if ms.get("reason"):
                r.paragraph(f"Model, {ph}: no spectrum: {ms['reason']}", style="warning")
                continue
            ht, h = ms.get("history_t"), ms.get("history")
            labels = _model_labels(ms)
            if ht is not None and h is not None:
                hl = [labels[i] for i in range(min(len(labels), 12)) if labels[i] in CHANNELS] or None
                fig = F.spectrum_convergence(ht, h, labels, title=f"Model, {ph}: exponent convergence", highlight=hl)
                r.figure(fig, f"Running exponent estimates of the model during {ph} against integration time "
                              "(cf. Tang et al. 2024, Figs. 8-10); the six state channels compared with the flight are "
                              "drawn in colour.", dpi=100)
        rows = []
        for ch in CHANNELS:
            rows.append([_CHANNEL_LABELS[ch]] + [_fmt(((mph.get(ph) or {}).get("per_channel") or {}).get(ch))
                                                 for ph in ANALYSED_PHASES])
        r.table(["channel"] + [f"{ph} (1/s)" for ph in ANALYSED_PHASES], rows,
                caption="Model exponents per channel and phase", align=["l", "r", "r", "r"])

    r.heading("Flight against model")
    mrows = _model_table_rows(d)
    has_model = any(p.get("comparison") for f in flights for p in f.get("phases", []))
    if mrows:
        r.table(["flight", "phase", "channel", "flight \u03bb (1/s)", "95% CI", "model \u03bb (1/s)",
                 "flight \u2212 model", "ratio", "model in CI", "same sign"], mrows,
                caption="Measured against predicted exponents (channels with a flight estimate)",
                note="\u2020 / red: not significant in the surrogate test. 'model in CI': the model's value lies "
                     "inside the flight's 95% bootstrap interval. Ratio and sign are not given where the model's "
                     "exponent is numerically zero (|\u03bb| < 1e-6 1/s). Channels without a flight estimate are "
                     "left out (the exponent tables give the reasons; all rows are in flight_vs_model.csv).",
                align=["c", "l", "l", "r", "r", "r", "r", "r", "c", "c"])
    elif has_model:
        r.paragraph("No channel of any analysed phase has a flight estimate, so there is nothing to compare with the "
                    "model (the exponent tables give the reasons).", style="warning")
    else:
        r.paragraph("No comparison is available (no model prediction or no analysed phase).", style="small")

    # -- log contents
    r.heading("Log contents")
    msgs = d.get("log_messages") or []
    counts = d.get("message_counts") or {}
    if msgs:
        det = Details(f"Text messages in the log ({len(msgs)} shown)")
        from .report import Table

        det.blocks.append(Table(["time (s)", "type", "text"],
                                [[_fmt(m.get("time_s"), 5), m.get("type", ""), m.get("text", "")] for m in msgs],
                                align=["r", "l", "l"]))
        r.add(det)
    else:
        r.paragraph("The log has no text messages.", style="small")
    if counts:
        top = sorted(counts.items(), key=lambda kv: (-int(kv[1] or 0), kv[0]))[:40]
        det = Details(f"Message types ({len(counts)}; most frequent first)")
        from .report import Table

        det.blocks.append(Table(["type", "count"], [[k, str(v)] for k, v in top], align=["l", "r"],
                                note=None if len(counts) <= 40 else f"{len(counts) - 40} rarer types in results.json."))
        r.add(det)

    # -- methods
    _methods(r, d)
    _render_pending(r, jobs)
    return Report(title=r.title, subtitle=r.subtitle, blocks=r.blocks, meta=r.meta)


def _channel_group_reasons(channels: dict, min_samples=None) -> list[str]:
    """Reasons with the channels that share them, short form (e.g. ``"x, y: the log has no ..."``)."""
    groups: dict[str, list[str]] = {}
    short_n: list[int] = []
    short_rate: set[str] = set()
    short_ch: list[str] = []
    for ch in CHANNELS:
        c = channels.get(ch) or {}
        reason = c.get("reason") or "no estimate"
        if reason.startswith("phase too short") and c.get("n") is not None:
            short_ch.append(ch)
            short_n.append(int(c["n"]))
            if c.get("dt"):
                short_rate.add(f"{1.0 / c['dt']:.3g} Hz")
            continue
        key = reason.replace(f" for {ch}", "")
        groups.setdefault(key, []).append(ch)
    out = []
    if short_ch:
        lo, hi = min(short_n), max(short_n)
        n = f"{lo}" if lo == hi else f"{lo}\u2013{hi}"
        need = f"; at least {min_samples} needed" if min_samples else ""
        out.append(f"{', '.join(short_ch)}: too short ({n} samples at {'/'.join(sorted(short_rate)) or '?'}{need})")
    out.extend(f"{', '.join(chs)}: {k}" for k, chs in groups.items())
    return out


def _model_labels(ms: dict) -> list[str]:
    labels = ms.get("labels") or ms.get("state_labels")
    if isinstance(labels, list) and labels:
        return [str(x) for x in labels]
    return ["x", "y", "z", "roll", "pitch", "yaw", "u", "v", "w", "p", "q", "r"]


def _methods(r, d: dict) -> None:
    params = d.get("parameters", {}) or {}
    lyap = params.get("lyapunov", {}) or {}
    opts = d.get("options", {}) or {}
    r.heading("Methods", new_page=True)
    r.paragraph(
        "Reading and segmentation. The log is read into SI units in a local north-east-up frame (x north, y east, "
        "z up, metres from home; roll, pitch, yaw in radians). The flight-phase segmentation splits each flight into "
        "takeoff, hover, landing, maneuver and ground from altitude, climb rate, throttle, arming and the autopilot's "
        "events" + (" (phase boundaries were given manually)." if opts.get("phases_override") else "."))
    r.paragraph(
        "Series. For every takeoff, hover and landing phase each channel is cut to the phase, NaNs and duplicated "
        "timestamps are dropped, sample-and-hold repeats are removed when more than "
        f"{int(HOLD_FRACTION * 100)}% of consecutive samples repeat exactly in runs of one regular length "
        "(upsampled GPS; irregular repeats are quantisation and are kept), and the series is "
        "resampled by linear interpolation to a uniform grid at its native rate (median sampling interval in the "
        "phase). Yaw is unwrapped first. Then the per-channel preprocessing below is applied; the same series feeds the "
        "surrogates, so the test compares like with like.")
    prep = params.get("preprocessing", {}) or {}
    why = params.get("preprocessing_why", {}) or {}
    r.table(["channel", "preprocessing", "why"],
            [[_CHANNEL_LABELS.get(c, c), prep.get(c, ""), why.get(c, "")] for c in CHANNELS],
            caption="Channel preprocessing", align=["l", "l", "l"])
    r.paragraph(
        "Exponent. The largest Lyapunov exponent is estimated with Rosenstein's method: delay embedding (lag from the "
        "first minimum of the average mutual information, dimension from Cao's false-neighbour statistics unless "
        "forced), nearest neighbours outside a Theiler window, the mean log divergence against time, and a straight "
        "line fitted to its linear region. The 95% interval is a moving-block bootstrap over reference points; the "
        f"p-value is a one-sided rank test against {opts.get('n_surrogates')} surrogate series "
        f"({_surrogate_kind(d)}) analysed with the identical pipeline. Each (flight, phase, channel) task has its "
        "own seed derived from "
        "the base seed and the task key, so results do not depend on --jobs.")
    r.paragraph(
        "Model. The tethered-UAV model of Tang et al. (2024) (rigid-body quadrotor with catenary cable tension) is "
        "integrated for the same phase and cable density, and its Lyapunov spectrum is computed; the exponents "
        "attached to x, y, z, roll, pitch and yaw are compared with the measured ones. The flight-against-model table "
        "reports the difference, the ratio, whether the model value lies in the flight's interval and whether the "
        "signs agree.")
    loc = params.get("local_stability") or {}
    if loc:
        r.paragraph(
            "Local stability. " + str(loc.get("method", "")) + ". Parameters (resampling interval, lag, dimension, "
            "Theiler window, horizons) are chosen once per phase type and channel from the pooled data (or read "
            "from --estimator-config) and used for the log, each flight and each phase alike; the ones used are the "
            "estimator_config of results.json. Interval: " + str(loc.get("bootstrap", "")) + ". Surrogates: "
            + str(loc.get("surrogates", "")) + ". False discovery rate: " + str(loc.get("fdr", "")) + ".")
        r.table(["local-stability setting", "value"], [[k, _short(v)] for k, v in loc.items() if k != "method"],
                caption="Local-stability settings", align=["l", "l"])
    auto = ("lag", "m", "theiler")
    r.table(["estimator setting", "value"],
            [[k, "automatic (per series)" if v is None and k in auto else _short(v)] for k, v in lyap.items()],
            caption="Exponent estimation settings", align=["l", "l"])
    seg = sorted((params.get("segmentation") or {}).items())
    if seg:
        r.table(["segmentation parameter", "value"], [[k, _short(v)] for k, v in seg], max_rows=80,
                caption="Phase segmentation parameters", align=["l", "r"])
    mp = (params.get("model") or {}).get("parameters")
    if isinstance(mp, dict) and mp:
        flat = _flatten(mp)
        from .report import Details, Table

        det = Details(f"Model parameter set ({len(flat)} values)")
        det.blocks.append(Table(["parameter", "value"], [[k, _short(v)] for k, v in flat[:200]], align=["l", "r"]))
        r.add(det)
    v = d.get("versions") or {}
    r.paragraph("Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()) + ".", style="small")
    r.paragraph("References: Rosenstein, Collins & De Luca (1993) Physica D 65, 117; Theiler et al. (1992) Physica D "
                "58, 77; Schreiber & Schmitz (1996) PRL 77, 635; Dingwell & Cusumano (2000) Chaos 10, 848; Bruijn, "
                "Meijer, Beek & van Di\u00ebn (2013) J. R. Soc. Interface 10, 20120999; Benjamini & Hochberg (1995) "
                "J. R. Stat. Soc. B 57, 289; Tang et al. (2024) Appl. Sci. 14, 4253.",
                style="small")


def _surrogate_kind(d: dict) -> str:
    names = {"iaaft": "IAAFT: same amplitude distribution and nearly the same power spectrum",
             "phase": "phase-randomised: same power spectrum"}
    for f in d.get("flights", []):
        for p in f.get("phases", []):
            for c in (p.get("channels") or {}).values():
                k = (c.get("parameters") or {}).get("surrogate_kind")
                if k:
                    return names.get(k, str(k))
    return "as configured in the estimator"


def _short(v, limit: int = 160) -> str:
    if isinstance(v, float):
        return _fmt(v, 4)
    s = json.dumps(v, ensure_ascii=False) if isinstance(v, (dict, list)) else str(v)
    return s if len(s) <= limit else s[: limit - 1] + "\u2026"


def _flatten(d: dict, prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.extend(_flatten(v, key + "."))
        else:
            out.append((key, v))
    return out
