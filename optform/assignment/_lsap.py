"""``linear_sum_assignment``: scipy's call form with several exact back ends.

Same behaviour as :func:`scipy.optimize.linear_sum_assignment`: any 2-D
numerical (or boolean) cost matrix, rectangular allowed, ``maximize``,
``+inf`` marks a forbidden pair (``-inf`` when maximising), NaN and the wrong
infinity raise ``"matrix contains invalid numeric entries"``, a matrix whose
forbidden pairs leave no full matching raises ``"cost matrix is infeasible"``,
entries that do not cast safely to float64 (strings, objects, complex,
datetime, timedelta, longdouble) raise TypeError ("Cannot cast array data"),
``row_ind`` is sorted. Errors are :mod:`optform.errors` classes, which
subclass ``ValueError`` / ``TypeError`` like scipy's.

Every method solves the normalised costs of :mod:`._normalize` (row and
column minima subtracted, scaled by a power of two), so the answer does not
depend on the units or on a common offset, and every method except ``"lsa"``
returns an assignment certified optimal by LP duality (:mod:`._certify`):
its total exceeds the optimum by at most ``1e-12`` of the reduced total plus
half an ulp of each entry it uses, a bound computed with every rounding
accounted for. Where a method's answer cannot be certified, an exact re-solve
answers and the result says so (:func:`solve_lsap`: ``fallback``, ``reason``,
``verification``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .._limits import MEMORY_LIMIT
from .._registry import Registry
from .._results import ArraySpec, ResultRecord, frozen
from .._validation import check_bool
from ..errors import InvalidParameterError, SizeLimitError
from ._certify import Certificate, certify
from ._dense import (
    GROUP_MIN_FREE,
    GROUP_MIN_ROWS,
    NONLOCAL_GREEDY,
    repeated_minima,
    row_groups,
    small_solve,
)
from ._normalize import Normalised, as_cost_matrix, normalise
from ._sparse import exact_dense

__all__ = ["linear_sum_assignment", "solve_lsap", "LSAPResult", "METHODS", "AUTO_SPARSE_MIN",
           "AUTO_DENSE_MAX", "Answer", "MEMORY_LIMIT", "memory_estimate"]

#: ``method="auto"`` solves matrices with fewer than ``AUTO_DENSE_MAX**2`` entries with the
#: dense shortest augmenting path solver directly (measured crossover, benchmarks/bench_assignment.py).
AUTO_DENSE_MAX = 900
_F64 = np.dtype(np.float64)
_SMALL_MAX = AUTO_DENSE_MAX ** 2
#: Kept for compatibility: the size from which ``assign(method="auto")`` builds k-nearest
#: candidates from the points instead of a dense matrix.
AUTO_SPARSE_MIN = 512
#: Candidates per row and per column of the sparse method's first graph.
SPARSE_K = 16
#: ``auto``: when the greedy matching on the zeros of the reduced costs leaves at most
#: this share of the rows free (ties: integer or constant costs, lattices leave 1-3 %;
#: uniform and point costs 20-30 %), the dense solver only augments those few rows (the
#: sparse method was 4.7x slower on integer ties 0..9 at N = 1024).
AUTO_TIES_FREE = 1 / 8
#: Pairs per row a candidate graph may grow to before the sparse method gives up
#: (``auto`` then takes the auction, ``sparse`` the exact dense solver).
EDGES_PER_ROW = {"auto": 128, "sparse": 512}
#: Extra memory (beyond the caller's matrix) one solve may allocate before it is refused
#: with :class:`~optform.errors.SizeLimitError` (override: ``allow_large=True``): the same
#: Bytes per LP variable (one per allowed pair) of ``method="lp"``: cvxpy's problem data,
#: HiGHS' model and solution (peak, measured with ru_maxrss at N = 150 and 300: 1160-1170).
LP_BYTES_PER_PAIR = 1200


class Answer(NamedTuple):
    """What an assignment method returns (the :data:`METHODS` contract).

    ``col4row`` has one column per row (``n``), or ``m`` entries when padded
    with dummy rows of cost 0 (then ``u`` has ``m`` too); ``u, v`` are dual
    potentials in normalised units (None: the method gives none, and its
    answer is returned uncertified); ``cert`` a certificate already computed
    (None: :func:`solve_lsap` computes it); ``fallback`` / ``reason``: the
    method's own fast path did not apply.
    """

    col4row: np.ndarray
    backend: str
    u: np.ndarray | None
    v: np.ndarray | None
    fallback: bool = False
    reason: str = ""
    cert: Certificate | None = None


@dataclass(frozen=True)
class LSAPResult(ResultRecord):
    """An assignment and how it was obtained (:func:`solve_lsap`).

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``: the assignment's pattern, ``save``/``load``; ``to_pandas``: one row per
    pair). :func:`linear_sum_assignment` returns ``(row_ind, col_ind)`` as scipy does.

    Attributes
    ----------
    row_ind, col_ind : (min(n, m),) int arrays
        As returned by :func:`linear_sum_assignment`.
    method : str
        Back end that produced the answer: ``"zeros"`` (a full matching on the
        zeros of the reduced costs: optimal at once), ``"dense"`` (shortest
        augmenting paths), ``"sparse"``, ``"auction"``, ``"lp"``, ``"lsa"``
        (scipy, on the reduced costs), ``"capped"`` (shortest paths on the
        costs capped above the optimum, :mod:`._exact`) or ``"rational"``
        (the Hungarian method in exact integer arithmetic).
    requested : str
        The ``method`` argument.
    certified : bool
        Checked optimal by LP duality over all pairs (every back end but ``"lsa"``).
    gap_bound : float
        Rigorous upper bound on ``total - optimum`` in the caller's cost units
        (NaN when not certified).
    fallback : bool
        The requested method's answer could not be certified (or its fast path
        did not apply) and an exact re-solve produced the answer; ``reason`` says why.
    reason : str
    scale : float
        Largest reduced cost (row/column minima subtracted), in cost units.
    stats : dict
        Back-end details (sparse rounds and edges, auction bids, LP timings, ...).
    tolerance : float
        What the certificate accepted: ``1e-12`` of the reduced total plus half an
        ulp of each entry used (cost units; NaN when not certified).
    verification : str
        How the certificate evaluated the reduced costs: ``"float64"`` (every
        rounding bounded), ``"compensated"`` (error-free transformations from
        the caller's entries), ``"exact"`` (exact row reductions and an
        assignment of exact zeros: gap 0), ``"rational"`` (the answer of the
        Hungarian method in exact integer arithmetic) or ``"none"``.
    """

    row_ind: np.ndarray
    col_ind: np.ndarray
    method: str
    requested: str
    certified: bool
    gap_bound: float
    fallback: bool = False
    reason: str = ""
    scale: float = 0.0
    stats: dict = field(default_factory=dict)
    tolerance: float = float("nan")
    verification: str = "none"

    ARRAYS = {"row_ind": ArraySpec("int64", ("K",)), "col_ind": ArraySpec("int64", ("K",))}
    _TYPES = {"method": str, "requested": str, "certified": bool, "gap_bound": float,
              "fallback": bool, "reason": str, "scale": float, "stats": dict}
    #: fields added later: read when present (files written before them load with the defaults)
    _OPTIONAL = {"tolerance": (float, float("nan")), "verification": (str, "none")}

    def __post_init__(self):
        for name in ("row_ind", "col_ind"):
            object.__setattr__(self, name, frozen(np.asarray(getattr(self, name), np.int64)))

    # -- result protocol --------------------------------------------------------------
    def _record(self) -> dict:
        return {"row_ind": self.row_ind, "col_ind": self.col_ind,
                **{k: getattr(self, k) for k in (*self._TYPES, *self._OPTIONAL)}}

    @classmethod
    def _from_record(cls, record: dict, reader) -> LSAPResult:
        """Rebuild, checking that the pairs are an assignment (distinct rows, sorted as
        scipy returns them, distinct columns)."""
        from ._records import check_matching

        vals = {k: reader.field(record, k, t) for k, t in cls._TYPES.items()}
        for k, (t, default) in cls._OPTIONAL.items():
            vals[k] = reader.field(record, k, t) if k in record else default
        rows, cols = record["row_ind"], record["col_ind"]
        if rows.size > 1 and np.any(np.diff(rows) <= 0):
            raise reader.error("array 'row_ind' is not strictly increasing: not what "
                               "linear_sum_assignment returns")
        check_matching(reader, "row_ind", rows)
        check_matching(reader, "col_ind", cols)
        return cls(row_ind=rows, col_ind=cols, **vals)

    def summary(self) -> dict:
        """Pairs, back end, certificate and fallback."""
        return {"pairs": int(self.row_ind.size), "method": self.method,
                "requested": self.requested, "certified": self.certified,
                "gap_bound": self.gap_bound, "tolerance": self.tolerance,
                "verification": self.verification, "fallback": self.fallback,
                "reason": self.reason, "scale": self.scale}

    def _rows(self):
        """One row per assigned pair."""
        return {"row": self.row_ind, "col": self.col_ind}

    def plot(self, ax=None, **kwargs):
        """The assignment as points (column, row): a permutation's pattern; returns the
        axes."""
        from ._records import plot_matching

        return plot_matching(ax, self.row_ind, self.col_ind,
                             f"assignment by {self.method}"
                             + (" (certified)" if self.certified else ""),
                             row_label="row", col_label="column", **kwargs)


# ------------------------------------------------------------------------- size guard
def memory_estimate(shape, dtype, contiguous: bool, method: str, has_inf: bool = False) -> dict:
    """Bytes one solve allocates beyond the caller's matrix, by item (before allocating).

    ``contiguous``: the matrix is already C-contiguous float64 in the solver's
    orientation (rows <= columns), so it is not copied.
    """
    n, m = sorted(int(x) for x in shape)
    pairs = float(n) * float(m)
    out = {}
    if not contiguous:
        out["a float64 C-contiguous copy of the costs"] = 8.0 * pairs
    if method == "lsa":
        out["the reduced matrix scipy solves"] = 8.0 * pairs
    else:
        out["the normalised costs the dense solvers scan (rows computed on first use)"] = \
            8.0 * pairs
    if method == "lp":
        out[f"the LP ({n * m} variables, {LP_BYTES_PER_PAIR} bytes each)"] = \
            LP_BYTES_PER_PAIR * pairs
    if has_inf:
        out["the feasibility check of the forbidden pairs"] = 14.0 * pairs
    out["the solver's vectors"] = 160.0 * (n + m) + (400.0 * SPARSE_K * (n + m)
                                                      if method in ("auto", "sparse") else 0.0)
    return out


def _check_memory(items: dict, detail: str, allow_large: bool) -> None:
    total = float(sum(items.values()))
    if allow_large or total <= MEMORY_LIMIT:
        return
    parts = ", ".join(f"{k} {v / 2 ** 30:.3g} GiB" for k, v in items.items() if v >= 2 ** 20)
    raise SizeLimitError(
        f"{detail}: estimated memory {total / 2 ** 30:.3g} GiB ({parts}) exceeds "
        f"MEMORY_LIMIT = {MEMORY_LIMIT / 2 ** 30:.3g} GiB (optform._limits); pass "
        "allow_large=True to run it anyway", estimate=total, limit=MEMORY_LIMIT,
        quantity="memory")


def _guard(cost, method: str, allow_large: bool):
    """The cost as an array (no float64 copy yet) after the memory estimate allowed it."""
    a = as_cost_matrix(cost)
    n, m = a.shape
    if n * m < 1 << 20:
        return a
    t = a.T if n > m else a
    contiguous = t.dtype == _F64 and t.flags.c_contiguous
    items = memory_estimate(a.shape, a.dtype, contiguous, method)
    _check_memory(items, f"linear_sum_assignment(method={method!r}) of a {n} x {m} matrix",
                  allow_large)
    return a


# ------------------------------------------------------------------------- the methods
#: The methods of :func:`linear_sum_assignment` by name: each entry is a function
#: ``(prob, solver, stats) -> Answer`` on the normalised problem (``stats`` collects what
#: it did). :func:`solve_lsap` certifies the answer and falls back to exact re-solves.
METHODS = Registry("assignment method", key="method")


def _knn_graph(prob: Normalised, k: int):
    """First candidate graph of the sparse method and how many rows it cannot match."""
    from ._sparse import deficiency, first_graph

    n, m = prob.shape
    keys = first_graph(prob, k)
    return keys, deficiency(n, m, keys)


def _auction_fallback(prob):
    from ._auction import exact_auction

    col4row, u, v, _ = exact_auction(prob)
    return col4row, u, v


def _zeros(prob: Normalised):
    """The greedy matching on the zeros of the reduced costs, when it is full: optimal with
    ``u = v = 0`` (exactly, when the row reductions were exact: every reduced entry is then
    >= 0 and the matched ones are 0); None otherwise."""
    n, m = prob.shape
    if prob.matched != n:
        return None
    u, v = np.zeros(n), np.zeros(m)
    if prob.exact:
        return Answer(prob.col4row, "zeros", u, v,
                      cert=Certificate(True, 0.0, 0.0, "exact", 0.0))
    return Answer(prob.col4row, "zeros", u, v)


def _dense(prob, stats) -> Answer:
    """Greedy zero matching, augmenting row reduction, shortest augmenting paths
    (identical rows grouped, :func:`._sparse.exact_dense`)."""
    col4row, u, v = exact_dense(prob)
    stats["greedy_matched"] = prob.matched
    return Answer(col4row, "dense", u, v)


@METHODS.register(name="lp")
def _by_lp(prob: Normalised, solver, stats: dict) -> Answer:
    """The paper's LP (eqs 52-55) in cvxpy, rounded on its support, certified by its duals."""
    from ._lp import lp_assignment

    return lp_assignment(prob, solver, stats)


