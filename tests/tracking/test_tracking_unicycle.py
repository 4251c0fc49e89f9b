"""Unicycle model of [P] eq 22: compiled dynamics, RK4, limits and their validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from optform.errors import InvalidParameterError, ShapeMismatchError
from optform.tracking import Unicycle


def _arc(x0, s, w, t):
    """Exact solution of eq 22 for constant (s, omega != 0): a circular arc."""
    x, y, th = x0
    return np.array([x + s / w * (np.sin(th + w * t) - np.sin(th)),
                     y - s / w * (np.cos(th + w * t) - np.cos(th)),
                     th + w * t])


def test_rhs_matches_eq22():
    m = Unicycle(s_min=-1, s_max=2, omega_max=1)
    x = np.array([[1.0, 2.0, 0.3], [0.0, 0.0, -2.0]])
    u = np.array([[1.5, 0.2], [-0.5, -0.7]])
    expected = np.column_stack([u[:, 0] * np.cos(x[:, 2]), u[:, 0] * np.sin(x[:, 2]), u[:, 1]])
    np.testing.assert_allclose(m.rhs(x, u), expected, rtol=1e-15)


@pytest.mark.parametrize("substeps", [1, 3])
def test_rk4_matches_exact_arc(substeps):
    # RK4 is 4th order: 100 steps of 0.05 s along an arc are accurate to ~1e-7
    m = Unicycle(s_max=2.0, omega_max=2.0, substeps=substeps)
    x0 = np.array([0.5, -1.0, 0.7])
    s, w, dt = 1.3, 0.9, 0.05
    x = x0[None]
    for _ in range(100):
        x = m.step(x, [[s, w]], dt)
    np.testing.assert_allclose(x[0], _arc(x0, s, w, 100 * dt), atol=2e-7 / substeps**3)


def test_rk4_error_is_fourth_order():
    m = Unicycle(s_max=2.0, omega_max=2.0)
    x0 = np.array([0.0, 0.0, 0.0])
    errs = []
    for n in (10, 20):
        x = x0[None]
        for _ in range(n):
            x = m.step(x, [[1.0, 1.5]], 2.0 / n)
        errs.append(np.abs(x[0] - _arc(x0, 1.0, 1.5, 2.0)).max())
    assert 12 < errs[0] / errs[1] < 20  # 2**4 = 16


def test_straight_line_is_exact():
    m = Unicycle()
    x = m.step([[1.0, 1.0, np.pi / 4]], [[0.8, 0.0]], 2.5)
    np.testing.assert_allclose(x[0], [1 + 2.0 / np.sqrt(2), 1 + 2.0 / np.sqrt(2), np.pi / 4],
                               atol=1e-14)


def test_per_vehicle_limits_and_saturate():
    m = Unicycle(s_min=[0.0, -1.0, 0.5], s_max=[1.0, 2.0, 0.5], omega_max=0.3)
    np.testing.assert_array_equal(m.limits(3), [[0, -1, 0.5], [1, 2, 0.5], [0.3, 0.3, 0.3]])
    u = m.saturate([[5.0, -1.0], [-5.0, 0.1], [0.0, 1.0]])
    np.testing.assert_array_equal(u, [[1.0, -0.3], [-1.0, 0.1], [0.5, 0.3]])
    assert m.within_limits(u).all()
    assert not m.within_limits([[1.0 + 1e-12, 0.0], [0, 0], [0.5, 0]]).all()


@settings(max_examples=40, deadline=None)
@given(lo=st.floats(-3, 3), width=st.floats(0, 3), wmax=st.floats(0.01, 5),
       raw=st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=1,
                    max_size=5))
def test_saturate_always_within_limits(lo, width, wmax, raw):
    m = Unicycle(s_min=lo, s_max=lo + width, omega_max=wmax)
    u = m.saturate(np.array(raw))
    assert m.within_limits(u).all()
    # clipping is the identity on admissible commands
    np.testing.assert_array_equal(m.saturate(u), u)


def test_model_is_frozen_and_hashable():
    m = Unicycle(s_min=[0, 0], s_max=[1, 2], omega_max=1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.s_max = 3.0
    assert hash(m) == hash(Unicycle(s_min=[0, 0], s_max=[1, 2], omega_max=1))


def test_infeasible_speed_limits():
    with pytest.raises(InvalidParameterError, match=r"s_min=2.0 > s_max=1.0"):
        Unicycle(s_min=2.0, s_max=1.0)
    with pytest.raises(InvalidParameterError, match=r"s_min=1.5 > s_max=1.0 for vehicle 1"):
        Unicycle(s_min=[0.0, 1.5], s_max=[1.0, 1.0])
    with pytest.raises(ValueError, match="expected s_min <= s_max"):  # built-in base class
        Unicycle(s_min=1.0, s_max=0.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, [1.0, 0.0]])
def test_bad_turn_rate_limit(bad):
    with pytest.raises(InvalidParameterError, match="omega_max"):
        Unicycle(omega_max=bad)


def test_nonfinite_and_bad_substeps():
    with pytest.raises(ValueError, match="non-finite"):
        Unicycle(s_max=np.inf)
    with pytest.raises(InvalidParameterError, match="substeps=0"):
        Unicycle(substeps=0)


def test_limit_lengths_must_agree():
    with pytest.raises(ShapeMismatchError, match="different lengths"):
        Unicycle(s_min=[0, 0], s_max=[1, 1, 1])
    with pytest.raises(ShapeMismatchError, match="one per vehicle"):
        Unicycle(s_max=[1, 1, 1]).limits(2)


def test_step_shape_errors():
    m = Unicycle()
    with pytest.raises(ShapeMismatchError, match=r"states has shape \(1, 2\)"):
        m.step([[0.0, 0.0]], [[1.0, 0.0]], 0.1)
    with pytest.raises(ShapeMismatchError, match=r"controls has shape \(1, 3\)"):
        m.step([[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], 0.1)
    with pytest.raises(InvalidParameterError, match="dt=-0.1"):
        m.step([[0.0, 0.0, 0.0]], [[1.0, 0.0]], -0.1)
