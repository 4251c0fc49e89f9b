"""run(), the store and the local executors: results, reruns, exports, bad input."""

from __future__ import annotations

import csv
import json
import math
import sqlite3

import numpy as np
import pytest
from _sweep_helpers import base_scenario

import optform
from optform.errors import InvalidParameterError, UnknownNameError
from optform.sweep import (
    Dask,
    Design,
    Processes,
    ResultStore,
    Serial,
    auto_batch,
    executor_from_name,
    run,
)

PERIODS = [0.3, 0.45, 0.7]
HORIZON = 5.0


def _design(**kw):
    args = {"base": base_scenario(horizon=HORIZON),
            "parameters": {"communication.period": PERIODS}, "seeds": 2, "name": "t"}
    return Design(**(args | kw))


def test_rows_match_the_closed_form_surfacing_count(tmp_path):
    # a common period tau over horizon H surfaces each of the N vehicles floor(H / tau)
    # times after the t = 0 deployment (zero-order hold, [P] Fig 1)
    s = run(_design(), tmp_path / "a.sqlite", progress=False)
    assert (s.total, s.ran, s.ok, s.failed, s.skipped) == (6, 6, 6, 0, 0)
    with ResultStore(tmp_path / "a.sqlite") as st:
        recs = st.records()
    assert len(recs) == 6
    for r in recs:
        tau = r["communication.period"]
        assert r["surfacings"] == 4 * math.floor(HORIZON / tau)
        assert r["status"] == "ok" and r["sweep"] == "t"


def test_stored_stats_equal_a_direct_simulation(tmp_path):
    d = _design()
    run(d, tmp_path / "a.sqlite", progress=False)
    with ResultStore(tmp_path / "a.sqlite") as st:
        rows = {r["key"]: r for r in st.rows()}
    for case in d.cases()[:3]:
        direct = optform.simulate(optform.Scenario.from_dict(case.scenario), progress=False)
        stored = rows[case.key]["stats"]
        assert stored["surfacings"] == direct.stats["surfacings"]
        assert stored["final_error"] == pytest.approx(direct.stats["final_error"], rel=1e-12)
        assert rows[case.key]["scenario"] == case.scenario


def test_rerun_skips_finished_and_retry_failed_replaces(tmp_path):
    db = tmp_path / "a.sqlite"
    d = _design(parameters={"communication.period": [0.3, -1.0]})
    first = run(d, db, progress=False)
    assert (first.ok, first.failed) == (2, 2)
    again = run(d, db, progress=False)
    assert (again.ran, again.skipped) == (0, 4)
    retry = run(d, db, retry_failed=True, progress=False)
    assert (retry.ran, retry.failed, retry.written) == (2, 2, 2)
    with ResultStore(db) as st:
        failed = st.rows(status="failed")
        assert {r["attempts"] for r in failed} == {2}
        assert st.counts() == {"ok": 2, "failed": 2}


def test_an_open_store_serves_many_designs_and_equals_the_path_form(tmp_path):
    # two designs sharing cases, run into one open store: the rows equal those of the
    # path form in a second file, the shared cases run once, and the store stays open
    a = _design(name="a")
    b = _design(name="b", parameters={"communication.period": PERIODS[1:] + [0.9]})
    with ResultStore(tmp_path / "open.sqlite") as st:
        sa = run(a, st, progress=False)
        sb = run(b, st, progress=False)
        assert not st.closed
        assert (sa.ran, sb.ran, sb.skipped) == (6, 2, 4)
        rows_open = {r["key"]: r["stats"]["surfacings"] for r in st.rows()}
    run(a, tmp_path / "path.sqlite", progress=False)
    run(b, tmp_path / "path.sqlite", progress=False)
    with ResultStore(tmp_path / "path.sqlite") as st:
        assert {r["key"]: r["stats"]["surfacings"] for r in st.rows()} == rows_open
    assert st.closed
    with pytest.raises(InvalidParameterError, match="is closed"):
        run(a, st, progress=False)


