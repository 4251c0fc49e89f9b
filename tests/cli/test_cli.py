"""The command line: run, study, demo (smoke tests against files they write)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from optform.cli import main, resolve_study, study_names
from optform.errors import UnknownNameError


def test_run_writes_result_and_json(tmp_path, capsys):
    toml = tmp_path / "s.toml"
    toml.write_text('name = "t"\nhorizon = 3.0\n[topology]\nname = "ring"\nn = 4\n'
                    '[formation]\noffsets = [0, 1, 2, 3]\n[initial]\nrandom = {low = -1, high = 1}\n'
                    '[communication]\nmodel = "individual"\nperiods = [0.3, 0.4, 0.5, 0.6]\n')
    assert main(["run", str(toml), "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["summary"]["surfacings"] > 0
    assert (tmp_path / "t.npz").exists() and (tmp_path / "t.png").exists()


def test_run_bad_file_is_a_clear_error(tmp_path, capsys):
    toml = tmp_path / "bad.toml"
    toml.write_text('[topology]\nname = "ring"\nn = 4\n[formation]\noffsets = [0, 1, 2, 3]\n'
                    'colour = "red"\n[initial]\npositions = [0, 0, 0, 0]\n')
    assert main(["run", str(toml)]) == 2
    assert "formation.colour is not a known key" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["fig01_common_period", "fig02_surfacing_timeline",
                                  "fig07_kinematic"])
def test_foundation_studies_write_png_and_json(tmp_path, name):
    assert name in study_names()
    assert main(["study", name, "--quick", "--out", str(tmp_path)]) == 0
    numbers = json.loads((tmp_path / f"{name}.json").read_text())
    assert (tmp_path / f"{name}.png").stat().st_size > 1000
    assert "agreement" in numbers


def test_unknown_study(capsys):
    assert main(["study", "fig99"]) == 2
    assert "fig99" in capsys.readouterr().err


def test_study_names_by_prefix():
    assert resolve_study("fig01") == "fig01_common_period"
    assert resolve_study("fig01_common_period") == "fig01_common_period"
    assert resolve_study("audit_l") == "audit_lyapunov"
    with pytest.raises(UnknownNameError, match="ambiguous.*fig11_dfj_vs_paper.*fig17_hexagon"):
        resolve_study("fig1")
    with pytest.raises(UnknownNameError, match="not known"):
        resolve_study("")


def test_study_list(capsys):
    assert main(["study", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == study_names()
    assert any(ln.startswith("fig07_kinematic") and "Fig 7" in ln for ln in lines)


def test_study_by_prefix_runs(tmp_path):
    assert main(["study", "fig02", "--quick", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "fig02_surfacing_timeline.png").exists()


def test_sweep_study_options_reach_the_study_and_are_refused_elsewhere(tmp_path, capsys,
                                                                       monkeypatch):
    import importlib

    from optform.cli._study import studies_package  # where the studies are imported from

    mod = importlib.import_module(f"{studies_package().__name__}.sweep_trigger_tradeoff")
    seen = {}
    monkeypatch.setattr(mod, "main", lambda out_dir, quick=False, seeds=None, resume=False,
                        executor=None, workers=None: seen.update(
                            seeds=seeds, resume=resume, executor=executor, workers=workers)
                        or {})
    assert main(["study", "sweep_trigger", "--quick", "--resume", "--seeds", "3",
                 "--executor", "processes", "--workers", "2", "--out", str(tmp_path)]) == 0
    assert seen == {"seeds": 3, "resume": True, "executor": "processes", "workers": 2}
    seen.clear()
    assert main(["study", "sweep_trigger", "--quick", "--out", str(tmp_path)]) == 0
    assert seen == {"seeds": None, "resume": False, "executor": None, "workers": None}
    capsys.readouterr()
    # a study that is not a sweep: refused before it runs, naming the study and the flag
    assert main(["study", "fig01", "--resume", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "'fig01_common_period' is not a sweep" in err and "--resume" in err
    assert not (tmp_path / "fig01_common_period.json").exists()
    assert main(["study", "all", "--seeds", "2", "--out", str(tmp_path)]) == 2
    assert "expected a study name" in capsys.readouterr().err
    for bad in ("0", "2.5", "x"):
        assert main(["study", "sweep_trigger", "--seeds", bad]) == 2


def test_sweep_studies_are_the_studies_that_take_the_sweep_options():
    import importlib
    import inspect

    from optform.cli._args import SWEEP_STUDIES, SWEEP_STUDY_OPTIONS
    from optform.cli._study import studies_package

    pkg = studies_package().__name__
    takes = [n for n in study_names() if set(SWEEP_STUDY_OPTIONS) <= set(
        inspect.signature(importlib.import_module(f"{pkg}.{n}").main).parameters)]
    assert takes == sorted(SWEEP_STUDIES)


def test_run_no_plot(tmp_path, capsys):
    fig07 = Path(__file__).parents[2] / "examples" / "fig07.toml"
    assert main(["run", str(fig07), "--no-plot", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "fig07.npz").exists() and not (tmp_path / "fig07.png").exists()


def test_console_script_demo(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "optform.cli", "demo", "--quick", "--json",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr

    def refuse(name):
        raise AssertionError(f"{name} in --json output")

    assert json.loads(proc.stdout, parse_constant=refuse)["tracking"]["limits_respected"]
