"""``linear_sum_assignment``: scipy's call form with several exact back ends.

Same behaviour as :func:`scipy.optimize.linear_sum_assignment`: any 2-D
numerical (or boolean) cost matrix, rectangular allowed, ``maximize``,
``+inf`` marks a forbidden pair (``-inf`` when maximising), NaN and the wrong
infinity raise ``"matrix contains invalid numeric entries"``, a matrix whose
forbidden pairs leave no full matching raises ``"cost matrix is infeasible"``,
``row_ind`` is sorted. Errors are :mod:`optform.errors` classes, which
subclass ``ValueError`` like scipy's.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment as _scipy_lsa

from .._validation import check_choice, describe
from ..errors import InfeasibleError, InvalidParameterError, NonFiniteError, ShapeMismatchError

__all__ = ["linear_sum_assignment", "METHODS", "AUTO_SPARSE_MIN"]

METHODS = ("lp", "lsa", "auction", "auto", "sparse")

#: ``method="auto"`` uses the certified sparse solver from this many rows on
#: (square-ish, dense finite matrices); below it scipy's dense solver is faster
#: (see benchmarks/bench_assignment.py).
AUTO_SPARSE_MIN = 512

_AUTO_SIZE = AUTO_SPARSE_MIN * AUTO_SPARSE_MIN
_MSG_INVALID = "matrix contains invalid numeric entries"
_MSG_INFEASIBLE = "cost matrix is infeasible"


def _translate(exc: ValueError) -> Exception:
    text = str(exc)
    if "invalid numeric" in text:
        return NonFiniteError(text)
    if "infeasible" in text:
        return InfeasibleError(text)
    if "2-D" in text:
        return ShapeMismatchError(text)
    return InvalidParameterError(text)


def _validated(cost, maximize: bool) -> np.ndarray:
    """Float64 minimisation matrix (negated when maximising), checked like scipy."""
    a = np.asarray(cost)
    if a.ndim != 2:
        raise ShapeMismatchError(
            f"cost has shape {a.shape}: expected a matrix (2-D array), got a {a.ndim}-D array"
        )
    if not (np.issubdtype(a.dtype, np.number) or a.dtype == np.bool_) or np.iscomplexobj(a):
        raise InvalidParameterError(
            f"cost={describe(cost)} is invalid: expected a matrix containing numerical "
            f"entries, got {a.dtype}"
        )
    a = a.astype(np.float64)
    if maximize:
        a = -a
    if np.isnan(a).any() or np.isneginf(a).any():
        raise NonFiniteError(
            f"cost {_MSG_INVALID} (NaN, or {'+' if maximize else '-'}inf"
            f"{' with maximize=True' if maximize else ''}): expected finite numbers or "
            f"{'-' if maximize else '+'}inf for forbidden pairs"
        )
    return a


def _check_feasible(a: np.ndarray) -> None:
    """Raise InfeasibleError unless the finite entries admit a full matching."""
    fin = np.isfinite(a)
    if fin.all():
        return
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import maximum_bipartite_matching

    n, m = a.shape
    need = min(n, m)
    if (fin.any(axis=1).sum() < need) or (fin.any(axis=0).sum() < need):
        raise InfeasibleError(f"{_MSG_INFEASIBLE}: forbidden (+inf) pairs leave no full matching")
    g = csr_array(fin.astype(np.int8)) if n <= m else csr_array(fin.T.astype(np.int8))
    match = maximum_bipartite_matching(g, perm_type="column")
    if np.count_nonzero(match >= 0) < need:
        raise InfeasibleError(f"{_MSG_INFEASIBLE}: forbidden (+inf) pairs leave no full matching")


def _scipy_dense(a):
    r, c = _scipy_lsa(a)
    return c  # rows are arange(n) when n <= m


def linear_sum_assignment(cost, maximize: bool = False, method: str = "lp", solver=None):
    """Solve the linear sum assignment problem (eqs 52-55 of [P]).

    Parameters
    ----------
    cost : (n, m) array_like
        Cost of assigning row (vehicle) i to column (slot) j. ``+inf`` marks a
        forbidden pair (``-inf`` when ``maximize``).
    maximize : bool
        Maximise the total instead.
    method : {"lp", "lsa", "auction", "auto", "sparse"}
        ``"lp"``: the paper's LP posed in cvxpy (cached per shape, DPP
        parameter cost), rounded on the support of Q so the result is always a
        permutation. ``"lsa"``: scipy's dense solver. ``"auction"``: Bertsekas'
        epsilon-scaling auction (exact for integer costs; within ``n * eps`` of
        the optimum otherwise, eps ~ 1e-9 of the cost range). ``"sparse"``:
        k-nearest candidate graph solved exactly and certified by a full
        reduced-cost check (falls back to ``"lsa"``). ``"auto"``: the fastest
        exact method for the size (scipy below :data:`AUTO_SPARSE_MIN` rows,
        ``"sparse"`` above).
    solver : {"HIGHS", "CLARABEL"}, optional
        cvxpy solver for ``method="lp"`` (default HIGHS).

    Returns
    -------
    row_ind, col_ind : ndarray of int
        Sorted row indices and the matching column indices; the optimal cost is
        ``cost[row_ind, col_ind].sum()``. Length ``min(n, m)``.

    Raises
    ------
    ShapeMismatchError
        ``cost`` is not 2-D.
    NonFiniteError
        NaN, or -inf (+inf when maximising): "matrix contains invalid numeric entries".
    InfeasibleError
        No full matching avoids the forbidden pairs: "cost matrix is infeasible".

    Examples
    --------
    >>> cost = np.array([[4, 1, 3], [2, 0, 5], [3, 2, 2]])
    >>> linear_sum_assignment(cost)
    (array([0, 1, 2]), array([1, 0, 2]))
    """
    if (method == "auto" or method == "lsa") and solver is None and (
            method == "lsa" or (cost.__class__ is np.ndarray and cost.size < _AUTO_SIZE)):
        # lean path (about 1 us over scipy at N = 8): scipy validates exactly as
        # documented, we only translate its errors to optform classes
        try:
            return _scipy_lsa(cost, maximize)  # positional: keyword parsing costs ~1 us
        except ValueError as exc:
            raise _translate(exc) from None
    check_choice("method", method, METHODS)
    if solver is not None and method != "lp":
        raise InvalidParameterError(
            f"solver={solver!r} is invalid: only method='lp' takes a solver")
    a = _validated(cost, bool(maximize))
    n, m = a.shape
    if n == 0 or m == 0:
        e = np.empty(0, dtype=np.intp)
        return e, e.copy()
    transposed = n > m
    if transposed:
        a = np.ascontiguousarray(a.T)
        n, m = m, n
    _check_feasible(a)
    if method == "lp":
        from ._lp import lp_assignment

        _, col4row = lp_assignment(a, solver)
    elif method == "auction":
        from ._auction import auction_assignment

        col4row = auction_assignment(a).col4row
    elif method == "lsa":  # pragma: no cover - handled above
        col4row = _scipy_dense(a)
    else:  # "sparse", or "auto" on a large matrix
        if method == "auto" and (n * 4 < m or n * m < _AUTO_SIZE):
            col4row = _scipy_dense(a)
        else:
            from ._sparse import solve_dense_sparse

            col4row = solve_dense_sparse(np.ascontiguousarray(a), fallback=_scipy_dense)[0]
    rows = np.arange(n, dtype=np.intp)
    col4row = np.asarray(col4row, dtype=np.intp)
    if transposed:
        order = np.argsort(col4row, kind="stable")
        return col4row[order], rows[order]
    return rows, col4row
