"""SQLite result store for sweeps: one row per finished case, crash-safe (docs/corrections.md, D7).

The database runs in WAL mode with a busy timeout, so a reader never blocks
the writer and two sweeps may write to the same file at once. A row is
written only when its case has finished (``status`` "ok" with its metrics, or
"failed" with the error and traceback) and is committed at once, so a sweep
killed at any instant leaves complete rows only; the case key is the primary
key, so a case is stored at most once. A finished "ok" row is never
overwritten; a "failed" row is replaced when the case is retried. Nothing is
ever deleted from ``cases``.

Tables (schema version 2):

``cases``
    One row per case key (the design that stored it first in ``sweep``).
``designs``
    One row per design name: its identity (:meth:`Design.identity`), its
    canonical content and its number of cases. A second design under a name
    already recorded with another identity is refused.
``members``
    Which cases belong to which design. Cases are shared: a design whose cases
    another design already ran lists them as its own without running them again,
    so every design sees all of its rows.
``inflight``
    Cases handed to an executor and not yet stored, with the process that took
    them; a case left there by a process that died (it may have crashed that
    process) runs in a child process on the next run.
``meta``
    ``schema_version``.

Opening checks that the file is an SQLite database of a schema version this
code reads (1, migrated in place, or 2), that it passes ``PRAGMA quick_check``,
and that it holds no trigger, view or virtual table (each could change or hide
rows: a delete trigger would silently discard every row) and no foreign index
on these tables. Tables of your own next to them are left alone. Every SQLite
error becomes a :class:`SweepDatabaseError` naming the file.
"""

from __future__ import annotations

import csv
import json
import os
import re
import sqlite3
import time
from pathlib import Path

from .._json import json_default
from .._validation import check_bool, describe
from ..errors import InvalidParameterError
from ._errors import SweepDatabaseError

__all__ = ["ResultStore", "STATUSES", "SCHEMA_VERSION"]

STATUSES = ("ok", "failed")
#: Version written by this code; versions 1 (no designs, members, inflight) is
#: migrated on open, any other is refused.
SCHEMA_VERSION = 2
APPLICATION_ID = 0x4F505446  # "OPTF" in the SQLite header

_TABLES = {
    "meta": "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
    "cases": """CREATE TABLE cases (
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
)""",
    "designs": """CREATE TABLE designs (
    name TEXT PRIMARY KEY,
    identity TEXT NOT NULL,
    spec TEXT NOT NULL,
    n_cases INTEGER NOT NULL,
    created_at REAL NOT NULL
)""",
    "members": """CREATE TABLE members (
    design TEXT NOT NULL,
    key TEXT NOT NULL,
    PRIMARY KEY (design, key)
) WITHOUT ROWID""",
    "inflight": """CREATE TABLE inflight (
    key TEXT NOT NULL,
    owner TEXT NOT NULL,
    started_at REAL NOT NULL,
    PRIMARY KEY (key, owner)
) WITHOUT ROWID""",
}
_INDEXES = {
    "cases_sweep": "CREATE INDEX cases_sweep ON cases (sweep, status)",
    "members_key": "CREATE INDEX members_key ON members (key)",
}
_V1_TABLES = ("meta", "cases")

_COLUMNS = ("key", "sweep", "seed", "params", "status", "stats", "error", "traceback",
            "wall_time_s", "finished_at", "worker", "attempts", "result_path", "scenario")
_CHUNK = 500  # keys per "IN (...)" query (SQLite allows 999 variables in old builds)
_HEADER = b"SQLite format 3\x00"
_ROLLED_BACK = "this write was rolled back, the rows stored before are kept"


def _dumps(obj) -> str:
    return json.dumps(obj, default=json_default, sort_keys=True)


def _norm_sql(sql: str) -> str:
    s = re.sub(r"\s+", " ", sql.strip().lower())
    s = s.replace("if not exists ", "")
    return re.sub(r"\s*([(),])\s*", r"\1", s)


def _user_objects(objs) -> list:
    return [o for o in objs if not o[1].startswith("sqlite_")]


def _chunks(seq, n=_CHUNK):
    seq = list(seq)
    for i in range(0, len(seq), n):
        yield seq[i:i + n]


