"""Exact dense shortest augmenting path solver on the normalised matrix (numba).

The algorithm is the one of :func:`scipy.optimize.linear_sum_assignment`
(Crouse, "On implementing 2D rectangular assignment algorithms", IEEE TAES
2016: Jonker-Volgenant shortest augmenting paths, Dijkstra over dense rows),
with two differences: it works on the normalised costs ``b``, each row
computed once, when first scanned (:meth:`._normalize.Normalised.lazy`:
measured twice as fast as evaluating them from the caller's matrix in every
scan, and a solve that scans few rows computes few), and it starts from a partial
tight matching and duals (the greedy matching on the zeros of ``b`` from the
normalisation, or the duals of an auction) instead of from nothing. It
returns the dual potentials, so every answer is certified (:mod:`._certify`,
which reads the caller's own entries).

For a rectangular problem (rows n <= columns m) the solver either starts
cold (``v = 0``), and then the column duals stay ``v_j <= 0`` with ``v_j = 0``
on the columns left unmatched (the dual of ``sum_i Q_ij <= 1``), or, to
repair a warm start (:func:`repair`), works on the square problem padded with
``m - n`` implicit dummy rows of cost 0 (no padded matrix is built): a warm
start frees columns whose duals are negative, which the unpadded dual cannot
leave unmatched.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ._certify import ENTRY_FLOOR, decide_core, scan_certificate
from ._normalize import _col_pass, _spread_greedy, ensure_row, pow2_scale

__all__ = ["dense_sap", "repair", "row_duals", "small_solve", "group_sap", "row_groups",
           "grouped_dense", "repeated_minima", "NONLOCAL_GREEDY", "GROUP_MIN_FREE",
           "GROUP_MIN_ROWS"]

_INF = np.inf


@njit(cache=True)
def dense_sap(b, filled, src, u, v, col4row, row4col):
    """Augment every free row along a shortest path (in place); return a failed row or -1.

    ``col4row`` and ``u`` have one entry per row: ``b.shape[0]`` real rows,
    then (if longer, up to ``m``) dummy rows whose costs are all 0.
    Preconditions: ``b_ij - u_i - v_j >= 0`` for every pair and ``= 0`` on the
    matched pairs of ``col4row`` / ``row4col``. A row that cannot be augmented
    (no finite path: infeasible) is returned. Each Dijkstra step scans the
    whole row contiguously (a branch-free update, then the minimum over the
    columns not yet scanned; ties go to a free column): measured 1.3-2x faster
    than scipy's indirect loop over the remaining columns on uniform, point and
    integer costs at N = 1024, slower only on near-degenerate costs (rank 1),
    which :mod:`._lsap` sends to the auction.
    """
    nreal, m = b.shape
    n = col4row.size
    spc = np.empty(m)
    path = np.full(m, -1, np.int64)
    sc = np.zeros(m, np.bool_)
    srl = np.empty(n, np.int64)
    scl = np.empty(m, np.int64)
    for cur in range(n):
        if col4row[cur] >= 0:
            continue
        spc[:] = _INF
        nsr = 0
        nsc = 0
        i = cur
        min_val = 0.0
        sink = -1
        while sink < 0:
            srl[nsr] = i
            nsr += 1
            ui = u[i]
            base = min_val - ui
            if i < nreal:
                ensure_row(b, filled, src, i)
                for j in range(m):
                    r = base + b[i, j] - v[j]
                    if (r < spc[j]) & (not sc[j]):
                        path[j] = i
                        spc[j] = r
            else:
                for j in range(m):
                    r = base - v[j]
                    if (r < spc[j]) & (not sc[j]):
                        path[j] = i
                        spc[j] = r
            lowest = _INF
            jj = -1
            for j in range(m):
                s = spc[j]
                if not sc[j] and (s < lowest or (s == lowest and row4col[j] < 0
                                                  and row4col[jj] >= 0)):
                    lowest = s
                    jj = j
            min_val = lowest
            if min_val == _INF:
                for t in range(nsc):
                    sc[scl[t]] = False
                return cur
            j = jj
            if row4col[j] < 0:
                sink = j
            else:
                i = row4col[j]
            sc[j] = True
            scl[nsc] = j
            nsc += 1
        u[cur] += min_val
        for t in range(1, nsr):
            i = srl[t]
            u[i] += min_val - spc[col4row[i]]
        for t in range(nsc):
            j = scl[t]
            v[j] -= min_val - spc[j]
            sc[j] = False
        j = sink
        while True:
            i = path[j]
            row4col[j] = i
            nxt = col4row[i]
            col4row[i] = j
            j = nxt
            if i == cur:
                break
    return -1


#: Passes of augmenting row reduction before the shortest augmenting paths.
ARR_PASSES = 1


@njit(cache=True)
def reduction_transfer(b, filled, src, u, v, col4row):
    """Jonker-Volgenant reduction transfer (in place): each matched row's slack to its
    second cheapest column moves to its column's potential (``v_j -= min_{k != j}
    (b_ik - v_k)``, ``u_i`` takes it), keeping every reduced cost ``>= 0`` and the pair
    tight, so the augmenting row reduction that follows displaces rows more cheaply
    (measured 3-8 % faster on uniform and point costs at N = 256)."""
    n, m = b.shape
    for i in range(n):
        j1 = col4row[i]
        if j1 < 0:
            continue
        ensure_row(b, filled, src, i)
        mn = min(_row_min(b, v, i, 0, j1), _row_min(b, v, i, j1 + 1, m))
        if mn < _INF:
            v[j1] -= mn
            u[i] = b[i, j1] - v[j1]


@njit(cache=True, inline="always")
def _row_min(b, v, i, lo, hi):
    """``min_{lo <= j < hi} b_ij - v_j`` with eight running minima (a single one makes a
    dependency chain the compiler does not vectorise: 3-4x slower)."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = _INF
    j = lo
    while j + 8 <= hi:
        s0 = min(s0, b[i, j] - v[j])
        s1 = min(s1, b[i, j + 1] - v[j + 1])
        s2 = min(s2, b[i, j + 2] - v[j + 2])
        s3 = min(s3, b[i, j + 3] - v[j + 3])
        s4 = min(s4, b[i, j + 4] - v[j + 4])
        s5 = min(s5, b[i, j + 5] - v[j + 5])
        s6 = min(s6, b[i, j + 6] - v[j + 6])
        s7 = min(s7, b[i, j + 7] - v[j + 7])
        j += 8
    while j < hi:
        s0 = min(s0, b[i, j] - v[j])
        j += 1
    return min(min(min(s0, s1), min(s2, s3)), min(min(s4, s5), min(s6, s7)))


