"""Self-triggered rules (SPEC 4; [P] 4.3-4.4): formulas, monotonicity of dfj, the paper
rule's deadlock, clamps, 2-D, scenario files and bad input."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import optform
from optform.comm import SelfTriggered, model_from_dict, trigger_lyapunov_audit
from optform.errors import InvalidParameterError, ScenarioError, UnknownNameError
from optform.graphs import named


def _consensus(topo, x0, model, horizon=5.0, gain=1.0):
    n = topo.n
    x0 = np.asarray(x0, dtype=float)
    return optform.Scenario(topology=topo, formation=np.zeros(x0.shape) if x0.ndim > 1
                            else np.zeros(n), pinning=0.0, initial=x0, horizon=horizon,
                            gain=gain, communication=model)


def _run(sc):
    return optform.simulate(sc, progress=False)


# ------------------------------------------------------------------ formulas
def test_relative_first_interval_matches_spec_closed_form():
    # SPEC 4: xi* = sigma |z_k| / ((1 +- sigma) |z'|), "+" when z_k z' < 0
    topo = named("path", 3)
    x0 = [0.0, 1.0, 5.0]
    sigma = 0.3
    model = SelfTriggered("relative", sigma=sigma, tau_min=0.0, tau_max=1e9)
    res = _run(_consensus(topo, x0, model, horizon=0.2))
    lap = topo.laplacian()
    z = lap @ np.array(x0)
    u = -z
    dz = lap @ u
    sign = np.where(z * dz < 0, 1.0 + sigma, 1.0 - sigma)
    xi = sigma * np.abs(z) / (sign * np.abs(dz))
    first = {}
    for t, v in zip(res.events.time, res.events.vehicle, strict=True):
        if t > 0 and v not in first:
            first[v] = t
    k = int(np.argmin(xi))
    assert first[k] == pytest.approx(xi[k], rel=1e-12)


def test_dfj_first_trigger_is_where_condition_fails_exactly():
    # independent check: evaluate |z_k - z(t)|^2 - mu |z(t)|^2 on the exact trajectory
    topo = named("ring", 5)
    x0 = np.array([0.0, 2.0, -1.0, 4.0, 1.5])
    model = SelfTriggered("dfj", sigma=0.5, tau_min=0.0, tau_max=1e9)
    res = _run(_consensus(topo, x0, model, horizon=0.5))
    t1 = res.events.time[res.events.time > 0][0]
    lap = topo.laplacian()
    zk = lap @ x0
    ts = np.linspace(0, t1, 2001)
    z = np.array([lap @ (x0 - zk * s) for s in ts])
    f = (zk - z) ** 2 - 0.5 * z ** 2     # mu = sigma with the default a = 1/r_i
    assert np.all(f[:-1] <= 1e-12)
    assert np.isclose(f[-1].max(), 0.0, atol=1e-10)


# ------------------------------------------------------------------ dfj is monotone
@settings(max_examples=12, deadline=None)
@given(graph=st.sampled_from(["path", "ring", "star", "complete"]),
       n=st.integers(3, 7), seed=st.integers(0, 10_000),
       sigma=st.floats(0.05, 0.95), gain=st.floats(0.3, 3.0), dim=st.sampled_from([1, 2]))
def test_dfj_lyapunov_never_increases(graph, n, seed, sigma, gain, dim):
    """DFJ 2012: V = 1/2 x^T L x is non-increasing (pure rule, tau_min = 0, checked
    exactly on every inter-event interval up to where the run stopped)."""
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-5, 5, size=(n, dim))
    sc = _consensus(named(graph, n), x0, SelfTriggered("dfj", sigma=sigma, tau_min=0.0),
                    horizon=3.0, gain=gain)
    res = _run(sc)
    audit = trigger_lyapunov_audit(sc, res)
    assert audit["intervals"] > 0
    assert audit["increases"] == 0, audit


def test_dfj_formation_with_pinning_monotone_and_converges():
    topo = named("path", 5)
    off = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    sc = optform.Scenario(topology=topo, formation=off, initial=[5.0, -3.0, 0.0, 8.0, 1.0],
                          horizon=40.0, communication=SelfTriggered("dfj", tau_min=0.0))
    res = _run(sc)
    audit = trigger_lyapunov_audit(sc, res)
    assert audit["increases"] == 0
    if not res.stats["zeno"]:
        assert audit["V_end"] < 1e-6 * audit["V0"]


# ------------------------------------------------------------------ the paper's rule
def test_paper_rule_without_tau_min_deadlocks_on_path():
    """Reproduced finding (SPEC 4): the gamma term of eq 43 makes f(0) > 0 as soon as a
    neighbour's record is old, so without tau_min the rule re-triggers at xi = 0."""
    sc = _consensus(named("path", 4), [0.0, 1.0, 3.0, 6.0],
                    SelfTriggered("paper", tau_min=0.0), horizon=10.0)
    res = _run(sc)
    assert res.stats["zeno"] is True
    dl = res.stats["deadlock"]
    assert dl["zero_intervals"] >= 1000 and dl["time"] < 10.0
    # the same rule with tau_min runs to the horizon, the clamp counted
    sc2 = sc.replace(communication=SelfTriggered("paper", tau_min=0.05))
    res2 = _run(sc2)
    assert res2.stats["deadlock"] is None and res2.stats["clamp_min_count"] > 0


