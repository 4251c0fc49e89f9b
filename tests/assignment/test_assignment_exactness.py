"""Exactness at every scale, offset and tie pattern, for every method (issue 15).

The reference optimum is independent of optform: scipy's solver on the raw
matrix and on a matrix reduced here (row then column minima subtracted,
divided by its maximum), the better of the two by an exactly rounded sum of
the *raw* entries (``math.fsum``). A method passes when its total exceeds
that optimum by at most ``1e-12`` of ``max(reduced optimum, reduced spread)``
(the scale :mod:`optform.assignment._certify` promises), and when it says the
answer is certified.
"""

import itertools
import math
import threading
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment as scipy_lsa
from scipy.spatial.distance import cdist

from optform.assignment import AssignmentLP, assign, linear_sum_assignment, solve_lsap
from optform.errors import InvalidTypeError, NonFiniteError

METHODS = [("lp", "HIGHS"), ("lp", "CLARABEL"), ("lsa", None), ("auction", None),
           ("sparse", None), ("auto", None)]
IDS = [m if s is None else f"{m}-{s}" for m, s in METHODS]
RTOL = 1e-12
_SHRINK = 2.0 ** -60  # keeps fsum of entries near 1e300 finite


def _reference(c):
    """(t, rows, cols, reduced optimum, reduced spread) with t = c as n <= m."""
    t = np.asarray(c, float)
    t = t.T if t.shape[0] > t.shape[1] else t
    b = t - t.min(axis=1, keepdims=True)
    if b.shape[0] == b.shape[1]:
        b = b - b.min(axis=0)
    s = float(b[np.isfinite(b)].max())
    best = None
    for mat in (t, b / s if s > 0 else b):
        r, col = scipy_lsa(mat)
        tot = math.fsum((t[r, col] * _SHRINK).tolist())
        if best is None or tot < best[0]:
            best = (tot, r, col)
    _, r, col = best
    return t, r, col, math.fsum(b[r, col].tolist()), s


def rel_gap(c, row_ind, col_ind):
    """(total - optimum) / max(reduced optimum, reduced spread), exactly rounded."""
    t, r0, c0, opt_red, spread = _reference(c)
    if np.asarray(c).shape[0] > np.asarray(c).shape[1]:
        row_ind, col_ind = col_ind, row_ind
    g = math.fsum((np.concatenate([t[row_ind, col_ind], -t[r0, c0]]) * _SHRINK).tolist())
    return g / (max(opt_red, spread, 1e-300) * _SHRINK)


def _check(c, method, solver, maximize=False):
    res = solve_lsap(c, maximize=maximize, method=method, solver=solver)
    n = min(np.shape(c))
    assert res.row_ind.shape == res.col_ind.shape == (n,)
    assert np.all(np.diff(res.row_ind) > 0) and np.unique(res.col_ind).size == n
    cc = -np.asarray(c, float) if maximize else c
    assert rel_gap(cc, res.row_ind, res.col_ind) <= RTOL
    if method != "lsa":
        assert res.certified and res.gap_bound >= 0
    return res


