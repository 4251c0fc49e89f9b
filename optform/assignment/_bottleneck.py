"""Bottleneck assignment: minimise the longest trip, then the total among those.

Threshold search: the smallest cost value ``t`` such that the pairs with
``c_ij <= t`` still admit a full matching (Hopcroft-Karp,
``scipy.sparse.csgraph.maximum_bipartite_matching``), found by bisection over
the sorted distinct costs. Among the matchings whose longest trip is ``t`` the
cheapest in total is returned (lexicographic bottleneck / sum), so the answer
is well defined when many matchings share the bottleneck.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment as _scipy_lsa
from scipy.sparse import csr_array
from scipy.sparse.csgraph import maximum_bipartite_matching

from ..errors import InfeasibleError

__all__ = ["bottleneck_assignment"]


def _has_full_matching(mask: np.ndarray) -> bool:
    n = mask.shape[0]
    if (mask.any(axis=1).sum() < n):
        return False
    match = maximum_bipartite_matching(csr_array(mask.astype(np.int8)), perm_type="column")
    return bool(np.count_nonzero(match >= 0) == n)


def bottleneck_assignment(cost: np.ndarray, tiebreak=None):
    """Bottleneck assignment of a validated ``(n, m)`` matrix (n <= m, +inf forbidden).

    Parameters
    ----------
    cost : (n, m) float array
        Trip costs whose maximum is minimised.
    tiebreak : (n, m) float array, optional
        Total minimised among the bottleneck-optimal matchings (default ``cost``).

    Returns
    -------
    col4row : (n,) int array
    threshold : float
        The optimal bottleneck value ``max_i cost[i, col4row[i]]``.

    Examples
    --------
    >>> c = np.array([[1., 10], [2, 3]])
    >>> bottleneck_assignment(c)   # sum-optimal would be (0,0),(1,1): longest 3 (same here)
    (array([0, 1]), 3.0)
    """
    n, m = cost.shape
    vals = np.unique(cost[np.isfinite(cost)])
    if n == 0:
        return np.empty(0, np.int64), 0.0
    # lower bound: every row needs its cheapest pair, every threshold below is infeasible
    lo_val = np.max(np.min(cost, axis=1))
    lo = int(np.searchsorted(vals, lo_val))
    hi = vals.size - 1
    if hi < lo or not _has_full_matching(cost <= vals[hi]):
        raise InfeasibleError("cost matrix is infeasible")
    while lo < hi:
        mid = (lo + hi) // 2
        if _has_full_matching(cost <= vals[mid]):
            hi = mid
        else:
            lo = mid + 1
    t = float(vals[lo])
    tb = cost if tiebreak is None else tiebreak
    restricted = np.where(cost <= t, tb, np.inf)
    _, col4row = _scipy_lsa(restricted)
    return col4row.astype(np.int64), t