def test_paper_f0_positive_from_gamma_term():
    # vehicle 1 of a path updates at t with neighbour 0's record 1 s old and moving:
    # C = -beta Phi^2 + sigma/(4 a n) sum gamma^2 > 0 when Phi = 0.
    topo = named("path", 3)
    model = SelfTriggered("paper", tau_min=0.0, a=0.1, sigma=0.5)
    sc = _consensus(topo, [0.0, 0.0, 0.0], model)
    from optform.sim import EngineState
    m = sc.law.matrices(sc.topology, sc.formation.points, sc.pinning)
    state = EngineState(sc, m)
    state.u[0] = [1.0]
    state.t_rec[:] = [0.0, 1.0, 1.0]
    state.x_rec[:] = [[0.0], [1.0], [1.0]]
    # Phi_1 = rho_0 * 1 + n x_1 - x_0 - x_2 = 1 + 2 - 0 - 1 = 2 as printed (sign error:
    # the correct extrapolation x_0(1) = x_0 + v_0 gives z_1 = 0)
    A, B, C = model._paper_coeffs(state, np.array([1]), 1.0, model.constants(state))
    beta = 0.5 * 0.1 * (1 - 1.5 * 0.1 * 2) / 2
    assert C[0] == pytest.approx(-beta * 4.0 + 0.5 / (2 * 2) / (2 * 0.1) * 1.0)


# ------------------------------------------------------------------ clamps and 2-D
@pytest.mark.parametrize("rule", ["relative", "corrected", "paper"])
def test_clamped_rules_converge_in_consensus(rule):
    """What is proven for these rules: convergence with tau_max_i < 1/(K n_i)."""
    x0 = [0.0, 1.0, 3.0, 6.0, -2.0]
    sc = _consensus(named("ring", 5), x0, SelfTriggered(rule, tau_min=0.02), horizon=25.0)
    res = _run(sc)
    assert res.stats["deadlock"] is None
    iv = res.inter_event_times()
    assert iv.max() <= 0.99 / 2 + 1e-12          # default tau_max = 0.99/(K n_i), n_i = 2
    x = res.positions_at(25.0)[:, 0]
    assert np.ptp(x) < 1e-3 * np.ptp(x0)