@METHODS.register(name="lsa")
def _by_lsa(prob: Normalised, solver, stats: dict) -> Answer:
    """scipy's dense solver on the reduced costs (not certified: scipy gives no duals).

    Unscaled: the power-of-two scale would round the smallest entries of a matrix
    spanning 1e-300..1e300 to 0, and scipy's arithmetic does not need it."""
    from scipy.optimize import linear_sum_assignment as scipy_lsa

    _, col4row = scipy_lsa(prob.reduced())
    return Answer(col4row, "lsa", None, None)


@METHODS.register(name="auction")
def _by_auction(prob: Normalised, solver, stats: dict) -> Answer:
    """Epsilon-scaling auction made exact by shortest augmenting paths."""
    from ._auction import exact_auction

    zeros = _zeros(prob)
    if zeros is not None:
        return zeros
    col4row, u, v, info = exact_auction(prob)
    stats.update(info)
    return Answer(col4row, "auction", u, v)


def _candidates(prob: Normalised, method: str, keys, stats: dict) -> Answer:
    """The sparse method on the k-nearest graph ``keys``; certified against all pairs."""
    from ._sparse import solve_dense_sparse

    n, m = prob.shape
    over = _auction_fallback if method == "auto" and n == m else None
    col4row, u, v, st = solve_dense_sparse(prob, k=SPARSE_K, keys=keys,
                                           max_edges=EDGES_PER_ROW[method] * n, fallback=over)
    stats.update(st.to_dict())
    if st.fallback:
        return Answer(col4row, "auction" if over else "dense", u, v, True, st.reason)
    return Answer(col4row, "sparse", u, v, cert=st.cert)


