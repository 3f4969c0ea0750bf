"""The statistics and per-flight records of a comparison (``stats`` and ``flights`` of ``comparison.json``).

Part of the schema in :mod:`logcheck.compare.result`: fields are keys in the file's order.
Exponents, means, CIs and differences in 1/s; percentage changes in %; displacements in m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Optional

from ._record import Record, absent

__all__ = ["ChannelStats", "FlightRecord", "OverallChange", "PhaseStats", "VsBaseline"]


@dataclass
class VsBaseline(Record):
    """One channel of a group against the baseline (``stats[label][phase].channels[c].vs_baseline``).

    Attributes
    ----------
    baseline_mean : float or None
        The baseline's mean per-flight exponent (1/s).
    pct_change : float or None
        ``100 (mean - baseline_mean) / |baseline_mean|`` (%); None when ``|baseline_mean|`` is
        at most ``settings.pct_floor_1_s``.
    arrow : str or None
        ``"↑"``, ``"↓"`` or ``"─"`` for the sign of ``pct_change``.
    pct_ci_low, pct_ci_high : float or None
        Bootstrap CI of ``pct_change`` (%).
    difference : float or None
        ``mean - baseline_mean`` (1/s).
    p_value, u : float or None
        Two-sided Mann-Whitney U test of the group's per-flight exponents against the baseline's.
    test_method : str or None
        ``"exact"``, ``"asymptotic"`` or ``"all values equal"``.
    min_attainable_p : float
        The smallest p the two sample sizes allow.
    n_group, n_baseline : int
        Flights with an estimate in the group and in the baseline.
    note : str or None
        Why there is no test or no percentage.
    p_holm : float or None
        ``p_value`` Holm-adjusted over the channels of this group x phase.
    significant : bool or None
        ``p_holm < settings.alpha``; None without a test.
    baseline_ci_covers_zero : bool, absent when None
        True when the baseline's CI covers 0: the channel is left out of the overall change.
    """

    baseline_mean: Optional[float]
    pct_change: Optional[float]
    arrow: Optional[str]
    pct_ci_low: Optional[float]
    pct_ci_high: Optional[float]
    difference: Optional[float]
    p_value: Optional[float]
    u: Optional[float]
    test_method: Optional[str]
    min_attainable_p: float
    n_group: int
    n_baseline: int
    note: Optional[str]
    p_holm: Optional[float] = None
    significant: Optional[bool] = None
    baseline_ci_covers_zero: Optional[bool] = absent()


@dataclass
class ChannelStats(Record):
    """One group x phase x channel (``stats[label][phase].channels[c]``): the per-flight exponents.

    Attributes
    ----------
    n, n_missing : int
        Flights with and without an estimate.
    mean, median, std : float or None
        Of the per-flight exponents (1/s); ``std`` with ddof=1, None for fewer than two.
    ci_low, ci_high : float or None
        Percentile bootstrap CI of the mean (1/s), at ``settings.ci_level``.
    values : list of float or None
        Every flight's exponent (1/s), in the order of ``groups[i].flights``; None = missing.
    note : str or None
        Why there is no CI.
    vs_baseline : VsBaseline, absent when None
        Against the baseline (absent for the baseline itself).
    """

    n: int
    n_missing: int
    mean: Optional[float]
    median: Optional[float]
    std: Optional[float]
    ci_low: Optional[float]
    ci_high: Optional[float]
    values: list[Optional[float]] = field(repr=False)
    note: Optional[str]
    vs_baseline: Optional[VsBaseline] = absent()

    _nested: ClassVar[dict[str, Any]] = {"vs_baseline": VsBaseline}


@dataclass
class OverallChange(Record):
    """The overall stability change of a group x phase against the baseline (``stats[label][phase].overall``).

    Over one channel set per phase, the same for every group (channels with a percentage change in
    every group whose baseline CI does not cover 0).

    Attributes
    ----------
    overall_change_pct : float or None
        ``sum_abs_pct`` (%): the size of the change (the report's headline).
    signed_sum_pct : float or None
        The sum of the channels' percentage changes (%; > 0: less stable; Tang et al. 2024, Tables 2-4).
    channels_used : list of str
        The channels summed.
    direction : str or None
        ``"less stable"``, ``"more stable"`` or ``"unchanged"`` (the sign of ``signed_sum_pct``).
    p_value : float or None
        Label-permutation test of the sum of |% change| (None with fewer than two flights a side).
    n_perm : int
        Relabellings used (0 without a test).
    exact : bool or None
        Every relabelling was used.
    significant : bool or None
        ``p_value < settings.alpha``.
    n_group, n_baseline : int
        Flights with an estimate.
    note : str or None
        Why there is no test.
    channels_flagged_near_zero_baseline : list of str or None
        Channels left out because the baseline's CI covers 0.
    sum_abs_pct : float or None
        The sum of the magnitudes of the channels' percentage changes (%).
    """

    overall_change_pct: Optional[float]
    signed_sum_pct: Optional[float]
    channels_used: list[str]
    direction: Optional[str]
    p_value: Optional[float]
    n_perm: int
    exact: Optional[bool]
    significant: Optional[bool]
    n_group: int
    n_baseline: int
    note: Optional[str]
    channels_flagged_near_zero_baseline: Optional[list[str]] = None
    sum_abs_pct: Optional[float] = None


@dataclass
class PhaseStats(Record):
    """One group x phase (``stats[label][phase]``).

    Attributes
    ----------
    channels : dict of str to ChannelStats
        Per channel, in ``channels`` order.
    n_flights : int
        The group's flights (with or without an estimate in this phase).
    overall : OverallChange, absent when None
        The overall change against the baseline (absent for the baseline).
    """

    channels: dict[str, ChannelStats]
    n_flights: int
    overall: Optional[OverallChange] = absent()

    _nested: ClassVar[dict[str, Any]] = {"channels": ("dict", ChannelStats), "overall": OverallChange}


@dataclass
class FlightRecord(Record):
    """One flight (``flights[i]``): its exponents and its takeoff displacement.

    Attributes
    ----------
    group, log, path : str
        Group label, the log's file name and path.
    flight : int
        The flight's index in its log.
    id : str
        ``<log name>#<flight>``.
    start_s : float or None
        The flight's start in the log (s).
    phases_present : list of str
        The phases found in the flight.
    exponents : dict of str to dict of str to float or None
        ``exponents[phase][channel]``: the per-flight exponent (1/s); None = missing.
    reasons : dict of str to dict of str to str
        ``reasons[phase][channel]``: why an exponent is missing (phases present only).
    takeoff_max_abs_x_m, takeoff_max_abs_y_m : float or None
        The largest |x| and |y| displacement during takeoff (m).
    takeoff_displacement : dict or None
        The trace: ``t_s`` (s), ``x_m``, ``y_m`` (m), at most 2,000 points each.
    """

    group: str
    log: str
    path: str
    flight: int
    id: str
    start_s: Optional[float]
    phases_present: list[str]
    exponents: dict[str, dict[str, Optional[float]]] = field(repr=False)
    reasons: dict[str, dict[str, str]] = field(repr=False)
    takeoff_max_abs_x_m: Optional[float]
    takeoff_max_abs_y_m: Optional[float]
    takeoff_displacement: Optional[dict[str, list]] = field(repr=False)
