"""The paper's assignment LP (eqs 52-55) posed in cvxpy, built once per shape and thread.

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
pair is tight, so any full matching of the support is optimal (docs/corrections.md, C17) when
the problem is square; among those we take the one
with the largest ``sum Q_ij``. For a rectangular problem that is not enough
(a slot whose dual is negative must stay covered, and a matching of the
support can leave it out: seen on an 8 x 9 integer instance, cost 3 against the
optimum 2), so there we take the cheapest full matching of the support, which
is optimal because the support contains an optimal vertex.

Scale and exactness
-------------------
The LP is posed on the normalised costs of :mod:`._normalize` (row and column
minima subtracted, scaled so the largest is in [1/2, 1)): HiGHS' and
CLARABEL's tolerances are absolute (1e-7 by default), so costs of 1e-9 were
all "zero" to them and costs of 1e18 overflowed their scaling; normalised, the
same LP is well posed at every scale. The rounded permutation is then
certified with the LP's own duals (:mod:`._certify`): column duals ``v``
from the solver, ``u_i = min_j b_ij - v_j`` (dual feasible by construction),
pairs that are not tight are released and re-assigned by exact shortest
augmenting paths from those duals (:mod:`._dense`), which leaves an optimal
LP answer untouched and repairs one that the solver's tolerances left
slightly off ("polished"). If the solver fails outright (a status other than
optimal), the exact dense solver answers and the result says so.

Threads
-------
Cached problems are per thread (a cvxpy ``Problem`` and a highspy model hold
mutable state: two threads sharing one crashed or returned 'Not Set'), and
every HiGHS run holds one module lock: HiGHS' task scheduler is process-wide,
and measured here two unlocked concurrent runs were no faster than locked ones
(2 cores, benchmarks/bench_assignment.py, ``lp threads`` rows).

Re-solves
---------
A re-solve changes the costs of the kept model and solves from scratch
(``clearSolver``): the previous optimal basis is a poor start for a new cost
on this degenerate LP (measured 5-8x slower than a fresh solve at N = 256-512),
while keeping the model saves building and passing it.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp

from ..errors import InfeasibleError, SolverError, UnknownNameError

__all__ = ["AssignmentLP", "lp_assignment", "LP_SOLVERS", "HIGHS_LOCK"]

_HIGHS_BANNER_SHOWN = False
_BANNER_LOCK = threading.Lock()
#: Held around every HiGHS run (cvxpy's or the persistent highspy model's).
HIGHS_LOCK = threading.RLock()


def _quiet_highs_banner() -> None:
    """highspy prints a licence banner on stdout (C level) when the first ``Highs()``
    of a process is built, which would corrupt ``--json`` output. Build that first
    instance with file descriptor 1 sent to /dev/null; later ones print nothing."""
    global _HIGHS_BANNER_SHOWN
    with _BANNER_LOCK:
        if _HIGHS_BANNER_SHOWN:
            return
        _HIGHS_BANNER_SHOWN = True
        _banner_to_devnull()


def _banner_to_devnull() -> None:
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


def _check_solver(solver):
    if solver not in LP_SOLVERS:
        raise UnknownNameError(
            f"solver={solver!r} is not known: expected one of "
            + ", ".join(repr(s) for s in LP_SOLVERS)
        )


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
    ties : {"vertex", "diagonal"}
        Which optimal assignment a tie gives: the vertex the solver ends on
        (default: the paper's LP, which [P] Fig. 14's study shows), or the one
        that keeps the diagonal where it is optimal (scipy's answer on a
        constant matrix; what :func:`linear_sum_assignment` with
        ``method="lp"`` uses). Either is optimal, proved by the same duals.
    resolve : {"auto", "cvxpy", "highspy"}
        How re-solves (second call on) run. ``"cvxpy"``: ``problem.solve`` on
        the DPP problem (no re-canonicalisation, but cvxpy rebuilds the HiGHS
        model every call). ``"highspy"`` (HIGHS only): the same LP (same
        variable order and sparse matrices) kept loaded in a persistent
        ``highspy.Highs`` object; a re-solve changes the costs and solves from
        scratch (the previous basis is discarded: it made re-solves 5-8x
        slower). ``"auto"``: highspy for HIGHS, cvxpy otherwise. The first
        solve always goes through cvxpy.

    Attributes
    ----------
    timings : dict
        Seconds of the last call: ``build`` (problem construction, once),
        ``compile`` (cvxpy canonicalisation or parameter update), ``solver``
        (inside the solver), ``round`` (support rounding and certificate) and ``total``.
    last_q : (E,) array
        The last LP solution ``Q`` on the allowed pairs (before rounding).
    last_certificate : dict
        ``gap_bound`` and ``tolerance`` (cost units), ``certified``,
        ``verification``, ``polished`` (the exact phase changed the rounded
        answer, or chose the diagonal's matching among the optimal ones),
        ``released`` (rows it re-assigned).
    last_duals : (u, v)
        The certified duals of the last solve (normalised units; ``u`` padded
        with dummy rows when rectangular).

    Notes
    -----
    One instance is safe to share between threads (a lock serialises its
    solves); :func:`linear_sum_assignment` keeps one cache per thread.

    Examples
    --------
    >>> lp = AssignmentLP(3, 3)
    >>> lp.solve(np.array([[4., 1, 3], [2, 0, 5], [3, 2, 2]]))[1]
    array([1, 0, 2])
    """

    def __init__(self, n: int, m: int, mask=None, solver: str = "HIGHS", resolve: str = "auto",
                 ties: str = "vertex"):
        import cvxpy as cp

        _check_solver(solver)
        if resolve not in ("auto", "cvxpy", "highspy") or (resolve == "highspy"
                                                            and solver != "HIGHS"):
            raise UnknownNameError(
                f"resolve={resolve!r} is not known for solver={solver!r}: expected 'auto', "
                "'cvxpy' or (HIGHS only) 'highspy'"
            )
        self.resolve = "highspy" if resolve == "auto" and solver == "HIGHS" else (
            "cvxpy" if resolve == "auto" else resolve)
        if ties not in ("vertex", "diagonal"):
            raise UnknownNameError(f"ties={ties!r} is not known: expected 'vertex' or 'diagonal'")
        self.ties = ties
        if solver == "HIGHS":
            _quiet_highs_banner()
        self._highs = None
        self._lock = threading.Lock()
        t0 = time.perf_counter()
        self.n, self.m, self.solver = int(n), int(m), solver
        if mask is None:
            rows = np.repeat(np.arange(n), m)
            cols = np.tile(np.arange(m), n)
            self.mask = None
        else:
            self.mask = np.asarray(mask, bool)
            rows, cols = np.nonzero(self.mask)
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
        self._cons = cons
        self.problem = cp.Problem(cp.Minimize(self.cost @ self.x), cons)
        if not self.problem.is_dpp():  # pragma: no cover - structural guarantee
            raise SolverError("the assignment LP is not DPP: re-solves would recompile")
        self.timings = {"build": time.perf_counter() - t0}
        self.solves = 0
        self.last_certificate: dict = {}

    # ------------------------------------------------------------------ public
    def solve(self, cost):
        """Solve for an ``(n, m)`` cost matrix (finite on the mask): ``(row_ind, col_ind)``.

        The costs are normalised first (:mod:`._normalize`); entries outside the
        mask are ignored.
        """
        from ._normalize import normalise

        a = np.asarray(cost, dtype=float)
        if a.shape != (self.n, self.m):
            from ..errors import ShapeMismatchError

            raise ShapeMismatchError(f"cost has shape {a.shape}: expected ({self.n}, {self.m})")
        if self.mask is not None:
            a = np.where(self.mask, a, np.inf)
        prob = normalise(a)
        col4row = self.solve_normalised(prob)[0]
        return np.arange(self.n), col4row[:self.n]

    def solve_normalised(self, prob):
        """Solve a Normalised problem of this shape: ``(col4row, certificate, polished)``
        (``col4row`` padded with dummy rows when rectangular; the duals are
        ``last_duals``).

        Raises SolverError when the solver does not return an optimal status
        (the caller, :func:`lp_assignment`, then answers exactly by other means).
        """
        with self._lock:
            return self._solve_locked(prob)

    def q_matrix(self) -> np.ndarray:
        """The last LP solution as a dense ``(n, m)`` matrix Q (before rounding)."""
        out = np.zeros((self.n, self.m))
        out[self.rows, self.cols] = self.last_q
        return out

    # ------------------------------------------------------------------ internals
    def _solve_locked(self, prob):
        t0 = time.perf_counter()
        c = ((prob.sp * prob.a[self.rows, self.cols] - prob.u0[self.rows]) - prob.v0[self.cols]) \
            * prob.sigma
        if self.solves > 0 and self.resolve == "highspy":
            q, vdual, inner, t1 = self._run_highspy(c)
        else:
            q, vdual, inner, t1 = self._run_cvxpy(c)
        t2 = time.perf_counter()
        col4row = _round_on_support(self.n, self.m, self.rows, self.cols, q, c)
        full, u, v, cert, polished, released = _certify_and_polish(prob, col4row, vdual,
                                                                   self.ties == "diagonal")
        t3 = time.perf_counter()
        self.last_q = q
        self.last_objective = float(c @ q)
        self.last_duals = (u, v)
        self.last_certificate = {"gap_bound": cert.bound, "tolerance": cert.tolerance,
                                 "certified": cert.ok, "verification": cert.verification,
                                 "polished": polished, "released": released}
        self.timings.update(total=t3 - t0, solver=float(inner), round=t3 - t2,
                            compile=(t1 - t0) + max((t2 - t1) - float(inner), 0.0)
                            if np.isfinite(inner) else t1 - t0)
        self.solves += 1
        return full, cert, polished

    def _run_cvxpy(self, c):
        self.cost.value = c
        kw = {}
        if self.solver == "HIGHS":
            kw["warm_start"] = False  # measured: cvxpy's warm start made HiGHS re-solves ~2x slower
        t1 = time.perf_counter()
        try:
            if self.solver == "HIGHS":
                with HIGHS_LOCK:
                    self.problem.solve(solver=self.solver, **kw)
            else:
                self.problem.solve(solver=self.solver, **kw)
        except Exception as exc:  # cvxpy.error.SolverError and friends
            raise SolverError(f"cvxpy solver {self.solver} failed: {exc}") from exc
        status = self.problem.status
        if status in ("infeasible", "infeasible_inaccurate"):
            raise InfeasibleError("cost matrix is infeasible")
        if status not in ("optimal", "optimal_inaccurate") or self.x.value is None:
            raise SolverError(f"cvxpy solver {self.solver} returned status {status!r}")
        stats = self.problem.solver_stats
        inner = stats.solve_time if stats is not None and stats.solve_time is not None else np.nan
        # cvxpy's duals enter the Lagrangian with a plus sign: reduced cost c + y_i + z_j
        z = self._cons[1].dual_value
        vdual = None if z is None else -np.asarray(z, dtype=float).reshape(self.m)
        return np.asarray(self.x.value, dtype=float), vdual, inner, t1

    def _run_highspy(self, c):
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
            self._idx = np.arange(self.nvar, dtype=np.int32)
        else:
            h.changeColsCost(self.nvar, self._idx, c)
            h.clearSolver()  # a fresh solve: the previous basis slows this LP down
        t1 = time.perf_counter()
        with HIGHS_LOCK:
            h.run()
        inner = time.perf_counter() - t1
        status = h.getModelStatus()
        if status == highspy.HighsModelStatus.kInfeasible:
            raise InfeasibleError("cost matrix is infeasible")
        if status != highspy.HighsModelStatus.kOptimal:
            raise SolverError(f"HiGHS returned status {h.modelStatusToString(status)!r}")
        sol = h.getSolution()
        q = np.asarray(sol.col_value, dtype=float)
        # HiGHS: reduced cost c_e - sum of the row duals of the e's two rows
        vdual = np.asarray(sol.row_dual, dtype=float)[self.n:] if sol.dual_valid else None
        return q, vdual, inner, t1