@METHODS.register(name="sparse")
def _by_sparse(prob: Normalised, solver, stats: dict) -> Answer:
    """k-nearest candidate graph solved exactly, certified against all pairs (falls back to
    the exact dense solver)."""
    zeros = _zeros(prob)
    if zeros is not None:
        return zeros
    keys, short = _knn_graph(prob, SPARSE_K)
    stats["knn_deficiency"] = short
    return _candidates(prob, "sparse", keys, stats)


@METHODS.register(name="auto")
def _by_auto(prob: Normalised, solver, stats: dict) -> Answer:
    """The fastest exact method for the matrix (measured, benchmarks/bench_assignment.py)."""
    zeros = _zeros(prob)
    if zeros is not None:
        return zeros
    n, m = prob.shape
    if n >= GROUP_MIN_ROWS and n - prob.matched > GROUP_MIN_FREE * n and \
            repeated_minima(prob.u0):
        groups = row_groups(prob)
        if groups is not None:
            # identical rows (vehicles sharing a position): one source per group
            col4row, u, v = exact_dense(prob, groups)
            stats["row_groups"] = int(groups[0].size)
            return Answer(col4row, "dense", u, v)
    if n == m and n >= 64 and prob.matched < NONLOCAL_GREEDY * n:
        # the rows' cheapest pairs collide (clusters of unequal size, separated sets,
        # rank one): the optimum is not local, and the auction's prices beat shortest paths
        return _by_auction(prob, solver, stats)
    if n * m < AUTO_DENSE_MAX ** 2 or n - prob.matched <= n * AUTO_TIES_FREE or n < m:
        # small, tie-dominated, or rectangular (measured: the sparse method restarts cold
        # there and lost to dense shortest paths at every size)
        return _dense(prob, stats)
    # large and local: the k-nearest candidate graph (the greedy test above already sent
    # non-local optima to the auction; a graph that must grow too far falls back to it)
    from ._sparse import first_graph

    return _candidates(prob, "auto", first_graph(prob, SPARSE_K), stats)


