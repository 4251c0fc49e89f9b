"""Bertsekas' auction algorithm with epsilon scaling (forward, Gauss-Seidel).

Rows (vehicles) bid for columns (slots) with benefit ``a_ij = -c_ij``; a bid
raises the price of the best column by ``best - second + eps``. At the end
every row is within ``eps`` of its best column (eps-complementary slackness),
so the total cost is within ``n * eps`` of the optimum (Bertsekas, "The
auction algorithm", 1988). Integer costs are multiplied by ``n + 1`` and run to
``eps = 1``, which makes the result exactly optimal. Rectangular problems are
padded with zero-cost dummy rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["AuctionResult", "auction_assignment"]


@njit(cache=True)
def _auction(benefit, eps0, eps_final, factor, big):
    n = benefit.shape[0]
    price = np.zeros(n)
    owner = np.full(n, -1, np.int64)
    assigned = np.full(n, -1, np.int64)
    stack = np.empty(n, np.int64)
    eps = eps0
    bids = 0
    phases = 0
    while True:
        phases += 1
        owner[:] = -1
        assigned[:] = -1
        top = n
        for t in range(n):
            stack[t] = n - 1 - t
        while top > 0:
            top -= 1
            i = stack[top]
            best = -np.inf
            second = -np.inf
            bj = -1
            for j in range(n):
                val = benefit[i, j] - price[j]
                if val > best:
                    second = best
                    best = val
                    bj = j
                elif val > second:
                    second = val
            if second == -np.inf:
                second = best - big
            price[bj] += best - second + eps
            bids += 1
            prev = owner[bj]
            owner[bj] = i
            assigned[i] = bj
            if prev >= 0:
                assigned[prev] = -1
                stack[top] = prev
                top += 1
        if eps <= eps_final:
            break
        eps = max(eps / factor, eps_final)
    return assigned, price, eps, bids, phases


@dataclass(frozen=True)
class AuctionResult:
    """Outcome of :func:`auction_assignment`.

    Attributes
    ----------
    col4row : (n,) int array
        Column of each row.
    prices : (m,) float array
        Final column prices (in the units of the cost).
    eps : float
        Final epsilon (cost units).
    bound : float
        Guaranteed optimality gap, ``n * eps`` (0 when ``exact``).
    exact : bool
        Integer costs, scaled so that the result is optimal.
    bids : int
    phases : int
    """

    col4row: np.ndarray
    prices: np.ndarray
    eps: float
    bound: float
    exact: bool
    bids: int
    phases: int


def auction_assignment(cost: np.ndarray, eps: float | None = None, factor: float = 5.0):
    """Auction on a validated ``(n, m)`` minimisation matrix (``n <= m``, +inf forbidden).

    Parameters
    ----------
    cost : (n, m) float array
    eps : float, optional
        Final epsilon in cost units. Default: exact for integer costs, otherwise
        ``1e-9 * range / n`` (so the gap bound is 1e-9 of the cost range).
    factor : float
        Epsilon reduction factor between scaling phases.

    Examples
    --------
    >>> auction_assignment(np.array([[4., 1, 3], [2, 0, 5], [3, 2, 2]])).col4row
    array([1, 0, 2])
    """
    n, m = cost.shape
    fin = np.isfinite(cost)
    vals = cost[fin]
    lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 0.0)
    rng_ = max(hi - lo, 0.0)
    integer = eps is None and vals.size > 0 and np.all(vals == np.round(vals)) and \
        (max(abs(lo), abs(hi)) + 1) * (m + 1) < 2.0 ** 50
    scale = float(m + 1) if integer else 1.0
    benefit = np.zeros((m, m))
    benefit[:n] = np.where(fin, -(cost - lo) * scale, -np.inf)
    r = rng_ * scale
    if integer:
        eps_final = 1.0
    elif eps is None:
        eps_final = max(1e-9 * rng_ / max(m, 1), 1e-300)
    else:
        eps_final = float(eps)
    eps0 = max(r / 5.0, eps_final)
    big = r + eps0 * m + 1.0
    col4row, prices, eps_used, bids, phases = _auction(benefit, eps0, eps_final, factor, big)
    eps_cost = eps_used / scale
    return AuctionResult(
        col4row=col4row[:n].copy(), prices=prices / scale, eps=float(eps_cost),
        bound=0.0 if integer else float(m * eps_cost), exact=bool(integer),
        bids=int(bids), phases=int(phases),
    )
