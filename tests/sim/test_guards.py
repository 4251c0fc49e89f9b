"""Numerical health, size guards and margin warnings of simulate (issue 14, items 2-3).

Every expected value is computed independently of the engine: the exact zero-order-hold
recursion ``e_{k+1} = (I - tau K M) e_k`` for a common period, ``scipy.linalg.expm`` for
the closed form, the timetable the model builds for the event counts, numpy's
eigenvalues for ``tau*``, and the reference loop for the compiled ones.
"""

import tracemalloc
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis.extra.numpy import arrays as st_arrays
from hypothesis.strategies import floats as st_floats
from hypothesis.strategies import integers as st_integers
from hypothesis.strategies import sampled_from as st_sampled_from
from scipy.linalg import expm

import optform
from optform.comm import CommonPeriod, Continuous, IndividualPeriods, trigger_rule
from optform.errors import MarginWarning, NumericalError, SimulationError, SizeLimitError
from optform.formation import FormationLaw
from optform.graphs import figure3, path, ring
from optform.sim import _guards
from optform.sim._trajectory import ContinuousTrajectory

FIG7 = dict(formation=[1, 2, 3, 4, 5], initial=[2, 4, 6, 8, 10], gain=0.5)  # [P] Fig 7


def _fig(comm, **kw):
    base = dict(topology=figure3(), law="transformed", communication=comm, horizon=12.0, **FIG7)
    base.update(kw)
    return optform.Scenario(**base)


def _quiet(sc, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MarginWarning)
        return optform.simulate(sc, progress=False, **kw)


def _m(sc):
    return sc.law.matrix(sc.topology, sc.formation.points[:, 0], sc.pinning).toarray()


# ------------------------------------------------------------------ numerical health
def test_errors_subclass_builtins():
    assert issubclass(NumericalError, SimulationError) and issubclass(NumericalError, RuntimeError)
    assert issubclass(SizeLimitError, ValueError)
    assert issubclass(MarginWarning, optform.errors.OptformWarning)


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_gain_1e300_stops_at_the_deployment(engine):
    # u = -K M e0 ~ 1e300 at t = 0: beyond STATE_LIMIT (issue 14: 192 of 204 positions NaN)
    sc = _fig(CommonPeriod(0.3), gain=1e300)
    with pytest.raises(NumericalError, match=r"t = 0 s .*vehicle 0") as info:
        _quiet(sc, engine=engine)
    assert info.value.time == 0.0 and info.value.vehicle == 0
    np.testing.assert_allclose(info.value.events.velocity[0], -1e300 * (_m(sc) @ [1, 2, 3, 4, 5])[0],
                               rtol=1e-12)


def test_continuous_gain_1e300_stops_at_t0():
    with pytest.raises(NumericalError, match="closed form") as info:
        _quiet(_fig(Continuous(), gain=1e300))
    assert info.value.time == 0.0


@pytest.mark.parametrize("comm", [CommonPeriod(0.3), Continuous(), trigger_rule("dfj", sigma=0.5)])
def test_initial_positions_beyond_the_state_limit_are_refused(comm):
    # issue 14: initial positions of 1e300 gave initial_error inf, convergence_time 0.0
    x0 = [2.0, 4.0, 1e300, 8.0, 10.0]
    with pytest.raises(NumericalError, match=r"initial position of vehicle 2 .* t = 0") as info:
        _quiet(_fig(comm, initial=x0, law="displacement"))
    assert info.value.time == 0.0 and info.value.vehicle == 2


