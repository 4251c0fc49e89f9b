"""The database under attack: another schema version, triggers, views, virtual tables,
foreign indexes, corrupted or foreign files, two designs sharing a file, a changed
design under an old name, and an old (version 1) file. Nothing stored is ever lost."""

from __future__ import annotations

import hashlib
import json
import sqlite3

import pytest
from _sweep_helpers import base_scenario
from test_sweep_cli import run_command

from optform.errors import OptformError
from optform.sweep import Design, ResultStore, SweepDatabaseError, run
from optform.sweep._store import SCHEMA_VERSION


def _design(name="a", gains=(0.3, 0.5), seeds=2):
    return Design(base=base_scenario(), parameters={"gain": list(gains)}, seeds=seeds,
                  name=name)


def _filled(tmp_path, name="a") -> tuple:
    db = tmp_path / "s.sqlite"
    d = _design(name)
    s = run(d, db, progress=False)
    assert s.complete
    return db, d


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _raw(db, *sql):
    con = sqlite3.connect(db)
    for q in sql:
        con.execute(q)
    con.commit()
    con.close()


def _count(db) -> int:
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
    finally:
        con.close()


# ------------------------------------------------------------------ refused databases
@pytest.mark.parametrize("sql, match", [
    (["UPDATE meta SET value = '99' WHERE key = 'schema_version'"],
     r"schema_version=99: this optform reads versions 1 and 2"),
    (["UPDATE meta SET value = 'two' WHERE key = 'schema_version'"],
     r"no readable schema_version \(found 'two'\)"),
    (["DELETE FROM meta WHERE key = 'schema_version'"], r"no readable schema_version"),
    (["CREATE TRIGGER eat AFTER INSERT ON cases BEGIN DELETE FROM cases; END"],
     r"has a trigger 'eat' .*DROP TRIGGER eat"),
    (["CREATE TABLE log (x)", "CREATE TRIGGER spy BEFORE UPDATE ON meta BEGIN "
      "INSERT INTO log VALUES (1); END"], r"has a trigger 'spy'"),
    (["CREATE VIEW v AS SELECT * FROM cases"], r"has a view 'v'"),
    (["CREATE VIRTUAL TABLE f USING rtree(id, a, b)"], r"virtual \(foreign\) table 'f'"),
    (["CREATE UNIQUE INDEX one_per_sweep ON cases (sweep, key)"],
     r"index 'one_per_sweep' on table 'cases' that optform did not create"),
    (["DROP TABLE inflight"], r"lacks the table\(s\) inflight"),
    (["ALTER TABLE cases ADD COLUMN extra TEXT"], r"table 'cases' whose schema is not optform's"),
])
def test_a_tampered_database_is_refused_and_left_unchanged(tmp_path, sql, match):
    db, d = _filled(tmp_path)
    n = _count(db)
    _raw(db, *sql)
    before = _digest(db)
    with pytest.raises(SweepDatabaseError, match=match) as err:
        ResultStore(db)
    assert str(db) in str(err.value) and "the file was not changed" in str(err.value)
    with pytest.raises(SweepDatabaseError, match=match):
        run(d, db, progress=False)
    assert _digest(db) == before
    if "DELETE FROM cases" not in " ".join(sql):
        assert _count(db) == n


def test_a_delete_trigger_does_not_discard_rows(tmp_path):
    # the attack of the issue: ok 2, written 4, stored 0, rc 0; now refused up front
    db = tmp_path / "t.sqlite"
    ResultStore(db).close()
    _raw(db, "CREATE TRIGGER drop_rows AFTER INSERT ON cases BEGIN DELETE FROM cases "
         "WHERE key = NEW.key; END")
    f = tmp_path / "d.toml"
    f.write_text(_toml("t"))
    with pytest.raises(SweepDatabaseError, match="trigger 'drop_rows'"):
        run_command(_args(f, db))


def test_tables_of_your_own_are_left_alone(tmp_path):
    db, d = _filled(tmp_path)
    _raw(db, "CREATE TABLE my_notes (note TEXT)", "CREATE INDEX my_idx ON my_notes (note)",
         "INSERT INTO my_notes VALUES ('kept')")
    s = run(d, db, progress=False)
    assert s.skipped == 4
    con = sqlite3.connect(db)
    assert con.execute("SELECT note FROM my_notes").fetchall() == [("kept",)]
    con.close()


