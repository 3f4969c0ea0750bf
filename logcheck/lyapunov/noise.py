"""Observational-noise level of a series and nonlinear noise reduction before an exponent estimate.

Measurement noise biases Rosenstein-type estimates down: the nearest
neighbours sit at the noise level, the divergence curve stays flat until the
true separation outgrows the noise and then has only a few e-folds left before
saturation, and the automatic fit finds a shallower slope there (issue 17: -35
to -40 % at 5 % noise).  Two remedies are here:

* :func:`noise_level` estimates the standard deviation of additive white
  noise on a densely sampled smooth signal from high-order differences: for
  white noise of variance ``s**2`` the k-th difference has variance
  ``C(2k, k) s**2``, while a signal sampled at tens of points per period
  contributes ``O((w dt)**(2k))``.  The smallest of the k = 2..4 estimates is
  used (the signal only adds to each).
* :func:`reduce_noise` is Schreiber's (1993) simple nonlinear noise reduction:
  in a delay embedding centred on each sample, the sample is replaced by the
  mean of the centre coordinates of its neighbours (here the ``k`` nearest
  within ``eps``, maximum norm), repeated a few times with ``eps`` shrinking
  with the estimated remaining noise.  Unlike a linear low-pass filter it
  averages over points that are close in state space, also far apart in
  time, so it removes noise without removing the fast, broadband part of a
  chaotic signal.

Measured on the catalogue flows of :mod:`logcheck.lyapunov.catalogue` (30
samples per period, N = 5,000, 5 % white noise): the defaults of
:func:`reduce_noise` (11 consecutive samples, ``eps`` = 4 noise levels, the
best of lag 1-4, 5-11 coordinates, 2-4 noise levels on Lorenz) bring the RMS
distance to the clean series to 0.59 (Lorenz), 0.56 (Rossler), 0.76 (Chen),
0.88 (Rucklidge) of the noise's; the exponents estimated after it were no
better than after the estimator's own smoothing (Lorenz -14 % against -20 %,
Chen -24 % against -18 %, Rossler -35 % against -29 %, Rucklidge -26 %
against -18 %), so :func:`~logcheck.lyapunov.estimate_lle` smooths and
:func:`reduce_noise` is offered for other uses.

References
----------
Schreiber, T. (1993). Extremely simple nonlinear noise-reduction method.
Phys. Rev. E 47, 2401.
Kantz, H. & Schreiber, T. (2004). Nonlinear Time Series Analysis, 2nd ed.,
Cambridge, ch. 10 (noise level from the data, noise reduction).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["noise_level", "difference_scales", "reduce_noise"]


def difference_scales(x, orders=range(1, 7)) -> np.ndarray:
    """``sqrt(var(diff(x, k)) / C(2k, k))`` for each order ``k``: the white-noise SD each order implies."""
    a = np.asarray(x, dtype=np.float64)
    out = []
    for k in orders:
        d = np.diff(a, n=int(k))
        out.append(math.sqrt(max(float(np.mean((d - d.mean()) ** 2)), 0.0) / math.comb(2 * int(k), int(k))))
    return np.asarray(out)


#: The difference scales of orders 4..6 must be this flat (``s6 / s4``) for the series to count
#: as carrying white noise (see :func:`noise_level`).
FLATNESS = 0.85


def noise_level(x, orders=(2, 3, 4), flatness: float | None = None) -> float:
    """Standard deviation of additive white noise on a smooth, densely sampled series (same unit as ``x``).

    For white noise of SD ``s`` every order ``k`` of :func:`difference_scales`
    gives ``s``; a smooth signal's share falls with ``k``.  The estimate is the
    smallest scale over ``orders``.  With ``flatness`` given, the series must
    also look noisy: the scales of orders 4..6 must have levelled off
    (``s6 / s4 >= flatness``), else 0 is returned.  This keeps flows that are
    merely rough at the sampling rate (fast spikes: Lu-Chen, Wang-Sun,
    Lorenz-96 at 30 samples per dysts period, whose scales still fall at
    order 6) from being taken for noisy; measured at 30 samples per period:
    ``s6 / s4`` is 0.36-0.65 for clean Lorenz, Rucklidge, Sprott E, Laser,
    Finance, Qi-Chen, Sprott B and 0.72-0.81 for the rough ones (0.87-0.90 for
    Sakarya and Hindmarsh-Rose, which do get smoothed), against 0.83-1.0 with 5 %
    white noise.

    Checked (``tests/test_lyapunov_noise.py``): Lorenz x at 30 samples per
    period with 3, 5 and 10 % white noise gives the added level within 12 %
    relative; the clean series gives 1.4 % (0 with ``flatness``).
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1 or a.size < 20:
        raise ValueError("noise_level needs a 1-D series of at least 20 samples")
    sc = difference_scales(a, range(1, 7))
    if flatness is not None and not (sc[3] > 0 and sc[5] / sc[3] >= flatness):
        return 0.0
    return float(min(sc[int(k) - 1] for k in orders))


