"""The result protocol (optform._results) on the certificates, the assignment results,
the sweep summary and the schedule comparison: a save/load round trip equal field by
field, edited files refused with ResultFileError (each class's own consistency checks,
and the checksums), flat scalar summaries, plots with labelled axes under Agg, read-only
arrays, ``optform.load_result`` for every kind."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import optform  # noqa: E402
from optform._results import _KINDS, ResultRecord, result_paths  # noqa: E402
from optform.analysis import (  # noqa: E402
    LMICertificate,
    ScheduleComparison,
    SchemeRow,
    TriggerCertificate,
    certify_schedule,
    certify_trigger,
    max_tau_lmi,
)
from optform.assignment import (  # noqa: E402
    assign,
    auction_assignment,
    distributed_auction,
    linear_sum_assignment,
    solve_lsap,
)
from optform.comm import LoopData  # noqa: E402
from optform.errors import ResultFileError  # noqa: E402
from optform.graphs import named  # noqa: E402
from optform.sweep import SweepSummary  # noqa: E402

PATH4 = named("path", 4)
RING4 = named("ring", 4)


def _comparison() -> ScheduleComparison:
    """A comparison built from rows (what compare_schedules returns, without the runs:
    the protocol only sees the rows)."""
    base = dict(model={"model": "periodic", "period": 0.5}, broadcasts=0,
                surfacings_per_vehicle=(10, 10, 10, 10), mean_error=0.1, peak_error=0.4,
                initial_error=2.0, turn_peaks=(0.3,), convergence_time=None,
                max_interval=0.5, settle=1.0, end=10.0)
    rows = (
        SchemeRow(label="dfj", kind="rule", family="dfj", surfacings=20, listens=20,
                  error=0.4, verdict="CERTIFIED", verdict_source="certify_trigger",
                  claim="V non-increasing", lyapunov_increases=0, listening=True,
                  params={"sigma": 0.5}, **{**base, "model": {"model": "dfj",
                                                               "tau_max": math.inf}}),
        SchemeRow(label="common period tau=0.5 s", kind="schedule", family="common period",
                  parameter=0.5, surfacings=40, listens=0, error=0.3, phases=2,
                  phase_errors=(0.3, 0.2), verdict="STABLE", verdict_source="schedule fact",
                  **base),
        SchemeRow(label="common period tau=0.7 s", kind="schedule", family="common period",
                  parameter=0.7, surfacings=30, listens=0, error=0.6, phases=2,
                  phase_errors=(0.6, 0.5), verdict="STABLE", verdict_source="schedule fact",
                  **base),
        SchemeRow(label="common period tau=0.9 s", kind="schedule", family="common period",
                  parameter=0.9, surfacings=12, listens=0, error=math.nan, phases=2,
                  failure="NumericalError: made up", verdict="UNKNOWN",
                  verdict_source="schedule fact", **{**base, "mean_error": math.nan}),
    )
    return ScheduleComparison(scenario={"name": "mini", "vehicles": 4, "horizon": 10.0},
                              criterion={"text": "peak |e| after 1 s"},
                              grid={"phases": 2}, rows=rows,
                              lower_bound={"surfacings": 36, "tau_star": 1.1},
                              levels={"1 % R": 0.4}, wall_time_s=0.25)


@pytest.fixture(scope="module")
def records():
    gen = np.random.default_rng(0)
    pts, slots, cost = gen.uniform(size=(7, 2)), gen.uniform(size=(9, 2)), gen.uniform(size=(6, 6))
    loop = LoopData([RING4.laplacian() + np.eye(4)], 1.0)
    taumax = max_tau_lmi(loop, kind="synchronous", rate=True)
    sweep = SweepSummary(total=10, skipped=2, ran=8, ok=5, failed=3, written=8, lost=1,
                         wall_time_s=2.0, db=Path("results/x.sqlite"), executor="processes",
                         workers=2, batch=4, name="atlas", stored={"ok": 7, "failed": 3},
                         timed_out=1, crashed=1, suspects=0, case_timeout=math.inf)
    return {
        "TriggerCertificate-schedule": certify_schedule(RING4, 0.39, kind="periodic",
                                                        trials=2),
        "TriggerCertificate-refuted": certify_schedule(RING4, 0.6, kind="periodic", trials=1),
        "TriggerCertificate-rule": certify_trigger(PATH4, rule="dfj", trials=1, horizon=3.0,
                                                   lmi=False),
        "TriggerCertificate-counterexample": certify_trigger(
            PATH4, rule="paper", trials=1, horizon=5.0, lmi=False, search_evals=10,
            search_time=0.5),
        "LMICertificate": taumax.certificate,
        "TauMaxCertificate": taumax,
        "AssignmentResult": assign(pts, slots),
        "AssignmentResult-sq": assign(pts, slots[:7], cost="sqeuclidean", method="lsa"),
        "LSAPResult": solve_lsap(cost),
        "AuctionResult": auction_assignment(cost),
        "DistributedResult": distributed_auction(cost, np.ones((6, 6))),
        "SweepSummary": sweep,
        "ScheduleComparison": _comparison(),
    }


NAMES = ["TriggerCertificate-schedule", "TriggerCertificate-refuted", "TriggerCertificate-rule",
         "TriggerCertificate-counterexample", "LMICertificate", "TauMaxCertificate",
         "AssignmentResult", "AssignmentResult-sq", "LSAPResult", "AuctionResult",
         "DistributedResult", "SweepSummary", "ScheduleComparison"]


def _same(a, b, where="") -> None:
    """``a`` and ``b`` hold the same data: arrays of one dtype and shape with equal
    values, NaN equal to NaN, nested results and dataclasses field by field."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), where
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            if f.compare or isinstance(a, ResultRecord):
                _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), (where, list(a), list(b))
        for k in a:
            _same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, list | tuple):
        assert type(a) is type(b) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


