"""linear_sum_assignment: every method against scipy's optimum (independent solver)."""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment as scipy_lsa

from optform.assignment import AssignmentLP, linear_sum_assignment
from optform.errors import InfeasibleError, NonFiniteError, ShapeMismatchError, UnknownNameError

METHODS = [("lp", "HIGHS"), ("lp", "CLARABEL"), ("lsa", None), ("auction", None),
           ("sparse", None), ("auto", None)]


def _instances(seed, count):
    rng = np.random.default_rng(seed)
    for t in range(count):
        n, m = int(rng.integers(1, 10)), int(rng.integers(1, 10))
        kind = t % 3
        if kind == 0:
            c = rng.random((n, m))
        elif kind == 1:
            c = rng.integers(0, 4, (n, m)).astype(float)  # many ties
        else:
            c = rng.normal(size=(n, m)) * 100
        yield c


def _check_same_optimum(c, method, solver, maximize=False):
    r0, c0 = scipy_lsa(c, maximize=maximize)
    r, col = linear_sum_assignment(c, maximize=maximize, method=method, solver=solver)
    assert r.shape == col.shape == (min(c.shape),)
    assert np.all(np.diff(r) > 0)  # sorted, distinct rows
    assert np.unique(col).size == col.size  # a permutation / injective
    tol = 1e-7 * (1 + np.abs(c[np.isfinite(c)]).sum())
    assert abs(c[r, col].sum() - c[r0, c0].sum()) <= tol


@pytest.mark.parametrize("method,solver", METHODS)
def test_matches_scipy_on_seeded_instances(method, solver):
    # 120 instances per method: square, rectangular, integer costs with ties, negative costs
    for c in _instances(7, 120):
        _check_same_optimum(c, method, solver)


@pytest.mark.parametrize("method,solver", METHODS)
def test_maximize_matches_scipy(method, solver):
    for c in _instances(11, 30):
        _check_same_optimum(c, method, solver, maximize=True)


@pytest.mark.parametrize("method,solver", METHODS)
def test_forbidden_pairs_respected(method, solver):
    rng = np.random.default_rng(3)
    done = 0
    while done < 25:
        n, m = int(rng.integers(2, 9)), int(rng.integers(2, 9))
        c = rng.integers(0, 6, (n, m)).astype(float)
        c[rng.random((n, m)) < 0.3] = np.inf
        try:
            scipy_lsa(c)
        except ValueError:
            with pytest.raises(InfeasibleError, match="cost matrix is infeasible"):
                linear_sum_assignment(c, method=method, solver=solver)
            continue
        r, col = linear_sum_assignment(c, method=method, solver=solver)
        assert np.isfinite(c[r, col]).all()
        _check_same_optimum(c, method, solver)
        done += 1


@pytest.mark.parametrize("solver", ["HIGHS", "CLARABEL"])
def test_three_way_tie_returns_permutation(solver):
    # [P] Fig. 14 set-up: x0 = [8, 9, 10], x_d = [1, 4, 7], cost |x_i - x_d,j| (eq 51).
    # Every vehicle is right of every slot, so all 6 permutations cost 27 - 12 = 15.
    x0, xd = np.array([8.0, 9, 10]), np.array([1.0, 4, 7])
    c = np.abs(x0[:, None] - xd[None, :])
    r, col = linear_sum_assignment(c, method="lp", solver=solver)
    assert sorted(col.tolist()) == [0, 1, 2]
    assert c[r, col].sum() == pytest.approx(15.0)


def test_clarabel_returns_face_centre_that_is_rounded():
    # docs/corrections.md, C17: interior point returns Q = 1/3 on the 3-way tie; we still get a permutation.
    c = np.abs(np.array([8.0, 9, 10])[:, None] - np.array([1.0, 4, 7])[None, :])
    lp = AssignmentLP(3, 3, solver="CLARABEL")
    _, col = lp.solve(c)
    q = lp.q_matrix()
    assert np.allclose(q, 1 / 3, atol=1e-4)
    assert sorted(col.tolist()) == [0, 1, 2]


