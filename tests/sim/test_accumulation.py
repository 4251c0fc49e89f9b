"""Accumulation points (Zeno) stop every event loop at t*, against an exact-arithmetic
event loop of DFJ's rule (tests/sim/_dfj_exact.py) and the geometric series."""

from decimal import Decimal

import numpy as np
import pytest
from _dfj_exact import accumulation_point, dfj_events

import optform
from optform.comm import DFJ, Clamp, PaperRule, ZDrift
from optform.graphs import named
from optform.sim._accumulation import (
    ACC_MAX_ZERO,
    ACC_MIN_SHRINKS,
    detector_params,
    detector_state,
    note_trigger,
)

ENGINES = ("compiled", "reference")


def _path4(a=(0.5, 0.25, 0.25, 0.5), horizon=2.0):
    rule = DFJ(sigma=0.5, a=list(a) if a is not None else None)
    return optform.Scenario(topology=named("path", 4), formation=np.zeros(4), pinning=0.0,
                            initial=[0.0, 1.0, 3.0, 6.0], communication=rule, horizon=horizon)


@pytest.fixture(scope="module")
def exact_path4():
    """DFJ on a path of 4, x0 = (0, 1, 3, 6), sigma = 0.5, a_i = 1/(2 n_i), in 80-digit
    decimal arithmetic: vehicle 2's intervals shrink by about 0.0096 towards t*."""
    adj = [[0, 1, 0, 0], [1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0]]
    ev = dfj_events(adj, [0, 1, 3, 6], [0.5, 0.25, 0.25, 0.5], 0.5, t_max=2)
    return ev, accumulation_point(ev, 2)


def test_exact_reference_accumulates_geometrically(exact_path4):
    ev, t_star = exact_path4
    times = [t for t, i in ev if i == 2]
    d = np.array([float(b - a) for a, b in zip(times[-6:-1], times[-5:], strict=True)])
    assert ev[-1][1] == 2 and np.allclose(d[1:] / d[:-1], 0.0096, rtol=0.01)
    assert abs(t_star - Decimal("0.3086111158465")) < Decimal("1e-13")


@pytest.mark.parametrize("engine", ENGINES)
def test_dfj_path4_stops_at_its_accumulation_point(engine, exact_path4):
    _, t_star = exact_path4
    res = optform.simulate(_path4(), engine=engine, progress=False)
    acc = res.stats["accumulation"]
    assert acc is not None and acc["vehicles"] == [2]
    assert abs(acc["time"] - float(t_star)) <= 1e-9 * float(t_star)
    assert acc["ratio"] == pytest.approx(0.0096, rel=0.01)
    # the run stops there: no event at or after t*, the samples end there, the alias stays
    assert res.events.time.max() < acc["time"]
    assert res.stats["horizon_reached"] == acc["time"] and res.t[-1] <= acc["time"]
    assert res.stats["deadlock"]["vehicle"] == 2 and res.stats["zeno"]
    # usable up to t*: the exact trajectory there, and V never rose before it
    assert np.all(np.isfinite(res.positions_at(acc["time"])))
    assert res.stats["lyapunov_increases"] == 0


def test_dfj_with_default_a_stops_before_float64_breaks_its_condition():
    """With a = 1/max r_i (the Fig 11 set-up) the run used to step into clusters of
    ~1e-15 s near t = 0.33952 where float64 cannot place the events (issue 21): it stops
    at the accumulation point there, as the exact loop finds it."""
    adj = [[0, 1, 0, 0], [1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0]]
    t_star = float(accumulation_point(dfj_events(adj, [0, 1, 3, 6], [0.25] * 4, 0.5, t_max=2),
                                      2))
    res = optform.simulate(_path4(a=None), progress=False)
    acc = res.stats["accumulation"]
    assert acc["vehicles"] == [2] and abs(acc["time"] - t_star) <= 1e-9 * t_star
    assert res.events.time.max() < acc["time"]


