"""The automatic segmentation: chunks of data, armed stretches, airborne spells, flights and their phases."""

from __future__ import annotations

import math

from ..errors import input_error
from .inputs import _gather, _Inputs
from .params import MAX_GRID_SAMPLES, SegmentParams
from .signals import _clean, _hysteresis, _interp_masked, _runs, _savgol, _step_on_grid
from .types import FlightSegment, Phase, Segmentation, _Chunk


def _make_chunk(inp: _Inputs, t0: float, t1: float, p: SegmentParams) -> _Chunk:
    import numpy as np

    dt = 1.0 / p.resample_hz
    span = float(t1 - t0)
    if not (math.isfinite(span) and 0 <= span * p.resample_hz < MAX_GRID_SAMPLES):
        raise input_error(
            getattr(inp, "path", "log"),
            f"{span:.6g} s of altitude data without a gap longer than gap_split_s ({p.gap_split_s} s) at "
            f"{p.resample_hz} Hz is more than {MAX_GRID_SAMPLES} samples: the timestamps are damaged "
            "or the log is too long to segment in one piece",
        )
    n = int(math.floor(span / dt + 1e-9)) + 1
    grid = t0 + dt * np.arange(n)
    sel = (inp.t_raw >= t0) & (inp.t_raw <= t1)
    z = np.interp(grid, inp.t_raw[sel], inp.z_raw[sel])
    nw = max(int(round(p.smooth_window_s * p.resample_hz)) | 1, p.smooth_polyorder + 2 | 1)
    zs, vz = _savgol(z, nw, p.smooth_polyorder, dt)
    vh = np.full(n, np.nan)
    x = np.full(n, np.nan)
    y = np.full(n, np.nan)
    max_gap = max(2.0, p.smooth_window_s)
    if inp.xy is not None:
        tx, xx, yy = inp.xy
        x = _interp_masked(grid, tx, xx, max_gap)
        y = _interp_masked(grid, tx, yy, max_gap)
        ok = np.isfinite(x) & np.isfinite(y)
        for s, e in _runs(ok):
            _, dx = _savgol(x[s:e], nw, p.smooth_polyorder, dt)
            _, dy = _savgol(y[s:e], nw, p.smooth_polyorder, dt)
            vh[s:e] = np.hypot(dx, dy)
    if inp.vxy is not None:
        tv, vn, ve = inp.vxy
        n_i = _interp_masked(grid, tv, vn, max_gap)
        e_i = _interp_masked(grid, tv, ve, max_gap)
        spd = np.hypot(n_i, e_i)
        fill = ~np.isfinite(vh) & np.isfinite(spd)
        if fill.any():
            spd_s, _ = _savgol(np.where(np.isfinite(spd), spd, 0.0), nw, p.smooth_polyorder, dt)
            vh[fill] = np.abs(spd_s[fill])
    return _Chunk(grid, z, zs, vz, vh, x, y)


def _chunks(t_raw, gap_s: float) -> list[tuple[float, float]]:
    import numpy as np

    if t_raw.size == 0:
        return []
    gaps = np.flatnonzero(np.diff(t_raw) > gap_s)
    starts = np.concatenate(([0], gaps + 1))
    ends = np.concatenate((gaps, [t_raw.size - 1]))
    return [(float(t_raw[s]), float(t_raw[e])) for s, e in zip(starts, ends) if e > s]


def _merge_armed_gaps(bounds, inp: _Inputs, max_gap_s: float = math.inf):
    """Join chunks whose gap (at most ``max_gap_s``) lies inside one armed stretch (a telemetry drop-out in flight)."""
    if inp.armed is None or len(bounds) < 2:
        return bounds, []
    times, states = inp.armed
    order = sorted(range(len(times)), key=lambda i: times[i])
    times = [float(times[i]) for i in order]
    states = [bool(states[i]) for i in order]

    def armed_at(tm):
        cur = None
        for t_, s_ in zip(times, states):
            if t_ <= tm:
                cur = s_
            else:
                break
        if cur is None:
            cur = not states[0]
        return cur

    out = [bounds[0]]
    bridged = []
    for c0, c1 in bounds[1:]:
        p0, p1 = out[-1]
        change_inside = any(p1 < t_ <= c0 for t_ in times)
        if armed_at(p1) and not change_inside and c0 - p1 <= max_gap_s:
            out[-1] = (p0, c1)
            bridged.append((p1, c0))
        else:
            out.append((c0, c1))
    return out, bridged