def _case(name, n, rng):
    p, g = rng.random((n, 2)), rng.random((n, 2))
    if name == "euclidean x 1e-9":
        return cdist(p, g) * 1e-9
    if name == "euclidean x 1e-12":
        return cdist(p, g) * 1e-12
    if name == "squared 3-D duplicates at 5e5":
        q = np.repeat(rng.random((n // 4 + 1, 3)), 4, axis=0)[:n] * 100 + 5e5
        return cdist(q, rng.random((n, 3)) * 100 + 5e5, "sqeuclidean")
    if name == "1e8 + distance":
        return 1e8 + cdist(p, g)
    if name == "integers 0..3":
        return rng.integers(0, 4, (n, n)).astype(float)
    if name == "all equal":
        return np.full((n, n), 7.0)
    if name == "duplicated points":
        return cdist(np.repeat(p[: n // 4 + 1], 4, axis=0)[:n], g)
    if name == "rank one":
        return np.outer(rng.random(n), rng.random(n))
    if name == "rectangular":
        return cdist(p, rng.random((n + n // 8, 2)))
    raise AssertionError(name)


CASES = ["euclidean x 1e-9", "euclidean x 1e-12", "squared 3-D duplicates at 5e5",
         "1e8 + distance", "integers 0..3", "all equal", "duplicated points", "rank one",
         "rectangular"]


@pytest.mark.parametrize("method,solver", METHODS, ids=IDS)
@pytest.mark.parametrize("case", CASES)
def test_issue_cases_small(method, solver, case):
    # every method, including the LP, at a size where the LP takes a fraction of a second
    _check(_case(case, 64, np.random.default_rng(11)), method, solver)


@pytest.mark.parametrize("method", ["lsa", "auction", "sparse", "auto"])
@pytest.mark.parametrize("case", CASES)
def test_issue_cases_512(method, case):
    _check(_case(case, 512, np.random.default_rng(512)), method, None)


@pytest.mark.parametrize("method", ["sparse", "auto"])
@pytest.mark.parametrize("case", CASES[:4] + ["duplicated points"])
def test_issue_cases_1024(method, case):
    # the sizes of the reported sparse / auto failures (scaled, offset); ties at 512 above
    _check(_case(case, 1024, np.random.default_rng(1024)), method, None)


@pytest.mark.parametrize("case", CASES[:4])
def test_issue_cases_lp_256(case):
    # HiGHS at N = 256 (65536 LP variables); CLARABEL at 64 above and 128 in the slow step
    _check(_case(case, 256, np.random.default_rng(3)), "lp", "HIGHS")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["sparse", "auto", "auction"])
@pytest.mark.parametrize("case", CASES[:4] + ["duplicated points"])
def test_issue_cases_4096(method, case):
    _check(_case(case, 4096, np.random.default_rng(40)), method, None)


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_issue_cases_lp_clarabel_128(case):
    _check(_case(case, 128, np.random.default_rng(5)), "lp", "CLARABEL")


@pytest.mark.parametrize("method,solver", METHODS, ids=IDS)
def test_lp_failures_of_the_issue_scales(method, solver):
    # uniform costs scaled 1e-12 .. 1e300, 2x2 to 60x60: HiGHS returned 'Solve error' /
    # 'Unknown' on several of these before normalisation; every method must solve them
    rng = np.random.default_rng(1)
    for scale in (1e-12, 1e-9, 1e-6, 1e18, 1e19, 1e20, 1e300):
        for n in (2, 7, 60):
            c = rng.random((n, n)) * scale
            _check(c, method, solver)
            _check(c, method, solver, maximize=True)


@pytest.mark.parametrize("method,solver", METHODS, ids=IDS)
def test_uint64_near_2_63_and_small_dtypes(method, solver):
    rng = np.random.default_rng(2)
    big = (2 ** 63 + rng.integers(0, 2 ** 40, (9, 9)).astype(np.uint64) * 1024).astype(np.uint64)
    for c in (big, rng.integers(-5, 5, (6, 8)).astype(np.int8),
              rng.random((7, 5)).astype(np.float16), rng.random((5, 5)).astype(np.float32),
              rng.random((6, 6)) > 0.5):
        res = solve_lsap(c, method=method, solver=solver)
        r0, c0 = scipy_lsa(c)  # scipy converts to float64 the same way
        f = np.asarray(c, np.float64)
        assert math.fsum(f[res.row_ind, res.col_ind].tolist()) == pytest.approx(
            math.fsum(f[r0, c0].tolist()), rel=1e-15, abs=0)


@pytest.mark.parametrize("method,solver", METHODS, ids=IDS)
def test_non_numeric_costs_raise_typeerror_like_scipy(method, solver):
    bad = [np.identity(3).astype(str), np.array([[1, 2], [3, 4]], dtype=object),
           np.eye(2) * 1j, np.array([[1, 2], [3, 4]], dtype="m8[s]"),
           np.array([[1, 2], [3, 4]], dtype="M8[s]"), np.eye(3, dtype=np.longdouble)]
    for c in bad:
        with pytest.raises(TypeError, match="Cannot cast array data") as info:
            linear_sum_assignment(c, method=method, solver=solver)
        assert isinstance(info.value, InvalidTypeError)
        with pytest.raises(TypeError):
            scipy_lsa(c)  # the same class of error as scipy's
    with pytest.raises(NonFiniteError, match="invalid numeric entries"):
        linear_sum_assignment([[1, None], [2, 3]], method=method, solver=solver)


@given(exponent=st.floats(-15, 15), offset=st.sampled_from([0.0, 1.0, 1e3, 1e6, 1e8]),
       seed=st.integers(0, 2 ** 32 - 1), kind=st.sampled_from(["uniform", "points", "ties"]),
       shape=st.tuples(st.integers(1, 9), st.integers(1, 9)), maximize=st.booleans())
@settings(max_examples=120, deadline=None)
def test_hypothesis_scale_and_offset_invariance(exponent, offset, seed, kind, shape, maximize):
    rng = np.random.default_rng(seed)
    n, m = shape
    if kind == "uniform":
        c = rng.random((n, m))
    elif kind == "points":
        c = cdist(rng.random((n, 2)), rng.random((m, 2)))
    else:
        c = rng.integers(0, 3, (n, m)).astype(float)
    c = (c + offset) * 10.0 ** exponent
    for method, solver in METHODS:
        if method == "lp" and solver == "CLARABEL" and seed % 4:
            continue  # a quarter of the examples for the slowest back end
        _check(c, method, solver, maximize=maximize)


@pytest.mark.parametrize("method,solver", METHODS, ids=IDS)
def test_threads_call_at_once(method, solver):
    # the issue: two threads on 48 x 48 segfaulted or got 'Not Set' from a shared model
    rng = np.random.default_rng(9)
    mats = [rng.random((48, 48)) * 10.0 ** rng.integers(-9, 9) for _ in range(6)]
    opts = [c[scipy_lsa(c)].sum() for c in mats]
    errors, done = [], []
    start = threading.Barrier(4)

    def work(k):
        try:
            start.wait()
            for t in range(6 if method == "lp" else 12):
                i = (k + t) % len(mats)
                r, col = linear_sum_assignment(mats[i], method=method, solver=solver)
                assert mats[i][r, col].sum() == pytest.approx(opts[i], rel=1e-12)
                done.append(1)
        except Exception as exc:  # collected: pytest cannot see exceptions in threads
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors, errors[:3]
    assert len(done) == 4 * (6 if method == "lp" else 12)


def test_assignment_lp_object_shared_between_threads():
    lp = AssignmentLP(20, 20)
    rng = np.random.default_rng(4)
    mats = [rng.random((20, 20)) for _ in range(4)]
    errors = []

    def work(c):
        try:
            for _ in range(5):
                _, col = lp.solve(c)
                assert c[np.arange(20), col].sum() == pytest.approx(c[scipy_lsa(c)].sum(), rel=1e-12)
        except Exception as exc:
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(c,)) for c in mats]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors, errors[:3]


def test_lp_resolves_are_certified_at_every_scale():
    lp = AssignmentLP(12, 15)
    rng = np.random.default_rng(6)
    for scale in (1e-12, 1.0, 1e12, 1e300):
        c = rng.random((12, 15)) * scale
        _, col = lp.solve(c)
        assert rel_gap(c, np.arange(12), col) <= RTOL
        assert lp.last_certificate["certified"]


# ---------------------------------------------------------------- vehicle level
@pytest.mark.parametrize("cost", ["euclidean", "sqeuclidean"])
@pytest.mark.parametrize("duplicated", [False, True])
@pytest.mark.parametrize("offset", [0.0, 5e5, 5e6])
def test_assign_at_utm_offsets(cost, duplicated, offset):
    # 1024 vehicles in a 100 m field at UTM-like offsets: 1.2e-5 .. 12 % above optimal before
    rng = np.random.default_rng(int(offset) % 97 + duplicated)
    q = rng.random((1024, 2)) * 100
    if duplicated:
        q = np.repeat(q[:256], 4, axis=0)
    s = rng.random((1024, 2)) * 100
    q, s = q + offset, s + offset
    res = assign(q, s, cost=cost)
    c = cdist(q, s, cost)  # coordinate differences: exact at these offsets
    assert rel_gap(c, np.arange(1024), res.slot_of) <= RTOL
    assert res.certified and res.gap_bound >= 0


@pytest.mark.parametrize("method", ["auto", "sparse", "lsa", "auction", "lp"])
def test_assign_scaled_points(method):
    rng = np.random.default_rng(8)
    n = 48 if method == "lp" else 300
    p, g = rng.random((n, 3)) * 1e-9, rng.random((n, 3)) * 1e-9
    for cost in ("euclidean", "sqeuclidean"):
        res = assign(p, g, cost=cost, method=method)
        assert rel_gap(cdist(p, g, cost), np.arange(n), res.slot_of) <= RTOL
        assert res.certified or method == "lsa"


@pytest.mark.slow
@pytest.mark.parametrize("scale", [1e-9, 1e-12])
@pytest.mark.parametrize("method", ["auto", "sparse"])
def test_assign_4096_scaled(scale, method):
    rng = np.random.default_rng(1)
    p, g = rng.random((4096, 2)) * scale, rng.random((4096, 2)) * scale
    res = assign(p, g, method=method)
    assert rel_gap(cdist(p, g), np.arange(4096), res.slot_of) <= RTOL


# ---------------------------------------------------------------- the certificate itself
def _exact_total(c, cols):
    return sum(Fraction(float(c[i, j])) for i, j in enumerate(cols))


def test_certificate_rejects_a_suboptimal_matching():
    from optform.assignment._certify import certify
    from optform.assignment._normalize import normalise

    rng = np.random.default_rng(0)
    c = rng.random((30, 30))
    prob = normalise(c)
    _, col = scipy_lsa(c)
    worse = col.copy()
    worse[[0, 1]] = worse[[1, 0]]
    opt = _exact_total(c, col)
    # any duals: the bound must stay >= the true gap, so a worse matching is never accepted
    for u, v in ((np.zeros(30), np.zeros(30)), (prob.b().min(axis=1), np.zeros(30))):
        for cand in (col, worse):
            cert = certify(prob, cand, u, v)
            assert Fraction(cert.bound) >= _exact_total(c, cand) - opt
    assert not certify(prob, worse, np.zeros(30), np.zeros(30)).ok


@given(seed=st.integers(0, 2 ** 32 - 1), shape=st.tuples(st.integers(1, 6), st.integers(1, 8)),
       spread=st.floats(0, 300), compensated=st.booleans())
@settings(max_examples=120, deadline=None)
def test_certificate_bound_is_an_upper_bound_for_any_duals(seed, shape, spread, compensated):
    # LP weak duality, checked in exact rational arithmetic: for every assignment and every
    # (u, v) the bound >= total - optimum, at any dynamic range inside the matrix
    from optform.assignment._certify import certify_compensated, certify_float
    from optform.assignment._normalize import normalise

    rng = np.random.default_rng(seed)
    n, m = min(shape), max(shape)
    c = 10.0 ** rng.uniform(-spread, spread, (n, m)) * rng.choice([-1.0, 1.0], (n, m))
    prob = normalise(c)
    opt = min(_exact_total(c, p) for p in itertools.permutations(range(m), n))
    col = rng.permutation(m)[:n]
    near = prob.b()[np.arange(n), col]
    u = near + rng.normal(size=n) * 10.0 ** rng.uniform(-20, 0)
    v = -np.abs(rng.normal(size=m)) * 10.0 ** rng.uniform(-20, 0)
    if compensated:
        cert = certify_compensated(prob, col, u, v, 1.0 / prob.sigma)
    else:
        cert = certify_float(prob, col, u, v)
    assert cert.bound == np.inf or Fraction(cert.bound) >= _exact_total(c, col) - opt


def test_sparse_fallback_is_reported_and_exact():
    from optform.assignment._normalize import normalise
    from optform.assignment._sparse import solve_dense_sparse

    rng = np.random.default_rng(3)
    c = cdist(rng.random((300, 2)), rng.random((300, 2)))
    prob = normalise(c)
    from optform.assignment._certify import certify

    col, u, v, st_ = solve_dense_sparse(prob, k=2, max_rounds=1)  # too small to certify
    assert st_.fallback and st_.reason
    assert certify(prob, col, u, v).ok  # the exact dense answer and its duals
    assert rel_gap(c, np.arange(300), col) <= RTOL


def test_fallback_is_said_in_the_results(monkeypatch):
    # a candidate graph that may not grow: the sparse attempt gives up at once and an exact
    # dense solve answers; both the matrix and the vehicle-level results say so
    import optform.assignment._lsap as L

    monkeypatch.setattr(L, "EDGES_PER_ROW", {"auto": 1, "sparse": 1})
    rng = np.random.default_rng(2)
    p, g = rng.random((1000, 2)), rng.random((1000, 2))
    c = cdist(p, g)
    res = solve_lsap(c, method="sparse")
    assert res.fallback and "candidate graph" in res.reason and res.certified
    assert rel_gap(c, res.row_ind, res.col_ind) <= RTOL
    res = solve_lsap(c, method="auto")
    assert res.fallback and res.method == "auction" and res.certified
    a = assign(p, g, method="sparse")
    assert a.fallback and "candidate graph" in a.fallback_reason and a.certified
    assert rel_gap(c, np.arange(1000), a.slot_of) <= RTOL
