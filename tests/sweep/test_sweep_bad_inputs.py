"""Hostile sweep designs and arguments: each is refused with an optform error whose
message names the file, the key and the value, never silently coerced (``2.9`` -> 2,
``"false"`` -> True) and never a raw traceback."""

from __future__ import annotations

import argparse
import textwrap

import pytest
from _sweep_helpers import base_scenario
from test_sweep_cli import run_command

from optform.cli._args import configure_sweep
from optform.errors import InvalidParameterError, OptformError, ScenarioError
from optform.sweep import Design, ResultStore, load_design, run

SCENARIO = textwrap.dedent("""
    horizon = 5.0
    gain = 0.5
    samples = 51
    [topology]
    name = "ring"
    n = 4
    [formation]
    offsets = [0, 1, 2, 3]
    [initial.random]
    low = 0.0
    high = 10.0
    [communication]
    model = "periodic"
    period = 0.3
    """)


def _design_text(sweep: str = "", params: str = 'gain = [0.5, 1.0]', base: str | None = None):
    base = SCENARIO.replace("\n[", "\n[base.").replace("\nhorizon", "\n[base]\nhorizon") \
        if base is None else base
    return f"[sweep]\n{sweep}\n{base}\n[parameters]\n{params}\n"


# (sweep lines, parameter lines, key named, value named)
BAD_SWEEP = [
    ('method = "random"\nsamples = 2.9', None, "sweep.samples", "2.9"),
    ('method = "lhs"\nsamples = "many"', None, "sweep.samples", "'many'"),
    ('method = "random"\nsamples = true', None, "sweep.samples", "True"),
    ("samples = 0", None, "sweep.samples", "0"),
    ('save_results = "false"', None, "sweep.save_results", "'false'"),
    ("save_results = 1", None, "sweep.save_results", "1"),
    ("seeds = 2.5", None, "sweep.seeds", "2.5"),
    ('seeds = "3"', None, "sweep.seeds", "'3'"),
    ("seeds = true", None, "sweep.seeds", "True"),
    ("seeds = 0", None, "sweep.seeds", "0"),
    ("seeds = [1, 2.0]", None, "sweep.seeds", "2.0"),
    ("seeds = [1, -2]", None, "sweep.seeds", "-2"),
    ("seeds = []", None, "sweep.seeds", "[]"),
    ("rng = 1.5", None, "sweep.rng", "1.5"),
    ("rng = -1", None, "sweep.rng", "-1"),
    ('rng = "0"', None, "sweep.rng", "'0'"),
    ('name = "../../x"', None, "sweep.name", "'../../x'"),
    ('name = "/abs/path/x"', None, "sweep.name", "'/abs/path/x'"),
    ('name = "a\\nb"', None, "sweep.name", "'a\\nb'"),
    ('name = ""', None, "sweep.name", "''"),
    ("name = 5", None, "sweep.name", "5"),
    ('name = ".hidden"', None, "sweep.name", "'.hidden'"),
    ('name = "ends."', None, "sweep.name", "'ends.'"),
    ('name = "NUL"', None, "sweep.name", "'NUL'"),
    ('name = "a b"', None, "sweep.name", "'a b'"),
    (f'name = "{"x" * 101}"', None, "sweep.name", "xxxx"),
    ('method = "sobol"', None, "sweep.method", "'sobol'"),
    ("method = 3", None, "sweep.method", "3"),
    ("case_timeout = 0", None, "sweep.case_timeout", "0"),
    ("case_timeout = -5.0", None, "sweep.case_timeout", "-5.0"),
    ('case_timeout = "10"', None, "sweep.case_timeout", "'10'"),
    ("case_timeout = nan", None, "sweep.case_timeout", "nan"),
    ("case_timeout = true", None, "sweep.case_timeout", "True"),
    ("workers = 3", None, "sweep.workers", "workers"),
    (None, "gain = {low = 0.1, high = 1.0, num = 2.9}", "parameters.gain.num", "2.9"),
    (None, 'gain = {low = 0.1, high = 1.0, num = "3"}', "parameters.gain.num", "'3'"),
    (None, 'gain = {low = 0.1, high = 1.0, num = 3, log = "false"}', "parameters.gain.log",
     "'false'"),
    (None, 'gain = {low = 1, high = 3, num = 3, integer = "true"}',
     "parameters.gain.integer", "'true'"),
    (None, 'gain = {low = "a", high = 1.0, num = 3}', "low", "'a'"),
    (None, "gain = {low = 0.1, high = 1.0, num = 3, steps = 4}", "parameters.gain.steps",
     "steps"),
    (None, 'communication = [{model = "periodic", period = 0.2}]\n'
     '"communication.period" = [0.1]', "communication.period", "'communication'"),
    (None, '"gain." = [1]', "gain.", "'gain.'"),
]


@pytest.mark.parametrize("sweep, params, key, value", BAD_SWEEP,
                         ids=[f"{k}={v[:20]}" for _, _, k, v in BAD_SWEEP])
