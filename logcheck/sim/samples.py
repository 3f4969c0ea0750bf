"""The shipped sample logs and the density study made from simulated flights.

:func:`regenerate_samples` rewrites ``sample_logs/`` (every density of
:data:`SAMPLE_DENSITIES` and seed of :data:`SAMPLE_SEEDS`, the built-in
``sample`` mission, both log formats); :func:`excursion_study` flies one
mission at several densities with paired seeds and summarises the horizontal
excursions of :func:`excursions` (the table in ``docs/simulator.md``).
Command line: ``python -m logcheck.cli.cmd_simulate --regenerate-samples [DIR]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .mission import load_mission
from .render import write_simulation
from .result import SimResult
from .run import simulate

__all__ = ["SAMPLE_DENSITIES", "SAMPLE_SEEDS", "SAMPLE_MISSION", "sample_name", "regenerate_samples", "excursions",
           "excursion_study"]

SAMPLE_DENSITIES = (0.92, 1.38, 1.84)
SAMPLE_SEEDS = (1, 2)
SAMPLE_MISSION = "sample"


def sample_name(density: float, seed: int, fmt: str) -> str:
    return f"sim_d{int(round(density * 100)):03d}_s{seed}.{fmt}"


def regenerate_samples(out_dir, densities=SAMPLE_DENSITIES, seeds=SAMPLE_SEEDS, formats=("bin", "tlog"),
                       mission_name: str = SAMPLE_MISSION) -> list[Path]:
    """Simulate and write every sample log (default preset, built-in ``sample`` mission)."""
    from logcheck.model.params import load_params

    out = []
    params = load_params()
    mission = load_mission(name=mission_name)
    for d in densities:
        for s in seeds:
            res = simulate(params, mission, density_g_cm3=d, seed=s)
            for fmt in formats:
                p = Path(out_dir) / sample_name(d, s, fmt)
                write_simulation(res, p)
                out.append(p)
    return out


def excursions(res: SimResult) -> dict:
    """True horizontal displacement from the commanded position per phase of the first flight.

    Returns ``{phase: {"rms_m", "max_m", "n"}}`` for ``takeoff`` and every
    ``hover`` (merged), from the true state at the controller rate.
    """
    hx, hy = res.info["home_xy"]
    px = hx + res.mission.position_m[0]
    py = hy - res.mission.position_m[1]
    d = np.hypot(res.X[:, 0] - px, res.X[:, 1] - py)
    out = {}
    for name in ("takeoff", "hover"):
        sel = np.zeros(res.t.size, dtype=bool)
        for ph in res.truth["flights"][0]["phases"]:
            if ph["phase"] == name:
                sel |= (res.t >= ph["start_s"]) & (res.t < ph["end_s"])
        dd = d[sel]
        out[name] = {"rms_m": float(np.sqrt(np.mean(dd ** 2))), "max_m": float(dd.max()), "n": int(sel.sum())}
    return out


def excursion_study(densities=SAMPLE_DENSITIES, seeds=tuple(range(1, 9)), mission_name: str = SAMPLE_MISSION,
                    params=None) -> dict:
    """Fly the same mission and seeds at each density; horizontal excursions per phase (see :func:`excursions`).

    Returns ``{"rows": [...], "summary": {density: {phase: {metric: (mean, sd)}}},
    "paired": {density: {phase: {metric: (mean diff vs the first density, sd)}}}}``.
    Same seed = same noise and gusts, so differences are paired.
    """
    from logcheck.model.params import load_params

    params = params or load_params()
    mission = load_mission(name=mission_name)
    rows = []
    for d in densities:
        for s in seeds:
            res = simulate(params, mission, density_g_cm3=d, seed=s)
            ex = excursions(res)
            hov = [ph for ph in res.truth["flights"][0]["phases"] if ph["phase"] == "hover"][0]
            sel = (res.t >= hov["start_s"]) & (res.t < hov["end_s"])
            rows.append({"density_g_cm3": d, "seed": s, **{f"{ph}_{k}": v[k] for ph, v in ex.items()
                                                            for k in ("rms_m", "max_m")},
                         "hover_thrust_n": float(res.U[sel, 0].mean()),
                         "hover_tilt_rms_deg": float(np.degrees(np.sqrt(np.mean(res.X[sel, 3] ** 2
                                                                                 + res.X[sel, 4] ** 2))))})
    keys = [k for k in rows[0] if k not in ("density_g_cm3", "seed")]
    summary, paired = {}, {}
    base = [r for r in rows if r["density_g_cm3"] == densities[0]]
    for d in densities:
        rs = [r for r in rows if r["density_g_cm3"] == d]
        summary[d] = {k: (float(np.mean([r[k] for r in rs])), float(np.std([r[k] for r in rs], ddof=1)))
                      for k in keys}
        diffs = {k: np.array([r[k] - b[k] for r, b in zip(rs, base)]) for k in keys}
        paired[d] = {k: (float(v.mean()), float(v.std(ddof=1)), float(np.mean(v > 0))) for k, v in diffs.items()}
    return {"rows": rows, "summary": summary, "paired": paired, "seeds": list(seeds),
            "mission": mission_name, "params": params.name}