def test_processes_and_serial_agree(tmp_path):
    d = _design(seeds=3)
    run(d, tmp_path / "s.sqlite", executor="serial", progress=False)
    s = run(d, tmp_path / "p.sqlite", executor="processes", workers=2, batch=2,
            progress=False)
    assert (s.ok, s.workers, s.batch, s.executor) == (9, 2, 2, "processes")
    with ResultStore(tmp_path / "s.sqlite") as a, ResultStore(tmp_path / "p.sqlite") as b:
        ra = {r["key"]: r["stats"] for r in a.rows()}
        rb = {r["key"]: r["stats"] for r in b.rows()}
        workers = {r["worker"] for r in b.rows()}
    assert ra.keys() == rb.keys()
    for k in ra:
        assert ra[k]["surfacings"] == rb[k]["surfacings"]
        assert ra[k]["final_error"] == rb[k]["final_error"]
    assert len(workers) >= 1 and all(":" in w for w in workers)


def test_save_results_writes_loadable_files(tmp_path):
    d = _design(save_results=True, seeds=1)
    run(d, tmp_path / "a.sqlite", progress=False)
    with ResultStore(tmp_path / "a.sqlite") as st:
        recs = st.records()
    for r in recs:
        res = optform.Result.load(r["result_path"])
        assert res.stats["surfacings"] == r["surfacings"]


def test_progress_line_has_rate_and_time_left(tmp_path, capsys):
    run(_design(), tmp_path / "a.sqlite", progress=True)
    err = capsys.readouterr().err
    assert "[sweep t] 6/6 cases (0 failed)" in err
    assert "cases/s" in err and "left" in err


# ------------------------------------------------------------------ store
def test_store_keeps_ok_rows_and_replaces_failed(tmp_path):
    with ResultStore(tmp_path / "s.sqlite") as st:
        base = {"sweep": "x", "seed": 0, "params": {}, "scenario": {}}
        assert st.record(base | {"key": "a", "status": "failed", "error": "E"})
        assert st.record(base | {"key": "a", "status": "ok", "stats": {"v": 1}})
        assert not st.record(base | {"key": "a", "status": "failed", "error": "late"})
        assert not st.record(base | {"key": "a", "status": "ok", "stats": {"v": 2}})
        (row,) = st.rows()
        assert (row["status"], row["stats"], row["attempts"]) == ("ok", {"v": 1}, 2)
        assert st.integrity_check() == "ok"
        with pytest.raises(InvalidParameterError, match="status='done' is invalid"):
            st.record(base | {"key": "b", "status": "done"})


def test_store_is_in_wal_mode(tmp_path):
    ResultStore(tmp_path / "s.sqlite").close()
    con = sqlite3.connect(tmp_path / "s.sqlite")
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con.close()


def test_csv_and_table_exports(tmp_path):
    d = _design(parameters={"communication.period": [0.3, -1.0]})
    run(d, tmp_path / "a.sqlite", progress=False)
    with ResultStore(tmp_path / "a.sqlite") as st:
        recs = st.records()
        table = st.table()
        path = st.to_csv(tmp_path / "out" / "a.csv")
        try:
            import pandas  # noqa: F401 - optional: not a dependency of optform
        except ImportError:
            frame = None
            with pytest.raises(ImportError, match="to_pandas needs pandas"):
                st.to_pandas()
        else:
            frame = st.to_pandas()
    assert len({len(v) for v in table.values()}) == 1  # rectangular
    assert table["key"] == [r["key"] for r in recs]
    with path.open() as fh:
        back = list(csv.DictReader(fh))
    assert [r["key"] for r in back] == [r["key"] for r in recs]
    for r, b in zip(recs, back, strict=True):
        assert b["status"] == r["status"]
        if r["status"] == "ok":
            assert int(b["surfacings"]) == r["surfacings"]
            assert float(b["final_error"]) == r["final_error"]
        else:
            assert b["surfacings"] == "" and "period=-1.0" in b["error"]
    if frame is not None:
        assert frame.shape == (4, len(table))
        assert np.isnan(frame.loc[frame.status == "failed", "final_error"].astype(float)).all()


def test_failed_rows_keep_the_traceback(tmp_path):
    run(_design(parameters={"communication.period": [0.3, -1.0]}), tmp_path / "a.sqlite",
        progress=False)
    with ResultStore(tmp_path / "a.sqlite") as st:
        failed = st.rows(status="failed")
    assert len(failed) == 2
    for r in failed:
        assert r["error"].startswith("ScenarioError:") and "period=-1.0" in r["error"]
        assert "Traceback (most recent call last)" in r["traceback"]
        assert r["stats"] is None


