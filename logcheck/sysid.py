"""Closed-loop poles by linear identification: AR per channel, VAR for the logged state.

A stable closed loop driven by disturbances (gusts, sensor noise) is, near
its operating point, a linear system excited by noise.  Its poles say how
fast it recovers (decay rate, 1/s), how oscillatory it is (damping ratio)
and at which frequency (natural frequency, rad/s); for a linear stable
system they are also its Lyapunov exponents (the real parts).

* :func:`fit_ar`: ``x_t = c + sum_i a_i x_{t-i} + e_t`` by least squares on one
  channel, order ``p`` by AIC or BIC over ``1..max_order``;
* :func:`fit_var`: the same with vectors and matrices (``A_i`` d x d) for a
  multivariate state;
* poles: eigenvalues ``z`` of the companion matrix, converted to continuous
  time ``s = ln z / dt``; decay rate ``Re s`` (negative = decaying), natural
  frequency ``|s|``, damping ratio ``-Re s / |s|``; a negative real ``z`` (no
  continuous-time counterpart) is reported with ``s = ln|z| / dt + i pi / dt``;
* CIs by a residual bootstrap: series regenerated from the fitted model with
  resampled residuals (same length, same segments, same order), refitted;
  percentile intervals of the slowest decay rate, its damping and frequency.

Several segments are pooled (lags never cross a segment boundary).

Validation (``tests/test_sysid.py``): a unit mass under PD position control
(``x'' = -k_p x - k_d x' + noise``, poles at -0.5 +- 1.32i 1/s), observed at
10 Hz for 60 s with 1 cm of measurement noise: the AR fit of the position
recovers the slowest decay rate (-0.5 1/s) within 0.15 1/s and with a 95 %
CI below zero in 5 of 5 seeds; on a noise-driven 4-state linear system the
VAR poles' real parts agree with the state-space Lyapunov spectrum
(:mod:`logcheck.lyapunov.statespace`) to 0.1 1/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

from logcheck.errors import LogcheckError

__all__ = ["LinearModel", "fit_ar", "fit_var", "identify", "poles_table", "compare_poles", "MAX_ORDER"]

MAX_ORDER = 50


@dataclass(repr=False)
class LinearModel:
    """A fitted AR / VAR model and its poles.

    Attributes
    ----------
    kind : "ar" or "var"
    columns : list of str
    order : int
    criterion : str
        ``"aic"`` or ``"bic"``; ``criteria`` holds its value for every order tried.
    dt : float
    poles : list of dict
        ``{"z_re", "z_im", "decay_rate_1_s", "frequency_rad_s", "natural_frequency_rad_s", "damping"}``
        sorted by decay rate, slowest (largest) first.
    slowest_decay_rate_1_s, slowest_damping, slowest_natural_frequency_rad_s : float
    ci : dict
        ``{name: [low, high]}`` for the three slowest-pole quantities (bootstrap percentile).
    n, n_segments : int
    residual_std : list of float
    """

    kind: str
    columns: list
    order: int
    criterion: str
    criteria: dict
    dt: float
    poles: list
    slowest_decay_rate_1_s: float
    slowest_damping: float
    slowest_natural_frequency_rad_s: float
    ci: dict
    ci_level: float
    n_boot: int
    n: int
    n_segments: int
    residual_std: list
    coefficients: Any = None
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind, "columns": list(self.columns), "order": self.order, "criterion": self.criterion,
            "criteria": {str(k): v for k, v in self.criteria.items()}, "dt": self.dt, "poles": self.poles,
            "slowest_decay_rate_1_s": self.slowest_decay_rate_1_s, "slowest_damping": self.slowest_damping,
            "slowest_natural_frequency_rad_s": self.slowest_natural_frequency_rad_s, "ci": self.ci,
            "ci_level": self.ci_level, "n_boot": self.n_boot, "n": self.n, "n_segments": self.n_segments,
            "residual_std": self.residual_std, "warnings": list(self.warnings),
        }

    def __repr__(self) -> str:
        return (f"<LinearModel {self.kind}({self.order}) of {len(self.columns)} series, n={self.n}: slowest decay "
                f"{self.slowest_decay_rate_1_s:.4g} 1/s, damping {self.slowest_damping:.3g}, {len(self.poles)} poles>")


def _segments(data):
    import numpy as np

    if isinstance(data, np.ndarray):
        data = [data]
    if not isinstance(data, (list, tuple)):
        raise LogcheckError("sysid: expected an array or a list of arrays")
    segs = []
    d = None
    for s in data:
        a = np.asarray(s, dtype=float)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise LogcheckError("sysid: segments must be 1-D or 2-D arrays")
        if d is None:
            d = a.shape[1]
        elif a.shape[1] != d:
            raise LogcheckError(f"sysid: segments have {d} and {a.shape[1]} columns")
        if not np.all(np.isfinite(a)):
            raise LogcheckError("sysid: non-finite samples (interpolate or split the segment first)")
        segs.append(a)
    if not segs:
        raise LogcheckError("sysid: no data")
    return segs, d


def _design(segs, p):
    """Stacked regressors [1, x_{t-1}, ..., x_{t-p}] and targets x_t over segments."""
    import numpy as np

    Gs, Ys = [], []
    for s in segs:
        n, d = s.shape
        if n <= p + 1:
            continue
        cols = [np.ones((n - p, 1))] + [s[p - i:n - i] for i in range(1, p + 1)]
        Gs.append(np.hstack(cols))
        Ys.append(s[p:])
    if not Gs:
        return None, None
    return np.vstack(Gs), np.vstack(Ys)


def _ols(G, Y):
    import numpy as np

    beta, *_ = np.linalg.lstsq(G, Y, rcond=None)
    E = Y - G @ beta
    return beta, E


def _companion(beta, d, p):
    import numpy as np

    A = [beta[1 + i * d:1 + (i + 1) * d].T for i in range(p)]  # A_i: d x d, x_t = sum A_i x_{t-i}
    C = np.zeros((d * p, d * p))
    C[:d, :] = np.hstack(A)
    if p > 1:
        C[d:, :-d] = np.eye(d * (p - 1))
    return C, A


def _poles(C, dt):
    import numpy as np

    z = np.linalg.eigvals(C)
    out = []
    for zi in z:
        r = abs(zi)
        if r == 0:
            continue
        s = complex(math.log(r) / dt, math.atan2(zi.imag, zi.real) / dt)
        wn = abs(s)
        out.append({"z_re": float(zi.real), "z_im": float(zi.imag), "decay_rate_1_s": float(s.real),
                    "frequency_rad_s": float(abs(s.imag)), "natural_frequency_rad_s": float(wn),
                    "damping": float(-s.real / wn) if wn > 0 else float("nan")})
    out.sort(key=lambda q: -q["decay_rate_1_s"])
    return out


def _select_order(segs, d, max_order, criterion):
    import numpy as np

    crit = {}
    best = None
    for p in range(1, max_order + 1):
        G, Y = _design(segs, p)
        if G is None or G.shape[0] <= G.shape[1] + 5:
            break
        beta, E = _ols(G, Y)
        n_eff = G.shape[0]
        S = (E.T @ E) / n_eff
        sign, logdet = np.linalg.slogdet(S)
        if sign <= 0:
            break
        k = d * (d * p + 1)
        pen = 2.0 * k if criterion == "aic" else k * math.log(n_eff)
        val = n_eff * logdet + pen
        crit[p] = float(val)
        if best is None or val < best[0]:
            best = (val, p)
    if best is None:
        raise LogcheckError(f"sysid: too few samples for even a first-order model of {d} channel(s)")
    return best[1], crit


def _fit(segs, d, p):
    G, Y = _design(segs, p)
    beta, E = _ols(G, Y)
    return beta, E


def _simulate(beta, E, segs, d, p, rng):
    """Residual bootstrap: regenerate every segment from its first p samples with resampled residuals."""
    import numpy as np

    out = []
    A = [beta[1 + i * d:1 + (i + 1) * d] for i in range(p)]  # x_t = c + sum x_{t-i} @ A_i
    c = beta[0]
    if d == 1:
        from scipy.signal import lfilter

        den = np.r_[1.0, -np.array([a[0, 0] for a in A])]
        for s in segs:
            n = s.shape[0]
            e = E[rng.integers(0, E.shape[0], size=n), 0] + c[0]
            # start from the segment's first p samples: initial conditions of the recursion
            zi = _lfilter_state(den, s[:p, 0], e[:p])
            y, _ = lfilter([1.0], den, e[p:], zi=zi)
            out.append(np.r_[s[:p, 0], y][:, None])
        return out
    for s in segs:
        n = s.shape[0]
        x = np.empty_like(s)
        x[:p] = s[:p]
        e = E[rng.integers(0, E.shape[0], size=n)]
        for t in range(p, n):
            acc = c + e[t]
            for i in range(p):
                acc = acc + x[t - 1 - i] @ A[i]
            x[t] = acc
        out.append(x)
    return out


def _lfilter_state(den, x0, e0):
    """``zi`` for ``lfilter([1], den, ...)`` that continues the recursion after the samples ``x0`` (oldest first)."""
    import numpy as np

    p = den.size - 1
    a = -den[1:]
    # direct-form II transposed state after x0: z_j = sum_{i>j} a_i x_{t-(i-j)} (with b = [1], only feedback)
    zi = np.zeros(p)
    for j in range(p):
        zi[j] = sum(a[i] * x0[p - 1 - (i - j)] for i in range(j, p))
    return zi


def _identify(segs, d, dt, kind, columns, max_order, criterion, n_boot, ci_level, seed) -> LinearModel:
    import numpy as np

    if criterion not in ("aic", "bic"):
        raise LogcheckError(f"sysid: criterion must be 'aic' or 'bic', got {criterion!r}")
    if not 1 <= int(max_order) <= MAX_ORDER:
        raise LogcheckError(f"sysid: max_order must be in [1, {MAX_ORDER}], got {max_order}")
    if not 0 <= int(n_boot) <= 2000:
        raise LogcheckError(f"sysid: n_boot must be in [0, 2000], got {n_boot}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise LogcheckError(f"sysid: dt must be a positive number, got {dt!r}")
    sd = np.concatenate(segs).std(axis=0)
    if np.any(~(sd > 0)):
        raise LogcheckError("sysid: a constant channel")
    scaled = [s / sd for s in segs]
    p, crit = _select_order(scaled, d, int(max_order), criterion)
    beta, E = _fit(scaled, d, p)
    C, _ = _companion(beta, d, p)
    poles = _poles(C, dt)
    slow = poles[0]
    ci = {"slowest_decay_rate_1_s": [math.nan, math.nan], "slowest_damping": [math.nan, math.nan],
          "slowest_natural_frequency_rad_s": [math.nan, math.nan]}
    warnings = []
    if n_boot > 0:
        rng = np.random.default_rng(seed)
        bs = []
        for _ in range(int(n_boot)):
            sim = _simulate(beta, E, scaled, d, p, rng)
            b2, _ = _fit(sim, d, p)
            C2, _ = _companion(b2, d, p)
            q = _poles(C2, dt)[0]
            bs.append((q["decay_rate_1_s"], q["damping"], q["natural_frequency_rad_s"]))
        bs = np.array(bs)
        a = (1.0 - ci_level) / 2.0
        for j, key in enumerate(ci):
            col = bs[:, j][np.isfinite(bs[:, j])]
            if col.size:
                ci[key] = [float(np.quantile(col, a)), float(np.quantile(col, 1 - a))]
    if p == int(max_order):
        warnings.append(f"the {criterion.upper()} chose the largest order tried ({p}); try a larger max_order")
    return LinearModel(
        kind=kind, columns=list(columns), order=p, criterion=criterion, criteria=crit, dt=float(dt), poles=poles,
        slowest_decay_rate_1_s=slow["decay_rate_1_s"], slowest_damping=slow["damping"],
        slowest_natural_frequency_rad_s=slow["natural_frequency_rad_s"], ci=ci, ci_level=float(ci_level),
        n_boot=int(n_boot), n=int(sum(s.shape[0] for s in segs)), n_segments=len(segs),
        residual_std=(E.std(axis=0) * sd).tolist(), coefficients=beta, warnings=warnings)


def fit_ar(series, dt: float, *, name: str = "x", max_order: int = 20, criterion: str = "bic", n_boot: int = 200,
           ci_level: float = 0.95, seed: int = 0) -> LinearModel:
    """AR model of one channel (1-D array or list of 1-D segments); poles, slowest decay rate and its CI."""
    segs, d = _segments(series if isinstance(series, (list, tuple)) else [series])
    if d != 1:
        raise LogcheckError(f"sysid: fit_ar needs one channel, got {d} (use fit_var)")
    return _identify(segs, 1, dt, "ar", [name], max_order, criterion, n_boot, ci_level, seed)


def fit_var(segments, dt: float, *, columns: Sequence[str] | None = None, max_order: int = 10,
            criterion: str = "bic", n_boot: int = 100, ci_level: float = 0.95, seed: int = 0) -> LinearModel:
    """VAR model of a multivariate state (array (n, d) or list of segments); see the module docstring."""
    segs, d = _segments(segments)
    cols = list(columns) if columns is not None else [f"s{i}" for i in range(d)]
    if len(cols) != d:
        raise LogcheckError(f"sysid: {len(cols)} column names for {d} columns")
    if d > 24:
        raise LogcheckError(f"sysid: {d} channels; at most 24 are supported")
    return _identify(segs, d, dt, "var", cols, max_order, criterion, n_boot, ci_level, seed)


def identify(segments, dt: float, columns: Sequence[str], *, max_order_ar: int = 20, max_order_var: int = 6,
             criterion: str = "bic", n_boot: int = 100, seed: int = 0) -> dict:
    """AR per channel and one VAR of all channels: ``{"ar": {name: LinearModel}, "var": LinearModel}``."""
    segs, d = _segments(segments)
    ar = {}
    for j, c in enumerate(columns):
        ar[c] = fit_ar([s[:, j] for s in segs], dt, name=c, max_order=max_order_ar, criterion=criterion,
                       n_boot=n_boot, seed=seed)
    var = fit_var(segs, dt, columns=columns, max_order=max_order_var, criterion=criterion,
                  n_boot=max(0, min(n_boot, 50)), seed=seed)
    return {"ar": ar, "var": var}


def poles_table(model: LinearModel, n: int = 6) -> str:
    """The slowest ``n`` poles as text."""
    lines = [f"{model.kind.upper()}({model.order}) of {', '.join(model.columns)} ({model.criterion.upper()})",
             "  decay 1/s   freq rad/s   damping"]
    for q in model.poles[:n]:
        lines.append(f"  {q['decay_rate_1_s']:9.4f}   {q['frequency_rad_s']:9.4f}   {q['damping']:7.3f}")
    return "\n".join(lines)


def compare_poles(group: Sequence[LinearModel], baseline: Sequence[LinearModel], alpha: float = 0.05) -> dict:
    """Change of the slowest decay rate and of its damping between two sets of flights (e.g. two cables).

    One :class:`LinearModel` per flight (same kind and channels).  Returns, for
    ``slowest_decay_rate_1_s`` and ``slowest_damping``: both groups' means, the
    difference (group - baseline), a two-sided Mann-Whitney U p-value
    (:func:`logcheck._ranktest.mann_whitney_u`, exact when the smaller group has at most 8 flights and no
    ties, else asymptotic: ``scipy.stats.mannwhitneyu``'s default; None with fewer than two flights in either
    group) and ``significant`` (p < alpha).  A less negative decay rate or a
    smaller damping ratio is what "the cable harms stability" means in control
    terms.
    """
    import numpy as np

    from ._ranktest import mann_whitney_u

    out = {"n_group": len(group), "n_baseline": len(baseline), "alpha": alpha}
    for key in ("slowest_decay_rate_1_s", "slowest_damping"):
        g = np.array([getattr(m, key) for m in group], dtype=float)
        b = np.array([getattr(m, key) for m in baseline], dtype=float)
        g, b = g[np.isfinite(g)], b[np.isfinite(b)]
        row = {"mean_group": float(g.mean()) if g.size else None, "mean_baseline": float(b.mean()) if b.size else None}
        row["difference"] = (row["mean_group"] - row["mean_baseline"]) if g.size and b.size else None
        if g.size >= 2 and b.size >= 2:
            both = np.concatenate([g, b])
            exact = min(g.size, b.size) <= 8 and np.unique(both).size == both.size
            p = mann_whitney_u(g, b, method="exact" if exact else "asymptotic")[1]
            row["p"] = p
            row["significant"] = p < alpha
        else:
            row["p"] = None
            row["significant"] = None
        out[key] = row
    return out
