"""One-call largest-Lyapunov-exponent estimate from a time series, with its uncertainty.

:func:`estimate_lle` runs the whole pipeline: de-mean, choose the delay,
Theiler window and embedding dimension (each overridable), compute
Rosenstein's mean log-divergence curve, choose and fit its linear region,
then a block bootstrap (confidence interval), a surrogate test (p-value) and
a sensitivity analysis (fit window +-25 %, m +- 1).  Everything needed to
reproduce the number is in :attr:`LyapunovEstimate.parameters`.

The exponent is reported **per unit time** (``lambda_max = slope / dt``) and
per sample.  For a closed-loop vehicle it is a finite-time local divergence
rate, not a proof of chaos; trust it only when ``surrogate_p <= 0.05``.

Observational noise is estimated from the data (high-order differences) and,
between 2 % and 30 % of the standard deviation, a scalar flow series is
smoothed before embedding (Gaussian, width ``lag / 6`` to ``lag / 3``
samples) and the fit window is restricted to the first 40 % of the
divergence curve's rise; ``noise="none"`` turns this off.  The interval
includes the method's own uncertainty (``_method_interval``).  Measured on
a catalogue of flows from the ``dysts`` package against Benettin/QR truths:
``benchmarks/bench_catalogue.py`` and ``docs/lyapunov.md``.

Accuracy (automatic parameters, natural log, 10 independent segments of one
long trajectory each; mean +- SD and range of the relative error of
``lambda_max``; full table in ``docs/lyapunov.md``):

* logistic r = 4 (ln 2), N = 5,000: -0.1 +- 0.2 % (-0.6 .. +0.2 %);
* Henon 1.4/0.3 (0.41922), N = 5,000: -1.1 +- 0.8 % (-1.9 .. +0.2 %);
* Lorenz 10/28/8/3 (0.9056), dt = 0.01: N = 5,000 +1.3 +- 20.1 %
  (-30.8 .. +39.4 %); N = 20,000 -5.2 +- 3.5 % (-10.8 .. -0.5 %);
  N = 10^6 -4.8 % (the method's known bias, ~ -5 %);
* Lorenz 16/45.92/4 (1.50), N = 10,000: -5.5 +- 2.7 %;
* Rossler 0.15/0.2/10 (0.090), dt = 0.1, N = 10,000: -20.2 +- 8.0 %.

The tests in ``tests/test_lyapunov_estimate.py`` set their tolerances from
these measurements.

References
----------
Rosenstein, Collins & De Luca (1993), Physica D 65, 117.
Theiler et al. (1992), Physica D 58, 77 (surrogate data).
Kunsch (1989), Ann. Statist. 17, 1217 (block bootstrap).

Size: about 800 lines, of which some 220 are docstrings recording what each step was validated
against; the rest is one estimator (embedding choice, divergence curve, fit, bootstrap) whose steps
share the refusal rules, so they stay together.
"""

from __future__ import annotations

import math
import warnings as _warnings
from typing import Any

import numpy as np

from . import embedding as _emb
from . import rosenstein as _ros

# The result type, the resampler and the surrogate test have modules of their own;
# everything callers have imported from here stays importable from here.
from .resample import resample_uniform
from .result import LyapunovEstimate, _refuse
from .surrogate_test import (  # noqa: F401
    SURROGATE_MAX_REF, SURROGATE_STOP_AFTER, SurrogatePlan, finish_surrogate_test, plan_surrogate_test,
    surrogate_exponents,
)

__all__ = ["LyapunovEstimate", "estimate_lle", "index_interval", "resample_uniform", "SurrogatePlan", "surrogate_exponents",
           "finish_surrogate_test"]

#: Default cap on the number of reference points of the divergence curve.
#: Longer series use every s-th vector as a reference (all vectors remain
#: neighbour candidates, so neighbour distances are those of the full set).
MAX_REF = 100_000
#: A densely sampled series (more than :data:`DENSE_REFS_PER_PERIOD` vectors per Theiler
#: window, i.e. per mean period) of more than :data:`DENSE_MAX_REF` vectors uses every s-th
#: vector as a reference, with s at most ``w // DENSE_REFS_PER_PERIOD``: references a fraction of
#: a period apart follow nearly the same pair of trajectories.  The stride is recorded as
#: ``parameters["ref_stride"]``.  On the analyze benchmark's 540 s hover at 50 Hz (27,000
#: vectors, w = 140-181: stride 2-3) this cut the roll estimate from 2.9 to 2.0 s and the yaw one
#: from 2.2 to 1.7 s; the exponents moved by under 0.5 % (roll 5.444 -> 5.421, yaw 4.3176 ->
#: 4.3178), with the same fit windows and surrogate p-values.  On the catalogue
#: (``benchmarks/bench_catalogue.py``, 2026-12-18): 30 points per period at N = 5,000 unchanged
#: (under 10,000 vectors); at N = 20,000 one case of 84 changed (Arneodo, w >= 100; a plain cap
#: of 10,000 references, stride 2 whatever the sampling, instead turned five cases between
#: refused and estimated); at 90 points per period (N = 15,000) two of 87 (Chua and
#: Shimizu-Morioka at 5 % noise); at 150 points per period (N = 25,000) the per-cell medians
#: stayed 14.0-14.1 / 24.0 / 19.8 % and the coverage went from 86 / 89 / 96 % to 89 / 89 / 96 %,
#: while nine of 88 cases moved by over 5 % in either direction (the fit window moved).
DENSE_MAX_REF = 10_000
DENSE_REFS_PER_PERIOD = 50

#: Reference points of each sensitivity variant (m +- 1, noise smoothing).  A variant is
#: reported as the estimate plus the change it makes on this common subset of reference
#: points (a paired difference, so the subset's own sampling error cancels).  On a
#: 27,000-sample 50 Hz hover (the analyze benchmark's log) this cut an estimate without
#: surrogates from 4.3 to 1.6 s (roll) and 4.8 to 2.4 s (yaw), and moved every variant by
#: under 0.5 % of the estimate (roll, yaw, z; the intervals by under 1 %).
SENSITIVITY_MAX_REF = 4_000