@pytest.mark.parametrize("content, match", [
    (b"this is a text file, not a database\n" * 40, "is not an SQLite database"),
    (bytes(range(256)) * 64, "is not an SQLite database"),
])
def test_a_file_that_is_not_sqlite_is_refused(tmp_path, content, match):
    db = tmp_path / "x.sqlite"
    db.write_bytes(content)
    with pytest.raises(SweepDatabaseError, match=match):
        run(_design(), db, progress=False)
    assert db.read_bytes() == content


def test_another_sqlite_database_is_not_written_into(tmp_path):
    db = tmp_path / "other.sqlite"
    _raw(db, "CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")
    before = _digest(db)
    with pytest.raises(SweepDatabaseError, match=r"not an optform sweep database \(tables: "
                       r"customers\)"):
        ResultStore(db)
    assert _digest(db) == before


@pytest.mark.parametrize("where", ["middle", "header-tail", "truncated"])
def test_a_corrupted_database_gives_an_optform_error(tmp_path, where):
    db, d = _filled(tmp_path)
    con = sqlite3.connect(db)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")  # every row in the main file
    con.close()
    data = bytearray(db.read_bytes())
    page = 4096
    if where == "middle":  # garbage over the second page onwards (tables' b-trees)
        data[page:page * 3] = bytes((i * 37 + 11) % 256 for i in range(page * 2))
    elif where == "header-tail":  # page size and counts in the header
        data[16:100] = b"\xff" * 84
    else:
        data = data[: page + 100]
    db.write_bytes(bytes(data))
    for fn in (lambda: ResultStore(db), lambda: run(d, db, progress=False)):
        with pytest.raises(SweepDatabaseError) as err:
            fn()
        assert not isinstance(err.value, sqlite3.Error)
        assert str(db) in str(err.value)
        assert any(w in str(err.value) for w in ("corrupted", "malformed", "not a database",
                                                 "cannot be opened"))


def test_an_empty_file_is_a_new_database(tmp_path):
    db = tmp_path / "e.sqlite"
    db.write_bytes(b"")
    s = run(_design(), db, progress=False)
    assert s.complete and s.stored["ok"] == 4


# ------------------------------------------------------------------ designs sharing a file
def test_two_designs_with_the_same_cases_each_see_all_their_rows(tmp_path):
    # the issue: 26 / 74 of 100, both rc 0. Cases are shared, rows listed for both.
    db = tmp_path / "shared.sqlite"
    a = _design("a", gains=(0.3, 0.5, 1.0), seeds=4)
    b = _design("b", gains=(0.3, 0.5, 1.0), seeds=4)
    sa = run(a, db, progress=False)
    sb = run(b, db, progress=False)  # every case is already there: none runs again
    assert (sa.ran, sa.stored) == (12, {"ok": 12, "failed": 0})
    assert (sb.ran, sb.skipped, sb.stored, sb.complete) == (0, 12, {"ok": 12, "failed": 0},
                                                           True)
    with ResultStore(db) as st:
        assert st.counts("a") == st.counts("b") == {"ok": 12, "failed": 0}
        assert {r["key"] for r in st.rows(sweep="a")} == {c.key for c in a.cases()}
        assert {r["key"] for r in st.rows(sweep="b")} == {c.key for c in b.cases()}
        assert all(r["sweep"] == "b" for r in st.rows(sweep="b"))
        assert st.designs() == ["a", "b"]
        assert st.counts() == {"ok": 12, "failed": 0}  # each case stored once


def test_overlapping_designs_share_only_their_common_cases(tmp_path):
    db = tmp_path / "o.sqlite"
    a = _design("a", gains=(0.3, 0.5), seeds=2)
    b = _design("b", gains=(0.5, 1.0), seeds=2)
    run(a, db, progress=False)
    sb = run(b, db, progress=False)
    assert (sb.skipped, sb.ran) == (2, 2)
    with ResultStore(db) as st:
        assert st.counts("a")["ok"] == st.counts("b")["ok"] == 4
        assert st.counts()["ok"] == 6