@njit(cache=True)
def dense_arr(b, filled, src, u, v, col4row, row4col, passes):
    """Jonker-Volgenant augmenting row reduction on the dense normalised costs (in place).

    A free row takes its cheapest column (reduced cost ``b - v``), lowering
    that column's ``v`` so that its second cheapest ties, and displaces the
    owner, which bids next (Jonker & Volgenant 1987; the sparse version is
    :func:`._sparse._augmenting_row_reduction`). ``v`` only decreases, and only
    on columns that stay matched, so dual feasibility, the tightness of the
    matched pairs and the rectangular dual (``v_j = 0`` on free columns) are
    kept; free rows end with ``u_i = min_j b_ij - v_j``, ready for
    :func:`dense_sap`. Measured 1.5-3x faster overall on uniform and
    duplicated-point costs, where many rows compete for few zeros; one pass
    (:data:`ARR_PASSES`) was 5-12 % faster than two on uniform and 2-D point
    costs at N = 256 and 1024.
    """
    n, m = b.shape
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
        limit = 2 * n + 16  # steps per pass (4n + 16 was 5-10 % slower)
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
            ensure_row(b, filled, src, i)
            for j in range(m):
                h = b[i, j] - v[j]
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
            u[i] = b[i, j1] - v[j1]
            if i0 >= 0:
                if strict and steps < limit:
                    i = i0
                else:
                    free[nfree] = i0
                    nfree += 1
                    i = -1
            else:
                i = -1
    for t in range(n):
        if col4row[t] < 0:
            best = _INF
            ensure_row(b, filled, src, t)
            for j in range(m):
                best = min(best, b[t, j] - v[j])
            u[t] = best if best < _INF else 0.0


@njit(cache=True)
def row_duals(b, filled, src, v, u):
    """``u_i = min_j b_ij - v_j`` for every row (dummy rows past ``b.shape[0]``: ``min_j -v_j``).

    With any ``v`` this makes ``(u, v)`` dual feasible.
    """
    nreal, m = b.shape
    vmax = -_INF
    for j in range(m):
        vmax = max(vmax, v[j])
    for i in range(u.size):
        if i >= nreal:
            u[i] = -vmax
            continue
        best = _INF
        ensure_row(b, filled, src, i)
        for j in range(m):
            best = min(best, b[i, j] - v[j])
        u[i] = best


