"""The assignment methods are one registry (optform.assignment.METHODS): every registered
name solves to scipy's optimum (an independent solver), unknown names are refused with the
choices listed, and the dispatch of linear_sum_assignment goes through the registry."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment as scipy_lsa

from optform._registry import registries
from optform.assignment import METHODS, linear_sum_assignment, solve_lsap
from optform.assignment._lsap import Answer
from optform.assignment._vehicle import VEHICLE_METHODS
from optform.errors import UnknownNameError


def _problems():
    rng = np.random.default_rng(13)
    yield "square", rng.random((7, 7))
    yield "wide", rng.random((4, 9))
    yield "tall", rng.random((9, 4))
    yield "integer ties", rng.integers(0, 3, size=(8, 8)).astype(float)
    c = rng.random((6, 6)) * 1e6 + 3e9  # an offset and units: the optimum does not move
    yield "offset", c
    c = rng.random((6, 6))
    c[0, :5] = np.inf  # forbidden pairs, a full matching left
    yield "forbidden", c


@pytest.mark.parametrize("name", METHODS.names())
def test_every_registered_method_reaches_scipys_optimum(name):
    for label, c in _problems():
        for maximize in (False, True):
            if maximize and np.isinf(c).any():
                continue
            r0, c0 = scipy_lsa(c, maximize=maximize)
            best = c[r0, c0].sum()
            r, col = linear_sum_assignment(c, maximize=maximize, method=name)
            assert len(set(col.tolist())) == len(col) == min(c.shape), (label, maximize)
            assert np.all(np.diff(r) > 0)
            assert c[r, col].sum() == pytest.approx(best, rel=1e-12, abs=1e-12), (label, maximize)
            res = solve_lsap(c, maximize=maximize, method=name)
            assert res.requested == name


@pytest.mark.parametrize("bad", ["simplex", "LP", "lp ", "", None, 3, ["lp"]])
def test_an_unknown_method_names_every_choice(bad):
    with pytest.raises(UnknownNameError, match=r"^method=.* is not known") as info:
        linear_sum_assignment(np.eye(3), method=bad)
    for name in METHODS.names():
        assert repr(name) in str(info.value)
    with pytest.raises(UnknownNameError):
        solve_lsap(np.eye(3), method=bad)


def test_the_registry_is_listed_and_holds_the_documented_methods():
    assert registries()["assignment method"] is METHODS
    assert set(METHODS) == {"lp", "lsa", "auction", "sparse", "auto"}
    # assign() takes the matrix methods and the vehicle-level distributed auction
    assert set(VEHICLE_METHODS) == set(METHODS) | {"distributed"}


def test_a_registered_method_is_what_the_dispatch_runs():
    calls = []

    def brute(prob, solver, stats):
        """Every injective map of the (n <= m) rows, on the normalised costs."""
        b = prob.b()
        n, m = b.shape
        best = min(itertools.permutations(range(m), n), key=lambda p: b[range(n), p].sum())
        calls.append((n, m))
        return Answer(np.array(best), "brute", None, None)  # no duals: returned uncertified

    METHODS.register(brute, name="brute_force")
    try:
        c = np.random.default_rng(3).random((5, 4))
        r, col = linear_sum_assignment(c, method="brute_force")
        r0, c0 = scipy_lsa(c)
        assert calls == [(4, 5)]  # the normalised problem has n <= m
        assert c[r, col].sum() == pytest.approx(c[r0, c0].sum(), rel=1e-12)
        res = solve_lsap(c, method="brute_force")
        assert res.method == "brute" and not res.certified and res.verification == "none"
    finally:
        METHODS.unregister("brute_force")
    with pytest.raises(UnknownNameError):
        linear_sum_assignment(np.eye(2), method="brute_force")
