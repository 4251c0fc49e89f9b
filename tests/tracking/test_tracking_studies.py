"""The tracking studies (quick mode): limits on every step of every run, and their claims."""

from __future__ import annotations

import json

import numpy as np
import pytest


@pytest.mark.slow
def test_fig08_ellipse_chase(tmp_path):
    from studies import fig08_ellipse_chase as study

    out = study.main(tmp_path, quick=True)
    assert json.loads((tmp_path / "fig08_ellipse_chase.json").read_text())["runs"]
    assert out["all_limits_respected"]
    assert out["reference_check_max_gap_m"] < 1e-9  # exact reference = engine's positions_at
    runs = out["runs"]
    # chase, catch, follow (loose steering); the hand-position law keeps its offset l = 0.2
    assert max(runs["loose/kanayama"]["final_error"]) < 0.05
    np.testing.assert_allclose(runs["loose/hand_position"]["final_error"], 0.2, atol=0.01)
    # a turn-rate limit below the ellipse's need (0.3 rad/s) spoils the tracking
    assert out["ellipse_turn_rate_needed_rad_s"] > 0.25
    assert (np.mean(runs["tight/kanayama"]["rms_error_after_settle"])
            > 10 * np.mean(runs["loose/kanayama"]["rms_error_after_settle"]))


@pytest.mark.slow
def test_fig09_target_tracking(tmp_path):
    from studies import fig09_target_tracking as study

    out = study.main(tmp_path, quick=True)
    assert out["all_limits_respected"]
    assert max(out["reference_check_max_gap_m"].values()) < 1e-9
    runs = out["runs"]
    assert max(runs["function/kanayama"]["final_error"]) < 0.05
    # the error rises after the first waypoint turn and then decays again
    rec = runs["samples/kanayama"]["turn_recovery"][0]
    assert rec["peak_error"] > 2 * rec["error_10s_later"]


def _check_formation_study(out, tmp_path, name):
    from PIL import Image

    assert out["all_limits_respected"]
    for turn in out["kinematic"]["turns"]:
        # [P] Figs 16-17: the error has a local maximum after each turn
        assert turn["peak_after"] > 5 * turn["before"]
    for run in out["vehicles"].values():
        for turn in run["turns"]:
            assert turn["peak_after"] > turn["before"]
    with Image.open(tmp_path / f"{name}.gif") as im:
        assert im.n_frames > 5


def test_fig16_diamond_sawtooth(tmp_path):
    from studies import fig16_diamond_sawtooth as study

    out = study.main(tmp_path, quick=True)
    assert out["n_vehicles"] == 4
    _check_formation_study(out, tmp_path, study.NAME)


@pytest.mark.slow
def test_fig17_hexagon(tmp_path):
    from studies import fig17_hexagon as study

    out = study.main(tmp_path, quick=True)
    assert out["n_vehicles"] == 6
    _check_formation_study(out, tmp_path, study.NAME)
