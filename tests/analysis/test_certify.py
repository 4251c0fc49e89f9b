"""certify_trigger (SPEC 7): fails across each bound, passes inside, saves a replayable
counterexample."""

import json

import numpy as np
import pytest

import optform
from optform.analysis import certify_trigger
from optform.analysis._certify import scenario_to_toml
from optform.errors import InvalidParameterError, UnknownNameError
from optform.graphs import named

PATH4 = named("path", 4)   # interior n_i = 2: dfj a < 1/2, tau_max < 1/2 (K = 1)


def _failed(cert):
    return [c["name"] for c in cert.conditions if c["passed"] is False]


def test_dfj_passes_inside_its_bounds(tmp_path):
    cert = certify_trigger(PATH4, rule="dfj", a=0.45, tau_max=0.45, trials=3, horizon=25.0,
                           out=tmp_path)
    assert cert.passed, cert.table()
    rep = json.loads((tmp_path / "certify_path4_dfj.json").read_text())
    assert rep["passed"] is True and len(rep["trials"]) == 3


@pytest.mark.parametrize("kw, name", [
    (dict(a=0.55), "a < 2/r_i (dfj)"),              # just outside DFJ's a < 1/n_i
    (dict(tau_max=0.55), "tau_max < 1/(K M_ii)"),   # just outside 1/(K n_i)
    (dict(tau_min=0.0), "tau_min > 0"),
])
def test_dfj_fails_across_each_bound(kw, name):
    cert = certify_trigger(PATH4, rule="dfj", trials=1, horizon=5.0, **kw)
    assert not cert.passed and name in _failed(cert)


def test_gain_moves_the_tau_max_bound():
    # 1/(K n_i) with K = 2 is 0.25: 0.24 passes the analytic test, 0.26 fails it
    inside = certify_trigger(PATH4, rule="relative", gain=2.0, tau_max=0.24, trials=0)
    outside = certify_trigger(PATH4, rule="relative", gain=2.0, tau_max=0.26, trials=0)
    assert "tau_max < 1/(K M_ii)" not in _failed(inside)
    assert "tau_max < 1/(K M_ii)" in _failed(outside)


def test_corrected_a_bound_is_two_over_three_n():
    ok = certify_trigger(PATH4, rule="corrected", a=0.32, trials=0)
    bad = certify_trigger(PATH4, rule="corrected", a=0.34, trials=0)
    assert "a < 2/(3 n_i)" not in _failed(ok)
    assert "a < 2/(3 n_i)" in _failed(bad)


def test_counterexample_replays_with_optform_run(tmp_path):
    cert = certify_trigger(PATH4, rule="dfj", tau_min=0.0, trials=2, horizon=5.0, out=tmp_path)
    assert not cert.passed and "MC: no Zeno" in _failed(cert)
    sc = optform.load_scenario(cert.counterexample)
    res = optform.simulate(sc, progress=False)
    assert res.stats["zeno"] is True
    assert sc.communication.rule == "dfj" and sc.communication.tau_min == 0.0


def test_toml_writer_round_trip(tmp_path):
    sc = optform.Scenario(topology=named("ring", 3), formation=[[1.0, 0.0], [0.0, 1.0],
                                                               [-1.0, 0.0]],
                          initial=np.zeros((3, 2)), horizon=2.0,
                          communication=optform.comm.SelfTriggered("relative", sigma=0.3))
    p = tmp_path / "s.toml"
    p.write_text(scenario_to_toml(sc.to_dict()))
    back = optform.load_scenario(p)
    np.testing.assert_array_equal(back.formation.offsets, sc.formation.offsets)
    assert back.communication == sc.communication


def test_bad_input():
    with pytest.raises(InvalidParameterError, match="sigma"):
        certify_trigger(PATH4, sigma=1.0, trials=0)
    with pytest.raises(UnknownNameError, match="rule"):
        certify_trigger(PATH4, rule="nope", trials=0)
    with pytest.raises(InvalidParameterError, match="trials"):
        certify_trigger(PATH4, trials=-1)
