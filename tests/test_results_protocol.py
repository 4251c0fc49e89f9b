"""The result protocol (optform._results) across every result class: to_dict, summary,
plot, save/load with one header, read-only arrays, to_pandas; and the engine-independent
stats schema of Result."""

from __future__ import annotations

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import optform  # noqa: E402
from optform import Result  # noqa: E402
from optform._results import FORMAT, FORMAT_VERSION, ResultRecord, load_result  # noqa: E402
from optform.analysis import (  # noqa: E402
    MarginCheck,
    Margins,
    PeriodsStability,
    margins,
    periods_stability,
)
from optform.comm import DFJ, CommonPeriod, Continuous, IndividualPeriods  # noqa: E402
from optform.errors import ResultFileError  # noqa: E402
from optform.graphs import named, path, ring  # noqa: E402
from optform.sim._result import STATS_SCHEMA  # noqa: E402
from optform.tracking import HandPosition, TrackingResult, Unicycle, track  # noqa: E402


def _scenario(comm, **kw):
    return optform.Scenario(topology=named("ring", 4), formation=[0.0, 1.0, 2.0, 3.0],
                            initial=[3.0, -1.0, 0.5, 2.0], gain=0.6, communication=comm,
                            horizon=kw.pop("horizon", 3.0), **kw)


#: the four engines: (label, scenario, engine argument, expected stats["engine"])
ENGINES = [
    ("closed-form", _scenario(Continuous()), "auto", "closed-form"),
    ("compiled-timetable", _scenario(CommonPeriod(0.3)), "compiled", "compiled"),
    ("compiled-self-triggered", _scenario(DFJ(sigma=0.5, epsilon=0.01), pinning=1.0),
     "compiled", "compiled"),
    ("reference", _scenario(IndividualPeriods((0.3, 0.4, 0.5, 0.35))), "reference",
     "reference"),
]


@pytest.fixture(scope="module")
def runs():
    return {label: optform.simulate(sc, engine=eng, progress=False)
            for label, sc, eng, _ in ENGINES}


def _tracking():
    line = lambda t: (np.array([[t, 0.0], [t, 1.0]]), np.array([[1.0, 0.0], [1.0, 0.0]]))  # noqa: E731
    return track(line, [[0.0, -0.5, 0.0], [0.0, 1.5, 0.3]], Unicycle(s_max=2.0, omega_max=2.0),
                 HandPosition(), t_end=2.0, dt=0.05)


@pytest.fixture(scope="module")
def records(runs):
    m = margins(ring(5), gain=0.5)
    checked = margins(path(3), gain=0.5, check=True, rng=3)
    return {
        "Result": runs["compiled-timetable"],
        "Result-continuous": runs["closed-form"],
        "TrackingResult": _tracking(),
        "Margins": m,
        "Margins-checked": checked,
        "MarginCheck": checked.check,
        "PeriodsStability": periods_stability(ring(4), [0.3, 0.4, 0.5, 0.3], gain=0.5),
        "PeriodsStability-inexact": periods_stability(ring(3), [0.3, np.sqrt(0.1), 0.5],
                                                      gain=0.5),
    }


KINDS = ["Result", "Result-continuous", "TrackingResult", "Margins", "Margins-checked",
         "MarginCheck", "PeriodsStability", "PeriodsStability-inexact"]


# ------------------------------------------------------------------ the protocol
@pytest.mark.parametrize("name", KINDS)
def test_every_result_follows_the_protocol(records, name, tmp_path):
    rec = records[name]
    assert isinstance(rec, ResultRecord)
    d = rec.to_dict()
    text = json.dumps(d, allow_nan=False)  # strict JSON: no NaN, no infinity
    assert json.loads(text) == d
    assert list(rec.to_dict()) == list(d)  # stable keys
    s = rec.summary()
    assert isinstance(s, dict) and s
    assert all(v is None or isinstance(v, bool | int | float | str) for v in s.values()), s
    path_ = rec.save(tmp_path / "sub" / "rec")
    assert path_ == tmp_path / "sub" / "rec.json"
    head = json.loads(path_.read_text())
    assert {k: head[k] for k in ("format", "kind", "format_version", "optform_version")} == {
        "format": FORMAT, "kind": type(rec).__name__, "format_version": FORMAT_VERSION,
        "optform_version": optform.__version__}
    back = type(rec).load(path_)
    assert back.to_dict() == d
    assert load_result(path_).to_dict() == d
    # every axis labelled, headless
    out = rec.plot()
    fig = out if isinstance(out, plt.Figure) else out.figure
    for ax in fig.axes:
        assert ax.get_xlabel() and ax.get_ylabel(), (name, ax.get_title())
    plt.close(fig)
    pd = pytest.importorskip("pandas")
    assert isinstance(rec.to_pandas(), pd.DataFrame)


