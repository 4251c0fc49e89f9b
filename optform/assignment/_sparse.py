"""Exact assignment on a sparse candidate graph, certified by a full dual check.

The idea (a standard one for geometric assignment, e.g. the "sparsify then
certify" scheme used for large transport problems): the optimal assignment of
points to points almost only uses short edges. So

1. build a candidate graph: each row's ``k`` cheapest columns and each column's
   ``k`` cheapest rows (k-nearest neighbours when the cost comes from points);
2. solve the assignment exactly on that graph with a shortest augmenting path
   method (Jonker-Volgenant / Crouse, Dijkstra on the sparse graph, numba) that
   also returns the dual potentials ``u`` (rows) and ``v`` (columns);
3. certify against **all** pairs (:mod:`._certify`): a rigorous bound on
   ``total - optimum`` from the duals (every column's own reduced cost against
   the least other one, widened by the rounding), which must be below
   ``1e-12`` of the reduced total plus half an ulp of each entry used;
4. add the violating pairs to the graph and repeat (warm-started) until the
   bound passes; otherwise fall back to an exact dense solve and say so
   (``SparseStats.fallback`` / ``reason``).

Costs are the normalised ones of :mod:`._normalize` (matrices) or come from
centred, power-of-two scaled coordinates (points, :func:`centred_scaled`), so
the answer does not depend on units or offsets. For a rectangular problem
(rows <= columns) the column duals are kept ``v_j <= 0`` with ``v_j = 0`` on
unmatched columns, which is the dual of ``sum_i Q_ij <= 1``.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..errors import SolverError
from ._certify import (
    ADD_TOL,
    FLOAT_UNIT,
    certify,
    decide,
    floor_weight,
    scan_certificate,
)
from ._normalize import bval

__all__ = ["SparseStats", "solve_dense_sparse", "solve_points_sparse", "centred_scaled",
           "exact_dense"]

_INF = np.inf


# --------------------------------------------------------------------------- heap
@njit(cache=True, inline="always")
def _less(hk, hf, a, b):
    return hk[a] < hk[b] or (hk[a] == hk[b] and hf[a] < hf[b])


@njit(cache=True)
def _push(hk, hv, hf, size, key, val, flag):
    pos = size
    hk[pos] = key
    hv[pos] = val
    hf[pos] = flag
    while pos > 0:
        parent = (pos - 1) >> 1
        if _less(hk, hf, pos, parent):
            hk[pos], hk[parent] = hk[parent], hk[pos]
            hv[pos], hv[parent] = hv[parent], hv[pos]
            hf[pos], hf[parent] = hf[parent], hf[pos]
            pos = parent
        else:
            break
    return size + 1


@njit(cache=True)
def _pop(hk, hv, hf, size):
    key = hk[0]
    val = hv[0]
    size -= 1
    hk[0] = hk[size]
    hv[0] = hv[size]
    hf[0] = hf[size]
    pos = 0
    while True:
        left = 2 * pos + 1
        if left >= size:
            break
        best = left
        right = left + 1
        if right < size and _less(hk, hf, right, left):
            best = right
        if _less(hk, hf, best, pos):
            hk[pos], hk[best] = hk[best], hk[pos]
            hv[pos], hv[best] = hv[best], hv[pos]
            hf[pos], hf[best] = hf[best], hf[pos]
            pos = best
        else:
            break
    return key, val, size


# --------------------------------------------------------------------------- solver
@njit(cache=True)
def sap_sparse(n, m, indptr, indices, data, u, v, col4row, row4col, stuck):
    """Shortest augmenting paths on a CSR graph (rows n <= columns m), in place.

    Preconditions: ``data[p] - u[i] - v[j] >= 0`` on every edge, matched edges
    tight. Rows with ``col4row[i] == -1`` are augmented one by one. A row that
    cannot be augmented (Hall's condition fails on the graph) is skipped and the
    rows of its alternating tree are flagged in ``stuck``; returns the number of
    such rows (0: full matching found).
    """
    nnz = indptr[n]
    spc = np.full(m, _INF)
    path = np.full(m, -1, np.int64)
    in_sc = np.zeros(m, np.bool_)
    sr = np.empty(n, np.int64)
    sc = np.empty(m, np.int64)
    touched = np.empty(m, np.int64)
    hk = np.empty(nnz + 1, np.float64)
    hv = np.empty(nnz + 1, np.int64)
    hf = np.empty(nnz + 1, np.int8)
    failures = 0
    for cur in range(n):
        if col4row[cur] >= 0:
            continue
        nsr = 0
        nsc = 0
        nt = 0
        hs = 0
        i = cur
        minval = 0.0
        sink = -1
        while True:
            sr[nsr] = i
            nsr += 1
            ui = u[i]
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                if in_sc[j]:
                    continue
                r = minval + data[p] - ui - v[j]
                if r < spc[j]:
                    if spc[j] == _INF:
                        touched[nt] = j
                        nt += 1
                    spc[j] = r
                    path[j] = i
                    hs = _push(hk, hv, hf, hs, r, j, 0 if row4col[j] < 0 else 1)
            found = False
            d = 0.0
            j = -1
            while hs > 0:
                d, j, hs = _pop(hk, hv, hf, hs)
                if in_sc[j] or d > spc[j]:
                    continue
                found = True
                break
            if not found:
                # reset scratch and report failure
                for t in range(nt):
                    spc[touched[t]] = _INF
                for t in range(nsc):
                    in_sc[sc[t]] = False
                for t in range(nsr):
                    stuck[sr[t]] = True
                failures += 1
                break
            minval = d
            in_sc[j] = True
            sc[nsc] = j
            nsc += 1
            if row4col[j] < 0:
                sink = j
                break
            i = row4col[j]
        if sink < 0:
            continue
        u[cur] += minval
        for t in range(1, nsr):
            i = sr[t]
            u[i] += minval - spc[col4row[i]]
        for t in range(nsc):
            j = sc[t]
            v[j] -= minval - spc[j]
        j = sink
        while True:
            i = path[j]
            row4col[j] = i
            nxt = col4row[i]
            col4row[i] = j
            j = nxt
            if i == cur:
                break
        for t in range(nt):
            spc[touched[t]] = _INF
        for t in range(nsc):
            in_sc[sc[t]] = False
    return failures


@njit(cache=True)
def _row_reduce(n, indptr, indices, data, u, v, col4row, row4col):
    """u_i = min_j (c_ij - v_j) over row i's edges; greedily match a free tight column."""
    for i in range(n):
        best = _INF
        bj = -1
        for p in range(indptr[i], indptr[i + 1]):
            r = data[p] - v[indices[p]]
            if r < best or (r == best and bj >= 0 and row4col[bj] >= 0 and row4col[indices[p]] < 0):
                best = r
                bj = indices[p]
        if bj < 0:
            continue
        u[i] = best
        if row4col[bj] < 0:
            row4col[bj] = i
            col4row[i] = bj


@njit(cache=True)
def _augmenting_row_reduction(n, indptr, indices, data, u, v, col4row, row4col, passes):
    """Jonker-Volgenant augmenting row reduction on a sparse graph (in place).

    Auction-like: a free row takes its cheapest column (reduced cost c - v),
    lowering that column's v so the second cheapest ties, and displaces the
    owner. ``v`` only decreases and only on columns that stay matched, so the
    rectangular dual (v <= 0, v = 0 on unmatched columns) is kept. Afterwards
    every matched row is tight and every row satisfies u_i = min_j c_ij - v_j
    (free rows get that value so the shortest path phase can start).
    """
    free = np.empty(n, np.int64)
    nfree = 0
    for i in range(n):
        if col4row[i] < 0:
            free[nfree] = i
            nfree += 1
    for _ in range(passes):
        if nfree == 0:
            break
        k = 0
        prev = nfree
        nfree = 0
        steps = 0
        limit = 4 * n + 16
        i = -1
        while k < prev or i >= 0:
            if i < 0:
                i = free[k]
                k += 1
            steps += 1
            u1 = _INF
            u2 = _INF
            j1 = -1
            j2 = -1
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                h = data[p] - v[j]
                if h < u2:
                    if h < u1 or (h == u1 and j1 >= 0 and row4col[j1] >= 0 and row4col[j] < 0):
                        u2 = u1
                        j2 = j1
                        u1 = h
                        j1 = j
                    else:
                        u2 = h
                        j2 = j
            if j1 < 0:
                free[nfree] = i
                nfree += 1
                i = -1
                continue
            i0 = row4col[j1]
            strict = u1 < u2 and u2 < _INF
            if strict:
                v[j1] -= u2 - u1
            elif i0 >= 0 and j2 >= 0:
                j1 = j2
                i0 = row4col[j2]
            if i0 >= 0:
                col4row[i0] = -1
            row4col[j1] = i
            col4row[i] = j1
            u[i] = data_lookup(indptr, indices, data, i, j1) - v[j1]
            if i0 >= 0:
                if strict and steps < limit:
                    i = i0
                else:
                    free[nfree] = i0
                    nfree += 1
                    i = -1
            else:
                i = -1
    # free rows: u_i = min_j c_ij - v_j keeps reduced costs non-negative
    for t in range(n):
        if col4row[t] < 0:
            best = _INF
            for p in range(indptr[t], indptr[t + 1]):
                h = data[p] - v[indices[p]]
                if h < best:
                    best = h
            u[t] = best if best < _INF else 0.0


@njit(cache=True)
def data_lookup(indptr, indices, data, i, j):
    for p in range(indptr[i], indptr[i + 1]):
        if indices[p] == j:
            return data[p]
    return _INF


@njit(cache=True)
def _row_min(n, indptr, indices, data, v, u):
    """u_i = min over row i's edges of c_ij - v_j."""
    for i in range(n):
        best = _INF
        for p in range(indptr[i], indptr[i + 1]):
            h = data[p] - v[indices[p]]
            if h < best:
                best = h
        u[i] = best if best < _INF else 0.0


# --------------------------------------------------------------------------- certificates
# --------------------------------------------------------------------------- candidate graphs
@njit(cache=True, inline="always")
def _insert(vals, idx, k, cnt, x, j):
    """Insert (x, j) into the ascending top-k list ``vals[:cnt], idx[:cnt]``; return the new count."""
    if cnt < k:
        pos = cnt
        cnt += 1
    elif x < vals[k - 1]:
        pos = k - 1
    else:
        return cnt
    while pos > 0 and vals[pos - 1] > x:
        vals[pos] = vals[pos - 1]
        idx[pos] = idx[pos - 1]
        pos -= 1
    vals[pos] = x
    idx[pos] = j
    return cnt


@njit(cache=True)
def knn_dense(a, sp, u0, v0, sigma, rows, kr, kc):
    """Each listed row's ``kr`` and each column's ``kc`` smallest finite ``b`` (one pass).

    Only the rows in ``rows`` are scanned (all rows for the first graph; the
    rows to expand later, with ``kc = 0``). Ties go to the lower index. Returns
    ``(row_nb (len(rows), kr), col_nb (m, kc))``, -1 where a list is short.
    The columns' current k-th values sit in one contiguous array, so the
    per-entry test is a streaming compare; lists are only touched on insertion.
    """
    n, m = a.shape
    rnb = np.full((rows.size, kr), -1, np.int64)
    rv = np.empty(max(kr, 1))
    cnb = np.full((m, kc), -1, np.int64)
    cv = np.full((m, max(kc, 1)), _INF)
    cth = np.full(m, _INF)  # k-th smallest so far of each column (inf until kc are seen)
    ccnt = np.zeros(m, np.int64)
    for t in range(rows.size):
        i = rows[t]
        u0i = u0[i]
        cnt = 0
        rth = _INF
        for j in range(m):
            x = bval(a[i, j], sp, u0i, v0[j], sigma)
            if x < rth or (cnt < kr and x < _INF):
                cnt = _insert(rv, rnb[t], kr, cnt, x, j)
                if cnt == kr:
                    rth = rv[kr - 1]
            if kc > 0 and (x < cth[j] or (ccnt[j] < kc and x < _INF)):
                ccnt[j] = _insert(cv[j], cnb[j], kc, ccnt[j], x, i)
                if ccnt[j] == kc:
                    cth[j] = cv[j, kc - 1]
    return rnb, cnb


@njit(cache=True)
def edge_cost_dense(a, sp, u0, v0, sigma, rows, cols):
    out = np.empty(rows.size)
    for t in range(rows.size):
        i = rows[t]
        j = cols[t]
        out[t] = bval(a[i, j], sp, u0[i], v0[j], sigma)
    return out


@njit(cache=True, inline="always")
def _pcost(p, g, i, j, squared):
    """Cost between point i of p and point j of g: the only formula for point costs."""
    s = 0.0
    for k in range(p.shape[1]):
        q = p[i, k] - g[j, k]
        s += q * q
    return s if squared else np.sqrt(s)


@njit(cache=True)
def edge_cost_points(p, g, squared, rows, cols):
    out = np.empty(rows.size)
    for t in range(rows.size):
        out[t] = _pcost(p, g, rows[t], cols[t], squared)
    return out


@njit(cache=True)
def _reduced_row(px, py, pz, gt, d, v, ui, squared, r):
    """Reduced costs of one point against all ``g`` into ``r`` (the :func:`_pcost` formula,
    specialised for d = 1, 2, 3 so the loop vectorises, square root included)."""
    m = gt.shape[1]
    for j in range(m):
        dx = px - gt[0, j]
        s = dx * dx
        if d > 1:
            dy = py - gt[1, j]
            s += dy * dy
        if d > 2:
            dz = pz - gt[2, j]
            s += dz * dz
        r[j] = (s if squared else np.sqrt(s)) - ui - v[j]


@njit(cache=True)
def points_scan(p, g, squared, u, v, col4row, thr, limit, tol):
    """:func:`._certify.scan_certificate` for point costs (the same outputs and bound).

    The costs ``d_ij`` are those of :func:`_pcost` on the scaled points: they
    are the problem's entries (no normalisation rounding), so a reduced cost
    ``r = (d - u_i) - v_j`` carries two roundings. The reduced costs of a row
    are computed in one vectorised loop, the column minima (widened by the
    rounding bound) and the hit count in a second; pairs are collected only on
    rows with a hit.
    """
    n, d = p.shape
    m = g.shape[0]
    gt = np.ascontiguousarray(g.T)
    out_i = np.empty(limit, np.int64)
    out_j = np.empty(limit, np.int64)
    r = np.empty(m)
    clo = np.full(m, _INF)
    own_hi = np.full(m, -_INF)
    own_lo = np.full(m, _INF)
    cnt = 0
    got = 0
    kept = 0
    cut = max(thr, -tol)
    c = FLOAT_UNIT
    tiny = 2.0 ** -1073
    pb = 0.0
    bad = False
    for i in range(n):
        px = p[i, 0]
        py = p[i, 1] if d > 1 else 0.0
        pz = p[i, 2] if d > 2 else 0.0
        ui = u[i]
        aui = abs(ui)
        ci = col4row[i]
        if ci < 0 or own_hi[ci] > -_INF:
            bad = True
            continue
        _reduced_row(px, py, pz, gt, d, v, ui, squared, r)
        hits = 0
        for j in range(m):
            rj = r[j]
            hits += rj < cut
            # |d_ij| <= |r| + |u_i| + |v_j| (1 + 2c): the rounding of r is bounded by
            # c (|d| + |u_i| + |r|) <= c (2 |r| + 2 |u_i| + |v_j|) (1 + 2c)
            t = rj - (c * (1.0 + 4.0 * c) * (2.0 * abs(rj) + 2.0 * aui + abs(v[j])) + tiny)
            t = _INF if j == ci else t
            clo[j] = min(clo[j], t)
        dc = _pcost(p, g, i, ci, squared)
        rc = (dc - ui) - v[ci]
        e = c * (abs(dc) + aui + abs(rc)) + tiny
        own_hi[ci] = rc + e
        own_lo[ci] = rc - e
        pb += dc
        if hits == 0:
            continue
        for j in range(m):
            if r[j] < cut:
                got += 1
                cnt += r[j] < -tol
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
        if n >= m:
            dd = own_hi[j] - lo
        elif matched:
            mn = min(own_lo[j], lo)
            dd = (v[j] + own_hi[j]) - min(0.0, v[j] + mn) + \
                4.0 * c * (abs(v[j]) + abs(own_hi[j]) + abs(mn))
        else:
            t = v[j] + lo
            dd = -t + 4.0 * c * (abs(v[j]) + abs(lo)) if t < 4.0 * c * (abs(v[j]) + abs(lo)) \
                else 0.0
        if dd > 0.0:
            gap += dd * (1.0 + 2.0 * c) + tiny
    gap = gap * (1.0 + 4.0 * (m + 4) * c)
    if bad or not (gap < _INF):
        gap = _INF
    return out_i[:kept], out_j[:kept], cnt, worst, got, gap, pb, 0.0, pb, pb


# --------------------------------------------------------------------------- drivers
class SparseStats:
    """What the sparse solve did (rounds, edges, violations, certificate, fallback)."""

    __slots__ = ("rounds", "edges", "violations", "fallback", "k", "reason", "auction_rounds",
                 "bound", "total", "certified", "deficiency", "cert")

    def __init__(self, k):
        self.rounds = 0
        self.edges = 0
        self.violations = []
        self.fallback = False
        self.k = k
        self.reason = ""
        self.auction_rounds = 0
        self.bound = float("nan")
        self.total = float("nan")
        self.certified = False
        self.deficiency = 0
        self.cert = None

    def to_dict(self):
        return {"rounds": self.rounds, "edges": self.edges, "violations": list(self.violations),
                "fallback": self.fallback, "k": self.k, "reason": self.reason,
                "auction_rounds": self.auction_rounds, "certified_gap": self.bound,
                "certified": self.certified, "knn_deficiency": self.deficiency}


@njit(cache=True)
def _csr_numba(keys, m, n):
    """CSR of sorted keys (numpy sorts them: numba's sort was 40x slower on 70k keys)."""
    out = np.empty(keys.size, np.int64)
    cnt = 0
    prev = -1
    for t in range(keys.size):
        k = keys[t]
        if k != prev:
            out[cnt] = k
            cnt += 1
            prev = k
    out = out[:cnt]
    rows = out // m
    cols = out % m
    indptr = np.zeros(n + 1, np.int64)
    for t in range(cnt):
        indptr[rows[t] + 1] += 1
    for i in range(n):
        indptr[i + 1] += indptr[i]
    return out, rows, cols, indptr


def _csr(keys, m, n):
    """Deduplicated, row-sorted edge keys ``i * m + j`` -> (keys, rows, cols, indptr)."""
    return _csr_numba(np.sort(np.asarray(keys, dtype=np.int64)), m, n)


def _reset(u, v, col4row, row4col):
    u[:] = 0.0
    v[:] = 0.0
    col4row[:] = -1
    row4col[:] = -1


def _solve_loop(n, m, keys, edge_cost, scan, assess_fn, tol, max_rounds, stats, expand,
                use_auction=True, max_edges=None):
    """Solve on the candidate graph, certify against all pairs, add violating pairs, repeat.

    ``edge_cost(rows, cols)`` gives the normalised costs of pairs;
    ``scan(u, v, col4row, limit, thr)`` returns the tuple of
    :func:`._certify.scan_certificate` over the whole problem;
    ``assess_fn(col4row, v, scan_out)`` the :class:`._certify.Certificate`
    it gives; ``expand(rows, kk)`` the keys of the rows'
    ``kk`` cheapest pairs. Returns ``(col4row, u, v)``, or None (the caller
    falls back to an exact dense solve; ``stats.reason`` says why), also as soon
    as the graph holds more than ``max_edges`` pairs (the optimum is not local:
    a dense method is faster than chasing it).
    """
    u = np.zeros(n)
    v = np.zeros(m)
    col4row = np.full(n, -1, np.int64)
    row4col = np.full(m, -1, np.int64)
    first = True
    stuck = np.zeros(n, np.bool_)
    hall = 0
    margin = -tol  # pairs with reduced cost below this are collected by the scans
    for _ in range(max_rounds):
        keys, rows, cols, indptr = _csr(keys, m, n)
        if max_edges is not None and keys.size > max_edges:
            stats.edges = int(keys.size)
            stats.reason = (f"candidate graph grew to {keys.size} pairs (> {max_edges}): "
                            "the optimum is not local")
            return None
        data = edge_cost(rows, cols)
        stats.rounds += 1
        stats.edges = int(keys.size)
        warm = False
        if n == m and use_auction:
            # epsilon-scaling auction on the candidate graph for near-optimal prices
            # (duals), then the exact phase below only repairs what is not tight
            price = -v
            span = float(data.max() - data.min()) if data.size else 0.0
            eps_final = max(span, 1e-300) * 4.0 ** -6
            eps0 = max(span, 1e-300) / 4.0 if first else eps_final * 16.0
            # bid budget ~16 n per scaling phase: a legitimate run on these graphs
            # needs a few n; a bidding war means Hall's condition fails (the exact
            # phase below then finds the blocking rows)
            col, ok_auction = _sparse_auction(n, m, indptr, cols, data, price, eps0, eps_final,
                                              4.0, 16 * n * 7)
            if not ok_auction:
                # bidding war: the rows still bidding and the owners of the columns
                # they fight over (two alternating hops) get more candidates
                free = np.nonzero(col < 0)[0]
                owner = np.full(m, -1, np.int64)
                ok = col >= 0
                owner[col[ok]] = np.nonzero(ok)[0]
                block = free
                for _hop in range(2):
                    nb = np.concatenate([cols[indptr[i]:indptr[i + 1]] for i in block])
                    own = owner[nb]
                    block = np.unique(np.concatenate([block, own[own >= 0]]))
                stats.violations.append(-1)
                hall += 1
                kk = min(m, stats.k * 4 ** hall)
                if kk >= m:
                    extra = np.repeat(block, m) * m + np.tile(np.arange(m), block.size)
                else:
                    extra = expand(block, kk)
                keys = np.concatenate([keys, extra])
                _reset(u, v, col4row, row4col)
                first = True
                continue
            warm = True
            v[:] = -price
            _row_min(n, indptr, cols, data, v, u)
            col4row[:] = col
            cm = edge_cost(np.arange(n), col4row)
            loose = cm - u - v[col4row] > tol
            col4row[loose] = -1
            row4col[:] = -1
            ok = col4row >= 0
            row4col[col4row[ok]] = np.nonzero(ok)[0]
            first = False
            stats.auction_rounds += 1
        if n < m and not first:
            # rectangular: a warm start could free a column with v_j < 0; restart cold
            _reset(u, v, col4row, row4col)
            first = True
        if first:
            _row_reduce(n, indptr, cols, data, u, v, col4row, row4col)
            first = False
        elif not warm:
            # warm start: keep v, lower u_i so every (new) edge is dual feasible;
            # a matched edge that stops being tight is released.
            red = data - v[cols]
            umin = np.full(n, np.inf)
            np.minimum.at(umin, rows, red)
            lowered = umin < u
            u[lowered] = umin[lowered]
            idx = np.nonzero(col4row >= 0)[0]
            cm = edge_cost(idx, col4row[idx])
            rel = idx[cm - u[idx] - v[col4row[idx]] > tol]
            row4col[col4row[rel]] = -1
            col4row[rel] = -1
        _augmenting_row_reduction(n, indptr, cols, data, u, v, col4row, row4col, 2)
        stuck[:] = False
        fail = sap_sparse(n, m, indptr, cols, data, u, v, col4row, row4col, stuck)
        if fail > 0:
            # Hall's condition fails on the candidate graph: give the rows of the
            # stuck alternating trees more columns and go again (warm).
            stats.violations.append(-1)
            tr = np.nonzero(stuck)[0]
            hall += 1
            kk = min(m, stats.k * 4 ** hall)
            if kk >= m:
                if tr.size * m > 64 * n * 8:
                    stats.reason = f"no full matching in the candidate graph ({fail} rows stuck)"
                    return None
                extra = np.repeat(tr, m) * m + np.tile(np.arange(m), tr.size)
            else:
                extra = expand(tr, kk)  # the stuck rows' kk cheapest columns
            keys = np.concatenate([keys, extra])
            continue
        limit = max(128 * n, 1024)
        out = scan(u, v, col4row, limit, margin)
        if out[4] > limit and margin > -tol:
            out = scan(u, v, col4row, limit, -tol)
        vi, vj, cnt, min_r = out[:4]
        cert = assess_fn(col4row, v, out)
        stats.violations.append(int(cnt))
        stats.cert = cert
        stats.bound, stats.total = cert.bound, cert.reduced_total
        if cert.ok:
            stats.certified = True
            return col4row, u, v
        if cnt == 0:
            stats.reason = (f"certificate bound {cert.bound:.3g} above the tolerance "
                            f"{cert.tolerance:.3g} with no violated pair left")
            return None
        # more violated pairs than kept (the duals of sparsely connected columns can be
        # far off at first): the kept ones are added and the next round sees the rest;
        # the edge budget decides when this stops paying
        if stats.rounds >= 2 and min_r < 0:
            # the duals keep moving by about |min_r|: the next scan also collects the
            # pairs within |min_r| of violating, so rounds do not chase them one by one
            margin = -min_r
        keys = np.concatenate([keys, vi * m + vj])
    stats.reason = f"no certificate after {max_rounds} rounds"
    return None


def exact_dense(prob, groups=None):
    """The exact dense solver on a Normalised problem: ``(col4row, u, v)``.

    Rows that come in groups of identical rows (``groups`` from
    :func:`._dense.row_groups`, found here when the greedy zero matching leaves
    work and row minima repeat) are solved as one source each
    (:func:`._dense.group_sap`); otherwise augmenting row reduction and shortest
    augmenting paths (:func:`._dense.dense_arr`, :func:`._dense.dense_sap`).
    """
    from ._dense import (
        ARR_PASSES,
        GROUP_MIN_FREE,
        GROUP_MIN_ROWS,
        dense_arr,
        dense_sap,
        grouped_dense,
        repeated_minima,
        row_groups,
    )

    n, m = prob.shape
    if groups is None and n - prob.matched > GROUP_MIN_FREE * n and n >= GROUP_MIN_ROWS and \
            repeated_minima(prob.u0):
        groups = row_groups(prob)
    if groups is not None:
        out = grouped_dense(prob, groups)
        if out is not None:
            return out
    u = np.zeros(n)
    v = np.zeros(m)
    col4row = prob.col4row.copy()
    row4col = prob.row4col.copy()
    args = (*prob.lazy(), u, v, col4row, row4col)
    dense_arr(*args, ARR_PASSES)
    bad = dense_sap(*args)
    if bad >= 0:  # pragma: no cover - feasibility was checked by normalise
        raise SolverError("no full matching (the feasibility check should have caught this)")
    return col4row, u, v


def first_graph(prob, k):
    """Keys ``i * m + j`` of each row's and each column's ``k`` smallest normalised costs,
    plus the greedy zero matching of the normalisation."""
    n, m = prob.shape
    kk = min(k, m)
    rnb, cnb = knn_dense(prob.a, prob.sp, prob.u0, prob.v0, prob.sigma, np.arange(n), kk,
                         min(k, n))
    ri = np.repeat(np.arange(n), kk)
    rk = rnb.ravel()
    ci = cnb.ravel()
    cj = np.repeat(np.arange(m), cnb.shape[1])
    gm = prob.col4row >= 0
    return np.concatenate([ri[rk >= 0] * m + rk[rk >= 0], ci[ci >= 0] * m + cj[ci >= 0],
                           np.nonzero(gm)[0] * m + prob.col4row[gm]])


def solve_dense_sparse(prob, k=16, max_rounds=10, keys=None, max_edges=None, fallback=None):
    """Optimal assignment of a Normalised dense problem via candidate graph + certificate.

    The graph: :func:`first_graph` (or ``keys``), at most ``max_edges`` pairs.
    When no certificate is had the problem is solved by ``fallback(prob)``
    (default the exact dense solver :func:`._dense.dense_sap`; both certified)
    and ``stats.fallback`` is set. Returns ``(col4row, u, v, stats)``.
    """
    n, m = prob.shape
    stats = SparseStats(k)
    a, sp, u0, v0, sigma = prob.a, prob.sp, prob.u0, prob.v0, prob.sigma
    if keys is None:
        keys = first_graph(prob, k)
    tol = ADD_TOL * prob.bmax

    def edge_cost(rows, cols):
        return edge_cost_dense(a, sp, u0, v0, sigma, rows, cols)

    def scan(u, v, col4row, limit, thr):
        return scan_certificate(a, sp, u0, v0, sigma, u, v, col4row, thr, limit, tol)

    def assess_fn(col4row, v, out):
        return decide(out[5], out[6], out[7], out[8], out[9], sigma, sp, "float64")

    def expand(tr, kk):
        nb, _ = knn_dense(a, sp, u0, v0, sigma, np.asarray(tr, np.int64), kk, 0)
        ok = nb >= 0
        return (np.repeat(tr, kk) * m + nb.ravel())[ok.ravel()]

    res = _solve_loop(n, m, keys, edge_cost, scan, assess_fn, tol, max_rounds, stats, expand,
                      max_edges=max_edges)
    if res is None:
        stats.fallback = True
        col4row, u, v = (fallback or exact_dense)(prob)
        stats.cert = None
        return col4row, u, v, stats
    col4row, u, v = res
    return col4row, u, v, stats


def centred_scaled(p, g):
    """Both point sets shifted by the centre of their common bounding box and scaled by a
    power of two so that every coordinate lies in (-1, 1): ``(p', g', scale)``.

    Distances are translation invariant and the shift of nearby coordinates is
    exact (Sterbenz), so ``|p'_i - g'_j| = |p_i - g_j| * scale`` up to one
    rounding, without the cancellation of ``|p|^2 + |q|^2 - 2 p.q`` at large offsets.
    """
    both_lo = np.minimum(p.min(axis=0), g.min(axis=0))
    both_hi = np.maximum(p.max(axis=0), g.max(axis=0))
    centre = both_lo + (both_hi - both_lo) * 0.5
    pc = p - centre
    gc = g - centre
    ext = float(max(np.abs(pc).max(), np.abs(gc).max()))
    scale = 1.0 if ext == 0.0 else 2.0 ** min(-math.frexp(ext)[1], 1000)
    return np.ascontiguousarray(pc * scale), np.ascontiguousarray(gc * scale), scale


def deficiency(n, m, keys):
    """Rows a maximum matching of the candidate graph (edge keys ``i * m + j``) leaves free."""
    from ._bottleneck import hopcroft_karp

    keys, _, cols, indptr = _csr(keys, m, n)
    col4row = np.full(n, -1, np.int64)
    row4col = np.full(m, -1, np.int64)
    return int(n - hopcroft_karp(n, m, indptr, cols, col4row, row4col))


def solve_points_sparse(p, g, squared=False, k=None, max_rounds=10, local_only=False,
                        max_edges=None, fallback=None, check_size=None):
    """Optimal assignment of points ``p`` (n, d) to points ``g`` (m, d), n <= m.

    Cost ``|p_i - g_j|`` (or squared), computed from centred, power-of-two
    scaled coordinates (:func:`centred_scaled`). Candidate graph from k-d
    trees; default ``k`` 16 (Euclidean) or 24 (squared: the optimum is more
    local, so a larger first graph saves certificate rounds). The certificate
    scans all ``n m`` pairs. When it cannot be had the dense cost matrix of
    the scaled points is solved exactly (``stats.fallback``). Returns
    ``(col4row, u, v, stats, scale)`` with ``u, v`` in scaled cost units
    (cost units times ``scale`` or ``scale**2``). With ``local_only``, returns
    None at once when the first graph lacks a full matching by more than
    ``n / 8`` rows (the optimum is not local: the caller solves the dense
    matrix instead). ``max_edges`` and ``fallback(prob)`` (on the Normalised
    dense matrix of the scaled points) are as for :func:`solve_dense_sparse`.
    """
    if k is None:
        k = 24 if squared else 16
    from scipy.spatial import cKDTree

    n, m = p.shape[0], g.shape[0]
    stats = SparseStats(k)
    ps, gs, scale = centred_scaled(np.asarray(p, float), np.asarray(g, float))
    d = ps.shape[1]
    # normalised cost scale: the largest possible cost (coordinates in (-1, 1))
    bmax = 4.0 * d if squared else 2.0 * np.sqrt(d)
    tol = ADD_TOL * bmax
    kr = min(k, m)
    kc = min(k, n)
    tree = cKDTree(gs)
    _, nr = tree.query(ps, k=kr)
    _, nc = cKDTree(ps).query(gs, k=kc)
    nr = np.asarray(nr, np.int64).reshape(n, kr)
    nc = np.asarray(nc, np.int64).reshape(m, kc)
    keys = np.concatenate([np.repeat(np.arange(n), kr) * m + nr.ravel(),
                           nc.ravel() * m + np.repeat(np.arange(m), kc)])
    if local_only:
        stats.deficiency = deficiency(n, m, keys)
        if stats.deficiency > n // 8:
            return None

    def edge_cost(rows, cols):
        return edge_cost_points(ps, gs, squared, np.asarray(rows, np.int64),
                                np.asarray(cols, np.int64))

    def scan(u, v, col4row, limit, thr):
        return points_scan(ps, gs, squared, u, v, col4row, thr, limit, tol)

    def assess_fn(col4row, v, out):
        return decide(out[5], out[6], out[7], out[8], out[9], 1.0, 1.0, "float64",
                      floor_weight(True))

    def expand(tr, kk):
        _, nb = tree.query(ps[tr], k=kk)
        return np.repeat(tr, kk) * m + np.asarray(nb, np.int64).reshape(tr.size, kk).ravel()

    res = _solve_loop(n, m, keys, edge_cost, scan, assess_fn, tol, max_rounds, stats, expand,
                      max_edges=max_edges)
    if res is None:
        from scipy.spatial.distance import cdist

        from ._normalize import normalise

        stats.fallback = True
        if check_size is not None:
            check_size()
        prob = normalise(cdist(ps, gs, "sqeuclidean" if squared else "euclidean"))
        col4row, u, v = (fallback or exact_dense)(prob)
        cert = certify(prob, col4row, u, v)
        if not cert.ok:
            from ._exact import refine

            col4row, cert, _ = refine(prob, col4row)
        stats.cert = cert
        stats.certified = cert.ok
        stats.bound, stats.total = cert.bound, cert.reduced_total
        return col4row[:n], None, None, stats, scale
    col4row, u, v = res
    return col4row, u, v, stats, scale


@njit(cache=True)
def _sparse_auction(n, m, indptr, indices, data, price, eps0, eps_final, factor, max_bids):
    """Epsilon-scaling forward auction on a CSR graph (minimise cost); prices in place.

    Returns ``(col, ok)``: the column of each row, and False when the bid budget
    ran out (a bidding war: no full matching in the graph; ``col`` then holds the
    partial assignment, -1 for the rows still bidding). Used only to get good
    duals for the exact shortest-path phase.
    """
    owner = np.full(m, -1, np.int64)
    col = np.full(n, -1, np.int64)
    stack = np.empty(n, np.int64)
    eps = eps0
    bids = 0
    while True:
        owner[:] = -1
        col[:] = -1
        top = n
        for t in range(n):
            stack[t] = n - 1 - t
        while top > 0:
            top -= 1
            i = stack[top]
            best = _INF
            second = _INF
            bj = -1
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                val = data[p] + price[j]
                if val < best:
                    second = best
                    best = val
                    bj = j
                elif val < second:
                    second = val
            if bj < 0:
                return col, False
            if second == _INF:
                second = best + eps0 * 4.0
            price[bj] += second - best + eps
            bids += 1
            if bids > max_bids:
                col[i] = -1  # the row in hand is still unassigned
                return col, False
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
    return col, True