def _arrays(obj):
    """Every numpy array held by a result, its nested dictionaries and tuples."""
    out = []

    def walk(v):
        if isinstance(v, np.ndarray):
            out.append(v)
        elif isinstance(v, ResultRecord):
            for f in dataclasses.fields(v):
                walk(getattr(v, f.name))
        elif isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, list | tuple):
            for x in v:
                walk(x)

    walk(obj)
    return out


# ------------------------------------------------------------------ the protocol
@pytest.mark.parametrize("name", NAMES)
def test_round_trip_is_equal_field_by_field(records, name, tmp_path):
    rec = records[name]
    assert isinstance(rec, ResultRecord)
    d = rec.to_dict()
    assert json.loads(json.dumps(d, allow_nan=False)) == d  # strict JSON
    path = rec.save(tmp_path / "rec")
    head = json.loads(path.read_text())
    assert (head["format"], head["kind"], head["format_version"]) == (
        "optform", type(rec).__name__, 1)
    back = type(rec).load(path)
    _same(rec, back)
    assert back.to_dict() == d
    again = optform.load_result(path)
    assert type(again) is type(rec) and again.to_dict() == d


@pytest.mark.parametrize("name", NAMES)
def test_summary_is_flat_scalars_and_plot_labels_every_axis(records, name):
    rec = records[name]
    s = rec.summary()
    assert isinstance(s, dict) and s
    assert all(v is None or isinstance(v, bool | int | float | str) for v in s.values()), s
    out = rec.plot()
    fig = out if isinstance(out, plt.Figure) else out.figure
    assert fig.axes
    for ax in fig.axes:
        assert ax.get_xlabel() and ax.get_ylabel(), (name, ax.get_title())
    plt.close(fig)
    pd = pytest.importorskip("pandas")
    assert isinstance(rec.to_pandas(), pd.DataFrame)


