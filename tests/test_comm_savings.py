"""The comm_savings atlas (quick mode): sweep-backed, resumable, baselines that meet."""

import csv
import json
import math

import pytest

import optform
from optform.analysis import FinalErrorCriterion

study = pytest.importorskip("studies.comm_savings")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("comm_savings")
    return out, study.main(out, quick=True)


def test_outputs_and_aggregates(quick):
    out, numbers = quick
    for name in ("comm_savings.png", "comm_savings.json", "comm_savings.csv",
                 "comm_savings_cases.csv", "comm_savings.sqlite"):
        assert (out / name).is_file(), name
    json.loads((out / "comm_savings.json").read_text(),
               parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    p = study.plan(True)
    assert [r["rule"] for r in numbers["by_rule"]] == sorted(p["rules"])
    for r in numbers["by_rule"]:
        assert r["runs"] == len(p["graphs"]) * len(p["kinds"]) * p["seeds"]
        assert r["ratio_p10"] <= r["ratio_median"] <= r["ratio_p90"]
        assert r["bound_median"] >= r["ratio_median"]  # the next grid value fails
    assert numbers["sweep"]["failed"] == 0
    assert all(v["verdict"] in ("CERTIFIED", "REFUTED", "UNKNOWN")
               for v in numbers["verdicts"].values())


def test_a_rerun_resumes_without_running_anything(quick, capsys):
    # through the command line, as a user resumes it: optform study comm_savings --resume
    from optform.cli import main as cli

    out, numbers = quick
    assert cli(["study", "comm_savings", "--quick", "--resume", "--out", str(out),
                "--json"]) == 0
    again = json.loads(capsys.readouterr().out)["comm_savings"]
    assert again["sweep"]["ran"] == 0 and again["sweep"]["cases"] == numbers["sweep"]["cases"]
    assert again["by_rule"] == json.loads(json.dumps(numbers["by_rule"]))


def test_tuned_common_periods_meet_the_rule_in_an_independent_run(quick):
    """Re-simulate each tuned common period (a fresh Scenario from the cell's dict and
    seed) and check it against the rule's final error and settling time."""
    out, _ = quick
    p = study.plan(True)
    crit = FinalErrorCriterion()
    rows = list(csv.DictReader((out / "comm_savings_cases.csv").open()))
    checked = 0
    for r in rows:
        if r["type"] != "rule" or not r.get("common_period_parameter"):
            continue
        g, n = next((g, n) for g, n in p["graphs"] if r["cell"].startswith(f"{g}{n}_"))
        base = study.base_scenario(g, n, r["kind"], p["horizon"], p["leg"])
        sc = optform.Scenario.from_dict({**base, "seed": int(r["seed"]),
                                         "communication": {"model": "periodic", "period":
                                                           float(r["common_period_parameter"])}})
        res = optform.simulate(sc, progress=False)
        assert res.stats["surfacings"] == int(r["common_period_surfacings"])
        target = {"final": float(r["final_error"]), "initial": res.stats["initial_error"],
                  "settling": float(r["settling"]) if r["settling"] else None}
        assert crit.meets(crit.measure(res), target)
        assert math.isclose(float(r["common_period_ratio"]),
                            int(r["surfacings"]) / int(r["common_period_surfacings"]))
        checked += 1
    assert checked >= 6
