"""``optform run`` refuses bad scenario files with exit code 2 and one line naming the
file and the key, and writes nothing outside ``--out`` whatever the scenario's name
(issue 14 item 1)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from optform._io import output_path
from optform.cli import main
from optform.errors import InvalidParameterError

GOOD = """\
name = "tiny"
horizon = 2.0
samples = 11
[topology]
name = "path"
n = 3
[formation]
offsets = [0, 1, 2]
[initial]
positions = [2, 0, 1]
"""


def _line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("optform run: ")]
    assert len(lines) == 1, err
    return lines[0]


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def test_a_good_file_writes_inside_out(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(GOOD)
    out = tmp_path / "A" / "B" / "out"
    assert main(["run", str(f), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert Path(doc["result"]).parent == out and Path(doc["plot"]).parent == out
    assert {p.name for p in out.iterdir()} == {"tiny.npz", "tiny.json", "tiny.png"}


@pytest.mark.parametrize("name", ["../../x", "/abs/path/x", "a\nb", "..", "sub/x", "x/../../y",
                                  "", " x", "x."])
def test_names_cannot_escape_out(tmp_path, capsys, name):
    escaped = json.dumps(name if not name.startswith("/") else str(tmp_path) + name)
    f = tmp_path / "s.toml"
    f.write_text(GOOD.replace('name = "tiny"', f"name = {escaped}"))
    out = tmp_path / "A" / "B" / "out"
    before = _files(tmp_path)
    assert main(["run", str(f), "--out", str(out)]) == 2
    line = _line(capsys.readouterr().err)
    assert line.startswith("optform run: error: ScenarioError: ") and "name=" in line
    assert _files(tmp_path) == before  # nothing written, not even --out


@pytest.mark.parametrize("edit, names", [
    (("samples = 11", "samples = 2.9"), "samples=2.9"),
    (("n = 3", "n = 3.7"), "topology.n=3.7"),
    (("n = 3", 'n = "four"'), "topology.n='four'"),
    (('name = "path"\nn = 3', 'n = 3\nedges = [[0.5, 1.9], [1, 2]]'), "topology.edges[0]"),
    (('name = "path"\nn = 3', 'n = 3\nedges = [[0, 1]]\ndirected = "false"'),
     "topology.directed='false'"),
    (("positions = [2, 0, 1]", "random = {low = 5, high = 1}"), "initial.random"),
    (("samples = 11", "samples = 11\nseed = -1"), "seed=-1"),
    (('name = "tiny"', "name = 5"), "name=5"),
])
def test_bad_values_are_one_line_user_errors_naming_the_key(tmp_path, capsys, edit, names):
    f = tmp_path / "bad.toml"
    f.write_text(GOOD.replace(*edit, 1))
    assert main(["run", str(f), "--out", str(tmp_path / "out"), "--no-plot"]) == 2
    line = _line(capsys.readouterr().err)
    assert str(f) in line and names in line, line
    assert not (tmp_path / "out").exists()


def test_topology_given_as_a_string(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('topology = "ring"\n' + GOOD.split("[topology]")[0]
                 + "[formation]" + GOOD.split("[formation]")[1])
    assert main(["run", str(f), "--no-plot", "--out", str(tmp_path / "o")]) == 2
    assert "topology='ring' is invalid: expected a table" in _line(capsys.readouterr().err)


def test_output_path_stays_inside_the_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    assert output_path(out, "run1", ".npz") == out / "run1.npz"
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    os.symlink(outside / "victim.npz", out / "trap.npz")
    with pytest.raises(InvalidParameterError, match="resolves outside the output folder"):
        output_path(out, "trap", ".npz")
    for bad in ("../x", "/x", "a\nb", "..", ""):
        with pytest.raises(InvalidParameterError, match="name="):
            output_path(out, bad)


def test_a_planted_symbolic_link_is_refused_before_the_run(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(GOOD)
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.json"
    victim.write_text("precious")
    os.symlink(victim, out / "tiny.json")
    assert main(["run", str(f), "--out", str(out), "--no-plot"]) == 2
    assert "holds a symbolic link" in _line(capsys.readouterr().err)  # any command, any name
    assert victim.read_text() == "precious" and not (out / "tiny.npz").exists()
    # the name check behind it: a link under the very name the run writes
    from optform._io import output_path
    from optform.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="resolves outside the output folder"):
        output_path(out, "tiny", ".json")