@pytest.mark.parametrize("name", NAMES)
def test_arrays_are_read_only_fresh_and_loaded(records, name, tmp_path):
    rec = records[name]
    back = type(rec).load(rec.save(tmp_path / "r"))
    for obj in (rec, back):
        for a in _arrays(obj):
            assert not a.flags.writeable, name
            if a.size:
                with pytest.raises(ValueError, match="read-only"):
                    a[np.unravel_index(0, a.shape)] = a.flat[0]
    if type(rec).ARRAYS:
        assert _arrays(rec) or name.startswith("TriggerCertificate-schedule")


def test_every_new_kind_is_known_to_load_result():
    for kind in ("TriggerCertificate", "LMICertificate", "TauMaxCertificate",
                 "ScheduleComparison", "AssignmentResult", "LSAPResult", "AuctionResult",
                 "DistributedResult", "SweepSummary"):
        module, public = _KINDS[kind]
        mod_name, _, cls_name = public.rpartition(".")
        import importlib

        assert getattr(importlib.import_module(mod_name), cls_name) is getattr(
            importlib.import_module(module), cls_name)


# ------------------------------------------------------------------ edited files
def _edit(path: Path, change) -> None:
    doc = json.loads(path.read_text())
    change(doc["data"])
    path.write_text(json.dumps(doc))


def _set(*keys, value):
    def change(data):
        node = data
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return change


#: (record, edit of the saved data, words of the refusal): each a check of the class's own
EDITS = [
    ("TriggerCertificate-schedule", _set("verdict", value="REFUTED"), "confirmed counterexample"),
    ("TriggerCertificate-schedule", _set("proof", value=None), "proof"),
    ("TriggerCertificate-schedule", _set("proof", "decay_rate", value=9.0), "not its LMI"),
    ("TriggerCertificate-rule", _set("proof", value=None), "no proof"),
    ("TriggerCertificate-rule", lambda d: d["conditions"][0].update(holds=False),
     "conditions"),
    ("TriggerCertificate-counterexample", _set("counterexample", "confirmed", value=False),
     "confirmed counterexample"),
    ("TriggerCertificate-counterexample", _set("verdict", value="PROVEN"), "expected one of"),
    ("LMICertificate", _set("margins", "derivative", value=-1.0), "negative margin"),
    ("LMICertificate", _set("verified", value="true"), "expected a boolean"),
    ("TauMaxCertificate", _set("ratio_exact", value=0.5), "ratio_exact"),
    ("TauMaxCertificate", _set("scale", value=2.0), "largest verified step"),
    ("AssignmentResult", _set("total", value=0.5), "trips"),
    ("AssignmentResult", _set("stats", "slots", value=3), "not an assignment"),
    ("AssignmentResult-sq", _set("longest", value=0.0), "longest"),
    ("AuctionResult", _set("bound", value=0.0), "n eps"),
    ("DistributedResult", _set("bound", value=1e9), "n eps"),
    ("SweepSummary", _set("ok", value=6), "ran"),
    ("SweepSummary", _set("missing", value=3), "missing"),
    ("SweepSummary", _set("lost", value=5), "timed out, crashed or lost"),
    ("ScheduleComparison", lambda d: d["rows"][0].update(surfacings=80), "savings"),
    ("ScheduleComparison", lambda d: d["rows"][1].update(surfacings="40"), "expected an integer"),
]


@pytest.mark.parametrize(("name", "change", "words"), EDITS,
                         ids=[f"{n}-{w.split()[0]}" for n, _, w in EDITS])
def test_an_edited_file_is_refused(records, name, change, words, tmp_path):
    path = records[name].save(tmp_path / "rec")
    _edit(path, change)
    with pytest.raises(ResultFileError, match=words):
        type(records[name]).load(path)
    with pytest.raises(ResultFileError):
        optform.load_result(path)


ARRAY_EDITS = [("TriggerCertificate-schedule", "proof.lyapunov_matrix"),
               ("TriggerCertificate-counterexample", "trace.V"),
               ("LMICertificate", "lyapunov"), ("TauMaxCertificate", "tau_max"),
               ("AssignmentResult", "slot_of"), ("LSAPResult", "col_ind"),
               ("AuctionResult", "prices"), ("DistributedResult", "col4row")]


