"""A notebook user's first look at a result: every result type's repr is a one-line summary with its headline
numbers, never a dump of its arrays and parameter dicts (the dataclass default ran to 3-4 kB)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SAMPLE_LOGS, henon_xy, noisy_linear

MAX = 400


def _short(obj, *must):
    text = repr(obj)
    assert len(text) <= MAX and "\n" not in text, text
    for m in must:
        assert m in text, (m, text)
    return text


def test_estimate_repr_gives_the_exponent_or_the_reason():
    from logcheck.lyapunov import estimate_lle
    from logcheck.lyapunov.systems import logistic

    est = estimate_lle(logistic(3000), 1.0, n_surrogates=19, n_boot=50, seed=0)
    _short(est, f"{est.lambda_max:.4g}", f"{est.ci_low:.4g}", "lag=1", "n=3000")
    _short(estimate_lle(logistic(30), 1.0), "refused", "too short")


def test_segmentation_repr_lists_flights_and_phases():
    from logcheck import read_log
    from logcheck.phases import segment

    seg = segment(read_log(SAMPLE_LOGS / "sim_d092_s1.bin"))
    _short(seg, "1 flight(s)", "3 phases")
    _short(seg.flights[0], "takeoff, hover, landing", "ended landed")


def test_spectra_reprs_give_the_leading_exponents():
    from logcheck.lyapunov.statespace import statespace_spectrum
    from logcheck.model import load_params, phase_spectrum

    ms = phase_spectrum(load_params(), "hover", 0.92)
    _short(ms, "hover", "0.92 g/cm^3", f"{ms.spectrum[0]:.3g}", "(12 in all)")
    ss = statespace_spectrum(henon_xy(3000), 1.0, n_boot=10)
    _short(ss, f"{ss.exponents[0]:.3g}", "2 states")


def test_benettin_and_linear_model_reprs():
    from logcheck.lyapunov.spectrum import lyapunov_spectrum
    from logcheck.sysid import fit_var

    A = np.diag([-0.5, -1.0])
    res = lyapunov_spectrum(lambda t, x, a: a @ x, np.ones(2), 50.0, jac=lambda t, x, a: a, params=A, dt_reorth=1.0)
    assert res.exponents[0] == pytest.approx(-0.5, abs=0.02)
    _short(res, f"{res.exponents[0]:.3g}")
    X, _ = noisy_linear(n=2000)
    v = fit_var(X, 0.1, n_boot=0)
    _short(v, "slowest decay", f"{v.slowest_decay_rate_1_s:.4g}")
