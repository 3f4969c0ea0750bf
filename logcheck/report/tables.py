"""CSV tables of an analysis (and a generic CSV writer for other reports).

Public API
----------
``csv_text(columns, rows) -> str``
    RFC 4180 CSV (``\\n`` line ends); ``None`` and non-finite numbers become
    empty fields; floats keep full precision (``repr``).  Cells that would be
    read as formulas by spreadsheets (starting with ``=``, ``+``, ``-``, ``@``
    and not a number) are prefixed with a quote, since log strings are untrusted.
``EXPONENT_COLUMNS``, ``exponent_rows(results) -> list[list]``
    One row per flight x phase x channel of an analysis results dict
    (``logcheck.analysis.AnalysisResult.to_dict()``).
``MODEL_COLUMNS``, ``model_rows(results) -> list[list]``
    Flight against model, one row per flight x phase x channel.
``PHASE_COLUMNS``, ``phase_rows(results) -> list[list]``
    Every segmented phase with its times and displacement statistics.
``analysis_csv_files(results) -> dict[str, str]``
    ``{"exponents.csv": ..., "flight_vs_model.csv": ..., "phases.csv": ...}``.
"""

from __future__ import annotations

import csv
import io
import math
from typing import Any, Iterable, Sequence

from logcheck._textsafe import safe_cell

__all__ = [
    "csv_text",
    "EXPONENT_COLUMNS",
    "MODEL_COLUMNS",
    "PHASE_COLUMNS",
    "exponent_rows",
    "model_rows",
    "phase_rows",
    "analysis_csv_files",
]

EXPONENT_COLUMNS = [
    "flight", "phase", "phase_index", "start_s", "end_s", "channel", "preprocessing", "n", "dt_s",
    "lambda_max_per_s", "ci_low_per_s", "ci_high_per_s", "stderr_per_s", "surrogate_p", "significant",
    "r_squared", "lag", "embedding_dimension", "theiler_window", "fit_start_s", "fit_end_s", "seed", "reason",
]
MODEL_COLUMNS = [
    "flight", "phase", "phase_index", "channel", "density_g_cm3", "flight_lambda_per_s", "ci_low_per_s",
    "ci_high_per_s", "surrogate_p", "model_lambda_per_s", "difference_per_s", "ratio", "model_in_ci", "same_sign",
    "reason",
]
PHASE_COLUMNS = [
    "flight", "phase", "phase_index", "start_s", "end_s", "duration_s", "alt_min_m", "alt_max_m", "mean_climb_m_s",
    "x_range_m", "y_range_m", "x_rms_m", "y_rms_m", "max_horizontal_m",
]


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, int):
        return str(v)
    return safe_cell(" ".join(str(v).split()))


def csv_text(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(columns))
    for r in rows:
        w.writerow([_cell(v) for v in r])
    return buf.getvalue()


def _fit(ch: dict) -> tuple[Any, Any]:
    fr = ch.get("fit_range")
    if isinstance(fr, (list, tuple)) and len(fr) == 2:
        return fr[0], fr[1]
    return ch.get("fit_start"), ch.get("fit_end")


def _significant(ch: dict):
    """The surrogate test's verdict (the estimator's flag when present, else p <= 0.05)."""
    if ch.get("lambda_max") is None:
        return None
    if ch.get("surrogate_significant") is not None:
        return bool(ch["surrogate_significant"])
    p = ch.get("surrogate_p")
    return None if p is None else bool(p <= 0.05 + 1e-12)


def exponent_rows(results: dict) -> list[list]:
    rows = []
    for f in results.get("flights", []):
        for p in f.get("phases", []):
            for chname, ch in (p.get("channels") or {}).items():
                fs, fe = _fit(ch)
                rows.append([
                    f.get("index"), p.get("phase"), p.get("index"), p.get("start_s"), p.get("end_s"), chname,
                    ch.get("preprocessing"), ch.get("n"), ch.get("dt"), ch.get("lambda_max"), ch.get("ci_low"),
                    ch.get("ci_high"), ch.get("stderr"), ch.get("surrogate_p"), _significant(ch), ch.get("r_squared"),
                    ch.get("lag"), ch.get("embedding_dimension"), ch.get("theiler_window"), fs, fe, ch.get("seed"),
                    ch.get("reason"),
                ])
    return rows


