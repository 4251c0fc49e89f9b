"""Every part of a rule's guarantee is audited on every run (Result.stats["audit"]) and by
the replay audit from the events table (optform.sim.guarantee_audit); the audits catch a
rule that claims more than it keeps (issue 21)."""

import sys
from pathlib import Path

import pytest

import optform
from optform.comm import (
    DFJ,
    PART_KINDS,
    CorrectedRule,
    DynamicDFJ,
    Guarantee,
    GuaranteePart,
    HubPromise,
    PaperRule,
    Relative,
    ZDrift,
)
from optform.errors import InvalidParameterError
from optform.sim import guarantee_audit

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "comm"))
from test_trigger_rules import _scenario, _topology  # noqa: E402

RULES = [DFJ(), DFJ(epsilon=0.05), DynamicDFJ(), DynamicDFJ(epsilon=0.05), ZDrift(),
         ZDrift(epsilon=0.05), HubPromise(), HubPromise(epsilon=0.05), Relative(), PaperRule(),
         CorrectedRule()]


def _rgg6_pinned(rule, seed, horizon=5.0):
    """The runs of issue 20: a random geometric graph of 6, pinned, x0 from U(-5, 5)."""
    return _scenario(_topology("random_geometric", 6, 0), rule, seed, pinned=True,
                     horizon=horizon)


@pytest.mark.parametrize("rule", RULES, ids=lambda r: f"{r.rule_name}-eps{r.epsilon:g}")
def test_every_part_is_audited_on_every_run_by_both_loops(rule):
    sc = _rgg6_pinned(rule, 3, horizon=3.0)
    a, b = (optform.simulate(sc, engine=e, progress=False) for e in ("compiled", "reference"))
    kinds = rule.guarantee().kinds
    assert list(a.stats["audit"]) == list(kinds) == list(b.stats["audit"])
    assert a.stats["audit"] == b.stats["audit"]
    for kind in kinds:
        assert a.stats["audit"][kind]["checked"] > 0, kind
    # the replay from the events table agrees on which parts fail
    rep = guarantee_audit(sc, a)
    for kind in kinds:
        assert (rep[kind]["violations"] > 0) == (a.stats["audit"][kind]["violations"] > 0)


def test_the_parts_are_the_guarantee_sentences():
    g = ZDrift(epsilon=0.01).guarantee()
    assert g.kinds == PART_KINDS and g.part("ball").statement == g.ball
    assert DFJ().guarantee().kinds == ("monotone",)
    # DFJ's dead band: V may rise inside its ball, by at most K sum_active w_i eps_i^2
    assert DFJ(epsilon=0.1).guarantee().kinds == ("monotone", "min_interval")
    assert "w_i epsilon_i^2" in DFJ(epsilon=0.1).guarantee().part("monotone").statement
    assert not PaperRule().guarantee().part("monotone").proven
    old = Guarantee(claim="V non-increasing", lyapunov="V", ball="b", proven=True)
    assert old.kinds == ("monotone", "ball") and old.part("ball").proven
    with pytest.raises(InvalidParameterError, match="kind"):
        GuaranteePart("speed", "fast", True)
    with pytest.raises(InvalidParameterError, match="each kind once"):
        Guarantee(claim="c", lyapunov="V", parts=(GuaranteePart("ball", "a", True),
                                                   GuaranteePart("ball", "b", True)))


def test_dfj_dead_band_allows_v_to_rise_only_by_its_slack():
    """With a dead band V may increase (inside the ball): the monotone part's audit allows
    exactly K sum_active w_i epsilon_i^2 and finds no violation, while the raw V check
    counts the increases."""
    rises = audited = 0
    for seed in range(8):
        res = optform.simulate(_rgg6_pinned(DFJ(epsilon=0.3), seed), progress=False)
        rises += res.stats["lyapunov_increases"]
        audited += res.stats["audit"]["monotone"]["violations"]
    assert rises > 0 and audited == 0


class _TightBall(ZDrift):
    """Claims a ball of epsilon where it keeps 2 epsilon (a deliberately broken rule)."""

    def ball_radius(self, loop):
        return self._epsilon(loop.n)


class _LongTravel(DFJ):
    """Claims its error travels 100 times the dead band between broadcasts (deliberately
    broken: DFJ's minimum interval is epsilon / |u_i - x_f'|)."""

    def minimum_travel(self, loop):
        return 100.0 * super().minimum_travel(loop)


@pytest.mark.parametrize("cls,honest_cls,kind", [(_TightBall, ZDrift, "ball"),
                                                 (_LongTravel, DFJ, "min_interval")])
def test_the_audits_catch_a_rule_that_claims_more_than_it_keeps(cls, honest_cls, kind):
    bad = honest = 0
    for seed in range(4):
        sc = _rgg6_pinned(cls(epsilon=0.05), seed)
        res = optform.simulate(sc, engine="reference", progress=False)
        found = res.stats["audit"][kind]["violations"] > 0
        bad += found
        assert (guarantee_audit(sc, res)[kind]["violations"] > 0) == found
        honest += optform.simulate(_rgg6_pinned(honest_cls(epsilon=0.05), seed),
                                   progress=False).stats["audit"][kind]["violations"]
    assert bad >= 3 and honest == 0


def _hub_issue20_runs(seeds=range(60)):
    """``(runs whose ball fails, worst |z_i| / epsilon)`` of HubPromise(epsilon = 0.05) on
    the runs of issue 20, by the engine's audit and by the replay audit."""
    eps = 0.05
    out = {"engine": 0, "replay": 0, "worst": 0.0}
    for seed in seeds:
        sc = _rgg6_pinned(HubPromise(epsilon=eps), seed)
        res = optform.simulate(sc, progress=False)
        ball = res.stats["audit"]["ball"]
        out["engine"] += ball["violations"] > 0
        out["replay"] += guarantee_audit(sc, res)["ball"]["violations"] > 0
        if ball["worst"] is not None:
            out["worst"] = max(out["worst"], 2.0 * (1.0 + ball["worst"]))
    return out


def test_the_ball_audit_catches_the_failing_hub_promise_runs():
    """Issue 20: HubPromise's idle back-off (2^k) delays wake-ups past the time its bound
    allows, and |z_i| leaves the ball it claims (|z_i| <= 2 epsilon while idle). Both audits
    see it, run by run (the fix belongs to issue 20: then this test's counts drop to 0 and
    the xfail below passes)."""
    out = _hub_issue20_runs(range(20))
    if out["engine"] == 0:
        pytest.skip("HubPromise keeps its ball now (issue 20 fixed): nothing to catch")
    assert out["engine"] == out["replay"] > 0 and out["worst"] > 2.0


@pytest.mark.xfail(strict=True, reason="issue 20: HubPromise's idle back-off breaks its "
                   "dead band's ball (fixed on the promise branch; then this test passes)")
def test_hub_promise_keeps_its_ball_on_the_issue20_runs():
    assert _hub_issue20_runs()["engine"] == 0
