"""certify_trigger ([P] 4.3; docs/corrections.md D6): three verdicts, each backed by what
it says. CERTIFIED only from the rule's own conditions (and an LMI re-checked with
numpy), REFUTED only from a counterexample replayed from its TOML file by the exact
engine, UNKNOWN with the reason otherwise."""

import json
import math

import numpy as np
import pytest

import optform
from optform.analysis import TriggerCertificate, certify_trigger, scenario_to_toml
from optform.analysis import _certify as certmod
from optform.analysis._counterexample import replay
from optform.comm import DFJ, Clamp, HubPromise, PaperRule, Relative
from optform.errors import InvalidParameterError, ResultFileError, UnknownNameError
from optform.graphs import Topology, named
from optform.sim import lyapunov_audit

PATH4 = named("path", 4)   # interior n_i = 2: DFJ needs a < 1/2 (K = 1, consensus)
FAST = {"trials": 4, "horizon": 10.0}


@pytest.fixture(scope="module")
def paper_cert(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return certify_trigger(PATH4, rule="paper", out=out, **FAST), out


def test_paper_rule_is_refuted_with_a_replayable_counterexample(paper_cert):
    cert, out = paper_cert
    assert cert.verdict == "REFUTED" and cert.exit_code == 1
    cex = cert.counterexample
    assert cex["confirmed"] and cex["lyapunov_increases"] > 0 and cex["audit_increases"] > 0
    assert cex["first_increase_time"] > 0 and cex["first_increase_size"] > 0
    # an independent replay of the file, as a user would do it
    sc = optform.load_scenario(cex["path"])
    res = optform.simulate(sc, progress=False)
    assert res.stats["lyapunov_increases"] > 0
    audit = lyapunov_audit(sc, res)
    assert audit["increases"] == res.stats["lyapunov_increases"]
    assert sc.communication.rule_name == "paper"
    assert cert.proof is None
    # the clamp is a fact about the schedule, reported separately, and it is certified
    assert cert.schedule_fact["certified"] and cert.schedule_fact["decay_rate"] > 0


def test_optform_run_replays_the_counterexample(paper_cert, tmp_path):
    from optform.cli import main

    cert, _ = paper_cert
    assert main(["run", cert.counterexample["path"], "--no-plot", "--out", str(tmp_path)]) == 0


def test_dfj_is_certified_with_defaults_and_without_tau_max():
    for tmax in (None, float("inf")):
        cert = certify_trigger(PATH4, rule="dfj", tau_max=tmax, **FAST)
        assert cert.verdict == "CERTIFIED", cert.table()
        names = {c["name"] for c in cert.proof["conditions"]}
        assert {"a_i r_i < 2", "c_i > 0", "M symmetric", "tau_min = 0"} <= names
        assert all(c["source"] for c in cert.proof["conditions"])
        assert "closed-form" in cert.proof["method"]
        # the S-procedure rate is re-checked and no faster than any run
        lm = cert.lmi["rule"]
        assert lm["verified"] and lm["margins"]["derivative"] > 0
        rate = cert.proof["decay_rate"]
        assert 0 < rate <= cert.monte_carlo["worst_rate"]["rule"]
        assert cert.schedule_fact["statement"].startswith("tau_max = inf")


def test_dfj_with_a_long_tau_max_is_certified():
    # DFJ's proof does not need tau_max (the old certify failed it)
    assert certify_trigger(PATH4, rule="dfj", tau_max=5.0, lmi=False, **FAST).certified


def test_dfj_outside_its_domain_is_unknown_and_names_the_condition():
    cert = certify_trigger(PATH4, rule="dfj", a=0.55, **FAST)   # a r_i = 2.2 at the interior
    assert cert.verdict == "UNKNOWN" and cert.exit_code == 3
    failed = {c["name"] for c in cert.conditions if c["holds"] is False}
    assert {"a_i r_i < 2", "rule accepts parameters"} <= failed
    assert any("a_i r_i < 2" in r for r in cert.reasons)


def test_dfj_with_a_per_vehicle_a_violating_c_i_is_not_certified():
    # a_i r_i < 2 everywhere, but the neighbours' large a_j make c_1 < 0
    cert = certify_trigger(PATH4, rule="dfj", a=[0.9, 0.1, 0.4, 0.9], search_evals=10, **FAST)
    assert cert.verdict in ("UNKNOWN", "REFUTED")
    failed = {c["name"] for c in cert.conditions if c["holds"] is False}
    assert failed == {"c_i > 0"}
    if cert.verdict == "UNKNOWN":
        assert any("c_i > 0" in r for r in cert.reasons)


def test_dfj_with_tau_min_is_refuted():
    # a positive tau_min holds a vehicle past its condition (DFJ's proof needs tau_min = 0)
    cert = certify_trigger(PATH4, rule="dfj", tau_min=0.3, **FAST)
    assert cert.verdict == "REFUTED"
    assert cert.counterexample["path"] is None and "[communication]" in cert.counterexample["toml"]


def test_hub_rule_is_certified_under_its_conditions():
    cert = certify_trigger(named("ring", 5), rule="hub", **FAST)
    assert cert.verdict == "CERTIFIED"
    assert {"tau_min = 0", "M symmetric"} <= set(cert.claim["assumptions"])
    assert cert.proof["decay_rate"] <= cert.monte_carlo["worst_rate"]["rule"]
    assert cert.parts["monotone"]["verdict"] == "CERTIFIED" and list(cert.parts) == ["monotone"]


def test_hub_rule_with_dead_band_answers_for_each_part():
    """Each part of the guarantee gets its own verdict and the overall one is the weakest:
    the dead band's ball of HubPromise fails in runs (its idle back-off, issue 20), so the
    certificate is REFUTED by it with a confirmed counterexample, while its monotone part
    stays CERTIFIED."""
    cert = certify_trigger(named("ring", 5), rule=HubPromise(epsilon=0.01), **FAST)
    assert set(cert.parts) == {"monotone", "ball", "min_interval"}
    assert cert.parts["monotone"]["verdict"] == "CERTIFIED"
    assert cert.parts["ball"]["verdict"] == "REFUTED"
    assert cert.verdict == "REFUTED" and cert.counterexample["part"] == "ball"
    assert cert.counterexample["confirmed"] and cert.counterexample["audit_violations"] > 0
    assert cert.counterexample["cause"] == "condition"
    assert any("ball is REFUTED" in r and "contradicted" in r for r in cert.reasons)


@pytest.mark.xfail(strict=True, reason="issue 20: HubPromise's idle back-off breaks its "
                   "dead band's ball (fixed on the promise branch; this test then passes)")
def test_hub_rule_with_dead_band_is_certified_with_its_minimum_interval():
    cert = certify_trigger(named("ring", 5), rule=HubPromise(epsilon=0.01), **FAST)
    assert cert.verdict == "CERTIFIED"
    assert cert.proof["min_interval"]["value"] > 0


def test_a_rule_without_proof_is_never_certified():
    cert = certify_trigger(PATH4, rule=Relative(sigma=0.3), search_evals=6, lmi=False, **FAST)
    assert cert.verdict in ("UNKNOWN", "REFUTED")
    assert any("no proof" in r for r in cert.reasons)


def test_directed_graph_is_unknown_with_the_reason_not_an_exception():
    ring = Topology.from_edges(4, [(0, 1), (1, 2), (2, 3), (3, 0)], directed=True)
    cert = certify_trigger(ring, rule="dfj", pinning=1.0, **FAST)
    assert cert.verdict == "UNKNOWN"
    assert any("not symmetric" in r for r in cert.reasons)


def test_a_violation_the_replay_does_not_confirm_is_not_certified(monkeypatch):
    real = certmod._mc_row

    def lying(sc, p_list, kind):
        row = real(sc, p_list, kind)
        row["parts"]["monotone"]["violations"] = 1
        row["parts"]["monotone"]["first_violation"] = 0.5
        return row

    monkeypatch.setattr(certmod, "_mc_row", lying)
    cert = certify_trigger(PATH4, rule="dfj", trials=1, horizon=5.0, lmi=False)
    assert cert.verdict == "UNKNOWN"
    assert cert.parts["monotone"]["verdict"] == "UNKNOWN"
    assert any("did not confirm" in r for r in cert.reasons)


def test_schedule_lmi_failure_is_reported_with_the_solver_status(monkeypatch):
    from optform.analysis import _trigger_lmi

    monkeypatch.setattr(_trigger_lmi._SDP, "solve",
                        lambda self, values: ("solver_error: numerical trouble", None))
    cert = certify_trigger(PATH4, rule="relative", search=False, **FAST)
    assert cert.verdict == "UNKNOWN"
    assert not cert.schedule_fact["certified"]
    assert "solver_error: numerical trouble" in cert.schedule_fact["statement"]


def test_an_lmi_the_solver_cannot_solve_gives_unknown_with_its_status(monkeypatch, tmp_path):
    from optform.analysis import _trigger_lmi, certify_schedule
    from optform.cli import main

    monkeypatch.setattr(_trigger_lmi._SDP, "solve",
                        lambda self, values: ("solver_error: numerical trouble", None))
    cert = certify_schedule(named("path", 4), 0.3, kind="individual", trials=0)
    assert cert.verdict == "UNKNOWN"
    assert any("solver_error: numerical trouble" in r for r in cert.reasons)
    assert main(["certify", "--schedule", "individual", "--tau-max", "0.3", "--trials", "0",
                 "--out", str(tmp_path)]) == 3


def test_bad_input_is_a_clear_error():
    with pytest.raises(InvalidParameterError, match="sigma"):
        certify_trigger(PATH4, sigma=1.0, trials=0)
    with pytest.raises(UnknownNameError, match="rule"):
        certify_trigger(PATH4, rule="nope", trials=0)
    with pytest.raises(InvalidParameterError, match="trials"):
        certify_trigger(PATH4, trials=-1)
    with pytest.raises(InvalidParameterError, match="trials"):
        certify_trigger(PATH4, trials=2.5)
    with pytest.raises(InvalidParameterError, match="horizon"):
        certify_trigger(PATH4, horizon=float("nan"))
    with pytest.raises(InvalidParameterError, match="sigma"):
        certify_trigger(PATH4, rule=DFJ(), sigma=0.3)      # parameters go on the object
    with pytest.raises(InvalidParameterError, match="a="):
        certify_trigger(PATH4, rule="hub", a=0.3)          # not a parameter of the hub rule
    with pytest.raises(InvalidParameterError, match="dim"):
        certify_trigger(PATH4, dim="2")
    with pytest.raises(UnknownNameError, match="executor='cluster' is not known"):
        certify_trigger(PATH4, executor="cluster", trials=0)


def test_certificate_saves_as_strict_json_and_loads_back(paper_cert, tmp_path):
    cert, _ = paper_cert
    p = cert.save(tmp_path / "c.json")
    doc = json.loads(p.read_text(), parse_constant=lambda s: pytest.fail(f"non-JSON {s}"))
    assert {k: doc[k] for k in ("format", "kind", "format_version")} == {
        "format": "optform", "kind": "TriggerCertificate", "format_version": 1}
    assert doc["optform_version"] == optform.__version__
    back = TriggerCertificate.load(p)
    assert back.to_dict() == cert.to_dict()
    assert {"verdict", "claim", "proof", "counterexample", "conditions", "lmi", "monte_carlo",
            "schedule_fact"} <= set(cert.to_dict())
    s = cert.summary()
    assert s["verdict"] == "REFUTED" and s["counterexample"] == cert.counterexample["path"]
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(ResultFileError, match="not an optform result"):
        TriggerCertificate.load(tmp_path / "bad.json")
    with pytest.raises(InvalidParameterError, match="verdict"):
        TriggerCertificate("PASS", {}, None, None, [], {}, {}, {})


def test_infinities_are_written_as_strings():
    cert = certify_trigger(PATH4, rule="dfj", tau_max=float("inf"), trials=1, horizon=5.0,
                           lmi=False)
    d = cert.to_dict()
    assert d["schedule_fact"]["tau_max"] == ["inf"] * 4
    json.dumps(d, allow_nan=False)


def test_plot_labels_every_axis(paper_cert):
    cert, _ = paper_cert
    fig = cert.plot()
    for ax in fig.axes:
        assert ax.get_xlabel() and ax.get_ylabel()
    assert len(fig.axes[0].lines) >= 1


def test_replay_agrees_with_the_engine_and_the_audit():
    """The certifier's compiled replay against the engine's counter and the independent
    lyapunov_audit, on runs of the paper's rule (which increase V)."""
    from optform.comm import PaperRule

    gen = np.random.default_rng(3)
    for _ in range(4):
        sc = optform.Scenario(topology=PATH4, formation=np.zeros((4, 1)),
                              initial=gen.uniform(-5, 5, (4, 1)), pinning=0.0,
                              communication=PaperRule(), horizon=8.0, samples=2)
        res = optform.simulate(sc, progress=False)
        st = replay(sc, res)
        audit = lyapunov_audit(sc, res)
        assert st.increases == audit["increases"] == res.stats["lyapunov_increases"]
        assert math.isclose(st.max_rate, audit["max_rate"], rel_tol=1e-12)
        if st.increases:
            assert st.first_increase <= audit["first_increase"] + 1e-12


def test_toml_writer_round_trip(tmp_path):
    sc = optform.Scenario(topology=named("ring", 3), formation=[[1.0, 0.0], [0.0, 1.0],
                                                               [-1.0, 0.0]],
                          initial=np.zeros((3, 2)), horizon=2.0,
                          communication=Relative(sigma=0.3, clamp=Clamp(0.01, 2.0)))
    p = tmp_path / "s.toml"
    p.write_text(scenario_to_toml(sc.to_dict()))
    back = optform.load_scenario(p)
    np.testing.assert_array_equal(back.formation.offsets, sc.formation.offsets)
    assert back.communication == sc.communication


def test_cli_exit_codes_and_help(tmp_path, capsys):
    from optform.cli import main

    args = ["--topology", "path", "--n", "4", "--trials", "3", "--horizon", "8", "--out",
            str(tmp_path)]
    assert main(["certify", "--rule", "paper", *args]) == 1
    assert main(["certify", "--rule", "dfj", "--no-lmi", *args]) == 0
    assert main(["certify", "--rule", "dfj", "--a", "0.55", *args]) == 3
    assert (tmp_path / "certify_path4_paper_counterexample.toml").is_file()
    capsys.readouterr()
    assert main(["certify", "--rule", "dfj", "--no-lmi", "--json", *args]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["verdict"] == "CERTIFIED" and "conditions" in doc and "lmi" in doc
    assert main(["certify", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for word in ("0 CERTIFIED", "1 REFUTED", "3 UNKNOWN", "2 usage error"):
        assert word in text
    assert main(["certify", "--schedule", "periodic", *args]) == 2     # no --tau-max
    assert main(["certify", "--max-tau", *args]) == 2                  # no --schedule


# ------------------------------------------------------------------ issue 21: causes, bad input
def test_paper_rule_refutation_names_the_clamp_and_what_happens_without_it(tmp_path, capsys):
    """``optform certify --rule paper --topology path --n 4``: V really rises in the
    counterexample, but tau_min = "auto" held most of its events, so what is refuted is the
    condition with its clamp; the same start without tau_min reaches an accumulation of
    events first (t* near 0.2705 s) with no increase of V before it."""
    from optform.cli import main

    assert main(["certify", "--rule", "paper", "--topology", "path", "--n", "4", "--out",
                 str(tmp_path)]) == 1
    text = capsys.readouterr().out
    assert "cause: clamp" in text and "without tau_min" in text
    cert = TriggerCertificate.load(tmp_path / "certify_path4_paper.json")
    cex = cert.counterexample
    assert cert.verdict == "REFUTED" and cex["confirmed"] and cex["cause"] == "clamp"
    assert cex["held_by_clamp"] > 0.9
    wc = cex["without_clamp"]
    assert wc["outcome"] == "accumulation" and wc["first_violation"] is None
    assert wc["accumulation"]["time"] == pytest.approx(0.27054, abs=1e-4)
    # replay the counterexample file: the engine's own counts agree
    sc = optform.load_scenario(cex["path"])
    res = optform.simulate(sc, progress=False)
    held = np.mean(res.events.clamp[res.events.time > 0] == 1)
    assert held == pytest.approx(cex["held_by_clamp"])
    free = sc.replace(communication=PaperRule(clamp=Clamp(0.0, "auto")))
    assert optform.simulate(free, progress=False).stats["accumulation"]["time"] == \
        wc["accumulation"]["time"]
    assert any("tau_min held" in r and "accumulation" in r for r in cert.reasons)


@pytest.mark.parametrize("kw,match", [
    (dict(kind="individual", tau_min=0.5), r"tau_min=0.5 is above tau_max\[0\] = 0.1"),
    (dict(kind="periodic", tau_min=0.2), r"tau_min=0.2 is above the period tau_max = 0.1"),
    (dict(kind="individual", tau_min=-1.0), "tau_min=-1.0 is invalid"),
    (dict(kind="individual", tau_min=[0.0, 0.0, 0.2, 0.0]), r"tau_max\[2\]"),
])
def test_certify_schedule_refuses_an_empty_interval(kw, match):
    from optform.analysis import certify_schedule

    with pytest.raises(InvalidParameterError, match=match):
        certify_schedule(named("ring", 4), 0.1, trials=1, **kw)


def test_certify_trigger_refuses_tau_min_above_its_auto_tau_max():
    with pytest.raises(InvalidParameterError, match="tau_min=0.9 > tau_max=0.495"):
        certify_trigger(named("ring", 4), rule="relative", tau_min=0.9, trials=1)