# ------------------------------------------------------------------------- certify, fall back
def _exact_fallback(prob, ans: Answer, cert: Certificate, stats: dict, allow_large: bool):
    """An answer whose certificate failed: exact re-solves until one is certified.

    1. the exact dense solver (unless it produced the answer);
    2. capped re-solves with compensated certificates (:func:`._exact.refine`);
    3. for small problems, the Hungarian method in exact integer arithmetic.

    Returns ``(col4row, backend, certificate, reason)``.
    """
    from ._exact import RATIONAL_MAX, rational_assignment, refine
    from ._sparse import exact_dense

    n, m = prob.shape
    why = (f"{ans.backend} answer not certified (gap bound {cert.bound:.3g} > tolerance "
           f"{cert.tolerance:.3g})")
    reasons = [ans.reason] if ans.reason else []
    best, best_cert = np.asarray(ans.col4row[:n]), cert
    if ans.backend not in ("dense", "zeros"):
        col4row, u, v = exact_dense(prob)
        c2 = certify(prob, col4row, u, v)
        if c2.ok:
            reasons.append(why + ": exact dense re-solve")
            return col4row, "dense", c2, "; ".join(reasons)
        why = f"dense re-solve not certified (gap bound {c2.bound:.3g} > tolerance " \
              f"{c2.tolerance:.3g})"
        if c2.bound < best_cert.bound:
            best, best_cert = col4row[:n], c2

    def check(extra, what):
        _check_memory({what: extra}, f"exact re-solve of a {n} x {m} assignment", allow_large)

    col4row, c3, rounds = refine(prob, best, check)
    stats["capped_rounds"] = rounds
    if c3.ok:
        reasons.append(why + f": the float64 duals cannot decide at this dynamic range; "
                       f"exact re-solve on the costs capped above the optimum ({rounds} "
                       f"round{'s' if rounds != 1 else ''})")
        return col4row, "capped", c3, "; ".join(reasons)
    if n * m <= RATIONAL_MAX:
        col4row = rational_assignment(prob)
        reasons.append(why + ": solved in exact integer arithmetic (Hungarian method)")
        exact = Certificate(True, 0.0, c3.tolerance if np.isfinite(c3.tolerance) else 0.0,
                            "rational", np.nan)
        return col4row, "rational", exact, "; ".join(reasons)
    reasons.append(why + f"; capped re-solves did not certify either (gap bound "
                   f"{c3.bound:.3g} > tolerance {c3.tolerance:.3g}): returned uncertified")
    keep = col4row if c3.bound <= best_cert.bound else best
    return keep, "capped", Certificate(False, min(c3.bound, best_cert.bound), c3.tolerance,
                                       "none", np.nan), "; ".join(reasons)