@pytest.mark.parametrize("name", ["Result", "TrackingResult"])
def test_arrays_are_read_only_from_construction_and_after_load(records, name, tmp_path):
    rec = records[name]
    back = type(rec).load(rec.save(tmp_path / "r"))
    for obj in (rec, back):
        arrays = [v for v in vars(obj).values() if isinstance(v, np.ndarray)]
        if isinstance(obj, Result):
            arrays += [getattr(obj.events, k) for k in obj.events.COLUMNS]
        assert len(arrays) >= 8
        for a in arrays:
            assert not a.flags.writeable
            if a.size:
                with pytest.raises(ValueError, match="read-only"):
                    a[np.unravel_index(0, a.shape)] = a.flat[0]


def test_nonfinite_values_are_strings_in_json_and_floats_after_load(runs, tmp_path):
    res = runs["compiled-timetable"]
    d = res.to_dict()
    assert d["events"]["interval"][0] == "nan"  # the deployment row
    ps = periods_stability(ring(3), [0.3, np.sqrt(0.1), 0.5], gain=0.5)
    assert ps.to_dict()["spectral_radius"] is None
    import dataclasses

    m = dataclasses.replace(margins(ring(4), gain=1.0), real_spectrum=False,
                            delay_margin=np.inf, condition_number=-np.inf)
    p = m.save(tmp_path / "m")
    assert "Infinity" not in p.read_text() and '"inf"' in p.read_text()
    assert Margins.load(p) == m
    res_path = res.save(tmp_path / "r")
    head = json.loads(res_path.read_text())
    # a string "inf" that was a string stays one: only the listed paths become floats
    for where in head["nonfinite"]:
        node = head["data"]
        for k in where:
            node = node[k]
        assert node in ("nan", "inf", "-inf")
    back = Result.load(res_path)
    assert back.stats == res.stats and np.isnan(back.events.interval[0])


def test_tau_max_infinity_survives_the_round_trip(tmp_path):
    res = optform.simulate(_scenario(DFJ(sigma=0.5), pinning=1.0), progress=False)
    assert res.scenario["communication"]["tau_max"] == np.inf
    p = res.save(tmp_path / "dfj")
    assert '"inf"' in p.read_text()
    assert Result.load(p).scenario["communication"]["tau_max"] == np.inf


def test_load_result_dispatches_and_kind_is_refused(records, tmp_path):
    p = records["Margins"].save(tmp_path / "m")
    assert isinstance(load_result(p), Margins)
    with pytest.raises(ResultFileError, match=r"m\.json: holds a Margins, not a Result.*"
                                              r"optform\.analysis\.Margins\.load"):
        Result.load(p)
    for cls in (TrackingResult, MarginCheck, PeriodsStability):
        with pytest.raises(ResultFileError, match="holds a Margins"):
            cls.load(p)


def test_to_pandas_rows(records, runs):
    pytest.importorskip("pandas")
    res = runs["reference"]
    ev = res.to_pandas()
    assert len(ev) == len(res.events) and list(ev.columns[:3]) == ["time", "vehicle",
                                                                   "position_0"]
    np.testing.assert_array_equal(ev["vehicle"].to_numpy(), res.events.vehicle)
    samples = res.to_pandas("samples")
    assert len(samples) == res.t.size * res.n
    np.testing.assert_array_equal(samples["position_0"].to_numpy().reshape(res.t.size, res.n),
                                  res.positions[:, :, 0])
    trk = records["TrackingResult"].to_pandas()
    assert len(trk) == records["TrackingResult"].error.size
    assert len(records["MarginCheck"].to_pandas()) == len(records["MarginCheck"].sides)