def _shifted_windows(a: int, b: int, kmax: int) -> dict[str, tuple[int, int]]:
    L = b - a
    q = max(1, int(round(0.25 * L)))
    h = max(1, int(round(0.125 * L)))
    wins = {
        "fit_shift_minus_25pct": (a - q, b - q),
        "fit_shift_plus_25pct": (a + q, b + q),
        "fit_narrow_25pct": (a + h, b - h),
        "fit_wide_25pct": (a - h, b + h),
    }
    out = {}
    for name, (s, e) in wins.items():
        s = max(0, s)
        e = min(kmax, e)
        if e - s >= 2:
            out[name] = (s, e)
    return out


#: Reference vectors of Cao's E1 when :func:`estimate_lle` chooses the dimension of one series.
#: More than the pooled estimator's 1,000 (:data:`~logcheck.lyapunov.embedding.CAO_REFERENCE_POINTS`,
#: a choice shared by many segments): E1 is compared with a threshold, and at 1,000 references its
#: scatter moved the choice on 6 of the catalogue's 96 cases (Lorenz at N = 5,000 with 5 % noise:
#: m 5 -> 6, error -14 % -> -27 %; the catalogue's median at 5 % noise went from 14.2 % to 20.4 %).
#: Cao runs once per series, never per surrogate, so the extra references cost little.
CAO_REFERENCE_POINTS = 2_000
#: Relative noise level (noise SD / series SD) above which the series is smoothed.
NOISE_MIN = 0.02
#: Above this relative noise level the series counts as noise-dominated: no smoothing.
NOISE_MAX = 0.3
#: Bias allowance (below, above) added to the interval as fractions of the estimate, plus
#: ``METHOD_NOISE_UNCERTAINTY`` times the relative noise level (see ``docs/lyapunov.md``,
#: "Intervals").  The spread of the method's variants and the bootstrap do not measure the
#: bias common to all variants; the catalogue benchmark does.  The allowance is
#: ``INTERVAL_SCALE * (INTERVAL_LOWER_RATIO, 1)``, asymmetric because Rosenstein's slope falls
#: short of the Benettin truth more often, and by more, than it exceeds it.
#: ``INTERVAL_SCALE`` is calibrated on the catalogue
#: (:func:`~logcheck.lyapunov.calibration.calibrate_interval`, ``bench_catalogue.py --calibrate``):
#: the 80 % split-conformal quantile of the allowance each clean case needs to be covered, taken
#: within each clean cell and the largest kept (``cellwise=True``).  The cells are the 28 scored
#: flows at 30 samples per period (N = 5,000 and 20,000), 90 (N = 15,000) and 150 (N = 25,000,
#: the density of a flight log's 50 Hz attitude), 108 clean estimates in all (2026-12-18): 0.529,
#: rounded up.  Left-one-flow-out, every cell at 0, 5 and 10 % noise is then covered in 82-100 %
#: of cases.  It was 0.36 (the quantile of the 30-sample cells pooled), which left the denser
#: clean cells at 71 % (90) and 79 % (150); 0.25, set by hand, before that.
INTERVAL_SCALE = 0.53
INTERVAL_LOWER_RATIO = 0.4
METHOD_REL_UNCERTAINTY = (INTERVAL_LOWER_RATIO * INTERVAL_SCALE, INTERVAL_SCALE)
METHOD_NOISE_UNCERTAINTY = (1.0, 2.0)
#: Share of the divergence curve's rise eligible for the fit when the series was smoothed
#: for noise (0.7 otherwise): the noise-dominated start leaves fewer e-folds, and the slope
#: bends down earlier.  On the catalogue dozen at N = 5,000 (two noise seeds), median |error|
#: 19-22 % -> 12-17 % at 5 % noise and 24 % -> 17 % at 10 % (0.5: 15-18 %, 27 %); on clean
#: series 0.7 stays better (12 % against 14 %).
NOISY_SAT_FRAC = 0.4
#: Share of the residual noise's expected squared distance subtracted from every pair's
#: squared distance after smoothing (see ``_residual_noise_var``).  Off: on the catalogue's
#: dozen it helped (5 % noise, N = 5,000: median |error| 12-19 % -> 7-9 %), but on the 24
#: scored catalogue flows it over-corrected (N = 5,000, 5 % / 10 % noise: median |error|
#: 14 % / 19 % without, 24 % / 34 % at 0.5, 27 % / 27 % at 1.0, with more refusals).
NOISE_FLOOR_FACTOR = 0.0
#: The finite-time warning fires when the fit window ends before this fraction of the
#: slowest time scale (:func:`_slowest_time_scale`).  Measured at N = 5,000, 30 samples per
#: period: DequanLi (truth 0.050 per time unit, estimate 3.8: a local rate) ends its fit at
#: 0.009 of it; Arneodo (estimate +13 %) at 0.017 (a false alarm); every other flow of the
#: dozen above 0.1 (Lorenz 0.20, Thomas 0.15).
FINITE_TIME_FACTOR = 0.05


def _noise_treatment(est, params, scalar, lag: int, noise) -> float:
    """Estimate the noise level and return the Gaussian smoothing width (samples; 0 = none).

    The width is ``lag / 6 * clip(eta / 0.05, 1, 2)`` samples for a relative
    noise level ``eta``: a linear smoothing filter is a smooth change of the
    embedding coordinates and leaves the exponents unchanged (Broomhead, Huke
    & Muldoon 1992), while it removes the noise above the signal's band.
    Chosen on the catalogue flows (30 samples per period, N = 5,000): at 5 %
    noise Lorenz went from 0.65 to 0.90 (truth 0.905), Chen from 1.27 to 1.38
    (2.00), Rossler from refused to 0.046 (0.072); Schreiber's simple noise
    reduction (:func:`~logcheck.lyapunov.noise.reduce_noise`) did no better
    (see that module).
    """
    from .noise import FLATNESS, noise_level

    if noise == "none" or noise is None or lag <= 1:
        params["noise_method"] = "none" if lag > 1 else "none (map: lag 1)"
        return 0.0
    sd = float(scalar.std())
    if noise == "auto":
        eta = noise_level(scalar, flatness=FLATNESS) / sd
        params["noise_method"] = "auto (high-order differences, flatness test)"
    else:
        eta = float(noise)
        if not (math.isfinite(eta) and eta >= 0):
            raise ValueError(f"noise must be 'auto', 'none' or a relative level >= 0 (got {noise!r})")
        params["noise_method"] = "given"
    params["noise_level_rel"] = float(eta)
    if eta <= NOISE_MIN:
        return 0.0
    if eta > NOISE_MAX:
        est.warnings.append(f"observational noise estimated at {100 * eta:.0f}% of the standard deviation: "
                            "the series is noise-dominated (not smoothed)")
        return 0.0
    width = float(lag / 6.0 * min(max(eta / 0.05, 1.0), 2.0))
    params["noise_smoothing_sigma_samples"] = width
    est.warnings.append(f"observational noise estimated at {100 * eta:.1f}% of the standard deviation: "
                        f"series smoothed (Gaussian, sigma {width:.2g} samples) before embedding")
    return width


