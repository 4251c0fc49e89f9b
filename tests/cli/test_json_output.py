"""``--json`` prints exactly one valid JSON document (RFC 8259: no NaN or Infinity) for
every command, and ``optform bench`` wraps a script's output into one document.

Some tests replace a command's module function (``optform.cli._run.command``) or the
bench's helpers (``optform.cli._bench``) on purpose: they test what ``optform`` does
with a command's outcome and with output written behind its back."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from optform.cli import Outcome, _args, _bench, _run, main, to_json
from optform.cli._bench import split_json

ROOT = Path(__file__).resolve().parents[2]


def strict(text: str):
    """Parse exactly one JSON document, refusing NaN and Infinity (as JavaScript does)."""
    def refuse(name):
        raise AssertionError(f"{name} is not valid JSON")

    return json.loads(text, parse_constant=refuse)


def test_to_json_maps_non_finite_numbers_to_strings():
    import numpy as np

    doc = strict(to_json({"a": float("nan"), "b": [np.inf, -np.inf], "c": np.float64(2.5),
                          "d": np.array([1, 2]), "e": {"f": np.nan}}))
    assert doc == {"a": "nan", "b": ["inf", "-inf"], "c": 2.5, "d": [1, 2], "e": {"f": "nan"}}
    assert float(doc["b"][0]) == float("inf")  # the strings read back with float()


def test_results_the_cli_and_the_studies_write_json_alike(tmp_path):
    """One encoder: a study's .json file, a result's to_json() and --json documents
    carry numpy values and non-finite numbers the same way."""
    import numpy as np

    from optform.analysis import margins
    from optform.graphs import ring
    from studies._common import write_outputs

    numbers = {"nan": np.float64("nan"), "arr": np.arange(3), "inf": [np.inf, -np.inf],
               7: np.bool_(True), "plain": 0.5}
    write_outputs("encoded", tmp_path, numbers)
    text = (tmp_path / "encoded.json").read_text()
    assert strict(text) == {"nan": "nan", "arr": [0, 1, 2], "inf": ["inf", "-inf"], "7": True,
                            "plain": 0.5, "files": {"json": str(tmp_path / "encoded.json")}}
    assert text == to_json(strict(text))  # the same layout as every --json document
    m = margins(ring(4), gain=0.5)
    assert m.to_json() == to_json(m.to_dict())


def test_split_json_finds_documents_between_text():
    docs, rest = split_json('{"a": NaN}\nprogress 1/2\n[1, 2] {"b": {"c": 3}}\n{broken\n')
    assert docs == [{"a": pytest.approx(float("nan"), nan_ok=True)}, [1, 2], {"b": {"c": 3}}]
    assert rest == "progress 1/2\n{broken\n"


@pytest.mark.parametrize("argv", [
    ["study", "--list"],
    ["margins", "ring", "--n", "6", "--no-plot"],
    ["margins", "ring", "--n", "5", "--pinning", "zeros", "--no-plot"],
    ["margins", "--sweep-n", "10,20", "--families", "ring,star", "--no-plot"],
    ["run", str(ROOT / "examples" / "fig01_periodic.toml"), "--no-plot"],
    ["sweep", str(ROOT / "examples" / "sweep_gain.toml"), "--quiet"],
    ["certify", "--trials", "1", "--horizon", "5"],
    ["study", "fig02", "--quick"],
])
def test_every_json_output_is_one_strict_document(tmp_path, capsys, argv):
    rc = main([*argv, "--json", "--out", str(tmp_path)])
    assert rc in (0, 1, 3)
    out = capsys.readouterr().out
    doc = strict(out)
    assert isinstance(doc, dict) and doc


def test_stray_prints_under_json_go_to_stderr(monkeypatch, capsys):
    """What a command prints on stdout is not part of the document (nothing parses it):
    under --json it goes to stderr, and the document is the command's outcome."""
    def noisy(args):
        print("a banner from a solver")
        print(json.dumps({"value": 1.0}))
        return Outcome(document={"value": float("inf")}, text="not under --json")

    monkeypatch.setattr(_run, "command", noisy)
    assert main(["run", "x.toml", "--json"]) == 0
    cap = capsys.readouterr()
    assert strict(cap.out) == {"value": "inf"}
    assert "a banner from a solver" in cap.err and '{"value": 1.0}' in cap.err
    assert "not under --json" not in cap.out + cap.err
    assert main(["run", "x.toml"]) == 0  # without --json: the prints, then the text
    assert capsys.readouterr().out == 'a banner from a solver\n{"value": 1.0}\nnot under --json\n'


def test_an_outcome_without_a_document_is_its_exit_code(monkeypatch, capsys):
    monkeypatch.setattr(_run, "command", lambda args: Outcome(exit_code=1, messages=("why",)))
    assert main(["run", "x.toml", "--json"]) == 1
    cap = capsys.readouterr()
    assert strict(cap.out) == {"exit_code": 1} and cap.err == "why\n"