class ResultStore:
    """A sweep database (SQLite file, WAL mode).

    Parameters
    ----------
    path : str or Path
        Database file; created with its folder if absent.
    timeout : float
        Seconds to wait for another writer's lock before failing (s).

    Raises
    ------
    SweepDatabaseError
        If the file is not an SQLite database, is corrupted, has a schema version
        other than 1 or 2, or holds triggers, views, virtual tables or foreign
        indexes on the sweep tables (nothing in it is changed then).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> db = pathlib.Path(tempfile.mkdtemp()) / "s.sqlite"
    >>> with ResultStore(db) as st:
    ...     st.record({"key": "k1", "sweep": "demo", "seed": 0, "params": {"gain": 1.0},
    ...                "status": "ok", "stats": {"surfacings": 12}, "scenario": {}})
    ...     st.table()["surfacings"], st.counts("demo")
    True
    ([12], {'ok': 1, 'failed': 0})
    """

    def __init__(self, path, *, timeout: float = 60.0):
        self._conn = None
        if not isinstance(path, str | os.PathLike) or not str(path):
            raise InvalidParameterError(
                f"db={describe(path)} is invalid: expected the path of an SQLite file")
        if isinstance(timeout, bool) or not isinstance(timeout, int | float) \
                or not 0 < timeout < float("inf"):
            raise InvalidParameterError(f"timeout={describe(timeout)} is invalid: expected "
                                        "seconds > 0 (finite)")
        self.path = Path(path)
        if self.path.exists() and self.path.is_dir():
            raise InvalidParameterError(f"db={str(path)!r} is a folder: expected a database file")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InvalidParameterError(
                f"db={str(path)!r}: its folder cannot be created ({exc}): expected a "
                "writable location") from None
        self._check_header()
        try:
            self._conn = sqlite3.connect(str(self.path), timeout=timeout,
                                         isolation_level=None)
        except sqlite3.Error as exc:
            raise self._error("cannot be opened", exc) from None
        try:
            with self._guard("cannot be opened"):
                self._conn.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
                self._conn.execute("PRAGMA trusted_schema = OFF")
                objs = self._objects()
                if _user_objects(objs):  # an existing file: nothing is written before it passes
                    self._check_objects(objs)
                    self.schema_version  # noqa: B018 - raises for an unknown version
                mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
                if str(mode).lower() != "wal":  # pragma: no cover - some network filesystems
                    raise SweepDatabaseError(
                        f"db={str(path)!r}: SQLite refused WAL mode (got {mode!r}); use a "
                        "local file")
                self._conn.execute("PRAGMA synchronous = NORMAL")
                self._open_schema()
        except BaseException:
            self.close()
            raise

    # -------------------------------------------------------------- checks on open
    def _error(self, what: str, exc: Exception | None = None,
               tail: str = "the file was not changed") -> SweepDatabaseError:
        detail = f" ({type(exc).__name__}: {exc})" if exc is not None else ""
        if isinstance(exc, sqlite3.DatabaseError) and not isinstance(
                exc, sqlite3.OperationalError | sqlite3.IntegrityError):
            what = f"{what}: it is corrupted or not an SQLite database"
        return SweepDatabaseError(
            f"db={str(self.path)!r} {what}{detail}: expected an optform sweep database "
            f"(SQLite) or a new file; {tail}")

    def _guard(self, what: str):
        store = self

        class _G:
            def __enter__(self):
                return self

            def __exit__(self, et, ev, tb):
                if ev is not None and isinstance(ev, sqlite3.Error):
                    raise store._error(what, ev) from None
                return False

        return _G()

    def _check_header(self):
        """Refuse, before SQLite opens it, a path that is not a regular file (a FIFO would
        block, a device never end) and a file that does not start with SQLite's header
        (the message never quotes the file's bytes)."""
        if not os.path.lexists(self.path):
            return
        from .._io import open_regular

        def error(text):
            return SweepDatabaseError(f"{text} (nothing was written)")

        try:
            with open_regular(self.path, "db", error, label=f"db={str(self.path)!r}") as fh:
                head = fh.read(len(_HEADER))
        except OSError as exc:
            raise self._error("cannot be read", exc) from None
        if head and head != _HEADER:
            raise self._error("is not an SQLite database (its first bytes are not SQLite's "
                              "header)")

    def _objects(self) -> list[tuple]:
        return self._conn.execute(
            "SELECT type, name, tbl_name, sql FROM sqlite_master").fetchall()

    def _open_schema(self):
        objs = self._objects()
        if not _user_objects(objs):
            self._write(self._create)
            objs = self._objects()
        self._check_objects(objs)
        version = self.schema_version
        if version == 1:
            self._write(self._migrate_from_1)
            self._check_objects(self._objects())
        check = self._conn.execute("PRAGMA quick_check").fetchall()
        if not check or check[0][0] != "ok":
            raise self._error("is corrupted (PRAGMA quick_check: "
                              + "; ".join(str(r[0]) for r in check[:3]) + ")")

    def _create(self, conn):
        if conn.execute("SELECT COUNT(*) FROM sqlite_master WHERE name NOT LIKE "
                        "'sqlite_%'").fetchone()[0]:
            return  # another process created it meanwhile
        for sql in (*_TABLES.values(), *_INDEXES.values()):
            conn.execute(sql)
        conn.execute("INSERT INTO meta (key, value) VALUES ('schema_version', ?)",
                     (str(SCHEMA_VERSION),))
        conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")

    def _check_objects(self, objs):
        ours = set(_TABLES)
        names = {name for typ, name, _, _ in objs if typ == "table"}
        for typ, name, tbl, sql in objs:
            if typ in ("trigger", "view"):
                raise self._error(
                    f"has a {typ} {name!r} (a {typ} can change, discard or hide stored rows; "
                    f"remove it with DROP {typ.upper()} {name} if it is yours)")
            if typ == "table" and sql and _norm_sql(sql).startswith("create virtual table"):
                raise self._error(f"has a virtual (foreign) table {name!r}")
            if name.startswith("sqlite_"):
                continue
            if typ == "table" and name in ours and _norm_sql(sql) != _norm_sql(_TABLES[name]):
                raise self._error(f"has a table {name!r} whose schema is not optform's "
                                  f"({sql!r})")
            if typ == "index" and tbl in ours and (
                    name not in _INDEXES or _norm_sql(sql) != _norm_sql(_INDEXES[name])):
                raise self._error(f"has an index {name!r} on table {tbl!r} that optform did "
                                  "not create")
        if not {"meta", "cases"} <= names:
            raise self._error(
                "is not an optform sweep database (tables: "
                + (", ".join(sorted(names)) or "none") + ")")

    @property
    def schema_version(self) -> int:
        """The schema version recorded in the file (refused unless 1 or 2)."""
        with self._guard("cannot be read"):
            row = self._conn.execute(
                "SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        raw = row[0] if row else None
        try:
            version = int(raw)
        except (TypeError, ValueError):
            raise self._error(f"has no readable schema_version (found {describe(raw)})") \
                from None
        if version not in (1, SCHEMA_VERSION):
            raise self._error(
                f"has schema_version={version}: this optform reads versions 1 and "
                f"{SCHEMA_VERSION} (a newer optform may have written it)")
        if version == SCHEMA_VERSION:
            tables = {r[0] for r in self._conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            missing = sorted(set(_TABLES) - tables)
            if missing:
                raise self._error(f"has schema_version={version} but lacks the table(s) "
                                  + ", ".join(missing))
        return version

    def _migrate_from_1(self, conn):
        row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        if row is None or row[0] != "1":
            return  # migrated by another process meanwhile
        for name in ("designs", "members", "inflight"):
            conn.execute(_TABLES[name])
        for sql in _INDEXES.values():
            conn.execute(sql.replace("CREATE INDEX", "CREATE INDEX IF NOT EXISTS"))
        # version 1 kept one design name per row: that design has the row
        conn.execute("INSERT OR IGNORE INTO members (design, key) SELECT sweep, key FROM cases")
        conn.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'",
                     (str(SCHEMA_VERSION),))
        conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")

    # -------------------------------------------------------------- plumbing
    def _write(self, fn, retries: int = 20):
        """Run ``fn(conn)`` in one immediate transaction, retrying on a busy database."""
        delay = 0.05
        for attempt in range(retries):
            try:
                self._conn.execute("BEGIN IMMEDIATE")
            except sqlite3.OperationalError as exc:
                busy = "locked" in str(exc) or "busy" in str(exc)
                if not busy or attempt == retries - 1:
                    raise self._error("cannot be written", exc, _ROLLED_BACK) from None
                time.sleep(delay)
                delay = min(delay * 2, 1.0)
                continue
            except sqlite3.Error as exc:
                raise self._error("cannot be written", exc, _ROLLED_BACK) from None
            try:
                out = fn(self._conn)
            except BaseException as exc:
                try:
                    self._conn.execute("ROLLBACK")
                except sqlite3.Error:
                    pass
                if isinstance(exc, sqlite3.Error):
                    raise self._error("cannot be written", exc, _ROLLED_BACK) from None
                raise
            try:
                self._conn.execute("COMMIT")
            except sqlite3.Error as exc:
                raise self._error("cannot be written", exc, _ROLLED_BACK) from None
            return out
        return None  # pragma: no cover

    def _query(self, sql: str, args=()) -> list[tuple]:
        with self._guard("cannot be read"):
            return self._conn.execute(sql, args).fetchall()

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run (or the file could not be opened)."""
        return self._conn is None

    def close(self):
        """Close the connection."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -------------------------------------------------------------- designs
    def register_design(self, name: str, identity: str, spec: dict, n_cases: int) -> bool:
        """Record a design under ``name``; True if it is new, False if the same design
        (same identity) is there already.

        Raises
        ------
        SweepDatabaseError
            If ``name`` is recorded with another identity (another design).
        """
        def reg(conn):
            row = conn.execute("SELECT identity, created_at, n_cases FROM designs "
                               "WHERE name = ?", (name,)).fetchone()
            if row is None:
                conn.execute("INSERT INTO designs (name, identity, spec, n_cases, created_at) "
                             "VALUES (?, ?, ?, ?, ?)",
                             (name, identity, _dumps(spec), int(n_cases), time.time()))
                return True
            if row[0] == identity:
                return False
            when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(row[1]))
            stored = conn.execute("SELECT COUNT(*) FROM members WHERE design = ?",
                                  (name,)).fetchone()[0]
            raise SweepDatabaseError(
                f"db={str(self.path)!r} already holds a design named {name!r} with other "
                f"content (identity {row[0]}, {row[2]} cases, recorded {when}; this design "
                f"is {identity}): expected the same design under that name. Its {stored} "
                "stored rows are kept. To run the changed design give it another name (the "
                "cases it shares with the stored one are reused, not run again) or use "
                "another database")

        return self._write(reg)

    def design(self, name: str) -> dict | None:
        """``{"name", "identity", "spec", "n_cases", "created_at"}`` of a recorded design."""
        rows = self._query("SELECT name, identity, spec, n_cases, created_at FROM designs "
                           "WHERE name = ?", (name,))
        if not rows:
            return None
        n, ident, spec, count, created = rows[0]
        return {"name": n, "identity": ident, "spec": json.loads(spec), "n_cases": count,
                "created_at": created}

    def designs(self) -> list[str]:
        """Names of the designs recorded (and of any name rows were stored under)."""
        rows = self._query("SELECT name FROM designs UNION SELECT DISTINCT design FROM members")
        return sorted(r[0] for r in rows)

    def add_members(self, design: str, keys) -> None:
        """List stored cases ``keys`` as cases of ``design`` too."""
        keys = list(keys)
        if keys:
            self._write(lambda c: c.executemany(
                "INSERT OR IGNORE INTO members (design, key) VALUES (?, ?)",
                [(design, k) for k in keys]))

    def status_of(self, keys) -> dict[str, str]:
        """``{key: status}`` of the stored ones among ``keys``."""
        out = {}
        for chunk in _chunks(keys):
            q = f"SELECT key, status FROM cases WHERE key IN ({','.join('?' * len(chunk))})"
            out.update(dict(self._query(q, chunk)))
        return out

    # -------------------------------------------------------------- in flight
    def mark_inflight(self, keys, owner: str) -> None:
        """Record that ``owner`` (a process) took these cases and has not stored them."""
        now = time.time()
        rows = [(k, owner, now) for k in keys]
        if rows:
            self._write(lambda c: c.executemany(
                "INSERT OR REPLACE INTO inflight (key, owner, started_at) VALUES (?, ?, ?)",
                rows))

    def inflight(self) -> list[tuple[str, str, float]]:
        """``(key, owner, started_at)`` of every case taken and not stored."""
        return self._query("SELECT key, owner, started_at FROM inflight")

    def drop_inflight(self, keys=None, owner: str | None = None) -> None:
        """Forget in-flight entries (of ``keys``, of ``owner``, or both)."""
        def drop(conn):
            if keys is None:
                conn.execute("DELETE FROM inflight WHERE owner = ?", (owner,))
                return
            for chunk in _chunks(keys):
                q = f"DELETE FROM inflight WHERE key IN ({','.join('?' * len(chunk))})"
                if owner is None:
                    conn.execute(q, chunk)
                else:
                    conn.execute(q + " AND owner = ?", [*chunk, owner])

        self._write(drop)

    # -------------------------------------------------------------- writing
    def record(self, row: dict) -> bool:
        """Store one finished case and commit. Returns False if an "ok" row with the same
        key was already there (it is kept; a "failed" one is replaced)."""
        return self.record_many([row]) == 1

    def record_many(self, rows) -> int:
        """Store finished cases in one transaction; returns how many rows of ``cases``
        were written. Each case is also listed as a case of its ``sweep`` (design), and
        its in-flight entry is removed."""
        values = []
        for row in rows:
            status = row.get("status")
            if status not in STATUSES:
                raise InvalidParameterError(
                    f"status={describe(status)} is invalid: expected one of {STATUSES}")
            values.append((
                str(row["key"]), str(row.get("sweep", "sweep")), row.get("seed"),
                _dumps(row.get("params", {})), status,
                _dumps(row["stats"]) if row.get("stats") is not None else None,
                row.get("error"), row.get("traceback"), row.get("wall_time_s"),
                row.get("finished_at", time.time()), row.get("worker"),
                int(row.get("attempts", 1)), row.get("result_path"),
                _dumps(row.get("scenario", {}))))
        if not values:
            return 0

        def write(conn):
            before = conn.total_changes
            conn.executemany(
                f"INSERT INTO cases ({', '.join(_COLUMNS)}) VALUES ({', '.join('?' * 14)}) "
                "ON CONFLICT(key) DO UPDATE SET sweep=excluded.sweep, seed=excluded.seed, "
                "params=excluded.params, status=excluded.status, stats=excluded.stats, "
                "error=excluded.error, traceback=excluded.traceback, "
                "wall_time_s=excluded.wall_time_s, finished_at=excluded.finished_at, "
                "worker=excluded.worker, attempts=cases.attempts + 1, "
                "result_path=excluded.result_path, scenario=excluded.scenario "
                "WHERE cases.status != 'ok'", values)
            written = conn.total_changes - before
            conn.executemany("INSERT OR IGNORE INTO members (design, key) VALUES (?, ?)",
                             [(v[1], v[0]) for v in values])
            conn.executemany("DELETE FROM inflight WHERE key = ?", [(v[0],) for v in values])
            return written

        return self._write(write)

    def set_meta(self, key: str, value) -> None:
        """Store a JSON value under ``key`` in the ``meta`` table."""
        if key == "schema_version":
            raise InvalidParameterError("key='schema_version' is kept by the store itself")
        self._write(lambda c: c.execute(
            "INSERT INTO meta (key, value) VALUES (?, ?) "
            "ON CONFLICT(key) DO UPDATE SET value = excluded.value", (key, _dumps(value))))

    def get_meta(self, key: str, default=None):
        rows = self._query("SELECT value FROM meta WHERE key = ?", (key,))
        return json.loads(rows[0][0]) if rows else default

    # -------------------------------------------------------------- reading
    def keys(self, status: str | None = None, *, sweep: str | None = None) -> set[str]:
        """Keys of stored cases (all, or those with ``status``, or of design ``sweep``)."""
        q, args = "SELECT c.key FROM cases c", []
        where = []
        if sweep is not None:
            q += " JOIN members m ON m.key = c.key"
            where.append("m.design = ?")
            args.append(sweep)
        if status is not None:
            where.append("c.status = ?")
            args.append(status)
        if where:
            q += " WHERE " + " AND ".join(where)
        return {r[0] for r in self._query(q, args)}

    def counts(self, sweep: str | None = None) -> dict:
        """``{"ok": n_ok, "failed": n_failed}`` of every row, or of design ``sweep``'s
        rows (every case listed for it, whichever design ran it)."""
        if sweep is None:
            rows = self._query("SELECT status, COUNT(*) FROM cases GROUP BY status")
        else:
            rows = self._query("SELECT c.status, COUNT(*) FROM members m JOIN cases c "
                               "ON c.key = m.key WHERE m.design = ? GROUP BY c.status",
                               (sweep,))
        out = dict.fromkeys(STATUSES, 0)
        out.update(dict(rows))
        return out

    def rows(self, *, sweep: str | None = None, status: str | None = None) -> list[dict]:
        """Stored rows as dicts (``params``, ``stats``, ``scenario`` decoded from JSON).

        With ``sweep``, the rows of that design (``"sweep"`` is then that name, also for
        the rows another design ran first); without, every row once, ``"sweep"`` being
        the design that stored it.
        """
        cols = ", ".join(f"c.{c}" for c in _COLUMNS)
        where, args = [], []
        if sweep is not None:
            q = f"SELECT {cols} FROM members m JOIN cases c ON c.key = m.key"
            where.append("m.design = ?")
            args.append(sweep)
        else:
            q = f"SELECT {cols} FROM cases c"
        if status is not None:
            where.append("c.status = ?")
            args.append(status)
        if where:
            q += " WHERE " + " AND ".join(where)
        q += " ORDER BY c.sweep, c.finished_at, c.key"
        out = []
        for r in self._query(q, args):
            d = dict(zip(_COLUMNS, r, strict=True))
            for k in ("params", "stats", "scenario"):
                d[k] = json.loads(d[k]) if d[k] is not None else None
            if sweep is not None:
                d["sweep"] = sweep
            out.append(d)
        return out

    def records(self, *, sweep: str | None = None, status: str | None = None,
                scenario: bool = False) -> list[dict]:
        """Flat list of dicts, one per case: key, sweep, seed, status, error, wall time,
        each parameter under its dotted path, each scalar statistic under its name
        (``pandas.DataFrame(store.records())`` works)."""
        check_bool("scenario", scenario)
        flat = []
        for r in self.rows(sweep=sweep, status=status):
            d = {"key": r["key"], "sweep": r["sweep"], "seed": r["seed"], "status": r["status"],
                 "error": r["error"], "wall_time_s": r["wall_time_s"], "worker": r["worker"],
                 "attempts": r["attempts"], "result_path": r["result_path"]}
            for path, value in (r["params"] or {}).items():
                d[path] = value if _is_scalar(value) else _dumps(value)
            for name, value in (r["stats"] or {}).items():
                if _is_scalar(value) and name not in d:
                    d[name] = value
            if scenario:
                d["scenario"] = _dumps(r["scenario"])
            flat.append(d)
        return flat

    def table(self, **kwargs) -> dict[str, list]:
        """Column-oriented table ``{column: [values...]}`` (missing entries None), the
        form ``pandas.DataFrame(table)`` and ``numpy`` read directly."""
        recs = self.records(**kwargs)
        cols = _columns(recs)
        return {c: [r.get(c) for r in recs] for c in cols}

    def to_pandas(self, **kwargs):
        """A ``pandas.DataFrame`` of :meth:`records` (pandas is optional)."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - pandas is installed here
            raise ImportError("to_pandas needs pandas; use table() or records() without it") \
                from exc
        return pd.DataFrame(self.table(**kwargs))

    def to_csv(self, path, **kwargs) -> Path:
        """Write :meth:`records` as CSV (header = union of the columns). Returns the path."""
        recs = self.records(**kwargs)
        cols = _columns(recs)
        p = Path(path)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            with p.open("w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
                w.writeheader()
                for r in recs:
                    w.writerow({c: ("" if r.get(c) is None else r.get(c)) for c in cols})
        except OSError as exc:
            raise InvalidParameterError(f"path={str(path)!r} cannot be written ({exc}): "
                                        "expected a writable CSV file path") from None
        return p

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check`` ("ok" when the file is sound)."""
        return self._query("PRAGMA integrity_check")[0][0]


def _is_scalar(v) -> bool:
    return v is None or isinstance(v, bool | int | str) or (isinstance(v, float))


def _columns(recs: list[dict]) -> list[str]:
    cols: list[str] = []
    seen = set()
    for r in recs:
        for c in r:
            if c not in seen:
                seen.add(c)
                cols.append(c)
    return cols