def test_to_pandas_without_pandas_names_the_extra(records, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"optform\[pandas\]"):
        records["Margins"].to_pandas()


def test_margin_check_text_is_kept_apart_from_summary(records):
    chk = records["MarginCheck"]
    assert str(chk) == chk.table() and chk.table().startswith("simulation agrees")
    s = chk.summary()
    assert s["agrees"] is True and s["checks"] == len(chk.sides) == 4
    assert s["max_sampling_period_x1.02_ratio"] > 1 > s["max_sampling_period_x0.98_ratio"]


def test_margins_plot_uses_only_its_own_numbers(records, monkeypatch):
    """No eigen-solve: the plot is drawn with every solver of the package disabled."""
    import optform.analysis._closed_loop as cl

    def boom(*a, **k):
        raise AssertionError("the plot re-ran a spectrum computation")

    monkeypatch.setattr(cl.ClosedLoop, "eigenvalues", boom)
    monkeypatch.setattr(cl.ClosedLoop, "extremes", boom)
    m = records["Margins-checked"]
    ax = m.plot(marks={"K*": 0.7})
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    x, y = lines["tau* (common period)"].get_data()
    np.testing.assert_allclose(x * y, m.gain * m.max_sampling_period, rtol=1e-12)  # tau* ~ 1/K
    plt.close(ax.figure)


def test_result_plot_accepts_the_protocol_call(runs):
    res = runs["reference"]
    fig, axes = plt.subplots(1, 3)
    assert res.plot(ax=axes[0]) is axes[0]
    assert res.plot(axes[1]) is axes[1]
    assert res.plot("error", ax=axes[2]) is axes[2]
    plt.close(fig)


# ------------------------------------------------------------------ stats schema
@pytest.mark.parametrize("label", [e[0] for e in ENGINES])
def test_stats_have_the_schema_keys_whatever_the_engine(runs, label):
    res = runs[label]
    expected = dict((e[0], e[3]) for e in ENGINES)[label]
    assert res.stats["engine"] == expected
    assert list(res.stats) == list(STATS_SCHEMA)
    for key, (types, _) in STATS_SCHEMA.items():
        assert isinstance(res.stats[key], types), (label, key, res.stats[key])
        assert not isinstance(res.stats[key], bool) or bool in types, (label, key)
    assert all(f"``{k}``" in Result.__doc__ for k in STATS_SCHEMA)


def test_stats_are_none_where_they_do_not_apply(runs):
    cont = runs["closed-form"].stats
    assert cont["surfacings"] == 0 and cont["min_interval"] is None
    assert cont["lyapunov_checked"] is False and cont["lyapunov_increases"] is None
    assert cont["lyapunov_increased"] is None and cont["deadlock"] is None
    assert cont["zeno"] is False and cont["horizon_reached"] == 3.0
    trig = runs["compiled-self-triggered"].stats
    assert trig["lyapunov_checked"] is True and trig["lyapunov_increases"] == 0
    assert trig["lyapunov_increased"] is False and trig["lyapunov_first_increase"] is None


def test_compiled_and_reference_stats_agree():
    sc = _scenario(CommonPeriod(0.3))
    a = optform.simulate(sc, engine="compiled", progress=False).stats
    b = optform.simulate(sc, engine="reference", progress=False).stats
    assert (a["engine"], b["engine"]) == ("compiled", "reference")
    same = ("surfacings", "surfacings_per_vehicle", "broadcasts", "listens", "deadlock",
            "zeno", "horizon_reached", "lyapunov_checked", "lyapunov_increases",
            "clamp_min_count", "clamp_max_count", "clamp_break_count")
    assert {k: a[k] for k in same} == {k: b[k] for k in same}
    for k in ("min_interval", "mean_interval", "final_error", "peak_error", "lyapunov_final"):
        assert a[k] == pytest.approx(b[k], rel=1e-10), k


@pytest.mark.parametrize("label", [e[0] for e in ENGINES[1:]])
def test_velocity_samples_are_right_continuous(runs, label):
    """Documented right-continuity against an independent source, the events table: at
    t = 0 the samples hold the velocities chosen at the deployment."""
    res = runs[label]
    dep = res.events.time == 0.0
    np.testing.assert_array_equal(res.velocities[0][res.events.vehicle[dep]],
                                  res.events.velocity[dep])
    np.testing.assert_allclose(res.velocities, res.velocities_at(res.t), rtol=0, atol=1e-12)