@pytest.mark.parametrize("engine", ENGINES)
def test_ring6_stops_at_the_accumulation_it_used_to_pass(engine):
    """DFJ on a ring of 6 from U(-5, 5) (seed 1): vehicle 5's intervals shrink by 0.099
    towards t* = 0.0201011840708 (exact loop); optform < 0.3 stepped past it and stopped
    only at exact zero intervals at t = 0.3156."""
    n = 6
    x0 = np.random.default_rng(1).uniform(-5, 5, (n, 1))
    adj = [[1 if (j - i) % n in (1, n - 1) else 0 for j in range(n)] for i in range(n)]
    ev = dfj_events(adj, [repr(float(v)) for v in x0[:, 0]], [0.25] * n, 0.5, t_max=1)
    t_star = float(accumulation_point(ev, 5))
    sc = optform.Scenario(topology=named("ring", n), formation=np.zeros((n, 1)), initial=x0,
                          pinning=0.0, communication=DFJ(), horizon=5.0, samples=11)
    res = optform.simulate(sc, engine=engine, progress=False)
    acc = res.stats["accumulation"]
    assert acc["vehicles"] == [5] and abs(acc["time"] - t_star) <= 1e-9 * t_star
    assert res.events.time.max() < acc["time"]


@pytest.mark.parametrize("engine", ENGINES)
def test_exact_zero_intervals_still_stop_the_run(engine):
    """[P] eq 43 without tau_min re-triggers at xi = 0 at once (its gamma term does not
    depend on xi): the run stops there, at the same time as before."""
    sc = optform.Scenario(topology=named("ring", 6), formation=np.zeros(6),
                          initial=np.arange(6.0), gain=1.0,
                          communication=PaperRule(clamp=Clamp(0.0, "auto")), horizon=25.0)
    res = optform.simulate(sc, engine=engine, progress=False)
    acc = res.stats["accumulation"]
    assert acc["cause"] == "intervals below the resolution of t"
    assert acc["time"] == 0.21763401846600414 and acc["events"] == ACC_MAX_ZERO
    assert res.events.time.max() <= acc["time"]


@pytest.mark.parametrize("engine", ENGINES)
def test_ring6_zdrift_stops_where_it_did(engine):
    sc = optform.Scenario(topology=named("ring", 6), formation=np.zeros(6),
                          initial=np.arange(6.0), gain=1.0, communication=ZDrift(),
                          horizon=25.0)
    acc = optform.simulate(sc, engine=engine, progress=False).stats["accumulation"]
    assert acc["time"] == pytest.approx(0.43832734060285794, rel=1e-12)


# ------------------------------------------------------------------ the detector itself
def _feed(times, gain=1.0, rmax=1.0):
    st, prm = detector_state(1), detector_params(gain, rmax)
    for k, t in enumerate(times):
        cause, t_star = note_trigger(0, float(t), st, prm)
        if cause:
            return k, cause, t_star
    return None


def test_geometric_intervals_extrapolate_to_their_limit():
    r, t0, d0 = 0.5, 1.0, 0.1
    times = t0 + d0 * (1 - r ** np.arange(1, 60)) / (1 - r)
    k, cause, t_star = _feed(times)
    assert cause == 1 and t_star == pytest.approx(t0 + d0 / (1 - r), rel=1e-15)
    # it waits until the remainder is below 1e-9 of the time scale
    assert d0 * r ** k <= 2e-9 and k >= ACC_MIN_SHRINKS


def test_a_transient_shrink_is_not_an_accumulation():
    d = [0.1 * 0.3 ** k for k in range(ACC_MIN_SHRINKS + 20)]  # shrinks far, then recovers
    d += [0.1] * 20
    assert _feed(np.cumsum(d)) is not None  # 24 shrinks to 1e-13 of t: an accumulation
    d = [0.1 * 0.3 ** k for k in range(6)] + [0.1] * 20
    assert _feed(np.cumsum(d)) is None
    # slow shrinking (ratio above ACC_RATIO) never counts as geometric
    assert _feed(1.0 + np.cumsum(0.1 * 0.95 ** np.arange(200))) is None


def test_the_time_scale_follows_the_gain():
    """Intervals of 1e-10 s are an accumulation at K = 1 but not at K = 1e12 (the same
    run in a faster time unit)."""
    times = 1e-6 + np.cumsum(1e-9 * 0.5 ** np.arange(40))
    assert _feed(times, gain=1.0) is not None
    assert _feed(times * 1e-12, gain=1e12) is not None
    assert _feed(np.cumsum(np.full(40, 1e-10)), gain=1e12) is None