def _solve(prob: Normalised, method: str, solver, stats: dict, allow_large: bool):
    """Run a method on a normalised problem, certify its answer, fall back if needed.

    Returns ``(col4row (n,), backend, certificate or None, fallback, reason)``.
    """
    n, m = prob.shape
    ans = METHODS.get(method)(prob, solver, stats)
    if ans.u is None or ans.v is None:
        return np.asarray(ans.col4row[:n]), ans.backend, None, ans.fallback, ans.reason
    cert = ans.cert if ans.cert is not None and ans.cert.ok else \
        certify(prob, ans.col4row, ans.u, ans.v)
    if cert.ok:
        return np.asarray(ans.col4row[:n]), ans.backend, cert, ans.fallback, ans.reason
    col4row, backend, cert, reason = _exact_fallback(prob, ans, cert, stats, allow_large)
    return np.asarray(col4row[:n]), backend, cert, True, reason


def _small(cost, maximize):
    """The fused compiled path of ``auto`` for a small finite float64 matrix, or None.

    ``(row_ind, col_ind, status, bound, tolerance, scale)`` (cost units) from
    :func:`._dense.small_solve`; None when the general path is needed (other
    dtypes or sizes; or status not 0 or 4: forbidden pairs, NaN, not certified:
    it has the checks, the fallbacks and the messages).
    """
    if type(cost) is not np.ndarray or cost.dtype != _F64 or cost.ndim != 2:
        return None
    n, m = cost.shape
    if n * m >= _SMALL_MAX or n == 0 or m == 0:
        return None
    if n <= m:
        a = cost if cost.flags.c_contiguous else np.ascontiguousarray(cost)
    else:
        a = np.ascontiguousarray(cost.T)
    out = small_solve(a, -1.0 if maximize else 1.0, n > m)
    return out if out[2] in (0, 4) else None