def _residual_noise_var(params: dict, raw, width: float) -> float:
    """Variance of the white noise left after Gaussian smoothing of width ``width`` samples.

    A Gaussian kernel of SD ``width`` has squared weights summing to
    ``1 / (2 sqrt(pi) width)``; the noise SD is the estimated relative level
    times the raw series' SD.  Coordinates ``lag >= 6 width`` apart are
    practically uncorrelated, so a pair of m-dimensional vectors carries
    ``2 m`` times this variance (see ``noise_d2`` of
    :func:`~logcheck.lyapunov.rosenstein.divergence_curve`).  Subtracting it
    from the squared distances (``NOISE_FLOOR_FACTOR``, off by default): on the
    catalogue dozen with 5 % noise median |error| 12 % -> 9 % at N = 5,000 and
    22 % -> 8 % at N = 20,000, but worse on the wider catalogue (see there).
    """
    s = float(params.get("noise_level_rel", 0.0)) * float(np.std(raw))
    v = s * s / (2.0 * math.sqrt(math.pi) * float(width))
    params["noise_residual_sd"] = math.sqrt(v)
    return v


def gaussian_smooth(x, sigma: float, truncate: float = 4.0) -> np.ndarray:
    """Gaussian smoothing of a series with edge values held (``scipy.ndimage.gaussian_filter1d``
    with ``mode="nearest"``), in numpy alone.

    The kernel is ``exp(-k**2 / (2 sigma**2))`` for ``|k| <= int(truncate * sigma + 0.5)``,
    normalised to sum 1.  It matches scipy to 1e-12 (``tests/test_lyapunov_noise.py``) and spares
    each worker process the 0.7 s import of ``scipy.ndimage``.
    """
    a = np.asarray(x, dtype=np.float64)
    sigma = float(sigma)
    if a.size == 0 or not sigma > 0:
        return a.copy()
    r = int(truncate * sigma + 0.5)
    k = np.arange(-r, r + 1, dtype=np.float64)
    w = np.exp(-0.5 * (k / sigma) ** 2)
    w /= w.sum()
    padded = np.concatenate([np.full(r, a[0]), a, np.full(r, a[-1])])
    return np.convolve(padded, w, mode="valid")


def _smooth(x, width: float):
    y = gaussian_smooth(x, float(width))
    return y - y.mean()


def _slowest_time_scale(x, power_share: float = 0.10) -> float:
    """Slowest time scale of a series in samples: ``1 / f`` where ``f`` is the frequency below
    which ``power_share`` of the (non-DC) periodogram power lies."""
    a = np.asarray(x, dtype=np.float64)[: _emb.SELECTION_MAX_N]
    a = a - a.mean()
    p = np.abs(np.fft.rfft(a)) ** 2
    p[0] = 0.0
    tot = float(p.sum())
    if not tot > 0:
        return math.inf
    f = np.fft.rfftfreq(a.size)
    i = int(np.searchsorted(np.cumsum(p) / tot, power_share))
    i = min(max(i, 1), f.size - 1)
    return float(1.0 / f[i])


def index_interval(x) -> tuple[float | None, str | None]:
    """Median spacing of the time index of a pandas Series/DataFrame ``x`` and a note when it is irregular.

    ``(None, None)`` for anything without a numeric, increasing index (a numpy
    array, a default ``RangeIndex``).  Irregular means that more than 10 % of the
    intervals differ from the median by more than 1 %: such a series should be
    resampled first (:func:`resample_uniform`).
    """
    index = getattr(x, "index", None)
    if index is None or type(index).__name__ == "RangeIndex":
        return None, None
    try:
        t = np.asarray(index, dtype=np.float64)
    except (TypeError, ValueError):
        return None, None
    if t.ndim != 1 or t.size < 3 or not np.isfinite(t).all():
        return None, None
    d = np.diff(t)
    if not (d > 0).all():
        return None, "the series' time index is not increasing"
    med = float(np.median(d))
    off = float(np.mean(np.abs(d / med - 1.0) > 0.01))
    note = None if off <= 0.10 else (f"the series' time index is irregular ({100 * off:.0f}% of its intervals differ "
                                     f"from the median {med:.4g} by more than 1%): resample it first (resample_uniform)")
    return med, note


def _dt_notes(dt: float, idx_dt: float | None, idx_note: str | None) -> list[str]:
    notes = [idx_note] if idx_note else []
    if idx_dt is not None and abs(dt / idx_dt - 1.0) > 0.05:
        notes.append(f"dt = {dt:.4g} does not match the series' own sampling interval {idx_dt:.4g} "
                     f"({1.0 / idx_dt:.4g} Hz): the exponent's time unit is wrong by a factor {idx_dt / dt:.3g}")
    return notes


