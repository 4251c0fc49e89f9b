"""Waypoints: a stop-and-go path, checked against its own definition (legs at constant
speed, dwells at rest) and in both engines."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import optform
from optform.comm import HubPromise
from optform.errors import InvalidParameterError, ShapeMismatchError
from optform.formation import Formation, Waypoints, diamond, path_from_dict
from optform.graphs import ring


@settings(max_examples=60, deadline=None)
@given(pts=st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=2, max_size=5),
       speed=st.floats(0.1, 3.0), dwell=st.floats(0.0, 8.0))
def test_legs_at_speed_and_dwells_at_rest(pts, speed, dwell):
    pts = np.asarray(pts)
    legs = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(legs < 1e-3):
        return
    p = Waypoints(points=pts, speed=speed, dwell=dwell)
    # arrival k at sum of legs / speed + k dwells; departure a dwell later
    arrive = np.cumsum(legs) / speed + dwell * np.arange(legs.size)
    np.testing.assert_allclose(p.center(arrive), pts[1:], atol=1e-9)
    end = arrive[-1]
    breaks = np.unique(np.r_[arrive, arrive[:-1] + dwell])
    np.testing.assert_allclose(p.turn_times(end + 1.0), breaks[breaks > 0], atol=1e-9)
    # the velocity: speed along each leg, 0 in a dwell and after the last point
    t = np.linspace(0.0, end + 2.0, 2001)
    v = p.velocity(t)
    moving = np.zeros(t.size, bool)
    starts = np.r_[0.0, arrive[:-1] + dwell]
    for a, b in zip(starts, arrive, strict=True):
        moving |= (t >= a) & (t < b)
    far = np.min(np.abs(t[:, None] - breaks[None, :]), axis=1) > 1e-6
    np.testing.assert_allclose(np.linalg.norm(v, axis=1)[far & moving], speed, rtol=1e-9)
    np.testing.assert_allclose(v[far & ~moving], 0.0, atol=1e-12)
    # the centre is the integral of the velocity
    c = p.center(t)
    mid = 0.5 * (v[1:] + v[:-1])
    integ = c[0] + np.r_[np.zeros((1, 2)), np.cumsum(mid * np.diff(t)[:, None], axis=0)]
    # (the trapezoid rule errs by at most speed * dt at each break)
    np.testing.assert_allclose(integ, c, atol=speed * (t[1] - t[0]) * (breaks.size + 1))


def test_the_scenario_file_form_and_bad_input():
    p = path_from_dict({"kind": "waypoints", "points": [[0, 0], [3, 4]], "speed": 1.0,
                        "dwell": 2.0})
    assert p == Waypoints(points=((0.0, 0.0), (3.0, 4.0)), speed=1.0, dwell=2.0)
    with pytest.raises(InvalidParameterError, match="same point"):
        Waypoints(points=[[0, 0], [0, 0], [1, 1]])
    with pytest.raises(ShapeMismatchError, match="K >= 2"):
        Waypoints(points=[[0, 0]])
    with pytest.raises(InvalidParameterError, match="dwell"):
        Waypoints(dwell=-1.0)
    with pytest.raises(InvalidParameterError, match="speed"):
        Waypoints(speed=0.0)


def test_both_engines_agree_on_a_stop_and_go_formation():
    path = Waypoints(points=[[0.0, 0.0], [6.0, 3.0], [12.0, 0.0]], speed=0.6, dwell=6.0)
    sc = optform.Scenario(topology=ring(4), formation=Formation(diamond(2.0), path),
                          initial=np.random.default_rng(3).uniform(-4, 4, (4, 2)), gain=0.5,
                          horizon=30.0, communication=HubPromise(sigma=0.9, epsilon=0.02))
    a = optform.simulate(sc, progress=False)
    b = optform.simulate(sc, engine="reference", progress=False)
    assert a.stats["engine"] == "compiled" and b.stats["engine"] == "reference"
    assert a.stats["surfacings"] == b.stats["surfacings"]
    np.testing.assert_allclose(a.positions_at(29.0), b.positions_at(29.0), atol=1e-9)
    # every vehicle surfaces at each break (the rule's default clamp)
    for t in path.turn_times(30.0):
        assert np.sum(np.isclose(a.events.time, t)) >= 4