def _arguments(maximize, method, solver):
    """Validate the scalar arguments (before any work on the matrix)."""
    maximize = check_bool("maximize", maximize)
    METHODS.get(method)
    if solver is not None and method != "lp":
        raise InvalidParameterError(
            f"solver={solver!r} is invalid: only method='lp' takes a solver")
    return maximize


def solve_lsap(cost, maximize: bool = False, method: str = "auto", solver=None, *,
               allow_large: bool = False) -> LSAPResult:
    """:func:`linear_sum_assignment` with a report of what was done (same arguments).

    Examples
    --------
    >>> r = solve_lsap(np.array([[4, 1, 3], [2, 0, 5], [3, 2, 2]]))
    >>> r.col_ind, r.certified, r.verification, r.gap_bound < 1e-14
    (array([1, 0, 2]), True, 'float64', True)
    """
    maximize = _arguments(maximize, method, solver)
    if method == "auto":
        fast = _small(cost, maximize)
        if fast is not None:
            return LSAPResult(fast[0], fast[1], "dense", "auto", True, float(fast[3]),
                              scale=float(fast[5]), tolerance=float(fast[4]),
                              verification="exact" if fast[2] == 4 else "float64")
    a = _guard(cost, method, check_bool("allow_large", allow_large))
    prob = normalise(a, maximize)
    n, m = prob.shape
    stats: dict = {}
    if n == 0 or m == 0:
        e = np.empty(0, dtype=np.intp)
        return LSAPResult(e, e.copy(), "none", method, True, 0.0, tolerance=0.0,
                          verification="exact")
    if prob.has_inf:
        _check_memory(memory_estimate(prob.shape, _F64, True, method, True),
                      f"linear_sum_assignment(method={method!r}) of a {n} x {m} matrix with "
                      "forbidden pairs", allow_large)
    col4row, used, cert, fallback, reason = _solve(prob, method, solver, stats, allow_large)
    rows = np.arange(n, dtype=np.intp)
    col4row = np.asarray(col4row, dtype=np.intp)
    if prob.transposed:
        order = np.argsort(col4row, kind="stable")
        row_ind, col_ind = col4row[order], rows[order]
    else:
        row_ind, col_ind = rows, col4row
    ok = cert is not None and cert.ok
    return LSAPResult(
        row_ind=row_ind, col_ind=col_ind, method=used, requested=method, certified=ok,
        gap_bound=cert.bound if ok else float("nan"), fallback=bool(fallback), reason=reason,
        scale=prob.spread / abs(prob.sp), stats=stats,
        tolerance=cert.tolerance if ok else float("nan"),
        verification=cert.verification if ok else "none")


