"""Run a sweep: count the design, stream its cases, skip the stored ones, execute, store
each row as it finishes."""

from __future__ import annotations

import contextlib
import math
import os
import socket
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._results import ResultRecord, axes_for
from .._validation import check_bool, check_int, describe
from ..errors import InvalidParameterError
from ._design import (
    DEFAULT_CASE_TIMEOUT,
    Design,
    check_case_timeout,
    check_max_cases,
    load_design,
)
from ._errors import SweepInterruptedError
from ._executors import SuspectBatch, default_results_dir, executor_from_name
from ._store import ResultStore

__all__ = ["run", "SweepSummary", "auto_batch"]

#: Finished rows are committed at least this often (s): a sweep killed at any instant
#: redoes at most this much work, and commits cost well under 1 % of the time.
FLUSH_SECONDS = 0.1
_FLUSH_ROWS = 256
_ACTIVE_RUNS: set[str] = set()  # run tokens of the sweeps running in this process


@dataclass(frozen=True)
class SweepSummary(ResultRecord):
    """What :func:`run` did.

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``: the cases by outcome, ``save``/``load``; ``to_pandas``: one row). The
    rows themselves are in the database (:class:`~optform.sweep.ResultStore`).

    Attributes
    ----------
    total : int
        Cases in the design.
    skipped : int
        Cases already in the database (finished, or failed without ``retry_failed``),
        whichever design ran them.
    ran : int
        Cases executed now.
    ok, failed : int
        Outcomes of the cases executed now.
    timed_out, crashed : int
        Of the failed: stopped at ``case_timeout``, or whose process died.
    written : int
        Rows this run wrote (a concurrent sweep may have stored a case first).
    lost : int
        Cases the infrastructure lost ``max_attempts`` times (stored as failed).
    suspects : int
        Cases that were running when an earlier sweep process died, run now in a child
        process.
    wall_time_s : float
    db : Path
    executor : str
    workers : int
    batch : int
    name : str
    case_timeout : float
        Seconds (``inf``: none).
    stored : dict
        ``{"ok": ..., "failed": ...}`` rows of this design in the database afterwards.
    """

    total: int
    skipped: int
    ran: int
    ok: int
    failed: int
    written: int
    lost: int
    wall_time_s: float
    db: Path
    executor: str
    workers: int
    batch: int
    name: str
    stored: dict = field(default_factory=dict)
    timed_out: int = 0
    crashed: int = 0
    suspects: int = 0
    case_timeout: float = DEFAULT_CASE_TIMEOUT

    @property
    def rate(self) -> float:
        """Cases per second in this run."""
        return self.ran / self.wall_time_s if self.wall_time_s > 0 else float("nan")

    @property
    def missing(self) -> int:
        """Cases of the design with no row in the database (0 after a complete run)."""
        return max(self.total - self.stored.get("ok", 0) - self.stored.get("failed", 0), 0)

    @property
    def complete(self) -> bool:
        """Every case of the design is stored as "ok"."""
        return self.stored.get("ok", 0) == self.total

    _INTS = ("total", "skipped", "ran", "ok", "failed", "timed_out", "crashed", "written",
             "lost", "suspects")

    # -- result protocol --------------------------------------------------------------
    def _record(self) -> dict:
        return {"name": self.name, "total": self.total, "skipped": self.skipped,
                "ran": self.ran, "ok": self.ok, "failed": self.failed,
                "timed_out": self.timed_out, "crashed": self.crashed,
                "written": self.written, "lost": self.lost, "suspects": self.suspects,
                "missing": self.missing,
                "wall_time_s": self.wall_time_s, "cases_per_s": self.rate,
                "db": str(self.db), "executor": self.executor, "workers": self.workers,
                "batch": self.batch, "case_timeout": self.case_timeout,
                "stored": dict(self.stored)}

    @classmethod
    def _from_record(cls, record: dict, reader) -> SweepSummary:
        """Rebuild, checking the counts against each other (``ran = ok + failed``; timed
        out, crashed and lost cases are failed ones; ``missing`` and ``cases_per_s``
        follow from the rest)."""
        vals = {k: reader.field(record, k, int) for k in cls._INTS}
        if any(v < 0 for v in vals.values()):
            raise reader.error(f"negative counts in {vals}")
        stored = reader.field(record, "stored", dict)
        for k, v in stored.items():
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise reader.error(f"data.stored.{k} is {describe(v)}: expected a count")
        out = cls(**vals, stored=stored, name=reader.field(record, "name", str),
                  wall_time_s=reader.field(record, "wall_time_s", float),
                  db=Path(reader.field(record, "db", str)),
                  executor=reader.field(record, "executor", str),
                  workers=reader.field(record, "workers", int),
                  batch=reader.field(record, "batch", int),
                  case_timeout=reader.field(record, "case_timeout", float))
        if out.ran != out.ok + out.failed:
            raise reader.error(f"ran = {out.ran} but ok + failed = {out.ok + out.failed}: the "
                               "counts were edited")
        if out.timed_out + out.crashed + out.lost > out.failed:
            raise reader.error("more cases timed out, crashed or lost than failed: the counts "
                               "were edited")
        if reader.field(record, "missing", int) != out.missing:
            raise reader.error(f"missing = {record['missing']} but total and stored give "
                               f"{out.missing}: the counts were edited")
        rate = reader.field(record, "cases_per_s", float)
        if not (rate == out.rate or (math.isnan(rate) and math.isnan(out.rate))
                or math.isclose(rate, out.rate, rel_tol=1e-12)):
            raise reader.error(f"cases_per_s = {rate!r} is not ran / wall_time_s: edited")
        return out

    def summary(self) -> dict:
        """The counts (``stored`` as ``stored_ok``, ``stored_failed``), ``complete``,
        the rate, time and executor."""
        d = self._record()
        stored = d.pop("stored")
        d.update({f"stored_{k}": v for k, v in stored.items()}, complete=self.complete)
        return d

    def plot(self, ax=None, **kwargs):
        """The design's cases by outcome (stored before, run now ok / failed and why,
        missing) as horizontal bars; returns the axes."""
        ax = axes_for(ax, (6.4, 3.2))
        other = self.failed - self.timed_out - self.crashed - self.lost
        bars = [("skipped (stored before)", self.skipped, "0.6"), ("ran: ok", self.ok, "tab:green"),
                ("ran: failed (error)", other, "tab:red"),
                ("ran: timed out", self.timed_out, "tab:orange"),
                ("ran: crashed", self.crashed, "tab:purple"), ("lost", self.lost, "tab:brown"),
                ("missing (no row)", self.missing, "k")]
        y = np.arange(len(bars))[::-1]
        ax.barh(y, [b[1] for b in bars], color=[b[2] for b in bars], **kwargs)
        ax.set_yticks(y)
        ax.set_yticklabels([b[0] for b in bars], fontsize=8)
        ax.set_xlabel(f"cases (of {self.total} in the design)")
        ax.set_ylabel("outcome")
        rate = "" if math.isnan(self.rate) else f", {self.rate:.3g} cases/s"
        ax.set_title(f"sweep {self.name!r}: {self.executor} x {self.workers}, "
                     f"{self.wall_time_s:.3g} s{rate}", fontsize=9)
        return ax


