"""compare_schedules as fronts: Pareto fronts (a hypothesis property), the saving between
fronts against brute force, a schedule's error as the worst over its phases against an
independent sampled-data simulation, every rule point's verdict from certify_trigger,
one information model per comparison, the record protocol."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import optform
from optform.analysis import (
    PHASES,
    CommonPeriodFamily,
    ErrorCriterion,
    Front,
    IndividualPeriodsFamily,
    InformationModel,
    RuleFamily,
    ScheduleComparison,
    compare_schedules,
    default_grid,
    default_levels,
    front_saving,
    pareto_front,
)
from optform.comm import CommonPeriod, HubPromise, PeriodicWithBreaks, ZDrift
from optform.errors import InvalidParameterError, ResultFileError, UnknownNameError
from optform.formation import Formation, Sawtooth, diamond
from optform.graphs import named, ring

FAST_PERIODS = CommonPeriodFamily(count=8, refine=3)
SMALL = {"sigma": (0.5, 0.9), "epsilon": (0.0, 0.005, 0.02, 0.08)}
RNG16 = np.random.default_rng(16).uniform(-5, 5, (4, 2)) - 3.0
#: the mini scenario's error window: [16 s, 24 s], after its transient
CRIT = ErrorCriterion(settle=16.0)


def _sawtooth(horizon=24.0):
    """[P] Fig 16 in miniature: a diamond on a sawtooth with 8 s legs, ring of 4, K = 0.5."""
    return optform.Scenario(
        topology=ring(4), formation=Formation(diamond(2.0), Sawtooth(0.5, 4.0, 8.0)),
        initial=RNG16, gain=0.5, horizon=horizon, samples=121, name="mini_fig16")


def _stationary(horizon=12.0):
    return optform.Scenario(
        topology=named("path", 5), formation=np.arange(5.0), gain=0.5,
        initial=[3.0, -1.0, 4.0, 0.5, 2.0], horizon=horizon, samples=121, name="path5")


@pytest.fixture(scope="module")
def mini():
    sc = _sawtooth()
    fams = [RuleFamily("hub", grid=SMALL), RuleFamily("zdrift", grid=SMALL)]
    return sc, compare_schedules(sc, rules=fams, baselines=[FAST_PERIODS], criterion=CRIT,
                                 certify_options={"trials": 1, "horizon": 5.0})


# ---------------------------------------------------------------- fronts (pure)
def _dominated(p, q) -> bool:
    """q dominates p."""
    return q[0] <= p[0] and q[1] <= p[1] and (q[0] < p[0] or q[1] < p[1])


points_st = st.lists(st.tuples(st.integers(1, 60), st.sampled_from(
    [0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, math.nan])), min_size=0, max_size=25)


@settings(max_examples=300, deadline=None)
@given(points_st)
def test_a_front_keeps_exactly_the_non_dominated_points(points):
    keep = pareto_front(points)
    finite = [k for k, p in enumerate(points) if math.isfinite(p[1])]
    kept = [points[k] for k in keep]
    for p in kept:  # no kept point is dominated by any point
        assert not any(_dominated(p, q) for q in (points[k] for k in finite))
    for k in finite:  # every point left out is dominated, or a copy of a kept one
        if k not in keep:
            assert any(_dominated(points[k], q) or q == points[k] for q in kept)
    assert len({tuple(p) for p in kept}) == len(kept)
    errs = [p[1] for p in kept]
    assert errs == sorted(errs)
    front = Front.of("f", "rule", points, [str(k) for k in range(len(points))])
    for e in (0.0005, 0.001, 0.003, 0.02, 0.07, 1.0):  # S(e) by brute force
        ok = [p[0] for p in (points[k] for k in finite) if p[1] <= e]
        assert front.at(e) == (min(ok) if ok else math.inf)


fronts_st = st.lists(st.tuples(st.integers(1, 400), st.floats(1e-4, 1.0)), min_size=1,
                     max_size=8)


@settings(max_examples=200, deadline=None)
@given(fronts_st, fronts_st)
def test_the_saving_against_a_dense_brute_force(a, b):
    rule = Front.of("r", "rule", a, [str(k) for k in range(len(a))])
    sched = Front.of("s", "schedule", b, [str(k) for k in range(len(b))])
    levels = {"low": 3e-3, "mid": 3e-2}
    s = front_saving(rule, sched, levels)
    lo, hi = max(rule.lo, sched.lo), min(rule.hi, sched.hi)
    if lo > hi:
        assert s["error_range"] is None and s["median"] is None
        return
    assert s["error_range"] == [lo, hi]
    # the range is closed: both ends exactly, and every front error inside it
    inner = np.exp(np.linspace(math.log(lo), math.log(hi), 4001))[1:-1] if hi > lo else []
    edges = [e for e in rule.errors + sched.errors if lo < e < hi]
    grid = np.r_[lo, inner, edges, hi] if hi > lo else np.array([lo])
    ratio = np.array([sched.at(e) / rule.at(e) for e in grid])
    assert s["min"] == pytest.approx(ratio.min()) and s["max"] == pytest.approx(ratio.max())
    assert s["min"] <= s["median"] <= s["max"]
    if hi > lo * 1.01:
        # the median and the fraction below of the piecewise-constant ratio over log e,
        # read off a dense grid (each piece holds at least ~40 points here or is tiny)
        dense = ratio[1:4000]
        assert np.mean(dense > 1) == pytest.approx(s["below_fraction"], abs=0.02)
        q = np.sort(dense)
        assert q[int(0.49 * q.size)] <= s["median"] * (1 + 1e-12)
        assert s["median"] <= q[int(0.51 * q.size)] * (1 + 1e-12)
    for k, e in levels.items():
        want = sched.at(e) / rule.at(e) if lo <= e <= hi else None
        assert s["levels"][k] == (pytest.approx(want) if want is not None else None)


def test_every_reported_front_is_the_pareto_front_of_its_family(mini):
    _, cmp = mini
    fronts = cmp.fronts()
    assert set(fronts) == {"hub", "zdrift", "common period + turns", "best schedule"}
    for fam, entry in fronts.items():
        pool = cmp.schedule_rows() if fam == "best schedule" else [
            r for r in cmp.rows if r.family == fam]
        for which in ("all", "certified"):
            if which not in entry:
                continue
            rows = [r for r in pool if r.on_front and (which == "all"
                                                       or r.verdict == "CERTIFIED")]
            f = entry[which]
            kept = {lab: (cmp.row(lab).surfacings, cmp.row(lab).error) for lab in f["labels"]}
            assert [kept[lab] for lab in f["labels"]] == list(
                zip(f["surfacings"], f["errors"], strict=True))
            for r in rows:
                p = (r.surfacings, r.error)
                dominated = any(_dominated(p, (q.surfacings, q.error)) for q in rows)
                assert (r.label in kept) == (not dominated and p not in
                                             [kept[x] for x in kept if x != r.label]), r.label
    assert len(fronts["hub"]["all"]["labels"]) >= 3


# ---------------------------------------------------------------- phases
def _independent(scenario, times, settle):
    """Peak and mean of |x - x_f| over [settle, T] of a synchronous schedule (every
    vehicle surfaces at ``times``), simulated here: x_i' = x_f,i'(t_k) - K (M e(t_k))_i
    held until the next time, M = L + I; the peak exactly (|e| is convex on each linear
    piece, so it is at a kink), the mean on a fine grid."""
    sc = scenario.resolved()
    a = sc.topology.adjacency
    a = a.toarray() if hasattr(a, "toarray") else np.asarray(a)
    m = np.diag(a.sum(1)) - a + np.eye(len(a))
    path, off = sc.formation.path, sc.formation.offsets
    horizon, k = sc.horizon, sc.gain
    turns = path.turn_times(horizon)
    times = np.unique(np.r_[0.0, times[times <= horizon]])
    x = np.asarray(sc.initial, dtype=float).copy()
    kinks, errs, fine = [], [], []
    for j, tk in enumerate(times):
        tn = times[j + 1] if j + 1 < times.size else horizon
        e = x - (off + path.center(tk))
        v = path.velocity(tk)[None, :] - k * (m @ e)
        ts = np.unique(np.r_[tk, turns[(turns > tk) & (turns < tn)], tn, settle if
                             tk < settle < tn else tk])
        for t in ts:
            errs.append(np.linalg.norm(x + (t - tk) * v - (off + path.center(t))))
            kinks.append(t)
        g = np.linspace(tk, tn, max(int((tn - tk) * 400), 2))
        fine += [(t, np.linalg.norm(x + (t - tk) * v - (off + path.center(t)))) for t in g]
        x = x + (tn - tk) * v
    kinks, errs = np.array(kinks), np.array(errs)
    ft = np.array(sorted(fine))
    ft = ft[ft[:, 0] >= settle]
    mean = np.trapezoid(ft[:, 1], ft[:, 0]) / (ft[-1, 0] - ft[0, 0])
    return float(errs[kinks >= settle].max()), float(mean), times.size - 1


def test_the_reviewers_numbers_in_two_independent_simulations():
    """optform demo's scenario under a common period (held velocity, nobody surfaces at
    the turns): the peak error after T/3 jumps with the period (issue 22: 0.70 s: 0.53;
    0.72: 0.38; 0.735: 0.61; 0.75: 0.053; 0.78: 0.52) and the tuned 0.71469 s passes
    only because a sample falls 8 ms after the first turn; a phase of half a period
    gives 0.41."""
    demo = pytest.importorskip("studies._demo")
    sc = demo.headline_scenario(60.0).resolved()
    crit = ErrorCriterion()
    stated = {0.70: 0.53, 0.72: 0.38, 0.735: 0.61, 0.75: 0.053, 0.78: 0.52,
              0.71469: 0.027}
    for tau, want in stated.items():
        res = optform.simulate(sc.replace(communication=CommonPeriod(tau)), progress=False)
        got = crit.measure(res, sc.formation, 60.0, sc.formation.path.turn_times(60.0))
        times = np.arange(1, int(60 / tau * (1 + 1e-15) + 1e-9) + 1) * tau
        peak, mean, _ = _independent(sc, times, 20.0)
        assert got["peak"] == pytest.approx(peak, rel=1e-9)
        assert got["mean"] == pytest.approx(mean, rel=5e-3)  # 20 points per s + kinks
        assert round(got["peak"], 2 if want > 0.1 else 3) == want
    half = CommonPeriod(0.71469, offset=0.5 * 0.71469)
    res = optform.simulate(sc.replace(communication=half), progress=False)
    assert crit.measure(res, sc.formation, 60.0)["peak"] == pytest.approx(0.408, abs=1e-3)


def test_a_schedules_error_is_the_worst_over_its_phases(mini):
    """Each schedule row's error against the independent simulation of every phase
    (offsets k tau / PHASES, every vehicle surfacing at the turns too)."""
    sc, cmp = mini
    base = sc.resolved()
    turns = base.formation.path.turn_times(base.horizon)
    rows = cmp.schedule_rows()
    picked = [rows[0], rows[len(rows) // 2], rows[-1]]
    for r in picked:
        tau = r.parameter
        per_phase = []
        counts = []
        for k in range(PHASES):
            times = k / PHASES * tau + np.arange(0, int(sc.horizon / tau) + 2) * tau
            times = np.union1d(times[(times > 0) & (times <= sc.horizon)], turns)
            peak, _, n = _independent(base, times, CRIT.settle)
            per_phase.append(peak)
            counts.append(4 * n)
        assert r.phases == PHASES
        np.testing.assert_allclose(r.phase_errors, per_phase, rtol=1e-7)
        assert r.error == pytest.approx(max(per_phase), rel=1e-7)
        assert r.surfacings == min(counts) and r.surfacings_max == max(counts)
        assert r.model["model"] == "periodic_breaks" and r.model["breaks"] == list(turns)


@settings(max_examples=100, deadline=None)
@given(period=st.floats(0.05, 2.0), frac=st.floats(0.0, 0.999), horizon=st.floats(0.5, 20.0))
def test_a_phased_timetable_is_offset_plus_multiples_of_the_period(period, frac, horizon):
    off = frac * period
    times, veh = CommonPeriod(period, offset=off).fixed_schedule(2, horizon)
    # a time within 1e-9 s of the deployment is the deployment
    want = [0.0] + [off + k * period for k in range(int(horizon / period) + 2)
                    if 1e-9 < off + k * period <= horizon * (1 + 1e-15) + 1e-9 * period]
    np.testing.assert_allclose(times[::2], want, rtol=1e-12, atol=1e-12)
    assert veh.tolist() == [0, 1] * (times.size // 2)
    m = PeriodicWithBreaks(period, breaks=(horizon / 2,), offset=off)
    t = 0.0
    seen = [0.0]
    while True:  # the schedule, iterated, gives the timetable
        nxt = float(m.schedule(None, np.array([0]), t).times[0])
        if nxt > horizon * (1 + 1e-15) + 1e-9 * period:
            break
        seen.append(nxt)
        t = nxt
    np.testing.assert_allclose(m.fixed_schedule(1, horizon)[0], seen, rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------- verdicts
def test_every_rule_points_verdict_comes_from_certify_trigger(monkeypatch):
    calls = []

    def fake(topology, **kw):
        calls.append(kw["rule"])
        verdict = "CERTIFIED" if kw["rule"].epsilon > 0 else "REFUTED"
        return SimpleNamespace(verdict=verdict, conditions=[
            {"name": "made up", "holds": verdict == "CERTIFIED"}])

    monkeypatch.setattr(optform.analysis, "certify_trigger", fake)
    sc = _stationary()
    grid = {"sigma": (0.5,), "epsilon": (0.0, 0.05)}
    cache: dict = {}
    cmp = compare_schedules(sc, rules=[RuleFamily("zdrift", grid=grid)], baselines=[],
                            verdicts=cache, oracle=None)
    rows = cmp.rule_rows()
    assert [r.verdict for r in rows] == ["REFUTED", "CERTIFIED"]
    assert all(r.verdict_source == "certify_trigger" for r in rows)
    # the rule object itself is certified, once per point
    assert [c.epsilon for c in calls] == [0.0, 0.05] and [r.params["epsilon"]
                                                           for r in rows] == [0.0, 0.05]
    assert all(r.certified_as["rule"]["epsilon"] == r.params["epsilon"] for r in rows)
    # the certified front holds the certified points only
    assert cmp.front("zdrift", certified=True).labels == (rows[1].label,)
    # a second comparison of the same closed loop asks nothing new
    compare_schedules(sc.replace(initial=[0.0, 1.0, 2.0, 3.0, 5.0]),
                      rules=[RuleFamily("zdrift", grid=grid)], baselines=[], verdicts=cache,
                      oracle=None)
    assert len(calls) == 2


def test_real_certificates(mini):
    _, cmp = mini
    assert {r.verdict for r in cmp.rule_rows()} == {"CERTIFIED"}
    assert all(r.verdict_source == "certify_trigger" for r in cmp.rule_rows())


# ---------------------------------------------------------------- information model
def test_one_information_model_for_every_scheme():
    sc = _sawtooth()
    grid = {"sigma": (0.5,), "epsilon": (0.02,)}
    for name, breaks in (("turns", True), ("held", False)):
        cmp = compare_schedules(sc, rules=[RuleFamily("hub", grid=grid), ZDrift(epsilon=0.02)],
                                baselines=[CommonPeriodFamily(count=3, refine=0)],
                                information_model=name, certify=False, phases=2)
        assert cmp.information_model["name"] == name
        assert name in ("turns", "held") and cmp.information_model["surface_at_turns"] == breaks
        for r in cmp.rule_rows():
            assert r.model["at_path_breaks"] is breaks
        for r in cmp.schedule_rows():
            assert (r.model["model"] == "periodic_breaks") is breaks
        assert ("surfaces at the path's turns" in cmp.table()) is breaks
    # held velocity on a moving path: the stationary certificate does not cover the turns
    held = compare_schedules(sc, rules=[RuleFamily("hub", grid=grid)], baselines=[],
                             information_model="held", oracle=None,
                             certify_options={"trials": 1, "horizon": 5.0})
    (row,) = held.rule_rows()
    assert row.verdict == "UNKNOWN" and "does not cover" in row.verdict_detail
    assert row.verdict_source == "certify_trigger"
    with pytest.raises(InvalidParameterError, match="plan_known"):
        compare_schedules(sc, rules=["hub"], information_model="plan")
    st_cmp = compare_schedules(_stationary(), rules=[ZDrift(epsilon=0.02)], certify=False,
                               baselines=[CommonPeriodFamily(count=3, refine=0)], phases=1)
    assert "coincide" in st_cmp.information_model["text"]


def test_families_leave_themselves_out_where_they_do_not_apply():
    ring_cmp = compare_schedules(_sawtooth(12.0), rules=[ZDrift(epsilon=0.02)], certify=False,
                                 baselines=[IndividualPeriodsFamily(count=3, refine=0)],
                                 phases=1)
    assert not ring_cmp.schedule_rows() and "M_ii is equal" in ring_cmp.notes[0]
    path = compare_schedules(_stationary(), rules=[ZDrift(epsilon=0.02)], certify=False,
                             baselines=[IndividualPeriodsFamily(count=3, refine=0)], phases=2)
    rows = path.schedule_rows()
    assert len(rows) == 3 and all(r.model["model"] == "individual" for r in rows)
    diag = np.array([2.0, 3.0, 3.0, 3.0, 2.0])  # M = L + I on a path of 5
    np.testing.assert_allclose(rows[0].model["periods"], rows[0].parameter / (0.5 * diag))


def test_the_default_grid_and_levels_are_documented_values():
    sc = _sawtooth()
    g = default_grid(sc)
    assert g["sigma"] == (0.3, 0.5, 0.7, 0.9) and g["kappa"] == (1.0, 2.0, 4.0)
    assert g["epsilon"][0] == 0.0 and g["epsilon"][-1] == pytest.approx(0.08)
    assert np.allclose(np.diff(np.log(g["epsilon"][1:])), math.log(2))
    assert default_levels(sc) == pytest.approx({"0.5 % R": 0.01, "1 % R": 0.02,
                                                "5 % R": 0.1})
    hub = RuleFamily("hub")
    assert set(hub.used_grid(sc)) == {"sigma", "epsilon"}  # the hub rule has no kappa


# ---------------------------------------------------------------- record
def test_record_protocol(mini, tmp_path):
    _, cmp = mini
    d = cmp.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["headline"] == cmp.headline()
    assert set(d["headline"]) == {"rule", "listening", "verdict", "saving_median",
                                  "saving_range"}
    assert d["headline"]["rule"] == "hub" and d["headline"]["listening"] is False
    s = cmp.summary()
    assert all(isinstance(v, int | float | str | type(None)) for v in s.values())
    path = cmp.save(tmp_path / "cmp")
    back = ScheduleComparison.load(path)
    assert back.rows == cmp.rows and back.to_dict() == {**d, "wall_time_s": back.wall_time_s}
    doc = json.loads(path.read_text())
    on = cmp.front("hub", certified=True).labels[-1]  # a point the fronts are made of
    k = next(k for k, r in enumerate(doc["data"]["rows"]) if r["label"] == on)
    doc["data"]["rows"][k]["surfacings"] += 1000
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ResultFileError, match="savings"):
        ScheduleComparison.load(bad)
    ax = cmp.plot()
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert [t.get_text() for t in ax.get_yticklabels() if t.get_text()]  # labelled
    pytest.importorskip("pandas")
    assert len(cmp.to_pandas()) == len(cmp.rows)
    text = cmp.table()
    assert "legend" in text and "(bc+li)" in text and "CERTIFIED" in text


@pytest.mark.parametrize("make, word", [
    (lambda: ErrorCriterion(rate=0.0), "rate"),
    (lambda: ErrorCriterion(settle=-1.0), "settle"),
    (lambda: ErrorCriterion(statistic="median"), "statistic"),
    (lambda: CommonPeriodFamily(low=0.5, high=0.4), "low"),
    (lambda: CommonPeriodFamily(count=1), "count"),
    (lambda: CommonPeriodFamily(jump=1.0), "jump"),
    (lambda: RuleFamily("nonsense"), "nonsense"),
    (lambda: RuleFamily("hub", fixed={"at_path_breaks": False}), "information model"),
    (lambda: InformationModel("sometimes"), "information_model"),
    (lambda: compare_schedules(_stationary(), rules=[]), "rules"),
    (lambda: compare_schedules(_stationary(), rules={"x": CommonPeriod(0.1)}), "rules"),
    (lambda: compare_schedules(_stationary(), rules=[ZDrift()], baselines=["periodic"]),
     "baselines"),
    (lambda: compare_schedules(_stationary(), rules=[ZDrift()],
                               criterion=ErrorCriterion(settle=12.0)), "settle"),
    (lambda: compare_schedules("scenario.toml"), "scenario"),
    (lambda: compare_schedules(_stationary(), criterion="mean"), "criterion"),
    (lambda: compare_schedules(_stationary(), rules=["hub", "hub"]), "twice"),
    (lambda: compare_schedules(_stationary(), rules=["hub"], phases=0), "phases"),
    (lambda: CommonPeriod(1.0, offset=1.0), "offset"),
    (lambda: PeriodicWithBreaks(1.0, offset=-0.1), "offset"),
])
def test_bad_input(make, word):
    with pytest.raises((InvalidParameterError, UnknownNameError), match=word):
        make()


def test_a_zeno_rule_is_on_no_front():
    """[P]'s eq 43 without tau_min deadlocks (corrections C13): its run stops, so it has
    no error and is on no front."""
    from optform.comm import Clamp, PaperRule

    sc = optform.Scenario(topology=named("path", 4), formation=np.zeros(4), pinning=0.0,
                          initial=[0.0, 1.0, 3.0, 6.0], horizon=6.0, samples=61)
    rule = PaperRule(sigma=0.5, clamp=Clamp(0.0, "auto"))
    cmp = compare_schedules(sc, rules={"paper": rule}, baselines=[], certify=False,
                            criterion=ErrorCriterion(settle=0.0), oracle=None)
    (row,) = cmp.rule_rows()
    assert row.zeno and not row.on_front and cmp.front("paper").empty
    assert HubPromise().rule_name == "hub"
