"""Arguments refused before any work (issue 23 on the assignment files): ``maximize`` must
be a bool, and a solve that would allocate beyond ``MEMORY_LIMIT`` is refused with the
estimate and the override named, before anything large is allocated."""

import time

import numpy as np
import pytest

import optform.assignment._lsap as L
from optform.assignment import MEMORY_LIMIT, assign, linear_sum_assignment, solve_lsap
from optform.errors import InvalidParameterError, SizeLimitError

METHODS = ["auto", "lp", "lsa", "auction", "sparse"]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("bad", ["False", "yes", "", 0, 1, None, 1.0, [True]])
def test_maximize_must_be_a_bool(method, bad):
    # "False" used to maximise (a non-empty string is true), "yes" was accepted
    with pytest.raises(InvalidParameterError, match=r"maximize=.* is invalid: expected true "
                                                    r"or false \(a bool\)") as info:
        linear_sum_assignment([[1, 2], [3, 10]], maximize=bad, method=method)
    assert repr(bad)[:20] in str(info.value)
    with pytest.raises(InvalidParameterError, match="maximize="):
        solve_lsap([[1, 2], [3, 10]], maximize=bad, method=method)


@pytest.mark.parametrize("method", METHODS)
def test_maximize_bools_still_work(method):
    c = np.array([[1, 2], [3, 10]])
    assert linear_sum_assignment(c, maximize=np.bool_(True), method=method)[1].tolist() == \
        [0, 1]  # 1 + 10 against 2 + 3
    assert linear_sum_assignment(c, maximize=False, method=method)[1].tolist() == [1, 0]


@pytest.mark.parametrize("method", METHODS)
def test_a_broadcast_matrix_is_refused_before_the_copy(method):
    # np.broadcast_to holds 8 bytes; the float64 copy a solver needs is 7.2 GB: it used to
    # raise MemoryError (or swap) after trying to allocate it
    c = np.broadcast_to(1.0, (30000, 30000))
    t0 = time.perf_counter()
    with pytest.raises(SizeLimitError) as info:
        linear_sum_assignment(c, method=method)
    assert time.perf_counter() - t0 < 5.0
    msg = str(info.value)
    assert "30000 x 30000" in msg and "GiB" in msg and "MEMORY_LIMIT" in msg
    assert "allow_large=True" in msg
    assert info.value.estimate > MEMORY_LIMIT and info.value.quantity == "memory"
    assert isinstance(info.value, ValueError)


def test_allow_large_lifts_the_limit(monkeypatch):
    monkeypatch.setattr(L, "MEMORY_LIMIT", 1024)
    c = np.asfortranarray(np.random.default_rng(0).random((1100, 1100)))  # needs a copy
    with pytest.raises(SizeLimitError, match="float64 C-contiguous copy"):
        linear_sum_assignment(c)
    r, col = linear_sum_assignment(c, allow_large=True)
    from scipy.optimize import linear_sum_assignment as scipy_lsa

    assert c[r, col].sum() == pytest.approx(c[scipy_lsa(c)].sum(), rel=1e-12)
    with pytest.raises(InvalidParameterError, match="allow_large="):
        linear_sum_assignment(c, allow_large="yes")


def test_the_lp_estimate_counts_its_variables():
    # 3000 x 3000 is 9e6 LP variables at about 1200 bytes each: refused, named
    with pytest.raises(SizeLimitError, match=r"the LP \(9000000 variables"):
        linear_sum_assignment(np.zeros((3000, 3000)), method="lp")


def test_assign_refuses_a_dense_matrix_too_large():
    p = np.zeros((30000, 2))
    with pytest.raises(SizeLimitError, match="dense cost matrix") as info:
        assign(p, p, method="lsa")
    assert "allow_large=True" in str(info.value)
