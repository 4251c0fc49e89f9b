"""Designs: expansion into cases, stable keys, sampling plans, bad input."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import textwrap

import numpy as np
import pytest
from _sweep_helpers import base_scenario
from hypothesis import given, settings
from hypothesis import strategies as st

import optform
import optform.sweep
from optform.errors import InvalidParameterError, ScenarioError
from optform.sweep import Design, Parameter, case_key, load_design, set_path


def test_grid_is_the_cartesian_product_times_seeds():
    periods, gains, seeds = [0.1, 0.2, 0.4], [0.5, 1.0], [3, 7]
    d = Design(base=base_scenario(),
               parameters={"communication.period": periods, "gain": gains}, seeds=seeds)
    cases = d.cases()
    assert len(cases) == len(periods) * len(gains) * len(seeds)
    got = {(c.params["communication.period"], c.params["gain"], c.seed) for c in cases}
    assert got == set(itertools.product(periods, gains, seeds))
    for c in cases:  # the value really lands in the scenario the engine reads
        sc = optform.Scenario.from_dict(c.scenario)
        assert sc.gain == c.params["gain"]
        assert sc.communication.period == c.params["communication.period"]
        assert sc.seed == c.seed


def test_case_key_is_sha256_of_canonical_json():
    spec = base_scenario()
    spec["seed"] = 5
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"))
    assert case_key(spec, 5) == hashlib.sha256(text.encode()).hexdigest()[:20]
    # insertion order does not matter; the seed and every value do
    shuffled = dict(reversed(list(spec.items())))
    assert case_key(shuffled, 5) == case_key(spec, 5)
    assert case_key(spec, 6) != case_key(spec, 5)
    assert case_key(base_scenario(period=0.31), 5) != case_key(spec, 5)


def test_keys_are_stable_across_designs_and_unique():
    a = Design(base=base_scenario(), parameters={"gain": [0.5, 1.0, 2.0]}, seeds=4)
    b = Design(base=base_scenario(), parameters={"gain": [2.0, 0.5]}, seeds=[1, 3],
               name="other")
    ka = {(c.params["gain"], c.seed): c.key for c in a.cases()}
    for c in b.cases():
        assert ka[(c.params["gain"], c.seed)] == c.key
    assert len(set(ka.values())) == len(ka)


def test_duplicate_points_run_once():
    d = Design(base=base_scenario(), parameters={"gain": [0.5, 0.5, 1.0]}, seeds=2)
    assert len(d.cases()) == 4


def test_range_grid_linear_and_log():
    d = Design(base=base_scenario(), parameters={
        "gain": {"low": 0.2, "high": 1.0, "num": 5},
        "communication.period": {"low": 0.01, "high": 1.0, "num": 3, "log": True}})
    g, p = d.parameters
    np.testing.assert_allclose(g.grid(), np.linspace(0.2, 1.0, 5))
    np.testing.assert_allclose(p.grid(), [0.01, 0.1, 1.0])
    assert len(d.cases()) == 15


def test_integer_range():
    p = Parameter("topology.n", low=3, high=6, num=4, integer=True)
    assert p.grid() == (3, 4, 5, 6)
    assert all(isinstance(v, int) for v in p.grid())
    vals = {p.from_unit(u) for u in np.linspace(0, 0.999, 200)}
    assert vals == {3, 4, 5, 6}


def test_latin_hypercube_has_one_point_per_stratum():
    m = 12
    d = Design(base=base_scenario(), method="lhs", samples=m, rng=3, parameters={
        "gain": {"low": 0.2, "high": 1.4}, "communication.period": {"low": 0.1, "high": 0.5}})
    pts = d.points()
    assert len(pts) == m
    for path, lo, hi in (("gain", 0.2, 1.4), ("communication.period", 0.1, 0.5)):
        strata = sorted(math.floor((p[path] - lo) / (hi - lo) * m) for p in pts)
        assert strata == list(range(m))  # each of the m strata exactly once
    # repeatable with the same rng, different with another
    again = Design(base=base_scenario(), method="lhs", samples=m, rng=3,
                   parameters={"gain": {"low": 0.2, "high": 1.4},
                               "communication.period": {"low": 0.1, "high": 0.5}})
    assert [c.key for c in again.cases()] == [c.key for c in d.cases()]


@settings(max_examples=25, deadline=None)
@given(lo=st.floats(0.01, 1.0), width=st.floats(0.0, 2.0), seed=st.integers(0, 10_000),
       log=st.booleans())
def test_random_draws_stay_in_range(lo, width, seed, log):
    hi = lo + width
    d = Design(base=base_scenario(), method="random", samples=20, rng=seed,
               parameters={"gain": {"low": lo, "high": hi, "log": log}})
    vals = [p["gain"] for p in d.points()]
    assert all(lo - 1e-12 <= v <= hi + 1e-12 for v in vals)


def test_random_categories_cover_the_list():
    d = Design(base=base_scenario(), method="random", samples=200, rng=0,
               parameters={"topology.name": ["ring", "path", "star"]})
    assert {p["topology.name"] for p in d.points()} == {"ring", "path", "star"}


def test_list_index_paths_and_missing_tables():
    spec = {"a": {"b": [1, 2, 3]}}
    set_path(spec, "a.b.1", 9)
    set_path(spec, "x.y", 4)
    assert spec == {"a": {"b": [1, 9, 3]}, "x": {"y": 4}}
    d = Design(base=base_scenario(initial={"positions": [0.0, 1.0, 2.0, 3.0]}),
               parameters={"initial.positions.2": [5.0, 6.0]})
    assert [c.scenario["initial"]["positions"] for c in d.cases()] == [
        [0.0, 1.0, 5.0, 3.0], [0.0, 1.0, 6.0, 3.0]]


def test_toml_design_nested_and_quoted_keys_agree(tmp_path):
    body = textwrap.dedent("""
        [base]
        horizon = 5.0
        [base.topology]
        name = "ring"
        n = 4
        [base.formation]
        offsets = [0, 1, 2, 3]
        [base.initial.random]
        low = 0.0
        high = 10.0
        [base.communication]
        model = "periodic"
        period = 0.3
        """)
    quoted = tmp_path / "quoted.toml"
    quoted.write_text('[sweep]\nseeds = 2\n' + body
                      + '[parameters]\n"communication.period" = [0.1, 0.2]\n'
                      'gain = { low = 0.5, high = 1.0, num = 2 }\n')
    nested = tmp_path / "nested.toml"
    nested.write_text('[sweep]\nseeds = 2\n' + body
                      + '[parameters]\ngain = { low = 0.5, high = 1.0, num = 2 }\n'
                      '[parameters.communication]\nperiod = [0.1, 0.2]\n')
    a, b = load_design(quoted), load_design(nested)
    assert len(a.cases()) == 8
    assert {c.key for c in a.cases()} == {c.key for c in b.cases()}
    # to_dict round-trips
    assert {c.key for c in Design.from_dict(a.to_dict()).cases()} == {c.key for c in a.cases()}


def test_base_from_a_scenario_file(tmp_path):
    (tmp_path / "sc.toml").write_text(textwrap.dedent("""
        horizon = 5.0
        [topology]
        name = "path"
        n = 3
        [formation]
        offsets = [0, 1, 2]
        [initial]
        positions = [2, 0, 1]
        """))
    (tmp_path / "d.toml").write_text('[sweep]\nbase = "sc.toml"\n[parameters]\ngain = [1, 2]\n')
    d = load_design(tmp_path / "d.toml")
    assert [c.scenario["topology"]["name"] for c in d.cases()] == ["path", "path"]


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("path, match", [
    ("communication.perio", "'communication.perio' does not exist"),
    ("gainz", "'gainz' does not exist"),
    ("topology.foo", "'topology.foo' does not exist"),
    ("formation.path.wobble", "'formation.path.wobble'"),
    ("gain.x", "'gain.x': gain is 0.5, not a table"),
    ("initial.random.low.x", "'initial.random.low.x'"),
])
def test_unknown_parameter_is_named(path, match):
    with pytest.raises(ScenarioError, match=match):
        Design(base=base_scenario(), parameters={path: [1.0]})


def test_parameter_valid_for_another_model_is_accepted():
    # 'periods' is not a parameter of the base's continuous model, but of 'individual',
    # which the design sets as well: the combination is valid
    base = base_scenario(communication={"model": "continuous"})
    d = Design(base=base, parameters={
        "communication.model": ["individual"], "communication.periods": [[0.1, 0.2, 0.3, 0.4]]})
    assert len(d.cases()) == 1
    with pytest.raises(ScenarioError, match="'communication.periods' does not exist"):
        Design(base=base, parameters={"communication.periods": [[0.1, 0.2, 0.3, 0.4]]})
    # a whole table as the swept value
    d = Design(base=base_scenario(), parameters={"communication": [
        {"model": "individual", "periods": [0.1, 0.2, 0.3, 0.4]},
        {"model": "periodic", "period": 0.2}]})
    models = [type(optform.Scenario.from_dict(c.scenario).communication).__name__
              for c in d.cases()]
    assert models == ["IndividualPeriods", "CommonPeriod"]


@pytest.mark.parametrize("spec, match", [
    ({"gain": []}, "empty list of values"),
    ({"gain": {"low": 2.0, "high": 1.0, "num": 3}}, "empty range low=2.0 > high=1.0"),
    ({"topology.n": {"low": 3.2, "high": 3.8, "num": 2, "integer": True}},
     "empty integer range"),
    ({"gain": {"low": 0.5, "high": 1.0}}, "a grid design needs num"),
    ({"gain": {"low": 0.0, "high": 1.0, "num": 3, "log": True}}, "log=true needs low > 0"),
    ({"gain": {"low": 0.1, "high": 1.0, "num": 0}}, "num=0 is invalid"),
    ({"gain": {"low": 0.1, "high": float("nan"), "num": 2}}, "high=nan is invalid"),
    ({"gain": {"low": 0.1}}, "needs a list of values or a range"),
])
def test_empty_or_incomplete_ranges(spec, match):
    with pytest.raises(InvalidParameterError, match=match):
        Design(base=base_scenario(), parameters=spec)


def test_unknown_range_key():
    with pytest.raises(ScenarioError, match="parameters.gain.steps is not a known key"):
        Design(base=base_scenario(), parameters={"gain": {"low": 0, "high": 1, "steps": 3}})


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"seeds": 0}, InvalidParameterError, "seeds=0 is an empty range"),
    ({"seeds": []}, InvalidParameterError, r"seeds=\[\] is empty"),
    ({"seeds": [1, -2]}, InvalidParameterError, "seeds contains -2"),
    ({"method": "sobol"}, InvalidParameterError, "method='sobol' is not known"),
    ({"method": "lhs"}, InvalidParameterError, "samples=None is invalid"),
    ({"method": "random", "samples": 0}, InvalidParameterError, "samples=0 is invalid"),
    ({"parameters": {"seed": [1, 2]}}, ScenarioError, "set by seeds"),
    ({"base": [1, 2]}, ScenarioError, "expected a scenario dict"),
])
def test_bad_design_arguments(kwargs, exc, match):
    args = {"base": base_scenario(), "parameters": {"gain": [1.0]}} | kwargs
    with pytest.raises(exc, match=match):
        Design(**args)


def test_bad_design_files(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_design(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\n")
    with pytest.raises(ScenarioError, match="bad.toml is not valid TOML"):
        load_design(bad)
    bad.write_text("[sweep]\nname = 'x'\n[parameters]\ngain = [1]\n")
    with pytest.raises(ScenarioError, match=r"the \[base\] table .* is missing"):
        load_design(bad)
    bad.write_text("[sweep]\nworkers = 3\n[base]\n")
    with pytest.raises(ScenarioError, match="sweep.workers is not a known key"):
        load_design(bad)
    bad.write_text("[sweeps]\n")
    with pytest.raises(ScenarioError, match="sweeps is not a known key"):
        load_design(bad)
    bad.write_text("[sweep]\nbase = 'nope.toml'\n")
    with pytest.raises(ScenarioError, match="sweep.base='nope.toml': scenario file .* does not "
                       "exist"):
        load_design(bad)


# ------------------------------------------------------------------ lazy expansion, counting
def test_a_grid_of_1e10_cases_is_counted_and_refused_without_building_a_case(tmp_path,
                                                                           monkeypatch):
    built = []
    monkeypatch.setattr(Design, "case_at", lambda self, *a: built.append(a))
    d = Design(base=base_scenario(), seeds=100, parameters={
        "gain": {"low": 0.1, "high": 1.0, "num": 10**4},
        "communication.period": {"low": 0.1, "high": 1.0, "num": 10**3, "log": True},
        "topology.n": {"low": 3, "high": 12, "num": 10, "integer": True}})
    with pytest.raises(InvalidParameterError, match=r"design 'sweep' has 10000000000 cases "
                       r"\(gain 10000 x communication.period 1000 x topology.n 10 x 100 "
                       r"seeds\), above the limit max_cases=1000000.*--max-cases 10000000000"):
        d.count()
    db = tmp_path / "s.sqlite"
    with pytest.raises(InvalidParameterError, match="max_cases=1000000"):
        optform.sweep.run(d, db, progress=False)
    assert not db.exists() and built == []  # refused before the database or any case
    big = Design(base=base_scenario(), parameters={
        "gain": {"low": 0.1, "high": 1.0, "num": 10**5},
        "communication.period": {"low": 0.1, "high": 1.0, "num": 10**5}})
    assert big.count(max_cases=10**10) == 10**10  # arithmetic, with the override
    assert next(big.iter_cases()) is None  # streaming: the first case at once (patched)
    assert len(built) == 1


def test_a_random_design_above_the_limit_is_refused_before_drawing():
    d = Design(base=base_scenario(), method="random", samples=10**9, seeds=3,
               parameters={"gain": {"low": 0.1, "high": 1.0}})
    with pytest.raises(InvalidParameterError, match=r"3000000000 cases \(samples 1000000000 "
                       r"x 3 seeds\)"):
        len(d)
    assert "_drawn_points" not in d.__dict__


def test_integer_ranges_with_huge_num_are_counted_exactly():
    p = Parameter("topology.n", low=3, high=6, num=10**12, integer=True)
    assert p.size_bound() == 4 and p.grid() == (3, 4, 5, 6)
    # the arithmetic shortcut equals rounding the dense linspace (brute force)
    for lo, hi, num in [(3, 6, 7), (2.5, 7.5, 11), (0, 10, 25), (-3.4, 4.6, 40), (1, 2, 3)]:
        q = Parameter("topology.n", low=lo, high=hi, num=num, integer=True)
        brute = []
        for x in np.linspace(lo, hi, num):
            if int(round(x)) not in brute:
                brute.append(int(round(x)))
        assert q.grid() == tuple(brute), (lo, hi, num)
        assert q.size_bound() >= len(brute)


@settings(max_examples=40, deadline=None)
@given(values=st.lists(st.sampled_from([0.1, 0.2, 0.2, 0.5, 1, 1.0, True]), min_size=1,
                       max_size=6),
       num=st.integers(1, 6), lo=st.integers(1, 4), span=st.integers(0, 6),
       seeds=st.lists(st.integers(0, 3), min_size=1, max_size=4))
def test_count_equals_the_number_of_distinct_cases(values, num, lo, span, seeds):
    # property: count() (arithmetic) == len(iter_cases) == distinct keys (brute force)
    d = Design(base=base_scenario(), seeds=seeds, parameters={
        "gain": values, "topology.n": {"low": lo + 2, "high": lo + 2 + span, "num": num,
                                       "integer": True}})
    keys = [c.key for c in d.iter_cases()]
    assert d.count() == len(keys) == len(set(keys))


def test_values_that_differ_only_in_type_are_different_cases():
    # 1 and 1.0 and True are equal in Python but different scenario values (and keys)
    d = Design(base=base_scenario(), parameters={"gain": [1, 1.0, True, 1.0]})
    assert d.count() == 3 and len({c.key for c in d.cases()}) == 3


def test_random_and_lhs_points_are_drawn_once_and_counted_without_repeats():
    d = Design(base=base_scenario(), method="random", samples=200, rng=0, seeds=2,
               parameters={"topology.name": ["ring", "path", "star"]})
    assert d.count() == 6  # 200 draws of 3 categories: 3 distinct points x 2 seeds
    assert len({c.key for c in d.iter_cases()}) == 6
    gen = np.random.default_rng(4)
    g = Design(base=base_scenario(), method="lhs", samples=7, rng=gen,
               parameters={"gain": {"low": 0.1, "high": 1.0}})
    assert [c.key for c in g.iter_cases()] == [c.key for c in g.iter_cases()]


def test_cases_are_streamed_in_batches(tmp_path, monkeypatch):
    # run() pulls cases chunk by chunk: stopping after the first batch has built only a
    # chunk (512), not the 5000 cases of the design
    built = []
    real = Design.case_at
    monkeypatch.setattr(Design, "case_at", lambda self, *a: built.append(1) or real(self, *a))
    d = Design(base=base_scenario(horizon=1.0), seeds=50,
               parameters={"gain": {"low": 0.1, "high": 1.0, "num": 100}})

    class Stop(Exception):
        pass

    import optform.sweep._executors as ex

    def first_batch_only(self, batches, *, case_timeout=None):
        for b in batches:
            yield ex.run_batch(b)
            raise Stop

    monkeypatch.setattr(ex.Serial, "results", first_batch_only)
    with pytest.raises(Stop):
        optform.sweep.run(d, tmp_path / "s.sqlite", batch=10, progress=False)
    assert d.count() == 5000 and len(built) == 512
    with optform.sweep.ResultStore(tmp_path / "s.sqlite") as st:
        assert st.counts("sweep")["ok"] == 10  # the finished batch was stored on the way out


def test_design_identity():
    a = Design(base=base_scenario(), parameters={"gain": [0.5, 1.0]}, seeds=2, name="a")
    same = Design(base=dict(reversed(list(base_scenario().items()))),
                  parameters={"gain": [0.5, 1.0]}, seeds=[0, 1], name="a")
    assert a.identity() == same.identity()
    assert Design.from_dict(a.to_dict()).identity() == a.identity()
    for other in (Design(base=base_scenario(), parameters={"gain": [0.5, 1.0]}, seeds=2,
                         name="b"),
                  Design(base=base_scenario(), parameters={"gain": [0.5, 1.5]}, seeds=2,
                         name="a"),
                  Design(base=base_scenario(period=0.31), parameters={"gain": [0.5, 1.0]},
                         seeds=2, name="a"),
                  Design(base=base_scenario(), parameters={"gain": [0.5, 1.0]}, seeds=3,
                         name="a")):
        assert other.identity() != a.identity()