class _Progress:
    """``[sweep name] 40/200 cases (2 failed), 11.2 cases/s, ~14 s left`` on stderr
    every ~2 s, plus a first line saying what will run and a last one."""

    def __init__(self, enabled: bool, total: int, name: str, every: float = 2.0):
        self.enabled, self.total, self.name, self.every = enabled, total, name, every
        self.t0 = self.last = time.perf_counter()
        self.ran = self.failed = self.skipped = 0

    def say(self, text: str):
        if self.enabled:
            print(f"[sweep {self.name}] {text}", file=sys.stderr, flush=True)

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        rate = self.ran / el if el > 0 else 0.0
        done = self.ran + self.skipped
        left = (self.total - done) / rate if rate > 0 else float("nan")
        if math.isfinite(left):
            eta = f"~{left:.0f} s left" if left < 600 else f"~{left / 60:.0f} min left"
        else:
            eta = "time left unknown"
        stored = f", {self.skipped} already stored" if self.skipped else ""
        return (f"{done}/{self.total} cases ({self.failed} failed{stored}), "
                f"{rate:.3g} cases/s, {eta}")

    def update(self, ran: int = 0, failed: int = 0, skipped: int = 0, final: bool = False):
        self.ran += ran
        self.failed += failed
        self.skipped += skipped
        if not self.enabled:
            return
        now = time.perf_counter()
        if final or now - self.last >= self.every:
            self.last = now
            self.say(self.line())