def test_design_is_recorded_with_its_identity(tmp_path):
    d = _design()
    run(d, tmp_path / "a.sqlite", progress=False)
    with ResultStore(tmp_path / "a.sqlite") as st:
        rec = st.design("t")
    assert rec["identity"] == d.identity() and rec["n_cases"] == len(d.cases())
    assert {c.key for c in Design.from_dict(rec["spec"]).cases()} == {c.key for c in d.cases()}
    assert json.dumps(rec["spec"])


def test_auto_batch():
    assert auto_batch(200, 2) == 13  # ceil(200 / 16)
    assert auto_batch(5, 2) == 1
    assert auto_batch(10**6, 2) == 64
    assert auto_batch(0, 2) == 1


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("kwargs, match", [
    ({"executor": "processes", "workers": 0}, "workers=0 is invalid"),
    ({"executor": "serial", "scheduler": "tcp://x:1"}, "needs executor='dask'"),
    ({"batch": 0}, "batch=0 is invalid"),
    ({"batch": 2.5}, "batch=2.5 is invalid"),
    ({"executor": Serial(), "workers": 2}, "go into the executor object"),
])
def test_bad_run_arguments(tmp_path, kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        run(_design(), tmp_path / "a.sqlite", progress=False, **kwargs)


def test_bad_design_and_db_arguments(tmp_path):
    with pytest.raises(InvalidParameterError, match="design=3 is invalid"):
        run(3, tmp_path / "a.sqlite")
    with pytest.raises(InvalidParameterError, match="is a folder"):
        run(_design(), tmp_path)
    for bad in (None, 5, ""):
        with pytest.raises(InvalidParameterError, match="expected the path of an SQLite file"):
            run(_design(), bad)


@pytest.mark.parametrize("factory, match", [
    (lambda: Processes(workers=-1), "workers=-1 is invalid"),
    (lambda: Processes(start_method="teleport"), "start_method='teleport' is not available"),
    (lambda: Processes(max_attempts=0), "max_attempts=0 is invalid"),
    (lambda: Dask(timeout=0), "timeout=0 is invalid"),
    (lambda: Dask(scheduler=""), "scheduler='' is invalid"),
    (lambda: Dask(start_method="thread"), "start_method='thread' is invalid"),
])
def test_bad_executor_arguments(factory, match):
    with pytest.raises(InvalidParameterError, match=match):
        factory()


@pytest.mark.parametrize("bad", [None, "cluster", "Serial", "", 3, ["serial"]])
def test_an_unknown_executor_names_every_choice(bad, tmp_path):
    from optform.sweep import EXECUTORS

    for call in (lambda: executor_from_name(bad), lambda: run(_design(), tmp_path / "x.sqlite",
                                                               executor=bad, progress=False)):
        with pytest.raises(UnknownNameError, match=r"^executor=.* is not known") as info:
            call()
        for name in EXECUTORS.names():
            assert repr(name) in str(info.value)
    assert not (tmp_path / "x.sqlite").exists()


@pytest.mark.parametrize("name", ["serial", "processes", "dask"])
def test_executor_names_resolve_through_the_registry(name):
    from optform._registry import registries
    from optform.sweep import EXECUTORS

    assert registries()["executor"] is EXECUTORS
    ex = executor_from_name(name, workers=1 if name == "serial" else 2)
    assert type(ex) is EXECUTORS.get(name) and ex.name == name
    assert EXECUTORS.name_of(ex) == name
    assert executor_from_name(ex) is ex  # an executor object passes through


def test_workers_are_a_positive_count_and_the_serial_executor_takes_one():
    # issue 23: workers=0 and workers=7 with the serial executor were accepted and ignored
    for bad in (0, -1, 2.5, True, "2"):
        with pytest.raises(InvalidParameterError, match="workers="):
            executor_from_name("processes", workers=bad)
    with pytest.raises(InvalidParameterError, match="workers=7 is invalid for the serial"):
        executor_from_name("serial", workers=7)
    assert executor_from_name("serial", workers=1).n_workers == 1


def test_executor_options_that_contradict_the_executor():
    with pytest.raises(InvalidParameterError, match="scheduler='tcp://h:1' needs executor='dask'"):
        executor_from_name("serial", scheduler="tcp://h:1")
    with pytest.raises(InvalidParameterError, match="isolate=False is invalid for the processes"):
        executor_from_name("processes", isolate=False)
    with pytest.raises(InvalidParameterError, match="isolate"):
        executor_from_name("serial", isolate="false")
    assert executor_from_name("serial", isolate=True).isolate
    assert executor_from_name("dask").isolate and not executor_from_name("dask", isolate=False).isolate