def _zoh_failure(sc, tau):
    """First ``(t_k, i)`` at which ``|x_i|`` or ``|u_i|`` passes STATE_LIMIT, from the exact
    recursion ``e_{k+1} = (I - tau K M) e_k``, ``u_k = -K M e_k`` (stationary formation)."""
    m, xf = _m(sc), sc.formation.points[:, 0]
    e = sc.initial[:, 0] - xf
    for k in range(10_000):
        u = -sc.gain * m @ e
        bad = (np.abs(xf + e) > _guards.STATE_LIMIT) | (np.abs(u) > _guards.STATE_LIMIT)
        if bad.any():
            return k * tau, int(np.flatnonzero(bad)[0])
        e = e + tau * u
    raise AssertionError("no blow-up")


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_divergent_common_period_stops_where_the_recursion_overflows(engine):
    # issue 14: gain 1e6 with a 0.2 s period (tau* ~ 4e-7 s) ended at 1e150 error, rc 0
    tau = 0.2
    sc = _fig(CommonPeriod(tau), gain=1e6)
    with pytest.warns(MarginWarning, match=r"period = 0.2 s is at or above tau\* = 4.33\d*e-07"):
        with pytest.raises(NumericalError) as info:
            optform.simulate(sc, progress=False, engine=engine)
    err = info.value
    t_fail, veh = _zoh_failure(sc, tau)
    assert err.time == pytest.approx(t_fail, abs=1e-9) and err.vehicle == veh
    assert f"t = {t_fail:.6g} s" in str(err) and f"vehicle {veh}" in str(err)
    # nothing lost: the events up to the failure, and a Result of the run before it
    assert err.events.time[-1] == pytest.approx(t_fail)
    bad = np.abs(err.events.velocity[err.events.time == err.events.time[-1]]).max()
    assert bad > _guards.STATE_LIMIT
    part = err.partial
    assert part.t[-1] <= err.time and np.all(np.isfinite(part.positions))
    assert len(part.events) and part.events.time.max() < err.time
    assert part.stats["horizon_reached"] == pytest.approx(err.time)
    assert part.stats["numerically_finite"] and part.stats["error_growing"]
    assert part.stats["convergence_time"] is None
    np.testing.assert_allclose(part.positions_at(part.t), part.positions, rtol=1e-12)


def test_partial_results_of_both_loops_agree():
    sc = _fig(CommonPeriod(0.2), gain=1e6)
    errs = []
    for engine in ("compiled", "reference"):
        with pytest.raises(NumericalError) as info:
            _quiet(sc, engine=engine)
        errs.append(info.value)
    a, b = errs
    assert (a.time, a.vehicle, len(a.events)) == (b.time, b.vehicle, len(b.events))
    # same recursion, different operation order: a divergent loop amplifies the last-bit
    # differences (2e-6 relative after 60 steps growing by ~1e5 each), so compare loosely
    np.testing.assert_allclose(a.partial.positions, b.partial.positions, rtol=1e-4)
    assert "compiled timetable kernel" in str(a) and "reference loop" in str(b)


@pytest.mark.parametrize("rule", ["dfj", "hub", "zdrift", "relative"])
def test_self_triggered_blow_up_agrees_with_the_reference_loop(rule):
    # tau_min = 0.5 s forces intervals far above the margin of K = 50: the loop diverges
    comm = trigger_rule(rule, sigma=0.5, tau_min=0.5, tau_max=float("inf"))
    sc = optform.Scenario(topology=path(4), formation=[0.0, 1, 2, 3], initial=[1.0, 0, 3, 2],
                          gain=50.0, communication=comm, horizon=30.0)
    errs = []
    for engine in ("auto", "reference"):
        with pytest.raises(NumericalError) as info:
            _quiet(sc, engine=engine)
        errs.append(info.value)
    a, b = errs
    assert "self-triggered" in str(a) and "reference loop" in str(b)
    assert (a.time, a.vehicle, len(a.events)) == (b.time, b.vehicle, len(b.events))
    np.testing.assert_allclose(a.events.position, b.events.position, rtol=1e-9)
    assert a.partial.stats["engine"] == "compiled" and b.partial.stats["engine"] == "reference"
    assert a.partial.events.time.max() < a.time


class _Unstable(FormationLaw):
    """``M = -(L + A0)``: every mode grows (a law of one's own, for the continuous check)."""

    name = "unstable"

    def matrix(self, topology, x_f_axis, pinning):
        import scipy.sparse as sp

        return -sp.csr_array(topology.laplacian(sparse=True) + sp.diags_array(pinning))


