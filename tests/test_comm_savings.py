"""The comm_savings atlas (quick mode): fronts per (cell, seed), resumable, aggregates
that follow from the stored rows, a stored row against a fresh comparison."""

import json

import numpy as np
import pytest

from optform.analysis import compare_schedules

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
    assert numbers["run"]["stored"] == len(p["cells"]) * p["seeds"]
    for d in numbers["by_cell"]:
        assert d["seeds"] == p["seeds"]
        s = d["saving"]
        if s["n"]:
            assert s["p10"] <= s["median"] <= s["p90"]
    kinds = {d["kind"] for d in numbers["by_class"]}
    assert kinds == {"uniform", "sawtooth", "displaced"}
    assert numbers["estimate"]["rows"] == len(study.cells()) * 50


def test_a_rerun_resumes_without_running_anything(quick, capsys):
    # through the command line, as a user resumes it: optform study comm_savings --resume
    from optform.cli import main as cli

    out, numbers = quick
    assert cli(["study", "comm_savings", "--quick", "--resume", "--out", str(out),
                "--json"]) == 0
    again = json.loads(capsys.readouterr().out)["comm_savings"]
    assert again["run"]["ran"] == 0 and again["run"]["stored"] == numbers["run"]["stored"]
    assert again["by_cell"] == json.loads(json.dumps(numbers["by_cell"]))


def test_a_stored_row_against_a_fresh_comparison(quick):
    """Re-run one (cell, seed) from its definition, in this process, certifying afresh:
    the stored savings are those of the fresh fronts."""
    out, _ = quick
    from optform.sweep import ResultStore

    with ResultStore(out / "comm_savings.sqlite") as st:
        row = next(r for r in st.rows(sweep=study.NAME)
                   if r["stats"]["cell"] == "ring4_displaced" and r["seed"] == 1)
    p = study.plan(True)
    sc = study.cell_scenario("ring", 4, "displaced", 1, p["horizon"], p["leg"])
    assert np.linalg.norm(sc.initial - sc.formation.positions(0.0)) == pytest.approx(
        study.RADIUS)
    cmp = compare_schedules(sc, rules=study.rule_families("ring", 4),
                            baselines=study.FAMILIES, certify_options=study.CERTIFY)
    for fam, stored in row["stats"]["families"].items():
        fresh = cmp.saving(fam)
        for k in ("median", "min", "max", "below_fraction", "oracle_ratio"):
            assert stored[k] == (pytest.approx(fresh[k]) if fresh[k] is not None else None), k
        assert stored["levels"] == {k: (pytest.approx(v) if v is not None else None)
                                    for k, v in fresh["levels"].items()}


def test_the_aggregates_are_medians_of_the_rows(quick):
    out, numbers = quick
    from optform.sweep import ResultStore

    with ResultStore(out / "comm_savings.sqlite") as st:
        rows = st.rows(sweep=study.NAME)
    for d in numbers["by_class"]:
        vals = [r["stats"]["families"][d["rule"]]["median"] for r in rows
                if r["stats"]["kind"] == d["kind"]]
        vals = [v for v in vals if v is not None]
        if vals:
            assert d["saving"]["median"] == pytest.approx(float(np.median(vals)))
        assert d["overlap"] == len(vals)


def test_cells_are_the_documented_atlas():
    full = study.cells()
    assert len(full) == (5 * 3 + 1) * 3
    assert ("figure3", 5, "displaced") in full and ("complete", 50, "sawtooth") in full
    fams = study.rule_families("complete", 50)
    hub = next(f for f in fams if f.rule == "hub")
    assert 0.0 not in hub.grid["epsilon"]  # EXCLUDED: the hub rule without a dead band
    assert all(0.0 in f.grid["epsilon"] for f in study.rule_families("ring", 10))
