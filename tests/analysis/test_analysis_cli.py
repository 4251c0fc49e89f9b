"""``optform margins`` end to end (through optform.cli.main)."""

import json

import numpy as np
import pytest

from optform.cli import main


def test_margins_json_named(tmp_path, capsys):
    rc = main(["margins", "ring", "--n", "6", "--gain", "0.5", "--json", "--out", str(tmp_path)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    # ring C_6 + pinning ones: lambda_max = 4 + 1, tau* = 2/(K 5)
    assert out["lambda_max"] == pytest.approx(5.0)
    assert out["max_sampling_period"] == pytest.approx(0.8)
    assert (tmp_path / "margins_ring6_displacement.png").exists()


def test_margins_table_and_check(tmp_path, capsys):
    rc = main(["margins", "figure3", "--law", "transformed", "--formation", "1,2,3,4,5",
               "--check", "--out", str(tmp_path), "--no-plot"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "max_sampling_period" in text and "simulation agrees with every margin" in text


def test_margins_from_file_and_periods(tmp_path, capsys):
    f = tmp_path / "g.json"
    f.write_text(json.dumps({"n": 3, "edges": [[0, 1], [1, 2]]}))
    rc = main(["margins", str(f), "--periods", "1,1,1", "--gain", "0.5", "--json",
               "--no-plot"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    # path of 3 + I: eig {1, 2, 4}; common unit period: rho = max |1 - 0.5 l| = 1
    assert out["lambda_max"] == pytest.approx(4.0)
    assert out["periods"]["exact"] is True
    assert out["periods"]["spectral_radius"] == pytest.approx(1.0)
    csv = tmp_path / "a.csv"
    np.savetxt(csv, np.array([[0, 1], [1, 0]]), delimiter=",")
    assert main(["margins", str(csv), "--json", "--no-plot"]) == 0
    assert json.loads(capsys.readouterr().out)["lambda_max"] == pytest.approx(3.0)


def test_margins_sweep(tmp_path, capsys):
    rc = main(["margins", "--sweep-n", "10,20", "--families", "ring,complete", "--json",
               "--out", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    rows = {(r["family"], r["n"]): r for r in out["sweep"]}
    assert rows[("complete", 20)]["lambda_2"] == pytest.approx(20.0)
    assert rows[("ring", 10)]["lambda_2"] == pytest.approx(2 - 2 * np.cos(2 * np.pi / 10))
    assert (tmp_path / "margins_sweep.png").exists()


def test_margins_bad_input(capsys):
    assert main(["margins", "ring", "--n", "4", "--gain", "-1", "--no-plot"]) == 2
    assert "gain=-1.0 is invalid" in capsys.readouterr().err
    assert main(["margins", "nosuch.json", "--no-plot"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["margins", "ring", "--n", "4", "--pinning", "1,2", "--no-plot"]) == 2
    assert "pinning has length 2" in capsys.readouterr().err
