"""LP-duality certificate of an assignment: a rigorous bound, relative to what it certifies.

The bound
---------
A full assignment ``c`` (``col4row``) of the problem ``B`` (``n <= m``; the
normalised costs of :mod:`._normalize`, *exactly*, as real numbers) and any
dual potentials ``u`` (rows), ``v`` (columns) give, with reduced costs
``R_ij = B_ij - u_i - v_j``, for every full assignment ``M``

.. math::

    \\sum_{(i,j) \\in M} B_{ij} \\;\\ge\\; \\sum_i u_i + \\sum_j \\min(v_j, 0)
        + \\sum_i \\min_j R_{ij}

(square problems: ``sum_j v_j`` in place of ``sum_j min(v_j, 0)``), so the
total ``P`` of ``c`` exceeds the optimum by at most

.. math::

    G = \\sum_i \\max\\big(0,\\ R_{i,c(i)} - \\min_{j \\ne c(i)} R_{ij}\\big)
        + \\sum_{j\\ \\text{matched}} \\max(v_j, 0) + \\sum_{j\\ \\text{free}} \\max(-v_j, 0)

(the two ``v`` sums only when rectangular). A row whose own pair is cheaper
than every other pair of the row by more than the rounding adds nothing. The
same holds with rows and columns exchanged: for a square problem
``G = sum_j max(0, R_{c^-1(j), j} - min_{i != c^-1(j)} R_ij)``, and when
rectangular ``sum_{j matched} (v_j + R_{c^-1(j), j}) - sum_j min(0, v_j +
min_i R_ij)``; the float64 kernel uses this column form (its minima are
elementwise, so the scan vectorises), the compensated one the row form. The
duals need not be feasible: every pair is scanned, so a dual violation
anywhere shows up in ``G``.

Rigour
------
``G`` is computed in float64 with every rounding accounted for: the
normalised entry ``b`` of :func:`._normalize.bval` carries at most two
roundings, ``r = (b - u_i) - v_j`` two more, and the kernel widens every
reduced cost by a bound on those errors (``FLOAT_UNIT`` times the magnitudes
involved, plus one subnormal quantum where underflow is possible) before
taking minima, and rounds every sum upwards. So ``G`` bounds the gap of the
*exact* costs the caller passed, not of their float64 images after
normalisation. Where those bounds are too coarse (wide dynamic range, large
potentials) :func:`compensated_scan` evaluates every reduced cost with
error-free transformations (TwoSum) from the caller's own entries, to about
``2^-106`` of the terms.

Acceptance
----------
An assignment is accepted when, in the caller's cost units,

.. math::

    G \\le \\texttt{CERT\\_RTOL} \\cdot \\min(P_B, |P|) \\;+\\; 2^{-53} \\sum_i |a_{i,c(i)}| ,

where ``P_B`` is the reduced total (the total less the row and column
minima: what differs between assignments) and ``P`` the caller's total:
relative to the total it certifies, plus half an ulp of every entry the
assignment uses (the rounding those entries already carry; two assignments
closer than that are not told apart by the data). A bound of 1e-12 of the
cost *scale* would accept a gap of 1 on an optimum of 5e-11 when entries of
1e12 sit in the same matrix (issue 24); this one does not.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import njit
from ._normalize import bval

__all__ = ["CERT_RTOL", "ADD_TOL", "FLOAT_UNIT", "Certificate", "scan_certificate",
           "compensated_scan", "decide", "decide_core", "floor_weight", "certify",
           "certify_float", "certify_compensated", "rectangular_terms"]

#: Largest accepted certified gap, relative to the reduced total (see the module docstring).
CERT_RTOL = 1e-12
#: Reduced costs below ``-ADD_TOL * bmax`` are reported as violations (pairs to add to a
#: candidate graph); smaller negatives are float64 round-off of ``b - u - v`` (a few ulp).
ADD_TOL = 2.0 ** -48
#: Unit roundoff of float64 with a margin for the roundings of the error bounds themselves.
FLOAT_UNIT = 2.0 ** -53 * (1.0 + 2.0 ** -30)
#: Half an ulp per entry: the weight of the acceptance floor (entries the caller passed).
ENTRY_FLOOR = 2.0 ** -53
_TINY = 2.0 ** -1074
_MIN_NORMAL = 2.0 ** -1022
_INF = np.inf


class Certificate(NamedTuple):
    """What a certificate decided, in the caller's cost units.

    ``bound`` is a rigorous upper bound on ``total - optimum`` (``inf`` when
    nothing could be bounded); ``tolerance`` what was accepted; ``ok`` whether
    ``bound <= tolerance``; ``verification`` how the reduced costs were
    evaluated: ``"float64"`` (rounding errors bounded) or ``"compensated"``
    (error-free transformations); ``reduced_total`` the total less the row and
    column minima.
    """

    ok: bool
    bound: float
    tolerance: float
    verification: str
    reduced_total: float


@njit(cache=True)
def scan_certificate(a, sp, u0, v0, sigma, u, v, col4row, cut, limit, tol):
    """One pass over all pairs: the rigorous gap bound of the module docstring and the
    pairs worth adding to a candidate graph.

    ``u`` and ``col4row`` have ``nrows >= a.shape[0]`` entries: rows past
    ``a.shape[0]`` are dummy rows of cost exactly 0 (the padded square form of
    a rectangular problem, :func:`._dense.repair`). Returns ``(rows, cols,
    violations, min_r, collected, gap, pb, pb_err, p_signed, floor_raw)``:

    * the pairs with float reduced cost ``r < max(cut, -tol)`` (at most
      ``limit`` kept, ``collected`` counted) and ``violations``, the number
      with ``r < -tol``; ``min_r`` about the smallest reduced cost;
    * ``gap``: the bound (normalised units, rounded up), in its column form:
      for a square (or padded) problem ``sum_j max(0, R_c(j) - min_{i != c(j)}
      R_ij)`` over the columns (the row form of the module docstring with rows
      and columns exchanged: equally valid, and its minima are elementwise, so
      the loop vectorises); when rectangular, ``sum_{j matched} (v_j + R_c(j))
      - sum_j min(0, v_j + min_i R_ij)``, which holds the ``v`` terms;
    * ``pb`` the reduced total of the real rows' pairs, ``pb_err`` a bound on
      its rounding, ``p_signed = sum sp * a_{i,c(i)}``, ``floor_raw =
      sum |a_{i,c(i)}|`` (caller's units).

    Every reduced cost is widened by the bound on its rounding before the minima.
    """
    nreal, m = a.shape
    nrows = u.size
    out_i = np.empty(limit, np.int64)
    out_j = np.empty(limit, np.int64)
    clo = np.full(m, _INF)  # per column: lower bound of min over the other rows
    own_hi = np.full(m, -_INF)  # per matched column: upper bound of its own reduced cost
    own_lo = np.full(m, _INF)
    w = np.empty(m)
    for j in range(m):
        w[j] = sigma * abs(v0[j])
    c = FLOAT_UNIT
    # one subnormal quantum per error bound: underflow of sigma * b (sigma < 1) or of
    # sp * a (|sp| < 1, only when entries are huge), and of c * x itself
    quantum = _TINY * (2.0 + (sigma if abs(sp) != 1.0 else 0.0))
    got = 0
    cnt = 0
    kept = 0
    lim = max(cut, -tol)
    pb = 0.0
    pbc = 0.0
    pb_err = 0.0
    p_signed = 0.0
    psc = 0.0
    floor_raw = 0.0
    bad = False
    for i in range(nrows):
        ui = u[i]
        aui = abs(ui)
        ci = col4row[i]
        if ci < 0 or ci >= m or own_hi[ci] > -_INF:
            bad = True
            continue
        hits = 0
        if i < nreal:
            u0i = u0[i]
            for j in range(m):
                b = bval(a[i, j], sp, u0i, v0[j], sigma)
                r = (b - ui) - v[j]
                hits += r < lim
                t = r - (c * min(3.0 * abs(b) + aui + w[j] + abs(r), 1e300) + quantum)
                t = _INF if j == ci else t
                clo[j] = min(clo[j], t)
            b = bval(a[i, ci], sp, u0i, v0[ci], sigma)
            r = (b - ui) - v[ci]
            e = c * (3.0 * abs(b) + aui + w[ci] + abs(r)) + quantum
            # the reduced total and the user's total (compensated sums)
            tt = pb + b
            if abs(pb) >= abs(b):
                pbc += (pb - tt) + b
            else:
                pbc += (b - tt) + pb
            pb = tt
            pb_err += c * (2.0 * abs(b) + w[ci]) + quantum
            s = sp * a[i, ci]
            tt = p_signed + s
            if abs(p_signed) >= abs(s):
                psc += (p_signed - tt) + s
            else:
                psc += (s - tt) + p_signed
            p_signed = tt
            floor_raw += abs(a[i, ci])
        else:
            for j in range(m):
                r = -ui - v[j]
                hits += r < lim
                t = r - (c * min(abs(r), 1e300) + _TINY)
                t = _INF if j == ci else t
                clo[j] = min(clo[j], t)
            r = -ui - v[ci]
            e = c * abs(r) + _TINY
        own_hi[ci] = r + e
        own_lo[ci] = r - e
        if not (own_hi[ci] < _INF):
            bad = True
        if hits == 0:
            continue
        for j in range(m):
            if i < nreal:
                r = bval(a[i, j], sp, u0[i], v0[j], sigma) - ui - v[j]
            else:
                r = -ui - v[j]
            if r < lim:
                got += 1
                cnt += r < -tol
                if kept < limit:
                    out_i[kept] = i
                    out_j[kept] = j
                    kept += 1
    gap = 0.0
    worst = _INF
    for j in range(m):
        lo = clo[j] - 2.0 * c * abs(clo[j]) if clo[j] < _INF else _INF
        matched = own_hi[j] > -_INF
        worst = min(worst, lo)
        if matched:
            worst = min(worst, own_lo[j])
        if nrows >= m:
            d = own_hi[j] - lo
        elif matched:
            # (v_j + R_own) - min(0, v_j + min_i R_ij), every sum rounded up
            mn = min(own_lo[j], lo)
            d = (v[j] + own_hi[j]) - min(0.0, v[j] + mn) + \
                4.0 * c * (abs(v[j]) + abs(own_hi[j]) + abs(mn))
        else:
            t = v[j] + lo
            d = -t + 4.0 * c * (abs(v[j]) + abs(lo)) if t < 4.0 * c * (abs(v[j]) + abs(lo)) \
                else 0.0
        if d > 0.0:
            gap += d * (1.0 + 2.0 * c) + _TINY
    gap = gap * (1.0 + 4.0 * (m + 4) * c)
    if bad or not (gap < _INF):
        gap = _INF
    return (out_i[:kept], out_j[:kept], cnt, worst, got, gap, pb + pbc, pb_err,
            p_signed + psc, floor_raw)


@njit(cache=True, inline="always")
def _two_sum(x, y):
    s = x + y
    yy = s - x
    return s, (x - (s - yy)) + (y - yy)


@njit(cache=True)
def compensated_scan(a, sp, u0, v0, cap, unit, ucomp, vcomp, col4row):
    """The gap bound with every reduced cost evaluated by error-free transformations.

    The exact reduced entry ``B_ij = (sp a_ij - u0_i) - v0_j`` (caller's units
    times ``sp``) is formed with TwoSum from the caller's own entries (no
    normalised, possibly underflowed, copy), replaced by ``cap`` where it
    exceeds ``cap`` (``inf``: no cap), divided by ``unit`` (a power of two),
    and the dual components ``ucomp[i, :]``, ``vcomp[j, :]`` (their sums are the
    potentials, in ``unit``) are subtracted, again with TwoSum. Rows past
    ``a.shape[0]`` are dummy rows of cost 0. Each reduced cost is known to
    about ``2^-106`` of its terms; the bound on that error widens it as in
    :func:`scan_certificate`.

    Returns ``(gap, pb, p_signed, floor_raw, min_b)``: the row sum of the gap
    bound (``unit``), the reduced total of the real rows' pairs (``unit``), the
    caller's total times ``sp`` and ``sum |a|`` of those pairs, and the
    smallest exact ``B_ij`` over all pairs (caller's units times ``sp``; below
    0 only by the rounding of the column minima).
    """
    nreal, m = a.shape
    nrows = ucomp.shape[0]
    ku = ucomp.shape[1]
    kv = vcomp.shape[1]
    c = FLOAT_UNIT
    gap = 0.0
    pb = 0.0
    pbc = 0.0
    p_signed = 0.0
    floor_raw = 0.0
    min_b = _INF
    inv = 1.0 / unit
    tiny_sp = _TINY if abs(sp) != 1.0 else 0.0
    bad = False
    for i in range(nrows):
        ci = col4row[i]
        if ci < 0:
            bad = True
            continue
        rowmin = _INF
        hi = _INF
        for j in range(m):
            # B_ij = (sp a - u0) - v0 as an unevaluated pair (h, l), |error| <= c * eb
            if i < nreal:
                x = sp * a[i, j]
                if not (x < _INF):
                    if j == ci:
                        bad = True
                    continue
                h, l = _two_sum(x, -u0[i])
                h, e2 = _two_sum(h, -v0[j])
                l = l + e2
                eb = abs(l)
                et = tiny_sp if (x != 0.0 and abs(x) < _MIN_NORMAL) else 0.0
                bv = h + l
                if bv < min_b:
                    min_b = bv
                if h > cap or (h == cap and l > 0.0):
                    h, l, eb, et = cap, 0.0, 0.0, 0.0
            else:
                h, l, eb, et = 0.0, 0.0, 0.0, 0.0
            # scale to the working unit (exact but for underflow), subtract the duals
            hs = h * inv
            ls = l * inv
            ebs = eb * inv
            et = et * inv
            # underflow of the scaling (to a subnormal or to 0): one quantum each
            if (h != 0.0 and abs(hs) < _MIN_NORMAL) or (l != 0.0 and abs(ls) < _MIN_NORMAL):
                et += 2.0 * _TINY
            if eb != 0.0 and ebs < _MIN_NORMAL:
                et += _TINY
            eb = ebs
            if i < nreal and j == ci:
                tt = pb + (hs + ls)
                if abs(pb) >= abs(hs + ls):
                    pbc += (pb - tt) + (hs + ls)
                else:
                    pbc += ((hs + ls) - tt) + pb
                pb = tt
            for k in range(ku):
                hs, e = _two_sum(hs, -ucomp[i, k])
                ls = ls + e
                eb += abs(ls)
            for k in range(kv):
                hs, e = _two_sum(hs, -vcomp[j, k])
                ls = ls + e
                eb += abs(ls)
            r = hs + ls
            err = c * (abs(r) + 2.0 * eb) + et + (_TINY if (eb > 0.0 or r != 0.0) else 0.0)
            if j == ci:
                hi = r + err
            else:
                t = r - err
                if t < rowmin:
                    rowmin = t
        if i < nreal:
            x = sp * a[i, ci]
            p_signed += x
            floor_raw += abs(a[i, ci])
        lo = rowmin - 2.0 * c * abs(rowmin) if rowmin < _INF else _INF
        d = hi - lo
        if not (hi < _INF):
            bad = True
        elif d > 0.0:
            gap += d * (1.0 + 2.0 * c) + _TINY
    gap = gap * (1.0 + 4.0 * (nrows + 4) * c)
    if bad:
        gap = _INF
    return gap, pb + pbc, p_signed, floor_raw, min_b


def rectangular_terms(v, col4row, n, m):
    """``sum_{matched} max(v_j, 0) + sum_{free} max(-v_j, 0)`` (rounded up); 0 when square
    or padded (``col4row`` of length ``m``)."""
    if col4row.size >= m or n == m:
        return 0.0
    used = np.zeros(m, bool)
    used[col4row[:n]] = True
    t = np.where(used, np.maximum(v, 0.0), np.maximum(-v, 0.0))
    return float(math.fsum(t.tolist())) * (1.0 + 4.0 * (m + 2) * FLOAT_UNIT)


@njit(cache=True)
def decide_core(gap, pb, pb_err, p_signed, floor_raw, unit, sp, floor_w):
    """The acceptance rule of the module docstring: ``(ok, bound, tolerance, reduced_total)``
    in the caller's units (working units ``unit`` per caller's unit times ``|sp|``)."""
    scale = unit * abs(sp)
    bound = gap / scale if gap < _INF else _INF
    pb_user = max(pb - pb_err, 0.0) / scale
    p_user = abs(p_signed) / abs(sp)
    rel = min(pb_user, p_user) if p_user < _INF else pb_user
    tol = CERT_RTOL * rel + floor_w * floor_raw
    return bound <= tol, bound, tol, pb / scale


def decide(gap, pb, pb_err, p_signed, floor_raw, unit, sp, verification,
           floor_w=ENTRY_FLOOR) -> Certificate:
    """Accept or refuse a gap bound (see the module docstring): ``gap``, ``pb``, ``pb_err``
    in working units, ``unit`` working units per (caller's unit times ``|sp|``),
    ``p_signed`` and ``floor_raw`` in the caller's units (times ``sp`` for the former).
    The comparison is made in the caller's units, where nothing overflows."""
    ok, bound, tol, pb_user = decide_core(float(gap), float(pb), float(pb_err),
                                          float(p_signed), float(floor_raw), float(unit),
                                          float(sp), float(floor_w))
    return Certificate(bool(ok), float(bound), float(tol), verification, float(pb_user))


def floor_weight(points: bool) -> float:
    """Weight of the acceptance floor: half an ulp of a caller's entry, two ulp of a point
    distance computed from coordinates (its rounding, :func:`._sparse._pcost`)."""
    return 2.0 ** -51 if points else ENTRY_FLOOR


def _as_arrays(prob, col4row, u, v):
    n, m = prob.shape
    col4row = np.ascontiguousarray(col4row, np.int64)
    u = np.ascontiguousarray(u, float)
    v = np.ascontiguousarray(v, float)
    if col4row.size != u.size or v.size != m or col4row.size < n:
        from ..errors import ShapeMismatchError

        raise ShapeMismatchError(
            f"col4row has {col4row.size} entries, u {u.size}, v {v.size}: expected n = {n} "
            f"(or m = {m} with dummy rows) for both and m for v")
    return col4row, u, v


def certify_float(prob, col4row, u, v) -> Certificate:
    """The float64 certificate (rounding errors bounded) of an assignment with duals ``u, v``
    (normalised units; ``col4row``, ``u`` padded with dummy rows or not)."""
    n, m = prob.shape
    col4row, u, v = _as_arrays(prob, col4row, u, v)
    out = scan_certificate(prob.a, prob.sp, prob.u0, prob.v0, prob.sigma, u, v, col4row,
                           -_INF, 1, _INF)
    return decide(out[5], out[6], out[7], out[8], out[9], prob.sigma, prob.sp, "float64")


def certify_compensated(prob, col4row, ucomp, vcomp, unit, cap=_INF) -> Certificate:
    """The compensated certificate (:func:`compensated_scan`): duals as components
    ``ucomp (rows, K)``, ``vcomp (m, K)`` in ``unit`` (caller's units times ``sp`` per
    working unit), costs capped at ``cap`` (same units as the caller's times ``sp``)."""
    n, m = prob.shape
    col4row = np.ascontiguousarray(col4row, np.int64)
    ucomp = np.ascontiguousarray(np.atleast_2d(ucomp.T).T if ucomp.ndim == 1 else ucomp, float)
    vcomp = np.ascontiguousarray(np.atleast_2d(vcomp.T).T if vcomp.ndim == 1 else vcomp, float)
    gap, pb, p_signed, floor_raw, _ = compensated_scan(prob.a, prob.sp, prob.u0, prob.v0,
                                                       float(cap), float(unit), ucomp, vcomp,
                                                       col4row)
    if col4row.size < m and n < m:
        vsum = vcomp.sum(axis=1)
        gap += rectangular_terms(vsum, col4row, n, m) * (1.0 + 2.0 ** -40) + 2.0 ** -1074
    return decide(gap, pb, 0.0, p_signed, floor_raw, 1.0 / unit, prob.sp, "compensated")


def certify(prob, col4row, u, v, compensate: bool = True) -> Certificate:
    """:func:`certify_float`, and where its rounding bounds cannot decide, the same duals
    evaluated error-free (:func:`certify_compensated`).

    First the exact shortcut: when every row reduction was exact (``prob.exact``)
    every exact reduced entry is ``>= 0``, so an assignment whose reduced entries are
    all exactly 0 is optimal with gap 0 (ties: integer, constant, duplicated costs).
    """
    from ._dense import zero_total

    n, m = prob.shape
    c4r = np.ascontiguousarray(col4row[:n], np.int64)
    if prob.exact and n and zero_total(prob.a, prob.sp, prob.u0, prob.v0, c4r):
        return Certificate(True, 0.0, 0.0, "exact", 0.0)
    cert = certify_float(prob, col4row, u, v)
    if cert.ok or not compensate or not np.isfinite(cert.bound):
        return cert
    col4row, u, v = _as_arrays(prob, col4row, u, v)
    comp = certify_compensated(prob, col4row, u, v, 1.0 / prob.sigma)
    return comp if comp.ok or comp.bound < cert.bound else cert
