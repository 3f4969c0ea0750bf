"""The Lyapunov spectrum of a flight measured in its own state space, beside the closed-loop model's.

:func:`log_spectrum` reads a log, finds its phases, builds per phase the
logged rigid-body state ``x, y, z, vx, vy, vz, roll, pitch, yaw, p, q, r``
on one clock, estimates its spectrum with
:func:`logcheck.lyapunov.statespace.statespace_spectrum` (every occurrence
of the phase in the log is one segment), identifies the closed loop
linearly (:mod:`logcheck.sysid`), and computes the closed-loop model
spectrum (:mod:`logcheck.model.closed_loop`) for the log's cable density.

State series (from the :class:`~logcheck.flight.Flight`)
--------------------------------------------------------
* clock: the position table's samples inside the phase (10 Hz in ArduCopter
  3.2 logs and the sample logs); every other state is interpolated linearly
  onto it, never across a gap of more than 1.5 s;
* ``x, y, z``: ``flight.position`` (north, east, up; m);
* ``vx, vy, vz``: DataFlash ``NTUN.VelX/VelY`` and ``CTUN.CRt`` (cm/s, the
  inertial-nav velocity at the position rate) when the log has them, else
  ``flight.velocity`` (GPS or EKF; m/s);
* ``roll, pitch, yaw``: ``flight.attitude`` (yaw unwrapped; rad);
* ``p, q, r``: ``flight.rates`` (rad/s).

A state the log lacks is dropped with a warning (``--states`` selects).

The model spectrum and the measured one are not the same length: the
model's closed loop has 23 states (the logged 12 plus 11 controller
integrator and filter states the log does not record); the comparison is of
the leading exponents.  See ``docs/lyapunov.md`` ("State-space spectrum")
for what agreed on the simulator and what did not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from logcheck.errors import LogcheckError

__all__ = ["ALL_STATES", "PhaseSpectrum", "LogSpectrum", "log_spectrum", "state_segments", "read_truth"]

ALL_STATES = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r")
PHASE_CHOICES = ("takeoff", "hover", "landing")
_GAP_S = 1.5


@dataclass
class PhaseSpectrum:
    """One phase: the measured spectrum, the linear identification, the model's closed-loop spectrum."""

    phase: str
    states: list
    measured: Any            # StateSpaceSpectrum or None
    sysid: Any               # LinearModel (VAR) or None
    model: Any               # ClosedLoopSpectrum or None
    density_g_cm3: float | None
    segments_s: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    sysid_ar: dict = field(default_factory=dict)   # state name -> LinearModel (AR of that channel)
    model_logged: Any = None  # LoggedPrediction (hover): the model's prediction of the measured spectrum

    def to_dict(self) -> dict[str, Any]:
        """The ``logcheck spectrum --json`` per-phase layout."""
        m = self.measured
        d = {
            "phase": self.phase, "states": list(self.states),
            "exponents": m.exponents.tolist() if m else [], "ci_low": m.ci_low.tolist() if m else [],
            "ci_high": m.ci_high.tolist() if m else [],
            "n_segments": m.n_segments if m else 0, "n_reference_points": m.n_reference_points if m else 0,
            "model_closed_loop": self.model.spectrum.tolist() if self.model is not None else None,
            "model_logged": self.model_logged.to_dict() if self.model_logged is not None else None,
            "density_g_cm3": self.density_g_cm3,
            "measured": m.to_dict() if m else None,
            "sysid": self.sysid.to_dict() if self.sysid is not None else None,
            "sysid_ar": {k: v.to_dict() for k, v in self.sysid_ar.items()},
            "model": self.model.to_dict() if self.model is not None else None,
            "segments_s": self.segments_s, "warnings": list(self.warnings),
        }
        return d