def test_unstable_continuous_loop_warns_and_stops_at_the_first_overflowing_sample():
    sc = optform.Scenario(topology=path(3), formation=[0.0, 1, 2], initial=[1.0, 0, 3],
                          law=_Unstable(), gain=1.0, communication=Continuous(), horizon=100.0,
                          samples=1001)
    with pytest.warns(MarginWarning, match="not asymptotically stable"):
        with pytest.raises(NumericalError) as info:
            optform.simulate(sc, progress=False)
    m = -(path(3).laplacian() + np.eye(3))
    e0 = np.array([1.0, -1.0, 1.0])
    t = np.linspace(0, 100, 1001)
    first = next(k for k, s in enumerate(t)
                 if np.abs(expm(-m * s) @ e0).max() > _guards.STATE_LIMIT
                 or np.abs(m @ expm(-m * s) @ e0).max() > _guards.STATE_LIMIT)
    assert info.value.time == pytest.approx(t[first])
    assert info.value.partial.t[-1] == pytest.approx(t[first - 1])


def test_health_flags_of_returned_results():
    stable = _quiet(_fig(CommonPeriod(0.3), horizon=20.0))
    assert stable.stats["numerically_finite"] and not stable.stats["error_growing"]
    assert stable.stats["convergence_time"] is not None
    # above tau* = 0.866 s but too short to overflow: returned, growing, never "converged".
    # FIG7's initial error is the eigenvector of lambda = 1 (|1 - tau K| = 1/2: it decays
    # even at tau = 1 s), so start from a generic one that excites lambda = 4.618
    # (|1 - tau K lambda| = 1.309)
    sc = _fig(CommonPeriod(1.0), horizon=10.0, initial=[2.0, 1.0, 6.0, 3.0, 10.0])
    grow = _quiet(sc)
    assert grow.stats["margin_check"].startswith("warned: period >= tau*")
    e0 = sc.initial[:, 0] - sc.formation.points[:, 0]
    e10 = np.linalg.matrix_power(np.eye(5) - 1.0 * 0.5 * _m(sc), 10) @ e0  # e_{k+1} = (I - tau K M) e_k
    assert grow.stats["final_error"] == pytest.approx(np.linalg.norm(e10), rel=1e-9)
    assert grow.stats["numerically_finite"] and grow.stats["error_growing"]
    assert grow.stats["final_error"] > grow.stats["initial_error"]
    assert grow.stats["convergence_time"] is None


def _no_events(d=1):
    from optform.sim import EventTable

    z = np.zeros(0)
    return EventTable(time=z, vehicle=np.zeros(0, np.int64), position=np.zeros((0, d)),
                      velocity=np.zeros((0, d)), interval=z, clamp=np.zeros(0, np.int8),
                      oldest_record=z, role=np.zeros(0, np.int8))


def _stats_of(err, tol=1e-3):
    """_summary_stats of one vehicle on one axis whose error ``|x - x_f|`` is ``err``."""
    from optform.sim._result import _summary_stats

    err = np.asarray(err, dtype=float)
    t = np.arange(err.size, dtype=float)
    return _summary_stats(t, err.reshape(-1, 1, 1), np.zeros((err.size, 1, 1)), _no_events(),
                          None, 1, tol)


@pytest.mark.parametrize("err, why", [
    ([1.0, 0.5, np.nan, 1e-9], "a NaN sample"),
    ([1.0, np.inf, 1e-9, 1e-9], "an overflowed sample"),
    ([np.inf, 1.0, 1e-9], "an infinite initial error (issue 14: initial positions 1e300)"),
    ([1.0, 1e-9, np.nan], "a NaN final error"),
])
def test_no_convergence_time_for_a_non_finite_error(err, why):
    st = _stats_of(err)
    assert st["convergence_time"] is None, why


def test_no_convergence_time_for_a_growing_error():
    # with a loose tolerance the old rule (last sample above tol x e0) called a run whose
    # error doubled "converged at t = 0"
    st = _stats_of([1.0, 1.5, 2.0], tol=10.0)
    assert st["convergence_time"] is None and st["final_error"] > st["initial_error"]
    # equal ends are not growth
    assert _stats_of([1.0, 0.5, 1.0], tol=10.0)["convergence_time"] == 0.0


@given(st_arrays(np.float64, st_integers(2, 12),
                 elements=st_floats(0.0, 10.0) | st_sampled_from([np.nan, np.inf])),
       st_sampled_from([1e-3, 0.5, 2.0]))