def linear_sum_assignment(cost, maximize: bool = False, method: str = "auto", solver=None, *,
                          allow_large: bool = False):
    """Solve the linear sum assignment problem (eqs 52-55 of [P]).

    Parameters
    ----------
    cost : (n, m) array_like
        Cost of assigning row (vehicle) i to column (slot) j. ``+inf`` marks a
        forbidden pair (``-inf`` when ``maximize``). Converted to float64 as
        scipy does (``'safe'`` casting): optimality is that of the float64 matrix.
    maximize : bool
        Maximise the total instead (a bool: ``"False"``, ``0`` or ``"yes"`` are
        refused, as a string would otherwise be true).
    method : {"auto", "lp", "lsa", "auction", "sparse"}
        ``"auto"`` (default): the fastest exact method for the matrix, certified:
        identical rows (vehicles sharing a position) as one source each; the
        auction when the rows' cheapest pairs collide (the greedy matching on
        the zeros of the reduced costs covers under 40 % of the rows:
        clustered vehicles, separated sets, rank-one costs); dense shortest
        augmenting paths below 900 x 900, for ties and when rectangular; the
        sparse method (k-nearest candidates) above.
        ``"lp"``: the paper's LP posed in cvxpy (cached per shape and thread,
        DPP parameter cost), rounded on the support of Q so the result is
        always a permutation, then certified with the LP's duals (and polished
        by exact augmenting paths if the solver's tolerances left a gap).
        ``"lsa"``: scipy's dense solver on the reduced costs (no
        certificate). ``"auction"``: Bertsekas' epsilon-scaling auction, made
        exact by shortest augmenting paths from its prices. ``"sparse"``:
        k-nearest candidate graph solved exactly and certified against all
        pairs (falls back to the exact dense solver).
    solver : {"HIGHS", "CLARABEL"}, optional
        cvxpy solver for ``method="lp"`` (default HIGHS).
    allow_large : bool, keyword-only
        Solve even when the estimated extra memory exceeds :data:`MEMORY_LIMIT`.

    Returns
    -------
    row_ind, col_ind : ndarray of int
        Sorted row indices and the matching column indices; the optimal cost is
        ``cost[row_ind, col_ind].sum()``. Length ``min(n, m)``.

    Raises
    ------
    ShapeMismatchError
        ``cost`` is not 2-D.
    InvalidTypeError
        The entries do not cast safely to float64 (a TypeError, as in scipy).
    InvalidParameterError
        ``maximize`` (or ``allow_large``) is not a bool; ``solver`` given for a
        method other than ``"lp"``.
    NonFiniteError
        NaN, or -inf (+inf when maximising): "matrix contains invalid numeric entries".
    InfeasibleError
        No full matching avoids the forbidden pairs: "cost matrix is infeasible".
    SizeLimitError
        The solve would allocate more than :data:`MEMORY_LIMIT` beyond the
        caller's matrix (a non-contiguous or non-float64 matrix is copied once;
        the LP needs about 1200 bytes per pair); the message names the estimate
        and the override ``allow_large=True``.

    Notes
    -----
    Why the default is ``"auto"``, not the paper's LP: this function has
    scipy's name and call form, and a caller who swaps it in expects scipy's
    speed; the LP in cvxpy took 0.20 s where scipy took 0.004 s at 200 x 200,
    and every method reaches the same optimum (certified). The paper's LP
    (eqs 52-55, docs/corrections.md C17) is one argument away,
    ``method="lp"``; :class:`AssignmentLP` keeps it built for re-solves.

    Normalisation: every method subtracts the row minima (and, when square,
    the column minima) and scales by a power of two so that the largest
    reduced cost lies in [1/2, 1); this changes every full assignment's total
    by the same constant, so the optimal assignments are unchanged
    (:mod:`optform.assignment._normalize`). Certified answers exceed the
    optimum by at most ``1e-12`` of the reduced total (the total less that
    constant) plus half an ulp of each entry used, a bound computed with
    every rounding accounted for (:mod:`optform.assignment._certify`); where
    float64 duals cannot decide (one matrix mixing 1e-12 and 1e12, say), an
    exact re-solve on capped costs, or exact integer arithmetic for small
    matrices, answers (:func:`solve_lsap` says which).

    Deliberate differences from scipy (scipy's own test suites run against
    every method: tests/assignment/test_assignment_scipy_suite.py): none in
    the values accepted or the errors raised (optform classes subclass
    scipy's ValueError / TypeError; the infeasible message also says "no full
    matching exists", as scipy's csgraph does), except that ``maximize`` must
    be a bool. When several assignments are optimal the methods may return
    different ones; every method returns the diagonal where it is optimal
    among the zeros of the reduced costs (so a constant matrix gives the
    identity, as scipy's ``test_constant_cost_matrix`` asks; the LP returns
    the diagonal's matching inside its own optimal face, see :mod:`._lp`).

    Examples
    --------
    >>> cost = np.array([[4, 1, 3], [2, 0, 5], [3, 2, 2]])
    >>> linear_sum_assignment(cost)
    (array([0, 1, 2]), array([1, 0, 2]))
    """
    if method == "auto" and solver is None and (maximize is True or maximize is False):
        fast = _small(cost, maximize)
        if fast is not None:
            return fast[0], fast[1]
    res = solve_lsap(cost, maximize, method, solver, allow_large=allow_large)
    return res.row_ind, res.col_ind
