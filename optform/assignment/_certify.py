"""LP-duality certificate of an assignment, with tolerances relative to the cost scale.

A full assignment ``col4row`` of the normalised matrix ``b`` (``n <= m``) and
dual potentials ``u`` (rows), ``v`` (columns) give, with reduced costs
``r_ij = b_ij - u_i - v_j`` and ``w = max(0, -min_ij r_ij)`` (the worst dual
violation over **all** ``n m`` pairs), for every full assignment ``M``:

.. math::

    \\sum_{(i,j) \\in M} b_{ij} \\;\\ge\\; \\sum_i u_i + \\sum_j \\min(v_j, 0) - n w

(square problems: ``sum_j v_j`` in place of ``sum_j min(v_j, 0)``), so the
total ``P`` of ``col4row`` exceeds the optimum by at most

.. math::

    \\text{bound} = \\sum_i r_{i, c(i)} + \\sum_{j\\ \\text{matched}} \\max(v_j, 0)
      + \\sum_{j\\ \\text{free}} \\max(-v_j, 0) + n w ,

the complementary-slackness gap (primal minus dual) plus the dual
infeasibility (the two ``v`` sums appear only when rectangular). The
assignment is accepted when ``bound <= CERT_RTOL * max(bmax, P)``: relative to
the scale of the normalised costs (``bmax``, the largest reduced cost, 1/2 to
1) or to the total when that is larger. Sums are compensated
(Neumaier). Anything that does not pass is not returned as certified: the
callers fall back to an exact dense solve and say so.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ._normalize import bval

__all__ = ["CERT_RTOL", "ADD_TOL", "assess", "dense_scan", "matched_reduced"]

#: Largest accepted certified gap, relative to ``max(bmax, total)`` of the normalised problem.
CERT_RTOL = 1e-12
#: Reduced costs below ``-ADD_TOL * bmax`` are reported as violations (pairs to add to a
#: candidate graph); smaller negatives are float64 round-off of ``b - u - v`` (a few ulp).
ADD_TOL = 2.0 ** -48

_INF = np.inf


@njit(cache=True)
def dense_scan(a, sp, u0, v0, sigma, u, v, thr, limit, tol):
    """One pass over all pairs: ``min r``, the violations, and the pairs worth adding.

    Returns ``(rows, cols, violations, min_r, collected)``: the pairs with
    reduced cost ``r < max(thr, -tol)`` (at most ``limit`` of them kept,
    ``collected`` counted), ``violations`` the number with ``r < -tol``. Each
    row is one branch-free loop (an elementwise running minimum per column and
    an integer count of hits: both vectorise); the pairs are only collected,
    in a second loop, on rows with a hit.
    """
    n, m = a.shape
    out_i = np.empty(limit, np.int64)
    out_j = np.empty(limit, np.int64)
    cmin = np.full(m, _INF)
    cnt = 0
    got = 0
    kept = 0
    cut = max(thr, -tol)
    for i in range(n):
        ui = u[i]
        u0i = u0[i]
        hits = 0
        for j in range(m):
            r = bval(a[i, j], sp, u0i, v0[j], sigma) - ui - v[j]
            cmin[j] = min(cmin[j], r)
            hits += r < cut
        if hits == 0:
            continue
        for j in range(m):
            r = bval(a[i, j], sp, u0i, v0[j], sigma) - ui - v[j]
            if r < cut:
                got += 1
                cnt += r < -tol
                if kept < limit:
                    out_i[kept] = i
                    out_j[kept] = j
                    kept += 1
    worst = cmin.min() if m else _INF
    return out_i[:kept], out_j[:kept], cnt, worst, got


def matched_reduced(p, col4row, u, v):
    """``b_{i,c(i)}`` and ``r_{i,c(i)}`` of a full assignment of a Normalised problem (numpy)."""
    r = np.arange(p.shape[0])
    b = ((p.sp * p.a[r, col4row] - p.u0) - p.v0[col4row]) * p.sigma
    return b, b - u - v[col4row]


@njit(cache=True)
def compensated_sum(x):
    """Neumaier's compensated sum (error about one ulp of the result for these sums)."""
    s = 0.0
    comp = 0.0
    for t in range(x.size):
        v = x[t]
        tt = s + v
        if abs(s) >= abs(v):
            comp += (s - tt) + v
        else:
            comp += (v - tt) + s
        s = tt
    return s + comp


@njit(cache=True)
def bound_core(n, m, b_matched, r_matched, v, col4row, min_r, bmax):
    """The certified gap bound of the module docstring: ``(bound, total, ok)`` (the one formula)."""
    total = compensated_sum(b_matched)
    if n < m:
        used = np.zeros(m, np.bool_)
        for i in range(n):
            used[col4row[i]] = True
        terms = np.empty(n + m)
        terms[:n] = r_matched
        for j in range(m):
            terms[n + j] = max(v[j], 0.0) if used[j] else max(-v[j], 0.0)
    else:
        terms = r_matched.copy()
    worst = -min_r if min_r < 0.0 else 0.0
    bound = compensated_sum(terms) + n * worst
    ok = np.isfinite(bound) and bound <= CERT_RTOL * max(bmax, total)
    return bound, total, ok


def assess(n, m, b_matched, r_matched, v, col4row, min_r, bmax):
    """The certified gap bound of the module docstring: ``(bound, total, ok)``.

    Parameters
    ----------
    b_matched, r_matched : (n,) arrays
        Normalised cost and reduced cost of each row's pair.
    v : (m,) array
        Column duals.
    min_r : float
        Smallest reduced cost over all pairs (``inf`` if none was scanned).
    bmax : float
        Scale of the normalised costs.
    """
    bound, total, ok = bound_core(int(n), int(m), np.ascontiguousarray(b_matched, float),
                                  np.ascontiguousarray(r_matched, float),
                                  np.ascontiguousarray(v, float),
                                  np.ascontiguousarray(col4row, np.int64), float(min_r),
                                  float(bmax))
    return float(bound), float(total), bool(ok)
