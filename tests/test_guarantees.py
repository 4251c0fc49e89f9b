"""docs/guarantees.md is true line by line: every row of its tables names the tests that
probe it, every named test exists, and the claims that no other test probes are probed
here (issue 23, item 7)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import optform
from optform.cli import main
from optform.errors import InvalidParameterError, SizeLimitError

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "guarantees.md"
REF = re.compile(r"`([A-Za-z0-9_/]+\.py)::([A-Za-z0-9_]+)(?:\[([^\]`]+)\])?`")


def _rows():
    """The rows of the page's tables (header and separator rows excluded)."""
    lines = PAGE.read_text().splitlines()
    rows = []
    for k, line in enumerate(lines):
        if not line.startswith("|") or set(line) <= {"|", "-", " "}:
            continue
        if k + 1 < len(lines) and set(lines[k + 1]) <= {"|", "-", " "} and lines[k + 1]:
            continue  # a header row
        rows.append((k + 1, line))
    return rows


def test_every_row_of_the_page_names_a_test():
    rows = _rows()
    assert len(rows) >= 50
    missing = [(k, line[:80]) for k, line in rows if not REF.search(line)]
    assert not missing, missing


def test_every_named_test_exists():
    refs = REF.findall(PAGE.read_text())
    assert len(refs) >= 100
    for file, func, case in refs:
        f = ROOT / "tests" / file
        assert f.is_file(), file
        text = f.read_text()
        assert re.search(rf"^def {func}\(", text, re.M), f"{file}::{func}"
        if case:
            assert case in text, f"{file}::{func}[{case}]"


def test_the_limits_on_the_page_are_the_limits_of_the_code():
    from optform import _limits
    from optform.analysis import _certify, _trigger_lmi
    from optform.sim import _guards

    text = " ".join(PAGE.read_text().split())
    assert f"INPUT_BYTES_LIMIT` = {_limits.INPUT_BYTES_LIMIT // 2**20} MiB" in text
    assert f"NESTING_LIMIT` = {_limits.NESTING_LIMIT}" in text
    assert f"INTEGER_DIGITS_LIMIT` = {_limits.INTEGER_DIGITS_LIMIT}" in text
    assert _limits.VEHICLE_LIMIT == 10**6 and "`VEHICLE_LIMIT` = 10^6" in text
    assert _limits.MEMORY_LIMIT == 4 * 2**30 and "`MEMORY_LIMIT` = 4 GiB" in text
    assert (_limits.TOPOLOGY_BYTES_PER_VEHICLE, _limits.TOPOLOGY_BYTES_PER_ENTRY) == (24, 150)
    assert _guards.CONTINUOUS_WORK_LIMIT == 5e10 and _guards.EIGEN_LIMIT == 50_000
    assert _guards.PLOT_VEHICLE_LIMIT == 50
    assert _certify.MONTE_CARLO_WORK_LIMIT == 1e7 and _certify.MONTE_CARLO_RUN_OVERHEAD == 200
    assert _certify.DENSE_EIGEN_WORK == 2e11 and _trigger_lmi.MAX_DENSE_ROWS == 400
    assert _certify.TIME_SCALE_LIMIT == 1e12 and _trigger_lmi.MIN_REL_TOL == 1e-12
    fuzz = re.search(r"^FUZZ_EXAMPLES = (\d+)$", (ROOT / "tests" / "cli" /
                                                 "test_fuzz_inputs.py").read_text(), re.M)
    n = int(fuzz.group(1))
    assert f"A fuzz of {n} scenario files and {n} topology files" in text
    assert f"a fuzz of {2 * n} hostile files" in text


# ------------------------------------------------------------------ claims probed here
def test_key_errors_name_the_line_and_column(tmp_path):
    """A value refused in a TOML or JSON file is located: the line and column of its
    key (in a table section, a dotted key, an inline table, a JSON object)."""
    from optform.errors import GraphError, ScenarioError
    from optform.graphs import load_topology

    f = tmp_path / "s.toml"
    f.write_text('name = "x"\n[topology]\nname = "ring"\nn = 4\n[formation]\n'
                 'offsets = [0, 1, 2, 3]\n[initial]\nrandom = {low = 5, high = 1}\n')
    with pytest.raises(ScenarioError, match=r"s.toml: line 8, column 1: initial.random has "):
        optform.load_scenario(f)
    f.write_text(f.read_text().replace("n = 4", "n = 3.5"))
    with pytest.raises(ScenarioError, match=r"s.toml: line 4, column 1: topology.n=3.5"):
        optform.load_scenario(f)
    f.write_text('name = "x"\ntopology.name = "ring"\ntopology.n = -2\n'
                 'formation = {offsets = [0, 1], law = 7}\n')
    with pytest.raises(ScenarioError, match=r"s.toml: line 3, column 1: topology.n=-2"):
        optform.load_scenario(f)
    f.write_text('name = "x"\ntopology = {name = "ring", n = 4}\n'
                 'formation = {offsets = [0, 1, 2, 3], law = 7}\n')
    with pytest.raises(ScenarioError, match=r"s.toml: line 3, column 38: formation.law=7"):
        optform.load_scenario(f)
    j = tmp_path / "g.json"
    j.write_text('{"n": 3,\n  "edges": [[0, 1]],\n  "directed": "no"}')
    with pytest.raises(ScenarioError, match=r"g.json: line 3, column 3: directed='no'"):
        load_topology(j)
    j.write_text('{"n": 3,\n  "edges": [[0, 1], [1, 5]]}')
    with pytest.raises(GraphError, match=r"g.json: line 2, column 3: edges\[1\]=\(1, 5\)"):
        load_topology(j)