# ------------------------------------------------------------------ bench
FAKE = '''
import argparse, json, sys
ap = argparse.ArgumentParser()
ap.add_argument("--json", action="store_true")
ap.add_argument("--quick", action="store_true")
ap.add_argument("--rc", type=int, default=0)
a = ap.parse_args()
print("# progress", file=sys.stderr)
if a.json:
    print(json.dumps({"title": "t1", "rows": [{"ratio": float("nan")}]}))
    print("a line of text")
    print(json.dumps({"title": "t2", "quick": a.quick, "best": float("inf")}))
else:
    print("table")
sys.exit(a.rc)
'''


@pytest.fixture
def fake_bench(tmp_path, monkeypatch):
    folder = tmp_path / "benchmarks"
    folder.mkdir()
    (folder / "bench_fake.py").write_text(FAKE)
    (folder / "bench_needs.py").write_text("import optform_missing_optional_module\n")
    monkeypatch.setattr(_bench, "benchmarks_dir", lambda: folder)
    monkeypatch.setattr(_bench, "bench_names", lambda: ["fake", "needs"])
    return folder


def test_bench_json_is_one_document(fake_bench, capsys):
    assert main(["bench", "fake", "--quick", "--json"]) == 0
    cap = capsys.readouterr()
    doc = strict(cap.out)
    assert doc["benchmark"] == "fake" and doc["exit_code"] == 0
    assert doc["documents"] == [{"title": "t1", "rows": [{"ratio": "nan"}]},
                                {"title": "t2", "quick": True, "best": "inf"}]
    assert "a line of text" in cap.err


def test_bench_passes_unknown_options_and_its_exit_code(fake_bench, capsys):
    assert main(["bench", "fake", "--rc", "1"]) == 1
    assert capsys.readouterr().out == "table\n"


@pytest.mark.parametrize("as_json, suffix", [(True, "json"), (False, "txt")])
def test_bench_out_is_honoured(fake_bench, tmp_path, capsys, as_json, suffix):
    out = tmp_path / "bench-out"
    assert main(["bench", "fake", "--out", str(out), *(["--json"] if as_json else [])]) == 0
    written = (out / f"bench_fake.{suffix}").read_text()
    stdout = capsys.readouterr().out
    assert written == stdout
    if as_json:
        strict(written)


def test_bench_missing_extra_says_which(fake_bench, monkeypatch, capsys):
    monkeypatch.setitem(_args.OPTIONAL_MODULES, "optform_missing_optional_module", "bench")
    assert main(["bench", "needs"]) == 2
    err = capsys.readouterr().err
    assert "needs optform_missing_optional_module" in err
    assert "pip install 'optform[bench]'" in err


def test_optional_modules_belong_to_the_extras_they_name():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    for module, extra in _args.OPTIONAL_MODULES.items():
        if extra is None:
            continue
        names = {re.split(r"[\[<>=~; ]", r)[0].lower() for r in extras[extra]}
        assert module in names or (module == "distributed" and "dask" in names), module


def test_the_assignment_benchmark_needs_the_bench_extra():
    # bench checks the script's imports against OPTIONAL_MODULES before it runs it
    import ast

    tree = ast.parse((ROOT / "benchmarks" / "bench_assignment.py").read_text())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                for a in n.names} | {n.module.split(".")[0] for n in ast.walk(tree)
                                     if isinstance(n, ast.ImportFrom) and n.module}
    assert {"lap", "ortools"} <= imported
    assert _args.OPTIONAL_MODULES["lap"] == _args.OPTIONAL_MODULES["ortools"] == "bench"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["engine", "margins", "trigger"])
def test_real_benchmarks_json(name, capsys):
    rc = main(["bench", name, "--quick", "--json"])
    doc = strict(capsys.readouterr().out)
    assert rc == 0 and doc["exit_code"] == 0 and doc["documents"]


def test_output_behind_pythons_back_cannot_break_the_document(tmp_path):
    """C libraries and child processes write to file descriptor 1 directly."""
    import subprocess
    import sys

    code = (
        "import os, subprocess, sys, optform.cli as c, optform.cli._run as r\n"
        "def noisy(args):\n"
        "    os.write(1, b'C-level banner\\n')\n"
        "    subprocess.run([sys.executable, '-c', 'print(\"child output\")'], check=True)\n"
        "    print('a stray print')\n"
        "    return c.Outcome(document={'ok': True})\n"
        "r.command = noisy\n"
        "sys.exit(c.main(['run', 'x.toml', '--json']))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert strict(proc.stdout) == {"ok": True}
    assert all(s in proc.stderr for s in ("C-level banner", "child output", "a stray print"))