def test_bad_design_values_are_refused_naming_file_key_and_value(tmp_path, sweep, params,
                                                                 key, value):
    f = tmp_path / "design.toml"
    f.write_text(_design_text(sweep or "", params or 'gain = [0.5, 1.0]'))
    with pytest.raises(ScenarioError) as err:
        load_design(f)
    msg = str(err.value)
    assert "design.toml" in msg, msg
    assert key in msg, msg
    assert value in msg, msg
    assert "\n" not in msg.replace("\\n", ""), "one line"


BAD_TABLES = [
    ("sweep = 5\n[base]\nhorizon = 1.0\n", "sweep=5"),
    ("parameters = 5\n[sweep]\n[base]\nhorizon = 1.0\n", "parameters=5"),
    ("base = 5\n[sweep]\n", "base=5"),
    ("[sweeps]\n", "sweeps is not a known key"),
    ('[sweep]\nname = "x"\n[parameters]\ngain = [1]\n', "the [base] table"),
    ("[sweep\n", "is not valid TOML"),
    ("[sweep]\n[base]\nhorizon = 1.0\nseed = 2.5\n[parameters]\ngain = [1]\n", "base.seed=2.5"),
]


@pytest.mark.parametrize("text, fragment", BAD_TABLES, ids=[b[1] for b in BAD_TABLES])
def test_malformed_design_structure(tmp_path, text, fragment):
    f = tmp_path / "design.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_design(f)
    assert fragment in str(err.value) and "design.toml" in str(err.value)


def test_a_binary_design_file(tmp_path):
    f = tmp_path / "design.toml"
    f.write_bytes(b"\xff\xfe\x00garbage\x9c")
    with pytest.raises(ScenarioError, match=r"design.toml is not a text file: line 1, column 1 "
                       r"\(byte 0\) is not UTF-8"):
        load_design(f)


# ------------------------------------------------------------------ sweep.base files
def _with_base(tmp_path, base_value: str, content: bytes | None, name: str = "sc.toml"):
    if content is not None:
        (tmp_path / name).write_bytes(content)
    f = tmp_path / "design.toml"
    f.write_text(f"[sweep]\nbase = {base_value}\n[parameters]\ngain = [1.0, 2.0]\n")
    return f


BAD_BASES = [
    ('"secret.txt"', b"password = hunter2\n", "secret.txt", "expected a .toml scenario file"),
    ('"sc.json"', b'{"horizon": 1}', "sc.json", "expected a .toml scenario file"),
    ('"/etc/passwd"', None, "sc.toml", "expected a .toml scenario file"),
    ('"missing.toml"', None, "sc.toml", "does not exist"),
    ('"sc.toml"', b"\xff\xfe\x00\x01binary", "sc.toml", "is not a text file"),
    ('"sc.toml"', b"this is [not toml", "sc.toml", "is not valid TOML"),
    ('"sc.toml"', b'[project]\nname = "optform"\n', "sc.toml",
     "is not a valid scenario file: ScenarioError: sc.toml: project is not a known key"),
    ('"sc.toml"', b'[sweep]\nname = "inner"\n[base]\nhorizon = 1.0\n', "sc.toml",
     "is not a valid scenario file"),
    ('"sc.toml"', b"horizon = 5.0\n", "sc.toml", "is not a valid scenario file"),
    ("5", None, "sc.toml", "expected the path of a .toml scenario file"),
    ('""', None, "sc.toml", "expected the path of a .toml scenario file"),
]


@pytest.mark.parametrize("value, content, name, fragment", BAD_BASES,
                         ids=[f"{b[0]}-{b[3][:25]}" for b in BAD_BASES])
def test_the_base_must_be_a_toml_scenario(tmp_path, value, content, name, fragment):
    f = _with_base(tmp_path, value, content, name)
    with pytest.raises(ScenarioError) as err:
        load_design(f)
    msg = str(err.value)
    assert msg.startswith("design.toml: line 2, column 1: sweep.base="), msg  # where it is
    assert value.strip('"') in msg and fragment in msg, msg


def test_a_valid_base_file_is_read_as_a_scenario_and_only_that_is_stored(tmp_path):
    f = _with_base(tmp_path, '"sc.toml"', (SCENARIO + "# a comment with a SECRET\n").encode())
    d = load_design(f)
    assert d.base["topology"] == {"name": "ring", "n": 4}
    db = tmp_path / "s.sqlite"
    assert run(d, db, progress=False).complete
    with ResultStore(db) as st:
        spec = st.design(d.name)["spec"]
    assert spec["base"] == d.base
    wal = tmp_path / "s.sqlite-wal"
    assert b"SECRET" not in db.read_bytes() + (wal.read_bytes() if wal.exists() else b"")


def test_base_and_base_file_together(tmp_path):
    (tmp_path / "sc.toml").write_text(SCENARIO)
    f = tmp_path / "design.toml"
    f.write_text('[sweep]\nbase = "sc.toml"\n[base]\nhorizon = 1.0\n')
    with pytest.raises(ScenarioError, match="not both"):
        load_design(f)


