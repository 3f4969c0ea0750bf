"""The analysis result: :class:`AnalysisResult` (its ``to_dict()`` is ``results.json``, schema :data:`SCHEMA`)
and the bounds on what it keeps."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import LogcheckError


SCHEMA = "logcheck.analysis/2"


#: Points kept in the JSON for displacement and timeline curves.
MAX_CURVE_POINTS = 500


MAX_TIMELINE_POINTS = 1500


#: Model exponents smaller than this (1/s) in magnitude are treated as zero in the comparison.
MODEL_ZERO = 1e-6


#: Bound on log messages shown in the report.
MAX_LOG_MESSAGES = 300


MAX_MESSAGE_CHARS = 300
#: Bound on the log parameters kept in results.json (ArduCopter 4.x has about 1,200).
MAX_LOG_PARAMETERS = 5000


@dataclass(repr=False)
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
        from .._jsonutil import to_jsonable

        return to_jsonable(self.data)

    def _summary_lines(self) -> list[tuple[str, str]]:
        d = self.data
        s = d.get("summary") or {}
        c = s.get("cells") or {}
        cable = s.get("cable") or {}
        phases = sorted({p.get("phase") for f in d.get("flights") or [] for p in f.get("phases") or []
                         if p.get("channels")})
        dens = cable.get("density_g_cm3")
        return [
            ("log", str((d.get("input") or {}).get("name") or "?")),
            ("flights", str(s.get("n_flights", 0))),
            ("analysed phases", ", ".join(phases) or "none"),
            ("pooled cells", f"{c.get('with_lambda_s', 0)} of {c.get('total', 0)} with lambda_S, "
                             f"{c.get('significant', 0)} significant after FDR, {c.get('refused', 0)} refused"),
            ("cable", "unknown" if dens is None else f"{dens:g} g/cm^3 ({cable.get('source')})"),
            ("warnings", str(len(s.get("warnings") or []))),
            ("schema", str(d.get("schema"))),
        ]

    def __repr__(self) -> str:
        from .._textsafe import escape_control

        body = "\n".join(f"  {k:16s}{escape_control(v)[:160]}" for k, v in self._summary_lines())
        return f"<AnalysisResult>\n{body}"

    def _repr_html_(self) -> str:
        """A notebook summary: the key facts and the pooled lambda_S per phase and channel (log text escaped)."""
        import html

        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th><td>{html.escape(v[:300])}</td></tr>"
                       for k, v in self._summary_lines())
        pooled = self.data.get("pooled") or {}
        grid = ""
        from ..vocabulary import ALL_CHANNELS

        chans = [c for c in ALL_CHANNELS
                 if any(c in (pooled.get(ph) or {}) for ph in pooled)]
        if pooled and chans:
            head = "".join(f"<th>{html.escape(c)}</th>" for c in chans)
            body = ""
            for ph, cells in pooled.items():
                tds = []
                for c in chans:
                    v = (cells.get(c) or {}).get("lambda_s")
                    sig = (cells.get(c) or {}).get("significant")
                    txt = "&mdash;" if v is None else f"{v:.3g}" + ("*" if sig else "")
                    tds.append(f"<td style='text-align:right'>{txt}</td>")
                body += f"<tr><th style='text-align:left'>{html.escape(str(ph))}</th>{''.join(tds)}</tr>"
            grid = (f"<p>pooled &lambda;<sub>S</sub> (1/s; * significant after FDR)</p>"
                    f"<table><tr><th></th>{head}</tr>{body}</table>")
        return f"<div><strong>AnalysisResult</strong><table>{rows}</table>{grid}</div>"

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


def _jsonable(obj):
    from .._jsonutil import to_jsonable

    return to_jsonable(obj)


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