@pytest.mark.parametrize("solver,resolve", [("HIGHS", "highspy"), ("HIGHS", "cvxpy"),
                                            ("CLARABEL", "cvxpy")])
def test_lp_is_dpp_and_resolves_with_new_cost(solver, resolve):
    rng = np.random.default_rng(0)
    lp = AssignmentLP(6, 6, solver=solver, resolve=resolve)
    assert lp.problem.is_dpp()
    for _ in range(5):
        c = rng.random((6, 6))
        _, col = lp.solve(c)
        r0, c0 = scipy_lsa(c)
        assert c[np.arange(6), col].sum() == pytest.approx(c[r0, c0].sum(), abs=1e-9)
    assert lp.solves == 5
    assert set(lp.timings) >= {"build", "compile", "solver", "round", "total"}


def test_lp_highspy_resolve_rectangular_and_bad_resolve():
    rng = np.random.default_rng(1)
    lp = AssignmentLP(4, 7, solver="HIGHS", resolve="highspy")
    for _ in range(4):
        c = rng.integers(0, 3, (4, 7)).astype(float)
        _, col = lp.solve(c)
        r0, c0 = scipy_lsa(c)
        assert c[np.arange(4), col].sum() == c[r0, c0].sum()
    with pytest.raises(UnknownNameError, match="resolve='highspy' is not known"):
        AssignmentLP(3, 3, solver="CLARABEL", resolve="highspy")


@pytest.mark.parametrize("shape", [(0, 0), (0, 3), (3, 0)])
@pytest.mark.parametrize("method", ["lp", "lsa", "auction", "sparse", "auto"])
def test_empty_shapes(shape, method):
    r, c = linear_sum_assignment(np.zeros(shape), method=method)
    assert r.size == 0 and c.size == 0
    assert r.dtype.kind == "i" and c.dtype.kind == "i"


@pytest.mark.parametrize("method", ["lp", "lsa", "auction", "sparse", "auto"])
def test_bad_inputs_raise_like_scipy(method):
    with pytest.raises(NonFiniteError, match="invalid numeric entries"):
        linear_sum_assignment([[np.nan, 1.0], [1.0, 2.0]], method=method)
    with pytest.raises(NonFiniteError, match="invalid numeric entries"):
        linear_sum_assignment([[-np.inf, 1.0], [1.0, 2.0]], method=method)
    with pytest.raises(NonFiniteError, match="invalid numeric entries"):
        linear_sum_assignment([[np.inf, 1.0], [1.0, 2.0]], maximize=True, method=method)
    with pytest.raises(InfeasibleError, match="cost matrix is infeasible"):
        linear_sum_assignment([[np.inf, np.inf], [1.0, 2.0]], method=method)
    with pytest.raises(ShapeMismatchError, match="2-D"):
        linear_sum_assignment([1.0, 2.0], method=method)
    with pytest.raises(ValueError):  # still a ValueError for code written against scipy
        linear_sum_assignment(np.zeros((2, 2, 2)), method=method)


def test_minus_inf_is_forbidden_when_maximizing():
    c = np.array([[-np.inf, 1.0], [1.0, -np.inf]])
    for method in ("lp", "auction", "sparse"):
        r, col = linear_sum_assignment(c, maximize=True, method=method)
        assert col.tolist() == [1, 0]


def test_unknown_method_and_solver():
    with pytest.raises(UnknownNameError, match="method='simplex' is not known"):
        linear_sum_assignment(np.eye(2), method="simplex")
    with pytest.raises(UnknownNameError, match="solver='GUROBI' is not known"):
        linear_sum_assignment(np.eye(2), method="lp", solver="GUROBI")
    with pytest.raises(ValueError, match="only method='lp' takes a solver"):
        linear_sum_assignment(np.eye(2), method="lsa", solver="HIGHS")


def test_boolean_and_integer_matrices():
    b = np.array([[True, False], [False, True]])
    r, c = linear_sum_assignment(b, method="lp")
    assert c.tolist() == [1, 0]  # zero-cost diagonal of the complement
    i = np.array([[4, 1, 3], [2, 0, 5], [3, 2, 2]])
    assert linear_sum_assignment(i, method="auction")[1].tolist() == [1, 0, 2]