# ------------------------------------------------------------------ the Python API
@pytest.mark.parametrize("kwargs, key", [
    ({"samples": 2.9, "method": "random"}, "samples"),
    ({"samples": "9", "method": "lhs"}, "samples"),
    ({"save_results": "false"}, "save_results"),
    ({"save_results": 0}, "save_results"),
    ({"name": "../x"}, "name"),
    ({"name": "a/b"}, "name"),
    ({"name": None}, "name"),
    ({"rng": 2.5}, "rng"),
    ({"seeds": 1.5}, "seeds"),
    ({"case_timeout": -1}, "case_timeout"),
    ({"case_timeout": "60"}, "case_timeout"),
    ({"parameters": "gain"}, "parameters"),
])
def test_bad_design_arguments_name_the_argument(kwargs, key):
    args = {"base": base_scenario(), "parameters": {"gain": [1.0]}} | kwargs
    with pytest.raises(InvalidParameterError, match=f"^{key}"):
        Design(**args)


@pytest.mark.parametrize("kwargs, match", [
    ({"case_timeout": 0}, "case_timeout=0 is invalid"),
    ({"case_timeout": float("nan")}, "case_timeout=nan is invalid"),
    ({"case_timeout": "5"}, "case_timeout='5' is invalid"),
    ({"max_cases": 0}, "max_cases=0 is invalid"),
    ({"max_cases": 1e6}, "max_cases=1000000.0 is invalid: expected an integer"),
    ({"isolate": "yes"}, "isolate='yes' is invalid"),
    ({"executor": "processes", "isolate": False}, "isolate=False is invalid for the "
     "processes executor"),
    ({"retry_failed": "false"}, "retry_failed='false' is invalid"),
    ({"progress": "no"}, "progress='no' is invalid"),
    ({"batch": True}, "batch=True is invalid"),
    ({"executor": "dask", "scheduler": "not an address", "timeout": 1},
     "scheduler='not an address' is not a dask scheduler address"),
])
def test_bad_run_arguments(tmp_path, kwargs, match):
    d = Design(base=base_scenario(), parameters={"gain": [1.0]})
    with pytest.raises(InvalidParameterError, match=match):
        run(d, tmp_path / "a.sqlite", **{"progress": False} | kwargs)


def test_an_unrepeatable_random_design_is_refused_for_a_database(tmp_path):
    import numpy as np

    d = Design(base=base_scenario(), method="random", samples=3,
               rng=np.random.default_rng(1), parameters={"gain": {"low": 0.1, "high": 1.0}})
    with pytest.raises(InvalidParameterError, match="rng=.* expected an integer seed"):
        run(d, tmp_path / "a.sqlite", progress=False)
    assert len(d.points()) == 3  # the design itself is fine for exploring


# ------------------------------------------------------------------ the command line
def _parser():
    p = argparse.ArgumentParser()
    configure_sweep(p)
    return p


@pytest.mark.parametrize("argv", [
    ["--workers", "2.5"], ["--workers", "0"], ["--batch", "-1"], ["--batch", "x"],
    ["--case-timeout", "0"], ["--case-timeout", "-3"], ["--case-timeout", "soon"],
    ["--case-timeout", "nan"], ["--max-cases", "1.5"], ["--max-cases", "0"],
    ["--timeout", "inf"], ["--timeout", "0"], ["--executor", "threads"],
])
def test_bad_command_line_values_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(["d.toml", *argv])
    assert exc.value.code == 2
    assert argv[0] in capsys.readouterr().err


def test_command_line_numbers():
    a = _parser().parse_args(["d.toml", "--max-cases", "1e7", "--case-timeout", "inf",
                              "--no-isolate"])
    assert (a.max_cases, a.case_timeout, a.isolate) == (10**7, float("inf"), False)
    assert "exit status" in _parser().format_help()


def test_unwritable_outputs_are_refused_before_any_case_runs(tmp_path):
    from test_sweep_cli import DESIGN, _parse

    f = tmp_path / "d.toml"
    f.write_text(DESIGN.replace("PERIODS", "[0.3]"))
    blocker = tmp_path / "file.txt"
    blocker.write_text("a file, not a folder")
    db = tmp_path / "r.sqlite"
    with pytest.raises(InvalidParameterError, match="csv=.*folder cannot be created"):
        run_command(_parse([str(f), "--db", str(db), "--csv", str(blocker / "out.csv")]))
    assert not db.exists()  # refused before the sweep created anything
    with pytest.raises(InvalidParameterError, match="db=.*folder cannot be created"):
        run_command(_parse([str(f), "--db", str(blocker / "r.sqlite")]))
    with pytest.raises(InvalidParameterError, match="is a folder"):
        run_command(_parse([str(f), "--db", str(tmp_path)]))
    with pytest.raises(InvalidParameterError, match="folder cannot be created"):
        run_command(_parse([str(f)], out=blocker))


def test_every_refusal_is_an_optform_error_for_the_top_level_cli(tmp_path, capsys):
    # the `optform` command turns OptformError into exit status 2 with a one-line message
    from optform.cli import main

    f = tmp_path / "d.toml"
    f.write_text(_design_text('save_results = "false"'))
    assert main(["sweep", str(f), "--db", str(tmp_path / "x.sqlite"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweep.save_results='false'" in err[0]
    assert issubclass(ScenarioError, OptformError)