@pytest.mark.parametrize("argv, fragment", [
    (["margins", "ring", "--offsets", "0,1,2,3"], "--offsets=0,1,2,3 is given without "
                                                  "--periods"),
    (["margins", "--sweep-n", "4", "--check"], "--check does not apply to --sweep-n"),
    (["margins", "--sweep-n", "4", "--law", "weighted"], "--law does not apply to --sweep-n"),
    (["certify", "--schedule", "periodic", "--tau-max", "0.1", "--sigma", "0.5"],
     "--sigma applies to a rule's certificate"),
    (["certify", "--schedule", "periodic", "--max-tau", "--tau-max", "0.1"],
     "--tau-max does not apply to --max-tau"),
    (["certify", "--executor", "serial", "--workers", "3"], "workers=3 is invalid for the "
                                                          "serial executor"),
])
def test_options_a_computation_would_ignore_are_refused(argv, fragment, tmp_path,
                                                        monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--no-plot"] if argv[0] == "margins" else argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1, err


def test_margins_eigen_limit_and_closed_forms(monkeypatch):
    """Above EIGEN_LIMIT the sparse eigen-solve is refused (naming the override) unless
    the graph has a closed-form spectrum, which is exact at any N: a ring of 10^5 with
    pinning ones has lambda_max = 2 - 2 cos(pi) + 1 = 5 and tau* = 2 / (K 5)."""
    from optform.analysis import margins
    from optform.graphs import random_geometric, ring
    from optform.sim import _guards

    m = margins(ring(10**5), gain=0.5, pinning=np.ones(10**5))  # above EIGEN_LIMIT
    assert m.lambda_max == pytest.approx(5.0, rel=1e-12)
    assert m.max_sampling_period == pytest.approx(0.8, rel=1e-12)
    monkeypatch.setattr(_guards, "EIGEN_LIMIT", 50)
    g = random_geometric(60, rng=0)
    with pytest.raises(SizeLimitError, match="EIGEN_LIMIT") as info:
        margins(g, method="sparse")
    assert "allow_large=True" in str(info.value)
    assert margins(g, method="sparse", allow_large=True).lambda_max > 0


def test_certify_dense_limits():
    """``certify_schedule`` refuses its dense eigen-solve above DENSE_EIGEN_WORK (before
    allocating), and the LMIs above MAX_DENSE_ROWS answer 'not attempted' at once,
    without building the dense matrices (a ring of 20,000 would need 3.2 GB per copy)."""
    import time

    from optform.analysis import asynchronous_lmi, certify_schedule, max_tau_lmi
    from optform.comm import LoopData
    from optform.graphs import ring

    with pytest.raises(SizeLimitError, match="DENSE_EIGEN_WORK|MEMORY_LIMIT"):
        certify_schedule(ring(20_000), 0.1, kind="periodic", trials=0)
    loop = LoopData([ring(20_000).laplacian(sparse=True)], 1.0)
    t0 = time.perf_counter()
    cert = asynchronous_lmi(loop, 0.1)
    assert not cert.verified and "above the LMI size limit" in cert.status
    assert not max_tau_lmi(loop).certificate.verified
    assert time.perf_counter() - t0 < 2.0


def test_exit_1_for_a_margins_disagreement_and_a_failed_study(tmp_path, monkeypatch, capsys):
    from optform.analysis import _check
    from optform.cli import _study  # the study command's lookup of the studies

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(_check.MarginCheck, "agrees", property(lambda self: False))
    assert main(["margins", "ring", "--n", "4", "--check", "--no-plot"]) == 1
    assert "SIMULATION DISAGREES" in capsys.readouterr().err

    def run_study(name, out, quick=False, **options):
        if name == "bad":
            raise InvalidParameterError("bad study")
        return {"ok": True}

    monkeypatch.setattr(_study, "study_names", lambda: ["bad", "good"])
    monkeypatch.setattr(_study, "run_study", run_study)
    assert main(["study", "all", "--out", str(tmp_path / "s")]) == 1
    assert "study bad FAILED" in capsys.readouterr().err