def estimate_lle(
    x,
    dt: float | None = None,
    *,
    lag: int | None = None,
    m: int | None = None,
    theiler: int | None = None,
    fit_range: tuple[float, float] | None = None,
    max_horizon: int | None = None,
    n_surrogates: int = 19,
    surrogate_kind: str = "iaaft",
    n_boot: int = 200,
    block: int | None = None,
    seed: int = 0,
    sensitivity: bool = True,
    min_n: int = 500,
    max_dim: int = 6,
    max_ref: int | None = MAX_REF,
    surrogate_max_ref: int | None = SURROGATE_MAX_REF,
    sensitivity_max_ref: int | None = SENSITIVITY_MAX_REF,
    surrogate_stop_after: int | None = SURROGATE_STOP_AFTER,
    surrogate_end_match: bool = True,
    dtype: str = "float64",
    workers: int = -1,
    fixed_pairs: bool = False,
    defer_surrogates: bool = False,
    noise: str | float = "auto",
) -> LyapunovEstimate:
    """Largest Lyapunov exponent of a uniformly sampled series (Rosenstein's method).

    Parameters
    ----------
    x : array_like, shape (N,) or (N, d)
        Scalar series (delay-embedded) or state matrix (columns z-scored, used
        as the embedding; ``lag``/``m`` do not apply).  Must be finite and
        uniformly sampled (see :func:`resample_uniform`).
    dt : float, optional
        Sampling interval (seconds, or the unit the exponent should use; 1 for maps).
        May be omitted when ``x`` is a pandas Series or DataFrame indexed by time
        (e.g. ``flight.attitude["roll_rad"]``): the median spacing of its index is
        used.  When both are given and differ by more than 5 %, or the index is
        irregular, a warning says so (:func:`index_interval`).
    lag : int, optional
        Delay in samples; default :func:`~logcheck.lyapunov.embedding.auto_lag`.
    m : int, optional
        Embedding dimension; default Cao's method (:func:`~logcheck.lyapunov.embedding.auto_dimension`, capped at ``max_dim``).
    theiler : int, optional
        Theiler window in samples; default the mean period (at least 2).
    fit_range : (float, float), optional
        Fit window in time units (``k * dt``); default automatic
        (:func:`~logcheck.lyapunov.rosenstein.fit_linear_region`).
    max_horizon : int, optional
        Steps of the divergence curve; default: grow until saturation.
    n_surrogates : int
        Surrogates for the rank test (0 = skip; >= 19 for alpha = 0.05).
    surrogate_kind : {"iaaft", "phase"}
    n_boot : int
        Bootstrap replicates (0 = skip).
    block : int, optional
        Bootstrap block length in samples (default and minimum: the Theiler window).
    seed : int
        Seeds the surrogates and the bootstrap.
    sensitivity : bool
        Compute the fit-window and m +- 1 sensitivity.
    min_n : int
        Refuse series shorter than this.
    max_dim : int
        Cap for the automatic embedding dimension (6: the reference systems
        need 2-4; noise-dominated series never saturate Cao's E1 and would
        otherwise pay for 8-10-dimensional neighbour searches).
    max_ref : int or None
        Cap on reference points (None = all, densely sampled series included); see
        :data:`MAX_REF` and :data:`DENSE_MAX_REF`.
    surrogate_max_ref : int or None
        Cap on reference points in the surrogate test (None = as ``max_ref``).
    sensitivity_max_ref : int or None
        Cap on reference points of the m +- 1 and noise-smoothing variants
        (:data:`SENSITIVITY_MAX_REF`; None = as the estimate).
    surrogate_stop_after : int or None
        Sequential surrogate test (Besag & Clifford 1991): stop drawing once this
        many surrogates reach the data's exponent (:data:`SURROGATE_STOP_AFTER`, 3),
        or more where the test could otherwise still reach 0.05 (5 for 99 surrogates;
        :func:`~logcheck.lyapunov.surrogate_test.sequential_stop`), with
        ``p = stop / draws``; None draws all ``n_surrogates`` and gives
        ``p = (1 + #reaching) / (n + 1)``.  A stopped test has ``p > 0.05``, so every
        decision at 0.05 is the full test's.
        The data's statistic for the test is recomputed with the *same*
        reference points, so data and surrogates stay exchangeable under the
        null hypothesis; see :data:`SURROGATE_MAX_REF`.
    surrogate_end_match : bool
        Trim up to 10 % at each end so that the first and last values and
        slopes match (:func:`~logcheck.lyapunov.surrogates.end_match`) before
        making surrogates; the data's test statistic is computed on the same
        segment.
    dtype : {"float64", "float32"}
        Arithmetic of the divergence loop.
    workers : int
        Threads for the KD-tree queries (-1 = all cores).
    fixed_pairs : bool
        Use only vectors that can be followed for the whole horizon as
        reference points and neighbour candidates (nolds/TISEAN convention;
        needs ``max_horizon`` or ``fit_range``).  Default: every vector, each
        pair contributing while both trajectories exist.
    defer_surrogates : bool
        Do not run the surrogates: leave a :class:`SurrogatePlan` in
        ``surrogate_plan`` (``surrogate_p`` stays NaN) for
        :func:`surrogate_exponents` and :func:`finish_surrogate_test`, e.g. to
        spread the surrogates of one long series over several processes.  The
        finished estimate is identical to the one computed in one call.
    noise : {"auto", "none"} or float
        Observational-noise treatment of a scalar flow series (lag > 1):
        ``"auto"`` estimates the noise level from the data
        (:func:`~logcheck.lyapunov.noise.noise_level`) and, when it is between
        :data:`NOISE_MIN` and :data:`NOISE_MAX` of the standard deviation,
        smooths the series before embedding (see :func:`_noise_treatment`);
        a float gives the relative noise level instead; ``"none"`` skips it.

    Returns
    -------
    LyapunovEstimate
        With ``reason`` set (and NaN exponent) when no estimate is possible:
        too short, non-finite or constant input, Theiler window too long, no
        linear region.
    """
    idx_dt, idx_note = index_interval(x)
    if dt is None:
        if idx_dt is None:
            raise ValueError("dt is needed: x has no time index to take the sampling interval from")
        dt = idx_dt
    a = np.asarray(x, dtype=np.float64)
    est = LyapunovEstimate(dt=float(dt) if isinstance(dt, (int, float, np.floating, np.integer)) else math.nan)
    params = est.parameters = _requested_parameters(
        seed=seed, min_n=min_n, n_surrogates=n_surrogates, surrogate_kind=surrogate_kind,
        surrogate_end_match=surrogate_end_match, surrogate_max_ref=surrogate_max_ref,
        sensitivity_max_ref=sensitivity_max_ref, surrogate_stop_after=surrogate_stop_after, n_boot=n_boot,
        max_dim=max_dim, max_ref=max_ref, dtype=dtype, lag=lag, m=m, theiler=theiler, fit_range=fit_range,
        max_horizon=max_horizon, block=block, fixed_pairs=fixed_pairs, noise=noise)
    if not (isinstance(dt, (int, float, np.floating, np.integer)) and math.isfinite(float(dt)) and float(dt) > 0):
        raise ValueError(f"dt must be a positive finite number (got {dt!r})")
    dt = float(dt)
    for note in _dt_notes(dt, idx_dt, idx_note):
        _warnings.warn(note, stacklevel=2)
        est.warnings.append(note)
    if a.ndim not in (1, 2) or (a.ndim == 2 and a.shape[1] < 1):
        raise ValueError(f"x must be 1-D (series) or 2-D (states), got shape {a.shape}")
    est.n = int(a.shape[0])
    if a.shape[0] < min_n:
        return _refuse(est, f"series too short: {a.shape[0]} samples < min_n={min_n}")
    states = a.ndim == 2
    refusal, a, scalar = _standardised(a)
    if refusal is not None:
        return _refuse(est, refusal)
    # ---- embedding parameters ----
    a, scalar, probe, w, lag_v, m_v, raw_scalar, noise_width = _choose_embedding(
        est, params, a, scalar, states, lag=lag, m=m, theiler=theiler, noise=noise, max_dim=max_dim, workers=workers)
    est.lag, est.embedding_dimension, est.theiler_window = int(lag_v), int(m_v), int(w)
    nv = a.shape[0] - (0 if states else (m_v - 1) * lag_v)
    params["n_vectors"] = int(nv)
    if nv < 4 * (2 * w + 1) or nv < 50:
        return _refuse(est, f"Theiler window too long: {w} samples for {nv} embedded vectors (need at least 8 w + 4)")
    mp = _emb.mean_period(probe)
    if math.isfinite(mp) and a.shape[0] < 10 * mp:
        est.warnings.append(f"series covers only {a.shape[0] / mp:.1f} mean periods (< 10): the estimate is unreliable")
    # ---- divergence curve ----
    curve, emb_input, fit_idx, run, stride, np_dtype, nd2 = _divergence_curve(
        est, params, a, states=states, w=w, lag_v=lag_v, m_v=m_v, nv=nv, dt=dt, block=block, max_ref=max_ref,
        dtype=dtype, fit_range=fit_range, max_horizon=max_horizon, fixed_pairs=fixed_pairs, raw_scalar=raw_scalar,
        noise_width=noise_width, workers=workers)
    est.times = curve.k * dt
    est.divergence = curve.mean
    est.pairs = curve.counts
    if curve.n_pairs < 10:
        return _refuse(est, f"only {curve.n_pairs} neighbour pairs found")
    # ---- short-term rate and fit ----
    fit, skip = _fit_divergence(est, params, curve, fit_idx=fit_idx, states=states, m_v=m_v, lag_v=lag_v, w=w,
                                noise_width=noise_width, dt=dt, probe=probe)
    if fit is None:
        return est
    # ---- bootstrap ----
    _bootstrap_interval(est, params, curve, fit, n_boot=n_boot, run=run, seed=seed, dt=dt)
    # ---- surrogates ----
    if n_surrogates and n_surrogates > 0:
        _surrogate_stage(est, curve, fit, a if states else scalar, defer_surrogates, states=states, full_n=a.shape[0],
                         lag=lag_v, m=m_v, theiler=w, stride=stride, n_surrogates=n_surrogates, kind=surrogate_kind,
                         seed=seed, end_match_ends=surrogate_end_match, max_ref=max_ref,
                         surrogate_max_ref=surrogate_max_ref, fixed_pairs=fixed_pairs, dtype=dtype, workers=workers,
                         noise_d2=nd2(m_v), stop_after=surrogate_stop_after)
    # ---- sensitivity ----
    if sensitivity:
        _sensitivity(est, curve, fit, fit_idx=fit_idx, skip=skip, noise_width=noise_width, states=states,
                     emb_input=emb_input, scalar=scalar, raw_scalar=raw_scalar, n=a.shape[0], nv=nv, lag=lag_v,
                     m=m_v, theiler=w, stride=stride, fixed_pairs=fixed_pairs, max_ref=sensitivity_max_ref,
                     np_dtype=np_dtype, workers=workers, nd2=nd2)
    _method_interval(est, params)
    return est


