"""Run a sweep: expand the design, skip finished cases, execute, store as each finishes."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._validation import describe
from ..errors import InvalidParameterError
from ._design import Design, load_design
from ._executors import default_results_dir, executor_from_name, run_batch
from ._store import ResultStore

__all__ = ["run", "SweepSummary", "auto_batch"]


@dataclass(frozen=True)
class SweepSummary:
    """What :func:`run` did.

    Attributes
    ----------
    total : int
        Cases in the design.
    skipped : int
        Cases already in the database (finished, or failed without ``retry_failed``).
    ran : int
        Cases executed now.
    ok, failed : int
        Outcomes of the cases executed now.
    written : int
        Rows this run wrote (a concurrent sweep may have stored a case first).
    lost : int
        Cases whose task the infrastructure lost ``max_attempts`` times (stored as failed).
    wall_time_s : float
    db : Path
    executor : str
    workers : int
    batch : int
    stored : dict
        ``{"ok": ..., "failed": ...}`` rows of this sweep in the database afterwards.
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

    @property
    def rate(self) -> float:
        """Cases per second in this run."""
        return self.ran / self.wall_time_s if self.wall_time_s > 0 else float("nan")

    def to_dict(self) -> dict:
        return {"name": self.name, "total": self.total, "skipped": self.skipped,
                "ran": self.ran, "ok": self.ok, "failed": self.failed,
                "written": self.written, "lost": self.lost,
                "wall_time_s": self.wall_time_s, "cases_per_s": self.rate,
                "db": str(self.db), "executor": self.executor, "workers": self.workers,
                "batch": self.batch, "stored": dict(self.stored)}


class _Progress:
    """``[name] 40/200 cases (2 failed), 11.2 cases/s, ~14 s left`` on stderr every ~2 s."""

    def __init__(self, enabled: bool, total: int, name: str, every: float = 2.0):
        self.enabled, self.total, self.name, self.every = enabled, total, name, every
        self.t0 = self.last = time.perf_counter()
        self.done = self.failed = 0

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        rate = self.done / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta = f"~{left:.0f} s left" if math.isfinite(left) else "time left unknown"
        return (f"[sweep {self.name}] {self.done}/{self.total} cases ({self.failed} failed), "
                f"{rate:.3g} cases/s, {eta}")

    def update(self, done: int, failed: int, final: bool = False):
        self.done += done
        self.failed += failed
        if not self.enabled:
            return
        now = time.perf_counter()
        if final or now - self.last >= self.every:
            self.last = now
            print(self.line(), file=sys.stderr, flush=True)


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


def run(design, db, *, executor="serial", workers: int | None = None,
        batch: int | None = None, scheduler: str | None = None, retry_failed: bool = False,
        progress: bool = True, timeout: float = 10.0, results_dir=None) -> SweepSummary:
    """Run every case of a design not yet in the database; store each as it finishes.

    Parameters
    ----------
    design : Design, dict or path
        The sweep (see :mod:`optform.sweep._design` for the TOML layout).
    db : str or Path
        SQLite file (created if absent). Rerunning with the same file skips the cases
        already stored, so a killed sweep resumes where it stopped.
    executor : {"serial", "processes", "dask"} or executor object
        :class:`Serial`, :class:`Processes` or :class:`Dask`.
    workers : int, optional
        Processes / LocalCluster workers (default: CPU count).
    batch : int, optional
        Cases per task (default :func:`auto_batch`); rows of a batch are committed
        when the batch returns.
    scheduler : str, optional
        Address of a running dask scheduler (``executor="dask"``).
    retry_failed : bool
        Run again the cases stored as failed (their rows are replaced).
    progress : bool
        Progress lines (done, failed, rate, time left) on stderr.
    timeout : float
        Seconds to wait for the dask scheduler (s).
    results_dir : path, optional
        Folder of the Result files when the design has ``save_results``
        (default ``<db folder>/<db stem>_results``).

    Returns
    -------
    SweepSummary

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
    if isinstance(executor, str):
        executor = executor_from_name(executor, workers=workers, scheduler=scheduler,
                                      timeout=timeout)
    else:
        executor = executor_from_name(executor)
        if workers is not None or scheduler is not None:
            raise InvalidParameterError(
                "workers= and scheduler= go into the executor object when one is passed")
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int)
                              or batch < 1):
        raise InvalidParameterError(f"batch={describe(batch)} is invalid: expected an integer "
                                    ">= 1")
    t0 = time.perf_counter()
    cases = design.cases()
    with ResultStore(db) as store:
        store.set_meta(f"design:{design.name}", design.to_dict())
        done = store.keys("ok")
        failed_before = store.keys("failed")
        todo = [c for c in cases if c.key not in done
                and (retry_failed or c.key not in failed_before)]
        nw = executor.n_workers
        size = batch or auto_batch(len(todo), nw)
        save_dir = None
        if design.save_results:
            save_dir = Path(results_dir) if results_dir is not None else default_results_dir(db)
            save_dir.mkdir(parents=True, exist_ok=True)
        by_key = {c.key: c for c in todo}
        tasks = []
        for s in range(0, len(todo), size):
            tasks.append([(c.key, c.scenario,
                           str(save_dir / f"{c.key}.npz") if save_dir is not None else None)
                          for c in todo[s:s + size]])
        prog = _Progress(progress, len(todo), design.name)
        n_ok = n_failed = written = lost = 0

        def rows_of(out):
            rows = []
            for r in out:
                c = by_key[r["key"]]
                rows.append(r | {"sweep": design.name, "seed": c.seed, "params": c.params,
                                 "scenario": c.scenario})
            return rows

        if tasks:
            for i, ok, value in executor.results(run_batch, tasks):
                if ok:
                    rows = rows_of(value)
                else:
                    lost += len(tasks[i])
                    rows = rows_of([{"key": k, "status": "failed", "stats": None,
                                     "error": f"LostTask: {value}", "traceback": value,
                                     "wall_time_s": None, "worker": None,
                                     "finished_at": time.time()} for k, _, _ in tasks[i]])
                written += store.record_many(rows)
                f = sum(r["status"] == "failed" for r in rows)
                n_failed += f
                n_ok += len(rows) - f
                prog.update(len(rows), f)
        prog.update(0, 0, final=True)
        stored = store.counts(design.name)
    return SweepSummary(total=len(cases), skipped=len(cases) - len(todo), ran=len(todo),
                        ok=n_ok, failed=n_failed, written=written, lost=lost,
                        wall_time_s=time.perf_counter() - t0, db=Path(db),
                        executor=executor.name, workers=nw, batch=size, name=design.name,
                        stored=stored)
