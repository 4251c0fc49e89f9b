"""Bottleneck assignment: minimise the longest trip, then the total among those.

Threshold search: the smallest cost value ``t`` such that the pairs with
``d_ij <= t`` still admit a full matching (Hopcroft-Karp,
``scipy.sparse.csgraph.maximum_bipartite_matching``), found by bisection over
the sorted distinct values of a candidate edge set; then, among the
matchings whose longest trip is ``t``, the cheapest in total (lexicographic
bottleneck / sum, exact shortest augmenting paths on the graph ``d <= t``), so
the answer is well defined when many matchings share the bottleneck.

The candidate set is small and exact:

1. the k-nearest graph (each row's and each column's ``k`` smallest ``d``,
   from k-d trees when the costs come from points) gives, by the same
   threshold search, a bottleneck value ``t_k >= t*`` (a full matching of a
   subgraph is a full matching);
2. *all* pairs with ``d_ij <= t_k`` (one pass over a matrix, or a k-d tree
   range query) then contain every pair a bottleneck-optimal matching can
   use, and the search on them is exact.

Lower bound: every row (and, when square, every column) needs one of its
pairs, so ``t* >= max_i min_j d_ij``; the search starts there. Points on a
line (d = 1, as many slots as vehicles) need no search: the sorted matching
is optimal for the bottleneck and for every convex sum (Euclidean, squared).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import InfeasibleError

__all__ = ["bottleneck_assignment", "bottleneck_points", "sorted_matching_1d"]

_INF = np.inf
_K = 16
#: Up to this many pairs ``bottleneck_points`` works on the distance matrix (128 MiB).
_DENSE_MAX = 1 << 24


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


@njit(cache=True)
def dense_hopcroft_karp(d, t, col4row, row4col):
    """:func:`hopcroft_karp` on the graph ``{(i, j): d_ij <= t}`` of a dense ``(n, m)`` matrix,
    read in place (no edge list is built); starts from the (valid) matching given."""
    n, m = d.shape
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
            for j in range(m):
                if d[i, j] <= t:
                    i2 = row4col[j]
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
            ptr[i] = 0
        for r in range(n):
            if col4row[r] >= 0 or dist[r] != 0:
                continue
            top = 0
            stack[0] = r
            while top >= 0:
                i = stack[top]
                j = ptr[i]
                while j < m and not d[i, j] <= t:
                    j += 1
                if j == m:
                    ptr[i] = m
                    dist[i] = big  # dead end for this phase
                    top -= 1
                    continue
                ptr[i] = j + 1
                i2 = row4col[j]
                if i2 < 0:
                    if dist[i] + 1 != limit:
                        continue
                    cstack[top] = j
                    for q in range(top + 1):  # augment along the stack
                        ii = stack[q]
                        jj = cstack[q]
                        col4row[ii] = jj
                        row4col[jj] = ii
                    size += 1
                    break
                if dist[i2] == dist[i] + 1:
                    cstack[top] = j
                    top += 1
                    stack[top] = i2


@njit(cache=True)
def _prune(d, t, col4row, row4col):
    """Unmatch the pairs of a matching with ``d_ij > t`` (in place)."""
    for i in range(col4row.size):
        j = col4row[i]
        if j >= 0 and not d[i, j] <= t:
            col4row[i] = -1
            row4col[j] = -1


def dense_threshold(d):
    """The bottleneck value of a dense ``(n, m)`` matrix (``n <= m``, ``+inf`` forbidden):
    the smallest entry ``t`` whose graph ``{d <= t}`` has a full matching.

    Starts at the lower bound ``max_i min_j d_ij`` (and, when square,
    ``max_j min_i d_ij``); then halves the entries left between the largest
    value known infeasible and the smallest known feasible (the median of a
    strided sample of them), and bisects exactly over the last few thousand.
    Each test is :func:`dense_hopcroft_karp`, warm-started from the larger of
    the matching of the last feasible test (less its pairs above the tested
    value) and the maximum matching of the last infeasible one. Returns
    ``(t, col4row, tests)``; ``(None, None, tests)`` when even all finite
    pairs have no full matching.
    """
    n, m = d.shape
    fin = np.isfinite(d)
    if not fin.any(axis=1).all():
        return None, None, 0
    rmin = np.where(fin, d, _INF).min(axis=1)
    lb = float(rmin.max())
    if n == m:
        lb = max(lb, float(np.where(fin, d, _INF).min(axis=0).max()))
    hi = float(d[fin].max())
    tests = 0
    good = None  # (col4row, row4col) of the smallest feasible value known
    base = None  # maximum matching of the largest infeasible value known

    def test(t):
        nonlocal tests, good, base
        tests += 1
        c4r = np.full(n, -1, np.int64)
        r4c = np.full(m, -1, np.int64)
        if good is not None:
            c4r[:], r4c[:] = good
            _prune(d, t, c4r, r4c)
        if base is not None and np.count_nonzero(base[0] >= 0) > np.count_nonzero(c4r >= 0):
            c4r[:], r4c[:] = base
        size = dense_hopcroft_karp(d, t, c4r, r4c)
        if size == n:
            good = (c4r, r4c)
            return True
        base = (c4r, r4c)
        return False

    if not test(hi):
        return None, None, tests
    if test(lb):
        return lb, good[0], tests
    lo = lb
    stride = max(1, (n * m) // 65536)
    flat = d.ravel()
    while True:
        inside = (d > lo) & (d < hi)
        count = int(np.count_nonzero(inside))
        if count == 0:
            return hi, good[0], tests
        if count <= 4096:
            vals = np.unique(d[inside])
            a, b = 0, vals.size  # t* is vals[k] for the first feasible k, or hi
            while a < b:
                k = (a + b) // 2
                if test(float(vals[k])):
                    b = k
                    hi = float(vals[k])
                else:
                    a = k + 1
            return hi, good[0], tests
        sample = flat[::stride]
        sample = sample[(sample > lo) & (sample < hi)]
        t = float(np.median(sample)) if sample.size else float(d[inside].min())
        if not lo < t < hi:
            t = float(np.partition(d[inside], count // 2)[count // 2])
        if test(t):
            hi = t
        else:
            lo = t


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
    t, _, tests = dense_threshold(d)
    info["exact_tests"] = tests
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
    from ._sparse import _augmenting_row_reduction, _row_reduce, sap_sparse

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


@njit(cache=True)
def _pairs_le(d, t):
    n, m = d.shape
    cnt = 0
    for i in range(n):
        for j in range(m):
            cnt += d[i, j] <= t
    rows = np.empty(cnt, np.int64)
    cols = np.empty(cnt, np.int64)
    vals = np.empty(cnt)
    k = 0
    for i in range(n):
        for j in range(m):
            x = d[i, j]
            if x <= t:
                rows[k] = i
                cols[k] = j
                vals[k] = x
                k += 1
    return rows, cols, vals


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
    if n * m <= _DENSE_MAX:
        # the distance matrix (up to 2^24 pairs, 128 MiB): dense threshold tests and the
        # dense tie-break beat k-d-tree candidate graphs (clustered points at N = 2000:
        # 20 s with candidate graphs and a sparse tie-break)
        d = _dist_matrix(ps, gs)
        col4row, t, info = bottleneck_matrix(d, d * d if squared else None)
        if squared:  # the tie-break on the squared distances of the same formula
            info["tiebreak"] = "squared"
        info["threshold"] = t / scale
        return col4row, t / scale, info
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

    col4row, t, info = _solve(n, m, cand, exact_set, costs)
    info["threshold"] = t / scale
    return col4row, t / scale, info
