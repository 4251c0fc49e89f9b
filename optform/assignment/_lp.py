"""The paper's assignment LP (eqs 52-55) posed in cvxpy, built once per shape.

Variables are the entries ``Q_ij`` of the allowed (finite-cost) pairs, stored as
a vector ``x``. The cost is a ``cp.Parameter`` vector, so the problem is DPP
(``problem.is_dpp()``) and a re-solve with a new cost skips canonicalisation.
The equality / inequality constraint matrices are assembled directly as
``scipy.sparse`` matrices (one row per vehicle and per slot), not through
elementwise cvxpy expressions: a ``Parameter((N, N))`` inside
``sum(multiply(C, X))`` makes cvxpy compile arrays of size N^4.

The LP is totally unimodular, so its vertices are permutations. Interior-point
solvers (CLARABEL) return the centre of the optimal face on ties (``Q = 1/3``
on the 3-way tie of Fig. 14) and near-integer values otherwise. The result is
turned into a permutation by a matching *inside the support* of ``Q`` (the
pairs with ``Q_ij`` above a tolerance): by complementary slackness every such
pair is tight, so any full matching of the support is optimal (SPEC 6) when
the problem is square; among those we take the one
with the largest ``sum Q_ij``. For a rectangular problem that is not enough
(a slot whose dual is negative must stay covered, and a matching of the
support can leave it out: seen on an 8 x 9 integer instance, cost 3 against the
optimum 2), so there we take the cheapest full matching of the support, which
is optimal because the support contains an optimal vertex.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp

from ..errors import InfeasibleError, SolverError, UnknownNameError

__all__ = ["AssignmentLP", "lp_assignment", "LP_SOLVERS"]

_HIGHS_BANNER_SHOWN = False


def _quiet_highs_banner() -> None:
    """highspy prints a licence banner on stdout (C level) when the first ``Highs()``
    of a process is built, which would corrupt ``--json`` output. Build that first
    instance with file descriptor 1 sent to /dev/null; later ones print nothing."""
    global _HIGHS_BANNER_SHOWN
    if _HIGHS_BANNER_SHOWN:
        return
    _HIGHS_BANNER_SHOWN = True
    import ctypes
    import os
    import sys

    import highspy

    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no usable stdout: nothing to protect
        highspy.Highs()
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        highspy.Highs()
        ctypes.CDLL(None).fflush(None)  # the banner may sit in C's stdio buffer
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)

LP_SOLVERS = ("HIGHS", "CLARABEL")
_SUPPORT_TOL = 1e-6


class AssignmentLP:
    """The assignment LP for one shape (and one pattern of forbidden pairs).

    Parameters
    ----------
    n, m : int
        Rows (vehicles) and columns (slots), ``n <= m``. Every row is assigned
        once (eq 54); every column at most once (eq 53; ``== 1`` when square).
    mask : (n, m) bool array, optional
        Allowed pairs (finite cost). Default: all.
    solver : {"HIGHS", "CLARABEL"}
        cvxpy solver name.
    resolve : {"auto", "cvxpy", "highspy"}
        How re-solves (second call on) run. ``"cvxpy"``: ``problem.solve`` on
        the DPP problem (no re-canonicalisation, but cvxpy rebuilds the HiGHS
        model every call: measured 26% of a re-solve outside the solver at
        N = 64). ``"highspy"`` (HIGHS only): the same LP (same variable order
        and sparse matrices) kept loaded in a persistent ``highspy.Highs``
        object; a re-solve changes the costs and restarts from the previous
        optimal basis (3% outside the solver). ``"auto"``: highspy for HIGHS,
        cvxpy otherwise. The first solve always goes through cvxpy.

    Attributes
    ----------
    timings : dict
        Seconds of the last call: ``build`` (problem construction, once),
        ``compile`` (cvxpy canonicalisation or parameter update), ``solver``
        (inside the solver, from ``solver_stats``), ``round`` and ``total``.

    Examples
    --------
    >>> lp = AssignmentLP(3, 3)
    >>> lp.solve(np.array([[4., 1, 3], [2, 0, 5], [3, 2, 2]]))[1]
    array([1, 0, 2])
    """

    def __init__(self, n: int, m: int, mask=None, solver: str = "HIGHS", resolve: str = "auto"):
        import cvxpy as cp

        if solver not in LP_SOLVERS:
            raise UnknownNameError(
                f"solver={solver!r} is not known: expected one of "
                + ", ".join(repr(s) for s in LP_SOLVERS)
            )
        if resolve not in ("auto", "cvxpy", "highspy") or (resolve == "highspy"
                                                            and solver != "HIGHS"):
            raise UnknownNameError(
                f"resolve={resolve!r} is not known for solver={solver!r}: expected 'auto', "
                "'cvxpy' or (HIGHS only) 'highspy'"
            )
        self.resolve = "highspy" if resolve == "auto" and solver == "HIGHS" else (
            "cvxpy" if resolve == "auto" else resolve)
        if solver == "HIGHS":
            _quiet_highs_banner()
        self._highs = None
        t0 = time.perf_counter()
        self.n, self.m, self.solver = int(n), int(m), solver
        if mask is None:
            rows = np.repeat(np.arange(n), m)
            cols = np.tile(np.arange(m), n)
        else:
            rows, cols = np.nonzero(mask)
        self.rows, self.cols = rows, cols
        e = rows.size
        self.nvar = e
        ar = np.arange(e)
        a_row = sp.csr_array((np.ones(e), (rows, ar)), shape=(n, e))
        a_col = sp.csr_array((np.ones(e), (cols, ar)), shape=(m, e))
        self._a = (a_row, a_col)
        self.x = cp.Variable(e, nonneg=True)
        self.cost = cp.Parameter(e)
        cons = [a_row @ self.x == 1]
        cons.append(a_col @ self.x == 1 if n == m else a_col @ self.x <= 1)
        self.problem = cp.Problem(cp.Minimize(self.cost @ self.x), cons)
        if not self.problem.is_dpp():  # pragma: no cover - structural guarantee
            raise SolverError("the assignment LP is not DPP: re-solves would recompile")
        self.timings = {"build": time.perf_counter() - t0}
        self.solves = 0

    def solve(self, cost):
        """Solve for an ``(n, m)`` cost matrix (finite on the mask): ``(row_ind, col_ind)``."""
        t0 = time.perf_counter()
        c = np.asarray(cost, dtype=float)[self.rows, self.cols]
        if self.solves > 0 and self.resolve == "highspy":
            return self._solve_highspy(c, t0)
        self.cost.value = c
        kw = {}
        if self.solver == "HIGHS":
            kw["warm_start"] = False  # measured: cvxpy's warm start made HiGHS re-solves ~2x slower
        try:
            self.problem.solve(solver=self.solver, **kw)
        except Exception as exc:  # cvxpy.error.SolverError and friends
            raise SolverError(f"cvxpy solver {self.solver} failed: {exc}") from exc
        t1 = time.perf_counter()
        status = self.problem.status
        if status in ("infeasible", "infeasible_inaccurate"):
            raise InfeasibleError("cost matrix is infeasible")
        if status not in ("optimal", "optimal_inaccurate") or self.x.value is None:
            raise SolverError(f"cvxpy solver {self.solver} returned status {status!r}")
        q = np.asarray(self.x.value, dtype=float)
        col4row = _round_on_support(self.n, self.m, self.rows, self.cols, q, c)
        t2 = time.perf_counter()
        stats = self.problem.solver_stats
        inner = stats.solve_time if stats is not None and stats.solve_time is not None else np.nan
        self.last_q = q
        self.last_objective = float(self.problem.value)
        self.timings.update(
            total=t2 - t0, solver=float(inner), round=t2 - t1,
            compile=(t1 - t0) - (float(inner) if np.isfinite(inner) else 0.0),
        )
        self.solves += 1
        return np.arange(self.n), col4row

    def _solve_highspy(self, c, t0):
        import highspy

        h = self._highs
        if h is None:
            h = highspy.Highs()
            h.setOptionValue("output_flag", False)
            lp = highspy.HighsLp()
            e = self.nvar
            a = sp.vstack([self._a[0], self._a[1]]).tocsc()
            lp.num_col_ = e
            lp.num_row_ = self.n + self.m
            lp.col_cost_ = c
            lp.col_lower_ = np.zeros(e)
            lp.col_upper_ = np.full(e, highspy.kHighsInf)
            lp.row_lower_ = np.concatenate([np.ones(self.n),
                                            np.ones(self.m) if self.n == self.m
                                            else np.full(self.m, -highspy.kHighsInf)])
            lp.row_upper_ = np.ones(self.n + self.m)
            lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
            lp.a_matrix_.start_ = a.indptr
            lp.a_matrix_.index_ = a.indices
            lp.a_matrix_.value_ = a.data
            h.passModel(lp)
            self._highs = h
            self._idx = np.arange(e, dtype=np.int32)
        else:
            h.changeColsCost(self.nvar, self._idx, c)
        t1 = time.perf_counter()
        h.run()
        t2 = time.perf_counter()
        status = h.getModelStatus()
        if status == highspy.HighsModelStatus.kInfeasible:
            raise InfeasibleError("cost matrix is infeasible")
        if status != highspy.HighsModelStatus.kOptimal:
            raise SolverError(f"HiGHS returned status {h.modelStatusToString(status)!r}")
        q = np.asarray(h.getSolution().col_value, dtype=float)
        col4row = _round_on_support(self.n, self.m, self.rows, self.cols, q, c)
        t3 = time.perf_counter()
        self.last_q = q
        self.last_objective = float(h.getInfo().objective_function_value)
        self.timings.update(total=t3 - t0, solver=t2 - t1, round=t3 - t2, compile=t1 - t0)
        self.solves += 1
        return np.arange(self.n), col4row

    def q_matrix(self) -> np.ndarray:
        """The last LP solution as a dense ``(n, m)`` matrix Q (before rounding)."""
        out = np.zeros((self.n, self.m))
        out[self.rows, self.cols] = self.last_q
        return out


def _round_on_support(n, m, rows, cols, q, c):
    """A full matching inside ``support(Q)``: max ``sum Q`` if square, min cost otherwise."""
    from scipy.sparse.csgraph import min_weight_full_bipartite_matching

    # fast path: a vertex (simplex) rounds row-wise to a permutation
    big = q > 0.5
    if np.count_nonzero(big) == n:
        rb, cb = rows[big], cols[big]
        if np.unique(rb).size == n and np.unique(cb).size == n:
            out = np.empty(n, np.int64)
            out[rb] = cb
            return out
    tol = _SUPPORT_TOL
    while tol > 1e-12:
        keep = q > tol
        if n == m:
            # weights 2 - Q are in (1, 2]: positive (no explicit zeros), smaller = more mass
            wv = 2.0 - q[keep]
        else:
            ck = c[keep]
            wv = ck - ck.min() + 1.0
        w = sp.csr_array((wv, (rows[keep], cols[keep])), shape=(n, m))
        try:
            r, c = min_weight_full_bipartite_matching(w)
        except ValueError:
            tol *= 1e-2  # support too thin at this tolerance: widen it
            continue
        out = np.empty(n, np.int64)
        out[r] = c
        return out
    raise SolverError("the LP solution has no full matching in its support")


_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE = 8


def lp_assignment(cost: np.ndarray, solver: str | None = None):
    """Solve a validated ``(n, m)`` (n <= m) minimisation with the cached LP."""
    solver = "HIGHS" if solver is None else solver
    if solver not in LP_SOLVERS:
        raise UnknownNameError(
            f"solver={solver!r} is not known: expected one of "
            + ", ".join(repr(s) for s in LP_SOLVERS)
        )
    n, m = cost.shape
    finite = np.isfinite(cost)
    if finite.all():
        key = (n, m, solver, None)
        mask = None
    else:
        mask = finite
        key = (n, m, solver, np.packbits(finite).tobytes())
    lp = _CACHE.get(key)
    if lp is None:
        lp = AssignmentLP(n, m, mask=mask, solver=solver)
        _CACHE[key] = lp
        if len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return lp.solve(cost)
