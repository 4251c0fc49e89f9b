"""The parser: light to build, every subcommand's --help lists its choices and shows
examples, and the light choice lists agree with the modules that define the names."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from optform.cli import build_parser, main
from optform.cli._args import COMMANDS, EXECUTORS, LAWS, TOPOLOGIES, TRIGGER_RULES

HEAVY = ("numpy", "scipy", "cvxpy", "casadi", "control", "matplotlib", "numba", "networkx",
         "optform.sim", "optform.analysis", "optform.sweep")


def test_building_the_parser_imports_no_numerics():
    code = ("import sys, json, optform.cli as c; c.build_parser(); "
            f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=True)
    assert json.loads(proc.stdout) == []


def test_top_level_help_lists_commands_and_exit_codes(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out
    for code in ("0", "1", "2", "3", "70"):
        assert f"\n  {code:>2}  " in out
    assert '"nan"' in out  # the JSON convention for non-finite numbers


@pytest.mark.parametrize("name", list(COMMANDS))
def test_subcommand_help_shows_examples_and_common_options(name, capsys):
    assert main([name, "--help"]) == 0
    out = capsys.readouterr().out
    assert "examples:" in out and f"optform {name}" in out.split("examples:")[1]
    for opt in ("--json", "--out", "--debug"):
        assert opt in out


@pytest.mark.parametrize("name, choices", [("margins", LAWS), ("certify", TRIGGER_RULES),
                                           ("sweep", EXECUTORS), ("margins", TOPOLOGIES)])
def test_help_lists_the_choices(name, choices, capsys):
    main([name, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for c in choices:
        assert c in out


def test_choice_lists_match_the_strategy_modules():
    from optform.comm import TRIGGER_RULES as RULES
    from optform.formation import LAWS as LAW_CLASSES
    from optform.graphs import NAMES
    from optform.sweep import EXECUTORS as SWEEP_EXECUTORS

    assert set(LAWS) == set(LAW_CLASSES)
    assert set(TRIGGER_RULES) == set(RULES)
    assert set(EXECUTORS) == set(SWEEP_EXECUTORS)
    assert set(TOPOLOGIES) == set(NAMES)


def test_every_example_in_the_help_parses():
    parser = build_parser()
    for name, cmd in COMMANDS.items():
        for example in cmd.examples:
            argv = example.split()[1:]
            args, extra = parser.parse_known_args(argv)
            assert args.command == name
            assert not extra or name == "bench", example


def test_unknown_option_is_a_usage_error(capsys):
    assert main(["run", "x.toml", "--bogus"]) == 2
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_invalid_choice_is_a_usage_error(capsys):
    assert main(["certify", "--rule", "nope"]) == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err


def test_import_optform_is_light_and_its_names_load_on_use():
    code = ("import sys, json, optform\n"
            "light = [m for m in ('numpy', 'numba', 'scipy') if m in sys.modules]\n"
            "g = optform.graphs.named('ring', 4)\n"  # a subpackage by attribute
            "sc = optform.Scenario(topology=g, formation=[0, 1, 2, 3], initial=[0, 0, 0, 0])\n"
            "print(json.dumps([light, 'Scenario' in dir(optform), type(sc).__module__]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    light, listed, module = json.loads(proc.stdout)
    assert light == [] and listed and module == "optform.sim._scenario"
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        import optform

        optform.nonsense  # noqa: B018
