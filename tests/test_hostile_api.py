"""The Python-API reproducers of issue 23 (hostile input, round three): each raises an
``optform.errors`` type naming the argument (or gives the correct result, checked
against its closed form), within a time bound; and the strict-API probes of item 4:
every bool a bool, every enum a known name, every count positive, every tolerance
finite and positive, networkx graphs and sparse matrices wherever a topology is."""

from __future__ import annotations

import json
import os
import signal
import struct
import time
import zipfile
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

import optform
from optform.analysis import (
    certify_schedule,
    certify_trigger,
    margins,
    max_certified_tau,
    max_stable_gain,
    periods_stability,
)
from optform.comm import CommonPeriod, Continuous, IndividualPeriods, trigger_rule
from optform.errors import (
    InvalidParameterError,
    NonFiniteError,
    OptformError,
    ResultFileError,
    SizeLimitError,
    UnknownNameError,
)
from optform.graphs import Topology, named, path, ring

TIME_BOUND = 5.0


class _Timeout(Exception):
    pass


def _bounded(call):
    """``call()`` under an alarm of TIME_BOUND seconds (a hang fails, it does not hang)."""
    def alarm(signum, frame):
        raise _Timeout(f"more than {TIME_BOUND} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, TIME_BOUND)
    t0 = time.perf_counter()
    try:
        return call()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        assert time.perf_counter() - t0 < TIME_BOUND


def _scenario(**kw):
    base = dict(topology=path(3), formation=[0, 1, 2], initial=[2, 0, 1], horizon=2.0,
                samples=11)
    base.update(kw)
    return optform.Scenario(**base)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A saved Result (JSON and .npz) to corrupt."""
    d = tmp_path_factory.mktemp("saved")
    res = optform.simulate(_scenario(communication=CommonPeriod(0.2)), progress=False)
    return res.save(d / "run")


def _copy(saved, d: Path) -> Path:
    js = d / "run.json"
    js.write_bytes(saved.read_bytes())
    (d / "run.npz").write_bytes(saved.with_suffix(".npz").read_bytes())
    return js


def _declare_huge(saved, d: Path, consistent: bool) -> Path:
    """A copy whose array ``t`` is replaced by a ``.npy`` header declaring (1e5, 1e5, 1)
    float64 (80 GB) and a few bytes of data; the manifest says so too if ``consistent``."""
    js = _copy(saved, d)
    head = json.loads(js.read_text())
    shape = [100_000, 100_000, 1]
    header = f"{{'descr': '<f8', 'fortran_order': False, 'shape': {tuple(shape)!r}, }}"
    header += " " * ((64 - (10 + len(header) + 1) % 64) % 64) + "\n"
    fake = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + bytes(64)
    npz = d / "run.npz"
    with zipfile.ZipFile(saved.with_suffix(".npz")) as src:
        items = {n: src.read(n) for n in src.namelist()}
    items["t.npy"] = fake
    with zipfile.ZipFile(npz, "w") as dst:
        for n, b in items.items():
            dst.writestr(n, b)
    if consistent:
        head["arrays"]["t"]["shape"] = shape
        js.write_text(json.dumps(head))
    return js


# ------------------------------------------------------------------ the reproducers
def test_certify_of_one_unpinned_vehicle_is_a_clear_error():
    with pytest.raises(InvalidParameterError, match="n=1 vehicle and pinning=0"):
        _bounded(lambda: certify_trigger(named("path", 1), trials=2, lmi=False))


def test_certify_of_one_pinned_vehicle_is_answered():
    # one pinned vehicle: e' = -K a0 e; DFJ's proof holds (its conditions are those of a
    # single node), the schedule certificate follows tau < 2 / (K a0) = 2 s
    cert = certify_trigger(named("path", 1), pinning=1.0, trials=2, lmi=False, search=False)
    assert cert.verdict == "CERTIFIED"
    assert certify_schedule(named("path", 1), 1.9, kind="periodic", trials=1,
                            search=False).verdict == "CERTIFIED"


def test_certify_with_a_gain_float64_cannot_resolve_is_a_clear_error():
    with pytest.raises(InvalidParameterError, match=r"gain=1e\+308 .* K g horizon = inf"):
        _bounded(lambda: certify_trigger(named("ring", 4), gain=1e308, trials=2, lmi=False))


@pytest.mark.parametrize("model", [Continuous(), CommonPeriod(0.1), IndividualPeriods([0.1])])
def test_one_unpinned_vehicle_stays_where_it_is(model):
    # M = 0: u = x_f' = 0, the vehicle does not move (it was a ZeroDivisionError)
    res = _bounded(lambda: optform.simulate(_scenario(
        topology=named("path", 1), formation=[0.0], initial=[1.0], pinning=0.0,
        communication=model), progress=False))
    assert np.all(res.positions == 1.0) and res.stats["margin_check"].startswith("ok")


def test_one_pinned_vehicle_follows_its_closed_form():
    # e_{k+1} = (1 - tau K a0) e_k exactly ([P] eq 26 for N = 1): 0.9^20 after 2 s
    res = optform.simulate(_scenario(topology=named("path", 1), formation=[0.0],
                                     initial=[1.0], pinning=1.0,
                                     communication=CommonPeriod(0.1)), progress=False)
    assert res.positions[-1, 0, 0] == pytest.approx(0.9 ** 20, rel=1e-12)


def test_a_rule_on_one_unpinned_vehicle_is_refused():
    with pytest.raises(InvalidParameterError, match="one unpinned vehicle"):
        _scenario(topology=named("path", 1), formation=[0.0], initial=[1.0], pinning=0.0,
                  communication=trigger_rule("dfj"))


def test_assignment_options_are_checked_when_the_scenario_is_built():
    with pytest.raises(InvalidParameterError, match="colour is not a parameter of "
                       "optform.assignment.assign"):
        _scenario(assignment={"colour": "red"})
    with pytest.raises(InvalidParameterError, match="method=5"):
        _scenario(assignment={"method": 5})


def test_a_billion_vehicles_is_refused_before_allocation():
    with pytest.raises(SizeLimitError, match="VEHICLE_LIMIT") as info:
        _bounded(lambda: Topology.from_edges(10**9, [(0, 1)]))
    assert info.value.estimate == 1e9 and "allow_large=True" in str(info.value)


@pytest.mark.parametrize("call", [lambda: named("ring", 10**12),
                                  lambda: named("random_geometric", 10**7, rng=0),
                                  lambda: named("complete", 10**5),
                                  lambda: named("grid", 10**4)])
def test_generators_estimate_before_they_allocate(call):
    with pytest.raises(SizeLimitError):
        _bounded(call)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_saving_where_nothing_can_be_written_is_an_optform_error():
    res = optform.simulate(_scenario(), progress=False)
    with pytest.raises(ResultFileError, match="/proc/x.json: cannot be written"):
        res.save("/proc/x")


def test_result_load_of_json_nested_100000_deep(tmp_path):
    f = tmp_path / "deep.json"
    f.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ResultFileError, match="line 1, column 65: .*NESTING_LIMIT"):
        _bounded(lambda: optform.Result.load(f))


@pytest.mark.parametrize("consistent, exc, match", [
    (True, SizeLimitError, r"estimated memory 74.5 GiB exceeds MEMORY_LIMIT"),
    (False, ResultFileError, r"array 't' is <f8 of shape \[100000, 100000, 1\] but run.json "
                             r"says"),
])
def test_result_load_of_arrays_declared_huge(saved, tmp_path, consistent, exc, match):
    js = _declare_huge(saved, tmp_path, consistent)
    with pytest.raises(exc, match=match):
        _bounded(lambda: optform.Result.load(js))


def test_result_load_refuses_a_zip_whose_sizes_lie(saved, tmp_path):
    # consistent headers, but the zip records fewer bytes than the header declares
    js = _declare_huge(saved, tmp_path, consistent=True)
    with pytest.raises(ResultFileError, match="the zip records .* bytes but its header"):
        _bounded(lambda: optform.Result.load(js, allow_large=True))


@pytest.mark.parametrize("target", ["/dev/zero", "fifo", "folder"])
def test_result_load_reads_only_regular_files(tmp_path, target):
    f = tmp_path / "run.json"
    if target == "fifo":
        os.mkfifo(f)
    elif target == "folder":
        f.mkdir()
    else:
        if not Path(target).exists():
            pytest.skip("needs /dev/zero")
        f.symlink_to(target)
    with pytest.raises(ResultFileError, match=r"run.json: is a (character device|FIFO|folder)"):
        _bounded(lambda: optform.Result.load(f))


def test_result_load_reads_only_a_regular_npz(saved, tmp_path):
    js = _copy(saved, tmp_path)
    (tmp_path / "run.npz").unlink()
    os.mkfifo(tmp_path / "run.npz")
    with pytest.raises(ResultFileError, match=r"run.npz: is a FIFO"):
        _bounded(lambda: optform.Result.load(js))


def test_result_load_refuses_a_json_above_the_limit(saved, tmp_path, monkeypatch):
    import optform._limits as limits

    js = _copy(saved, tmp_path)
    monkeypatch.setattr(limits, "INPUT_BYTES_LIMIT", 100)
    with pytest.raises(SizeLimitError, match="INPUT_BYTES_LIMIT"):
        optform.Result.load(js)
    assert optform.Result.load(js, allow_large=True).n == 3


@pytest.mark.parametrize("rel_tol", [0, 0.0, float("nan"), -1e-3, 1.0, 1e-300, "0.1", True])
def test_max_certified_tau_tolerance_is_finite_positive(rel_tol):
    with pytest.raises(InvalidParameterError, match="rel_tol="):
        _bounded(lambda: max_certified_tau(ring(4), kind="periodic", rel_tol=rel_tol))


def test_simulate_keywords_are_checked():
    sc = _scenario()
    with pytest.raises(UnknownNameError, match="engine='bogus' is not known"):
        optform.simulate(sc, engine="bogus")
    with pytest.raises(InvalidParameterError, match="progress='no'"):
        optform.simulate(sc, progress="no")


def test_sweep_run_refuses_zero_workers_before_creating_the_database(tmp_path):
    db = tmp_path / "w.sqlite"
    design = optform.sweep.Design(base={"topology": {"name": "ring", "n": 4},
                                        "formation": {"offsets": [0, 1, 2, 3]},
                                        "initial": {"positions": [3, 1, 0, 2]}},
                                  parameters={"gain": [0.5]})
    for workers, executor in ((0, "processes"), (7, "serial")):
        with pytest.raises(InvalidParameterError, match=f"workers={workers}"):
            optform.sweep.run(design, db, executor=executor, workers=workers)
    assert not db.exists()


def test_empty_individual_periods_are_refused():
    with pytest.raises(InvalidParameterError, match=r"periods=\(\) is invalid"):
        IndividualPeriods([])


def test_a_nan_graph_in_assign_is_refused():
    from optform.assignment import assign

    g = np.ones((3, 3)) - np.eye(3)
    g[0, 1] = np.nan
    with pytest.raises(NonFiniteError, match=r"graph\[0, 1\] = nan"):
        assign(np.zeros((3, 2)), np.ones((3, 2)), graph=g)
    with pytest.raises(OptformError, match="graph"):
        assign(np.zeros((3, 2)), np.ones((3, 2)), graph="ring")


# ------------------------------------------------------------------ item 25.6: graphs
GRAPHS = {"networkx": lambda: nx.path_graph(4),
          "scipy.sparse": lambda: sp.csr_array(path(4).adjacency),
          "dense": lambda: path(4).adjacency}
#: every public entry point that takes a topology, with a check of what it returns
ENTRY_POINTS = {
    "Scenario": lambda g: optform.Scenario(topology=g, formation=[0, 1, 2, 3],
                                           initial=[3, 1, 0, 2]).topology.laplacian(),
    "margins": lambda g: margins(g).max_sampling_period,
    "periods_stability": lambda g: periods_stability(g, [0.3] * 4).spectral_radius,
    "max_stable_gain": lambda g: max_stable_gain(g, [0.3] * 4)[0],
    "certify_trigger": lambda g: certify_trigger(g, trials=1, lmi=False,
                                                 search=False).verdict,
    "certify_schedule": lambda g: certify_schedule(g, 0.3, kind="periodic", trials=1,
                                                   search=False).verdict,
    "max_certified_tau": lambda g: float(max_certified_tau(g, kind="periodic",
                                                           rate=False).tau_max[0]),
    "assign(graph=)": lambda g: optform.assignment.assign(
        np.arange(4.0), np.arange(4.0)[::-1], graph=g, method="distributed").slot_of.tolist(),
}


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
def test_networkx_and_sparse_graphs_are_accepted_wherever_a_topology_is(entry):
    """``Scenario(topology=nx.path_graph(4))`` was refused though ``margins`` took it:
    every entry point gives for a networkx graph, a sparse and a dense adjacency what it
    gives for the optform Topology of the same graph."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        want = ENTRY_POINTS[entry](path(4))
        for make in GRAPHS.values():
            got = ENTRY_POINTS[entry](make())
            assert np.array_equal(np.asarray(got), np.asarray(want)), (entry, got, want)


# ------------------------------------------------------------------ item 4: strict API
def _design():
    """A valid sweep design (so that a refusal is about the argument under test)."""
    return optform.sweep.Design(base={"topology": {"name": "ring", "n": 4},
                                      "formation": {"offsets": [0, 1, 2, 3]},
                                      "initial": {"positions": [3, 1, 0, 2]}},
                                parameters={"gain": [0.5]})


def _loop():
    from optform.comm import LoopData

    return LoopData([ring(4).laplacian() + np.eye(4)], 1.0)


#: (call taking the value of one boolean keyword, the keyword) for the user-facing
#: functions and classes with a bool parameter (``linear_sum_assignment(maximize=)`` is
#: tested with the assignment)
BOOLS = {
    "simulate(progress)": lambda v: optform.simulate(_scenario(), progress=v),
    "simulate(allow_large)": lambda v: optform.simulate(_scenario(), allow_large=v),
    "Result.load(verify)": lambda v: optform.Result.load("nowhere.json", verify=v),
    "Result.load(allow_large)": lambda v: optform.Result.load("nowhere.json", allow_large=v),
    "load_result(verify)": lambda v: optform.load_result("nowhere.json", verify=v),
    "Topology.from_edges(directed)": lambda v: Topology.from_edges(2, [(0, 1)], directed=v),
    "Topology.from_edges(allow_large)": lambda v: Topology.from_edges(2, [(0, 1)],
                                                                      allow_large=v),
    "Topology.from_adjacency(directed)": lambda v: Topology.from_adjacency(
        np.zeros((2, 2)), directed=v),
    "named(allow_large)": lambda v: named("ring", 4, allow_large=v),
    "random_geometric(connected)": lambda v: named("random_geometric", 5, connected=v),
    "CommonPeriod(extrapolate)": lambda v: CommonPeriod(0.1, extrapolate=v),
    "IndividualPeriods(extrapolate)": lambda v: IndividualPeriods([0.1], extrapolate=v),
    "trigger_rule(extrapolate)": lambda v: trigger_rule("dfj", extrapolate=v),
    "margins(check)": lambda v: margins(ring(4), check=v),
    "margins(allow_large)": lambda v: margins(ring(4), allow_large=v),
    "certify_trigger(search)": lambda v: certify_trigger(ring(4), search=v, trials=0,
                                                         lmi=False),
    "certify_trigger(lmi)": lambda v: certify_trigger(ring(4), lmi=v, trials=0),
    "certify_trigger(progress)": lambda v: certify_trigger(ring(4), progress=v, trials=0,
                                                           lmi=False),
    "certify_trigger(allow_large)": lambda v: certify_trigger(ring(4), allow_large=v,
                                                              trials=0, lmi=False),
    "certify_schedule(allow_large)": lambda v: certify_schedule(ring(4), 0.1, trials=0,
                                                                allow_large=v),
    "max_certified_tau(rate)": lambda v: max_certified_tau(ring(4), rate=v),
    "asynchronous_lmi(rate)": lambda v: optform.analysis.asynchronous_lmi(_loop(), 0.1,
                                                                         rate=v),
    "synchronous_lmi(rate)": lambda v: optform.analysis.synchronous_lmi(_loop(), 0.1, rate=v),
    "max_tau_lmi(rate)": lambda v: optform.analysis.max_tau_lmi(_loop(), rate=v),
    "sweep.run(retry_failed)": lambda v: optform.sweep.run(_design(), "x.sqlite", retry_failed=v),
    "executor_from_name(isolate)": lambda v: optform.sweep.executor_from_name(
        "serial", isolate=v),
    "Serial(isolate)": lambda v: optform.sweep.Serial(isolate=v),
    "sweep.run(progress)": lambda v: optform.sweep.run(_design(), "x.sqlite", progress=v),
    "sweep.run(isolate)": lambda v: optform.sweep.run(_design(), "x.sqlite", isolate=v),
    "Design(save_results)": lambda v: optform.sweep.Design(
        base=_design().base, parameters={"gain": [0.5]}, save_results=v),
    "Parameter(log)": lambda v: optform.sweep.Parameter("gain", low=0.1, high=1.0, num=3,
                                                        log=v),
    "Parameter(integer)": lambda v: optform.sweep.Parameter("samples", low=2, high=9, num=3,
                                                            integer=v),
    "ResultStore.records(scenario)": lambda v: _store().records(scenario=v),
    "Topology.laplacian(sparse)": lambda v: ring(4).laplacian(sparse=v),
    "as_laplacian(sparse)": lambda v: optform.graphs.as_laplacian(ring(4), sparse=v),
    "ClosedLoop.matrix(sparse)": lambda v: optform.analysis.closed_loop(ring(4)).matrix(
        sparse=v),
    "knowledge_times(exact)": lambda v: optform.comm.knowledge_times(1.0, [0.3, 0.4],
                                                                     exact=v),
    "Clamp(at_path_breaks)": lambda v: optform.comm.Clamp(at_path_breaks=v),
    "register_model(replace)": lambda v: optform.comm.register_model(
        "periodic", CommonPeriod, replace=v),
    "EventTable.counts(include_deployment)": lambda v: optform.EventTable.empty(1).counts(
        2, include_deployment=v),
    "compare_schedules(certify)": lambda v: optform.analysis.compare_schedules(
        _scenario(), certify=v),
    "compare_schedules(keep_results)": lambda v: optform.analysis.compare_schedules(
        _scenario(), keep_results=v),
    "compare_schedules(progress)": lambda v: optform.analysis.compare_schedules(
        _scenario(), progress=v),
    "LMICertificate.to_dict(matrices)": lambda v: optform.analysis.synchronous_lmi(
        _loop(), 0.1, rate=False).to_dict(matrices=v),
}


def _store():
    from optform.sweep import ResultStore

    return ResultStore(Path("store.sqlite"))


#: where None is a documented value of the keyword (the default, or "infer it")
NONE_MEANS_DEFAULT = ("simulate(progress)", "Topology.from_adjacency(directed)",
                      "executor_from_name(isolate)", "sweep.run(isolate)")


def _keyword(case: str) -> str:
    return case[case.index("(") + 1:-1] if "(" in case else ""


@pytest.mark.parametrize("case", list(BOOLS))
@pytest.mark.parametrize("value", ["no", "False", 0, 1, None])
def test_every_bool_is_a_bool(case, value, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if value is None and case in NONE_MEANS_DEFAULT:
        pytest.skip("None is documented here")
    with pytest.raises(OptformError, match=f"{_keyword(case)}=") as info:
        BOOLS[case](value)
    assert isinstance(info.value, ValueError | TypeError)
    assert not (tmp_path / "x.sqlite").exists()  # refused before anything is written


ENUMS = {
    "simulate(engine)": lambda: optform.simulate(_scenario(), engine="fast"),
    "Scenario(engine)": lambda: _scenario(engine="fast"),
    "Scenario(law)": lambda: _scenario(law="magic"),
    "named": lambda: named("hexagon", 4),
    "trigger_rule": lambda: trigger_rule("magic"),
    "margins(method)": lambda: margins(ring(4), method="fast"),
    "margins(law)": lambda: margins(ring(4), law="magic"),
    "certify_trigger(rule)": lambda: certify_trigger(ring(4), rule="magic"),
    "certify_trigger(executor)": lambda: certify_trigger(ring(4), executor="threads"),
    "certify_schedule(kind)": lambda: certify_schedule(ring(4), 0.1, kind="sometimes"),
    "max_certified_tau(kind)": lambda: max_certified_tau(ring(4), kind="sometimes"),
    "max_certified_tau(sampling)": lambda: max_certified_tau(ring(4), sampling="never"),
    "sweep.run(executor)": lambda: optform.sweep.run(_design(), "x.sqlite", executor="threads"),
    "assign(cost)": lambda: optform.assignment.assign(np.zeros(2), np.ones(2), cost="manhattan"),
    "assign(objective)": lambda: optform.assignment.assign(np.zeros(2), np.ones(2),
                                                           objective="mean"),
}


@pytest.mark.parametrize("case", list(ENUMS))
def test_every_enum_is_a_known_name(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OptformError, match="is not known|expected one of"):
        ENUMS[case]()


COUNTS = {
    "Scenario(samples)": lambda v: _scenario(samples=v),
    "certify_trigger(trials)": lambda v: certify_trigger(ring(4), trials=v, lmi=False),
    "certify_trigger(workers)": lambda v: certify_trigger(ring(4), workers=v, trials=0,
                                                          lmi=False),
    "sweep.run(workers)": lambda v: optform.sweep.run(_design(), "x.sqlite", executor="processes",
                                                      workers=v),
    "sweep.run(batch)": lambda v: optform.sweep.run(_design(), "x.sqlite", batch=v),
    "sweep.run(max_cases)": lambda v: optform.sweep.run(_design(), "x.sqlite", max_cases=v),
    "random_geometric(max_tries)": lambda v: named("random_geometric", 5, max_tries=v),
    "k_nearest(k)": lambda v: named("k_nearest", 5, k=v),
    "ring(n)": lambda v: ring(v),
}


@pytest.mark.parametrize("case", list(COUNTS))
@pytest.mark.parametrize("value", [-1, 2.5, "3", True])
def test_every_count_is_a_positive_integer(case, value, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OptformError, match=f"{_keyword(case)}="):
        COUNTS[case](value)


TOLERANCES = {
    "max_certified_tau(rel_tol)": lambda v: max_certified_tau(ring(4), rel_tol=v),
    "max_tau_lmi(rel_tol)": lambda v: optform.analysis.max_tau_lmi(_loop(), rel_tol=v),
    "assign(eps)": lambda v: optform.assignment.assign(np.zeros(3), np.ones(3), eps=v,
                                                       method="auction"),
    "Scenario(gain)": lambda v: _scenario(gain=v),
    "Scenario(horizon)": lambda v: _scenario(horizon=v),
    "CommonPeriod(period)": lambda v: CommonPeriod(v),
    "certify_trigger(horizon)": lambda v: certify_trigger(ring(4), horizon=v, lmi=False),
    "certify_trigger(search_time)": lambda v: certify_trigger(ring(4), search_time=v,
                                                              lmi=False),
}


@pytest.mark.parametrize("case", list(TOLERANCES))
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf"), "0.1"])
def test_every_tolerance_is_finite_and_positive(case, value):
    with pytest.raises(OptformError, match=f"{_keyword(case)}="):
        TOLERANCES[case](value)


# ------------------------------------------------------------------ item 4: every key known
def _good():
    return {"name": "k", "horizon": 1.0, "samples": 5,
            "topology": {"name": "ring", "n": 4},
            "formation": {"offsets": [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]],
                          "path": {"kind": "circle", "radius": 1.0}},
            "initial": {"random": {"low": 0.0, "high": 1.0}},
            "communication": {"model": "periodic", "period": 0.2},
            "assignment": {"method": "auto"},
            "vehicles": {"s_max": 1.5, "controller": {"kind": "kanayama"}}}


#: every table of a scenario (each layout of the tables that have several), by path
TABLES = {
    "": lambda d: d,
    "topology(name)": lambda d: d["topology"],
    "topology(edges)": lambda d: d.__setitem__("topology", {"n": 4, "edges": [[0, 1], [1, 2],
                                                                             [2, 3]]})
    or d["topology"],
    "topology(adjacency)": lambda d: d.__setitem__("topology", {"adjacency": ring(4).adjacency
                                                                .tolist()}) or d["topology"],
    "formation": lambda d: d["formation"],
    "formation.path": lambda d: d["formation"]["path"],
    "initial": lambda d: d["initial"],
    "initial.random": lambda d: d["initial"]["random"],
    "communication(periodic)": lambda d: d["communication"],
    "communication(individual)": lambda d: d.__setitem__(
        "communication", {"model": "individual", "periods": [0.1] * 4}) or d["communication"],
    "communication(continuous)": lambda d: d.__setitem__(
        "communication", {"model": "continuous"}) or d["communication"],
    "communication(self_triggered)": lambda d: d.__setitem__(
        "communication", {"model": "self_triggered", "rule": "dfj"}) or d["communication"],
    "assignment": lambda d: d["assignment"],
    "vehicles": lambda d: d["vehicles"],
    "vehicles.controller": lambda d: d["vehicles"]["controller"],
}


def test_the_good_scenario_is_good():
    optform.Scenario.from_dict(_good())


@pytest.mark.parametrize("table", list(TABLES))
def test_every_table_refuses_an_unknown_key(table):
    """An unknown key in any table of a scenario is refused, naming the key (issue 23:
    ``[initial] colour = "red"`` was accepted and ignored)."""
    doc = _good()
    TABLES[table](doc)["colour"] = "red"
    with pytest.raises(OptformError, match="colour"):
        optform.Scenario.from_dict(doc)


def test_a_sweep_database_that_is_a_fifo_or_a_device_is_refused_without_blocking(tmp_path):
    from optform.sweep import ResultStore
    from optform.sweep._errors import SweepDatabaseError

    fifo = tmp_path / "r.sqlite"
    os.mkfifo(fifo)
    with pytest.raises(SweepDatabaseError, match=r"db=.*r.sqlite' is a FIFO"):
        _bounded(lambda: ResultStore(fifo))
    if Path("/dev/zero").exists():
        link = tmp_path / "z.sqlite"
        link.symlink_to("/dev/zero")
        with pytest.raises(SweepDatabaseError, match="is a character device"):
            _bounded(lambda: ResultStore(link))


@pytest.mark.parametrize("where", ["sweep", "parameters.gain", "top", "parameters"])
def test_every_design_table_refuses_an_unknown_key(where):
    base = _design().base
    spec = {"sweep": {"name": "d"}, "base": base,
            "parameters": {"gain": {"low": 0.1, "high": 1.0, "num": 2}}}
    if where == "sweep":
        spec["sweep"]["colour"] = 1
    elif where == "parameters.gain":
        spec["parameters"]["gain"]["colour"] = 1
    elif where == "parameters":
        spec["parameters"]["colour"] = [1.0]
    else:
        spec["colour"] = 1
    with pytest.raises(OptformError, match="colour"):
        optform.sweep.Design.from_dict(spec)
