"""Exact assignment on a sparse candidate graph, certified by a full dual check.

The idea (a standard one for geometric assignment, e.g. the "sparsify then
certify" scheme used for large transport problems): the optimal assignment of
points to points almost only uses short edges. So

1. build a candidate graph: each row's ``k`` cheapest columns and each column's
   ``k`` cheapest rows (k-nearest neighbours when the cost comes from points);
2. solve the assignment exactly on that graph with a shortest augmenting path
   method (Jonker-Volgenant / Crouse, Dijkstra on the sparse graph, numba) that
   also returns the dual potentials ``u`` (rows) and ``v`` (columns);
3. check the reduced costs ``c_ij - u_i - v_j >= -tol`` over **all** pairs
   (LP duality: a primal matching and a dual-feasible ``(u, v)`` with equal
   objectives certify optimality on the dense problem);
4. add the violating pairs to the graph and repeat (warm-started) until none
   is left; fall back to the dense solver when it does not pay.

For a rectangular problem (rows <= columns) the column duals are kept
``v_j <= 0`` with ``v_j = 0`` on unmatched columns, which is the dual of
``sum_i Q_ij <= 1``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["SparseStats", "solve_dense_sparse", "solve_points_sparse"]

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


# --------------------------------------------------------------------------- certificates
@njit(cache=True)
def _violations_dense(cost, u, v, tol, limit):
    n, m = cost.shape
    out_i = np.empty(limit, np.int64)
    out_j = np.empty(limit, np.int64)
    cnt = 0
    worst = 0.0
    for i in range(n):
        ui = u[i]
        for j in range(m):
            r = cost[i, j] - ui - v[j]
            if r < -tol:
                if r < worst:
                    worst = r
                if cnt < limit:
                    out_i[cnt] = i
                    out_j[cnt] = j
                cnt += 1
    return out_i[: min(cnt, limit)], out_j[: min(cnt, limit)], cnt, worst


@njit(cache=True)
def _violations_points(p, g, squared, u, v, tol, limit):
    n, d = p.shape
    m = g.shape[0]
    out_i = np.empty(limit, np.int64)
    out_j = np.empty(limit, np.int64)
    cnt = 0
    worst = 0.0
    for i in range(n):
        ui = u[i]
        for j in range(m):
            s = 0.0
            for k in range(d):
                t = p[i, k] - g[j, k]
                s += t * t
            c = s if squared else np.sqrt(s)
            r = c - ui - v[j]
            if r < -tol:
                if r < worst:
                    worst = r
                if cnt < limit:
                    out_i[cnt] = i
                    out_j[cnt] = j
                cnt += 1
    return out_i[: min(cnt, limit)], out_j[: min(cnt, limit)], cnt, worst


@njit(cache=True)
def _knn_rows(cost, k):
    """Indices of the k smallest finite entries of each row (ties by index)."""
    n, m = cost.shape
    out = np.full((n, k), -1, np.int64)
    bv = np.empty(k)
    for i in range(n):
        cnt = 0
        for j in range(m):
            c = cost[i, j]
            if c == _INF:
                continue
            if cnt < k:
                pos = cnt
                cnt += 1
            elif c < bv[k - 1]:
                pos = k - 1
            else:
                continue
            while pos > 0 and bv[pos - 1] > c:
                bv[pos] = bv[pos - 1]
                out[i, pos] = out[i, pos - 1]
                pos -= 1
            bv[pos] = c
            out[i, pos] = j
    return out


# --------------------------------------------------------------------------- drivers
class SparseStats:
    """What the sparse solve did (rounds, edges, violations, fallback)."""

    __slots__ = ("rounds", "edges", "violations", "fallback", "k", "reason")

    def __init__(self, k):
        self.rounds = 0
        self.edges = 0
        self.violations = []
        self.fallback = False
        self.k = k
        self.reason = ""

    def as_dict(self):
        return {"rounds": self.rounds, "edges": self.edges, "violations": list(self.violations),
                "fallback": self.fallback, "k": self.k, "reason": self.reason}


def _csr(keys, m, n):
    keys = np.unique(keys)
    rows = keys // m
    cols = keys % m
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return keys, rows, cols, indptr


def _solve_loop(n, m, keys, edge_cost, violations, tol, max_rounds, stats):
    """Solve on the candidate graph, certify, add violating pairs, repeat.

    ``edge_cost(rows, cols)`` gives costs of pairs; ``violations(u, v, limit)``
    returns (i, j, count, worst). Returns (col4row, u, v) or None (fallback).
    """
    u = np.zeros(n)
    v = np.zeros(m)
    col4row = np.full(n, -1, np.int64)
    row4col = np.full(m, -1, np.int64)
    first = True
    stuck = np.zeros(n, np.bool_)
    for _ in range(max_rounds):
        keys, rows, cols, indptr = _csr(keys, m, n)
        data = edge_cost(rows, cols)
        stats.rounds += 1
        stats.edges = int(keys.size)
        if n < m and not first:
            # rectangular: a warm start could free a column with v_j < 0; restart cold
            u[:] = 0.0
            v[:] = 0.0
            col4row[:] = -1
            row4col[:] = -1
            first = True
        if first:
            _row_reduce(n, indptr, cols, data, u, v, col4row, row4col)
            first = False
        else:
            # warm start: keep v, lower u_i so every (new) edge is dual feasible;
            # a matched edge that stops being tight is released.
            red = data - v[cols]
            umin = np.full(n, np.inf)
            np.minimum.at(umin, rows, red)
            lowered = umin < u
            u[lowered] = umin[lowered]
            matched = col4row >= 0
            loose = np.zeros(n, bool)
            idx = np.nonzero(matched)[0]
            # cost of the matched edge
            cm = edge_cost(idx, col4row[idx])
            loose[idx] = cm - u[idx] - v[col4row[idx]] > tol
            rel = np.nonzero(loose)[0]
            row4col[col4row[rel]] = -1
            col4row[rel] = -1
        _augmenting_row_reduction(n, indptr, cols, data, u, v, col4row, row4col, 2)
        stuck[:] = False
        fail = sap_sparse(n, m, indptr, cols, data, u, v, col4row, row4col, stuck)
        if fail > 0:
            # Hall's condition fails on the candidate graph: give the rows of the
            # stuck alternating trees every column and go again (warm).
            stats.violations.append(-1)
            tr = np.nonzero(stuck)[0]
            size = tr.size
            if size * m > 64 * n * 8:
                stats.reason = f"no full matching in the candidate graph ({fail} rows stuck)"
                return None
            keys = np.concatenate([keys, (np.repeat(tr, m) * m + np.tile(np.arange(m), size))])
            continue
        limit = max(64 * n, 1024)
        vi, vj, cnt, _worst = violations(u, v, limit)
        stats.violations.append(int(cnt))
        if cnt == 0:
            return col4row, u, v
        if cnt > limit:
            stats.reason = f"{cnt} violations"
            return None
        keys = np.concatenate([keys, vi * m + vj])
    stats.reason = f"no certificate after {max_rounds} rounds"
    return None


def _tolerance(scale):
    return 1e-11 * (1.0 + scale)


def solve_dense_sparse(cost, k=16, max_rounds=10, fallback=None):
    """Optimal assignment of a dense (n <= m) cost matrix via candidate graph + certificate.

    ``cost`` is float64, C-contiguous, NaN/-inf free (+inf = forbidden). Returns
    ``(col4row, u, v, stats)``; on fallback calls ``fallback(cost)`` for col4row.
    """
    n, m = cost.shape
    stats = SparseStats(k)
    kk = min(k, m)
    fin = cost[np.isfinite(cost)]
    scale = float(np.max(np.abs(fin))) if fin.size else 0.0
    tol = _tolerance(scale)
    nr = _knn_rows(cost, kk)
    nc = _knn_rows(np.ascontiguousarray(cost.T), min(k, n))
    ri = np.repeat(np.arange(n), kk)
    rk = nr.ravel()
    ok = rk >= 0
    ci = nc.ravel()
    cj = np.repeat(np.arange(m), min(k, n))
    ok2 = ci >= 0
    keys = np.concatenate([ri[ok] * m + rk[ok], ci[ok2] * m + cj[ok2]])

    def edge_cost(rows, cols):
        return cost[rows, cols]

    def violations(u, v, limit):
        return _violations_dense(cost, u, v, tol, limit)

    res = _solve_loop(n, m, keys, edge_cost, violations, tol, max_rounds, stats)
    if res is None:
        stats.fallback = True
        return fallback(cost), None, None, stats
    col4row, u, v = res
    return col4row, u, v, stats


def solve_points_sparse(p, g, squared=False, k=16, max_rounds=10, fallback=None):
    """Optimal assignment of points ``p`` (n, d) to points ``g`` (m, d), n <= m.

    Cost ``|p_i - g_j|`` (or squared). Candidate graph from k-d trees.
    Returns ``(col4row, u, v, stats)``.
    """
    from scipy.spatial import cKDTree

    n, m = p.shape[0], g.shape[0]
    stats = SparseStats(k)
    p = np.ascontiguousarray(p, dtype=float)
    g = np.ascontiguousarray(g, dtype=float)
    ext = max(np.ptp(p, axis=0).max() if n else 0.0, np.ptp(g, axis=0).max() if m else 0.0)
    ext += float(max(np.abs(p).max() if n else 0.0, np.abs(g).max() if m else 0.0))
    scale = ext * ext if squared else ext
    tol = _tolerance(scale)
    kr = min(k, m)
    kc = min(k, n)
    _, nr = cKDTree(g).query(p, k=kr)
    _, nc = cKDTree(p).query(g, k=kc)
    nr = np.asarray(nr, np.int64).reshape(n, kr)
    nc = np.asarray(nc, np.int64).reshape(m, kc)
    keys = np.concatenate([np.repeat(np.arange(n), kr) * m + nr.ravel(),
                           nc.ravel() * m + np.repeat(np.arange(m), kc)])

    def edge_cost(rows, cols):
        diff = p[rows] - g[cols]
        s = np.einsum("ij,ij->i", diff, diff)
        return s if squared else np.sqrt(s)

    def violations(u, v, limit):
        return _violations_points(p, g, squared, u, v, tol, limit)

    res = _solve_loop(n, m, keys, edge_cost, violations, tol, max_rounds, stats)
    if res is None:
        stats.fallback = True
        return fallback(), None, None, stats
    col4row, u, v = res
    return col4row, u, v, stats
