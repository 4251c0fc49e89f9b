"""Every reproducer of issue 23 (hostile input, round three), through the command line.

Each case writes its own hostile files into a fresh folder and runs one ``optform``
command on them. Each must end as the issue says: exit code 2 (or the correct result,
where there is one), exactly one line on stderr, no traceback, within
``TIME_BOUND`` seconds, nothing written outside ``--out``, and the content of no file
echoed. The cases run in this process (``optform.cli.main``, whose return value is the
console script's exit status) under an alarm, except the closed-pipe cases, which need
a real pipe and a real process.
"""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from optform.cli import main

ROOT = Path(__file__).resolve().parents[2]
#: seconds each case may take (the issue's bound), start-up included for the processes
TIME_BOUND = 5.0

SCENARIO = """name = "hostile"
horizon = 1.0
samples = 11
[topology]
name = "ring"
n = 4
[formation]
offsets = [0, 1, 2, 3]
[initial]
positions = [3, 1, 0, 2]
[communication]
model = "periodic"
period = 0.2
"""

DESIGN = """[sweep]
name = "hostile"
seeds = 1
[base]
horizon = 1.0
samples = 11
[base.topology]
name = "ring"
n = 4
[base.formation]
offsets = [0, 1, 2, 3]
[base.initial]
positions = [3, 1, 0, 2]
[base.communication]
model = "periodic"
period = 0.2
[parameters]
gain = [0.5, 1.0]
"""

#: a secret in a file the user did not mean to show (the leak of issue 23)
SECRET = "hunter2-secret-field"


def _write(d: Path, name: str, content) -> Path:
    f = d / name
    if isinstance(content, bytes):
        f.write_bytes(content)
    else:
        f.write_text(content)
    return f


def _npy_header_only(d: Path, name: str, shape) -> Path:
    """An ``.npy`` of a few hundred bytes whose header declares ``shape`` (no data)."""
    header = f"{{'descr': '<f8', 'fortran_order': False, 'shape': {tuple(shape)!r}, }}"
    header += " " * ((64 - (10 + len(header) + 1) % 64) % 64) + "\n"
    data = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode()
    return _write(d, name, data + bytes(193 - len(data)) if len(data) < 193 else data)


def _sparse_file(d: Path, name: str, size: int, head: bytes = b"") -> Path:
    """A file of ``size`` bytes that takes no room on disk (a hole after ``head``)."""
    f = d / name
    with open(f, "wb") as fh:
        fh.write(head)
        fh.truncate(size)
    return f


def _fifo(d: Path, name: str) -> Path:
    f = d / name
    os.mkfifo(f)
    return f


def _toml(d: Path, name: str, text: str) -> Path:
    return _write(d, name, text)


# ---------------------------------------------------------------- the cases
# Each maker gets (folder, out) and returns the argv; "rc" is the expected exit code.
def _certify_n1(d, out):
    return ["certify", "--n", "1", "--trials", "2", "--out", str(out)]


def _toml_n_digits(d, out):
    f = _toml(d, "n20.toml", SCENARIO.replace("n = 4", "n = 99999999999999999999"))
    return ["run", str(f), "--out", str(out)]


def _toml_n_tera(d, out):
    f = _toml(d, "n12.toml", SCENARIO.replace("n = 4", "n = 1000000000000"))
    return ["run", str(f), "--out", str(out)]


def _margins_n_tera(d, out):
    return ["margins", "ring", "--n", "1000000000000", "--out", str(out)]


def _json_n_tera(d, out):
    f = _write(d, "tera.json", json.dumps({"n": 1000000000000, "edges": []}))
    return ["margins", str(f), "--out", str(out)]


def _random_overflow(d, out):
    f = _toml(d, "wide.toml", SCENARIO.replace("positions = [3, 1, 0, 2]",
                                                "random = {low = -1e308, high = 1e308}"))
    return ["run", str(f), "--out", str(out)]