def model_rows(results: dict) -> list[list]:
    rows = []
    for f in results.get("flights", []):
        for p in f.get("phases", []):
            comp = p.get("comparison") or {}
            dens = (p.get("model") or {}).get("density_g_cm3")
            for chname, c in comp.items():
                rows.append([
                    f.get("index"), p.get("phase"), p.get("index"), chname, dens, c.get("flight"), c.get("ci_low"),
                    c.get("ci_high"), c.get("surrogate_p"), c.get("model"), c.get("difference"), c.get("ratio"),
                    c.get("model_in_ci"), c.get("same_sign"), c.get("reason"),
                ])
    return rows


def phase_rows(results: dict) -> list[list]:
    rows = []
    for f in results.get("flights", []):
        for p in f.get("phases", []):
            ds = p.get("displacement_stats") or {}
            rows.append([f.get("index"), p.get("phase"), p.get("index"), p.get("start_s"), p.get("end_s"),
                         p.get("duration_s"), p.get("alt_min_m"), p.get("alt_max_m"), p.get("mean_climb_m_s"),
                         ds.get("x_range_m"), ds.get("y_range_m"), ds.get("x_rms_m"), ds.get("y_rms_m"),
                         ds.get("max_horizontal_m")])
    return rows


#: Columns of ``local_stability.csv``: one row per scope (log or flight), phase type and channel.
LOCAL_COLUMNS = ["scope", "flight", "phase", "channel", "lambda_s_1_s", "lambda_s_ci_low", "lambda_s_ci_high",
                 "lambda_s_surrogate_iaaft", "lambda_s_surrogate_ar", "lambda_s_excess", "surrogate_p", "q_value",
                 "significant", "lambda_l_1_s", "lambda_l_ci_low", "lambda_l_ci_high", "lambda_max_1_s",
                 "horizon_s_end_s", "horizon_l_start_s", "horizon_l_end_s", "n_segments", "n_reference_points",
                 "rate_hz", "source", "parameters_shared", "reason"]


def local_rows(results: dict) -> list[list]:
    def row(scope, flight, ph, ch, c):
        ci = c.get("lambda_s_ci") or [None, None]
        cl = c.get("lambda_l_ci") or [None, None]
        hs = c.get("horizon_s_s") or [None, None]
        hl = c.get("horizon_l_s") or [None, None]
        return [scope, flight, ph, ch, c.get("lambda_s"), ci[0], ci[1], c.get("lambda_s_surrogate"),
                c.get("lambda_s_surrogate_ar"), c.get("lambda_s_excess"), c.get("surrogate_p"), c.get("q_value"),
                c.get("significant"), c.get("lambda_l"), cl[0], cl[1], c.get("lambda_max"), hs[1], hl[0], hl[1],
                c.get("n_segments"), c.get("n_reference_points"), c.get("rate_hz"), c.get("source"),
                c.get("parameters_shared"), c.get("reason_s") if c.get("lambda_s") is None else None]

    rows = []
    for ph, chans in (results.get("pooled") or {}).items():
        for ch, c in chans.items():
            rows.append(row("log", None, ph, ch, c))
    for f in results.get("flights", []):
        for ph, chans in (f.get("pooled") or {}).items():
            for ch, c in chans.items():
                rows.append(row("flight", f.get("index"), ph, ch, c))
    return rows


def analysis_csv_files(results: dict) -> dict[str, str]:
    return {
        "local_stability.csv": csv_text(LOCAL_COLUMNS, local_rows(results)),
        "exponents.csv": csv_text(EXPONENT_COLUMNS, exponent_rows(results)),
        "flight_vs_model.csv": csv_text(MODEL_COLUMNS, model_rows(results)),
        "phases.csv": csv_text(PHASE_COLUMNS, phase_rows(results)),
    }