def _armed_intervals(inp: _Inputs, t0: float, t1: float, tol: float = 0.0) -> list[tuple[float, float, bool]]:
    """Armed stretches inside ``[t0, t1]`` as ``(start, end, disarm_time)``.

    ``disarm_time`` is the time of the disarm that ends the stretch when it
    comes no later than ``t1 + tol`` (a disarm inside the following data gap
    counts), else None.
    """
    if inp.armed is None:
        return [(t0, t1, None)]
    times, states = inp.armed
    order = sorted(range(len(times)), key=lambda i: times[i])
    times = [float(times[i]) for i in order]
    states = [states[i] for i in order]
    # Before the first recorded change the state is the opposite of it
    # (an ARMED event means it was disarmed before), unless it is at the start.
    cur = (not states[0]) if times[0] > t0 + 1.0 else states[0]
    out = []
    start = t0 if cur else None
    for tm, st in zip(times, states):
        if st == cur:
            continue
        if st:  # arming
            start = max(tm, t0)
        else:  # disarming
            if start is not None and tm > t0:
                end = min(tm, t1)
                if end > start:
                    out.append((start, end, tm if tm <= t1 + tol else None))
            start = None
        cur = st
    if cur and start is not None and start < t1:
        out.append((start, t1, None))
    out = [(a, b, d) for a, b, d in out if b > a]
    return out


def _hint_masks(grid, inp: _Inputs, p: SegmentParams):
    """Debounced ground hints on the grid: ``(land_complete, throttle_idle, throttle)``.

    ``land_complete``: LAND_COMPLETE / MAVLink ON_GROUND, with toggles faster
    than ``min_ground_s`` bridged (a flapping detector counts as landed) and
    states shorter than that dropped.  ``throttle_idle``: throttle at or below
    ``throttle_ground_max`` for at least ``min_ground_s``.  ``throttle`` is the
    throttle on the grid (NaN where unknown).
    """
    import numpy as np

    land = np.zeros(grid.size, dtype=bool)
    idle = np.zeros(grid.size, dtype=bool)
    thg = np.full(grid.size, np.nan)
    if not p.use_hints:
        return land, idle, thg
    min_n = max(1, int(round(p.min_ground_s * p.resample_hz)))
    if inp.land_hint is not None:
        ht, hv = inp.land_hint
        st = _step_on_grid(grid, ht, [1.0 if v else 0.0 for v in hv], 0.0) > 0.5
        land = _clean(st, min_n, min_n, keep_end=True)
    if inp.throttle is not None:
        tt, th = inp.throttle
        thg = _interp_masked(grid, tt, th, 2.0)
        low = np.isfinite(thg) & (thg <= p.throttle_ground_max)
        idle = _clean(low, 0, min_n, keep_end=True)
    return land, idle, thg


