"""assign / permute_formation, bottleneck, auction, distributed auction, sparse solver."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment as scipy_lsa
from scipy.spatial.distance import cdist

from optform.assignment import (
    assign,
    auction_assignment,
    bottleneck_assignment,
    cost_matrix,
    distributed_auction,
    permute_formation,
)
from optform.assignment._sparse import solve_points_sparse
from optform.errors import (
    DisconnectedGraphError,
    InvalidParameterError,
    ShapeMismatchError,
    UnknownNameError,
)


def _ring(n):
    a = np.zeros((n, n))
    for i in range(n):
        a[i, (i + 1) % n] = a[(i + 1) % n, i] = 1
    return a


def test_paper_1d_example_squared_cost_sorts():
    # strictly convex cost in 1-D: the optimal matching is the sorted one (no crossing)
    r = assign([10.0, 0.0, 5.0], [1.0, 4.0, 7.0], cost="sqeuclidean")
    assert r.slot_of.tolist() == [2, 0, 1]
    assert r.total == pytest.approx(3**2 + 1**2 + 1**2)
    assert r.longest == pytest.approx(3.0)
    q = r.permutation
    assert np.allclose(q @ np.array([1.0, 4, 7]), [7, 1, 4])  # eq (56)


def test_euclidean_tie_in_1d_all_permutations_equal():
    # x0 = [8, 9, 10], x_d = [1, 4, 7]: every permutation costs 15 (all vehicles right of slots)
    c = cost_matrix([8.0, 9, 10], [1.0, 4, 7])
    totals = {sum(c[i, p[i]] for i in range(3)) for p in itertools.permutations(range(3))}
    assert totals == {15.0}
    r = assign([8.0, 9, 10], [1.0, 4, 7], cost="euclidean", method="lp", solver="CLARABEL")
    assert r.total == pytest.approx(15.0)
    rs = assign([8.0, 9, 10], [1.0, 4, 7], cost="sqeuclidean")
    assert rs.slot_of.tolist() == [0, 1, 2]  # squared cost breaks the tie: order kept


@given(st.lists(st.floats(-50, 50), min_size=1, max_size=8),
       st.lists(st.floats(-50, 50), min_size=8, max_size=8))
@settings(max_examples=60, deadline=None)
def test_permute_formation_is_a_permutation_and_sorted_for_squared(x, xf):
    x = np.array(x)
    xf = np.array(xf[: len(x)])
    out = permute_formation(x, xf, cost="sqeuclidean")
    assert sorted(out.tolist()) == sorted(xf.tolist())
    # squared cost in 1-D: optimal cost equals that of the sorted matching
    sorted_cost = np.sum((np.sort(x) - np.sort(xf)) ** 2)
    assert np.sum((x - out) ** 2) == pytest.approx(sorted_cost, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("method", ["auto", "lp", "lsa", "auction", "sparse"])
def test_assign_methods_agree_with_scipy(method):
    rng = np.random.default_rng(2)
    for _ in range(10):
        n = int(rng.integers(2, 15))
        p, g = rng.random((n, 2)), rng.random((n + int(rng.integers(0, 3)), 2))
        for cost in ("euclidean", "sqeuclidean"):
            c = cost_matrix(p, g, cost)
            r0, c0 = scipy_lsa(c)
            res = assign(p, g, cost=cost, method=method)
            assert res.total == pytest.approx(c[r0, c0].sum(), rel=1e-9, abs=1e-12)
            assert np.unique(res.slot_of).size == n


def test_bottleneck_against_brute_force():
    rng = np.random.default_rng(4)
    for _ in range(60):
        n = int(rng.integers(1, 8))
        p, g = rng.random((n, 2)), rng.random((n, 2))
        d = cdist(p, g)
        perms = list(itertools.permutations(range(n)))
        best = min(max(d[i, q[i]] for i in range(n)) for q in perms)
        # among bottleneck-optimal matchings the least total
        best_total = min(sum(d[i, q[i]] for i in range(n)) for q in perms
                         if max(d[i, q[i]] for i in range(n)) <= best + 1e-15)
        res = assign(p, g, objective="bottleneck")
        assert res.longest == pytest.approx(best, abs=1e-12)
        assert res.total == pytest.approx(best_total, abs=1e-12)
        col, t = bottleneck_assignment(d)
        assert t == pytest.approx(best)


def test_bottleneck_not_above_sum_optimum_longest():
    rng = np.random.default_rng(8)
    p, g = rng.random((30, 2)), rng.random((30, 2))
    b = assign(p, g, objective="bottleneck")
    s = assign(p, g, objective="sum")
    assert b.longest <= s.longest + 1e-12
    assert b.total_distance >= s.total_distance - 1e-12


def test_auction_within_eps_bound():
    rng = np.random.default_rng(6)
    for _ in range(40):
        n = int(rng.integers(2, 20))
        c = rng.random((n, n)) * 10
        eps = float(rng.choice([1e-1, 1e-2, 1e-3]))
        res = auction_assignment(c, eps=eps)
        r0, c0 = scipy_lsa(c)
        gap = c[np.arange(n), res.col4row].sum() - c[r0, c0].sum()
        assert np.unique(res.col4row).size == n
        assert -1e-9 <= gap <= res.bound + 1e-9
        assert res.bound == pytest.approx(n * res.eps)


def test_auction_exact_on_integer_costs():
    rng = np.random.default_rng(9)
    for _ in range(40):
        n, m = int(rng.integers(1, 12)), int(rng.integers(12, 15))
        c = rng.integers(0, 20, (n, m)).astype(float)
        res = auction_assignment(c)
        assert res.exact and res.bound == 0.0
        r0, c0 = scipy_lsa(c)
        assert c[np.arange(n), res.col4row].sum() == c[r0, c0].sum()


def test_distributed_auction_gap_and_messages():
    rng = np.random.default_rng(10)
    for n in (4, 8, 12):
        p, g = rng.random((n, 2)), rng.random((n, 2))
        c = cdist(p, g)
        res = distributed_auction(c, _ring(n), eps=1e-3)
        r0, c0 = scipy_lsa(c)
        gap = c[np.arange(n), res.col4row].sum() - c[r0, c0].sum()
        assert -1e-12 <= gap <= res.bound + 1e-12
        # every round each vehicle sends to both ring neighbours
        assert res.messages == 2 * n * res.rounds


def test_partial_knowledge_learn_rounds_on_path_graph():
    n = 6
    path = np.zeros((n, n))
    for i in range(n - 1):
        path[i, i + 1] = path[i + 1, i] = 1
    rng = np.random.default_rng(1)
    p, g = rng.random((n, 2)), rng.random((n, 2))
    res = assign(p, g, known=[0], graph=path, method="distributed", eps=1e-4)
    assert res.learn_rounds.tolist() == [0, 1, 2, 3, 4, 5]  # hops from vehicle 0
    assert 0 <= res.gap <= res.stats["bound"] + 1e-12
    full = assign(p, g, graph=path, method="distributed", eps=1e-4)
    assert res.stats["rounds"] >= full.stats["rounds"]  # learning delays agreement
    with pytest.raises(DisconnectedGraphError, match="vehicle 5 cannot learn"):
        cut = path.copy()
        cut[4, 5] = cut[5, 4] = 0
        assign(p, g, known=[0], graph=cut)


def test_points_sparse_certificate_and_fallbacks():
    rng = np.random.default_rng(12)
    p, g = rng.random((400, 2)), rng.random((400, 2))
    p[:200] = 0.5 + 0.01 * p[:200]  # half the vehicles in one tight cluster
    for squared in (False, True):
        col, u, v, stats, scale = solve_points_sparse(p, g, squared=squared)
        c = cdist(p, g, "sqeuclidean" if squared else "euclidean")
        r0, c0 = scipy_lsa(c)
        assert not stats.fallback and stats.certified
        assert c[np.arange(400), col].sum() == pytest.approx(c[r0, c0].sum(), rel=1e-12)
        # the returned duals (in scaled units) certify: reduced costs >= 0 everywhere,
        # 0 on the matching, recomputed here from scipy's matrix
        red = c * (scale ** 2 if squared else scale) - u[:, None] - v[None, :]
        assert red.min() >= -1e-12
        assert np.abs(red[np.arange(400), col]).max() <= 1e-12


def test_assign_bad_inputs():
    with pytest.raises(UnknownNameError, match="cost='manhattan' is not known"):
        assign([0.0], [1.0], cost="manhattan")
    with pytest.raises(UnknownNameError, match="objective='mean' is not known"):
        assign([0.0], [1.0], objective="mean")
    with pytest.raises(ShapeMismatchError, match="slots has 1 rows: expected at least one"):
        assign([0.0, 1.0], [1.0])
    with pytest.raises(ShapeMismatchError, match="positions have 2 coordinates and slots 1"):
        assign([[0.0, 1.0]], [1.0])
    with pytest.raises(InvalidParameterError, match="at least one vehicle must know"):
        assign([0.0, 1.0], [1.0, 2.0], known=np.zeros(2, bool))
    with pytest.raises(InvalidParameterError, match="known=.* is invalid: expected vehicle"):
        assign([0.0, 1.0], [1.0, 2.0], known=[5])
    with pytest.raises(InvalidParameterError, match="method=.lp. is invalid with objective"):
        assign([0.0, 1.0], [1.0, 2.0], objective="bottleneck", method="lp")
    with pytest.raises(InvalidParameterError, match="eps=-1 is invalid"):
        assign([0.0, 1.0], [1.0, 2.0], method="auction", eps=-1)
    with pytest.raises(ValueError, match="non-finite"):
        assign([np.nan, 1.0], [1.0, 2.0])


def test_result_is_frozen():
    r = assign([0.0, 1.0], [1.0, 2.0])
    with pytest.raises(AttributeError):
        r.total = 0.0


def _brute_bottleneck(d, c):
    """(longest, least total among the matchings with that longest), exact comparisons."""
    n, m = d.shape
    best = None
    for q in itertools.permutations(range(m), n):
        mx = max(d[i, q[i]] for i in range(n))
        sm = sum(c[i, q[i]] for i in range(n))
        if best is None or mx < best[0] or (mx == best[0] and sm < best[1]):
            best = (mx, sm)
    return best


@pytest.mark.parametrize("path", ["matrix", "k-d trees"])
@pytest.mark.parametrize("cost", ["euclidean", "sqeuclidean"])
def test_bottleneck_lexicographic_against_brute_force(monkeypatch, path, cost):
    # longest trip first, then the total of the chosen cost among the matchings achieving it;
    # rectangular instances and integer coordinates (many exact ties: their distances are
    # computed exactly alike however the points are centred and scaled) included
    import optform.assignment._bottleneck as B

    if path == "k-d trees":
        monkeypatch.setattr(B, "_DENSE_MAX", 0)
    rng = np.random.default_rng(21)
    for t in range(40):
        n = int(rng.integers(1, 6))
        m = n + int(rng.integers(0, 3))
        p, g = rng.random((n, 2)), rng.random((m, 2))
        if t % 2:
            p, g = rng.integers(0, 3, (n, 2)).astype(float), rng.integers(0, 3, (m, 2)).astype(float)
        d = cdist(p, g)
        c = d ** 2 if cost == "sqeuclidean" else d
        mx, sm = _brute_bottleneck(d, c)
        res = assign(p, g, cost=cost, objective="bottleneck", method="sparse")
        assert res.longest == pytest.approx(mx, abs=1e-12)
        assert res.total <= sm + 1e-12
        assert res.certified


def test_bottleneck_on_a_line_is_the_sorted_matching():
    rng = np.random.default_rng(5)
    x, y = rng.random(300), rng.random(300) + 0.3
    res = assign(x, y, objective="bottleneck")
    assert res.method == "sorted"
    d = np.abs(x[:, None] - y[None, :])
    col, t = bottleneck_assignment(d)  # the general threshold search agrees
    assert res.longest == pytest.approx(t, abs=1e-15)
    assert res.slot_of.tolist() == np.argsort(y)[np.argsort(np.argsort(x))].tolist()


@pytest.mark.parametrize("layout", ["uniform", "clustered"])
def test_bottleneck_kd_tree_path_matches_matrix_path(monkeypatch, layout):
    # two independent searches: k-d-tree candidate graphs and a sparse tie-break, against
    # dense threshold tests on the distance matrix and a dense tie-break
    import optform.assignment._bottleneck as B

    rng = np.random.default_rng(6)
    g = rng.random((350, 2)) * (10 if layout == "clustered" else 1)
    if layout == "clustered":  # 8 tight clusters of vehicles, slots spread (issue 24)
        p = rng.random((8, 2))[rng.integers(0, 8, 300)] * 10 + rng.normal(size=(300, 2)) * .05
    else:
        p = rng.random((300, 2))
    b = assign(p, g, objective="bottleneck")  # dense distance matrix
    monkeypatch.setattr(B, "_DENSE_MAX", 0)
    a = assign(p, g, objective="bottleneck", method="sparse")  # k-d trees
    assert a.longest == pytest.approx(b.longest, abs=1e-14)
    assert a.total == pytest.approx(b.total, rel=1e-12)
    assert a.certified and b.certified


def test_dense_threshold_against_brute_force():
    # the smallest entry whose graph has a full matching, with ties and forbidden pairs
    from optform.assignment._bottleneck import dense_threshold

    rng = np.random.default_rng(22)
    for t in range(200):
        n = int(rng.integers(1, 6))
        m = n + int(rng.integers(0, 3))
        d = rng.integers(0, 5, (n, m)).astype(float) if t % 2 else rng.random((n, m))
        d[rng.random((n, m)) < 0.2] = np.inf
        maxima = [max(d[i, q[i]] for i in range(n))
                  for q in itertools.permutations(range(m), n)]
        feasible = [x for x in maxima if np.isfinite(x)]
        got, col, _ = dense_threshold(d)  # minimax augmenting paths
        if not feasible:
            assert got is None
            continue
        assert got == min(feasible)
        assert np.unique(col).size == n and max(d[i, col[i]] for i in range(n)) == got
