"""No recorded trajectory breaks its rule's own condition (issue 21): every built-in rule
on seeded runs over the atlas of graphs, checked from the events table alone by an
independent statement of each condition (tests/sim/_conditions.py)."""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
from _conditions import check_run

import optform
from optform.comm import DFJ, Clamp, CorrectedRule, DynamicDFJ, HubPromise, PaperRule, Relative, ZDrift
from optform.graphs import named
from optform.sim import EventTable

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "comm"))
from test_trigger_rules import ATLAS, _scenario, _topology  # noqa: E402

#: one factory per built-in rule class, without and (where it matters) with a dead band,
#: and the hub rules without their tau_min (the condition alone decides every interval)
RULES = {
    "dfj": DFJ, "dfj-eps": lambda: DFJ(epsilon=0.05), "dynamic_dfj": DynamicDFJ,
    "dynamic_dfj-eps": lambda: DynamicDFJ(epsilon=0.05), "zdrift": ZDrift,
    "zdrift-eps": lambda: ZDrift(epsilon=0.05), "hub": HubPromise,
    "hub-eps": lambda: HubPromise(epsilon=0.05), "relative": Relative,
    "relative-tau0": lambda: Relative(clamp=Clamp(0.0, "auto")), "paper": PaperRule,
    "paper-tau0": lambda: PaperRule(clamp=Clamp(0.0, "auto")), "corrected": CorrectedRule,
}


def _seeded(factory, seed, horizon):
    name, n = ATLAS[seed % len(ATLAS)]
    rule = factory()
    sc = _scenario(_topology(name, n, seed), rule, seed, pinned=bool(seed % 2),
                   dim=1 + (seed % 3 == 2), horizon=horizon)
    return sc, rule, optform.simulate(sc, progress=False)


def _check_rule(factory, seeds, horizon):
    total = 0
    for seed in seeds:
        sc, rule, res = _seeded(factory, seed, horizon)
        checks, fails, worst = check_run(sc, rule, res)
        assert fails == 0, (seed, fails, worst, res.stats["accumulation"])
        total += checks
        acc = res.stats["accumulation"]
        if acc is not None:  # nothing recorded after the accumulation point (at it only
            # the re-triggers at xi = 0 of an accumulation at a single instant)
            last = res.events.time.max()
            assert last < acc["time"] or (
                last == acc["time"] and acc["cause"] != "shrinking intervals")
    return total


@pytest.mark.parametrize("key", ["dfj", "dynamic_dfj", "zdrift", "hub", "relative-tau0",
                                 "paper-tau0", "corrected"])
def test_no_trajectory_breaks_its_rule_condition(key):
    assert _check_rule(RULES[key], range(20), horizon=2.0) > 0


@pytest.mark.slow
@pytest.mark.parametrize("key", list(RULES))
def test_no_trajectory_breaks_its_rule_condition_200_runs(key):
    assert _check_rule(RULES[key], range(200), horizon=4.0) > 0


def test_the_check_finds_a_broken_trajectory():
    """Drop one broadcast of a DFJ run (the vehicle then keeps a stale broadcast state past
    its trigger): the independent check must see DFJ's condition broken."""
    sc, rule, res = _seeded(DFJ, 0, 2.0)
    assert check_run(sc, rule, res)[1] == 0
    ev = res.events
    k = int(np.flatnonzero((ev.role == 0) & (ev.time > 0))[3])
    keep = np.arange(len(ev)) != k
    broken = EventTable(**{c: getattr(ev, c)[keep] for c in EventTable.COLUMNS})
    assert check_run(sc, rule, dataclasses.replace(res, events=broken))[1] > 0


def test_the_check_finds_tau_min_holding_a_vehicle_past_its_condition():
    """The same relative rule with tau_min: the check exempts the intervals the clamp held
    (clamp code 1); read them as free and it finds the condition broken."""
    rule = Relative(clamp=Clamp("auto", "auto"))
    sc = optform.Scenario(topology=named("ring", 5), formation=np.zeros(5), pinning=0.0,
                          initial=np.random.default_rng(3).uniform(-5, 5, 5),
                          communication=rule, horizon=2.0)
    res = optform.simulate(sc, progress=False)
    assert check_run(sc, rule, res)[1] == 0 and np.any(res.events.clamp == 1)
    ev = res.events
    freed = EventTable(**{c: getattr(ev, c) for c in EventTable.COLUMNS if c != "clamp"},
                       clamp=np.zeros(len(ev), np.int8))
    free_rule = Relative(clamp=Clamp(0.0, "auto"))
    assert check_run(sc, free_rule, dataclasses.replace(res, events=freed))[1] > 0