def repair(prob, col4row, v):
    """Exact answer from a near-optimal one: keep what is tight for ``v``, re-augment the rest.

    Parameters
    ----------
    prob : Normalised
    col4row : (n,) or (m,) int array
        A (partial) assignment; ``-1`` where free. For a rectangular problem it
        is padded with dummy rows (length ``m``; built here if length ``n``).
    v : (m,) array
        Column duals (auction prices negated, LP column duals, ...).

    Returns
    -------
    col4row, u, v : padded to ``m`` rows when rectangular
    released : int
        Real rows whose pair was not tight and were re-assigned.
    """
    from ._certify import ADD_TOL

    n, m = prob.shape
    b, filled, src = prob.lazy()
    col4row = np.asarray(col4row, np.int64).copy()
    if n < m and col4row.size == n:
        used = np.zeros(m, bool)
        used[col4row[col4row >= 0]] = True
        pad = np.full(m - n, -1, np.int64)
        free = np.nonzero(~used)[0]
        pad[:min(free.size, m - n)] = free[:m - n]
        col4row = np.concatenate([col4row, pad])
    v = np.where(np.isfinite(v), v, 0.0).astype(float)
    u = np.empty(col4row.size)
    row_duals(b, filled, src, v, u)
    have = np.nonzero(col4row >= 0)[0]
    cj = col4row[have]
    real = have < n
    bm = np.zeros(have.size)
    hr = have[real]
    bm[real] = ((prob.sp * prob.a[hr, cj[real]] - prob.u0[hr]) - prob.v0[cj[real]]) * prob.sigma
    r = bm - u[have] - v[cj]
    loose = have[r > ADD_TOL * max(prob.bmax, 1e-300)]
    col4row[loose] = -1
    row4col = np.full(m, -1, np.int64)
    have = np.nonzero(col4row >= 0)[0]
    row4col[col4row[have]] = have
    released = int(np.count_nonzero(loose < n))
    bad = dense_sap(b, filled, src, u, v, col4row, row4col)
    if bad >= 0:  # pragma: no cover - feasibility was checked by normalise
        from ..errors import SolverError

        raise SolverError("no full matching (the feasibility check should have caught this)")
    return col4row, u, v, released


#: ``auto`` takes the auction when the greedy zero matching of the normalisation matches
#: fewer than this share of the rows (square, N >= 64): the optimum is then far from the
#: rows' cheapest pairs (clusters of unequal size, separated sets, rank-one costs; 0-20 %
#: matched there against 69-99 % for uniform, point, integer and duplicated costs, where
#: shortest paths win; benchmarks/bench_assignment.py).
NONLOCAL_GREEDY = 0.4
#: Identical rows are looked for (and grouped) only when the greedy zero matching leaves
#: more than this share of the rows free: with fewer, shortest paths have little to do
#: (integer ties: 1-3 % free) and the search would cost more than it saves.
GROUP_MIN_FREE = 1 / 8
#: ... and only from this many rows (below, the general path's fixed cost dominates).
GROUP_MIN_ROWS = 128


@njit(cache=True)
def zero_total(a, sp, u0, v0, col4row):
    """Every matched reduced entry ``(sp a - u0) - v0`` is exactly 0 (real rows)."""
    for i in range(a.shape[0]):
        j = col4row[i]
        if (sp * a[i, j] - u0[i]) - v0[j] != 0.0:
            return False
    return True


