"""The event engine against closed forms, the exact ZOH recursion and its own
reference loop."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import optform
from optform.comm import CommonPeriod, Continuous, IndividualPeriods
from optform.formation import Formation, Sawtooth, diamond
from optform.graphs import complete, figure3, named, ring

FIG7 = dict(formation=[1, 2, 3, 4, 5], initial=[2, 4, 6, 8, 10], gain=0.5)  # [P] Fig 7


def _scenario(comm, law="transformed", **kw):
    base = dict(topology=figure3(), law=law, communication=comm, horizon=12.0, **FIG7)
    base.update(kw)
    return optform.Scenario(**base)


@pytest.mark.parametrize("law", ["transformed", "displacement"])
def test_continuous_matches_matrix_exponential(law):
    sc = _scenario(Continuous(), law=law)
    res = optform.simulate(sc, progress=False)
    m = sc.law.matrix(sc.topology, sc.formation.points[:, 0], sc.pinning).toarray()
    e0 = sc.initial[:, 0] - sc.formation.points[:, 0]
    for k in range(0, res.t.size, 37):
        exact = sc.formation.points[:, 0] + expm(-0.5 * m * res.t[k]) @ e0
        np.testing.assert_allclose(res.positions[k, :, 0], exact, atol=1e-10)
    np.testing.assert_allclose(res.positions_at(3.3)[:, 0],
                               sc.formation.points[:, 0] + expm(-0.5 * m * 3.3) @ e0, atol=1e-10)


def test_continuous_two_vehicle_closed_form():
    # two vehicles, complete graph, no pinning under the weighted law would drift; use
    # displacement with pinning 0 except vehicle 0: closed form by hand
    sc = optform.Scenario(topology=complete(2), formation=[0.0, 0.0], initial=[1.0, -1.0],
                          gain=1.0, pinning=[0.0, 0.0] if False else [1.0, 0.0], horizon=2.0)
    res = optform.simulate(sc, progress=False)
    # M = [[2, -1], [-1, 1]]: eigenvalues (3 +- sqrt5)/2
    m = np.array([[2.0, -1.0], [-1.0, 1.0]])
    w, v = np.linalg.eigh(m)
    t = res.t[-1]
    exact = v @ (np.exp(-w * t) * (v.T @ np.array([1.0, -1.0])))
    np.testing.assert_allclose(res.positions[-1, :, 0], exact, atol=1e-12)


@pytest.mark.parametrize("tau", [0.3, 0.7])
def test_common_period_is_the_exact_zoh_recursion(tau):
    sc = _scenario(CommonPeriod(tau))
    res = optform.simulate(sc, progress=False)
    m = sc.law.matrix(sc.topology, sc.formation.points[:, 0], sc.pinning).toarray()
    phi = np.eye(5) - tau * 0.5 * m  # e_{k+1} = (I - tau K M) e_k
    e = sc.initial[:, 0] - sc.formation.points[:, 0]
    for k in range(int(12.0 / tau) + 1):
        got = res.positions_at(k * tau)[:, 0] - sc.formation.points[:, 0]
        np.testing.assert_allclose(got, e, atol=1e-10)
        e = phi @ e
    assert res.stats["surfacings"] == 5 * int(12.0 / tau + 1e-9)


def test_compiled_and_reference_agree_on_individual_periods_2d():
    rng = np.random.default_rng(4)
    n = 8
    sc = optform.Scenario(
        topology=ring(n), formation=Formation(diamond(1.0).repeat(2, axis=0)[:n] * [1, 1]),
        initial=rng.normal(size=(n, 2)), gain=0.4,
        communication=IndividualPeriods(tuple(rng.choice([0.2, 0.3, 0.5], n)),
                                        tuple(rng.choice([0.0, 0.1], n))),
        horizon=6.0)
    a = optform.simulate(sc, engine="compiled", progress=False)
    b = optform.simulate(sc, engine="reference", progress=False)
    assert a.stats["engine"] == "compiled" and b.stats["engine"] == "reference"
    assert len(a.events) == len(b.events)
    np.testing.assert_array_equal(a.events.vehicle, b.events.vehicle)
    np.testing.assert_allclose(a.events.velocity, b.events.velocity, atol=1e-12)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-12)
    assert a.stats["lyapunov_increases"] == b.stats["lyapunov_increases"]


def test_sampled_run_against_dense_integration():
    """Event-driven vs solve_ivp with the held controls as a piecewise-constant RHS."""
    sc = optform.Scenario(topology=named("path", 4), formation=[0, 1, 2, 3.0],
                          initial=[3.0, -1.0, 0.5, 2.0], gain=0.6, pinning=[1, 0, 0, 0],
                          communication=IndividualPeriods((0.4, 0.5, 0.3, 0.45)), horizon=5.0)
    res = optform.simulate(sc, progress=False)
    ev = res.events

    def rhs(t, x):
        u = np.zeros(4)
        for i in range(4):
            sel = (ev.vehicle == i) & (ev.time <= t)
            u[i] = ev.velocity[sel][-1, 0]
        return u

    # integrate piece by piece between event times (the RHS jumps there)
    bounds = np.unique(ev.time)
    x = sc.initial[:, 0].copy()
    for t0, t1 in zip(bounds[:-1], bounds[1:], strict=True):
        x = solve_ivp(rhs, (t0, t1), x, rtol=1e-12, atol=1e-12,
                      first_step=(t1 - t0) / 4).y[:, -1]
    np.testing.assert_allclose(res.positions_at(bounds[-1])[:, 0], x, atol=1e-9)


def test_moving_formation_is_tracked_exactly_with_feedforward():
    path = Sawtooth(speed=0.5, amplitude=1.0, leg=2.0)
    sc = optform.Scenario(topology=ring(4), formation=Formation(diamond(1.0), path),
                          initial=diamond(1.0) + 0.3, gain=1.0, horizon=6.0)
    res = optform.simulate(sc, progress=False)
    m = sc.law.matrix(sc.topology, sc.formation.points[:, 0], sc.pinning).toarray()
    e = expm(-m * res.t[-1]) @ np.full(4, 0.3)
    np.testing.assert_allclose(res.errors[-1, :, 0], e, atol=1e-10)
    # sampled: compiled vs reference on the moving path
    sc2 = sc.replace(communication=CommonPeriod(0.1))
    a = optform.simulate(sc2, engine="compiled", progress=False)
    b = optform.simulate(sc2, engine="reference", progress=False)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-12)


def test_stale_information_differs_from_extrapolated():
    sc = _scenario(IndividualPeriods((0.3, 0.4, 0.5, 0.6, 0.7)))
    ext = optform.simulate(sc, progress=False)
    stale = optform.simulate(
        sc.replace(communication=IndividualPeriods((0.3, 0.4, 0.5, 0.6, 0.7),
                                                   extrapolate=False)), progress=False)
    ref = optform.simulate(
        sc.replace(communication=IndividualPeriods((0.3, 0.4, 0.5, 0.6, 0.7),
                                                   extrapolate=False)),
        engine="reference", progress=False)
    np.testing.assert_allclose(stale.positions, ref.positions, atol=1e-12)
    assert np.abs(ext.positions - stale.positions).max() > 1e-3
    assert ext.stats["final_error"] < 0.05 and stale.stats["final_error"] < 0.05


def test_events_table_and_stats():
    sc = _scenario(IndividualPeriods((1.0, 2.0, 3.0, 4.0, 6.0)))
    res = optform.simulate(sc, progress=False)
    np.testing.assert_array_equal(res.surfacings_per_vehicle(), [12, 6, 4, 3, 2])
    assert res.stats["min_interval"] == pytest.approx(1.0)
    np.testing.assert_allclose(res.inter_event_times(4), 6.0)
    t, x = res
    assert x.shape == (t.size, 5, 1)