def _certify_and_polish(prob, col4row, vdual, diagonal: bool = False):
    """Certify the rounded LP answer with the LP's column duals; repair what is not tight.

    ``v`` = the solver's column duals, ``u_i = min_j b_ij - v_j``: dual feasible
    for any ``v``. Pairs of ``col4row`` with a positive reduced cost are
    released and re-assigned by exact shortest augmenting paths
    (:func:`._dense.repair`, padded with dummy rows when rectangular); then,
    with ``diagonal``, among the assignments those duals prove optimal (every
    full matching of the tight pairs), the one that keeps the diagonal where it
    can (:func:`_prefer_diagonal`); the result is certified over all pairs.
    Returns ``(col4row (padded), u, v, certificate, polished, released)``.
    """
    from ._certify import certify
    from ._dense import repair

    n, m = prob.shape
    v = np.zeros(m) if vdual is None else np.asarray(vdual, float)
    full, u, v, released = repair(prob, col4row, v)
    cert = certify(prob, full, u, v)
    if diagonal and cert.ok and n == m:
        tied = _prefer_diagonal(prob, full, u, v)
        if tied is not None:
            c2 = certify(prob, tied, u, v)
            if c2.ok:
                full, cert = tied, c2
    new = full[:n]
    polished = bool((new != col4row).any())
    return full, u, v, cert, polished, released


