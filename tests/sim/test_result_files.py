"""Saved results verify themselves (issue 14 item 5): every corrupted, truncated, mistyped
or edited file is refused with a ResultFileError that names the file and what is wrong,
and a file that loads has a trajectory that matches its scenario."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest

import optform
from optform import Result
from optform._results import _digest
from optform.analysis import MarginCheck, Margins, margins
from optform.comm import CommonPeriod, Continuous, IndividualPeriods, ZDrift
from optform.errors import ResultFileError
from optform.formation import Formation, MovingTarget
from optform.graphs import named, path, ring
from optform.tracking import HandPosition, TrackingResult, Unicycle, track


def _scenario(**kw):
    base = dict(topology=named("ring", 4), formation=[0.0, 1.0, 2.0, 3.0],
                initial=[3.0, -1.0, 0.5, 2.0], gain=0.6, communication=CommonPeriod(0.3),
                horizon=3.0, name="run")
    return optform.Scenario(**{**base, **kw})


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    res = optform.simulate(_scenario(), progress=False)
    return res, res.save(tmp_path_factory.mktemp("saved") / "run")


def _copy(saved, tmp_path):
    _, src = saved
    shutil.copy(src, tmp_path / "run.json")
    shutil.copy(src.with_suffix(".npz"), tmp_path / "run.npz")
    return tmp_path / "run.json", tmp_path / "run.npz"


# -- editors ---------------------------------------------------------------------------
def _json(fn):
    def edit(js, npz):
        head = json.loads(js.read_text())
        fn(head)
        js.write_text(json.dumps(head))  # allow_nan=True: a NaN put in by fn stays bare
    return edit


def _data(fn):
    return _json(lambda head: fn(head["data"]))


def _npz(fn, manifest=True):
    """Rewrite the arrays; with ``manifest`` the JSON's shapes, dtypes and checksums are
    updated to match (a careful editor), so only the deeper checks can catch it."""
    def edit(js, npz):
        with np.load(npz) as z:
            arrays = {k: z[k] for k in z.files}
        fn(arrays)
        np.savez(npz, **arrays)
        if manifest:
            head = json.loads(js.read_text())
            head["arrays"] = {k: {"shape": list(np.asarray(a).shape),
                                  "dtype": np.asarray(a).dtype.str, "sha256": _digest(a)}
                              for k, a in arrays.items()}
            js.write_text(json.dumps(head))
    return edit


def _raw(target, content):
    def edit(js, npz):
        (js if target == "json" else npz).write_bytes(content)
    return edit


def _truncate(target):
    def edit(js, npz):
        f = js if target == "json" else npz
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    return edit


def _unlink(target):
    def edit(js, npz):
        (js if target == "json" else npz).unlink()
    return edit


def _set(mapping, key, value):
    mapping[key] = value


def _scale(arrays, key, index, delta):
    a = arrays[key].copy()
    a[index] += delta
    arrays[key] = a


def _cut(arrays, keys, k=5):
    for key in keys:
        arrays[key] = arrays[key][:-k]


def _dir_instead(js, npz):
    js.unlink()
    js.mkdir()


SERIES = ("t", "positions", "velocities", "references", "lyapunov")

CASES = [
    # -- the JSON file: missing, empty, truncated, not JSON, binary
    ("missing-json", _unlink("json"), r"no such file"),
    ("empty-json", _raw("json", b""), r"is empty"),
    ("blank-json", _raw("json", b"  \n\t"), r"is empty"),
    ("truncated-json", _truncate("json"), r"not valid JSON"),
    ("not-json", _raw("json", b"t = 1\npositions = [0, 1]\n"), r"not valid JSON"),
    ("binary-json", _raw("json", bytes(range(256)) * 4), r"not a text file"),
    ("json-list", _raw("json", b"[1, 2, 3]"), r"holds a JSON list"),
    ("json-is-folder", _dir_instead, r"is a folder"),
    ("bare-nan", _data(lambda d: d["stats"].__setitem__("final_error", float("nan"))),
     r"bare constant NaN"),
    # -- the header
    ("no-format", _json(lambda h: h.pop("format")), r"no 'format' key"),
    ("other-format", _json(lambda h: _set(h, "format", "hdf5")), r"format='hdf5'"),
    ("legacy-format", _raw("json", b'{"format": "optform-result", "version": "0.1.0"}'),
     r"older optform"),
    ("no-version", _json(lambda h: h.pop("format_version")), r"no format_version"),
    ("version-string", _json(lambda h: _set(h, "format_version", "1")),
     r"format_version='1': expected the integer 1"),
    ("version-bool", _json(lambda h: _set(h, "format_version", True)),
     r"format_version=True"),
    ("newer-version", _json(lambda h: _set(h, "format_version", 2)), r"newer optform"),
    ("older-version", _json(lambda h: _set(h, "format_version", 0)), r"not supported"),
    ("wrong-kind", _json(lambda h: _set(h, "kind", "TrackingResult")),
     r"holds a TrackingResult, not a Result"),
    ("no-kind", _json(lambda h: h.pop("kind")), r"kind=None"),
    ("unknown-header-key", _json(lambda h: _set(h, "comment", "hi")),
     r"unexpected header keys \['comment'\]"),
    ("data-not-object", _json(lambda h: _set(h, "data", [1, 2])), r"header\.data is \[1, 2\]"),
    ("nonfinite-path-wrong", _json(lambda h: h["nonfinite"].append(["scenario", "name"])),
     r"'nonfinite' list does not match"),
    ("manifest-mistyped", _json(lambda h: _set(h["arrays"]["t"], "sha256", 5)),
     r"arrays\['t'\]\.sha256 is 5"),
    # -- data: missing, mistyped, edited
    ("missing-stats", _data(lambda d: d.pop("stats")), r"data\.stats is missing"),
    ("stats-key-missing", _data(lambda d: d["stats"].pop("surfacings")),
     r"data\.stats\.surfacings is missing"),
    ("stats-mistyped", _data(lambda d: _set(d["stats"], "surfacings", "many")),
     r"data\.stats\.surfacings is 'many': expected an integer"),
    ("stats-bool-for-int", _data(lambda d: _set(d["stats"], "broadcasts", True)),
     r"data\.stats\.broadcasts is True"),
    ("stats-edited", _data(lambda d: _set(d["stats"], "final_error", 1e-9)),
     r"stats\.final_error = 1e-09 but the stored arrays give"),
    ("horizon-reached-edited", _data(lambda d: _set(d["stats"], "horizon_reached", 2.5)),
     r"horizon_reached"),
    ("version-mistyped", _data(lambda d: _set(d, "version", 1)), r"data\.version is 1"),
    # -- the scenario edited: the trajectory no longer belongs to it
    ("gain-edited", _data(lambda d: _set(d["scenario"], "gain", 0.7)),
     r"does not belong to the stored scenario"),
    ("two-initial-for-four", _data(lambda d: _set(d["scenario"]["initial"], "positions",
                                                  [[0.0], [1.0]])),
     r"scenario cannot be rebuilt .*initial.*verify=False"),
    ("initial-edited", _data(lambda d: _set(d["scenario"]["initial"], "positions",
                                            [[3.0], [-1.0], [0.5], [2.5]])),
     r"initial positions"),
    ("period-edited", _data(lambda d: _set(d["scenario"]["communication"], "period", 0.25)),
     r"replaying its scenario|does not belong"),
    ("horizon-edited", _data(lambda d: _set(d["scenario"], "horizon", 4.0)),
     r"horizon"),
    ("samples-edited", _data(lambda d: _set(d["scenario"], "samples", 300)),
     r"not the scenario's grid of 300 samples"),
    ("formation-edited", _data(lambda d: _set(d["scenario"]["formation"], "offsets",
                                              [[0.0], [1.0], [2.0], [3.5]])),
     r"references"),
    ("topology-edited", _data(lambda d: _set(d["scenario"]["topology"], "edges",
                                             [[0, 1], [1, 2], [2, 3]])),
     r"does not belong to the stored scenario"),
    ("more-vehicles", _data(lambda d: d["scenario"].update(
        topology={"name": "ring", "n": 5},
        formation={**d["scenario"]["formation"], "offsets": [[0.0]] * 5, "pinning": [1.0] * 5},
        initial={"positions": [[0.0]] * 5})),
     r"5 vehicles"),
    # -- the arrays file: missing, empty, truncated, not an npz
    ("missing-npz", _unlink("npz"), r"arrays file run\.npz is missing"),
    ("empty-npz", _raw("npz", b""), r"run\.npz: cannot be read"),
    ("truncated-npz", _truncate("npz"), r"run\.npz: cannot be read"),
    ("garbage-npz", _raw("npz", b"PK\x03\x04" + bytes(200)), r"run\.npz: cannot be read"),
    ("pickled-npz", _npz(lambda a: _set(a, "t", np.array([{"x": 1}], dtype=object)),
                         manifest=False),
     r"run\.npz: (cannot be read|array 't' is \|O)"),
    # -- arrays cut or edited
    ("t-truncated", _npz(lambda a: _cut(a, ["t"]), manifest=False),
     r"array 't' is <f8 of shape \[\d+\] but run\.json says"),
    ("t-truncated-manifest-too", _npz(lambda a: _cut(a, ["t"])),
     r"array 'positions' has shape .* with T = \d+ \(from array 't'\)"),
    ("all-series-truncated", _npz(lambda a: _cut(a, SERIES)),
     r"stats\.|horizon_reached|outside the samples"),
    ("value-edited", _npz(lambda a: _scale(a, "positions", (10, 1, 0), 0.5), manifest=False),
     r"array 'positions' does not match its checksum"),
    ("value-edited-manifest-too", _npz(lambda a: _scale(a, "positions", (10, 1, 0), 1e-3)),
     r"positions \(the exact trajectory, positions_at\)"),
    ("event-velocity-edited", _npz(lambda a: _scale(a, "events.velocity", (6, 0), 0.1)),
     r"positions \(the exact trajectory, positions_at\).*from its events table"),
    ("event-time-edited", _npz(lambda a: _scale(a, "events.time", 5, 1e-3)),
     r"exact trajectory|replay|time order"),
    ("vehicle-dtype", _npz(lambda a: _set(a, "events.vehicle",
                                          a["events.vehicle"].astype(float))),
     r"array 'events\.vehicle' has dtype float64: expected int64"),
    ("vehicle-out-of-range", _npz(lambda a: _scale(a, "events.vehicle", 3, 7)),
     r"events\.vehicle\[3\] = 10: expected a vehicle 0\.\.3"),
    ("positions-2d", _npz(lambda a: _set(a, "positions", a["positions"][:, :, 0])),
     r"array 'positions' has shape \(\d+, 4\): expected 3 dimensions"),
    ("extra-array", _npz(lambda a: _set(a, "secret", np.ones(3))),
     r"holds arrays \['secret'\] that a Result does not have"),
    ("extra-array-unlisted", _npz(lambda a: _set(a, "secret", np.ones(3)), manifest=False),
     r"holds arrays \['secret'\] that run\.json does not list"),
    ("missing-array", _npz(lambda a: a.pop("events.role")), r"array 'events\.role' is missing"),
]


@pytest.mark.parametrize("edit, match", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_corrupted_result_file_is_refused_clearly(saved, tmp_path, edit, match):
    js, npz = _copy(saved, tmp_path)
    edit(js, npz)
    with pytest.raises(ResultFileError, match=match) as info:
        Result.load(js)
    msg = str(info.value)
    assert isinstance(info.value, ValueError)
    assert msg.startswith(str(tmp_path)), msg  # names the file
    assert "\n" not in msg and "Traceback" not in msg


def test_enough_variants():
    assert len(CASES) >= 28


def test_an_intact_copy_loads(saved, tmp_path):
    res, _ = saved
    js, _ = _copy(saved, tmp_path)
    back = Result.load(js)
    assert back.to_dict() == res.to_dict()
    assert Result.load(tmp_path / "run").n == Result.load(tmp_path / "run.npz").n == 4


# -- a loaded trajectory never disagrees with the stored samples ---------------------------
@pytest.mark.parametrize("comm, engine", [
    (Continuous(), "auto"), (CommonPeriod(0.25), "compiled"),
    (IndividualPeriods((0.3, 0.4, 0.5, 0.35), (0.0, 0.1, 0.0, 0.2)), "reference"),
    (ZDrift(epsilon=0.02), "compiled")], ids=["continuous", "common", "individual", "zdrift"])
def test_positions_at_matches_the_stored_samples_after_load(tmp_path, comm, engine):
    rng = np.random.default_rng(7)
    sc = _scenario(communication=comm, initial=rng.uniform(-3, 3, 4), pinning=1.0)
    res = optform.simulate(sc, engine=engine, progress=False)
    back = Result.load(res.save(tmp_path / "r"))
    tol = 1e-9 * max(1.0, float(np.abs(res.positions).max()))
    np.testing.assert_allclose(back.positions_at(back.t), back.positions, rtol=0, atol=tol)
    ts = rng.uniform(0, sc.horizon, 20)
    np.testing.assert_allclose(back.positions_at(ts), res.positions_at(ts), rtol=0, atol=tol)


def test_unrebuildable_scenario_loads_only_without_verification(tmp_path):
    target = MovingTarget(function=lambda t: np.array([0.1 * t]))
    sc = _scenario(formation=Formation([0.0, 1.0, 2.0, 3.0], target))
    res = optform.simulate(sc, progress=False)
    p = res.save(tmp_path / "moving")
    with pytest.raises(ResultFileError, match=r"cannot be rebuilt.*verify=False"):
        Result.load(p)
    back = Result.load(p, verify=False)
    np.testing.assert_array_equal(back.positions, res.positions)
    np.testing.assert_allclose(back.positions_at(back.t), back.positions, atol=1e-12)


def test_nested_tracking_result_round_trips(tmp_path):
    res = optform.simulate(_scenario(formation=Formation([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0],
                                                          [0.0, 1.0]]),
                                     initial=[[0.5, 0.2], [1.5, -0.3], [0.7, 1.4], [-0.2, 0.9]],
                                     vehicles={"s_max": 2.0, "dt": 0.05}), progress=False)
    assert isinstance(res.tracking, TrackingResult)
    p = res.save(tmp_path / "veh")
    head = json.loads(p.read_text())
    assert "tracking.states" in head["arrays"]
    back = Result.load(p)
    np.testing.assert_array_equal(back.tracking.states, res.tracking.states)
    assert back.tracking.controller == res.tracking.controller


# -- the other kinds -------------------------------------------------------------------------
def _tracking():
    line = lambda t: (np.array([[t, 0.0]]), np.array([[1.0, 0.0]]))  # noqa: E731
    return track(line, [[0.0, -0.5, 0.0]], Unicycle(s_max=2.0, omega_max=2.0), HandPosition(),
                 t_end=1.0, dt=0.05)


@pytest.mark.parametrize("edit, match", [
    (_data(lambda d: _set(d, "dt", 0.04)), r"not the grid t0 \+ k dt"),
    (_data(lambda d: _set(d, "limits_respected", False)), r"limits_respected does not follow"),
    (_data(lambda d: _set(d["model"], "s_max", 0.5)), r"does not follow"),
    (_data(lambda d: _set(d["model"], "s_max", "fast")), r"data\.model is not a Unicycle"),
    (_npz(lambda a: _scale(a, "error", (3, 0), 0.1)), r"error does not follow"),
    (_npz(lambda a: _scale(a, "states", (3, 0, 0), 0.1)), r"error does not follow"),
    (_json(lambda h: _set(h, "kind", "Result")), r"holds a Result, not a TrackingResult"),
], ids=["dt", "limits", "model-edited", "model-mistyped", "error", "states", "kind"])
def test_corrupted_tracking_file_is_refused(tmp_path, edit, match):
    js = _tracking().save(tmp_path / "run")
    edit(js, js.with_suffix(".npz"))
    with pytest.raises(ResultFileError, match=match):
        TrackingResult.load(js)


@pytest.mark.parametrize("edit, match", [
    (_data(lambda d: _set(d, "lambda_max", 6.0)), r"stored spectrum gives"),
    (_data(lambda d: _set(d, "convergence_rate", 1.0)), r"convergence_rate"),
    (_data(lambda d: _set(d, "n", "5")), r"data\.n is '5': expected an integer"),
    (_data(lambda d: _set(d, "n", 5.0)), r"data\.n is 5\.0: expected an integer"),
    (_data(lambda d: _set(d, "directed", "false")), r"data\.directed is 'false'"),
    (_data(lambda d: _set(d, "gain", -1.0)), r"expected K > 0"),
    (_data(lambda d: d.pop("notes")), r"data\.notes is missing"),
    (_data(lambda d: _set(d["check"]["sides"][0], "agrees", False)), r"does not follow"),
    (_data(lambda d: _set(d["check"], "agrees", False)), r"does not follow from its sides"),
], ids=["lambda_max", "rate", "n-string", "n-float", "directed-string", "gain", "notes",
        "side", "agrees"])
def test_corrupted_margins_file_is_refused(tmp_path, edit, match):
    js = margins(path(3), gain=0.5, check=True, rng=3).save(tmp_path / "m")
    edit(js, js.with_suffix(".npz"))
    with pytest.raises(ResultFileError, match=match):
        Margins.load(js)


def test_margin_check_alone_round_trips_and_is_checked(tmp_path):
    chk = margins(ring(4), gain=0.5, check=True, rng=1).check
    js = chk.save(tmp_path / "c")
    assert MarginCheck.load(js) == chk
    _data(lambda d: _set(d["sides"][1], "envelope_ratio", 1e6))(js, None)
    with pytest.raises(ResultFileError, match=r"sides\[1\]\.agrees"):
        MarginCheck.load(js)


@pytest.mark.parametrize("rule", sorted(optform.comm.TRIGGER_RULES))
def test_every_trigger_rule_result_verifies(tmp_path, rule):
    """No false alarm: a genuine result of each built-in rule (compiled loop where it
    applies) passes the replay against the reference engine."""
    rng = np.random.default_rng(11)
    sc = _scenario(topology=named("path", 5), formation=rng.normal(size=(5, 2)),
                   initial=rng.uniform(-3, 3, (5, 2)), pinning=1.0,
                   communication=optform.comm.trigger_rule(rule), horizon=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optform.errors.OptformWarning)
        res = optform.simulate(sc, progress=False)
    back = Result.load(res.save(tmp_path / rule))
    assert back.stats == res.stats