def _nested_arrays(d, out):
    f = _toml(d, "deep.toml", SCENARIO.replace("[3, 1, 0, 2]", "[" * 5000))
    return ["run", str(f), "--out", str(out)]


def _nested_tables(d, out):
    f = _toml(d, "deept.toml", SCENARIO.replace(
        "positions = [3, 1, 0, 2]", "positions = " + "{a = " * 3000 + "1" + "}" * 3000))
    return ["run", str(f), "--out", str(out)]


def _json_nested(d, out):
    f = _write(d, "deep.json", "[" * 100_000 + "]" * 100_000)
    return ["margins", str(f), "--out", str(out)]


def _json_n_5000_digits(d, out):
    f = _write(d, "digits.json", '{"n": ' + "9" * 5000 + ', "edges": []}')
    return ["margins", str(f), "--out", str(out)]


def _npy_tera(d, out):
    return ["margins", str(_npy_header_only(d, "tera.npy", (10**6, 10**6))), "--out", str(out)]


def _npy_giga(d, out):
    return ["margins", str(_npy_header_only(d, "giga.npy", (30000, 30000))), "--out", str(out)]


def _json_n_1e8(d, out):
    f = _write(d, "e8.json", json.dumps({"n": 100_000_000, "edges": [[0, 1]]}))
    return ["margins", str(f), "--out", str(out)]


def _sweep_n_rgg(d, out):
    return ["margins", "--sweep-n", "10000000", "--families", "rgg", "--out", str(out)]


def _certify_ring_1e5(d, out):
    return ["certify", "--topology", "ring", "--n", "100000", "--out", str(out)]


def _sweep_db_fifo(d, out):
    out.mkdir(parents=True)
    f = _write(d, "d.toml", DESIGN)
    return ["sweep", str(f), "--db", str(_fifo(out, "r.sqlite")), "--out", str(out), "--quiet"]


def _certify_trials(d, out):
    return ["certify", "--trials", "1000000000", "--no-search", "--no-lmi", "--out", str(out)]


def _initial_colour(d, out):
    f = _toml(d, "colour.toml", SCENARIO.replace("positions = [3, 1, 0, 2]",
                                                 'positions = [3, 1, 0, 2]\ncolour = "red"'))
    return ["run", str(f), "--out", str(out)]


def _initial_misnested(d, out):
    f = _toml(d, "nest.toml", SCENARIO.replace(
        "positions = [3, 1, 0, 2]",
        'positions = [3, 1, 0, 2]\ncommunication = {model = "periodic", period = 0.1}'))
    return ["run", str(f), "--out", str(out)]


def _offsets_without_periods(d, out):
    return ["margins", "ring", "--n", "4", "--offsets", "0,1,2,3", "--out", str(out)]


def _sweep_workers_serial(d, out):
    f = _write(d, "d.toml", DESIGN)
    return ["sweep", str(f), "--workers", "7", "--out", str(out), "--quiet"]


def _csv_link_to_a_system_file(d, out):
    system = _write(d, "passwd", f"{SECRET}:x:0:0:root:/root:/bin/sh\n")
    link = d / "x.csv"
    link.symlink_to(system)
    return ["margins", str(link), "--out", str(out)]


def _sweep_csv_outside(d, out):
    f = _write(d, "d.toml", DESIGN)
    return ["sweep", str(f), "--out", str(out), "--csv", str(d / "elsewhere" / "x.csv"),
            "--quiet"]


def _sweep_db_outside(d, out):
    f = _write(d, "d.toml", DESIGN)
    return ["sweep", str(f), "--out", str(out), "--db", str(d / "elsewhere" / "x.sqlite"),
            "--quiet"]


def _sweep_db_not_sqlite(d, out):
    out.mkdir(parents=True)
    _write(out, "r.sqlite", f"{SECRET} this is not a database\n")
    f = _write(d, "d.toml", DESIGN)
    return ["sweep", str(f), "--db", "r.sqlite", "--out", str(out), "--quiet"]


def _argparse_error_json(d, out):
    return ["margins", "ring", "--n", "x", "--json", "--out", str(out)]