@settings(max_examples=200, deadline=None)
def test_convergence_time_property(err, tol):
    # brute force: the first sample from which every later error stays <= tol e0, and only
    # for finite, non-growing errors that start above zero
    conv = _stats_of(err, tol)["convergence_time"]
    ok = np.all(np.isfinite(err)) and err[-1] <= err[0] and err[0] > 0
    expect = None
    if ok:
        expect = next((float(k) for k in range(err.size) if np.all(err[k:] <= tol * err[0])), None)
    assert conv == expect
    from optform.sim._result import error_health

    assert error_health(err) == (bool(np.all(np.isfinite(err))), not err[-1] <= err[0])


def test_health_flags_are_checked_on_load(tmp_path):
    import json

    from optform.errors import ResultFileError

    sc = _fig(CommonPeriod(1.0), horizon=10.0, initial=[2.0, 1.0, 6.0, 3.0, 10.0])
    path = _quiet(sc).save(tmp_path / "grow")
    back = optform.Result.load(path)
    assert back.stats["error_growing"] and back.stats["convergence_time"] is None
    head = json.loads(path.read_text())
    head["data"]["stats"]["error_growing"] = False  # a file claiming a healthy run
    path.write_text(json.dumps(head))
    with pytest.raises(ResultFileError, match=r"stats.error_growing = False but the stored arrays"):
        optform.Result.load(path)