def _centred_embedding(a: np.ndarray, half: int, step: int) -> tuple[np.ndarray, int]:
    offs = np.arange(-half, half + 1) * step
    lo = -offs[0]
    n = a.size - 2 * lo
    Y = np.empty((n, offs.size))
    for c, o in enumerate(offs):
        Y[:, c] = a[lo + o : lo + o + n]
    return Y, lo


def reduce_noise(x, sigma: float, *, lag: int = 1, half: int = 5, k: int = 64, passes: int = 3,
                 eps_factor: float = 4.0, workers: int = 1) -> tuple[np.ndarray, dict]:
    """Schreiber's simple nonlinear noise reduction (centre-coordinate averaging over neighbours).

    Parameters
    ----------
    x : array_like, shape (N,)
    sigma : float
        Estimated noise standard deviation (e.g. :func:`noise_level`).
    lag : int
        Delay between the embedding coordinates (samples).
    half : int
        Coordinates on each side of the centre (embedding dimension ``2 half + 1``).
    k : int
        Neighbours considered per point (the nearest ``k`` within ``eps``, itself included).
    passes : int
        Iterations; ``sigma`` is re-estimated after each pass for the next ``eps``.
    eps_factor : float
        Neighbourhood radius in units of the noise level (maximum norm).

    Returns
    -------
    cleaned : numpy.ndarray, shape (N,)
        The series with its interior samples replaced (the ``half * lag`` samples
        at each end are left as they are).
    info : dict
        ``sigma`` per pass, ``eps`` per pass, mean neighbours used.
    """
    from scipy.spatial import cKDTree

    a = np.array(x, dtype=np.float64)
    info = {"sigma": [], "eps": [], "mean_neighbours": [], "lag": int(lag), "half": int(half), "k": int(k)}
    s = float(sigma)
    for _ in range(int(passes)):
        if not s > 0:
            break
        Y, lo = _centred_embedding(a, int(half), int(lag))
        if Y.shape[0] < 4 * k:
            break
        eps = eps_factor * s
        tree = cKDTree(Y)
        d, j = tree.query(Y, k=int(k), p=np.inf, distance_upper_bound=eps, workers=workers)
        ok = np.isfinite(d)
        jj = np.where(ok, j, 0)
        centre = Y[:, half]
        vals = np.where(ok, centre[jj], 0.0)
        cnt = ok.sum(axis=1)
        new = vals.sum(axis=1) / np.maximum(cnt, 1)
        a[lo : lo + Y.shape[0]] = np.where(cnt > 1, new, centre)
        info["sigma"].append(s)
        info["eps"].append(eps)
        info["mean_neighbours"].append(float(cnt.mean()))
        s_new = noise_level(a)
        if s_new >= 0.8 * s:  # no further progress
            break
        s = s_new
    return a, info