def _requested_parameters(*, seed, min_n, n_surrogates, surrogate_kind, surrogate_end_match, surrogate_max_ref,
                          sensitivity_max_ref, surrogate_stop_after, n_boot, max_dim, max_ref, dtype, lag, m, theiler,
                          fit_range, max_horizon, block, fixed_pairs, noise) -> dict[str, Any]:
    """The estimate's ``parameters`` as requested (the choices made are added as the estimate goes on)."""
    return {
        "method": "rosenstein1993",
        "seed": int(seed),
        "min_n": int(min_n),
        "n_surrogates": int(n_surrogates),
        "surrogate_kind": surrogate_kind,
        "surrogate_end_match": bool(surrogate_end_match),
        "surrogate_max_ref": surrogate_max_ref,
        "sensitivity_max_ref": sensitivity_max_ref,
        "surrogate_stop_after": surrogate_stop_after,
        "n_boot": int(n_boot),
        "max_dim": int(max_dim),
        "max_ref": max_ref,
        "dtype": dtype,
        "lag_requested": lag,
        "m_requested": m,
        "theiler_requested": theiler,
        "fit_range_requested": list(fit_range) if fit_range is not None else None,
        "max_horizon_requested": max_horizon,
        "block_requested": block,
        "fixed_pairs": bool(fixed_pairs),
        "noise_requested": noise,
    }