def auto_batch(n_cases: int, n_workers: int) -> int:
    """Cases per task: about 8 tasks per worker (so the load balances and progress
    moves), at most 64 cases per task, at least 1."""
    if n_cases <= 0:
        return 1
    return max(1, min(64, math.ceil(n_cases / (8 * max(n_workers, 1)))))


def _as_design(design) -> Design:
    if isinstance(design, Design):
        return design
    if isinstance(design, dict):
        return Design.from_dict(design)
    if isinstance(design, str | Path):
        return load_design(design)
    raise InvalidParameterError(
        f"design={describe(design)} is invalid: expected a Design, a dict or a TOML file path")


# ------------------------------------------------------------------ in-flight owners
def _proc_start(pid: int) -> str:
    """Start time of a process (Linux: clock ticks since boot), "?" where unknown; with
    the pid it tells a process from a later one that reused its pid."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return "?"


def _owner(token: str) -> str:
    pid = os.getpid()
    return f"{socket.gethostname()}|{pid}|{_proc_start(pid)}|{token}"


def _is_stale(owner: str) -> bool:
    """True if the sweep that marked a case in flight has certainly ended (same host;
    its process is gone, or it is this process and that sweep no longer runs)."""
    try:
        host, pid, start, token = owner.split("|")
        pid = int(pid)
    except ValueError:
        return False
    if host != socket.gethostname():
        return False  # cannot tell from here
    if pid == os.getpid():
        return token not in _ACTIVE_RUNS
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass
    return start != "?" and _proc_start(pid) not in ("?", start)


# ------------------------------------------------------------------ the case feed
class _Feed:
    """Streams the design's cases in batches: looks each chunk up in the database,
    lists the stored ones as this design's, and yields the others (the suspects of an
    earlier crash first and alone, as :class:`SuspectBatch`)."""

    def __init__(self, design, store, *, retry_failed, size, save_dir, suspects, mark, owner,
                 progress):
        self.design, self.store, self.retry = design, store, retry_failed
        self.size, self.save_dir, self.suspects = size, save_dir, suspects
        self.mark, self.owner, self.progress = mark, owner, progress
        self.pending: dict = {}  # key -> Case, handed out and not stored yet
        self.skipped = self.n_suspects = 0
        self.chunk = max(4 * size, 512)

    def _task(self, c):
        save = str(self.save_dir / f"{c.key}.npz") if self.save_dir is not None else None
        return (c.key, c.scenario, save)

    def __iter__(self):
        it = self.design.iter_cases()
        while True:
            chunk = []
            for c in it:
                chunk.append(c)
                if len(chunk) >= self.chunk:
                    break
            if not chunk:
                return
            status = self.store.status_of([c.key for c in chunk])
            skip = [c.key for c in chunk if status.get(c.key) == "ok"
                    or (status.get(c.key) == "failed" and not self.retry)]
            self.store.add_members(self.design.name, skip)
            self.skipped += len(skip)
            self.progress.update(skipped=len(skip))
            skipped = set(skip)
            todo = [c for c in chunk if c.key not in skipped]
            sus = [c for c in todo if c.key in self.suspects]
            rest = [c for c in todo if c.key not in self.suspects]
            self.n_suspects += len(sus)
            for c in todo:
                self.pending[c.key] = c
            for c in sus:  # alone: each may be what killed the earlier sweep
                if self.mark:
                    self.store.mark_inflight([c.key], self.owner)
                yield SuspectBatch([self._task(c)])
            for s in range(0, len(rest), self.size):
                part = rest[s:s + self.size]
                if self.mark:
                    self.store.mark_inflight([c.key for c in part], self.owner)
                yield [self._task(c) for c in part]


def run(design, db, *, executor="serial", workers: int | None = None,
        batch: int | None = None, scheduler: str | None = None, retry_failed: bool = False,
        progress: bool = True, timeout: float = 10.0, results_dir=None,
        case_timeout: float | None = None, isolate: bool | None = None,
        max_cases: int | None = None) -> SweepSummary:
    """Run every case of a design not yet in the database; store each as it finishes.

    Parameters
    ----------
    design : Design, dict or path
        The sweep (see :mod:`optform.sweep._design` for the TOML layout).
    db : str, Path or ResultStore
        SQLite file (created if absent). Rerunning with the same file skips the cases
        already stored, so a killed sweep resumes where it stopped. Several designs
        may share a file; each sees all of its own rows (cases they share run once).
        An open :class:`ResultStore` is used as it is and left open: a study that runs
        many designs into one file opens (and integrity-checks) it once, not per design
        (the check reads the whole file: about 1 s for 0.5 GB).
    executor : {"serial", "processes", "dask"} or executor object
        :class:`Serial`, :class:`Processes` or :class:`Dask`.
    workers : int, optional
        Processes / LocalCluster workers (default: CPU count).
    batch : int, optional
        Cases per task (default :func:`auto_batch`).
    scheduler : str, optional
        Address of a running dask scheduler (``executor="dask"``).
    retry_failed : bool
        Run again the cases stored as failed (their rows are replaced); without it
        they are skipped, so a case that crashed or timed out is not run again.
    progress : bool
        Progress lines (done, failed, rate, time left) on stderr.
    timeout : float
        Seconds to wait for the dask scheduler, at the start and after a lost
        connection (s).
    results_dir : path, optional
        Folder of the Result files when the design has ``save_results``
        (default ``<db folder>/<db stem>_results``).
    case_timeout : float, optional
        Seconds a case may run before it is killed and stored as failed (``inf``: no
        limit). Default: the design's ``case_timeout``, else
        :data:`~optform.sweep._design.DEFAULT_CASE_TIMEOUT` (600 s). Enforced where
        cases run in child processes (not by ``Serial()`` in this process).
    isolate : bool, optional
        Run cases in child processes (default: False for serial, always for
        processes, True for dask); see :mod:`optform.sweep._executors`.
    max_cases : int, optional
        Refuse a design with more cases (default
        :data:`~optform.sweep._design.DEFAULT_MAX_CASES`, one million).

    Returns
    -------
    SweepSummary

    Raises
    ------
    InvalidParameterError
        Bad arguments, or a design above ``max_cases``.
    SweepDatabaseError
        A database that cannot be used (not SQLite, corrupted, unknown schema version,
        triggers or views, another design under the same name).
    SweepInterruptedError
        The sweep stopped early for a reason outside the cases (the dask scheduler
        died); its ``summary`` says what was stored. Run again to resume.

    Examples
    --------
    >>> import tempfile, pathlib, optform.sweep as sw
    >>> d = sw.Design(base={"topology": {"name": "ring", "n": 4},
    ...                     "formation": {"offsets": [0, 1, 2, 3]},
    ...                     "initial": {"positions": [3, 1, 0, 2]}, "horizon": 5.0,
    ...                     "communication": {"model": "periodic", "period": 0.2}},
    ...               parameters={"gain": [0.5, 1.0]}, seeds=2)
    >>> db = pathlib.Path(tempfile.mkdtemp()) / "s.sqlite"
    >>> sw.run(d, db, progress=False).ok
    4
    >>> sw.run(d, db, progress=False).skipped   # a rerun skips the finished cases
    4
    """
    design = _as_design(design)
    if isinstance(db, ResultStore):
        if db.closed:
            raise InvalidParameterError(
                f"db=ResultStore({str(db.path)!r}) is closed: expected an open store or "
                "the path of an SQLite file")
    elif not isinstance(db, str | os.PathLike) or not str(db):
        raise InvalidParameterError(
            f"db={describe(db)} is invalid: expected the path of an SQLite file or an open "
            "ResultStore")
    if isinstance(executor, str):
        executor = executor_from_name(executor, workers=workers, scheduler=scheduler,
                                      timeout=timeout, isolate=isolate)
    else:
        executor = executor_from_name(executor, isolate=isolate)
        if workers is not None or scheduler is not None:
            raise InvalidParameterError(
                "workers= and scheduler= go into the executor object when one is passed")
    if batch is not None:
        batch = check_int("batch", batch, minimum=1)
    retry_failed = check_bool("retry_failed", retry_failed)
    progress = check_bool("progress", progress)
    ct = check_case_timeout(case_timeout)
    if ct is None:
        ct = design.case_timeout if design.case_timeout is not None else DEFAULT_CASE_TIMEOUT
    limit = check_max_cases(max_cases)
    if design.method != "grid" and not isinstance(design.rng, int | np.integer):
        raise InvalidParameterError(
            f"design {design.name!r}: rng={describe(design.rng)} is invalid for a "
            f"{design.method!r} design run into a database: expected an integer seed, so "
            "that a rerun draws the same cases and can resume")
    t0 = time.perf_counter()
    total = design.count(limit)  # arithmetic: refuses a too large design before building it
    token = uuid.uuid4().hex[:12]
    owner = _owner(token)
    _ACTIVE_RUNS.add(token)
    try:
        # an open store is the caller's to close
        with contextlib.nullcontext(db) if isinstance(db, ResultStore) else ResultStore(db) \
                as store:
            return _run(design, store, executor, total=total, batch=batch, ct=ct,
                        retry_failed=retry_failed, progress=progress, results_dir=results_dir,
                        owner=owner, t0=t0, db=store.path)
    finally:
        _ACTIVE_RUNS.discard(token)


def _run(design, store, executor, *, total, batch, ct, retry_failed, progress, results_dir,
         owner, t0, db) -> SweepSummary:
    store.register_design(design.name, design.identity(), design.to_dict(), total)
    before = store.counts(design.name)
    suspects = {k for k, own, _ in store.inflight() if _is_stale(own)}
    nw = executor.n_workers
    est = total - before["ok"] - (0 if retry_failed else before["failed"])
    size = batch or auto_batch(est, nw)
    save_dir = None
    if design.save_results:
        save_dir = Path(results_dir) if results_dir is not None else default_results_dir(db)
        save_dir.mkdir(parents=True, exist_ok=True)
    prog = _Progress(progress, total, design.name)
    where = ("in this process" if executor.in_process
             else f"in child processes ({nw} at once)")
    enforced = "" if not executor.in_process else " (not enforced in this process)"
    prog.say(f"{total} cases, {before['ok']} ok and {before['failed']} failed stored before; "
             f"{executor.name} executor {where}, batch {size}; case timeout {ct:g} s{enforced}"
             + (f"; {len(suspects)} case(s) left running by a sweep process that died run "
                "first, each in a child process" if suspects else ""))
    feed = _Feed(design, store, retry_failed=retry_failed, size=size, save_dir=save_dir,
                 suspects=suspects, mark=executor.in_process, owner=owner, progress=prog)
    counts = {"ok": 0, "failed": 0, "written": 0, "lost": 0, "timed_out": 0, "crashed": 0}
    buffer: list[dict] = []
    last_flush = time.monotonic()

    def flush():
        nonlocal last_flush
        last_flush = time.monotonic()
        if not buffer:
            return
        rows = list(buffer)
        buffer.clear()
        counts["written"] += store.record_many(rows)
        for r in rows:
            feed.pending.pop(r["key"], None)

    def summary():
        return SweepSummary(
            total=total, skipped=feed.skipped, ran=counts["ok"] + counts["failed"],
            ok=counts["ok"], failed=counts["failed"], written=counts["written"],
            lost=counts["lost"], wall_time_s=time.perf_counter() - t0, db=db,
            executor=executor.name, workers=nw, batch=size, name=design.name,
            stored=store.counts(design.name), timed_out=counts["timed_out"],
            crashed=counts["crashed"], suspects=feed.n_suspects, case_timeout=ct)

    try:
        for out in executor.results(feed, case_timeout=ct):
            n_failed = 0
            for r in out:
                c = feed.pending.get(r["key"])
                if c is None:
                    continue  # not a case handed out by this run
                buffer.append(r | {"sweep": design.name, "seed": c.seed, "params": c.params,
                                   "scenario": c.scenario})
                if r["status"] == "failed":
                    n_failed += 1
                    err = r.get("error") or ""
                    for prefix, name in (("CaseTimeout", "timed_out"),
                                         ("CaseCrashed", "crashed"), ("LostTask", "lost")):
                        if err.startswith(prefix):
                            counts[name] += 1
            counts["failed"] += n_failed
            counts["ok"] += len(out) - n_failed
            prog.update(ran=len(out), failed=n_failed)
            if buffer and (len(buffer) >= _FLUSH_ROWS
                           or time.monotonic() - last_flush >= FLUSH_SECONDS):
                flush()
    except SweepInterruptedError as exc:
        flush()
        s = summary()
        prog.update(final=True)
        raise SweepInterruptedError(f"{exc} ({s.stored['ok']} ok and {s.stored['failed']} "
                                    f"failed rows of {total} stored)", s) from None
    except BaseException:
        flush()  # what finished is kept, whatever stopped the sweep
        raise
    flush()
    prog.update(final=True)
    s = summary()
    if s.missing:
        prog.say(f"{s.missing} of {total} cases have no row in the database after the run")
    return s