# ------------------------------------------------------------------ the CLI
def test_run_json_is_one_document_and_its_result_loads(tmp_path, capsys):
    from optform.cli import main

    toml = tmp_path / "s.toml"
    toml.write_text('name = "t"\nhorizon = 2.0\n[topology]\nname = "ring"\nn = 4\n'
                    '[formation]\noffsets = [0, 1, 2, 3]\n[initial]\npositions = [1, 0, 3, 2]\n'
                    '[communication]\nmodel = "individual"\nperiods = [0.3, 0.4, 0.5, 0.6]\n')
    assert main(["run", str(toml), "--json", "--out", str(tmp_path), "--no-plot"]) == 0
    out = json.loads(capsys.readouterr().out)
    res = Result.load(out["result"])
    assert out["summary"] == json.loads(json.dumps(res.summary()))
    assert set(out["summary"]) == set(Result.SUMMARY_KEYS)


def test_an_interrupted_save_leaves_the_previous_files_intact(runs, tmp_path, monkeypatch):
    res = runs["reference"]
    p = res.save(tmp_path / "r")
    before = (p.read_bytes(), p.with_suffix(".npz").read_bytes())

    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(np.lib.format, "write_array", broken)
    with pytest.raises(ResultFileError, match="disk full"):  # an optform error, not OSError
        runs["compiled-timetable"].save(tmp_path / "r")
    assert (p.read_bytes(), p.with_suffix(".npz").read_bytes()) == before
    assert sorted(f.name for f in tmp_path.iterdir()) == ["r.json", "r.npz"]  # no temporaries
    monkeypatch.undo()
    assert Result.load(p).to_dict() == res.to_dict()


def test_save_refuses_a_folder_and_names_with_dots_keep_their_dots(records, tmp_path):
    from optform.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="is a folder"):
        records["Margins"].save(tmp_path)
    p = records["Margins"].save(tmp_path / "run.v2")
    assert p.name == "run.v2.json" and Margins.load(tmp_path / "run.v2") == records["Margins"]


def test_nonfinite_encoding_is_exactly_invertible():
    """json_ready + restore_nonfinite round-trip any nesting of floats (non-finite ones
    included) and strings (the strings "nan"/"inf" included) through strict JSON."""
    import math

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from optform._json import json_ready, restore_nonfinite

    leaves = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.sampled_from([math.nan, math.inf, -math.inf]),
                       st.sampled_from(["nan", "inf", "-inf", "x"]), st.integers(), st.none(),
                       st.booleans())
    trees = st.recursive(leaves, lambda c: st.lists(c, max_size=4)
                         | st.dictionaries(st.text(max_size=3), c, max_size=4), max_leaves=20)

    def same(a, b):
        if isinstance(a, float) and isinstance(b, float):
            return a == b or (math.isnan(a) and math.isnan(b))
        if isinstance(a, list) and isinstance(b, list):
            return len(a) == len(b) and all(map(same, a, b))
        if isinstance(a, dict) and isinstance(b, dict):
            return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
        return type(a) is type(b) and a == b

    @settings(max_examples=150, deadline=None)
    @given(trees)
    def check(tree):
        tree = {"data": tree}  # a saved record is a dictionary: every path is non-empty
        where: list = []
        text = json.dumps(json_ready(tree, where), allow_nan=False)
        back = restore_nonfinite(json.loads(text), json.loads(json.dumps(where)))
        assert same(back, tree)

    check()


def test_a_result_class_must_implement_the_protocol():
    """ResultRecord is abstract: a subclass without summary/plot/_record/_from_record
    cannot be instantiated (instead of failing later, on first use)."""
    from optform._results import ResultRecord

    class Half(ResultRecord):
        record_kind = "_test_half"

        def _record(self):
            return {}

        @classmethod
        def _from_record(cls, record, reader):
            return cls()

    with pytest.raises(TypeError, match="summary"):
        Half()
    ResultRecord._registry.pop("_test_half", None)