@njit(cache=True)
def small_solve(a, sgn, transposed):
    """The whole ``auto`` path for a small finite matrix in one compiled call.

    The same kernels as the general path (:mod:`._normalize`'s column pass and
    greedy zero matching, :func:`dense_arr`, :func:`dense_sap`,
    :mod:`._certify`'s scan and acceptance rule), without the Python between
    them: about 2 us of overhead instead of 60-90 us at N = 8. ``a`` is
    ``(n, m)``, ``n <= m``, C-contiguous (the caller's matrix transposed if
    ``transposed``). Returns ``(row_ind, col_ind, status, bound, tolerance,
    scale)`` in the caller's orientation, bound, tolerance and scale in cost
    units; status 0 solved and certified by the float64 bound, 4 solved with
    gap exactly 0 (exact row reductions, every matched reduced entry 0); 1 NaN
    or the wrong infinity; 2 a forbidden pair or an entry near overflow; 3 not
    certified; 5 the auction is faster (a greedy zero matching under
    :data:`NONLOCAL_GREEDY` of the rows). The general path handles 1-3 and 5:
    feasibility check, pre-scale, exact fallbacks, the auction, messages.
    Identical rows are solved here, as groups (:func:`find_groups`,
    :func:`solve_groups`).
    """
    n, m = a.shape
    col4row = np.full(n, -1, np.int64)
    rows = np.arange(n)
    u0 = np.empty(n)
    for i in range(n):
        mn = _INF
        for j in range(m):
            x = sgn * a[i, j]
            if not (x > -_INF and x < _INF):
                return rows, col4row, (1 if (x != x or x == -_INF) else 2), 0.0, 0.0, 0.0
            if abs(x) >= 2.0 ** 1020:
                return rows, col4row, 2, 0.0, 0.0, 0.0
            mn = min(mn, x)
        u0[i] = mn
    exact = True
    if n == m:
        v0, _, exact = _col_pass(a, sgn, u0)
    else:
        v0 = np.zeros(m)
    row4col = np.full(m, -1, np.int64)
    spread, _, matched = _spread_greedy(a, sgn, u0, v0, col4row, row4col)
    sigma = pow2_scale(spread)
    u = np.zeros(n)
    v = np.zeros(m)
    if n >= 64 and n == m and matched < NONLOCAL_GREEDY * n:
        # the optimum is not local: the general path's auction (_lsap._by_auto)
        return rows, col4row, 5, 0.0, 0.0, 0.0
    if matched < n:
        b = np.empty((n, m))
        filled = np.zeros(n, np.bool_)
        src = (a, sgn, u0, v0, sigma)
        grouped = False
        if n >= GROUP_MIN_ROWS and n - matched > GROUP_MIN_FREE * n:
            reps, inverse = find_groups(a, sgn, u0, GROUP_MIN_FREE)
            if reps.size:  # identical rows: one source per group
                col4row, u, v, bad = solve_groups(b, filled, src, reps, inverse, col4row, m)
                if bad >= 0:
                    return rows, col4row, 3, 0.0, 0.0, 0.0
                grouped = True
        if not grouped:
            if n - matched > GROUP_MIN_FREE * n:
                reduction_transfer(b, filled, src, u, v, col4row)
            dense_arr(b, filled, src, u, v, col4row, row4col, ARR_PASSES)
            dense_sap(b, filled, src, u, v, col4row, row4col)
    if exact and zero_total(a, sgn, u0, v0, col4row):
        # every exact reduced entry is >= 0 and these are 0: optimal, gap exactly 0
        if transposed:
            order = np.argsort(col4row, kind="mergesort")
            return col4row[order], rows[order], 4, 0.0, 0.0, spread
        return rows, col4row, 4, 0.0, 0.0, spread
    out = scan_certificate(a, sgn, u0, v0, sigma, u, v, col4row, -_INF, 1, _INF)
    ok, bound, tol, _ = decide_core(out[5], out[6], out[7], out[8], out[9], sigma, sgn,
                                    ENTRY_FLOOR)
    status = 0 if ok else 3
    if transposed:
        order = np.argsort(col4row, kind="mergesort")
        return col4row[order], rows[order], status, bound, tol, spread
    return rows, col4row, status, bound, tol, spread