@dataclass(repr=False)
class LogSpectrum:
    """All phases of one log (see :func:`log_spectrum`)."""

    path: str
    phases: list
    density_g_cm3: float | None
    density_source: str
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"log": self.path, "density_g_cm3": self.density_g_cm3, "density_source": self.density_source,
                "phases": [p.to_dict() for p in self.phases], "warnings": list(self.warnings)}

    def __repr__(self) -> str:
        from ._textsafe import escape_control

        dens = "unknown" if self.density_g_cm3 is None else f"{self.density_g_cm3:g} g/cm^3 ({self.density_source})"
        return (f"<LogSpectrum {escape_control(str(self.path))[:120]}: phases {', '.join(self.phases) or 'none'}; "
                f"cable {dens}; {len(self.warnings)} warning(s)>")


def read_truth(log_path: Path) -> dict | None:
    """The simulator's truth sidecar of the log, parsed, or None (see :mod:`logcheck.truth`)."""
    from logcheck.truth import read_sidecar

    return read_sidecar(log_path)[1]


def _series(df, col):
    import numpy as np

    if df is None or len(df) == 0 or col not in df.columns:
        return None
    t = np.asarray(df.index, dtype=float)
    v = np.asarray(df[col], dtype=float)
    ok = np.isfinite(t) & np.isfinite(v)
    if ok.sum() < 2:
        return None
    return t[ok], v[ok]


def _raw(flight, msg, col, scale=1.0):
    import numpy as np

    tab = flight.messages.get(msg)
    if tab is None or len(tab) == 0 or col not in tab.columns:
        return None
    t = np.asarray(tab.index, dtype=float)
    v = np.asarray(tab[col], dtype=float) * scale
    ok = np.isfinite(t) & np.isfinite(v)
    o = np.argsort(t[ok], kind="stable")
    return t[ok][o], v[ok][o]


def _state_sources(flight) -> tuple[dict, dict]:
    """name -> (t, v) and name -> source label."""
    import numpy as np

    src, lab = {}, {}
    for name, col in (("x", "x_m"), ("y", "y_m"), ("z", "z_m")):
        s = _series(flight.position, col)
        if s is not None:
            src[name], lab[name] = s, f"position.{col}"
    vx = _raw(flight, "NTUN", "VelX", 0.01)
    vy = _raw(flight, "NTUN", "VelY", 0.01)
    vz = _raw(flight, "CTUN", "CRt", 0.01)
    if vx is not None and vy is not None:
        src["vx"], src["vy"] = vx, vy
        lab["vx"], lab["vy"] = "NTUN.VelX (cm/s)", "NTUN.VelY (cm/s)"
    else:
        for name, col in (("vx", "vn_m_s"), ("vy", "ve_m_s")):
            s = _series(flight.velocity, col)
            if s is not None:
                src[name], lab[name] = s, f"velocity.{col}"
    if vz is not None:
        src["vz"], lab["vz"] = vz, "CTUN.CRt (cm/s)"
    else:
        s = _series(flight.velocity, "vu_m_s")
        if s is not None:
            src["vz"], lab["vz"] = s, "velocity.vu_m_s"
    for name, col in (("roll", "roll_rad"), ("pitch", "pitch_rad"), ("yaw", "yaw_rad")):
        s = _series(flight.attitude, col)
        if s is not None:
            t, v = s
            if name == "yaw":
                v = np.unwrap(v)
            src[name], lab[name] = (t, v), f"attitude.{col}"
    for name, col in (("p", "p_rad_s"), ("q", "q_rad_s"), ("r", "r_rad_s")):
        s = _series(flight.rates, col)
        if s is not None:
            src[name], lab[name] = s, f"rates.{col}"
    return src, lab


def _interp(t_new, t, v):
    """Linear interpolation; NaN outside the data or across gaps longer than 1.5 s."""
    import numpy as np

    out = np.interp(t_new, t, v, left=np.nan, right=np.nan)
    j = np.clip(np.searchsorted(t, t_new), 1, t.size - 1)
    gap = (t[j] - t[j - 1]) > _GAP_S
    out[gap] = np.nan
    return out


