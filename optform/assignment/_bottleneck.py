"""Bottleneck assignment: minimise the longest trip, then the total among those.

Two exact searches for the bottleneck value ``t*`` (the smallest ``t`` such
that the pairs with ``d_ij <= t`` still admit a full matching), chosen by
where the optimum lies; then, among the matchings whose longest trip is
``t*``, the cheapest in total (lexicographic bottleneck / sum), so the answer
is well defined when many matchings share the bottleneck.

On a matrix (:func:`bottleneck_assignment`), and for points whose optimum is
not local: minimax augmenting paths on the dense matrix (:func:`dense_threshold`,
Derigs & Zimmermann 1978), then the tie-break as one dense assignment with
the pairs above ``t*`` forbidden, by the fastest exact method for it
(:mod:`._lsap`: the auction for clustered or separated points), certified.

For points whose optimum is local (a maximum matching of the k-nearest graph
leaves at most an eighth of the rows free), candidate graphs without a
matrix:

1. the k-nearest graph (each row's and each column's ``k`` smallest ``d``,
   from k-d trees) gives, by bisection over its sorted distinct values with
   a bipartite matching per test (Hopcroft-Karp, warm-started), a
   bottleneck value ``t_k >= t*`` (a full matching of a subgraph is a full
   matching);
2. *all* pairs with ``d_ij <= t_k`` (a k-d tree range query) then contain
   every pair a bottleneck-optimal matching can use, and the same search on
   them is exact; the tie-break runs on the graph ``d <= t*`` (an auction's
   prices, then exact shortest augmenting paths).

Lower bound: every row (and, when square, every column) needs one of its
pairs, so ``t* >= max_i min_j d_ij``; the searches start there. Points on a
line (d = 1, as many slots as vehicles) need no search: the sorted matching
is optimal for the bottleneck and for every convex sum (Euclidean, squared).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..errors import InfeasibleError

__all__ = ["bottleneck_assignment", "bottleneck_points", "sorted_matching_1d"]

_INF = np.inf
_K = 16
#: Below this many pairs ``bottleneck_points`` works on the distance matrix directly.
_SMALL = 512 * 512
#: Up to this many pairs (128 MiB) it does so when the optimum is not local: a maximum
#: matching of the k-nearest graph leaves more than ``_NONLOCAL`` of the rows free.
_DENSE_MAX = 1 << 24
_NONLOCAL = 1 / 8


@njit(cache=True)
def _dist_matrix(p, g):
    """Euclidean distances by the formula of :func:`._sparse._pcost` (coordinate differences)."""
    n, d = p.shape
    m = g.shape[0]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(d):
                q = p[i, k] - g[j, k]
                s += q * q
            out[i, j] = np.sqrt(s)
    return out


@njit(cache=True)
def hopcroft_karp(n, m, indptr, indices, col4row, row4col):
    """Maximum matching of a bipartite CSR graph (rows n, columns m), in place; its size.

    Starts from the (valid) matching in ``col4row`` / ``row4col``: phases of a
    BFS from the free rows that layers the graph, then vertex-disjoint shortest
    augmenting paths found by iterative DFS (Hopcroft & Karp 1973,
    O(E sqrt(V))). Written here because scipy's ``maximum_bipartite_matching``
    took seconds per call on the dense, structured graphs of a threshold
    search (points on a line, 600 x 600).
    """
    big = n + 1
    dist = np.empty(n, np.int64)
    queue = np.empty(n, np.int64)
    ptr = np.empty(n, np.int64)
    stack = np.empty(n, np.int64)
    cstack = np.empty(n, np.int64)
    size = 0
    for i in range(n):
        if col4row[i] >= 0:
            size += 1
    while True:
        head = 0
        tail = 0
        for i in range(n):
            if col4row[i] < 0:
                dist[i] = 0
                queue[tail] = i
                tail += 1
            else:
                dist[i] = big
        limit = big
        while head < tail:
            i = queue[head]
            head += 1
            if dist[i] >= limit:
                continue
            for p in range(indptr[i], indptr[i + 1]):
                i2 = row4col[indices[p]]
                if i2 < 0:
                    if limit == big:
                        limit = dist[i] + 1
                elif dist[i2] == big:
                    dist[i2] = dist[i] + 1
                    queue[tail] = i2
                    tail += 1
        if limit == big:
            return size
        for i in range(n):
            ptr[i] = indptr[i]
        for r in range(n):
            if col4row[r] >= 0 or dist[r] != 0:
                continue
            top = 0
            stack[0] = r
            while top >= 0:
                i = stack[top]
                if ptr[i] == indptr[i + 1]:
                    dist[i] = big  # dead end for this phase
                    top -= 1
                    continue
                j = indices[ptr[i]]
                ptr[i] += 1
                i2 = row4col[j]
                if i2 < 0:
                    if dist[i] + 1 != limit:
                        continue
                    cstack[top] = j
                    for t in range(top + 1):  # augment along the stack
                        ii = stack[t]
                        jj = cstack[t]
                        col4row[ii] = jj
                        row4col[jj] = ii
                    size += 1
                    break
                if dist[i2] == dist[i] + 1:
                    cstack[top] = j
                    top += 1
                    stack[top] = i2


def dense_threshold(d):
    """The bottleneck value of a dense ``(n, m)`` matrix (``n <= m``, ``+inf`` forbidden):
    the least ``t`` such that the pairs ``d <= t`` hold a full matching.

    Minimax augmenting paths (Derigs & Zimmermann, "An augmenting path method
    for solving linear bottleneck assignment problems", Computing 1978): rows
    first take their cheapest column while it is free (a matching whose
    longest pair is least for its rows); then each free row is matched along
    the augmenting path whose longest new pair is least, found by Dijkstra's
    method with ``max`` in place of ``+`` (pairs below the current value ``B``
    count as ``B``), and ``B`` rises to that path's value. If ``M`` is a
    least-bottleneck matching of its rows, the augmented one is least for its
    rows too (any matching of them, against ``M``, holds an augmenting path
    from the new row whose new pairs are its own), so the last ``B`` is the
    optimum. Starting ``B`` at the lower bound ``max_i min_j d_ij`` (and, when
    square, ``max_j min_i d_ij``) changes nothing and saves searching below
    it. About one dense shortest-path solve: 2-8x faster than bisection over
    the entries with a bipartite matching per test (measured at N = 2000).
    Returns ``(t, col4row, pops)``; ``(None, None, pops)`` when no full
    matching avoids the forbidden pairs.
    """
    n, m = d.shape
    fin = np.isfinite(d)
    if not fin.any(axis=1).all():
        return None, None, 0
    lb = float(np.where(fin, d, _INF).min(axis=1).max())
    if n == m:
        lb = max(lb, float(np.where(fin, d, _INF).min(axis=0).max()))
    col4row, t, pops = minimax_sap(d, lb)
    if t < 0:
        return None, None, pops
    return float(t), col4row, pops


@njit(cache=True)
def minimax_sap(d, lb):
    """The kernel of :func:`dense_threshold`: ``(col4row, t, pops)``, ``t = -1`` when a row
    cannot be matched."""
    n, m = d.shape
    col4row = np.full(n, -1, np.int64)
    row4col = np.full(m, -1, np.int64)
    for i in range(n):
        best = _INF
        bj = -1
        for j in range(m):
            if d[i, j] < best:
                best = d[i, j]
                bj = j
        if bj >= 0 and row4col[bj] < 0:
            col4row[i] = bj
            row4col[bj] = i
    b = lb
    lab = np.empty(m)
    path = np.full(m, -1, np.int64)
    sc = np.zeros(m, np.bool_)
    scl = np.empty(m, np.int64)
    pops = 0
    for cur in range(n):
        if col4row[cur] >= 0:
            continue
        lab[:] = _INF
        nsc = 0
        i = cur
        cl = b
        sink = -1
        while sink < 0:
            for j in range(m):  # relax: the path's longest pair through row i
                x = d[i, j]
                c = cl if x < cl else x
                if c < lab[j] and not sc[j]:
                    lab[j] = c
                    path[j] = i
            lowest = _INF
            jj = -1
            for j in range(m):  # the least label not yet scanned; ties to a free column
                s = lab[j]
                if not sc[j] and (s < lowest or (s == lowest and row4col[j] < 0
                                                  and row4col[jj] >= 0)):
                    lowest = s
                    jj = j
            if jj < 0 or lowest == _INF:
                return col4row, -1.0, pops
            pops += 1
            sc[jj] = True
            scl[nsc] = jj
            nsc += 1
            if row4col[jj] < 0:
                sink = jj
            else:
                i = row4col[jj]
                cl = lowest
        if lab[sink] > b:
            b = lab[sink]
        for t in range(nsc):
            sc[scl[t]] = False
        j = sink
        while True:
            i = path[j]
            row4col[j] = i
            nxt = col4row[i]
            col4row[i] = j
            j = nxt
            if i == cur:
                break
    return col4row, b, pops


def dense_bottleneck(d, c=None, stats=None):
    """Lexicographic bottleneck assignment of a dense matrix: the least longest trip
    (:func:`dense_threshold`), then the least total ``c`` (default ``d``) among the
    matchings that achieve it, solved as one dense assignment whose pairs above the
    threshold are forbidden, by the fastest exact method for it and certified
    (:func:`._lsap.solve_lsap`'s machinery: the auction where the optimum is not local,
    as for clustered points). Returns ``(col4row, t, info)``."""
    from ._lsap import _solve
    from ._normalize import normalise

    n, m = d.shape
    info = {} if stats is None else stats
    t, _, pops = dense_threshold(d)
    info["minimax_pops"] = pops
    if t is None:
        raise InfeasibleError("cost matrix is infeasible: forbidden pairs leave no full matching")
    tb = d if c is None else c
    cost = np.where(d <= t, tb, _INF)
    info["exact_edges"] = int(np.count_nonzero(d <= t))
    prob = normalise(cost, feasible=True)  # the threshold test found a full matching
    col4row, used, cert, fallback, reason = _solve(prob, "auto", None, info, False)
    info["tiebreak_method"] = used
    info["tiebreak_gap_bound"] = float(cert.bound) if cert is not None else float("nan")
    info["tiebreak_certified"] = bool(cert is not None and cert.ok)
    info["threshold"] = t
    return np.asarray(col4row, np.int64), t, info


@njit(cache=True)
def data_at(indptr, cols, data, col4row):
    """The value of each row's edge to ``col4row[i]`` in a CSR graph (inf if absent)."""
    n = col4row.size
    out = np.full(n, np.inf)
    for i in range(n):
        for p in range(indptr[i], indptr[i + 1]):
            if cols[p] == col4row[i]:
                out[i] = data[p]
                break
    return out


@njit(cache=True)
def _prefix_csr(n, rows, cols, k):
    """CSR (indptr, indices) of the first ``k`` edges."""
    indptr = np.zeros(n + 1, np.int64)
    for t in range(k):
        indptr[rows[t] + 1] += 1
    for i in range(n):
        indptr[i + 1] += indptr[i]
    fill = indptr[:-1].copy()
    indices = np.empty(k, np.int64)
    for t in range(k):
        i = rows[t]
        indices[fill[i]] = cols[t]
        fill[i] += 1
    return indptr, indices


def _match_prefix(n, m, rows, cols, k, start=None):
    """Maximum matching of the first ``k`` edges, from ``start`` (a valid matching of them)."""
    indptr, indices = _prefix_csr(n, rows, cols, k)
    if start is None:
        col4row = np.full(n, -1, np.int64)
        row4col = np.full(m, -1, np.int64)
    else:
        col4row, row4col = start[0].copy(), start[1].copy()
    size = hopcroft_karp(n, m, indptr, indices, col4row, row4col)
    return size, (col4row, row4col)


def _threshold(n, m, rows, cols, d, lb):
    """Smallest distinct ``d`` value >= ``lb`` whose edges ``d <= t`` have a full matching.

    Bisection over the sorted distinct values. Each test starts from the
    larger of two valid matchings: the maximum matching of the largest
    threshold known to be too small (all its edges are in every larger graph),
    and the full matching of the smallest feasible threshold known, less its
    edges above the tested value. Returns ``(t, tests)``, or ``(None, tests)``
    when even all edges have no full matching.
    """
    order = np.argsort(d, kind="stable")
    ds = d[order]
    r_s, c_s = rows[order], cols[order]
    vals = ds[np.concatenate(([True], ds[1:] != ds[:-1]))] if ds.size else ds
    lo = int(np.searchsorted(vals, lb))
    hi = vals.size - 1
    tests = 1
    if hi < lo:
        return None, tests
    size, best = _match_prefix(n, m, r_s, c_s, ds.size)
    if size < n:
        return None, tests
    base = None
    while lo < hi:
        mid = (lo + hi) // 2
        t = vals[mid]
        k = int(np.searchsorted(ds, t, side="right"))
        tests += 1
        col4row, row4col = best[0].copy(), best[1].copy()
        _drop_above(col4row, row4col, r_s, c_s, ds, k, m)
        start = (col4row, row4col)
        if base is not None and np.count_nonzero(base[0] >= 0) > np.count_nonzero(col4row >= 0):
            start = base
        size, mt = _match_prefix(n, m, r_s, c_s, k, start)
        if size == n:
            hi = mid
            best = mt
        else:
            lo = mid + 1
            base = mt
    return float(vals[lo]), tests


@njit(cache=True)
def _drop_above(col4row, row4col, rows, cols, d, k, m):
    """Unmatch the pairs of a matching that are not among the first ``k`` (sorted) edges."""
    keep = np.zeros(rows.size, np.bool_)
    # the pairs present in the prefix
    pos = np.full(col4row.size, -1, np.int64)
    for t in range(k):
        i = rows[t]
        if col4row[i] == cols[t]:
            pos[i] = t
    for i in range(col4row.size):
        if col4row[i] >= 0 and pos[i] < 0:
            row4col[col4row[i]] = -1
            col4row[i] = -1
    return keep


@njit(cache=True)
def _dedup_sorted(keys):
    out = np.empty(keys.size, np.int64)
    cnt = 0
    for t in range(keys.size):
        if t == 0 or keys[t] != keys[t - 1]:
            out[cnt] = keys[t]
            cnt += 1
    return out[:cnt]


def _dedup(keys):
    """Sorted distinct int64 keys (numpy's sort, a compiled pass: np.unique was 100x slower)."""
    return _dedup_sorted(np.sort(np.asarray(keys, np.int64)))


@njit(cache=True)
def _lower_bound(n, m, rows, cols, d):
    """``max_i min_j d_ij`` (and, when square, ``max_j min_i d_ij``) over the given edges."""
    rmin = np.full(n, _INF)
    cmin = np.full(m, _INF)
    for t in range(rows.size):
        x = d[t]
        if x < rmin[rows[t]]:
            rmin[rows[t]] = x
        if x < cmin[cols[t]]:
            cmin[cols[t]] = x
    lb = rmin.max()
    if n == m:
        lb = max(lb, cmin.max())
    return lb


def _tiebreak(n, m, rows, cols, c):
    """Exact minimum-sum full matching on the graph ``(rows, cols)`` with costs ``c``.

    Costs are normalised per row (row minima subtracted, a power-of-two scale)
    before the sparse shortest augmenting path solver; the answer is certified
    by the reduced costs of the graph's edges, with the rounding of the
    normalisation and of the reduced costs bounded as in
    :func:`._certify.scan_certificate` and the acceptance rule of
    :mod:`._certify`. Returns ``(col4row, certificate)`` (cost units).
    """
    from ._certify import FLOAT_UNIT, decide, floor_weight, rectangular_terms
    from ._sparse import (
        _augmenting_row_reduction,
        _row_min,
        _row_reduce,
        _sparse_auction,
        sap_sparse,
    )

    order = np.lexsort((cols, rows))  # the edges are distinct pairs: CSR order
    r2, c2, cc = rows[order], cols[order], np.asarray(c, float)[order]
    keys = r2 * m + c2
    indptr = np.zeros(n + 1, np.int64)
    np.add.at(indptr, r2 + 1, 1)
    indptr = np.cumsum(indptr)
    rmin = np.full(n, _INF)
    np.minimum.at(rmin, r2, cc)
    red = cc - rmin[r2]
    if n == m:  # column reduction too (a square problem's columns are all used)
        cmin = np.full(m, _INF)
        np.minimum.at(cmin, c2, red)
        red = red - cmin[c2]
    spread = float(red.max()) if red.size else 0.0
    sigma = 1.0 if spread == 0.0 else 2.0 ** min(-math.frexp(spread)[1], 1000)
    data = red * sigma
    u = np.zeros(n)
    v = np.zeros(m)
    col4row = np.full(n, -1, np.int64)
    row4col = np.full(m, -1, np.int64)
    if n == m and n > 64:
        # the bottleneck graph forces long augmenting paths: an epsilon-scaling auction's
        # prices first (measured 3-6x faster at N = 2000 than shortest paths from row
        # reduction), then the exact phase repairs what is not tight
        span = float(data.max() - data.min()) if data.size else 0.0
        price = np.zeros(m)
        col, ok = _sparse_auction(n, m, indptr, c2, data, price, max(span, 1e-300) / 4.0,
                                  max(span, 1e-300) * 4.0 ** -6, 4.0, 16 * n * 7)
        if ok:
            v[:] = -price
            _row_min(n, indptr, c2, data, v, u)
            hold = data_at(indptr, c2, data, col) - u - v[col] <= 2.0 ** -48
            col4row[hold] = col[hold]
            row4col[col[hold]] = np.nonzero(hold)[0]
        else:
            v[:] = 0.0
    if not (col4row >= 0).any():
        _row_reduce(n, indptr, c2, data, u, v, col4row, row4col)
    _augmenting_row_reduction(n, indptr, c2, data, u, v, col4row, row4col, 2)
    stuck = np.zeros(n, np.bool_)
    if sap_sparse(n, m, indptr, c2, data, u, v, col4row, row4col, stuck):  # pragma: no cover
        raise InfeasibleError("cost matrix is infeasible: no full matching at the bottleneck")
    rr = data - u[r2] - v[c2]
    # rigorous row bound over the graph's edges: sum_i max(0, r_i,c(i) - min_{j != c(i)} r_ij),
    # each reduced cost widened by its rounding (two in the normalisation, two in r)
    cm = np.abs(cmin[c2]) * sigma if n == m else 0.0
    x = 3.0 * np.abs(data) + np.abs(u[r2]) + cm + np.abs(rr)
    err = FLOAT_UNIT * x + np.where(x > 0.0, 2.0 ** -1073, 0.0)
    mk = np.searchsorted(keys, np.arange(n) * m + col4row)
    t = rr - err
    t[mk] = _INF
    lo = np.full(n, _INF)
    np.minimum.at(lo, r2, t)
    lo = lo - 2.0 * FLOAT_UNIT * np.abs(np.where(np.isfinite(lo), lo, 0.0))
    hi = rr[mk] + err[mk]
    d = np.maximum(hi - lo, 0.0)
    d = np.where(d > 0.0, d + 2.0 ** -1073, 0.0)
    gap = float(np.sum(d)) * (1.0 + 4.0 * (n + 4) * FLOAT_UNIT)
    gap += rectangular_terms(v, col4row, n, m)
    used = cc[mk]
    cert = decide(gap, float(np.sum(data[mk])), float(np.sum(err[mk])), float(np.sum(used)),
                  float(np.sum(np.abs(used))), sigma, 1.0, "float64", floor_weight(True))
    return col4row, cert


def _solve(n, m, cand, exact_set, tiebreak_costs):
    """Shared driver: ``cand(k) -> (rows, cols, d)`` (k-nearest), ``exact_set(t) -> (rows, cols, d)``
    (all pairs with ``d <= t``), ``tiebreak_costs(rows, cols) -> c``."""
    info = {"knn_tests": 0}
    k = _K
    while True:
        rows, cols, d = cand(k)
        lb = _lower_bound(n, m, rows, cols, d) if rows.size else _INF
        t_k, tests = _threshold(n, m, rows, cols, d, lb)
        info["knn_tests"] += tests
        info["k"] = k
        if t_k is not None or k >= m:
            break
        k *= 4  # Hall's condition fails on the k-nearest graph: widen it
    # the lower bound from the candidates is a bound for the full problem only when each
    # row's (column's) nearest pair is among them, which the k-nearest lists guarantee
    r2, c2, d2 = exact_set(_INF if t_k is None else t_k)
    if r2.size == 0:
        raise InfeasibleError("cost matrix is infeasible")
    lb = _lower_bound(n, m, r2, c2, d2)
    t, tests = _threshold(n, m, r2, c2, d2, lb)
    info["exact_tests"] = tests
    info["exact_edges"] = int(r2.size)
    if t is None:
        raise InfeasibleError("cost matrix is infeasible: forbidden pairs leave no full matching")
    keep = d2 <= t
    col4row, cert = _tiebreak(n, m, r2[keep], c2[keep],
                              tiebreak_costs(r2[keep], c2[keep], d2[keep]))
    info["tiebreak_gap_bound"] = cert.bound
    info["tiebreak_certified"] = cert.ok
    info["threshold"] = t
    return col4row, t, info


def bottleneck_assignment(cost, tiebreak=None):
    """Bottleneck assignment of a ``(n, m)`` matrix (n <= m, +inf forbidden).

    Parameters
    ----------
    cost : (n, m) float array
        Trip costs whose maximum is minimised.
    tiebreak : (n, m) float array, optional
        Total minimised among the bottleneck-optimal matchings (default ``cost``).

    Returns
    -------
    col4row : (n,) int array
    threshold : float
        The optimal bottleneck value ``max_i cost[i, col4row[i]]``.

    Examples
    --------
    >>> c = np.array([[1., 10], [2, 3]])
    >>> bottleneck_assignment(c)   # sum-optimal would be (0,0),(1,1): longest 3 (same here)
    (array([0, 1]), 3.0)
    """
    col4row, t, _ = bottleneck_matrix(cost, tiebreak)
    return col4row, t


def bottleneck_matrix(cost, tiebreak=None):
    """:func:`bottleneck_assignment` with its search statistics: ``(col4row, t, info)``."""
    from ._normalize import as_cost_matrix

    d = np.ascontiguousarray(as_cost_matrix(cost), dtype=np.float64)
    n, m = d.shape
    if n == 0:
        return np.empty(0, np.int64), 0.0, {}
    if n > m:
        raise InfeasibleError(f"cost has {n} rows and {m} columns: expected rows <= columns")
    if np.isnan(d).any() or (d == -_INF).any():
        raise InfeasibleError("cost matrix is infeasible: NaN or -inf entries")
    tb = None if tiebreak is None else np.asarray(tiebreak, dtype=float)
    if tb is not None and tb.shape != d.shape:
        from ..errors import ShapeMismatchError

        raise ShapeMismatchError(f"tiebreak has shape {tb.shape}: expected {d.shape}")
    return dense_bottleneck(d, tb)


def sorted_matching_1d(x, y):
    """Optimal matching of ``n`` points to ``n`` points on a line: the i-th smallest to the
    i-th smallest. Optimal for the bottleneck and for any convex sum (|x - y|, (x - y)^2)."""
    ox = np.argsort(x, kind="stable")
    oy = np.argsort(y, kind="stable")
    col4row = np.empty(x.size, np.int64)
    col4row[ox] = oy
    return col4row


def bottleneck_points(p, g, squared: bool):
    """Bottleneck assignment of points ``p`` (n, d) to ``g`` (m, d), n <= m, without a matrix.

    Trip length ``|p_i - g_j|`` is the bottleneck; the tie-break total is the
    distance (or its square). Coordinates are centred and scaled by a power of
    two first (:func:`._sparse.centred_scaled`). Returns ``(col4row, t, info)``
    with ``t`` in the caller's units.
    """
    from scipy.spatial import cKDTree

    from ._sparse import centred_scaled, edge_cost_points

    n, m = p.shape[0], g.shape[0]
    if n == 0:
        return np.empty(0, np.int64), 0.0, {}
    ps, gs, scale = centred_scaled(np.asarray(p, float), np.asarray(g, float))

    def dense():
        d = _dist_matrix(ps, gs)
        col4row, t, info = bottleneck_matrix(d, d * d if squared else None)
        if squared:  # the tie-break on the squared distances of the same formula
            info["tiebreak"] = "squared"
        info["threshold"] = t / scale
        info["path"] = "distance matrix"
        return col4row, t / scale, info

    if n * m <= _SMALL:
        return dense()
    tp, tg = cKDTree(ps), cKDTree(gs)

    def dist(rows, cols):
        return edge_cost_points(ps, gs, False, rows, cols)

    def cand(k):
        kr, kc = min(k, m), min(k, n)
        _, nr = tg.query(ps, k=kr)
        _, nc = tp.query(gs, k=kc)
        nr = np.asarray(nr, np.int64).reshape(n, kr)
        nc = np.asarray(nc, np.int64).reshape(m, kc)
        key = _dedup(np.concatenate([np.repeat(np.arange(n), kr) * m + nr.ravel(),
                                     nc.ravel() * m + np.repeat(np.arange(m), kc)]))
        rows, cols = key // m, key % m
        return rows, cols, dist(rows, cols)

    def exact_set(t):
        if not np.isfinite(t):
            rows = np.repeat(np.arange(n), m)
            cols = np.tile(np.arange(m), n)
        else:
            # the tree's distances may round differently from ours: widen, then filter
            pairs = tp.sparse_distance_matrix(tg, t * (1 + 1e-9) + 1e-300, output_type="ndarray")
            rows = np.asarray(pairs["i"], np.int64)
            cols = np.asarray(pairs["j"], np.int64)
        dv = dist(rows, cols)
        keep = dv <= t
        return rows[keep], cols[keep], dv[keep]

    def costs(rows, cols, dv):
        return edge_cost_points(ps, gs, True, rows, cols) if squared else dv

    if n * m <= _DENSE_MAX:
        # the k-nearest graph decides: a full matching, or nearly, and the optimum is local
        # (candidate graphs, a sparse tie-break); else (clusters of unequal size,
        # separated sets) the distance matrix, minimax paths and a dense tie-break (the
        # candidate graphs had to grow to 1024 per row there: 20 s at N = 2000)
        from ._sparse import deficiency

        rows, cols, _ = cand(_K)
        if deficiency(n, m, rows * m + cols) > n * _NONLOCAL:
            return dense()
    col4row, t, info = _solve(n, m, cand, exact_set, costs)
    info["threshold"] = t / scale
    info["path"] = "k-d trees"
    return col4row, t / scale, info
