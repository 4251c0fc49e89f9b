"""Exit codes and error messages of every command (0 success, 1 negative verdict,
2 user error, 3 certify UNKNOWN, 70 internal error), and a corpus of malformed inputs
that must each give rc 2 with a one-line message and no traceback.

The classification tests replace the run command's function (``optform.cli._run.command``)
on purpose, to raise each kind of exception from inside a command."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from optform.cli import Outcome, _run, main
from optform.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
FIG07 = str(ROOT / "examples" / "fig07.toml")


def _error_line(err: str, command: str) -> str:
    """The one error line of a command's stderr (progress lines may precede it)."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith(f"optform {command}: ")]
    assert len(lines) == 1, err
    return lines[0]


# ------------------------------------------------------------------ classification
def _fail_with(monkeypatch, exc):
    def boom(args):
        raise exc

    monkeypatch.setattr(_run, "command", boom)


@pytest.mark.parametrize("exc, rc", [
    (ScenarioError("formation.colour is not a known key"), 2),
    (FileNotFoundError(2, "No such file or directory", "x.toml"), 2),
    (IsADirectoryError(21, "Is a directory", "d"), 2),
    (PermissionError(13, "Permission denied", "x"), 2),
    (UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte"), 2),
    (json.JSONDecodeError("Expecting value", "", 0), 2),
    (ModuleNotFoundError("No module named 'lap'", name="lap"), 2),
    (ValueError("expected square 'a' matrix"), 70),
    (TypeError("unsupported operand"), 70),
    (ModuleNotFoundError("No module named 'numpy'", name="numpy"), 2),
    (ModuleNotFoundError("No module named 'optform.nope'", name="optform.nope"), 70),
    (ZeroDivisionError("division by zero"), 70),
])
def test_exceptions_are_classified(monkeypatch, capsys, exc, rc):
    _fail_with(monkeypatch, exc)
    assert main(["run", FIG07]) == rc
    line = _error_line(capsys.readouterr().err, "run")
    if rc == 2:
        assert line.startswith("optform run: error: ")
    else:
        assert line.startswith("optform run: internal error: ")
        assert "bug in optform" in line and "--debug" in line


def test_missing_extra_names_the_extra(monkeypatch, capsys):
    _fail_with(monkeypatch, ModuleNotFoundError("No module named 'distributed'",
                                                name="distributed"))
    assert main(["run", FIG07]) == 2
    assert "pip install 'optform[dask]'" in capsys.readouterr().err


def test_broken_installation_says_so(monkeypatch, capsys):
    _fail_with(monkeypatch, ModuleNotFoundError("No module named 'numpy'", name="numpy"))
    assert main(["run", FIG07]) == 2
    assert "dependency 'numpy' is not installed" in capsys.readouterr().err


def test_multiline_messages_become_one_line(monkeypatch, capsys):
    _fail_with(monkeypatch, ScenarioError("first line\nsecond line"))
    assert main(["run", FIG07]) == 2
    assert "first line second line" in _error_line(capsys.readouterr().err, "run")


def test_debug_shows_the_traceback(monkeypatch, capsys):
    _fail_with(monkeypatch, ValueError("deep inside"))
    assert main(["run", FIG07, "--debug"]) == 70
    err = capsys.readouterr().err
    assert "Traceback" in err and "deep inside" in err
    _fail_with(monkeypatch, ValueError("deep inside"))
    assert main(["--debug", "run", FIG07]) == 70  # before the command too
    assert "Traceback" in capsys.readouterr().err


@pytest.mark.parametrize("rc", [0, 1, 3])
def test_the_outcomes_exit_code_is_the_exit_code(monkeypatch, rc):
    monkeypatch.setattr(_run, "command", lambda args: Outcome(exit_code=rc))
    assert main(["run", FIG07]) == rc


def test_a_command_that_returns_no_outcome_is_an_internal_error(monkeypatch, capsys):
    monkeypatch.setattr(_run, "command", lambda args: 0)
    assert main(["run", FIG07]) == 70
    assert "returned int: expected an optform.cli.Outcome" in capsys.readouterr().err


def test_keyboard_interrupt(monkeypatch, capsys):
    _fail_with(monkeypatch, KeyboardInterrupt())
    assert main(["run", FIG07]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_json_mode_errors_are_one_json_document(monkeypatch, capsys):
    _fail_with(monkeypatch, ScenarioError("bad key"))
    assert main(["run", FIG07, "--json"]) == 2
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert doc == {"error": {"type": "ScenarioError", "message": "ScenarioError: bad key",
                             "exit_code": 2}}
    _error_line(cap.err, "run")


def test_console_script_exit_codes(tmp_path):
    """Through a real process: argparse error, user error, success."""
    def rc(*argv):
        p = subprocess.run([sys.executable, "-m", "optform.cli", *argv], capture_output=True,
                           text=True, timeout=120, cwd=tmp_path)
        return p.returncode, p.stderr

    assert rc("--version")[0] == 0
    assert rc("study", "--nope")[0] == 2
    code, err = rc("run", "missing.toml")
    assert code == 2 and _error_line(err, "run").endswith("'missing.toml' does not exist")


# ------------------------------------------------------------------ malformed inputs
BINARY = b"\x00\xff\xfe\x89PNG\r\n\x1a\n\x00\x00 not text"
CONTENTS = {
    "binary": BINARY,
    "malformed": b'name = "x\n[topology\n',
    "empty": b"",
    "wrong_types": b'name = 5\nsamples = "many"\n[topology]\nname = "ring"\nn = "four"\n'
                   b"[formation]\noffsets = 3\n",
}
JSON_CONTENTS = {"binary": BINARY, "malformed": b'{"n": 3, "edges": [[0, 1],', "empty": b"",
                 "no_keys": b'{"vertices": 3}'}


def _corpus(tmp_path, contents, suffix):
    files = {}
    for kind, data in contents.items():
        f = tmp_path / f"{kind}{suffix}"
        f.write_bytes(data)
        files[kind] = f
    files["missing"] = tmp_path / f"missing{suffix}"
    d = tmp_path / f"folder{suffix}"
    d.mkdir()
    files["directory"] = d
    return files


@pytest.mark.parametrize("command", ["run", "sweep"])
@pytest.mark.parametrize("kind", ["binary", "malformed", "empty", "wrong_types", "missing",
                                  "directory"])
def test_malformed_toml_is_a_one_line_user_error(tmp_path, capsys, command, kind):
    f = _corpus(tmp_path, CONTENTS, ".toml")[kind]
    assert main([command, str(f), "--out", str(tmp_path / "out")]) == 2
    line = _error_line(capsys.readouterr().err, command)
    assert line.startswith(f"optform {command}: error: ")


@pytest.mark.parametrize("suffix, kind", [
    (".json", "binary"), (".json", "malformed"), (".json", "empty"), (".json", "no_keys"),
    (".json", "missing"), (".json", "directory"),
    (".csv", "binary"), (".csv", "missing"), (".csv", "directory"),
    (".npy", "binary"), (".csv", "ragged"),
])
def test_malformed_topology_file_is_a_one_line_user_error(tmp_path, monkeypatch, capsys, suffix,
                                                          kind):
    monkeypatch.chdir(tmp_path)
    contents = dict(JSON_CONTENTS, ragged=b"0,1\n1\n")
    f = _corpus(tmp_path, contents, suffix)[kind]
    assert main(["margins", str(f), "--no-plot"]) == 2
    assert _error_line(capsys.readouterr().err, "margins").startswith("optform margins: error:")


@pytest.mark.parametrize("argv", [
    ["margins", "ring", "--n", "0"],
    ["margins", "ring", "--gain", "-1"],
    ["margins", "ring", "--pinning", "a,b"],
    ["margins", "--sweep-n", "10", "--families", ","],
    ["certify", "--n", "0"],
    ["certify", "--sigma", "2"],
    ["study", "fig99"],
    ["study", "fig1"],
    ["study"],
    ["bench", "nope"],
])
def test_bad_values_are_one_line_user_errors(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)  # default outputs (optform-out/) stay out of the checkout
    assert main(argv) == 2
    _error_line(capsys.readouterr().err, argv[0])


@pytest.mark.parametrize("command", ["run", "demo", "study", "margins", "certify", "sweep",
                                     "bench"])
def test_out_that_is_a_file_is_refused_before_any_work(tmp_path, capsys, command):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    argv = {"run": ["run", FIG07], "demo": ["demo"], "study": ["study", "fig01"],
            "margins": ["margins"], "certify": ["certify"],
            "sweep": ["sweep", str(ROOT / "examples" / "sweep_gain.toml")],
            "bench": ["bench", "margins"]}[command]
    for out in (blocker, blocker / "sub"):
        assert main([*argv, "--out", str(out)]) == 2
        line = _error_line(capsys.readouterr().err, command)
        assert "--out=" in line


# ------------------------------------------------------------------ a corpus of bad scenarios
def _scenario_spec(**changes):
    spec = {"name": "corpus", "horizon": 2.0, "samples": 11, "seed": 1,
            "topology": {"n": 4, "edges": [[0, 1], [1, 2], [2, 3]]},
            "formation": {"offsets": [0, 1, 2, 3], "pinning": 1.0},
            "initial": {"positions": [3, 1, 0, 2]},
            "communication": {"model": "periodic", "period": 0.2}}
    for key, value in changes.items():
        table, _, sub = key.partition("__")
        if sub:
            spec[table] = {**spec[table], sub: value}
        else:
            spec[table] = value
    return spec


#: every malformed value of issue 14 item 1 that a scenario (or a sweep's base) can hold,
#: with the key the one-line message must name
SCENARIO_CORPUS = {
    "samples_float": (_scenario_spec(samples=2.9), "samples=2.9"),
    "samples_string": (_scenario_spec(samples="many"), "samples='many'"),
    "n_float": (_scenario_spec(topology__n=3.7), "topology.n=3.7"),
    "n_string": (_scenario_spec(topology__n="four"), "topology.n='four'"),
    "edges_fractional": (_scenario_spec(topology__edges=[[0.5, 1.9], [1, 2]]), "topology.edges"),
    "edges_quadruples": (_scenario_spec(topology__edges=[[0, 1, 2, 3], [1, 2, 3, 0]]),
                         "topology.edges"),
    "edges_triples": (_scenario_spec(topology__edges=[[0, 1, 2], [1, 2, 3]]), "topology.edges"),
    "edges_scalar": (_scenario_spec(topology__edges=5), "topology.edges=5"),
    "directed_string": (_scenario_spec(topology__directed="false"), "topology.directed"),
    "topology_string": (_scenario_spec(topology="ring"), "topology='ring'"),
    "adjacency_ragged": (_scenario_spec(topology={"adjacency": [[0, 1], [1]]}),
                         "topology.adjacency"),
    "random_reversed": (_scenario_spec(initial={"random": {"low": 5, "high": 1}}),
                        "initial.random"),
    "seed_negative": (_scenario_spec(seed=-1), "seed=-1"),
    "name_int": (_scenario_spec(name=5), "name=5"),
    "name_empty": (_scenario_spec(name=""), "name=''"),
    "name_parent": (_scenario_spec(name="../../x"), "name='../../x'"),
    "name_absolute": (_scenario_spec(name="/abs/path/x"), "name='/abs/path/x'"),
    "name_newline": (_scenario_spec(name="a\nb"), "name="),
    "extrapolate_string": (_scenario_spec(communication__extrapolate="false"),
                           "communication.extrapolate"),
    "offsets_strings": (_scenario_spec(formation__offsets=["0", "1", "2", "3"]),
                        "formation.offsets"),
}


def _toml(spec: dict) -> str:
    from optform.analysis import scenario_to_toml

    return scenario_to_toml(spec)


@pytest.mark.parametrize("kind", list(SCENARIO_CORPUS))
def test_malformed_scenarios_are_one_line_user_errors_naming_the_key(tmp_path, capsys, kind):
    spec, key = SCENARIO_CORPUS[kind]
    f = tmp_path / f"{kind}.toml"
    f.write_text(_toml(spec))
    before = sorted(tmp_path.rglob("*"))
    assert main(["run", str(f), "--out", str(tmp_path / "A" / "B" / "out")]) == 2
    line = _error_line(capsys.readouterr().err, "run")
    assert line.startswith("optform run: error: ") and key in line and str(f) in line, line
    assert sorted(tmp_path.rglob("*")) == before  # nothing written anywhere
