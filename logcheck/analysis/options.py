"""What changes the numbers of an analysis: :class:`AnalysisOptions`, and the worker count."""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from typing import Any, Callable

from .._hashing import file_sha256
from ..errors import LogcheckError
from ..series import DEFAULT_PREPROCESSING, PREPROCESSING_METHODS
from ..vocabulary import ALL_CHANNELS


#: Fewest uniform samples of one phase for the automatic linear-region estimate (lambda_max) of that phase alone.
LINEAR_REGION_MIN_SAMPLES = 500


ProgressFn = Callable[[str, int, int], None]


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


def _coerce_options(options) -> AnalysisOptions:
    if options is None:
        return AnalysisOptions()
    if isinstance(options, AnalysisOptions):
        return options
    if isinstance(options, dict):
        return AnalysisOptions.from_dict(options)
    raise TypeError(f"options must be AnalysisOptions or dict, not {type(options).__name__}")


def resolve_jobs(jobs: int | None) -> int:
    """``jobs`` as a worker count: None or 0 means all cores."""
    if jobs is None or int(jobs) <= 0:
        return max(1, os.cpu_count() or 1)
    return int(jobs)