def _prefer_diagonal(prob, col4row, u, v):
    """Among the full matchings of the pairs that are tight for ``(u, v)`` (all optimal by
    complementary slackness when ``col4row`` is certified), the one that first takes every
    tight diagonal pair, then completes by a maximum matching of the tight pairs: scipy's
    vertex where the optimum is a tie (``test_constant_cost_matrix``). None when that
    matching is not full (then the LP's own vertex stays)."""
    from ._bottleneck import hopcroft_karp
    from ._sparse import _csr

    n, m = prob.shape
    b = prob.b()
    r = b - u[:n, None] - v[None, :]
    tight = np.abs(r) <= 2.0 ** -48 * max(prob.bmax, 1e-300)
    tight[np.arange(n), col4row[:n]] = True
    diag = np.flatnonzero(np.diagonal(tight))
    c4r = np.full(n, -1, np.int64)
    r4c = np.full(m, -1, np.int64)
    c4r[diag] = diag
    r4c[diag] = diag
    ri, cj = np.nonzero(tight)
    keys, _, cols, indptr = _csr(ri * m + cj, m, n)
    size = hopcroft_karp(n, m, indptr, cols, c4r, r4c)
    if size < n:
        return None
    return c4r


def _round_on_support(n, m, rows, cols, q, c):
    """A full matching inside ``support(Q)``: max ``sum Q`` if square, min cost otherwise.

    Solved by the exact sparse shortest augmenting path solver (:mod:`._sparse`)
    on the support graph (scipy's ``min_weight_full_bipartite_matching`` was
    seen to run for minutes on feasible 64 x 64 graphs). The support is widened
    (smaller threshold) until it holds a full matching.
    """
    from ._sparse import _row_reduce, sap_sparse

    # fast path: a vertex (simplex) rounds row-wise to a permutation
    big = q > 0.5
    if np.count_nonzero(big) == n:
        rb, cb = rows[big], cols[big]
        if np.unique(rb).size == n and np.unique(cb).size == n:
            out = np.empty(n, np.int64)
            out[rb] = cb
            return out
    tol = _SUPPORT_TOL
    order = np.lexsort((cols, rows))  # CSR order (rows, then columns)
    while True:
        keep = order[q[order] > tol] if tol > 0 else order
        r_k, c_k = rows[keep], cols[keep]
        w = (2.0 - q[keep]) if n == m else c[keep] - c[keep].min() + 1.0
        indptr = np.zeros(n + 1, np.int64)
        np.add.at(indptr, r_k + 1, 1)
        indptr = np.cumsum(indptr)
        u = np.zeros(n)
        v = np.zeros(m)
        col4row = np.full(n, -1, np.int64)
        row4col = np.full(m, -1, np.int64)
        _row_reduce(n, indptr, c_k.astype(np.int64), w, u, v, col4row, row4col)
        stuck = np.zeros(n, np.bool_)
        fail = sap_sparse(n, m, indptr, c_k.astype(np.int64), w, u, v, col4row, row4col, stuck)
        if fail == 0:
            return col4row
        if tol == 0:  # pragma: no cover - the full mask was checked feasible
            raise SolverError("the LP solution has no full matching in its support")
        tol = tol * 1e-3 if tol > 1e-12 else 0.0