def state_segments(flight, windows: Sequence[tuple[float, float]], states: Sequence[str] = ALL_STATES):
    """The state on the position clock inside each ``(start_s, end_s)`` window.

    Returns ``(segments, dt, states_used, sources, warnings)``: a list of
    arrays (n_i, d), the median sampling interval (s), the state names kept
    (those the log has), their source labels, and warnings.
    """
    import numpy as np

    src, lab = _state_sources(flight)
    warnings = []
    used = [s for s in states if s in src]
    missing = [s for s in states if s not in src]
    if missing:
        warnings.append(f"the log has no {', '.join(missing)}: left out of the state")
    if "x" not in src and "z" not in src:
        raise LogcheckError(f"{flight.path}: no position in this log")
    clock = src["z"][0] if "z" in src else src["x"][0]
    dts = np.diff(clock)
    dts = dts[dts > 0]
    if dts.size == 0:
        raise LogcheckError(f"{flight.path}: the position clock has no increasing samples")
    dt = float(np.median(dts))
    segs = []
    for a, b in windows:
        # a uniform grid at the position rate over the window (the logged clock jitters by a few ms)
        n = int(math.floor((b - a) / dt)) + 1
        if n < 4:
            continue
        tg = a + dt * np.arange(n)
        cols = [_interp(tg, *src[s]) for s in used]
        segs.append(np.column_stack(cols) if cols else np.zeros((n, 0)))
    return segs, dt, used, {s: lab[s] for s in used}, warnings


def _phase_windows(seg, name: str) -> list[tuple[float, float]]:
    out = []
    for fl in seg.flights:
        for ph in fl.phases:
            if ph.phase == name:
                out.append((float(ph.start_s), float(ph.end_s)))
    return out


def _model_inputs(truth: dict | None, phase: str, params, alt_m: float | None, climb_m_s: float | None) -> dict:
    """Reference position, vertical speed and wind of the closed-loop model for this phase."""
    import numpy as np

    kw: dict[str, Any] = {}
    anchor = np.asarray(params.cable.anchor_m, dtype=float)
    ph = params.phase(phase)
    pos = np.asarray(ph.start_position_m, dtype=float)
    if truth is not None and isinstance(truth.get("mission"), dict):
        mis = truth["mission"]
        home = mis.get("home_m")
        hx, hy = (float(home[0]), float(home[1])) if home else (float(anchor[0]), float(anchor[1]))
        off = mis.get("position_m") or [0.0, 0.0]
        pos = np.array([hx + float(off[0]), hy - float(off[1]), pos[2]])
        wind = mis.get("wind") or {}
        mean = float(wind.get("mean_m_s", 0.0))
        frm = math.radians(float(wind.get("from_deg", 0.0)))
        w_north, w_east = -mean * math.cos(frm), -mean * math.sin(frm)
        kw["wind_m_s"] = [w_north, -w_east, 0.0]
        legs = mis.get("hover") or []
        if phase == "hover" and legs:
            pos[2] = float(legs[0]["altitude_m"])
        if phase == "takeoff":
            kw["vertical_speed_m_s"] = float(mis.get("climb_rate_m_s", ph.vertical_speed_m_s))
        if phase == "landing":
            kw["vertical_speed_m_s"] = -abs(float(mis.get("descent_rate_m_s", -ph.vertical_speed_m_s)))
            if legs:
                pos[2] = float(legs[-1]["altitude_m"])
    else:
        if phase == "hover" and alt_m is not None and alt_m > 2.0:
            pos[2] = alt_m
        if phase in ("takeoff", "landing") and climb_m_s is not None and abs(climb_m_s) > 0.05:
            kw["vertical_speed_m_s"] = float(climb_m_s)
    if phase == "takeoff":
        pos[2] = max(pos[2], 2.0) if truth is None else 2.0
    kw["position_m"] = pos.tolist()
    return kw


def _median_alt(segmentation, phase: str) -> float | None:
    import numpy as np

    zs = [p for fl in segmentation.flights for p in fl.phases if p.phase == phase]
    return float(np.median([0.5 * (p.alt_min_m + p.alt_max_m) for p in zs])) if zs else None