def _margin_warning(d, out):
    f = _toml(d, "unstable.toml", SCENARIO.replace('name = "hostile"', 'name = "unstable"\n'
                                                   'gain = 2.0').replace("0.2", "0.3"))
    return ["run", str(f), "--out", str(out), "--no-plot"]


def _scenario_300mb(d, out):
    return ["run", str(_sparse_file(d, "big.toml", 300 * 2**20, SCENARIO.encode())),
            "--out", str(out)]


def _csv_32mb(d, out):
    return ["margins", str(_sparse_file(d, "big.csv", 32 * 2**20, b"0,1\n1,0\n")),
            "--out", str(out)]


def _directed_string(d, out):
    f = _toml(d, "dir.toml", SCENARIO.replace('name = "ring"\nn = 4',
                                              'n = 4\nedges = [[0, 1], [1, 2], [2, 3]]\n'
                                              'directed = "false"'))
    return ["run", str(f), "--out", str(out)]


def _scenario_fifo(d, out):
    return ["run", str(_fifo(d, "s.toml")), "--out", str(out)]


def _scenario_device(d, out):
    link = d / "zero.toml"
    link.symlink_to("/dev/zero")
    return ["run", str(link), "--out", str(out)]


def _topology_device(d, out):
    return ["margins", "/dev/zero", "--out", str(out)]


def _design_fifo(d, out):
    return ["sweep", str(_fifo(d, "d.toml")), "--out", str(out)]


CASES = {
    # exit 70 on user input
    "certify-n1": (_certify_n1, 2),
    "toml-n-20-digits": (_toml_n_digits, 2),
    "toml-n-1e12": (_toml_n_tera, 2),
    "margins-n-1e12": (_margins_n_tera, 2),
    "json-n-1e12": (_json_n_tera, 2),
    "random-width-overflows": (_random_overflow, 2),
    "toml-5000-nested-arrays": (_nested_arrays, 2),
    "toml-3000-nested-tables": (_nested_tables, 2),
    "json-100000-nested": (_json_nested, 2),
    "json-n-5000-digits": (_json_n_5000_digits, 2),
    "npy-header-1e6-squared": (_npy_tera, 2),
    "npy-header-30000-squared": (_npy_giga, 2),
    "json-n-1e8-one-edge": (_json_n_1e8, 2),
    "margins-sweep-n-1e7-rgg": (_sweep_n_rgg, 2),
    "certify-ring-1e5": (_certify_ring_1e5, 2),
    # hangs
    "sweep-db-fifo": (_sweep_db_fifo, 2),
    "certify-trials-1e9": (_certify_trials, 2),
    "scenario-fifo": (_scenario_fifo, 2),
    "design-fifo": (_design_fifo, 2),
    "scenario-dev-zero": (_scenario_device, 2),
    "topology-dev-zero": (_topology_device, 2),
    # accepted and ignored
    "initial-unknown-key": (_initial_colour, 2),
    "initial-misnested-communication": (_initial_misnested, 2),
    "margins-offsets-without-periods": (_offsets_without_periods, 2),
    "sweep-workers-with-serial": (_sweep_workers_serial, 2),
    # leak
    "csv-linked-to-a-system-file": (_csv_link_to_a_system_file, 2),
    "db-not-sqlite-is-not-quoted": (_sweep_db_not_sqlite, 2),
    # paths
    "sweep-csv-outside-out": (_sweep_csv_outside, 2),
    "sweep-db-outside-out": (_sweep_db_outside, 2),
    # command line
    "argparse-error-under-json": (_argparse_error_json, 2),
    # docs/guarantees.md claims
    "scenario-300MB": (_scenario_300mb, 2),
    "csv-32MB": (_csv_32mb, 2),
    "directed-is-a-string": (_directed_string, 2),
}


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout(f"more than {TIME_BOUND} s")


def _tree(d: Path, out: Path) -> list[str]:
    """Every path under ``d`` outside ``out`` (what a command may not change)."""
    return sorted(str(p) for p in d.rglob("*") if not p.is_relative_to(out))