# ------------------------------------------------------------------ size guards
def test_samples_1e8_refused_before_allocating():
    # 6 arrays x 8 B x 1e8 x 5 x 1 = 22 GiB (issue 14 tried 1e7: 2.2 GiB, under the limit,
    # which now runs in seconds with progress lines)
    sc = _fig(CommonPeriod(0.3), samples=100_000_000)
    tracemalloc.start()
    try:
        with pytest.raises(SizeLimitError, match=r"samples = .*100000000.* x N = 5 x d = 1.*GiB"
                           r".*exceeds MEMORY_LIMIT = 4 GiB.*allow_large=True") as info:
            _quiet(sc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20e6  # nothing of the 22 GiB was allocated
    assert info.value.quantity == "memory" and info.value.estimate > info.value.limit
    assert info.value.estimate == pytest.approx(_guards.SAMPLE_ARRAYS * 8 * 100_000_000 * 5, rel=1e-5)


@pytest.mark.parametrize("comm, horizon", [(CommonPeriod(1e-9), 12.0), (CommonPeriod(0.3), 1e9),
                                           (IndividualPeriods((1e-8, 0.1, 0.2, 0.3, 0.4)), 12.0)])
def test_huge_timetables_are_counted_before_they_are_built(comm, horizon):
    tracemalloc.start()
    try:
        with pytest.raises(SizeLimitError, match=r"surfacings of its timetable.*counted"):
            _quiet(_fig(comm, horizon=horizon))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20e6


@pytest.mark.parametrize("seed", range(4))
def test_event_estimate_bounds_the_timetable(seed):
    rng = np.random.default_rng(seed)
    n, horizon = 7, float(rng.uniform(3, 50))
    for model in (CommonPeriod(float(rng.uniform(0.05, 2))),
                  IndividualPeriods(tuple(rng.uniform(0.05, 2, n)), tuple(rng.uniform(0, 1, n)))):
        exact = model.fixed_schedule(n, horizon)[0].size
        est = _guards.estimate_events(model, n, horizon)
        assert exact <= est <= exact + 2 * n


def test_allow_large_lifts_the_memory_limit(monkeypatch):
    monkeypatch.setattr(_guards, "MEMORY_LIMIT", 10_000)
    sc = _fig(CommonPeriod(0.3))
    with pytest.raises(SizeLimitError, match="MEMORY_LIMIT"):
        _quiet(sc)
    res = _quiet(sc, allow_large=True)
    assert res.stats["memory_estimate_bytes"] > 10_000
    with pytest.raises(optform.errors.InvalidParameterError, match="allow_large"):
        optform.simulate(sc, allow_large="yes")


@pytest.mark.parametrize("engine", ["auto", "reference"])
def test_self_triggered_rows_stop_at_the_limit_with_the_run_so_far(monkeypatch, engine):
    sc = optform.Scenario(topology=ring(6), formation=np.arange(6.0), initial=np.arange(6.0)[::-1],
                          gain=1.0, communication=trigger_rule("dfj", sigma=0.5), horizon=5.0,
                          samples=2)  # 782 events (past t ~ 19 s the error is at rounding
    # level and the relative rule fires every ~1e-15 s: millions of rows)
    full = _quiet(sc, engine=engine)
    rows = 40
    monkeypatch.setattr(_guards, "MEMORY_LIMIT", rows * _guards.event_bytes(1, engine == "reference"))
    with pytest.raises(SizeLimitError, match=r"events table .* reached") as info:
        _quiet(sc, engine=engine)
    part = info.value.partial
    assert info.value.quantity == "events" and len(part.events) <= rows
    k = len(part.events)
    np.testing.assert_array_equal(part.events.time, full.events.time[:k])
    np.testing.assert_allclose(part.events.position, full.events.position[:k], rtol=1e-12)
    assert part.stats["horizon_reached"] == pytest.approx(full.events.time[k])


def test_continuous_cost_does_not_grow_with_the_horizon():
    # issue 14: horizon 1e9 took > 90 s (expm_multiply steps through the whole interval)
    sc = _fig(Continuous(), horizon=1e9)
    res = _quiet(sc)
    m, e0 = _m(sc), sc.initial[:, 0] - sc.formation.points[:, 0]
    for k in (1, 2, 5):
        np.testing.assert_allclose(res.positions[k, :, 0] - sc.formation.points[:, 0],
                                   expm(-0.5 * m * res.t[k]) @ e0, atol=1e-12)
    forms = sc.law.symmetric_forms(sc.topology, sc.formation.points, sc.pinning)
    traj = ContinuousTrajectory([_m(sc)], 0.5, sc.formation, sc.initial, forms=forms)
    assert traj.method(0) == "modal"
    assert traj.work(401, 1e9) == traj.work(401, 1.0)
    # the exact trajectory behind the result is that modal closed form, at any time
    np.testing.assert_allclose(res.positions_at(3.3)[:, 0] - sc.formation.points[:, 0],
                               expm(-0.5 * m * 3.3) @ e0, atol=1e-12)


def test_large_sparse_continuous_run_refused_by_its_work():
    n = ContinuousTrajectory.DENSE_LIMIT + 1
    sc = optform.Scenario(topology=ring(n), formation=np.arange(float(n)),
                          initial=np.zeros(n), gain=1.0, communication=Continuous(),
                          horizon=1e9)
    with pytest.raises(SizeLimitError, match=r"closed form .*\(sparse\).*CONTINUOUS_WORK_LIMIT"):
        _quiet(sc)


def test_dense_closed_form_steps_agree_with_expm_per_time():
    # a directed graph: no symmetric form, so the dense solution (expm once, then steps)
    from optform.graphs import Topology

    topo = Topology.from_edges(4, [(1, 0), (2, 1), (3, 2), (0, 3), (2, 0)], directed=True)
    sc = optform.Scenario(topology=topo, formation=[0.0, 1, 2, 3], initial=[3.0, 1, 0, 2],
                          gain=0.7, communication=Continuous(), horizon=8.0, samples=161)
    res = _quiet(sc)
    m = sc.law.matrix(topo, sc.formation.points[:, 0], sc.pinning).toarray()
    e0 = sc.initial[:, 0] - sc.formation.points[:, 0]
    exact = np.array([expm(-0.7 * m * s) @ e0 for s in res.t])
    np.testing.assert_allclose(res.positions[:, :, 0] - sc.formation.points[:, 0], exact,
                               atol=1e-12)
    np.testing.assert_allclose(res.velocities[:, :, 0], -0.7 * exact @ m.T, atol=1e-12)


def test_chunked_kernel_equals_one_call(monkeypatch):
    # progress chunks must not change a bit: the V accumulators and samples carry over
    sc = _fig(IndividualPeriods((0.3, 0.4, 0.5, 0.6, 0.7), (0.0, 0.1, 0.2, 0.05, 0.15)),
              law="displacement", horizon=30.0, samples=97)
    one = _quiet(sc)
    monkeypatch.setattr(_guards, "PROGRESS_EVENTS", 7)
    chunked = _quiet(sc)
    np.testing.assert_array_equal(one.positions, chunked.positions)
    np.testing.assert_array_equal(one.events.velocity, chunked.events.velocity)
    assert one.stats["lyapunov_increases"] == chunked.stats["lyapunov_increases"]


# ------------------------------------------------------------------ margin warnings
def _ring_tau_star(n, gain):
    return 2.0 / (gain * np.linalg.eigvalsh(ring(n).laplacian() + np.eye(n)).max())


@pytest.mark.parametrize("n", [5, 8])
def test_common_period_warns_exactly_above_tau_star(n):
    gain = 0.5
    star = _ring_tau_star(n, gain)
    base = dict(topology=ring(n), formation=np.arange(float(n)), initial=np.zeros(n), gain=gain,
                horizon=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MarginWarning)
        res = optform.simulate(optform.Scenario(communication=CommonPeriod(0.99 * star), **base),
                               progress=False)
    assert res.stats["margin_check"].startswith("ok")
    with pytest.warns(MarginWarning, match=f"tau\\* = {star:.6g} s") as rec:
        res = optform.simulate(optform.Scenario(communication=CommonPeriod(1.01 * star), **base),
                               progress=False)
    assert len([w for w in rec if w.category is MarginWarning]) == 1
    assert res.stats["margin_check"].startswith("warned")


def test_gershgorin_shortcut_is_below_tau_star():
    sc = _fig(CommonPeriod(0.05))
    res = _quiet(sc)
    assert "Gershgorin" in res.stats["margin_check"]
    assert 0.05 < 2.0 / (0.5 * np.abs(np.linalg.eigvals(_m(sc))).max())


def test_individual_periods_unstable_by_the_exact_test():
    with pytest.warns(MarginWarning, match=r"unstable .* rho\(Phi\) = 38\.\d+ >= 1"):
        optform.simulate(_fig(IndividualPeriods((1.0, 2.0, 3.0, 4.0, 6.0))), progress=False)


def test_individual_periods_sufficient_and_exact_stable_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", MarginWarning)
        ok = optform.simulate(_fig(IndividualPeriods((0.3, 0.3, 0.3, 0.3, 0.3))), progress=False)
        # 0.7 s breaks tau_i K M_ii < 1 for vehicle 0 (0.7 x 0.5 x 3 > 1), yet it is stable
        exact = optform.simulate(_fig(IndividualPeriods((0.7, 0.3, 0.3, 0.3, 0.3)),
                                      law="displacement", horizon=12 * 2.1), progress=False)
    assert ok.stats["margin_check"] == "ok: tau_i K M_ii < 1 for every vehicle (sufficient)"
    assert exact.stats["margin_check"].startswith("ok: the sufficient tau_i K M_ii < 1 fails "
                                                  "for vehicles 0 but the exact monodromy")
    # the simulated error contracts per hyperperiod H = 2.1 s by the monodromy's spectral
    # radius (the event loop against the product of the hyperperiod's transition matrices)
    rho = float(exact.stats["margin_check"].split("rho = ")[1].split()[0])
    xf = np.asarray(FIG7["formation"], dtype=float)  # stationary formation
    e11, e12 = (np.linalg.norm(exact.positions_at(k * 2.1)[:, 0] - xf) for k in (11, 12))
    assert rho < 1 and e12 / e11 == pytest.approx(rho, rel=1e-5)


def test_incommensurate_periods_outside_the_bound_are_not_certified():
    per = (np.sqrt(2), np.pi / 2, 0.3, 0.3, 0.3)
    with pytest.warns(MarginWarning, match="not certified .* does not mean unstable"):
        res = optform.simulate(_fig(IndividualPeriods(per), horizon=3.0), progress=False)
    assert res.stats["margin_check"] == "warned: not certified"


def test_margin_check_skipped_above_its_size_limit(monkeypatch):
    monkeypatch.setattr(_guards, "MARGIN_CHECK_LIMIT", 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MarginWarning)
        res = optform.simulate(_fig(CommonPeriod(1.0)), progress=False)
    assert res.stats["margin_check"].startswith("skipped: N = 5 > MARGIN_CHECK_LIMIT = 3")


def test_trigger_rules_are_not_margin_checked():
    res = _quiet(_fig(trigger_rule("dfj", sigma=0.5), law="displacement", horizon=3.0))
    assert res.stats["margin_check"].startswith("not checked")


# ------------------------------------------------------------------ plots and the CLI
def test_plots_subsample_vehicles_above_the_limit():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from optform.plot._plots import drawn_vehicles

    n = 3 * _guards.PLOT_VEHICLE_LIMIT + 1
    sc = optform.Scenario(topology=ring(n), formation=np.arange(float(n)), initial=np.zeros(n),
                          gain=0.2, communication=CommonPeriod(0.5), horizon=2.0, samples=11)
    res = _quiet(sc)
    shown = drawn_vehicles(n)
    assert shown.size == _guards.PLOT_VEHICLE_LIMIT and shown[0] == 0 and shown[-1] == n - 1
    fig, (a, b) = plt.subplots(1, 2)
    res.plot("trajectories", ax=a, marks=False)
    res.plot("timeline", ax=b)
    assert len(a.lines) == 2 * shown.size  # trajectory and reference of each drawn vehicle
    assert len(b.lines) == shown.size
    for ax in (a, b):
        assert f"{shown.size} of {n} vehicles drawn" in ax.get_title()
    plt.close(fig)
    np.testing.assert_array_equal(drawn_vehicles(7), np.arange(7))


def test_cli_run_refuses_and_allows_large(tmp_path, monkeypatch, capsys):
    from optform.cli import main

    f = tmp_path / "big.toml"
    f.write_text('name = "big"\nhorizon = 12.0\nsamples = 100000000\n[topology]\nname = "ring"\n'
                 'n = 4\n[formation]\noffsets = [0, 1, 2, 3]\n[initial]\npositions = [1, 0, 3, 2]\n'
                 '[communication]\nmodel = "periodic"\nperiod = 0.3\n')
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out), "--no-plot"]) == 2
    assert "MEMORY_LIMIT" in capsys.readouterr().err and not (out / "big.npz").exists()
    # the override, on a small run refused by a lowered limit
    small = tmp_path / "small.toml"
    small.write_text(f.read_text().replace("samples = 100000000", "samples = 11"))
    monkeypatch.setattr(_guards, "MEMORY_LIMIT", 1000)
    assert main(["run", str(small), "--out", str(out), "--no-plot"]) == 2
    assert "--allow-large" in capsys.readouterr().err
    assert main(["run", str(small), "--out", str(out), "--no-plot", "--allow-large"]) == 0
    assert (out / "big.npz").exists() and not (out / "big.png").exists()
    monkeypatch.undo()
    g = tmp_path / "div.toml"
    g.write_text(f.read_text().replace("samples = 100000000", "samples = 11\ngain = 1e300"))
    with pytest.warns(MarginWarning, match=r"tau\* = 4e-301 s"):
        assert main(["run", str(g), "--out", str(out), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "t = 0 s" in err and "vehicle 0" in err and "Traceback" not in err


def test_cli_run_draws_a_subsample_above_the_plot_limit(tmp_path, monkeypatch):
    from optform.cli import _run, main  # the run command's summary figure, watched

    n = 2 * _guards.PLOT_VEHICLE_LIMIT + 1
    f = tmp_path / "wide.toml"
    f.write_text(f'name = "wide"\nhorizon = 2.0\nsamples = 11\n[topology]\nname = "ring"\nn = {n}\n'
                 f'[formation]\noffsets = {list(range(n))}\n[initial]\npositions = {[0] * n}\n'
                 '[communication]\nmodel = "periodic"\nperiod = 0.5\n')
    figs = []
    real = _run._summary_figure
    monkeypatch.setattr(_run, "_summary_figure", lambda r: figs.append(real(r)) or figs[-1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MarginWarning)
        assert main(["run", str(f), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "wide.png").exists()
    traj = figs[0].axes[0]
    # trajectory, reference and surfacing marks of each drawn vehicle, not of all N
    assert len(traj.lines) == 3 * _guards.PLOT_VEHICLE_LIMIT
    assert f"{_guards.PLOT_VEHICLE_LIMIT} of {n} vehicles drawn" in traj.get_title()