# --------------------------------------------------------------------------- identical rows
@njit(cache=True)
def group_sap(b, filled, src, reps, cap, u, v, row4col, cnt):
    """Shortest augmenting paths for rows that come in groups of identical rows (in place).

    Group ``g`` stands for ``cap[g]`` identical rows (representative row
    ``reps[g]`` of ``a``), holds ``cnt[g]`` columns (``row4col[j] == g``) and
    one potential ``u[g]``: the assignment problem with row multiplicities
    (a transportation problem with unit column demands). Each Dijkstra scans a
    group at most once, however many of its rows it reaches: with rows
    repeated four times (vehicles sharing positions) about a quarter of the
    row scans of :func:`dense_sap`. Scanning group ``g`` relaxes every column
    not yet scanned, its own included (another of its identical rows can take
    it at reduced cost 0: its own columns are tight, at the current minimum,
    so they are scanned at once); the augmenting path leaves each group
    through the column it was entered by. Preconditions as for
    :func:`dense_sap` (every reduced cost ``>= 0``, the held columns tight).
    Returns a group that could not be augmented (infeasible) or -1.
    """
    m = b.shape[1]
    ng = reps.size
    spc = np.empty(m)
    path = np.full(m, -1, np.int64)
    sc = np.zeros(m, np.bool_)
    gs = np.zeros(ng, np.bool_)
    dist = np.zeros(ng)
    entry = np.full(ng, -1, np.int64)
    sgl = np.empty(ng, np.int64)
    scl = np.empty(m, np.int64)
    # the columns each group holds: slots[start[g] : start[g] + cnt[g]], pos[j] its slot
    start = np.zeros(ng + 1, np.int64)
    for g in range(ng):
        start[g + 1] = start[g] + cap[g]
    slots = np.full(start[ng], -1, np.int64)
    pos = np.full(m, -1, np.int64)
    fill = np.zeros(ng, np.int64)
    for j in range(m):
        g = row4col[j]
        if g >= 0:
            k = start[g] + fill[g]
            slots[k] = j
            pos[j] = k
            fill[g] += 1
    for cur in range(ng):
        while cnt[cur] < cap[cur]:
            spc[:] = _INF
            nsg = 0
            nsc = 0
            g = cur
            min_val = 0.0
            sink = -1
            entry[cur] = -1
            while sink < 0:
                gs[g] = True
                dist[g] = min_val
                sgl[nsg] = g
                nsg += 1
                i = reps[g]
                base = min_val - u[g]
                ensure_row(b, filled, src, i)
                for j in range(m):
                    r = base + b[i, j] - v[j]
                    if (r < spc[j]) & (not sc[j]):
                        path[j] = g
                        spc[j] = r
                for k in range(start[g], start[g] + cnt[g]):
                    j = slots[k]
                    if not sc[j]:
                        spc[j] = min_val
                        sc[j] = True
                        scl[nsc] = j
                        nsc += 1
                while True:
                    lowest = _INF
                    jj = -1
                    for j in range(m):
                        s = spc[j]
                        if not sc[j] and (s < lowest or (s == lowest and row4col[j] < 0
                                                          and row4col[jj] >= 0)):
                            lowest = s
                            jj = j
                    if lowest == _INF:
                        for t in range(nsc):
                            sc[scl[t]] = False
                        for t in range(nsg):
                            gs[sgl[t]] = False
                        return cur
                    min_val = lowest
                    sc[jj] = True
                    scl[nsc] = jj
                    nsc += 1
                    owner = row4col[jj]
                    if owner < 0:
                        sink = jj
                        break
                    if not gs[owner]:
                        entry[owner] = jj
                        g = owner
                        break
            for t in range(nsg):
                g = sgl[t]
                u[g] += min_val - dist[g]
                gs[g] = False
            for t in range(nsc):
                j = scl[t]
                v[j] -= min_val - spc[j]
                sc[j] = False
            j = sink
            while True:
                g = path[j]
                row4col[j] = g
                if g == cur:
                    k = start[g] + cnt[g]
                    slots[k] = j
                    pos[j] = k
                    cnt[cur] += 1
                    break
                e = entry[g]
                k = pos[e]  # g gives up the column it was entered by and takes j in its slot
                slots[k] = j
                pos[j] = k
                pos[e] = -1
                j = e
    return -1