def test_a_changed_design_under_the_same_name_is_refused(tmp_path):
    db, d = _filled(tmp_path, "a")
    changed = _design("a", gains=(0.3, 0.5, 2.0))
    with pytest.raises(SweepDatabaseError, match=r"already holds a design named 'a' with "
                       r"other content .*Its 4 stored rows are kept.*another name"):
        run(changed, db, progress=False)
    with ResultStore(db) as st:
        assert st.counts("a") == {"ok": 4, "failed": 0}
    # renamed, it reuses the 4 shared cases and runs only the new ones
    s = run(Design(base=changed.base, parameters=changed.parameters, seeds=changed.seeds,
                   name="a2"), db, progress=False)
    assert (s.skipped, s.ran, s.complete) == (4, 2, True)
    # running options are not the design's identity
    same = Design(base=d.base, parameters=d.parameters, seeds=d.seeds, name="a",
                  save_results=True, case_timeout=30.0)
    assert same.identity() == d.identity()


# ------------------------------------------------------------------ version 1 files
_V1 = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS cases (
    key TEXT PRIMARY KEY,
    sweep TEXT NOT NULL,
    seed INTEGER,
    params TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    stats TEXT,
    error TEXT,
    traceback TEXT,
    wall_time_s REAL,
    finished_at REAL NOT NULL,
    worker TEXT,
    attempts INTEGER NOT NULL DEFAULT 1,
    result_path TEXT,
    scenario TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS cases_sweep ON cases (sweep, status);
INSERT INTO meta VALUES ('schema_version', '1');
"""


def test_a_version_1_database_is_migrated_without_losing_a_row(tmp_path):
    d = _design("old")
    db = tmp_path / "v1.sqlite"
    con = sqlite3.connect(db)
    con.executescript(_V1)
    cases = d.cases()
    for c in cases[:3]:  # three rows written by the old code
        con.execute("INSERT INTO cases (key, sweep, seed, params, status, stats, finished_at, "
                    "scenario) VALUES (?, 'old', ?, ?, 'ok', ?, 0, ?)",
                    (c.key, c.seed, json.dumps(c.params), json.dumps({"surfacings": 1}),
                     json.dumps(c.scenario)))
    con.commit()
    con.close()
    with ResultStore(db) as st:
        assert st.schema_version == SCHEMA_VERSION
        assert st.counts("old") == {"ok": 3, "failed": 0}
    s = run(d, db, progress=False)
    assert (s.skipped, s.ran, s.complete) == (3, 1, True)


# ------------------------------------------------------------------ exit codes
def _toml(name):
    return f"""
[sweep]
name = "{name}"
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
gain = [0.3, 0.5]
"""


def _args(f, db, *extra):
    from test_sweep_cli import _parse

    return _parse([str(f), "--db", str(db), "--quiet", *extra])


def test_a_store_that_loses_rows_gives_exit_code_1(tmp_path, monkeypatch, capsys):
    # whatever the cause, a sweep that stored 0 of its cases must not exit 0
    f = tmp_path / "d.toml"
    f.write_text(_toml("lossy"))
    monkeypatch.setattr(ResultStore, "record_many", lambda self, rows: len(list(rows)))
    assert run_command(_args(f, tmp_path / "l.sqlite")) == 1
    err = capsys.readouterr().err
    assert "4 without a row of 4 cases" in err


def test_two_designs_on_one_database_both_exit_0_with_all_rows(tmp_path, capsys):
    db = tmp_path / "s.sqlite"
    for name in ("a", "b"):
        f = tmp_path / f"{name}.toml"
        f.write_text(_toml(name))
        assert run_command(_args(f, db)) == 0
    with ResultStore(db) as st:
        assert st.counts("a") == st.counts("b") == {"ok": 4, "failed": 0}


def test_database_errors_are_optform_errors(tmp_path):
    f = tmp_path / "d.toml"
    f.write_text(_toml("a"))
    db = tmp_path / "x.sqlite"
    db.write_bytes(b"garbage" * 100)
    with pytest.raises(OptformError):
        run_command(_args(f, db))
    with pytest.raises(ValueError):  # and a built-in class, for callers without optform
        run_command(_args(f, db))