def _standardised(a):
    """``(refusal, a, scalar)``: the series centred (a state matrix: each column standardised).

    ``refusal`` is why the input cannot be estimated (non-finite values, a
    constant series or column), else ``None``; ``scalar`` is the centred
    series, ``None`` for states.
    """
    nonfinite = int((~np.isfinite(a)).sum())
    if nonfinite:
        return f"{nonfinite} non-finite values (clean or resample the series first)", a, None
    if a.ndim == 2:
        sd = a.std(axis=0)
        if np.any(sd <= 1e-12 * np.maximum(np.abs(a).max(axis=0), 1e-300)) or np.any(sd == 0):
            return "a state column is constant", a, None
        return None, (a - a.mean(axis=0)) / sd, None
    sd = float(a.std())
    if not sd > 1e-12 * max(float(np.abs(a).max()), 1e-300):
        return "series is constant", a, None
    a = a - a.mean()
    return None, a, a


def _surrogate_stage(est: LyapunovEstimate, curve, fit, series, defer: bool, **plan_kw) -> None:
    """Plan the surrogate test of ``est`` and, unless ``defer``, run it sequentially and record its verdict.

    ``plan_kw`` are the keywords of :func:`plan_surrogate_test`; a deferred
    plan is kept on the estimate for the caller to run (in pieces).
    """
    plan = plan_surrogate_test(est, curve, fit, series, **plan_kw)
    if not defer:
        finish_surrogate_test(est, surrogate_exponents(plan, sequential=True), plan)


def _choose_embedding(est: LyapunovEstimate, params: dict, a, scalar, states: bool, *, lag, m, theiler, noise,
                      max_dim: int, workers: int):
    """Theiler window, lag, noise treatment and embedding dimension of :func:`estimate_lle`.

    Returns ``(a, scalar, probe, w, lag, m, raw_scalar, noise_width)``: the series to embed
    (smoothed where the noise treatment says so), the one the parameters were read from, and
    the unsmoothed scalar with the smoothing width (None and 0 for a state matrix).
    """
    probe = scalar if scalar is not None else a[:, 0]
    if theiler is None:
        if states:
            w = max(_emb.theiler_window(a[:, c]) for c in range(a.shape[1]))
        else:
            w = _emb.theiler_window(probe)
        params["theiler_method"] = "mean_period"
    else:
        w = int(theiler)
        params["theiler_method"] = "given"
    w = int(max(w, 0))
    if states:
        lag_v, m_v = 1, int(a.shape[1])
        params["lag_method"] = "states"
        params["m_method"] = "states"
    else:
        if lag is None:
            lag_v, how = _emb.auto_lag(probe)
            params["lag_method"] = how
        else:
            lag_v = int(lag)
            params["lag_method"] = "given"
        if lag_v < 1:
            raise ValueError(f"lag must be >= 1 (got {lag_v})")
        # ---- observational noise (flows only: a map's differences are all signal) ----
        raw_scalar = scalar
        noise_width = _noise_treatment(est, params, scalar, lag_v, noise)
        if noise_width:
            scalar = _smooth(raw_scalar, noise_width)
            a = scalar
            probe = scalar
            if theiler is None:
                w = int(max(_emb.theiler_window(probe), 0))
        if m is None:
            if a.size - 2 * w - max_dim * lag_v < 50:
                m_v, info = 2, {"method": "default (too short for Cao)"}
            else:
                m_v, info = _emb.auto_dimension(probe, lag_v, max_dim=max_dim, theiler=w, workers=workers,
                                                n_ref=CAO_REFERENCE_POINTS)
                params["cao_reference_points"] = CAO_REFERENCE_POINTS
            params["m_method"] = info.get("method")
            params["cao_E1"] = info.get("E1")
            params["cao_E2"] = info.get("E2")
            if info.get("method") == "cao" and not info.get("saturated"):
                est.warnings.append(f"Cao's E1 did not saturate up to m={max_dim}: the series may be noise-dominated")
        else:
            m_v = int(m)
            params["m_method"] = "given"
        if m_v < 1:
            raise ValueError(f"m must be >= 1 (got {m_v})")
    if states:
        raw_scalar, noise_width = None, 0.0
    return a, scalar, probe, w, lag_v, m_v, raw_scalar, noise_width