@pytest.mark.parametrize("case", list(CASES))
def test_reproducer(case, tmp_path, monkeypatch, capsys):
    make, rc = CASES[case]
    d = tmp_path / "in"
    d.mkdir()
    out = tmp_path / "out"
    argv = make(d, out)
    monkeypatch.chdir(tmp_path)  # default outputs (optform-out/) would land here
    before = _tree(tmp_path, out)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, TIME_BOUND)
    t0 = time.perf_counter()
    try:
        got = main(argv)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    elapsed = time.perf_counter() - t0
    cap = capsys.readouterr()
    assert got == rc, (got, cap.err)
    assert elapsed < TIME_BOUND
    assert "Traceback" not in cap.err and "Traceback" not in cap.out
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1, cap.err
    command = argv[0]
    assert lines[0].startswith(f"optform {command}: {'error' if rc == 2 else 'warning'}: "), \
        lines[0]
    assert SECRET not in cap.err + cap.out  # never the content of a file
    assert _tree(tmp_path, out) == before  # nothing written outside --out
    if "--json" in argv:
        doc = json.loads(cap.out)  # one JSON document, for argparse errors too
        assert doc["error"]["exit_code"] == 2 and "--n" in doc["error"]["message"]


def test_an_out_of_margin_warning_is_one_line_naming_the_scenario(tmp_path):
    """A run outside its margin warns in one line that names the scenario and the
    margin (it printed optform's source path and source line). In a process: pytest
    records warnings, a user sees them printed."""
    argv = _margin_warning(tmp_path, tmp_path / "out")
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "optform.cli", *argv], capture_output=True,
                       text=True, cwd=tmp_path, timeout=120)
    assert p.returncode == 0, p.stderr
    assert time.perf_counter() - t0 < 4 * TIME_BOUND  # a process on a loaded machine
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("optform run: warning: MarginWarning: ")
    assert "scenario 'unstable'" in lines[0] and "tau* = 0.2 s" in lines[0], lines[0]
    assert "/optform/" not in p.stderr and ".py" not in p.stderr  # no internal path


def test_every_case_names_what_it_refuses(tmp_path, monkeypatch, capsys):
    """The one line names the file (for file inputs) and, for sizes, the estimate and the
    override; for a malformed document, the line and column."""
    monkeypatch.chdir(tmp_path)
    d = tmp_path / "in"
    d.mkdir()
    out = tmp_path / "out"
    expect = {
        "toml-5000-nested-arrays": ("deep.toml: line 10, column ", "NESTING_LIMIT"),
        "json-n-5000-digits": ("digits.json: line 1, column 7", "INTEGER_DIGITS_LIMIT"),
        "json-n-1e8-one-edge": ("e8.json", "VEHICLE_LIMIT", "--allow-large"),
        "npy-header-30000-squared": ("giga.npy", "6.71 GiB", "INPUT_BYTES_LIMIT",
                                     "--allow-large"),
        "certify-trials-1e9": ("MONTE_CARLO_WORK_LIMIT", "--allow-large"),
        "scenario-300MB": ("big.toml", "300 MiB", "INPUT_BYTES_LIMIT", "--allow-large"),
        "sweep-db-fifo": ("r.sqlite", "FIFO"),
        "sweep-csv-outside-out": ("outside", "--allow-outside"),
        "csv-linked-to-a-system-file": ("x.csv: line 1, column 1",),
    }
    for case, fragments in expect.items():
        sub = d / case
        sub.mkdir()
        main(CASES[case][0](sub, out / case))
        err = capsys.readouterr().err
        for fragment in fragments:
            assert fragment in err, (case, fragment, err)


@pytest.mark.parametrize("argv", [["study", "--list", "--json"],
                                  ["margins", "ring", "--n", "10", "--json", "--no-plot"],
                                  ["margins", "ring", "--n", "10", "--no-plot"]])
