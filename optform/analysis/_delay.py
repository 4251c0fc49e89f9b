"""Method-of-steps integrator for the uniform-delay closed loop ``e'(t) = -K M e(t - d)``.

The right-hand side depends only on the past, so on a grid ``h = d / m`` the
trapezoidal rule integrates known values exactly to second order:

.. math:: e_{n+1} = e_n - \\tfrac{h K}{2} M (e_{n-m} + e_{n+1-m}),

with the constant history ``e(t) = e_0`` for ``t <= 0``. Its phase error at the
critical frequency ``omega = K lambda_max`` is ``O((omega h)^2 / 12)``, about
1e-4 for ``m = 32``: far below the 2 % brackets of the margin checks.
"""

from __future__ import annotations

import numpy as np

from .._validation import check_positive

__all__ = ["simulate_delay"]


def simulate_delay(matrix, gain: float, delay: float, e0, horizon: float,
                   steps_per_delay: int = 32, every: int = 1):
    """Integrate ``e' = -K M e(t - d)`` from a constant history ``e0``.

    Parameters
    ----------
    matrix : (N, N) array or sparse matrix
        ``M``.
    gain, delay, horizon : float
        ``K > 0``, ``d > 0`` (s) and the simulated time (s).
    e0 : (N,) array_like
        Initial error, also the history on ``[-d, 0]``.
    steps_per_delay : int
        ``m``: grid steps per delay.
    every : int
        Keep every ``every``-th grid point.

    Returns
    -------
    t : (T,) ndarray
    e : (T, N) ndarray

    Examples
    --------
    A scalar mode ``z' = -z(t - 1)`` (``d = 1 < pi/2``) decays:

    >>> t, e = simulate_delay([[1.0]], 1.0, 1.0, [1.0], horizon=60.0)
    >>> bool(abs(e[-1, 0]) < 1e-3)
    True
    """
    gain = check_positive("gain", gain)
    delay = check_positive("delay", delay)
    horizon = check_positive("horizon", horizon)
    m = int(steps_per_delay)
    h = delay / m
    e0 = np.asarray(e0, dtype=float)
    steps = int(np.ceil(horizon / h))
    hist = np.empty((steps + 1, e0.size))
    hist[0] = e0
    # f_k = -K M e_k, with the history e_k = e0 for k < 0
    fk = np.empty_like(hist)
    f0 = -gain * (matrix @ e0)
    fk[0] = f0
    for n in range(steps):
        a = fk[n - m] if n - m >= 0 else f0
        b = fk[n + 1 - m] if n + 1 - m >= 0 else f0
        hist[n + 1] = hist[n] + 0.5 * h * (a + b)
        fk[n + 1] = -gain * (matrix @ hist[n + 1])
    t = np.arange(steps + 1) * h
    return t[::every], hist[::every]
