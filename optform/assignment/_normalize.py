"""Validation with scipy's rules, and the scale-invariant normalisation every method solves.

Normalisation
-------------
Every back end solves the *reduced, scaled* matrix

.. math::

    b_{ij} = \\big((s\\,a_{ij} - u^0_i) - v^0_j\\big)\\,\\sigma ,

where ``s`` is ``+1`` (``-1`` when maximising) times a power of two that is
``1`` unless entries reach 2^1020, within a factor 16 of the float64 overflow
threshold (then 2^-8), ``u0_i = min_j s a_ij`` (row minima), ``v0_j = min_i (s a_ij - u0_i)``
(column minima of the row-reduced matrix; square problems only, because in a
rectangular problem a column offset would change which columns are left out)
and ``sigma`` is the power of two that puts ``max_ij b_ij`` in ``[1/2, 1)``.
Subtracting a constant from a row (or, when square, a column) changes the
total of every full assignment by the same amount, and scaling by a power of
two is exact, so the optimal assignments of ``b`` and ``a`` coincide; the
offsets ``u0, v0`` are a dual-feasible starting point (``b >= 0`` with a zero
in every row and, when square, every column). Tolerances are relative to the
spread of the reduced costs (1 after scaling): the answer does not depend on
whether costs are in km^2 or in micro-units, or offset by 1e8.

The row reduction is computed as ``s a_ij - u0_i``: the two are close when the
costs share a large offset, and then the difference is exact (Sterbenz), so no
precision is lost before the solver sees the costs. ``b`` is never stored for
the large-matrix paths: the kernels evaluate it from ``a`` on the fly
(:func:`bval`), so a C-contiguous float64 input is not copied.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .._validation import describe
from ..errors import (
    InfeasibleError,
    InvalidParameterError,
    InvalidTypeError,
    NonFiniteError,
    ShapeMismatchError,
)

__all__ = ["Normalised", "as_cost_matrix", "normalise", "bval", "MSG_INFEASIBLE", "MSG_INVALID",
           "infeasible", "check_full_matching", "ensure_row", "fill_rows"]

MSG_INVALID = "matrix contains invalid numeric entries"
MSG_INFEASIBLE = "cost matrix is infeasible"
#: Above this magnitude ``s a - u0`` could overflow: the costs are pre-scaled by 2^-8.
_BIG = 2.0 ** 1020
_INF = np.inf


def infeasible(detail: str = "") -> InfeasibleError:
    """scipy's message, plus (for scipy's csgraph tests) "no full matching exists"."""
    return InfeasibleError(
        f"{MSG_INFEASIBLE}: no full matching exists that avoids the forbidden pairs"
        + (f" ({detail})" if detail else ""))


def as_cost_matrix(cost) -> np.ndarray:
    """The cost as a 2-D array that float64 can hold exactly as scipy casts it.

    scipy's rules: an ndarray must cast to float64 under numpy's ``'safe'``
    rule (bool, integers, unsigned, float16/32/64; not strings, objects,
    complex, datetimes, timedeltas or longdouble, which raise TypeError with
    numpy's message "Cannot cast array data ..."); anything else is converted
    with ``np.asarray(cost, dtype=float64)`` (a list with ``None`` becomes NaN).
    Returns the array itself (any dtype that casts safely): the caller makes
    the one float64 C-contiguous copy it needs, if any.
    """
    if isinstance(cost, np.ndarray):
        a = np.asarray(cost)  # matrix / masked subclasses -> their data, as scipy
        if a.ndim != 2:
            raise ShapeMismatchError(
                f"cost has shape {a.shape}: expected a matrix (2-D array), got a {a.ndim}-D array")
        if not np.can_cast(a.dtype, np.float64, "safe"):
            raise InvalidTypeError(
                f"Cannot cast array data from {a.dtype!r} to dtype('float64') according to the "
                f"rule 'safe': cost={describe(cost)} must hold real numbers (bool, int, uint or "
                "float up to 64 bits); convert longdouble or timedelta costs explicitly")
        return a
    try:
        a = np.asarray(cost, dtype=np.float64)
    except TypeError as exc:
        raise InvalidTypeError(
            f"cost={describe(cost)} is invalid: expected a matrix of real numbers ({exc})") from None
    except ValueError as exc:
        raise InvalidParameterError(
            f"cost={describe(cost)} is invalid: expected a matrix of real numbers ({exc})") from None
    if a.ndim != 2:
        raise ShapeMismatchError(
            f"cost has shape {a.shape}: expected a matrix (2-D array), got a {a.ndim}-D array")
    return a


@njit(cache=True, inline="always")
def bval(x, sp, u0i, v0j, sigma):
    """One normalised entry ``((sp x - u0_i) - v0_j) sigma`` (the only place of the formula)."""
    return ((sp * x - u0i) - v0j) * sigma


@njit(cache=True)
def pow2_scale(spread):
    """The power of two ``sigma`` with ``spread * sigma`` in ``[1/2, 1)`` (1 for 0; at most 2^1000)."""
    if spread == 0.0:
        return 1.0
    e = math.frexp(spread)[1]
    return 2.0 ** min(-e, 1000)


@njit(cache=True)
def _col_pass(a, sp, u0):
    """Column minima and maxima of the row-reduced matrix ``sp a - u0`` (vectorised), and
    whether every ``sp a_ij - u0_i`` was exact in float64 (TwoSum error 0).

    ``v0_j = inf`` marks a column without a finite entry; ``tmax_j = inf`` a
    column with a forbidden pair (or an overflow, see :func:`normalise`).
    """
    n, m = a.shape
    v0 = np.full(m, _INF)
    tmax = np.full(m, -_INF)
    inexact = 0
    for i in range(n):
        ui = u0[i]
        for j in range(m):
            x = sp * a[i, j]
            t = x - ui
            v0[j] = min(v0[j], t)
            tmax[j] = max(tmax[j], t)
            bb = t - x  # TwoSum(x, -ui): the rounding error of t
            inexact += ((x - (t - bb)) + (-ui - bb)) != 0.0
    return v0, tmax, inexact == 0


@njit(cache=True)
def _spread_greedy(a, sp, u0, v0, col4row, row4col):
    """Largest finite reduced entry, count of forbidden pairs, greedy matching on the zeros.

    Each row takes its diagonal if that is a free zero, else its first free
    zero. Every pair taken has reduced cost exactly 0 (``fl(x - y) = 0`` iff
    ``x = y``), so the partial matching is tight for the duals ``u = v = 0`` of
    ``b``. Returns ``(spread, n_inf, matched)``; the matching is written in place.
    """
    n, m = a.shape
    cm = np.zeros(m)
    ninf = 0
    matched = 0
    for i in range(n):
        ui = u0[i]
        nz = 0
        for j in range(m):  # branch-free: vectorised
            t = (sp * a[i, j] - ui) - v0[j]
            fin = t != _INF
            ninf += not fin
            cm[j] = max(cm[j], t if fin else 0.0)
            nz += t == 0.0
        if i < m and row4col[i] < 0 and (sp * a[i, i] - ui) - v0[i] == 0.0:
            col4row[i] = i
            row4col[i] = i
            matched += 1
        elif nz > 0:
            for j in range(m):
                if row4col[j] < 0 and (sp * a[i, j] - ui) - v0[j] == 0.0:
                    col4row[i] = j
                    row4col[j] = i
                    matched += 1
                    break
    return cm.max() if m else 0.0, ninf, matched


@njit(cache=True, inline="always")
def ensure_row(b, filled, src, i):
    """Compute row ``i`` of the normalised matrix into ``b`` unless ``filled[i]``."""
    if not filled[i]:
        a, sp, u0, v0, sigma = src
        u0i = u0[i]
        for j in range(b.shape[1]):
            b[i, j] = bval(a[i, j], sp, u0i, v0[j], sigma)
        filled[i] = True


@njit(cache=True)
def fill_rows(b, filled, src):
    """Every row of the lazy buffer (:meth:`Normalised.lazy`)."""
    for i in range(b.shape[0]):
        ensure_row(b, filled, src, i)


@njit(cache=True)
def _materialise(a, sp, u0, v0, sigma):
    n, m = a.shape
    b = np.empty((n, m))
    for i in range(n):
        ui = u0[i]
        for j in range(m):
            b[i, j] = bval(a[i, j], sp, ui, v0[j], sigma)
    return b


class Normalised:
    """A validated minimisation problem ``n <= m`` and its normalisation (internal).

    Attributes
    ----------
    a : (n, m) float64 C-contiguous array
        The costs (the caller's array when it needed no conversion; never modified).
    sp : float
        Sign (``-1`` when maximising) times the overflow pre-scale.
    u0, v0 : arrays
        Row and column offsets (``v0 = 0`` when rectangular).
    sigma : float
        Power-of-two scale, ``max b`` in ``[1/2, 1)`` (1 if every ``b`` is 0).
    bmax : float
        ``max b`` (in ``[1/2, 1)`` unless every entry is 0 or the spread is subnormal).
    spread : float
        ``max b`` before scaling, in cost units (times the pre-scale): the scale
        tolerances are relative to.
    transposed : bool
        The caller's matrix had more rows than columns; ``a`` is its transpose.
    has_inf : bool
        Some pairs are forbidden.
    col4row, row4col : int arrays
        The greedy matching on the zeros of ``b`` (-1 where free).
    matched : int
        Its size; ``== n`` means it is optimal (certified by ``u = v = 0``).
    exact : bool
        Every row reduction ``sp a_ij - u0_i`` was exact in float64 and ``|sp| = 1``:
        then every exact reduced entry is ``>= 0`` and the zeros of ``b`` are exact zeros.
    """

    __slots__ = ("a", "sp", "u0", "v0", "sigma", "spread", "transposed", "has_inf", "col4row",
                 "row4col", "matched", "shape", "_b", "bmax", "exact")

    def lazy(self):
        """``(b, filled, source)``: the normalised matrix as a buffer whose rows are
        computed on first use (:func:`ensure_row`, ``filled[i]`` says which), and the
        arguments of :func:`bval` ``(a, sp, u0, v0, sigma)``. The buffer is allocated
        once (untouched pages cost nothing), so a solver that scans few rows (ties: a
        few free rows after the greedy matching) does not pay for the whole matrix: at
        2048 x 2048 materialising it cost 30 ms, mostly page faults."""
        if self._b is None:
            n, m = self.shape
            self._b = (np.empty((n, m)), np.zeros(n, np.bool_))
        b, filled = self._b
        return b, filled, (self.a, float(self.sp), self.u0, self.v0, float(self.sigma))

    def b(self) -> np.ndarray:
        """The normalised matrix, materialised (cached; the buffer of :meth:`lazy`)."""
        b, filled, src = self.lazy()
        fill_rows(b, filled, src)
        return b

    def reduced(self) -> np.ndarray:
        """The reduced matrix ``(sp a - u0) - v0`` without the power-of-two scale (a new
        ``(n, m)`` array): what a solver that is indifferent to scale but not to underflow
        should see (scaling 1e-300 entries of a matrix that also holds 1e300 to [0, 1)
        rounds them to 0)."""
        return _materialise(self.a, self.sp, self.u0, self.v0, 1.0)


def normalise(cost, maximize: bool = False, feasible: bool = False) -> Normalised:
    """Validate like scipy and normalise (see the module docstring).

    Raises ShapeMismatchError (not 2-D), InvalidTypeError (not castable to
    float64), NonFiniteError ("matrix contains invalid numeric entries": NaN,
    or -inf, +inf when maximising) and InfeasibleError ("cost matrix is
    infeasible": the finite entries admit no full matching; not checked when
    the caller knows a full matching, ``feasible=True``). Empty matrices
    return a problem with ``shape[0] == 0`` or ``shape[1] == 0``.
    """
    a = as_cost_matrix(cost)
    transposed = a.shape[0] > a.shape[1]
    if transposed:
        a = a.T
    # at most one copy: none for a C-contiguous float64 matrix with rows <= columns
    # (maximisation is a sign in the kernels, not a negated copy)
    a = np.ascontiguousarray(a, dtype=np.float64)
    sgn = -1.0 if maximize else 1.0
    n, m = a.shape
    p = Normalised()
    p.a, p.transposed, p.shape, p._b = a, transposed, (n, m), None
    p.col4row = np.full(n, -1, np.int64)
    p.row4col = np.full(m, -1, np.int64)
    if n == 0 or m == 0:
        p.sp, p.u0, p.v0, p.sigma, p.spread, p.has_inf, p.matched = sgn, np.zeros(n), np.zeros(m), \
            1.0, 0.0, False, 0
        p.bmax = 0.0
        p.exact = True
        return p
    sp = sgn
    for _attempt in range(2):
        # row minima (numpy's SIMD min propagates NaN, so NaN and the wrong infinity
        # show up in u0 without another pass)
        u0 = a.min(axis=1) if sgn > 0 else a.max(axis=1) * -1.0
        if sp != sgn:
            u0 *= abs(sp)
        if not np.isfinite(u0).all():
            if np.isnan(u0).any() or (u0 == -_INF).any():
                raise NonFiniteError(
                    f"cost {MSG_INVALID} (NaN, or {'+' if maximize else '-'}inf"
                    f"{' with maximize=True' if maximize else ''}): expected finite numbers or "
                    f"{'-' if maximize else '+'}inf for forbidden pairs")
            raise infeasible(f"{'column' if transposed else 'row'} "
                             f"{int(np.flatnonzero(u0 == _INF)[0])} has no finite entry")
        if n == m:
            v0, tmax, exact = _col_pass(a, sp, u0)
            if np.isinf(v0).any():
                raise infeasible(f"{'row' if transposed else 'column'} "
                                 f"{int(np.flatnonzero(np.isinf(v0))[0])} has no finite entry")
            suspect = bool(np.isinf(tmax).any())
        else:
            v0 = np.zeros(m)
            suspect = False
            exact = True
        p.col4row[:] = -1
        p.row4col[:] = -1
        spread, ninf, matched = _spread_greedy(a, sp, u0, v0, p.col4row, p.row4col)
        has_inf = suspect or ninf > 0
        if sp != sgn or not (has_inf or spread >= _BIG or abs(u0).max() >= _BIG):
            break
        # forbidden pairs, or entries so large that s a - u0 could overflow to +inf
        fin = a[np.isfinite(a)]
        if fin.size == 0 or float(np.abs(fin).max()) < _BIG:
            break
        sp = sgn * 2.0 ** -8
    if has_inf and not feasible:
        check_full_matching(a)
    # clamped so sigma stays finite for subnormal spreads (then max b < 1/2:
    # tolerances use bmax, not 1)
    sigma = pow2_scale(float(spread))
    p.sp, p.u0, p.v0, p.sigma, p.spread, p.has_inf, p.matched = sp, u0, v0, sigma, float(spread), \
        bool(has_inf), int(matched)
    p.bmax = float(spread) * sigma
    # the greedy zero matching is then optimal with u = v = 0 exactly (_lsap._zeros)
    p.exact = bool(exact and abs(sp) == 1.0)
    return p


def check_full_matching(a: np.ndarray) -> None:
    """Raise InfeasibleError unless the finite entries of ``(n, m)``, n <= m, admit a full matching."""
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import maximum_bipartite_matching

    fin = np.isfinite(a)
    n = a.shape[0]
    if fin.any(axis=0).sum() < n:
        raise infeasible("fewer usable columns than rows")
    match = maximum_bipartite_matching(csr_array(fin.astype(np.int8)), perm_type="column")
    if np.count_nonzero(match >= 0) < n:
        raise infeasible()