def _ground_reference(zs, vz, idle, thr, ref_n: int, p: SegmentParams) -> float:
    """Height of the ground at the start of an armed stretch.

    The median smoothed height over ``ground_ref_window_s`` just before the
    throttle first leaves idle (spool-up for the first takeoff) when the log
    has a throttle; otherwise over the first still stretch
    (``|climb| <= hold_climb_max_m_s`` for one second) after arming, which skips
    an estimator that is still converging; otherwise the first window.
    """
    import numpy as np

    n = zs.size
    if np.isfinite(thr).any():
        above = np.flatnonzero(np.isfinite(thr) & (thr > p.throttle_ground_max) & ~idle)
        k = int(above[0]) if above.size else n
        if k >= 3:
            return float(np.median(zs[max(0, k - ref_n) : k]))
    still = _clean(np.abs(vz) <= p.hold_climb_max_m_s, 0, max(2, int(round(p.resample_hz))))
    r = _runs(still)
    if len(r) and r[0, 0] < max(ref_n, n // 4):
        a = int(r[0, 0])
        return float(np.median(zs[a : min(int(r[0, 1]), a + ref_n)]))
    return float(np.median(zs[: min(ref_n, n)]))


def _crash_evidence(inp: _Inputs, ch: _Chunk, i_end: int, t_start: float, p: SegmentParams) -> list[str]:
    import numpy as np

    t_end = ch.grid[i_end]
    w = p.crash_window_s
    reasons = []
    # the fastest mean descent over any crash_window_s-long stretch from 2 windows
    # before the end to 1 window after it (the fall into the impact, or a fall
    # after a mid-air disarm); a mean, so that a baro glitch does not count
    n_w = max(1, int(round(w * p.resample_hz)))
    z = ch.zs
    a = max(0, i_end - 2 * n_w)
    b = min(z.size - 1, i_end + n_w)
    if b - a > n_w:
        drop = (z[a : b + 1 - n_w] - z[a + n_w : b + 1]) / w
        rate = float(np.max(drop))
        if rate > p.crash_descent_m_s:
            reasons.append(f"descent at {rate:.1f} m/s")
    if inp.tilt is not None:
        tt, tilt = inp.tilt
        s2 = (tt >= t_end - w) & (tt <= t_end + w)
        if s2.any():
            tmax = float(np.degrees(np.max(tilt[s2])))
            if tmax > p.crash_tilt_deg:
                reasons.append(f"tilt {tmax:.0f} deg")
    ct = inp.crash_times
    if ct.size and np.any((ct >= t_start) & (ct <= t_end + w)):
        reasons.append("crash check error logged")
    return reasons


def _phase_stats(kind, t0, t1, inp: _Inputs, ch: _Chunk | None):
    import numpy as np

    sel = (inp.t_raw >= t0) & (inp.t_raw <= t1) if inp is not None else None
    if inp is not None and sel.any():
        zmin = float(np.min(inp.z_raw[sel]))
        zmax = float(np.max(inp.z_raw[sel]))
    elif inp is not None and inp.t_raw.size:
        zz = np.interp([t0, t1], inp.t_raw, inp.z_raw)
        zmin, zmax = float(np.min(zz)), float(np.max(zz))
    else:
        zmin = zmax = math.nan
    climb = math.nan
    dur = float(t1 - t0)
    if dur > 0:
        if ch is not None:
            za, zb = np.interp([t0, t1], ch.grid, ch.zs)
        elif inp is not None and inp.t_raw.size:
            za, zb = np.interp([t0, t1], inp.t_raw, inp.z_raw)
        else:
            za = zb = math.nan
        climb = float((zb - za) / dur)
    return Phase(kind, float(t0), float(t1), dur, zmin, zmax, climb)


def _air_mask(ch: _Chunk, ia: int, ib: int, masks, ref_n: int, p: SegmentParams):
    """``(air, h, idle)`` of the armed stretch ``ia..ib``: airborne samples, height above ground, idle throttle."""
    import numpy as np

    land_hint, idle_hint, thr_grid = masks
    zs = ch.zs[ia : ib + 1]
    vz = ch.vz[ia : ib + 1]
    idle = idle_hint[ia : ib + 1]
    thr_g = thr_grid[ia : ib + 1]
    h = zs - _ground_reference(zs, vz, idle, thr_g, ref_n, p)
    air = _hysteresis(h, p.touchdown_height_m, p.liftoff_height_m)
    # land-complete only where the vehicle is nearly still and low; idle throttle always
    # (in the air it would be a fall: see the crash checks)
    still_ground = land_hint[ia : ib + 1] & (np.abs(vz) <= p.hold_climb_max_m_s) & (h < p.hint_max_height_m)
    air &= ~(still_ground | idle)
    if np.isfinite(thr_g[air]).any():
        # an apparent touchdown with the motors at flying throttle is low flight over a
        # drifting altitude: keep the flight going
        flying_thr = float(np.nanmedian(thr_g[air]))
        for s_, e_ in _runs(~air):
            if s_ > 0 and e_ < air.size:
                seg_thr = thr_g[s_:e_]
                if (np.isfinite(seg_thr).any() and flying_thr > p.throttle_ground_max
                        and np.nanmedian(seg_thr) >= p.throttle_air_frac * flying_thr):
                    air[s_:e_] = True
    min_flight_n = max(1, int(round(p.min_flight_s * p.resample_hz)))
    min_ground_n = max(1, int(round(p.min_ground_s * p.resample_hz)))
    return _clean(air, min_ground_n, min_flight_n), h, idle


def _flight_bounds(vz, h, idle, s: int, e: int, lo_bound: int, hi_bound: int, by_disarm: bool,
                   p: SegmentParams) -> tuple[int, int, str]:
    """``(j, k, end_kind)``: liftoff and touchdown samples of the airborne run ``[s, e)``.

    The liftoff moves back from the threshold crossing while climbing or still
    clearly above the ground, never before ``lo_bound`` (the end of the
    previous flight, so flights cannot overlap); the touchdown moves forward
    while descending, never to ``hi_bound`` (the next airborne run).
    """
    j = int(s)
    while j > lo_bound and not idle[j - 1] and (
        vz[j - 1] > p.climb_start_m_s or h[j - 1] > 0.5 * p.touchdown_height_m
    ):
        j -= 1
    end_kind = "touchdown"
    if e >= h.size:
        end_kind = "disarm" if by_disarm else "data_end"
        k = h.size - 1
    else:
        k = int(e)
        while k < hi_bound - 1 and vz[k] < -p.climb_start_m_s:
            k += 1
    if end_kind != "data_end" and h[k] > p.touchdown_height_m:
        # ended by a hint or a disarm while the altitude still reads high (drift):
        # the touchdown is where the last descent stopped
        k_min = max(int(s) + 1, k - int(round(p.touchdown_search_s * p.resample_hz)))
        kk = k
        while kk > k_min and vz[kk - 1] >= -p.climb_start_m_s:
            kk -= 1
        if kk > k_min:
            k = kk
    return j, k, end_kind


def _stretch_flights(inp: _Inputs, ch: _Chunk, ia: int, ib: int, t_disarm, masks, p: SegmentParams, out: list):
    """Append ``(i_lift, i_end, end_kind, ended, reasons, h_end, t_disarm, t_last)`` per flight of one armed stretch."""
    ref_n = max(1, int(round(p.ground_ref_window_s * p.resample_hz)))
    air, h, idle = _air_mask(ch, ia, ib, masks, ref_n, p)
    vz = ch.vz[ia : ib + 1]
    runs = _runs(air)
    prev_end = 0
    for ri, (s, e) in enumerate(runs):
        hi_bound = int(runs[ri + 1][0]) if ri + 1 < len(runs) else air.size
        lo_bound = max(int(runs[ri - 1][1]) if ri > 0 else 0, prev_end)
        j, k, end_kind = _flight_bounds(vz, h, idle, int(s), int(e), lo_bound, hi_bound, t_disarm is not None, p)
        if k - j < 2:
            continue
        prev_end = k
        reasons = _crash_evidence(inp, ch, ia + k, ch.grid[ia + j], p)
        ended = "crashed" if reasons else ("log_end" if end_kind == "data_end" else "landed")
        out.append((ia + j, ia + k, end_kind, ended, reasons, float(h[min(k, h.size - 1)]), t_disarm,
                    float(ch.grid[ib])))


def _flight_warnings(idx: int, fl: tuple, grid, p: SegmentParams) -> list[str]:
    i_lift, i_end, end_kind, ended, reasons, h_end, t_disarm, t_last = fl
    out = []
    if reasons:
        out.append(f"flight {idx}: crash at {grid[i_end]:.1f} s ({', '.join(reasons)})")
    if end_kind == "disarm" and t_disarm > t_last + 1.0:
        out.append(f"flight {idx}: the altitude data stop at {t_last:.1f} s while airborne and the vehicle "
                   f"disarmed at {t_disarm:.1f} s: touchdown not seen, landing assumed")
    elif end_kind == "disarm" and h_end > p.touchdown_height_m and not reasons:
        out.append(f"flight {idx}: disarmed at {t_disarm:.1f} s while the altitude still read "
                   f"{h_end:.1f} m above the take-off level (altitude drift assumed)")
    return out


def _chunk_bounds(inp: _Inputs, p: SegmentParams, warnings: list) -> list[tuple[float, float]]:
    bounds = _chunks(inp.t_raw, p.gap_split_s)
    bounds, bridged = _merge_armed_gaps(bounds, inp, p.max_interp_gap_s)
    for a, b in bridged:
        warnings.append(f"no altitude data for {b - a:.0f} s ({a:.1f}-{b:.1f} s) while armed: interpolated across the gap")
    for ci in range(1, len(bounds)):
        a, b = bounds[ci - 1][1], bounds[ci][0]
        warnings.append(f"no altitude data for {b - a:.0f} s ({a:.1f}-{b:.1f} s): flights not merged across it")
    return bounds


def _auto(flight, p: SegmentParams) -> Segmentation:
    import numpy as np

    from .evidence import _assign_episodes, _build_flight, _log_timeline

    inp = _gather(flight, p)
    warnings = list(inp.warnings)
    if p.use_hints and inp.armed is None:
        warnings.append("no armed/disarmed information: flights searched in the whole log")
    bounds = _chunk_bounds(inp, p, warnings)
    flights: list[FlightSegment] = []
    ground: list[Phase] = []
    for ci, (c0, c1) in enumerate(bounds):
        ch = _make_chunk(inp, c0, c1, p)
        grid = ch.grid
        masks = _hint_masks(grid, inp, p)
        tol = (bounds[ci + 1][0] - c1) if ci + 1 < len(bounds) else p.min_ground_s
        found: list[tuple] = []
        for a0, a1, t_disarm in _armed_intervals(inp, c0, c1, tol=max(tol, p.min_ground_s)):
            ia = int(np.searchsorted(grid, a0 - 1e-9))
            ib = int(np.searchsorted(grid, a1 + 1e-9)) - 1
            if ib - ia >= 2:
                _stretch_flights(inp, ch, ia, ib, t_disarm, masks, p, found)
        busy_until = c0
        for fl in found:
            i_lift, i_end = fl[0], fl[1]
            if grid[i_lift] < busy_until:  # never overlap the previous flight (belt and braces)
                i_lift = int(np.searchsorted(grid, busy_until))
                if i_end - i_lift < 2:
                    continue
                fl = (i_lift,) + fl[1:]
            warnings.extend(_flight_warnings(len(flights), fl, grid, p))
            seg = _build_flight(len(flights), fl, inp, ch, p)
            if grid[i_lift] > busy_until:
                ground.append(_phase_stats("ground", busy_until, grid[i_lift], inp, ch))
            busy_until = float(grid[i_end])
            flights.append(seg)
        if c1 > busy_until:
            ground.append(_phase_stats("ground", busy_until, c1, inp, ch))
    _assign_episodes(flights, inp.evidence, p)
    modes, marks = _log_timeline(inp.evidence)
    return Segmentation(flights, p.to_dict(), "auto", warnings, ground, inp.z_source, modes, marks)