_LOCAL = threading.local()
_CACHE_SIZE = 8


def _cache() -> OrderedDict:
    c = getattr(_LOCAL, "cache", None)
    if c is None:
        c = _LOCAL.cache = OrderedDict()
    return c


def lp_assignment(prob, solver: str | None = None, stats: dict | None = None):
    """Solve a Normalised problem with this thread's cached LP: an :class:`._lsap.Answer`.

    When the LP solver does not return an optimal status (never seen on
    normalised costs, but a solver is not ours to promise), the exact dense
    solver answers, ``stats["lp_failed"]`` holds the solver's message and the
    answer says so (``fallback``).
    """
    from ._lsap import Answer

    stats = {} if stats is None else stats
    solver = "HIGHS" if solver is None else solver
    _check_solver(solver)
    n, m = prob.shape
    if prob.has_inf:
        mask = np.isfinite(prob.a)
        key = (n, m, solver, np.packbits(mask).tobytes())
    else:
        mask = None
        key = (n, m, solver, None)
    cache = _cache()
    lp = cache.get(key)
    if lp is None:
        lp = AssignmentLP(n, m, mask=mask, solver=solver, ties="diagonal")
        cache[key] = lp
        if len(cache) > _CACHE_SIZE:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
    try:
        col4row, cert, polished = lp.solve_normalised(prob)
    except SolverError as exc:
        from ._sparse import exact_dense

        cache.pop(key, None)  # a model in an unknown state is not reused
        col4row, u, v = exact_dense(prob)
        stats["lp_failed"] = str(exc)
        return Answer(col4row, "dense", u, v, True, f"LP solver failed: {exc}")
    stats.update(lp.timings)
    stats.update(lp.last_certificate)
    u, v = lp.last_duals
    return Answer(col4row, "lp", u, v, False,
                  "LP answer polished by exact augmenting paths" if polished else "", cert)
