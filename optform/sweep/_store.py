"""SQLite result store for sweeps: one row per finished case, crash-safe (SPEC 8).

The database runs in WAL mode with a busy timeout, so a reader never blocks
the writer and two sweeps may write to the same file at once. A row is
written only when its case has finished (``status`` "ok" with its metrics, or
"failed" with the error and traceback) and is committed at once, so a sweep
killed at any instant leaves complete rows only; the case key is the primary
key, so a case is stored at most once. A finished "ok" row is never
overwritten; a "failed" row is replaced when the case is retried.
"""

from __future__ import annotations

import csv
import json
import sqlite3
import time
from pathlib import Path

from .._io import json_default
from .._validation import describe
from ..errors import InvalidParameterError

__all__ = ["ResultStore", "STATUSES"]

STATUSES = ("ok", "failed")
SCHEMA_VERSION = 1

_SCHEMA = """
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
"""

_COLUMNS = ("key", "sweep", "seed", "params", "status", "stats", "error", "traceback",
            "wall_time_s", "finished_at", "worker", "attempts", "result_path", "scenario")


def _dumps(obj) -> str:
    return json.dumps(obj, default=json_default, sort_keys=True)


class ResultStore:
    """A sweep database (SQLite file, WAL mode).

    Parameters
    ----------
    path : str or Path
        Database file; created with its folder if absent.
    timeout : float
        Seconds to wait for another writer's lock before failing (s).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> db = pathlib.Path(tempfile.mkdtemp()) / "s.sqlite"
    >>> with ResultStore(db) as st:
    ...     st.record({"key": "k1", "sweep": "demo", "seed": 0, "params": {"gain": 1.0},
    ...                "status": "ok", "stats": {"surfacings": 12}, "scenario": {}})
    ...     st.table()["surfacings"]
    True
    [12]
    """

    def __init__(self, path, *, timeout: float = 60.0):
        self.path = Path(path)
        if self.path.exists() and self.path.is_dir():
            raise InvalidParameterError(f"db={str(path)!r} is a folder: expected a database file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._conn = sqlite3.connect(str(self.path), timeout=timeout, isolation_level=None)
        self._conn.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
        mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if str(mode).lower() != "wal":  # pragma: no cover - e.g. some network filesystems
            raise InvalidParameterError(
                f"db={str(path)!r}: SQLite refused WAL mode (got {mode!r}); use a local file")
        self._conn.execute("PRAGMA synchronous = NORMAL")
        def schema(conn):
            for stmt in _SCHEMA.split(";"):
                if stmt.strip():
                    conn.execute(stmt)

        self._write(schema)
        self._write(lambda c: c.execute(
            "INSERT OR IGNORE INTO meta (key, value) VALUES ('schema_version', ?)",
            (str(SCHEMA_VERSION),)))

    # -------------------------------------------------------------- plumbing
    def _write(self, fn, retries: int = 20):
        """Run ``fn(conn)`` in one immediate transaction, retrying on a busy database."""
        delay = 0.05
        for attempt in range(retries):
            try:
                self._conn.execute("BEGIN IMMEDIATE")
            except sqlite3.OperationalError as exc:
                if "locked" not in str(exc) and "busy" not in str(exc) or attempt == retries - 1:
                    raise
                time.sleep(delay)
                delay = min(delay * 2, 1.0)
                continue
            try:
                out = fn(self._conn)
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            self._conn.execute("COMMIT")
            return out
        return None  # pragma: no cover

    def close(self):
        """Close the connection."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -------------------------------------------------------------- writing
    def record(self, row: dict) -> bool:
        """Store one finished case and commit. Returns False if an "ok" row with the same
        key was already there (it is kept; a "failed" one is replaced)."""
        return self.record_many([row]) == 1

    def record_many(self, rows) -> int:
        """Store finished cases in one transaction; returns how many rows were written."""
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
            return conn.total_changes - before

        return self._write(write)

    def set_meta(self, key: str, value) -> None:
        """Store a JSON value under ``key`` in the ``meta`` table."""
        self._write(lambda c: c.execute(
            "INSERT INTO meta (key, value) VALUES (?, ?) "
            "ON CONFLICT(key) DO UPDATE SET value = excluded.value", (key, _dumps(value))))

    def get_meta(self, key: str, default=None):
        row = self._conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return json.loads(row[0]) if row else default

    # -------------------------------------------------------------- reading
    def keys(self, status: str | None = None) -> set[str]:
        """Keys of stored cases (all, or those with ``status``)."""
        if status is None:
            cur = self._conn.execute("SELECT key FROM cases")
        else:
            cur = self._conn.execute("SELECT key FROM cases WHERE status = ?", (status,))
        return {r[0] for r in cur}

    def counts(self, sweep: str | None = None) -> dict:
        """``{"ok": n_ok, "failed": n_failed}``."""
        q = "SELECT status, COUNT(*) FROM cases"
        args = ()
        if sweep is not None:
            q += " WHERE sweep = ?"
            args = (sweep,)
        out = dict.fromkeys(STATUSES, 0)
        out.update(dict(self._conn.execute(q + " GROUP BY status", args).fetchall()))
        return out

    def rows(self, *, sweep: str | None = None, status: str | None = None) -> list[dict]:
        """Stored rows as dicts (``params``, ``stats``, ``scenario`` decoded from JSON)."""
        where, args = [], []
        if sweep is not None:
            where.append("sweep = ?")
            args.append(sweep)
        if status is not None:
            where.append("status = ?")
            args.append(status)
        q = f"SELECT {', '.join(_COLUMNS)} FROM cases"
        if where:
            q += " WHERE " + " AND ".join(where)
        q += " ORDER BY sweep, finished_at, key"
        out = []
        for r in self._conn.execute(q, args):
            d = dict(zip(_COLUMNS, r, strict=True))
            for k in ("params", "stats", "scenario"):
                d[k] = json.loads(d[k]) if d[k] is not None else None
            out.append(d)
        return out

    def records(self, *, sweep: str | None = None, status: str | None = None,
                scenario: bool = False) -> list[dict]:
        """Flat list of dicts, one per case: key, sweep, seed, status, error, wall time,
        each parameter under its dotted path, each scalar statistic under its name
        (``pandas.DataFrame(store.records())`` works)."""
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
        p.parent.mkdir(parents=True, exist_ok=True)
        with p.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
            w.writeheader()
            for r in recs:
                w.writerow({c: ("" if r.get(c) is None else r.get(c)) for c in cols})
        return p

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check`` ("ok" when the file is sound)."""
        return self._conn.execute("PRAGMA integrity_check").fetchone()[0]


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