def test_sparse_solver_larger_geometric_instances():
    # certified sparse solver vs scipy on point clouds, including clusters (Hall failures
    # on the k-nearest graph) and rectangular shapes
    from scipy.spatial.distance import cdist

    rng = np.random.default_rng(5)
    for n, m, clustered in [(200, 200, False), (150, 220, False), (180, 180, True)]:
        p = rng.random((n, 2))
        g = rng.random((m, 2))
        if clustered:
            p[: n // 2] *= 0.05
        for metric in ("euclidean", "sqeuclidean"):
            c = cdist(p, g, metric)
            _check_same_optimum(c, "sparse", None)


def test_rectangular_support_rounding_counterexample():
    # Found by the seeded cross-check: CLARABEL's interior solution of this 8 x 9 LP has a
    # support containing a full matching of cost 3 while the optimum is 2 (a slot with a
    # negative dual can be left out). Rounding by the cheapest matching of the support fixes it.
    c = np.array([[4, 3, 2, 3, 1, 0, 4, 2, 0], [0, 4, 3, 0, 2, 1, 4, 4, 1],
                  [0, 4, 1, 0, 3, 4, 1, 3, 4], [3, 1, 3, 2, 0, 1, 4, 0, 2],
                  [1, 0, 4, 1, 1, 2, 1, 0, 4], [3, 4, 2, 2, 4, 0, 4, 1, 3],
                  [3, 1, 1, 1, 4, 4, 1, 0, 4], [3, 3, 2, 1, 3, 2, 4, 4, 3]], dtype=float)
    r0, c0 = scipy_lsa(c)
    assert c[r0, c0].sum() == 2.0
    lp = AssignmentLP(8, 9, solver="CLARABEL")
    _, col = lp.solve(c)
    assert c[np.arange(8), col].sum() == 2.0


@pytest.mark.parametrize("k,extra", [(2, 0), (4, 0), (4, 9), (7, 3)])
def test_identical_rows_solved_as_groups(k, extra):
    # vehicles sharing positions: the rows repeat; auto solves each group of identical rows
    # as one source (optform.assignment._dense.group_sap) and reaches scipy's optimum
    from scipy.spatial.distance import cdist

    from optform.assignment import solve_lsap

    rng = np.random.default_rng(k + extra)
    n = 240
    p = np.repeat(rng.random((n // k + 1, 2)), k, axis=0)[:n][rng.permutation(n)]
    c = cdist(p, rng.random((n + extra, 2)))
    from optform.assignment._dense import row_groups
    from optform.assignment._normalize import normalise

    groups = row_groups(normalise(c))
    assert groups is not None and groups[0].size == np.unique(p, axis=0).shape[0]
    for i in range(n):  # every row is identical to its group's representative
        assert np.array_equal(c[i], c[groups[0][groups[1][i]]])
    res = solve_lsap(c)
    assert res.certified
    r0, c0 = scipy_lsa(c)
    assert c[res.row_ind, res.col_ind].sum() == pytest.approx(c[r0, c0].sum(), rel=1e-12)


@pytest.mark.parametrize("kind", ["rank one", "separated", "clustered"])
def test_non_local_optima_take_the_auction(kind):
    # the greedy zero matching covers few rows: auto takes the auction (then exact repair)
    from scipy.spatial.distance import cdist

    from optform.assignment import solve_lsap

    rng = np.random.default_rng(1)
    n = 200
    if kind == "rank one":
        c = np.outer(rng.random(n), rng.random(n))
    elif kind == "separated":
        c = cdist(rng.normal(size=(n, 2)) * 0.1, rng.normal(size=(n, 2)) * 0.1 + [10, 0])
    else:
        p = rng.random((8, 2))[rng.integers(0, 8, n)] * 10 + rng.normal(size=(n, 2)) * 0.05
        c = cdist(p, rng.random((n, 2)) * 10, "sqeuclidean")
    res = solve_lsap(c)
    assert res.method == "auction" and res.certified and not res.fallback
    r0, c0 = scipy_lsa(c)
    assert c[res.row_ind, res.col_ind].sum() == pytest.approx(c[r0, c0].sum(), rel=1e-12)