def _logged_prediction(params, dens: float, truth: dict | None, *, alt_m, measured, lengths, states, n_draws, seed):
    """The model's prediction of the hover's measured spectrum (:func:`logcheck.sim.linear.predict_measured`).

    Disturbances and gains: the simulated log's own mission (truth sidecar), else the simulator's defaults
    (the built-in ``hover`` mission's noise and gust levels), which is an assumption about a real aircraft.
    """
    from logcheck.sim.linear import linear_hover, predict_measured
    from logcheck.sim.mission import load_mission, mission_from_dict

    if truth is not None and isinstance(truth.get("mission"), dict):
        # the sidecar records unset options as null (e.g. home_m: the default take-off point) and where the
        # mission came from ("source"), which is not a mission key
        doc = {k: v for k, v in truth["mission"].items() if v is not None and k != "source"}
        mission = mission_from_dict(doc, source="truth sidecar mission")
        source = "the simulated log's mission (truth sidecar)"
    else:
        mission = load_mission(name="hover")
        source = "the simulator's default noise and gust levels (an assumption for a real aircraft)"
    kw = _model_inputs(truth, "hover", params.with_density(dens), alt_m, None)
    lin = linear_hover(params, mission, density_g_cm3=dens, position_m=kw["position_m"], wind_m_s=kw.get("wind_m_s"))
    return predict_measured(lin, measured, lengths, states=states, n_draws=n_draws, seed=seed, disturbances=source)


def log_spectrum(path, *, phases: Sequence[str] = PHASE_CHOICES, states: Sequence[str] = ALL_STATES,
                 cable_density_g_cm3: float | None = None, preset: str | None = None, model: bool = True,
                 sysid: bool = True, n_boot: int = 500, seed: int = 0, model_t_end: float | None = None,
                 model_draws: int = 40, flight=None, segmentation=None) -> LogSpectrum:
    """Measured and closed-loop model spectra of a log, per phase.

    Parameters
    ----------
    path : str or Path
        The log (any format logcheck reads).
    phases : sequence of {"takeoff", "hover", "landing"}
    states : sequence of names from :data:`ALL_STATES`
    cable_density_g_cm3 : float, optional
        Default: the log's ``.truth.json`` sidecar, else the preset's default (with a warning).
    preset : str, optional
        Model parameter preset (default ``f450-tethered``).
    model, sysid : bool
        Compute the closed-loop model spectrum / the VAR identification.
    n_boot : int
        Bootstrap resamples of the measured spectrum's CI.
    model_t_end : float, optional
        Averaging time of the model's Benettin run (s; default that of :mod:`logcheck.model.closed_loop`).
    model_draws : int
        Hover only: logs drawn from the simulator's hover linearised with its disturbances
        (:mod:`logcheck.sim.linear`) to predict what the measured spectrum should be for a log of this
        length; 0 skips the prediction (about 0.2 s a draw for a 120 s hover).
    flight, segmentation : optional
        An already-read :class:`~logcheck.flight.Flight` and its segmentation (skip reading / segmenting).

    Returns
    -------
    LogSpectrum
    """
    from logcheck.logs import read_flight
    from logcheck.model.params import load_params

    _check_request(phases, states, model_draws)
    path = Path(path)
    if flight is None:
        flight = read_flight(path)
    if segmentation is None:
        from logcheck.phases import segment

        segmentation = segment(flight)
    warnings: list[str] = []
    params = load_params(preset)
    truth = read_truth(path)
    dens, dsrc = _density(cable_density_g_cm3, truth, params, warnings)
    out = []
    for ph in phases:
        wins = _phase_windows(segmentation, ph)
        pw: list[str] = []
        meas = lin = pred = mdl = None
        ar: dict = {}
        used = list(states)
        if not wins:
            pw.append(f"no {ph} phase in this log")
        else:
            segs, dt, used, _, sw = state_segments(flight, wins, states)
            pw += sw
            if not used:
                pw.append("none of the requested states is in the log")
            else:
                meas, lin, ar = _measure(segs, dt, used, n_boot, seed, sysid, pw)
        if model and ph == "hover" and meas is not None and model_draws:
            try:
                pred = _logged_prediction(params, dens, truth, alt_m=_median_alt(segmentation, ph), measured=meas,
                                          lengths=[len(s) for s in segs], states=used, n_draws=model_draws, seed=seed)
            except LogcheckError as exc:
                pw.append(f"model prediction of the measured spectrum: {exc}")
        if model:
            mdl = _closed_loop_model(params, dens, truth, ph, segmentation if wins else None, model_t_end, pw)
        out.append(PhaseSpectrum(phase=ph, states=used, measured=meas, sysid=lin, sysid_ar=ar, model=mdl,
                                 model_logged=pred, density_g_cm3=dens,
                                 segments_s=[list(w) for w in wins], warnings=pw))
    return LogSpectrum(path=str(path), phases=out, density_g_cm3=dens, density_source=dsrc, warnings=warnings)