@pytest.mark.parametrize(("name", "key"), ARRAY_EDITS)
def test_an_edited_array_fails_its_checksum(records, name, key, tmp_path):
    path = records[name].save(tmp_path / "rec")
    _, npz = result_paths(path)
    with np.load(npz) as z:
        arrays = {k: z[k].copy() for k in z.files}
    a = arrays[key]
    a.flat[0] = a.flat[-1] + 1  # same dtype and shape, other bytes
    np.savez(npz, **arrays)
    with pytest.raises(ResultFileError, match="checksum"):
        type(records[name]).load(path)


def test_a_consistent_but_wrong_assignment_is_refused(records, tmp_path):
    """Checksums recomputed, so only the class's own check can see it: two vehicles on
    one slot."""
    rec = records["DistributedResult"]
    path = rec.save(tmp_path / "rec")
    _, npz = result_paths(path)
    cols = np.array(rec.col4row)
    cols[1] = cols[0]
    np.savez(npz, col4row=cols)
    doc = json.loads(path.read_text())
    import hashlib

    doc["arrays"]["col4row"]["sha256"] = hashlib.sha256(cols.tobytes()).hexdigest()
    path.write_text(json.dumps(doc))
    with pytest.raises(ResultFileError, match="two rows"):
        type(rec).load(path)


def test_a_lyapunov_matrix_that_is_not_psd_is_refused(records, tmp_path):
    rec = records["LMICertificate"]
    path = rec.save(tmp_path / "rec")
    _, npz = result_paths(path)
    p = -np.stack(rec.lyapunov)
    np.savez(npz, tau_max=np.asarray(rec.tau_max), lyapunov=p)
    doc = json.loads(path.read_text())
    import hashlib

    doc["arrays"]["lyapunov"]["sha256"] = hashlib.sha256(p.tobytes()).hexdigest()
    path.write_text(json.dumps(doc))
    with pytest.raises(ResultFileError, match="positive semidefinite"):
        LMICertificate.load(path)


# ------------------------------------------------------------------ what stayed
def test_linear_sum_assignment_still_returns_scipy_s_pair():
    from scipy.optimize import linear_sum_assignment as scipy_lsa

    c = np.array([[4.0, 1, 3], [2, 0, 5], [3, 2, 2]])
    got = linear_sum_assignment(c)
    assert isinstance(got, tuple) and len(got) == 2
    want = scipy_lsa(c)
    assert c[got].sum() == c[want].sum() == 5.0
    rows, cols = linear_sum_assignment(c, method="auto")  # unpacks like scipy's
    np.testing.assert_array_equal(rows, [0, 1, 2])


def test_certificate_report_file_is_the_protocol_file(tmp_path):
    """``out=`` writes the report that the CLI prints, readable by load_result."""
    cert = certify_schedule(RING4, 0.39, kind="periodic", trials=0, out=tmp_path)
    assert cert.report is not None and Path(cert.report).is_file()
    back = optform.load_result(cert.report)
    assert isinstance(back, TriggerCertificate) and back.to_dict() == cert.to_dict()
    assert back.lyapunov_matrix.shape == (1, 4, 4)
    assert not result_paths(cert.report)[1].name.startswith(".")


def test_certificate_nonfinite_numbers_are_floats_in_attributes_and_strings_in_json(records):
    cert = records["TriggerCertificate-rule"]
    assert cert.schedule_fact["tau_max_max"] == math.inf
    assert cert.to_dict()["schedule_fact"]["tau_max_max"] == "inf"


def test_sweep_summary_json_has_no_bare_infinity(records):
    d = records["SweepSummary"].to_dict()
    assert d["case_timeout"] == "inf"
    json.dumps(d, allow_nan=False)


def test_lmi_certificate_to_dict_without_matrices(records):
    cert = records["LMICertificate"]
    assert "lyapunov" not in cert.to_dict(matrices=False)
    assert np.asarray(cert.to_dict()["lyapunov"]).shape == (len(cert.lyapunov), 4, 4)
