"""Certificates at any dynamic range (issue 24, item 1).

Independent references: the optimum by brute force over every injective map of
the rows, summed in exact rational arithmetic (``fractions.Fraction`` holds a
float64 exactly); scipy's ``linear_sum_assignment`` on the raw matrix. What a
certified answer promises (:mod:`optform.assignment._certify`): its exact
total exceeds the exact optimum by at most ``gap_bound``, and ``gap_bound``
is at most its ``tolerance``, ``1e-12`` of the reduced total (at most the
total's magnitude) plus half an ulp of each entry used. The tests check the
promise against the exact optimum, not against the bound's own arithmetic.
"""

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment as scipy_lsa

from optform.assignment import solve_lsap
from optform.assignment._exact import rational_assignment, refine
from optform.assignment._normalize import normalise

METHODS = [("lp", "HIGHS"), ("lsa", None), ("auction", None), ("sparse", None), ("auto", None)]
RTOL = 1e-12
HALF_ULP = 2.0 ** -53


def _total(c, rows, cols):
    return sum((Fraction(float(c[i, j])) for i, j in zip(rows, cols, strict=True)), Fraction(0))


def _optimum(c):
    """Exact optimum of a (n, m) matrix, n <= m or transposed, by brute force (+inf
    entries forbidden)."""
    t = c if c.shape[0] <= c.shape[1] else c.T
    n, m = t.shape
    return min(_total(t, range(n), p) for p in itertools.permutations(range(m), n)
               if np.isfinite(t[range(n), list(p)]).all())


def _check_promise(c, res, opt):
    """The certified promise, in exact arithmetic, and agreement with scipy's total."""
    got = _total(c, res.row_ind, res.col_ind)
    used = math.fsum(abs(float(c[i, j])) for i, j in zip(res.row_ind, res.col_ind,
                                                          strict=True))
    assert got >= opt
    if res.certified:
        assert got - opt <= Fraction(res.gap_bound), (res, float(got - opt))
        assert res.gap_bound <= res.tolerance
        # the tolerance itself: 1e-12 of the total's magnitude plus half an ulp of each
        # entry used (independent of the reduced total optform computes)
        assert got - opt <= Fraction(RTOL) * abs(got) + Fraction(HALF_ULP) * Fraction(used)
        assert res.verification in ("float64", "compensated", "exact", "rational")
    r0, c0 = scipy_lsa(c)
    ref = math.fsum(float(c[i, j]) for i, j in zip(r0, c0, strict=True))
    mine = float(got)
    assert abs(mine - ref) <= RTOL * abs(ref) + 2 * HALF_ULP * used + 1e-300, (mine, ref)


def _wide(rng, n, m, signed):
    c = 10.0 ** rng.uniform(-300, 300, (n, m))
    if signed:
        c *= rng.choice([-1.0, 1.0], (n, m))
    return c


@given(seed=st.integers(0, 2 ** 32 - 1), shape=st.tuples(st.integers(1, 6), st.integers(1, 6)),
       signed=st.booleans(), maximize=st.booleans())
@settings(max_examples=120, deadline=None)
def test_hypothesis_magnitudes_1e_minus_300_to_1e300_in_one_matrix(seed, shape, signed,
                                                                   maximize):
    rng = np.random.default_rng(seed)
    c = _wide(rng, *shape, signed)
    cc = -c if maximize else c
    opt = _optimum(cc)
    for method, solver in METHODS:
        res = solve_lsap(c, maximize=maximize, method=method, solver=solver)
        _check_promise(cc, res, opt)
        if method != "lsa":
            assert res.certified, (method, res.reason)


def _mix_3x3(seed):
    """The issue's matrix: entries near 1e-12 and near 1e12 in one 3 x 3 matrix."""
    rng = np.random.default_rng(seed)
    c = rng.random((3, 3)) * 1e-12
    big = rng.random((3, 3)) < 0.5
    c[big] = rng.random(int(big.sum())) * 1e12
    return c


@pytest.mark.parametrize("seeds", [range(40)])
def test_issue_3x3_mixing_1e_minus_12_and_1e12(seeds):
    # before: lp wrong 163 times in 400, auction 96, sparse 88, each certified=True
    for seed in seeds:
        c = _mix_3x3(seed)
        opt = _optimum(c)
        for method, solver in METHODS:
            res = solve_lsap(c, method=method, solver=solver)
            _check_promise(c, res, opt)
            assert res.certified or method == "lsa"


@pytest.mark.slow
def test_issue_3x3_mixing_400_seeds():
    test_issue_3x3_mixing_1e_minus_12_and_1e12(range(400))


@pytest.mark.parametrize("method", ["auto", "sparse", "auction"])
def test_issue_n1000_mixing_leaves_no_certified_wrong_answer(method):
    # before: at n = 1000 auto was 22 % over in 2 of 3 once off its dense path
    for seed in range(2):
        rng = np.random.default_rng(seed)
        c = rng.random((1000, 1000)) * 1e-12
        big = rng.random((1000, 1000)) < 0.5
        c[big] = rng.random(int(big.sum())) * 1e12
        res = solve_lsap(c, method=method)
        r0, c0 = scipy_lsa(c)
        ref = math.fsum(c[r0, c0].tolist())
        mine = math.fsum(c[res.row_ind, res.col_ind].tolist())
        assert res.certified
        assert abs(mine - ref) <= RTOL * ref
        assert res.gap_bound <= RTOL * mine  # relative to the total: ~1e-24 here, not ~1


def test_fallbacks_say_what_they_did():
    # a dense answer whose float64 duals cannot resolve 1e-231 beside 1e268: the capped
    # re-solve answers, certified by compensated arithmetic, and the result says so
    c = np.array([[1.127e268, 3.910e-187, 3.757e-193, 8.581e-91],
                  [2.112e-162, 1.851e102, 1.116e-231, 6.104e237],
                  [7.556e214, 4.968e-299, 7.580e24, 1.291e-236],
                  [5.929e-146, 1.373e-50, 1.478e-28, 7.726e-20]])
    res = solve_lsap(c)
    assert res.certified and res.fallback and res.method == "capped"
    assert res.verification == "compensated" and "capped" in res.reason
    assert _total(c, res.row_ind, res.col_ind) == _optimum(c)


def test_rational_method_is_exact():
    rng = np.random.default_rng(5)
    for _ in range(30):
        n, m = int(rng.integers(1, 6)), int(rng.integers(1, 7))
        c = _wide(rng, min(n, m), max(n, m), signed=bool(rng.integers(2)))
        c[rng.random(c.shape) < 0.15] = np.inf
        try:
            prob = normalise(c)
        except ValueError:
            continue  # infeasible
        col = rational_assignment(prob)
        assert np.isfinite(c[range(c.shape[0]), col]).all()
        assert _total(c, range(c.shape[0]), col) == _optimum(c)


def test_capped_refinement_from_a_bad_start():
    # from the worst assignment, the capped re-solves reach the optimum and certify it
    c = _mix_3x3(0)
    prob = normalise(c)
    worst = max(itertools.permutations(range(3)), key=lambda p: _total(c, range(3), p))
    col, cert, rounds = refine(prob, np.array(worst))
    assert cert.ok and cert.verification == "compensated" and rounds >= 1
    assert _total(c, range(3), col) - _optimum(c) <= Fraction(cert.bound)
