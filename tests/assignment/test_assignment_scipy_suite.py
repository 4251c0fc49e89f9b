"""scipy's own linear_sum_assignment tests, run against every optform method.

The cases are imported from the installed scipy (``scipy/optimize/tests/
test_linear_assignment.py`` and the ``linear_sum_assignment`` cases of
``scipy/sparse/csgraph/tests/test_matching.py``), not copied: each scipy test
function is called with the module's ``linear_sum_assignment`` (or
``min_weight_full_bipartite_matching``, through an adapter that turns the
sparse biadjacency into a dense matrix with ``+inf`` for missing edges)
replaced by optform's with a given method.
"""

import functools

import numpy as np
import pytest
import scipy.optimize.tests.test_linear_assignment as T  # noqa: E402  (installed scipy tests)
import scipy.sparse as sp
import scipy.sparse.csgraph.tests.test_matching as M  # noqa: E402

from optform.assignment import linear_sum_assignment

METHODS = [("lp", "HIGHS"), ("lp", "CLARABEL"), ("lsa", None), ("auction", None),
           ("sparse", None), ("auto", None)]
IDS = [m if s is None else f"{m}-{s}" for m, s in METHODS]

# scipy keeps its small cases in an itertools.product shared by two modules: read it once
SMALL_CASES = list(M.linear_sum_assignment_test_cases)


def _params(fn):
    """The (kwargs) parametrisations of a scipy test function (one empty dict if none)."""
    marks = [mk for mk in getattr(fn, "pytestmark", []) if mk.name == "parametrize"]
    if not marks:
        return [{}]
    names, values = marks[0].args[0], marks[0].args[1]
    names = [x.strip() for x in names.split(",")]
    if values is M.linear_sum_assignment_test_cases:
        values = SMALL_CASES
    return [dict(zip(names, v if len(names) > 1 else (v,), strict=True)) for v in values]


LSA_TESTS = [name for name in dir(T) if name.startswith("test_")]
MWFBM_TESTS = ["test_min_weight_full_matching_trivial_graph",
               "test_min_weight_full_matching_infeasible_problems",
               "test_min_weight_full_matching_large_infeasible",
               "test_min_weight_full_matching_small_inputs"]


def _cases(module, names):
    out = []
    for name in names:
        fn = getattr(module, name)
        for k, kw in enumerate(_params(fn)):
            out.append(pytest.param(name, kw, id=f"{name}[{k}]"))
    return out


def _ours(method, solver):
    return functools.partial(linear_sum_assignment, method=method, solver=solver)


def _mwfbm_adapter(method, solver):
    """min_weight_full_bipartite_matching's call form on top of optform's solver."""
    def mwfbm(biadjacency, maximize=False):
        coo = sp.coo_array(biadjacency)
        dense = np.full(coo.shape, -np.inf if maximize else np.inf)
        dense[coo.row, coo.col] = coo.data
        return linear_sum_assignment(dense, maximize=maximize, method=method, solver=solver)
    return mwfbm


def test_scipy_cases_were_found():
    # the import is the data: if scipy moved or emptied its cases this suite would pass vacuously
    assert len(SMALL_CASES) == 10
    assert {"test_linear_sum_assignment_input_string", "test_constant_cost_matrix",
            "test_linear_sum_assignment_small_inputs",
            "test_two_methods_give_same_result_on_many_sparse_inputs"} <= set(LSA_TESTS)
    assert len(_cases(T, LSA_TESTS)) >= 20


# No deliberate differences: on a constant matrix (scipy's test_constant_cost_matrix)
# every permutation is optimal, and the LP, too, returns scipy's identity (the diagonal's
# matching inside the optimal face its duals prove, optform.assignment._lp).
DIFFERENCES: set[tuple[str, str]] = set()


@pytest.mark.parametrize("method,solver", METHODS, ids=IDS)
@pytest.mark.parametrize("name,kwargs", _cases(T, LSA_TESTS))
def test_scipy_linear_assignment_suite(monkeypatch, method, solver, name, kwargs):
    if (method, name) in DIFFERENCES:
        pytest.skip("deliberate difference: which optimal vertex the LP returns on ties")
    monkeypatch.setattr(T, "linear_sum_assignment", _ours(method, solver))
    getattr(T, name)(**kwargs)


@pytest.mark.parametrize("solver", ["HIGHS", "CLARABEL"])
def test_lp_returns_the_diagonal_among_tied_optima(solver):
    # scipy's vertex on ties: the identity on a constant matrix, and on a matrix whose
    # diagonal is one of several optima (each row has its optimal value twice); a matrix
    # where the diagonal is not optimal keeps the LP's (unique) optimum
    r, c = linear_sum_assignment(np.ones((8, 8)), method="lp", solver=solver)
    assert r.tolist() == c.tolist() == list(range(8))
    tied = np.array([[1.0, 1, 5], [5, 2, 2], [3, 9, 3]])  # diagonal 6, also (1,2,0): 6
    assert linear_sum_assignment(tied, method="lp", solver=solver)[1].tolist() == [0, 1, 2]
    assert linear_sum_assignment(tied, method="lsa")[1].tolist() == [0, 1, 2]  # scipy too
    strict = np.array([[5.0, 1], [1, 5]])
    assert linear_sum_assignment(strict, method="lp", solver=solver)[1].tolist() == [1, 0]


@pytest.mark.parametrize("method,solver", METHODS, ids=IDS)
@pytest.mark.parametrize("name,kwargs", _cases(M, MWFBM_TESTS))
def test_scipy_matching_suite(monkeypatch, method, solver, name, kwargs):
    monkeypatch.setattr(M, "min_weight_full_bipartite_matching", _mwfbm_adapter(method, solver))
    getattr(M, name)(**kwargs)