@njit(cache=True)
def find_groups(a, sp, u0, min_share):
    """Groups of identical rows: ``(reps, inverse)`` (the first row of each group, the
    group of every row, groups numbered by first row), empty arrays unless the rows fall
    into at most ``(1 - min_share) n`` groups.

    Identical rows share their minimum and a fixed projection ``sum_j w_j a_ij``:
    rows are sorted by the projection, and the rows of one run of equal projections
    are grouped by an exact comparison. The minima are looked at first
    (O(n log n)): when fewer than ``min_share`` of the rows share theirs, there is
    nothing to find.
    """
    n, m = a.shape
    none = np.empty(0, np.int64)
    su = np.sort(u0)
    rep = 0
    for i in range(1, n):
        rep += su[i] == su[i - 1]
    if 2 * rep < min_share * n:
        return none, none
    w = np.empty(m)
    for j in range(m):
        w[j] = ((j + 1) * 0.6180339887498949) % 1.0 + 0.5
    h = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += sp * a[i, j] * w[j]
        h[i] = s
    order = np.argsort(h, kind="mergesort")
    label = np.full(n, -1, np.int64)  # the first row of each row's group
    ng = 0
    t = 0
    while t < n:
        e = t + 1
        while e < n and h[order[e]] == h[order[t]]:
            e += 1
        for p in range(t, e):
            i = order[p]
            if label[i] >= 0:
                continue
            label[i] = i
            ng += 1
            for q in range(p + 1, e):
                k = order[q]
                if label[k] >= 0 or u0[k] != u0[i]:
                    continue
                same = True
                for j in range(m):
                    if a[i, j] != a[k, j]:
                        same = False
                        break
                if same:
                    label[k] = i
        t = e
    if ng > (1.0 - min_share) * n:
        return none, none
    # the group of row i is the rank of its first row (mergesort keeps equal rows in
    # index order, so the label is the smallest index of the group)
    first = np.full(n, n, np.int64)
    for i in range(n):
        first[label[i]] = min(first[label[i]], i)
    reps = np.empty(ng, np.int64)
    gid = np.full(n, -1, np.int64)
    g = 0
    for i in range(n):
        if first[label[i]] == i:
            reps[g] = i
            gid[label[i]] = g
            g += 1
    inverse = np.empty(n, np.int64)
    for i in range(n):
        inverse[i] = gid[label[i]]
    return reps, inverse


@njit(cache=True)
def solve_groups(b, filled, src, reps, inverse, col4row, m):
    """:func:`group_sap` from a row-level partial matching (the greedy zero matching):
    ``(col4row, u, v, bad)`` per row (each row gets its group's potential)."""
    n = inverse.size
    ng = reps.size
    cap = np.zeros(ng, np.int64)
    for i in range(n):
        cap[inverse[i]] += 1
    row4col = np.full(m, -1, np.int64)
    cnt = np.zeros(ng, np.int64)
    for i in range(n):
        j = col4row[i]
        if j >= 0:
            row4col[j] = inverse[i]
            cnt[inverse[i]] += 1
    ug = np.zeros(ng)
    v = np.zeros(m)
    bad = group_sap(b, filled, src, reps, cap, ug, v, row4col, cnt)
    # hand the columns of each group to its rows, in row order
    start = np.zeros(ng + 1, np.int64)
    for g in range(ng):
        start[g + 1] = start[g] + cap[g]
    slots = np.full(start[ng], -1, np.int64)
    fill = np.zeros(ng, np.int64)
    for j in range(m):
        g = row4col[j]
        if g >= 0:
            slots[start[g] + fill[g]] = j
            fill[g] += 1
    out = np.full(n, -1, np.int64)
    used = np.zeros(ng, np.int64)
    u = np.empty(n)
    for i in range(n):
        g = inverse[i]
        out[i] = slots[start[g] + used[g]]
        used[g] += 1
        u[i] = ug[g]
    return out, u, v, bad


def row_groups(prob, min_share=0.125):
    """Groups of identical rows of a Normalised problem (:func:`find_groups`):
    ``(reps, inverse)``, or None when they save less than ``min_share`` of the rows."""
    n, m = prob.shape
    if n < 16:
        return None
    reps, inverse = find_groups(prob.a, prob.sp, prob.u0, min_share)
    return None if reps.size == 0 else (reps, inverse)


def repeated_minima(u0, min_share=0.125) -> bool:
    """At least ``min_share`` of the rows share their row minimum with another row (a
    necessary condition for identical rows; O(n log n))."""
    su = np.sort(u0)
    eq = su[1:] == su[:-1]
    return bool(eq.size and 2 * np.count_nonzero(eq) >= min_share * u0.size)


def grouped_dense(prob, groups):
    """Exact dense solve with identical rows grouped (:func:`group_sap`): ``(col4row, u, v)``
    per row (every row of a group gets the group's potential), or None if a group could
    not be augmented (infeasible: the caller's general path reports it)."""
    reps, inverse = groups
    b, filled, src = prob.lazy()
    col4row, u, v, bad = solve_groups(b, filled, src, reps, inverse, prob.col4row,
                                      prob.shape[1])
    if bad >= 0:  # pragma: no cover - feasibility was checked by normalise
        return None
    return col4row, u, v
