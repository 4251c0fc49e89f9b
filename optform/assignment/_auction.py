"""Bertsekas' auction algorithm with epsilon scaling (forward, Gauss-Seidel), made exact.

Rows (vehicles) bid for columns (slots): a bid for the column minimising
``b_ij + p_j`` raises its price by ``second - best + eps``. At the end of a
phase every row is within ``eps`` of its best column (eps-complementary
slackness), so the total is within ``n * eps`` of the optimum (Bertsekas, "The
auction algorithm", 1988). The auction runs on the normalised costs ``b`` of
:mod:`._normalize` (materialised once), so ``eps`` is relative to the cost
scale. A rectangular problem gets ``m - n`` implicit dummy rows of
cost 0 (no padded matrix is built).

:func:`exact_auction` turns the eps-optimal answer into an exact one: the
prices give dual-feasible potentials (``v = -p``, ``u_i = min_j b_ij - v_j``),
the pairs that are not tight are released, and the exact shortest augmenting
path solver (:mod:`._dense`) re-assigns them; the result is certified
(:mod:`._certify`). On near-degenerate costs (rank one, separated clusters)
this is much faster than shortest paths alone, because the auction's prices
are nearly optimal duals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import njit
from .._results import ArraySpec, ResultRecord, frozen
from ._normalize import ensure_row, normalise

__all__ = ["AuctionResult", "auction_assignment", "exact_auction", "dense_auction"]

_INF = np.inf


@njit(cache=True)
def dense_auction(b, filled, src, price, eps0, eps_final, factor, max_bids):
    """eps-scaling forward auction on the normalised costs; prices updated in place.

    ``b`` is the ``(n, m)`` normalised matrix, ``n <= m``; rows ``n..m-1`` are
    dummies of cost 0.
    Returns ``(col4row (m,), ok, bids, phases, eps)``; ``ok`` is False when the
    bid budget ran out (then ``col4row`` is partial).
    """
    n, m = b.shape
    owner = np.full(m, -1, np.int64)
    col = np.full(m, -1, np.int64)
    stack = np.empty(m, np.int64)
    eps = eps0
    bids = 0
    phases = 0
    while True:
        phases += 1
        owner[:] = -1
        col[:] = -1
        top = m
        for t in range(m):
            stack[t] = m - 1 - t
        while top > 0:
            top -= 1
            i = stack[top]
            best = _INF
            second = _INF
            bj = -1
            if i < n:
                ensure_row(b, filled, src, i)
                for j in range(m):
                    val = b[i, j] + price[j]
                    if val < second:
                        if val < best:
                            second = best
                            best = val
                            bj = j
                        else:
                            second = val
            else:
                for j in range(m):
                    val = price[j]
                    if val < second:
                        if val < best:
                            second = best
                            best = val
                            bj = j
                        else:
                            second = val
            if bj < 0:
                return col, False, bids, phases, eps
            if second == _INF:
                second = best + eps0 * 4.0
            price[bj] += second - best + eps
            bids += 1
            if bids > max_bids:
                col[i] = -1
                return col, False, bids, phases, eps
            prev = owner[bj]
            owner[bj] = i
            col[i] = bj
            if prev >= 0:
                col[prev] = -1
                stack[top] = prev
                top += 1
        if eps <= eps_final:
            break
        eps = max(eps / factor, eps_final)
    return col, True, bids, phases, eps


def _eps_for(prob, eps):
    """Final epsilon in normalised units and whether that makes the auction exact."""
    n, m = prob.shape
    if eps is not None:
        return float(eps) * prob.sigma, False
    a = prob.a
    integer = prob.sp in (1.0, -1.0) and np.isfinite(prob.u0).all() and \
        bool(np.all(prob.u0 == np.round(prob.u0))) and _integral(a)
    if integer:
        # integer costs: b is a multiple of sigma, and eps < sigma / n gives exactness
        return prob.sigma / (m + 1), True
    return 1e-9 * prob.bmax / max(m, 1), False


def _integral(a) -> bool:
    fin = a[np.isfinite(a)]
    return bool(fin.size == 0 or (np.all(fin == np.round(fin)) and np.abs(fin).max() < 2.0 ** 50))


@dataclass(frozen=True)
class AuctionResult(ResultRecord):
    """Outcome of :func:`auction_assignment`.

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``: the final prices, ``save``/``load``; ``to_pandas``: one row per column).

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
        Integer costs, run to ``eps < 1 / n`` so that the result is optimal.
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

    ARRAYS = {"col4row": ArraySpec("int64", ("n",)), "prices": ArraySpec("float64", ("m",))}
    _TYPES = {"eps": float, "bound": float, "exact": bool, "bids": int, "phases": int}

    def __post_init__(self):
        object.__setattr__(self, "col4row", frozen(np.asarray(self.col4row, np.int64)))
        object.__setattr__(self, "prices", frozen(np.asarray(self.prices, np.float64)))

    # -- result protocol --------------------------------------------------------------
    def _record(self) -> dict:
        return {"col4row": self.col4row, "prices": self.prices,
                **{k: getattr(self, k) for k in self._TYPES}}

    @classmethod
    def _from_record(cls, record: dict, reader) -> AuctionResult:
        """Rebuild, checking the assignment and ``bound`` (0 when exact, else
        ``n eps``)."""
        from ._records import check_matching

        vals = {k: reader.field(record, k, t) for k, t in cls._TYPES.items()}
        cols = record["col4row"]
        check_matching(reader, "col4row", cols, record["prices"].size)
        want = 0.0 if vals["exact"] else cols.size * vals["eps"]
        if not np.isclose(vals["bound"], want, rtol=1e-12, atol=0.0):
            raise reader.error(f"bound = {vals['bound']!r} but n eps = {want!r}"
                               + (" (exact: 0)" if vals["exact"] else "")
                               + ": the numbers were edited")
        return cls(col4row=cols, prices=record["prices"], **vals)

    def summary(self) -> dict:
        """Size, epsilon, the gap bound, bids and phases."""
        return {"rows": int(self.col4row.size), "columns": int(self.prices.size),
                "eps": self.eps, "bound": self.bound, "exact": self.exact,
                "bids": self.bids, "phases": self.phases}

    def _rows(self):
        """One row per column: its price and the row that holds it (-1: none)."""
        owner = np.full(self.prices.size, -1, np.int64)
        owner[self.col4row] = np.arange(self.col4row.size)
        return {"column": np.arange(self.prices.size), "price": self.prices, "row": owner}

    def plot(self, ax=None, **kwargs):
        """The final price of every column (cost units), assigned columns in colour;
        returns the axes."""
        from .._results import axes_for

        ax = axes_for(ax)
        x = np.arange(1, self.prices.size + 1)
        held = np.zeros(self.prices.size, bool)
        held[self.col4row] = True
        ax.plot(x[held], self.prices[held], "o", ms=3, label="assigned column", **kwargs)
        if (~held).any():
            ax.plot(x[~held], self.prices[~held], "x", ms=3, color="0.5",
                    label="unassigned column")
        ax.set_xlabel("column (slot, 1..M)")
        ax.set_ylabel("final price (cost units)")
        ax.set_title(f"auction: {self.bids} bids in {self.phases} phases, gap <= "
                     f"{self.bound:.3g}" + (" (exact)" if self.exact else ""), fontsize=9)
        ax.legend(fontsize=7, loc="best")
        return ax


