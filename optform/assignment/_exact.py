"""Exact answers where float64 duals cannot decide: capped re-solves and rational arithmetic.

When the certificate of :mod:`._certify` cannot accept an answer even with
compensated arithmetic, the duals themselves are too coarse: a matrix whose
optimum uses entries near 1e-12 while others are near 1e12 asks shortest
paths to resolve 1e-24 of the potentials' scale. Two exact remedies:

Capped re-solve (:func:`refine`)
    Every reduced entry ``B_ij`` is ``>= -beta`` (``beta`` the rounding of the
    column minima, usually 0), so an assignment can be optimal only if each of
    its entries is at most ``P_B + n beta``, the reduced total of any known
    assignment plus that slack. Replacing every larger entry by a cap ``C``
    above that keeps the optimal assignments and the optimum (an assignment
    using a capped entry costs more than ``C``), and the capped matrix, scaled
    by ``1/C`` (a power of two), has all its relevant entries in ``[0, 1]``:
    the exact dense solver resolves it to float64 precision *of the optimum*,
    and its duals are certified with compensated arithmetic against the
    caller's own entries (:func:`._certify.certify_compensated`). The reduced
    total of the answer sets the next cap; the loop stops when the
    certificate passes or the cap stops falling (each round gains about 50
    bits, so matrices mixing 1e-300 and 1e300 need a few rounds).
Rational Hungarian (:func:`rational_assignment`)
    For small problems (``n m <= RATIONAL_MAX``): the Hungarian method in
    Python integers on the exact reduced entries (every float is a dyadic
    rational; one common power of two makes them integers). Exact by
    construction; certified with gap 0.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ._certify import Certificate, certify_compensated, compensated_scan

__all__ = ["refine", "rational_assignment", "RATIONAL_MAX", "MAX_ROUNDS"]

#: Largest ``n m`` solved by the rational Hungarian method (about 0.1 s at 40 x 40).
RATIONAL_MAX = 1600
#: Capped re-solves before giving up (each gains about 50 bits of resolution).
MAX_ROUNDS = 48
_INF = np.inf


@njit(cache=True)
def _two_sum(x, y):
    s = x + y
    yy = s - x
    return s, (x - (s - yy)) + (y - yy)


@njit(cache=True)
def capped_matrix(a, sp, u0, v0, cap):
    """``min(B_ij, cap) / cap`` (clamped at 0; ``+inf`` kept for forbidden pairs), with
    ``B = (sp a - u0) - v0`` formed by TwoSum before the one rounding."""
    n, m = a.shape
    out = np.empty((n, m))
    inv = 1.0 / cap
    for i in range(n):
        ui = u0[i]
        for j in range(m):
            x = sp * a[i, j]
            if not (x < _INF):
                out[i, j] = _INF
                continue
            h, l = _two_sum(x, -ui)
            h, e = _two_sum(h, -v0[j])
            l += e
            if h > cap or (h == cap and l > 0.0):
                out[i, j] = 1.0
            else:
                out[i, j] = max((h + l) * inv, 0.0)
    return out


def _pow2_above(x: float) -> float:
    """The smallest power of two >= x (x > 0), or inf past the float64 range."""
    if not x > 0.0 or not np.isfinite(x):
        return _INF
    mant, e = math.frexp(x)
    p = math.ldexp(1.0, e - 1) if mant == 0.5 else math.ldexp(1.0, e)
    return p if np.isfinite(p) else _INF


def _reduced_total(prob, col4row):
    """Reduced total of ``col4row`` (caller's units times ``sp``, compensated) and the
    smallest exact reduced entry of the matrix."""
    n, m = prob.shape
    z = np.zeros((n, 1))
    zc = np.zeros((m, 1))
    _, pb, _, _, min_b = compensated_scan(prob.a, prob.sp, prob.u0, prob.v0, _INF, 1.0, z,
                                          zc, np.ascontiguousarray(col4row[:n], np.int64))
    return float(pb), float(min_b)


def refine(prob, col4row, check_size=None):
    """Capped re-solves from the assignment ``col4row`` (see the module docstring).

    ``check_size(extra_bytes, what)`` is called before the capped matrix is
    allocated (the size guard of :mod:`._lsap`). Returns ``(col4row,
    certificate, rounds)``; the certificate is the last one computed (``ok``
    False when every round failed).
    """
    from ._normalize import normalise
    from ._sparse import exact_dense

    n, m = prob.shape
    best = np.asarray(col4row[:n], np.int64).copy()
    if check_size is not None:
        check_size(8.0 * n * m, "the capped copy of the costs for an exact re-solve")
    cert = Certificate(False, _INF, 0.0, "compensated", np.nan)
    last_cap = _INF
    rounds = 0
    for rounds in range(1, MAX_ROUNDS + 1):
        pb, min_b = _reduced_total(prob, best)
        slack = max(0.0, -min_b) * n
        need = pb + slack
        if need <= 0.0:
            # every reduced entry >= 0 and this assignment's are all 0: optimal, gap 0
            z = np.zeros((n, 1))
            cert = certify_compensated(prob, best, z, np.zeros((m, 1)), 1.0)
            return best, cert, rounds
        cap = _pow2_above(2.0 * need)
        if not np.isfinite(cap) or cap >= last_cap:
            break
        last_cap = cap
        p2 = normalise(capped_matrix(prob.a, prob.sp, prob.u0, prob.v0, cap))
        c2, u2, v2 = exact_dense(p2)
        ucomp = np.column_stack([p2.u0, u2 / p2.sigma])
        vcomp = np.column_stack([p2.v0, v2 / p2.sigma])
        cert = certify_compensated(prob, c2[:n], ucomp, vcomp, cap, cap)
        pb2, _ = _reduced_total(prob, c2)
        if pb2 <= pb:
            best = np.asarray(c2[:n], np.int64)
        if cert.ok:
            return best, cert, rounds
    return best, cert, rounds


def _dyadic(x: float) -> tuple[int, int]:
    """``x = mant * 2**exp`` with integers (x finite)."""
    mant, exp = math.frexp(x)
    return int(mant * 2 ** 53), exp - 53


def rational_assignment(prob):
    """Exact optimal assignment of a small Normalised problem: the Hungarian method (shortest
    augmenting paths with potentials, O(n^2 m)) in Python integers on the exact reduced
    entries ``(sp a - u0) - v0`` scaled to integers by one power of two. Returns ``col4row``."""
    n, m = prob.shape
    a, sp, u0, v0 = prob.a, prob.sp, prob.u0, prob.v0
    terms = {}
    emin = 0
    fin = np.isfinite(a)
    for i in range(n):
        for j in range(m):
            if fin[i, j]:
                terms[i, j] = _dyadic(float(sp * a[i, j]))
                emin = min(emin, terms[i, j][1])
    ud = [_dyadic(float(x)) for x in u0]
    vd = [_dyadic(float(x)) for x in v0]
    emin = min([emin] + [e for _, e in ud] + [e for _, e in vd])

    def to_int(d):
        return d[0] << (d[1] - emin)

    ui = [to_int(d) for d in ud]
    vi = [to_int(d) for d in vd]
    cost = [[None] * m for _ in range(n)]
    big = 1
    for (i, j), d in terms.items():
        c = to_int(d) - ui[i] - vi[j]
        cost[i][j] = c
        big = max(big, abs(c))
    forbid = (n + 1) * big * 2 + 1  # dearer than any assignment without a forbidden pair
    for i in range(n):
        row = cost[i]
        for j in range(m):
            if row[j] is None:
                row[j] = forbid
    # e-maxx formulation, 1-based, rows n <= columns m
    u = [0] * (n + 1)
    v = [0] * (m + 1)
    p = [0] * (m + 1)
    way = [0] * (m + 1)
    for i in range(1, n + 1):
        p[0] = i
        j0 = 0
        minv = [None] * (m + 1)
        used = [False] * (m + 1)
        while True:
            used[j0] = True
            i0 = p[j0]
            delta = None
            j1 = -1
            row = cost[i0 - 1]
            for j in range(1, m + 1):
                if not used[j]:
                    cur = row[j - 1] - u[i0] - v[j]
                    if minv[j] is None or cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if delta is None or minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(m + 1):
                if used[j]:
                    u[p[j]] += delta
                    v[j] -= delta
                elif minv[j] is not None:
                    minv[j] -= delta
            j0 = j1
            if p[j0] == 0:
                break
        while True:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
            if j0 == 0:
                break
    col4row = np.full(n, -1, np.int64)
    for j in range(1, m + 1):
        if p[j]:
            col4row[p[j] - 1] = j - 1
    return col4row