def _check_request(phases, states, model_draws) -> None:
    for ph in phases:
        if ph not in PHASE_CHOICES:
            raise LogcheckError(f"phase: unknown phase {ph!r} (known: takeoff, hover, landing, all)")
    bad = [s for s in states if s not in ALL_STATES]
    if bad or not states:
        raise LogcheckError(f"--states: unknown state(s) {', '.join(bad) or '(none)'} (known: {', '.join(ALL_STATES)})")
    if isinstance(model_draws, bool) or not (model_draws == 0 or 2 <= int(model_draws) <= 1000):
        raise LogcheckError(f"model draws: must be 0 (none) or 2 .. 1000, got {model_draws!r}")
    if len(set(states)) != len(states):
        raise LogcheckError("--states: a state is listed twice")


def _density(given, truth: dict | None, params, warnings: list) -> tuple[float, str]:
    """The cable density for the model and where it came from: the caller, the truth sidecar, the preset."""
    if given is not None:
        return float(given), "cli"
    if truth is not None and isinstance(truth.get("density_g_cm3"), (int, float)):
        return float(truth["density_g_cm3"]), "truth"
    dens = float(params.density_g_cm3)
    warnings.append(f"no cable density given (--cable-density or a truth sidecar): using the preset's "
                    f"{dens:g} g/cm^3 for the model")
    return dens, "default"


def _measure(segs, dt: float, used, n_boot: int, seed: int, sysid: bool, pw: list):
    """``(measured spectrum, VAR model, {state: AR model})`` of one phase's segments; failures become warnings."""
    import numpy as np

    from logcheck.lyapunov.statespace import statespace_spectrum

    meas = lin = None
    ar: dict = {}
    try:
        meas = statespace_spectrum(segs, dt, names=used, n_boot=n_boot, seed=seed)
        pw += meas.warnings
    except LogcheckError as exc:
        pw.append(f"measured spectrum: {exc}")
    if not sysid:
        return meas, lin, ar
    from logcheck.sysid import fit_ar, fit_var

    clean = [s for s in segs if s.shape[0] > 20 and np.all(np.isfinite(s))]
    try:
        lin = fit_var(clean, dt, columns=used, max_order=3, n_boot=20, seed=seed) if clean else None
    except LogcheckError as exc:
        pw.append(f"linear identification: {exc}")
    for j, name in enumerate(used):
        try:
            if clean:
                ar[name] = fit_ar([s[:, j] for s in clean], dt, name=name, max_order=10, n_boot=100, seed=seed)
        except LogcheckError as exc:
            pw.append(f"AR of {name}: {exc}")
    return meas, lin, ar


def _closed_loop_model(params, dens: float, truth, ph: str, segmentation, model_t_end, pw: list):
    """The closed-loop model spectrum of one phase at the log's operating point (None, with a warning, if it fails).

    ``segmentation`` is None when the log has no such phase (then the preset's phase inputs are used)."""
    import numpy as np

    from logcheck.model.closed_loop import closed_loop_spectrum

    alt = climb = None
    if segmentation is not None:
        zs = [p for fl in segmentation.flights for p in fl.phases if p.phase == ph]
        alt = _median_alt(segmentation, ph)
        climb = float(np.median([p.mean_climb_m_s for p in zs]))
    try:
        kw = _model_inputs(truth, ph, params.with_density(dens), alt, climb)
        mdl = closed_loop_spectrum(params, ph, dens, t_end=model_t_end, **kw)
        pw += mdl.warnings
        return mdl
    except LogcheckError as exc:
        pw.append(f"closed-loop model: {exc}")
        return None