def auction_assignment(cost, eps: float | None = None, factor: float = 5.0) -> AuctionResult:
    """The plain eps-scaling auction on a ``(n, m)`` minimisation matrix (``n <= m``).

    Parameters
    ----------
    cost : (n, m) array
        ``+inf`` marks a forbidden pair.
    eps : float, optional
        Final epsilon in cost units. Default: exact for integer costs, otherwise
        ``1e-9 * scale / m`` (so the gap bound is 1e-9 of the reduced cost scale).
    factor : float
        Epsilon reduction factor between scaling phases.

    Examples
    --------
    >>> auction_assignment(np.array([[4., 1, 3], [2, 0, 5], [3, 2, 2]])).col4row
    array([1, 0, 2])
    """
    prob = normalise(cost)
    n, m = prob.shape
    eps_b, exact = _eps_for(prob, eps)
    price = np.zeros(m)
    bmax = max(prob.bmax, 1e-300)
    col, ok, bids, phases, eps_used = dense_auction(
        *prob.lazy(), price, max(bmax / factor, eps_b), eps_b, factor, 1 << 62)
    prices = price / prob.sigma - prob.v0
    eps_cost = eps_used / prob.sigma
    return AuctionResult(
        col4row=col[:n].copy(), prices=prices, eps=float(eps_cost),
        bound=0.0 if exact else float(n * eps_cost), exact=bool(exact),
        bids=int(bids), phases=int(phases))


def exact_auction(prob, factor: float = 6.0, eps_rel: float = 1e-7, max_bids=None):
    """Exact assignment of a Normalised problem: auction prices, then exact repair.

    The auction runs down to ``eps = eps_rel * bmax``; its prices are the column
    duals of :func:`._dense.repair`, which keeps the tight pairs and re-assigns
    the others by exact shortest augmenting paths. Returns
    ``(col4row, u, v, info)`` (padded with the dummy rows when rectangular);
    ``info`` has ``bids``, ``released`` (real rows re-assigned) and
    ``auction_ok`` (False: the bid budget ran out, the exact phase started
    from the prices reached).
    """
    from ._dense import repair

    n, m = prob.shape
    price = np.zeros(m)
    bmax = max(prob.bmax, 1e-300)
    budget = 200 * m if max_bids is None else int(max_bids)
    col, ok, bids, _, _ = dense_auction(*prob.lazy(), price, bmax / 4.0, bmax * eps_rel,
                                        factor, budget)
    col4row, u, v, released = repair(prob, col if n < m else col[:n], -price)
    return col4row, u, v, {"bids": int(bids), "released": released, "auction_ok": bool(ok)}
