"""Block bootstrap of the Rosenstein slope."""

from __future__ import annotations

import numpy as np
import pytest

from logcheck.lyapunov import rosenstein as R
from logcheck.lyapunov.bootstrap import block_bootstrap_ci
from logcheck.lyapunov.systems import henon


def test_bootstrap_interval_covers_estimate_and_is_reproducible():
    x = henon(4000)
    c = R.divergence_curve(x, lag=1, m=2, theiler=4, max_horizon=20, block_len=10)
    f = R.fit_fixed(c.mean, 1, 12)
    a = block_bootstrap_ci(c.block_sums, c.block_counts, 1, 12, n_boot=300, run=2, seed=1)
    b = block_bootstrap_ci(c.block_sums, c.block_counts, 1, 12, n_boot=300, run=2, seed=1)
    assert a.ci_low == b.ci_low and a.ci_high == b.ci_high
    assert a.ci_low < f.slope < a.ci_high
    assert 0 < a.stderr < 0.05 * f.slope
    # the interval contains the reference exponent (0.41922 per iterate)
    assert a.ci_low < 0.425 and a.ci_high > 0.40


def test_bootstrap_interval_shrinks_with_more_data():
    wide = []
    for n in (1000, 16000):
        x = henon(n)
        c = R.divergence_curve(x, lag=1, m=2, theiler=4, max_horizon=20, block_len=10)
        r = block_bootstrap_ci(c.block_sums, c.block_counts, 1, 10, n_boot=200, seed=0)
        wide.append(r.ci_high - r.ci_low)
    # width ~ 1/sqrt(N): 16x the data -> about 1/4 of the width
    assert wide[1] < 0.5 * wide[0]


def test_bootstrap_degenerate_inputs_give_nan():
    r = block_bootstrap_ci(np.ones((1, 10)), np.ones((1, 10)), 0, 9, n_boot=50)
    assert np.isnan(r.ci_low) and np.isnan(r.stderr)
    with pytest.raises(Exception):
        block_bootstrap_ci(np.ones((3, 10)), np.ones((4, 10)), 0, 9, n_boot=50)
