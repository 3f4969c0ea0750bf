"""Per-sample phase labels of one flight: takeoff, hover, landing, maneuver.

:func:`_label_flight` returns the labels and notes saying what set the takeoff
end and the landing start (the altitude profile, or the autopilot's evidence
where it agrees with it); ``docs/phases.md`` (step 7) states the rules.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from .params import SegmentParams
from .signals import _clean, _running_mean, _runs


@dataclass
class _Hints:
    """Autopilot evidence for one flight, in seconds since boot."""

    land_starts: list = field(default_factory=list)  # [(time, source)] landing commanded
    takeoff_ends: list = field(default_factory=list)  # [(time, source)] NAV_TAKEOFF items completed
    hover_spans: list = field(default_factory=list)  # [(start, end, name)] hover mission items


@dataclass
class _Labels:
    labels: Any
    takeoff_note: str = ""
    landing_note: str = ""


def _hold_threshold(vz, p: SegmentParams) -> float:
    """Per-flight |climb rate| threshold of a hold: ``hold_noise_factor`` x median |climb|, clipped."""
    import numpy as np

    med = float(np.median(np.abs(vz))) if vz.size else 0.0
    return float(np.clip(p.hold_noise_factor * med, p.hold_climb_min_m_s, p.hold_climb_max_m_s))


def _merge_hold_fragments(still, z, x, y, p: SegmentParams, gap_xy: bool = True):
    """Join hold fragments separated by brief excursions that stay inside the hold region.

    For consecutive True runs of ``still`` separated by at most
    ``hover_merge_gap_s``, the hold point is the median altitude and horizontal
    position over the last ``hover_ref_s`` of the earlier run (the hover so far,
    so a slow drift over a long hover is followed).  The gap is bridged when
    every sample of the gap, and of the first ``hover_ref_s`` of the later run,
    is within ``hover_alt_band_m`` of the hold altitude and within
    ``hover_radius_m`` of the hold point (the horizontal test is skipped where
    the position is unknown).  A climb to another altitude or a transit to
    another place leaves the region and is not bridged.  With ``gap_xy`` False
    only the later run must be back at the hold point, and fragments off the
    spot are passed over (inside a hover mission item the autopilot holds the
    spot, so a gust may push the vehicle off it and back).
    """
    import numpy as np

    m = np.asarray(still, dtype=bool).copy()
    hz = p.resample_hz
    gap_n = int(round(p.hover_merge_gap_s * hz))
    ref_n = max(1, int(round(p.hover_ref_s * hz)))
    runs = [(int(a), int(b)) for a, b in _runs(m)]
    if gap_n <= 0 or len(runs) < 2:
        return m
    a_cur, b_cur = runs[0]
    for a, b in runs[1:]:
        if a - b_cur <= gap_n:
            r0 = max(a_cur, b_cur - ref_n)
            z0 = float(np.median(z[r0:b_cur]))
            seg = slice(b_cur, min(b, a + ref_n))
            ok = bool(np.all(np.abs(z[seg] - z0) <= p.hover_alt_band_m))
            xr, yr = x[r0:b_cur], y[r0:b_cur]
            fin = np.isfinite(xr) & np.isfinite(yr)
            if ok and fin.any():
                x0, y0 = float(np.median(xr[fin])), float(np.median(yr[fin]))
                seg_xy = seg if gap_xy else slice(a, min(b, a + ref_n))
                d = np.hypot(x[seg_xy] - x0, y[seg_xy] - y0)
                ok = bool(np.all(~np.isfinite(d) | (d <= p.hover_radius_m)))
            if ok:
                m[b_cur:a] = True
                b_cur = b
                continue
            if not gap_xy:
                continue  # a fragment off the spot: later ones may still come back to it
        a_cur, b_cur = a, b
    return m


def _hover_mask(vz, vh, zs, xs, ys, thr, grid, hints: _Hints, p: SegmentParams):
    """Samples held in altitude and position (before the minimum hover length is applied).

    Inside a hover mission item (NAV_LOITER_TIME, ...) fragments are joined
    across the whole item when the excursions stay in the hold region: the
    autopilot was holding there, so a longer gust does not split the hover.
    A stretch that climbs or descends by more than ``hover_alt_band_m`` at
    more than 0.7 x the hold threshold on average is a slow climb or descent,
    not a hold.
    """
    import numpy as np

    hz = p.resample_hz
    close_n = int(round(p.merge_gap_s * hz))
    level = np.abs(vz) <= thr
    vh_m = _running_mean(vh, int(round(p.hover_speed_window_s * hz)))
    still = level & (~np.isfinite(vh_m) | (vh_m <= p.hover_speed_max_m_s))
    still = _clean(still, close_n, 0)
    still = _merge_hold_fragments(still, zs, xs, ys, p)
    for t0, t1, _ in (hints.hover_spans if p.use_hints else ()):
        a, b = (int(v) for v in np.searchsorted(grid, [t0, t1]))
        if b - a > 2:
            wide = dataclasses.replace(p, hover_merge_gap_s=(b - a) / hz)
            still[a:b] = _merge_hold_fragments(still[a:b], zs[a:b], xs[a:b], ys[a:b], wide, gap_xy=False)
    for a, b in _runs(still):
        # a slow steady climb or descent under the hold threshold is not holding altitude
        dz = abs(float(zs[b - 1] - zs[a]))
        if dz > p.hover_alt_band_m and dz > 0.7 * thr * (b - a) / hz:
            still[a:b] = False
    return still


def _climb_stop(vz, zs, hover, thr: float, p: SegmentParams) -> tuple[int, str]:
    """``(k, why)``: where the initial climb has certainly ended.

    The first of: a hover (``hover``, already at least ``min_hover_s``), a
    descent of at least ``min_level_s`` losing more than
    ``takeoff_top_band_m``, level flight (``|climb| <= thr``) of at least
    ``takeoff_level_s``, the end of the flight.  Shorter pauses, wobbles and
    changes of climb rate are part of the climb.
    """
    import numpy as np

    n = vz.size
    hz = p.resample_hz
    close_n = int(round(p.merge_gap_s * hz))
    lvl_n = max(1, int(round(p.min_level_s * hz)))
    cands = [(n - 1, "flight ends")]
    h = np.flatnonzero(hover[1:])
    if h.size:
        cands.append((int(h[0]) + 1, "climb ends in a hover"))
    for a, b in _runs(_clean(vz < -thr, close_n, lvl_n)):
        if a > 0 and zs[a] - zs[b - 1] > p.takeoff_top_band_m:
            cands.append((int(a), "top of the climb, a descent follows"))
            break
    long_n = max(1, int(round(p.takeoff_level_s * hz)))
    for a, b in _runs(_clean(np.abs(vz) <= thr, close_n, long_n)):
        if a > 0:
            cands.append((int(a), "climb ends in level flight"))
            break
    return min(cands)


def _takeoff_end(vz, zs, hover, thr: float, p: SegmentParams) -> tuple[int, int, str]:
    """``(k_to, k_to0, note)``: the end of the initial climb, and the first non-climbing sample there.

    The takeoff ends at the first non-climbing stretch (``climb <= thr`` for
    ``min_level_s``) within ``takeoff_top_band_m`` of the highest altitude
    reached before the climb has certainly ended (:func:`_climb_stop`); a
    climb straight into a descent ends at its top.  With a low, noise-scaled
    hold threshold (a long quiet hover) the crossing lags the end of a fast
    climb by the tail of its deceleration: the end moves back to where the
    climb rate fell through ``min(half the take-off's climb rate,
    hold_climb_max_m_s)``.
    """
    import numpy as np

    n = vz.size
    hz = p.resample_hz
    close_n = int(round(p.merge_gap_s * hz))
    lvl_n = max(1, int(round(p.min_level_s * hz)))
    k_stop, why = _climb_stop(vz, zs, hover, thr, p)
    z_top = float(np.max(zs[: k_stop + 1]))
    noclimb = _clean(vz <= thr, close_n, lvl_n)
    noclimb[0] = False
    k_to = None
    for a, _ in _runs(noclimb[: k_stop + 1]):
        if zs[a] >= z_top - p.takeoff_top_band_m:
            k_to = int(a)
            break
    if k_to is None:
        k_to = max(1, int(np.argmax(zs[: k_stop + 1]))) if k_stop > 0 else 0
        why = "top of the climb" if k_to < n - 1 else why
    k_to0 = k_to
    if 0 < k_to < n - 1:
        up = vz[:k_to][vz[:k_to] > thr]
        ref_rate = min(0.5 * float(np.median(up)), p.hold_climb_max_m_s) if up.size else 0.0
        if ref_rate > thr:
            while k_to > 1 and vz[k_to - 1] < ref_rate:
                k_to -= 1
    return k_to, k_to0, why


def _landing_start(vz, zs, grid, k_to: int, thr: float, hints: _Hints, p: SegmentParams):
    """``(k_la, k_to, snapped_from, z_hold, note)`` of a flight that ended landed.

    The landing starts at the end of the last sustained non-descending stretch
    (moved back to the descent onset), or at a commanded landing (LAND mode,
    NAV_LAND, MAVLink LANDING) when no sustained climb follows it; a command up
    to ``land_hint_snap_s`` after the altitude-based onset moves the start to
    it when the vehicle stayed in the hold band until then.
    """
    import numpy as np

    n = vz.size
    hz = p.resample_hz
    close_n = int(round(p.merge_gap_s * hz))
    lvl_n = max(1, int(round(p.min_level_s * hz)))
    nodesc = _clean(vz >= -thr, close_n, lvl_n)
    r2 = [(int(a), int(b)) for a, b in _runs(nodesc)]
    k_la = r2[-1][1] if r2 else 0
    if r2 and r2[-1][1] == n:
        # a non-descending stretch that runs into the touchdown is the slow end of the descent
        a = r2[-1][0]
        k = n - 1
        while k > a and vz[k - 1] < -p.climb_start_m_s:
            k -= 1
        k_la = k if k - a >= lvl_n else (r2[-2][1] if len(r2) > 1 else 0)
    note = "descent onset after the last hold (altitude)"
    if k_la - k_to < lvl_n:
        # climb straight into the final descent: split at the top
        k_la = k_to = k_to + int(np.argmax(zs[k_to : max(k_la, k_to) + 1]))
        note = "top of the flight (altitude)"
    while k_la > k_to and vz[k_la - 1] < -p.climb_start_m_s:
        k_la -= 1
    snapped_from = z_hold = None
    entries = [(t, s) for t, s in hints.land_starts if grid[0] < t < grid[-1]] if p.use_hints else []
    if entries:
        t_cmd, src = entries[-1]
        k_mode = int(np.searchsorted(grid, t_cmd))
        climb = _clean(vz > p.hold_climb_max_m_s, close_n, lvl_n)
        if k_to <= k_mode < k_la and not climb[k_mode:].any():
            k_la, note = k_mode, f"{src} at {t_cmd:.1f} s"
        elif (k_la < k_mode <= k_la + int(round(p.land_hint_snap_s * hz)) and k_mode < n - 1
              and not climb[k_mode:].any()):
            ref = zs[max(k_to, k_la - int(round(p.hover_ref_s * hz))) : k_la]
            if ref.size and np.all(np.abs(zs[k_la:k_mode] - np.median(ref)) <= p.hover_alt_band_m):
                snapped_from, z_hold, k_la = k_la, float(np.median(ref)), k_mode
                note = f"{src} at {t_cmd:.1f} s (the sag just before it was hover)"
        else:
            note += f"; {src} at {t_cmd:.1f} s not used (the altitude disagrees)"
    return k_la, k_to, snapped_from, z_hold, note


def _snap_takeoff(grid, zs, k_to: int, note: str, hints: _Hints, p: SegmentParams) -> tuple[int, str]:
    """Weigh a NAV_TAKEOFF item's completion against the altitude-based end of the climb.

    Within ``takeoff_hint_snap_s`` it agrees (the altitude-based end is kept: the
    autopilot completes the item when its *target* reaches the altitude, a
    little before the vehicle does).  When the climb runs on past the
    completion by more, but the vehicle was already within
    ``takeoff_top_band_m`` of the altitude at the end of the climb, the item
    bounds the takeoff (the next item flew on, level).  Otherwise the altitude
    decides, and the note says so.
    """
    import numpy as np

    note = f"{note} (altitude)"
    if not p.use_hints:
        return k_to, note
    for t_done, src in hints.takeoff_ends:
        if not grid[0] < t_done < grid[-1]:
            continue
        k = min(int(np.searchsorted(grid, t_done)), grid.size - 1)
        dt = grid[k_to] - grid[k]
        if abs(dt) <= p.takeoff_hint_snap_s:
            return k_to, f"{note}; {src} completed at {t_done:.1f} s (agrees)"
        if dt > 0 and 0 < k and abs(zs[k_to] - zs[k]) <= p.takeoff_top_band_m:
            return k, f"{src} completed at {t_done:.1f} s (the climb had ended)"
        return k_to, f"{note}; {src} completed at {t_done:.1f} s, not used (the altitude disagrees)"
    return k_to, note


def _label_flight(ch, i0: int, i1: int, ended: str, p: SegmentParams, hints: _Hints | None = None) -> _Labels:
    """Per-sample labels for grid samples ``i0..i1`` (inclusive end), with notes on what set them."""
    import numpy as np

    hints = hints or _Hints()
    hz = p.resample_hz
    n = i1 - i0 + 1
    sl = slice(i0, i1 + 1)
    vz, zs, grid = ch.vz[sl], ch.zs[sl], ch.grid[sl]
    hov_n = max(1, int(round(p.min_hover_s * hz)))
    labels = np.full(n, "maneuver", dtype=object)
    thr = _hold_threshold(vz, p)
    still = _hover_mask(vz, ch.vh[sl], zs, ch.x[sl], ch.y[sl], thr, grid, hints, p)
    hover = _clean(still, 0, hov_n)
    labels[hover] = "hover"
    k_to, k_to0, to_note = _takeoff_end(vz, zs, hover, thr, p)
    k_la, snapped_from, la_note = n - 1, None, ""
    if ended == "landed":
        k_la, k_to, snapped_from, z_hold, la_note = _landing_start(vz, zs, grid, k_to, thr, hints, p)
    k_new, to_note = _snap_takeoff(grid, zs, k_to, to_note, hints, p)
    if k_new < k_la or ended != "landed":
        k_to = k_new
    if snapped_from is not None:
        # the maneuver between a hover and the snapped landing start is hover when it is short
        # (at most hover_merge_gap_s + land_hint_snap_s) and stayed in the hold band
        lim = int(round((p.land_hint_snap_s + p.hover_merge_gap_s) * hz))
        j = k_la
        while j > k_to and labels[j - 1] == "maneuver" and k_la - j < lim:
            j -= 1
        if j > 0 and labels[j - 1] == "hover" and np.all(np.abs(zs[j:k_la] - z_hold) <= p.hover_alt_band_m):
            labels[j:k_la] = "hover"
    if k_to < k_to0 and labels[k_to0] == "hover":
        labels[k_to:k_to0] = "hover"  # the hover that ends the climb starts where the climb ended
    labels[:k_to] = "takeoff"
    if k_la < n - 1:
        labels[k_la:] = "landing"
    for s, e in _runs(labels == "hover"):  # hovers trimmed below the minimum become maneuvers
        if (e - s) < hov_n:
            labels[s:e] = "maneuver"
    return _Labels(labels, to_note, la_note)


def _label_runs(labels):
    """``(start, end_exclusive)`` of runs of equal labels (end = next run's start)."""
    out = []
    n = len(labels)
    s = 0
    for i in range(1, n + 1):
        if i == n or labels[i] != labels[s]:
            out.append((s, i if i < n else n - 1))
            s = i
    return out