def test_a_closed_pipe_ends_quietly(argv, tmp_path):
    """``optform ... | head -1``: the reader is gone before optform writes; the command
    ends with the conventional status 141 (128 + SIGPIPE) and nothing on stderr (it
    was a BrokenPipeError traceback and exit code 1, which means REFUTED)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "optform.cli", *argv], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader leaves before anything is written
    err = proc.stderr.read().decode()
    rc = proc.wait(timeout=60)
    assert rc == 141 and err == "", (rc, err)
    assert time.perf_counter() - t0 < 4 * TIME_BOUND  # a process on a loaded machine


def test_an_interrupted_sweep_under_json_prints_a_useful_document(tmp_path, monkeypatch,
                                                                     capsys):
    """Ctrl-C in a sweep under ``--json``: exit 130 and one document saying what is
    stored and how to resume (it was only ``{"exit_code": 130}``)."""
    from optform.cli import _sweep  # the sweep command's call of optform.sweep.run

    f = _write(tmp_path, "d.toml", DESIGN)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(_sweep, "run_sweep", interrupted)
    assert main(["sweep", str(f), "--out", str(tmp_path / "out"), "--json"]) == 130
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert doc["exit_code"] == 130 and doc["sweep"] == "hostile" and "resume" in doc
    assert doc["db"].endswith("hostile.sqlite") and doc["total"] == 2
    assert "Traceback" not in cap.err


def test_an_interrupt_elsewhere_under_json_is_an_error_document(monkeypatch, capsys):
    from optform.cli import _demo  # the demo command's function

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(_demo, "command", interrupted)
    assert main(["demo", "--json"]) == 130
    doc = json.loads(capsys.readouterr().out)
    assert doc["error"]["type"] == "KeyboardInterrupt" and doc["error"]["exit_code"] == 130


def test_the_case_list_covers_the_issue():
    assert len(CASES) >= 33


@pytest.mark.parametrize("command", ["run", "demo", "study", "margins", "certify", "sweep",
                                     "bench"])
def test_a_symbolic_link_in_out_that_leads_outside_is_refused_before_any_work(
        command, tmp_path, monkeypatch, capsys):
    """Every command writes inside --out: a link planted there (under any name, at any
    depth) that leads outside is refused before anything runs, the target untouched."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    (out / "deeper").mkdir(parents=True)
    victim = _write(tmp_path, "victim.txt", "precious")
    (out / "deeper" / "anything.png").symlink_to(victim)
    scenario = _write(tmp_path, "s.toml", SCENARIO)
    design = _write(tmp_path, "d.toml", DESIGN)
    argv = {"run": ["run", str(scenario)], "demo": ["demo"], "study": ["study", "fig01"],
            "margins": ["margins", "--sweep-n", "4", "--families", "ring"],
            "certify": ["certify"], "sweep": ["sweep", str(design)],
            "bench": ["bench", "margins"]}[command]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds a symbolic link" in err and len(err.strip().splitlines()) == 1, err
    assert victim.read_text() == "precious"
    assert sorted(p.name for p in out.rglob("*")) == ["anything.png", "deeper"]


def test_db_and_csv_are_taken_inside_out_and_allow_outside_lifts_it(tmp_path, monkeypatch,
                                                                    capsys):
    monkeypatch.chdir(tmp_path)
    design = _write(tmp_path, "d.toml", DESIGN)
    out = tmp_path / "out"
    assert main(["sweep", str(design), "--out", str(out), "--db", "r.sqlite", "--csv",
                 "sub/r.csv", "--quiet"]) == 0
    assert (out / "r.sqlite").is_file() and (out / "sub" / "r.csv").is_file()
    elsewhere = tmp_path / "elsewhere"
    assert main(["sweep", str(design), "--out", str(out), "--db", str(elsewhere / "r.sqlite"),
                 "--csv", str(elsewhere / "r.csv"), "--quiet", "--allow-outside"]) == 0
    assert (elsewhere / "r.sqlite").is_file() and (elsewhere / "r.csv").is_file()
    capsys.readouterr()
