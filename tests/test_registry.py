"""One registry for every named strategy (issue 13 item 6): how a Registry behaves, that
every built-in registry is consistent with the classes' declared names, that a user's own
strategy joins through it, and that the light command-line lists agree with it."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

import optform
from optform._registry import Registry, registries
from optform.errors import InvalidParameterError, ScenarioError, UnknownNameError


@dataclass(frozen=True)
class Square:
    name = "square"
    side: float = 1.0
    filled: bool = False
    count: int = 1


@dataclass(frozen=True)
class Cube(Square):  # inherits Square's name: must declare its own to register
    depth: float = 1.0


def _toy():
    reg = Registry("toy shape")
    reg.register(Square)
    return reg


# ------------------------------------------------------------------ the Registry
def test_register_get_names_and_reverse_lookup():
    reg = _toy()
    reg.register(lambda n=3: ("gon", n), name="polygon", aliases=("ngon",))
    assert reg.names() == ("square", "polygon", "ngon")
    assert reg.get("square") is Square and reg["ngon"] is reg.get("polygon")
    assert reg.canonical("ngon") == "polygon"
    assert "square" in reg and "circle" not in reg and 5 not in reg
    assert list(reg) == list(reg.names()) and len(reg) == 3
    assert reg.name_of(Square(2.0)) == "square" and reg.name_of(Square) == "square"
    with pytest.raises(UnknownNameError, match="Cube is not a registered toy shape"):
        reg.name_of(Cube())


def test_unknown_names_list_the_choices():
    reg = _toy()
    with pytest.raises(UnknownNameError,
                       match=r"shape='circle' is not known: expected the name of a toy shape, "
                             r"one of 'square'"):
        reg.get("circle", where="shape")
    with pytest.raises(UnknownNameError, match=r"kind=5 is not known"):
        reg.get(5)
    with pytest.raises(UnknownNameError, match=r"kind=\['square'\] is not known"):
        reg.get(["square"])


def test_a_class_must_declare_its_own_name_and_names_are_unique():
    reg = _toy()
    with pytest.raises(InvalidParameterError, match="Cube does not declare its toy shape name"):
        reg.register(Cube)
    with pytest.raises(InvalidParameterError, match="'square' is already registered"):
        reg.register(Cube, name="square")
    reg.register(Cube, name="square", replace=True)
    assert reg.get("square") is Cube
    for bad in ("Square", "two words", "", "../x", 3):
        with pytest.raises(InvalidParameterError, match="is invalid for a toy shape"):
            reg.register(Square, name=bad)
    reg.unregister("square")
    assert "square" not in reg


@pytest.mark.parametrize("params, match", [
    ({"sidee": 2.0}, r"shape\.sidee is not a parameter of toy shape 'square': expected one of "
                     r"count, filled, side"),
    ({"side": "2"}, r"shape\.side='2' is invalid: expected a number, got str"),
    ({"side": True}, r"shape\.side=True is invalid: expected a number, got bool"),
    ({"filled": "false"}, r"shape\.filled='false' is invalid: expected a bool"),
    ({"filled": 0}, r"shape\.filled=0 is invalid: expected a bool"),
    ({"count": 2.9}, r"shape\.count=2.9 is invalid: expected an integer, got float"),
    ({"count": 3.0}, r"shape\.count=3.0 is invalid: expected an integer"),
])
def test_create_is_strict_about_keys_and_types(params, match):
    with pytest.raises(ScenarioError, match=match):
        _toy().create("square", params, where="shape")


def test_create_without_where_raises_invalid_parameter():
    with pytest.raises(InvalidParameterError, match="sidee is not a parameter"):
        _toy().create("square", {"sidee": 1.0})
    assert _toy().create("square", {"side": 2, "count": np.int64(3)}) == Square(2, False, 3)


def test_from_dict_accepts_a_table_or_a_bare_name():
    reg = _toy()
    assert reg.from_dict({"kind": "square", "side": 3.0}, where="s") == Square(3.0)
    assert reg.from_dict("square", where="s") == Square()
    assert reg.from_dict({}, where="s", default="square") == Square()
    with pytest.raises(ScenarioError, match=r"s\.kind is missing: expected the name of a toy "
                                            r"shape, one of 'square'"):
        reg.from_dict({}, where="s")
    with pytest.raises(ScenarioError, match=r"s=5 is invalid: expected a table"):
        reg.from_dict(5, where="s")


def test_constructor_errors_are_qualified_with_the_table_path():
    reg = Registry("toy path")

    def line(length: float = 1.0):
        if length <= 0:
            raise InvalidParameterError(f"length={length!r} is invalid: expected > 0")
        return length

    reg.register(line, name="line")
    with pytest.raises(ScenarioError, match=r"^formation\.path\.length=-1 is invalid"):
        reg.create("line", {"length": -1}, where="formation.path")


def test_lazy_entries_are_imported_on_first_use():
    reg = Registry("toy solver")
    reg.register_lazy("fractions", "fractions:Fraction", aliases=("frac",))
    assert reg.names() == ("fractions", "frac")
    assert reg.get("frac") is __import__("fractions").Fraction
    assert reg.name_of(reg.get("fractions")) == "fractions"
    reg.register_lazy("missing", "optform_no_such_module:thing")
    assert "missing" in reg
    with pytest.raises(ModuleNotFoundError):
        reg.get("missing")
    with pytest.raises(InvalidParameterError, match="expected 'package.module:attribute'"):
        reg.register_lazy("bad", "fractions.Fraction")


def test_importing_the_registry_is_light():
    code = ("import sys, json, optform._registry, optform.cli._args; "
            "print(json.dumps([m for m in ('numpy', 'scipy') if m in sys.modules]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=True)
    assert json.loads(proc.stdout) == []


# ------------------------------------------------------------------ the built-in registries
def _builtin():
    import optform.assignment
    import optform.comm
    import optform.formation
    import optform.graphs
    import optform.sweep
    import optform.tracking

    return {
        "formation law": optform.formation.LAWS, "path": optform.formation.PATHS,
        "formation shape": optform.formation.SHAPES, "topology": optform.graphs.TOPOLOGIES,
        "communication model": optform.comm.COMMUNICATION_MODELS,
        "trigger rule": optform.comm.TRIGGER_RULES,
        "tracking controller": optform.tracking.CONTROLLERS,
        "vehicle model": optform.tracking.VEHICLE_MODELS,
        "executor": optform.sweep.EXECUTORS,
        "assignment method": optform.assignment.METHODS,
    }


def test_every_builtin_registry_is_listed_once():
    builtin = _builtin()
    every = registries()
    for kind, reg in builtin.items():
        assert every[kind] is reg and reg.kind == kind
    assert optform.comm.MODEL_REGISTRY is optform.comm.COMMUNICATION_MODELS


def test_registered_classes_declare_the_name_they_are_registered_under():
    for kind, reg in _builtin().items():
        for name in reg.names():
            entry = reg.get(name)
            if isinstance(entry, type):
                assert vars(entry)[reg.attribute] == reg.canonical(name), (kind, name)
                assert reg.name_of(entry) == reg.canonical(name)


def test_the_expected_names():
    b = _builtin()
    assert set(b["formation law"]) == {"displacement", "transformed", "weighted"}
    assert set(b["path"]) == {"stationary", "circle", "ellipse", "sawtooth", "sine",
                              "moving_target", "waypoints"}
    assert set(b["formation shape"]) == {"line", "polygon", "diamond", "hexagon"}
    assert set(b["communication model"]) == {"continuous", "periodic", "individual",
                                             "periodic_breaks",
                                             "self_triggered"}
    assert set(b["trigger rule"]) == {"dfj", "dynamic_dfj", "zdrift", "hub", "relative",
                                      "paper", "corrected"}
    assert set(b["tracking controller"]) == {"hand_position", "kanayama", "nmpc"}
    assert set(b["vehicle model"]) == {"unicycle"}
    assert set(b["executor"]) == {"serial", "processes", "dask"}
    assert set(b["assignment method"]) == {"lp", "lsa", "auction", "sparse", "auto"}


def test_trigger_rule_and_self_triggered_files_are_views_of_the_registry():
    from optform.comm import TRIGGER_RULES, model_from_dict, trigger_rule

    for name in TRIGGER_RULES:
        assert type(trigger_rule(name)) is TRIGGER_RULES.get(name)
        built = model_from_dict({"model": "self_triggered", "rule": name})
        assert type(built) is TRIGGER_RULES.get(name)
        back = model_from_dict(built.describe())
        assert back == built


def test_the_light_cli_lists_agree_with_the_registries():
    from optform.cli import _args as _cli_args

    b = _builtin()
    assert set(_cli_args.LAWS) == set(b["formation law"])
    assert set(_cli_args.TRIGGER_RULES) == set(b["trigger rule"])
    assert set(_cli_args.TOPOLOGIES) == set(b["topology"])
    assert set(_cli_args.MARGIN_FAMILIES) <= set(b["topology"])
    # the parser's --executor choices, in the registry's order (the parser must not import
    # the sweep package to build them)
    assert _cli_args.EXECUTORS == b["executor"].names()


# ------------------------------------------------------------------ a user's own strategies
def test_a_users_law_joins_scenario_files_through_the_registry(tmp_path):
    import scipy.sparse as sp

    from optform.formation import LAWS, FormationLaw

    @dataclass(frozen=True)
    class Doubled(FormationLaw):
        name = "doubled"

        def matrix(self, topology, x_f_axis, pinning):
            return 2 * (topology.laplacian(sparse=True) + sp.diags_array(pinning))

    LAWS.register(Doubled)
    try:
        f = tmp_path / "s.toml"
        f.write_text('[topology]\nname = "path"\nn = 3\n[formation]\nlaw = "doubled"\n'
                     'offsets = [0, 1, 2]\n[initial]\npositions = [3, 0, 1]\n')
        sc = optform.load_scenario(f)
        assert isinstance(sc.law, Doubled)
        assert sc.law.matrices(sc.topology, sc.formation.points, sc.pinning)[0][0, 0] == 4.0
    finally:
        LAWS.unregister("doubled")
    with pytest.raises(ScenarioError, match="law='doubled' is not known"):
        optform.load_scenario(f)


def test_a_users_communication_model_joins_through_register_model():
    from optform.comm import CommonPeriod, model_from_dict, register_model

    def slow(period: float = 2.0):
        return CommonPeriod(period)

    register_model("slow", slow)
    try:
        assert model_from_dict({"model": "slow"}) == CommonPeriod(2.0)
        with pytest.raises(ScenarioError, match=r"communication\.period='x' is invalid"):
            model_from_dict({"model": "slow", "period": "x"})
    finally:
        optform.comm.COMMUNICATION_MODELS.unregister("slow")