def test_two_dimensional_one_trigger_per_vehicle():
    topo = named("complete", 4)
    off = np.array([[1.0, 1.0], [2.0, 2.0], [4.0, 4.0], [5.0, 5.0]])
    x0 = np.array([[0.0, 3.0], [6.0, -1.0], [2.0, 7.0], [-3.0, 0.0]])
    sc = optform.Scenario(topology=topo, formation=off, initial=x0, horizon=20.0,
                          communication=SelfTriggered("dfj"))
    res = _run(sc)
    ev = res.events
    # one record per surfacing carries both axes
    assert ev.position.shape[1] == 2 and np.all(ev.vehicle < 4)
    assert np.linalg.norm(res.positions_at(20.0) - off) < 1e-3 * np.linalg.norm(x0 - off)


def test_clamp_codes_reported():
    sc = _consensus(named("path", 4), [0.0, 1.0, 3.0, 6.0],
                    SelfTriggered("relative", tau_min=0.05, tau_max=0.1), horizon=3.0)
    res = _run(sc)
    assert res.stats["clamp_max_count"] > 0
    assert res.inter_event_times().min() >= 0.05 - 1e-12
    assert res.inter_event_times().max() <= 0.1 + 1e-12


def test_dfj_neighbours_surface_together():
    topo = named("path", 5)
    model = SelfTriggered("dfj")
    np.testing.assert_array_equal(
        model.participants(_state(topo), np.array([0]), 0.0), [0, 1])
    np.testing.assert_array_equal(
        model.participants(_state(topo), np.array([2]), 0.0), [1, 2, 3])
    assert SelfTriggered("relative").participants(_state(topo), np.array([2]), 0.0).tolist() == [2]


def _state(topo):
    from optform.sim import EngineState
    sc = _consensus(topo, np.arange(topo.n, dtype=float), SelfTriggered())
    return EngineState(sc, sc.law.matrices(sc.topology, sc.formation.points, sc.pinning))


def test_scenario_file_round_trip(tmp_path):
    text = """
name = "st"
horizon = 2.0
[topology]
name = "ring"
n = 4
[formation]
offsets = [0, 0, 0, 0]
pinning = 0.0
[initial]
positions = [0, 1, 3, 6]
[communication]
model = "self_triggered"
rule = "relative"
sigma = 0.4
tau_min = 0.01
"""
    p = tmp_path / "st.toml"
    p.write_text(text)
    sc = optform.load_scenario(p)
    assert isinstance(sc.communication, SelfTriggered) and sc.communication.sigma == 0.4
    assert _run(sc).stats["surfacings"] > 0
    with pytest.raises(ScenarioError, match="sigmaa"):
        model_from_dict({"model": "self_triggered", "sigmaa": 0.3})


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("sigma", [0.0, 1.0, -0.1, 1.5])
def test_bad_sigma(sigma):
    with pytest.raises(InvalidParameterError, match="sigma"):
        SelfTriggered("dfj", sigma=sigma)


@pytest.mark.parametrize("a", [0.0, -1.0])
def test_bad_a(a):
    with pytest.raises(InvalidParameterError, match="a="):
        SelfTriggered("corrected", a=a)


def test_tau_min_above_tau_max():
    with pytest.raises(InvalidParameterError, match="tau_min"):
        SelfTriggered("dfj", tau_min=0.5, tau_max=0.1)
    with pytest.raises(InvalidParameterError, match="tau_min"):
        _run(_consensus(named("path", 3), [0.0, 1.0, 2.0], SelfTriggered("dfj", tau_min=5.0)))


def test_unknown_rule():
    with pytest.raises(UnknownNameError, match="rule='dfjj'"):
        SelfTriggered("dfjj")


def test_a_beyond_bound_refused_at_run():
    with pytest.raises(InvalidParameterError, match="a < 2/r_i"):
        _run(_consensus(named("path", 3), [0.0, 1.0, 2.0], SelfTriggered("dfj", a=0.6)))
    with pytest.raises(InvalidParameterError, match=r"2/\(3 n_i\)"):
        _run(_consensus(named("path", 3), [0.0, 1.0, 2.0], SelfTriggered("corrected", a=0.4)))
