"""``optform sweep FILE``: configure/run contract, table and JSON output, exit codes.

The command module (``optform.cli._sweep``) is called on purpose on arguments parsed by
the sweep's own argument definitions (not the whole ``optform`` parser), and its
outcome rendered as ``optform`` renders it (:func:`run_command`)."""

from __future__ import annotations

import argparse
import csv
import json
import textwrap
from pathlib import Path

import pytest

from optform.cli import _sweep
from optform.cli._args import configure_sweep
from optform.cli._render import render
from optform.errors import ScenarioError
from optform.sweep import ResultStore, load_design

DESIGN = textwrap.dedent("""
    [sweep]
    name = "cli"
    seeds = 2

    [base]
    horizon = 5.0
    gain = 0.5
    samples = 51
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

    [parameters]
    "communication.period" = PERIODS
    """)


def _parse(argv, out=None, as_json=False):
    """The sweep command's arguments; ``--out`` (added by the top-level CLI) defaults to
    the folder of ``--db``, since every output must lie inside ``--out``."""
    p = argparse.ArgumentParser()
    configure_sweep(p)
    args = p.parse_args(argv)
    if out is None and args.db is not None:
        out = Path(args.db).parent
    args.json, args.out = as_json, out  # added by the top-level CLI
    return args


def run_command(args) -> int:
    """Run the sweep command on ``args`` and render its outcome (text, or the JSON
    document under ``args.json``) as ``optform`` does; the exit code."""
    return render(_sweep.command(args), args.json)


def _design(tmp_path, periods="[0.3, 0.7]"):
    f = tmp_path / "d.toml"
    f.write_text(DESIGN.replace("PERIODS", periods))
    return f


def test_json_output_and_csv(tmp_path, capsys):
    f = _design(tmp_path)
    args = _parse([str(f), "--db", str(tmp_path / "r.sqlite"), "--csv",
                   str(tmp_path / "r.csv"), "--quiet"], as_json=True)
    assert run_command(args) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["total"], info["ok"], info["failed"], info["executor"]) == (4, 4, 0, "serial")
    with open(tmp_path / "r.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(r["key"] for r in rows) == sorted(c.key for c in load_design(f).cases())
    # 4 vehicles, floor(5 / tau) surfacings each (zero-order hold, [P] Fig 1)
    assert sorted(int(r["surfacings"]) for r in rows) == [28, 28, 64, 64]


def test_default_db_under_out_and_rerun_skips(tmp_path, capsys):
    f = _design(tmp_path)
    assert run_command(_parse([str(f), "--quiet"], out=tmp_path / "o")) == 0
    assert (tmp_path / "o" / "cli.sqlite").is_file()
    capsys.readouterr()
    assert run_command(_parse([str(f), "--quiet"], out=tmp_path / "o")) == 0
    text = capsys.readouterr().out
    assert "skipped" in text and "4" in text.split("skipped")[1].split("\n")[0]


def test_failed_cases_give_exit_code_1_and_retry(tmp_path, capsys):
    f = _design(tmp_path, "[0.3, -1.0]")
    db = tmp_path / "r.sqlite"
    assert run_command(_parse([str(f), "--db", str(db), "--quiet", "--executor", "processes",
                               "--workers", "2", "--batch", "1"])) == 1
    capsys.readouterr()
    assert run_command(_parse([str(f), "--db", str(db), "--quiet", "--retry-failed"],
                              as_json=True)) == 1
    assert json.loads(capsys.readouterr().out)["ran"] == 2  # only the failed cases ran again
    with ResultStore(db) as st:
        assert st.counts() == {"ok": 2, "failed": 2}


def test_progress_goes_to_stderr(tmp_path, capsys):
    f = _design(tmp_path)
    run_command(_parse([str(f), "--db", str(tmp_path / "r.sqlite")]))
    cap = capsys.readouterr()
    assert "[sweep cli] 4/4 cases" in cap.err and "cases/s" in cap.err
    assert "[sweep" not in cap.out and "total" in cap.out


def test_bad_inputs(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        run_command(_parse([str(tmp_path / "none.toml")]))
    f = tmp_path / "bad.toml"
    f.write_text(DESIGN.replace('"communication.period" = PERIODS', '"communication.perod" = [1]'))
    with pytest.raises(ScenarioError, match="'communication.perod' does not exist"):
        run_command(_parse([str(f), "--db", str(tmp_path / "r.sqlite")]))
    p = argparse.ArgumentParser()
    configure_sweep(p)
    with pytest.raises(SystemExit):
        p.parse_args([str(f), "--executor", "threads"])


def test_exit_codes(tmp_path, monkeypatch, capsys):
    from optform.sweep import SweepInterruptedError
    from optform.sweep._run import run as real_run

    f = _design(tmp_path)
    db = tmp_path / "r.sqlite"
    assert run_command(_parse([str(f), "--db", str(db), "--quiet"])) == 0
    assert run_command(_parse([str(f), "--db", str(db), "--quiet"])) == 0  # all stored: still 0

    def interrupted(*a, **kw):  # e.g. the dask scheduler died after two rows
        s = real_run(*a, **kw)
        raise SweepInterruptedError("the dask scheduler stopped answering", s)

    monkeypatch.setattr(_sweep, "run_sweep", interrupted)
    capsys.readouterr()
    assert run_command(_parse([str(f), "--db", str(tmp_path / "i.sqlite"), "--quiet"],
                              as_json=True)) == 1
    cap = capsys.readouterr()
    assert "optform sweep: the dask scheduler stopped answering" in cap.err
    assert json.loads(cap.out)["interrupted"]

    def ctrl_c(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(_sweep, "run_sweep", ctrl_c)
    assert run_command(_parse([str(f), "--db", str(db), "--quiet"])) == 130
    assert "run again to resume" in capsys.readouterr().err


def test_help_documents_exit_status_and_fault_options():
    p = argparse.ArgumentParser()
    configure_sweep(p)
    text = p.format_help()
    for fragment in ("exit status", "0  every case", "1  some case failed", "2  user error",
                     "--case-timeout", "--isolate", "--max-cases", "--retry-failed"):
        assert fragment in text, fragment