def _divergence_curve(est: LyapunovEstimate, params: dict, a, *, states: bool, w: int, lag_v: int, m_v: int, nv: int,
                      dt: float, block, max_ref, dtype, fit_range, max_horizon, fixed_pairs: bool, raw_scalar,
                      noise_width: float, workers: int):
    """The mean log divergence curve of :func:`estimate_lle` with its bootstrap blocks.

    Returns ``(curve, emb_input, fit_idx, run, stride, np_dtype, nd2)``; ``nd2(m)`` is the squared
    distance the residual noise adds to a pair in ``m`` dimensions.
    """
    block_v = int(max(w, 1) if block is None else max(int(block), w, 1))
    run = 4
    base = int(max(math.ceil(block_v / run), math.ceil(nv / 4000), 1))
    run = int(math.ceil(block_v / base))
    stride = 1 if not max_ref else int(max(1, math.ceil(nv / int(max_ref))))
    if max_ref and nv > DENSE_MAX_REF:
        stride = int(max(stride, min(math.ceil(nv / DENSE_MAX_REF), w // DENSE_REFS_PER_PERIOD)))
    np_dtype = np.float32 if str(dtype) == "float32" else np.float64
    emb_input = a
    fit_idx = None
    if fit_range is not None:
        s0 = int(round(float(fit_range[0]) / dt))
        e0 = int(round(float(fit_range[1]) / dt))
        if e0 - s0 < 1 or s0 < 0:
            raise ValueError(f"fit_range {fit_range} is empty or negative")
        fit_idx = (s0, e0)
    horizon: int | str
    if max_horizon is not None:
        horizon = int(max_horizon)
    elif fit_idx is not None:
        horizon = int(fit_idx[1] + max(1, (fit_idx[1] - fit_idx[0]) // 2))
    else:
        horizon = "auto"
    if fixed_pairs and horizon == "auto":
        raise ValueError("fixed_pairs=True needs max_horizon or fit_range")
    sres2 = _residual_noise_var(params, raw_scalar, noise_width) if noise_width else 0.0

    def nd2(mm, width_factor=1.0):
        """Squared distance the residual noise adds to a pair in m = mm dimensions."""
        return NOISE_FLOOR_FACTOR * 2.0 * mm * sres2 / width_factor

    curve = _ros.divergence_curve(
        emb_input, lag=lag_v, m=m_v, theiler=w, max_horizon=horizon, ref_stride=stride,
        block_len=base, dtype=np_dtype, workers=workers, followable=bool(fixed_pairs), noise_d2=nd2(m_v),
    )
    params.update(
        {
            "horizon": int(curve.k[-1]),
            "ref_stride": int(stride),
            "n_ref": curve.n_ref,
            "n_pairs": curve.n_pairs,
            "n_unresolved": curve.n_unresolved,
            "nn_dist_median": curve.nn_dist_median,
            "block": int(base * run),
            "block_base": int(base),
            "block_run": int(run),
            "states": bool(states),
        }
    )
    if curve.n_unresolved:
        est.warnings.append(f"{curve.n_unresolved} reference points have no neighbour outside the Theiler window (or only duplicates)")
    return curve, emb_input, fit_idx, run, stride, np_dtype, nd2


def _fit_divergence(est: LyapunovEstimate, params: dict, curve, *, fit_idx, states: bool, m_v: int, lag_v: int, w: int,
                    noise_width: float, dt: float, probe):
    """The short-term rate, the fit of the linear region (or of ``fit_idx``) and its warnings.

    Returns ``(fit, skip)``; ``fit`` is None when no fit was possible (``est`` is then refused).
    """
    skip = 0 if states else (m_v - 1) * lag_v
    win = _ros.initial_rise(curve.mean, skip=skip)
    if win is not None:
        fs = _ros.fit_fixed(curve.mean, win[0], win[1], method="initial-rise")
        if fs.ok:
            est.lambda_short_term = float(fs.slope / dt)
            est.short_term_range = (win[0] * dt, win[1] * dt)
    # ---- fit ----
    if fit_idx is not None:
        e = min(fit_idx[1], curve.k[-1])
        fit = _ros.fit_fixed(curve.mean, fit_idx[0], e, method="given")
    else:
        fit = _ros.fit_linear_region(curve.mean, skip=skip, sat_frac=NOISY_SAT_FRAC if noise_width else 0.7)
    params["fit_method"] = fit.method
    params["fit_stderr"] = fit.stderr / dt if math.isfinite(fit.stderr) else math.nan
    params["fit_diagnostics"] = fit.diagnostics
    est.fit_start, est.fit_end = int(fit.start), int(fit.end)
    est.fit_range = (fit.start * dt, fit.end * dt)
    if not fit.ok:
        _refuse(est, fit.reason or "fit failed")
        return None, skip
    est.lambda_per_sample = float(fit.slope)
    est.lambda_max = float(fit.slope / dt)
    est.r_squared = float(fit.r_squared)
    n_fit = fit.end - fit.start + 1
    if fit.start == 0 and not (lag_v == 1 and w <= 10):
        est.warnings.append("the fit window starts at k = 0 (no transient skipped)")
    if n_fit < 5:
        est.warnings.append(f"the fit window has only {n_fit} points")
    if fit.slope * (fit.end - fit.start) < 1.0:
        est.warnings.append("the fit window covers less than one e-fold of divergence")
    if math.isfinite(est.r_squared) and est.r_squared < 0.95:
        est.warnings.append(f"poor linear fit (R^2 = {est.r_squared:.3f})")
    t_slow = _slowest_time_scale(probe)
    params["slowest_time_scale"] = t_slow * dt
    if fit.end < FINITE_TIME_FACTOR * t_slow:
        est.warnings.append(
            f"finite-time rate: the fit window ends at {fit.end * dt:.3g} time units, under "
            f"{100 * FINITE_TIME_FACTOR:.0f}% of the series' slowest time scale ({t_slow * dt:.3g} time units, "
            "10% of the power is slower); the slope may be a local divergence rate, not the asymptotic exponent")
    return fit, skip


def _bootstrap_interval(est: LyapunovEstimate, params: dict, curve, fit, *, n_boot: int, run: int, seed: int,
                        dt: float) -> None:
    """The block-bootstrap interval of the fitted slope (``ci_low``, ``ci_high``, ``stderr``)."""
    from .bootstrap import block_bootstrap_ci

    if n_boot and n_boot >= 2:
        bs = block_bootstrap_ci(
            curve.block_sums, curve.block_counts, fit.start, fit.end, n_boot=int(n_boot), run=run,
            seed=np.random.default_rng(np.random.SeedSequence([int(seed), 2])),
        )
        est.ci_low, est.ci_high, est.stderr = bs.ci_low / dt, bs.ci_high / dt, bs.stderr / dt
        params["bootstrap_blocks"] = bs.n_blocks
        if bs.n_blocks < 20:
            est.warnings.append(f"only {bs.n_blocks} bootstrap blocks: the interval is coarse")


def _sensitivity(est: LyapunovEstimate, curve, fit, *, fit_idx, skip: int, noise_width: float, states: bool,
                 emb_input, scalar, raw_scalar, n: int, nv: int, lag: int, m: int, theiler: int, stride: int,
                 fixed_pairs: bool, max_ref, np_dtype, workers: int, nd2) -> None:
    """Fill ``est.sensitivity``: the exponent under the method's variants (in place).

    Variants: the fit window shifted, narrowed and widened by 25 %
    (:func:`_shifted_windows`), the automatic window's other eligibility rule,
    and for a scalar series m - 1, m + 1 and the noise smoothing halved and
    1.5x.  The embedding variants run on a common subset of at most
    ``max_ref`` reference points and are reported as the estimate plus the
    change they make on that subset.  Warns when the window or m + 1 move the
    estimate by more than 25 %.
    """
    params = est.parameters
    dt = est.dt
    fit_h = int(fit.end)
    sens: dict[str, Any] = {}
    for name, (s0, e0) in _shifted_windows(fit.start, fit.end, int(curve.k[-1])).items():
        f = _ros.fit_fixed(curve.mean, s0, e0)
        sens[name] = f.slope / dt
    if fit_idx is None:
        # the other eligibility rule of the automatic window (0.7 / 0.4 of the rise)
        f = _ros.fit_linear_region(curve.mean, skip=skip, sat_frac=0.7 if noise_width else NOISY_SAT_FRAC)
        sens["fit_rule_alt"] = f.slope / dt if f.ok else None
    if not states:
        # Variants are run on a common subset of at most SENSITIVITY_MAX_REF reference points and
        # reported as the estimate plus the change they make on that subset (a paired difference).
        s_stride, shift = stride, 0.0
        if max_ref and not fixed_pairs and nv > int(max_ref) * stride:
            s_stride = int(math.ceil(nv / int(max_ref)))
            refs = np.arange(0, nv, s_stride)
            known = _ros.subsegment_neighbors(curve, 0, nv, refs)
            c = _ros.divergence_curve(
                emb_input, lag=lag, m=m, theiler=theiler, max_horizon=fit_h, ref_stride=s_stride,
                block_len=0, dtype=np_dtype, workers=workers, neighbors=known, noise_d2=nd2(m),
            )
            shift = est.lambda_max - _ros.fit_fixed(c.mean, fit.start, fit.end).slope / dt
        params["sensitivity_ref_stride"] = int(s_stride)
        for name, mm in (("m_minus_1", m - 1), ("m_plus_1", m + 1)):
            if mm < 1 or n - (mm - 1) * lag < 4 * (2 * theiler + 1):
                sens[name] = None
                continue
            c = _ros.divergence_curve(
                scalar, lag=lag, m=mm, theiler=theiler, max_horizon=fit_h, ref_stride=s_stride,
                block_len=0, dtype=np_dtype, workers=workers, noise_d2=nd2(mm),
            )
            sens[name] = _ros.fit_fixed(c.mean, fit.start, fit.end).slope / dt + shift
        if noise_width:
            for name, fac in (("noise_smoothing_half", 0.5), ("noise_smoothing_1.5x", 1.5)):
                c = _ros.divergence_curve(
                    _smooth(raw_scalar, fac * noise_width), lag=lag, m=m, theiler=theiler, max_horizon=fit_h,
                    ref_stride=s_stride, block_len=0, dtype=np_dtype, workers=workers, noise_d2=nd2(m, fac),
                )
                sens[name] = _ros.fit_fixed(c.mean, fit.start, fit.end).slope / dt + shift

    def _maxrel(keys):
        vals = [sens[k] for k in keys if sens.get(k) is not None and math.isfinite(sens[k])]
        if not vals or est.lambda_max == 0:
            return None
        return float(max(abs(v / est.lambda_max - 1.0) for v in vals))

    win_keys = [k for k in sens if k.startswith("fit_") and k != "fit_rule_alt"]
    sens["max_rel_change_window"] = _maxrel(win_keys)
    sens["max_rel_change_m"] = _maxrel(["m_minus_1", "m_plus_1"])
    sens["max_rel_change"] = _maxrel(win_keys + ["m_minus_1", "m_plus_1"])
    est.sensitivity = sens
    # m - 1 below the minimal embedding dimension is expected to differ (it is reported, not warned about)
    warn_rel = _maxrel(win_keys + ["m_plus_1"])
    if warn_rel is not None and warn_rel > 0.25:
        est.warnings.append(f"the estimate moves by {100 * warn_rel:.0f}% when the fit window changes by 25% or m by +1")


def _method_interval(est: LyapunovEstimate, params: dict) -> None:
    """Widen the bootstrap interval by the method's own uncertainty (in place).

    The bootstrap (``ci_boot_low`` .. ``ci_boot_high``, kept) measures the
    sampling noise of the reference points only.  The reported interval adds,
    on each side and in quadrature with the bootstrap half-width, the largest
    departure of the method's variants (fit window shifted, narrowed, widened
    by 25 %; m + 1; the noise smoothing halved and 1.5x when it was applied),
    and then the bias allowance :data:`METHOD_REL_UNCERTAINTY` +
    :data:`METHOD_NOISE_UNCERTAINTY` x (relative noise level) of the estimate
    (asymmetric: the method underestimates more often than it overestimates;
    measured on the catalogue benchmark).
    """
    lam = est.lambda_max
    if not math.isfinite(lam):
        return
    est.ci_boot_low, est.ci_boot_high = est.ci_low, est.ci_high
    keys = [k for k in est.sensitivity if k.startswith("fit_") or k in ("m_plus_1",) or k.startswith("noise_")]
    vals = [float(est.sensitivity[k]) for k in keys
            if est.sensitivity.get(k) is not None and math.isfinite(est.sensitivity[k])]
    lo_v = min([lam] + vals)
    hi_v = max([lam] + vals)
    bl = lam - est.ci_low if math.isfinite(est.ci_low) else 0.0
    bh = est.ci_high - lam if math.isfinite(est.ci_high) else 0.0
    eta = float(params.get("noise_level_rel") or 0.0)
    eta = min(eta, NOISE_MAX) if math.isfinite(eta) else 0.0
    rel_lo = (METHOD_REL_UNCERTAINTY[0] + METHOD_NOISE_UNCERTAINTY[0] * eta) * abs(lam)
    rel_hi = (METHOD_REL_UNCERTAINTY[1] + METHOD_NOISE_UNCERTAINTY[1] * eta) * abs(lam)
    est.ci_low = float(lam - math.hypot(max(bl, 0.0), lam - lo_v) - rel_lo)
    est.ci_high = float(lam + math.hypot(max(bh, 0.0), hi_v - lam) + rel_hi)
    params["interval"] = {"method": "bootstrap + method variants + bias allowance", "variants": keys,
                          "bias_allowance": [rel_lo / abs(lam) if lam else 0.0, rel_hi / abs(lam) if lam else 0.0],
                          "boot": [est.ci_boot_low, est.ci_boot_high], "variant_range": [float(lo_v), float(hi_v)],
                          "noise_level_rel": eta, "scale": INTERVAL_SCALE,
                          "lower_ratio": INTERVAL_LOWER_RATIO, "noise_coefficients": list(METHOD_NOISE_UNCERTAINTY)}
